//! [`ScenarioFile`]: a scenario file parsed once into its top-level keys — robot, task, cabinet,
//! rate, mode, settle time — with paths resolved against the file's folder, and its per-service
//! tables (`[plant]`, `[controller]`, `[planner]`, …) kept for [`ScenarioFile::section`], which
//! each service deserializes into its own config type. Every default is written here once
//! ([`DEFAULT_ROBOT`], [`DEFAULT_RATE_HZ`], [`DEFAULT_MODE`], [`DEFAULT_SETTLE_S`]).
//!
//! Unknown top-level keys and tables are refused (the message lists the known ones); keys inside
//! a table are the business of the type it is read into (`#[serde(deny_unknown_fields)]`).
//! Relative paths (`task`, `cabinet`, a robot file) are resolved against the folder of the file;
//! a built-in robot name stays a name.
//!
//! # Examples
//!
//! ```no_run
//! use arm_runtime::scenario_file::ScenarioFile;
//! # #[derive(serde::Deserialize)] struct PlantConfig {}
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let file = ScenarioFile::load("launch/scenarios/paper.toml".as_ref())?;
//! let robot = file.robot.load()?;
//! let plant: PlantConfig = file.section("plant")?; // an absent table reads as `{}`
//! println!("{} at {} Hz, task {:?}", robot.name, file.rate_hz, file.task);
//! # Ok(()) }
//! ```

use arm_model::{FileKind, FileLoadError, Robot};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The robot when a scenario (or a service's command line) names none.
pub const DEFAULT_ROBOT: &str = "paper6";
/// The control rate when a scenario names none, Hz.
pub const DEFAULT_RATE_HZ: f64 = 1000.0;
/// The clock mode when a scenario names none.
pub const DEFAULT_MODE: Mode = Mode::Lockstep;
/// Time after the trajectory's end before the verdict when a scenario names none, s.
pub const DEFAULT_SETTLE_S: f64 = 0.5;
/// The highest accepted `rate_hz`, Hz.
pub const MAX_RATE_HZ: f64 = 100_000.0;

/// The top-level keys a scenario may have (besides [`SECTIONS`]).
pub const KEYS: [&str; 9] = [
    "name",
    "description",
    "robot",
    "tip",
    "task",
    "cabinet",
    "rate_hz",
    "mode",
    "settle_s",
];
/// The per-service tables a scenario may have. A new service's table is one entry here.
pub const SECTIONS: [&str; 3] = ["plant", "controller", "planner"];

/// How the plant keeps time.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Mode {
    /// The plant waits for the command answering each state: deterministic, as fast as IPC
    /// allows (tests, comparisons).
    Lockstep,
    /// The plant ticks at `rate_hz` in wall-clock time and applies the newest command.
    Realtime,
}

impl Mode {
    /// The file's spelling.
    pub fn name(self) -> &'static str {
        match self {
            Mode::Lockstep => "lockstep",
            Mode::Realtime => "realtime",
        }
    }
}

impl std::str::FromStr for Mode {
    type Err = String;

    /// Parses `lockstep` or `realtime` (a `--mode` value).
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "lockstep" => Ok(Mode::Lockstep),
            "realtime" => Ok(Mode::Realtime),
            other => Err(format!(
                "'{other}' is not a mode (expected lockstep or realtime)"
            )),
        }
    }
}

/// The robot a scenario names: a built-in or a robot file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum RobotSpec {
    /// A built-in name (one of [`Robot::BUILTINS`]).
    Builtin(String),
    /// A robot file (resolved against the scenario's folder when read from a file).
    File(PathBuf),
}

impl RobotSpec {
    /// `spec` as written in a file whose folder is `base_dir`: a built-in name, or a path,
    /// relative ones joined to `base_dir`.
    pub fn resolve(spec: &str, base_dir: &Path) -> RobotSpec {
        match RobotSpec::from_arg(spec) {
            RobotSpec::File(p) if p.is_relative() => RobotSpec::File(base_dir.join(p)),
            other => other,
        }
    }

    /// `spec` as given on a command line: a built-in name, or a path (relative to the working
    /// directory).
    pub fn from_arg(spec: &str) -> RobotSpec {
        if Robot::BUILTINS.contains(&spec) {
            RobotSpec::Builtin(spec.to_string())
        } else {
            RobotSpec::File(PathBuf::from(spec))
        }
    }

    /// The name, or the path, as `arm_model::Robot::load` takes it.
    pub fn source(&self) -> String {
        match self {
            RobotSpec::Builtin(n) => n.clone(),
            RobotSpec::File(p) => p.display().to_string(),
        }
    }

    /// Loads the robot.
    pub fn load(&self) -> Result<Robot, FileLoadError> {
        Robot::load(&self.source())
    }
}

impl Default for RobotSpec {
    fn default() -> Self {
        RobotSpec::Builtin(DEFAULT_ROBOT.to_string())
    }
}

impl std::fmt::Display for RobotSpec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.source())
    }
}

/// A top-level value out of range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{origin}: {field} = {value}: {reason}")]
pub struct ScenarioValueError {
    /// The scenario (path or name).
    pub origin: String,
    /// The key.
    pub field: &'static str,
    /// The value.
    pub value: String,
    /// What is expected.
    pub reason: &'static str,
}

/// The top-level keys, typed (tables are read on demand).
#[derive(Deserialize)]
struct TopLevel {
    name: Option<String>,
    description: Option<String>,
    robot: Option<String>,
    tip: Option<String>,
    task: Option<String>,
    cabinet: Option<String>,
    rate_hz: Option<f64>,
    mode: Option<Mode>,
    settle_s: Option<f64>,
}

/// A scenario file, parsed once: its top-level keys typed and resolved, its tables kept.
#[derive(Debug, Clone, PartialEq)]
pub struct ScenarioFile {
    /// The file (or the origin named in errors, for text).
    pub path: PathBuf,
    /// The folder relative paths are resolved against (canonical when it exists).
    pub base_dir: PathBuf,
    /// `name`, if written (`arm-scenario` falls back to the file stem).
    pub name: Option<String>,
    /// `description`, free text.
    pub description: Option<String>,
    /// `robot`, resolved (default [`DEFAULT_ROBOT`]); a URDF robot's `tip = "LINK"` is carried
    /// in it as `FILE.urdf#tip=LINK` (see `arm_model::urdf::split_spec`).
    pub robot: RobotSpec,
    /// Whether `robot` was written in the file (a service's `--robot` default applies if not).
    pub robot_written: bool,
    /// `task`, resolved, if written.
    pub task: Option<PathBuf>,
    /// `cabinet`, resolved, if written.
    pub cabinet: Option<PathBuf>,
    /// `rate_hz` (default [`DEFAULT_RATE_HZ`]), Hz.
    pub rate_hz: f64,
    /// `mode` as written; [`Self::mode`] applies [`DEFAULT_MODE`].
    pub mode_written: Option<Mode>,
    /// `settle_s` (default [`DEFAULT_SETTLE_S`]), s.
    pub settle_s: f64,
    /// The whole document (tables included), as parsed.
    doc: toml::Table,
}

impl ScenarioFile {
    /// Reads and parses the scenario file at `path`.
    pub fn load(path: &Path) -> Result<ScenarioFile, FileLoadError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| FileLoadError::read(FileKind::Scenario, path, e))?;
        let base = match path.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        };
        let base = std::fs::canonicalize(&base).unwrap_or(base);
        ScenarioFile::parse(&text, path, &base)
    }

    /// Parses scenario text; `path` names it in errors, `base_dir` resolves relative paths.
    pub fn parse(text: &str, path: &Path, base_dir: &Path) -> Result<ScenarioFile, FileLoadError> {
        let doc: toml::Table = toml::from_str(text)
            .map_err(|e| FileLoadError::syntax(FileKind::Scenario, path, None, e))?;
        ScenarioFile::from_table(doc, path, base_dir)
    }

    /// Reads an already parsed document (e.g. after overrides were applied to
    /// [`Self::table`]).
    pub fn from_table(
        doc: toml::Table,
        path: &Path,
        base_dir: &Path,
    ) -> Result<ScenarioFile, FileLoadError> {
        let syntax = |e: toml::de::Error| FileLoadError::syntax(FileKind::Scenario, path, None, e);
        if let Some(unknown) = doc
            .keys()
            .find(|k| !KEYS.contains(&k.as_str()) && !SECTIONS.contains(&k.as_str()))
        {
            let known: Vec<String> = KEYS
                .iter()
                .chain(SECTIONS.iter())
                .map(|k| format!("`{k}`"))
                .collect();
            return Err(syntax(serde::de::Error::custom(format!(
                "unknown field `{unknown}`, expected one of {}",
                known.join(", ")
            ))));
        }
        let top: TopLevel = toml::Value::Table(doc.clone()).try_into().map_err(syntax)?;
        if top.tip.is_some() && top.robot.is_none() {
            return Err(syntax(serde::de::Error::custom(
                "`tip` names the end of a URDF robot's chain: it needs `robot = \"FILE.urdf\"`",
            )));
        }
        let resolve = |p: &str| {
            let p = Path::new(p);
            if p.is_absolute() {
                p.to_path_buf()
            } else {
                base_dir.join(p)
            }
        };
        Ok(ScenarioFile {
            path: path.to_path_buf(),
            base_dir: base_dir.to_path_buf(),
            name: top.name,
            description: top.description,
            robot_written: top.robot.is_some(),
            robot: top
                .robot
                .as_deref()
                .map(|r| {
                    RobotSpec::resolve(&arm_model::urdf::with_tip(r, top.tip.as_deref()), base_dir)
                })
                .unwrap_or_default(),
            task: top.task.as_deref().map(resolve),
            cabinet: top.cabinet.as_deref().map(resolve),
            rate_hz: top.rate_hz.unwrap_or(DEFAULT_RATE_HZ),
            mode_written: top.mode,
            settle_s: top.settle_s.unwrap_or(DEFAULT_SETTLE_S),
            doc,
        })
    }

    /// The clock mode (default [`DEFAULT_MODE`]).
    pub fn mode(&self) -> Mode {
        self.mode_written.unwrap_or(DEFAULT_MODE)
    }

    /// The table `[name]` read as a `T`; an absent table reads as an empty one (so a `T` with
    /// `#[serde(default)]` gets its defaults). The error names the file and the table.
    pub fn section<T: DeserializeOwned>(&self, name: &str) -> Result<T, FileLoadError> {
        let value = self
            .doc
            .get(name)
            .cloned()
            .unwrap_or_else(|| toml::Value::Table(toml::Table::new()));
        value
            .try_into()
            .map_err(|e| FileLoadError::syntax(FileKind::Scenario, &self.path, Some(name), e))
    }

    /// Whether the file has the table `[name]`.
    pub fn has_section(&self, name: &str) -> bool {
        self.doc.contains_key(name)
    }

    /// The whole document as parsed (every key and table).
    pub fn table(&self) -> &toml::Table {
        &self.doc
    }

    /// Checks the top-level values: `rate_hz` in (0, [`MAX_RATE_HZ`]] Hz, `settle_s` finite
    /// and ≥ 0 s.
    pub fn check_values(&self) -> Result<(), ScenarioValueError> {
        let bad = |field, value: f64, reason| ScenarioValueError {
            origin: self.path.display().to_string(),
            field,
            value: value.to_string(),
            reason,
        };
        if !(self.rate_hz.is_finite() && self.rate_hz > 0.0 && self.rate_hz <= MAX_RATE_HZ) {
            return Err(bad("rate_hz", self.rate_hz, "must be in (0, 100000] Hz"));
        }
        if !(self.settle_s.is_finite() && self.settle_s >= 0.0) {
            return Err(bad(
                "settle_s",
                self.settle_s,
                "must be a finite value >= 0 s",
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sut(text: &str) -> Result<ScenarioFile, FileLoadError> {
        ScenarioFile::parse(text, Path::new("s.toml"), Path::new("/base"))
    }

    #[derive(Debug, Deserialize, PartialEq, Default)]
    #[serde(deny_unknown_fields, default)]
    struct Table {
        gain: f64,
    }

    #[test]
    fn an_empty_file_gets_every_default() {
        let f = sut("").unwrap();
        assert_eq!(f.robot, RobotSpec::Builtin(DEFAULT_ROBOT.into()));
        assert!(!f.robot_written);
        assert_eq!(
            (f.rate_hz, f.mode(), f.settle_s),
            (1000.0, Mode::Lockstep, 0.5)
        );
        assert_eq!((&f.task, &f.cabinet, f.mode_written), (&None, &None, None));
        assert_eq!(f.section::<Table>("plant").unwrap(), Table::default());
    }

    #[test]
    fn a_urdf_tip_travels_with_the_robot_path() {
        let f = sut("robot = \"r/arm.urdf\"\ntip = \"tool0\"").unwrap();
        assert_eq!(
            f.robot,
            RobotSpec::File("/base/r/arm.urdf#tip=tool0".into())
        );
        assert!(sut("tip = \"tool0\"").is_err(), "a tip without a robot");
        let f = sut("robot = \"arm.urdf#no-friction\"\ntip = \"flange\"").unwrap();
        assert_eq!(
            f.robot,
            RobotSpec::File("/base/arm.urdf#tip=flange,no-friction".into())
        );
    }

    #[test]
    fn paths_resolve_against_the_files_folder_and_builtins_stay_names() {
        let f =
            sut("robot = \"r/arm.toml\"\ntask = \"../t.toml\"\ncabinet = \"/abs/c.toml\"").unwrap();
        assert_eq!(f.robot, RobotSpec::File("/base/r/arm.toml".into()));
        assert_eq!(f.task, Some(PathBuf::from("/base/../t.toml")));
        assert_eq!(f.cabinet, Some(PathBuf::from("/abs/c.toml")));
        let f = sut("robot = \"ur5\"\nmode = \"realtime\"\nrate_hz = 500").unwrap();
        assert_eq!(f.robot, RobotSpec::Builtin("ur5".into()));
        assert_eq!((f.mode(), f.rate_hz), (Mode::Realtime, 500.0));
    }

    #[test]
    fn unknown_keys_and_wrong_types_are_refused_naming_file_and_key() {
        for (text, word) in [
            ("rate = 5", "rate"),
            ("[plnner]\nx = 1", "plnner"),
            ("mode = \"fast\"", "fast"),
            ("rate_hz = \"x\"", "rate_hz"),
        ] {
            let e = sut(text).unwrap_err();
            assert_eq!(e.kind, FileKind::Scenario);
            let msg = e.to_string();
            assert!(
                msg.starts_with("s.toml: ") && msg.contains(word),
                "{text}: {msg}"
            );
        }
    }

    #[test]
    fn a_section_error_names_the_file_and_the_table() {
        let f = sut("[plant]\ngian = 1").unwrap();
        let msg = f.section::<Table>("plant").unwrap_err().to_string();
        assert!(
            msg.starts_with("s.toml: [plant]: ") && msg.contains("gian"),
            "{msg}"
        );
        let f = sut("[plant]\ngain = 2").unwrap();
        assert_eq!(f.section::<Table>("plant").unwrap().gain, 2.0);
        assert!(f.has_section("plant") && !f.has_section("planner"));
    }

    #[test]
    fn out_of_range_values_are_named_with_the_value() {
        let e = sut("rate_hz = -5").unwrap().check_values().unwrap_err();
        assert!(e.to_string().contains("rate_hz = -5"), "{e}");
        let e = sut("settle_s = -1").unwrap().check_values().unwrap_err();
        assert!(e.to_string().contains("settle_s = -1"), "{e}");
        assert!(sut("").unwrap().check_values().is_ok());
    }

    #[test]
    fn a_missing_file_is_a_read_error_naming_it() {
        let e = ScenarioFile::load(Path::new("/nonexistent/s.toml")).unwrap_err();
        assert!(matches!(e.cause, arm_model::FileLoadCause::Io(_)));
        assert!(e
            .to_string()
            .contains("cannot read scenario file '/nonexistent/s.toml'"));
    }
}
