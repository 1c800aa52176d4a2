//! The scenario file as the supervisor handles it: command-line overrides applied, paths made
//! absolute, validated as a whole (by `arm-scenario`) and written, resolved, into the run
//! directory, where every process reads it.

use crate::command::launch::Mode;
use crate::CliError;
use arm_interfaces::ControlLaw;
use std::path::{Path, PathBuf};

/// Command-line overrides of scenario fields.
#[derive(Debug, Clone, Default)]
pub struct Overrides {
    /// `task` (a path).
    pub task: Option<PathBuf>,
    /// `robot` (a built-in name or a path).
    pub robot: Option<String>,
    /// `[controller] law`.
    pub law: Option<ControlLaw>,
    /// `mode`.
    pub mode: Option<Mode>,
}

/// A scenario with its overrides applied, validated, not yet written.
#[derive(Debug, Clone)]
pub struct Draft {
    /// The scenario's `name` (or the file stem).
    pub name: String,
    /// The law that will run.
    pub law: ControlLaw,
    /// The mode.
    pub mode: Mode,
    /// The true robot (name or absolute path).
    pub robot: String,
    /// The source file.
    pub source: PathBuf,
    table: toml::Table,
}

/// Loads `path`, applies `overrides`, makes paths absolute and validates the whole scenario.
pub fn load_with_overrides(path: &Path, overrides: &Overrides) -> Result<Draft, CliError> {
    let bad = |msg: String| CliError::BadInput(msg);
    let text = std::fs::read_to_string(path)
        .map_err(|e| bad(format!("cannot read scenario file '{}': {e}", path.display())))?;
    let mut table: toml::Table = toml::from_str(&text)
        .map_err(|e| bad(format!("scenario file '{}': {e}", path.display())))?;
    let dir = path.parent().unwrap_or(Path::new("."));

    // Paths in a scenario are relative to it; on the command line, to the working directory.
    let task = match &overrides.task {
        Some(t) => Some(t.clone()),
        None => table
            .get("task")
            .and_then(|v| v.as_str())
            .map(|t| dir.join(t)),
    };
    if let Some(t) = task {
        let abs = std::fs::canonicalize(&t)
            .map_err(|_| bad(format!("task file '{}' not found", t.display())))?;
        table.insert("task".into(), toml::Value::String(abs.display().to_string()));
    }
    let robot = match &overrides.robot {
        Some(r) => Some((r.clone(), PathBuf::from(r))),
        None => table
            .get("robot")
            .and_then(|v| v.as_str())
            .map(|r| (r.to_string(), dir.join(r))),
    };
    if let Some((name, as_path)) = robot {
        let value = if as_path.is_file() {
            std::fs::canonicalize(&as_path)
                .map(|p| p.display().to_string())
                .unwrap_or(name)
        } else {
            name
        };
        table.insert("robot".into(), toml::Value::String(value));
    }
    if let Some(mode) = overrides.mode {
        table.insert("mode".into(), toml::Value::String(mode.name().into()));
    }
    if let Some(law) = overrides.law {
        let ctl = table
            .entry("controller")
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        match ctl.as_table_mut() {
            Some(t) => {
                t.insert("law".into(), toml::Value::String(law.name().into()));
            }
            None => return Err(bad("scenario: 'controller' must be a table".into())),
        }
    }

    let name = table
        .get("name")
        .and_then(|v| v.as_str())
        .map(str::to_string)
        .unwrap_or_else(|| {
            path.file_stem()
                .map(|s| s.to_string_lossy().to_string())
                .unwrap_or_else(|| "scenario".into())
        });
    let law = match table
        .get("controller")
        .and_then(|c| c.get("law"))
        .and_then(|l| l.as_str())
    {
        Some(l) => l
            .parse::<ControlLaw>()
            .map_err(|e| bad(format!("scenario '{}': controller.law: {e}", path.display())))?,
        None => ControlLaw::Rbf,
    };
    let mode = match table.get("mode").and_then(|m| m.as_str()) {
        None | Some("lockstep") => Mode::Lockstep,
        Some("realtime") => Mode::Realtime,
        Some(other) => {
            return Err(bad(format!(
                "scenario '{}': mode '{other}' (expected \"lockstep\" or \"realtime\")",
                path.display()
            )))
        }
    };
    let robot = table
        .get("robot")
        .and_then(|v| v.as_str())
        .unwrap_or("")
        .to_string();
    let draft = Draft {
        name,
        law,
        mode,
        robot,
        source: path.to_path_buf(),
        table,
    };
    draft.validate()?;
    Ok(draft)
}

impl Draft {
    /// The scenario as TOML text.
    pub fn to_toml(&self) -> String {
        toml::to_string(&self.table).unwrap_or_default()
    }

    /// Validates the whole scenario (every table, the robot, the task) without writing it.
    fn validate(&self) -> Result<(), CliError> {
        let tmp = std::env::temp_dir().join(format!(
            "rbf-arm-scenario-{}-{}.toml",
            std::process::id(),
            arm_interfaces::clock::monotonic_ns()
        ));
        std::fs::write(&tmp, self.to_toml())
            .map_err(|e| CliError::Io(format!("cannot write '{}': {e}", tmp.display())))?;
        let result = arm_scenario::Scenario::load(&tmp);
        let _ = std::fs::remove_file(&tmp);
        result
            .map(|_| ())
            .map_err(|e| CliError::BadInput(format!("{}: {e}", self.source.display())))
    }

    /// Writes the resolved scenario (initial state from the task's first node, …) to `path`.
    pub fn write_resolved(&self, path: &Path) -> Result<(), CliError> {
        std::fs::write(path, self.to_toml())
            .map_err(|e| CliError::Io(format!("cannot write '{}': {e}", path.display())))?;
        let scenario = arm_scenario::Scenario::load(path)
            .map_err(|e| CliError::BadInput(format!("{}: {e}", self.source.display())))?;
        scenario
            .write_resolved(path)
            .map_err(|e| CliError::Io(format!("cannot write '{}': {e}", path.display())))
    }
}
