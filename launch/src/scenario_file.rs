//! The scenario as the supervisor handles it: the command-line overrides applied, validated as a
//! whole by `arm-scenario` (every table, the robot, the task, the plan) and written, resolved,
//! into the run directory, where every process reads it.

use crate::CliError;
use arm_interfaces::ControlLaw;
use arm_scenario::{Mode, Scenario};
use std::path::{Path, PathBuf};

/// Command-line overrides of scenario fields.
#[derive(Debug, Clone, Default)]
pub struct Overrides {
    /// `task` (a path, relative to the working directory).
    pub task: Option<PathBuf>,
    /// `robot` (a built-in name or a path).
    pub robot: Option<String>,
    /// `[controller] law`.
    pub law: Option<ControlLaw>,
    /// `mode`.
    pub mode: Option<Mode>,
    /// `[controller] actuator`: the cabinet's actuator description, used when the scenario
    /// gives none (the controller then shapes its torque within the drives' limits).
    pub actuator: Option<arm_interfaces::actuator::ActuatorLimits>,
}

/// A validated scenario with its overrides applied, ready to be written.
#[derive(Debug, Clone)]
pub struct Draft {
    /// The scenario's name.
    pub name: String,
    /// The law that will run.
    pub law: ControlLaw,
    /// The mode.
    pub mode: Mode,
    /// The true robot (name or absolute path).
    pub robot: String,
    /// The resolved scenario as TOML.
    pub resolved: String,
    /// The run's simulated end, s: the planned trajectory's end (after `planner.lead_s`) plus
    /// `settle_s`, the state the planner gives its verdict on; `inf` when the planner prepends
    /// a segment from the measured state (its length is known only at run time).
    pub end_s: f64,
}

/// Loads `path`, applies `overrides`, validates and resolves the whole scenario.
pub fn load_with_overrides(path: &Path, overrides: &Overrides) -> Result<Draft, CliError> {
    let bad = |msg: String| CliError::BadInput(msg);
    let mut s = Scenario::load(path).map_err(|e| bad(e.to_string()))?;
    let mut set = |key: &str, value: String| s.set(key, &value).map_err(|e| bad(e.to_string()));
    if let Some(t) = &overrides.task {
        if !t.is_file() {
            return Err(bad(format!("task file '{}' not found", t.display())));
        }
        set("task", t.display().to_string())?;
    }
    if let Some(r) = &overrides.robot {
        set("robot", r.clone())?;
    }
    if let Some(l) = overrides.law {
        set("law", l.name().to_string())?;
    }
    if let Some(m) = overrides.mode {
        set("mode", m.name().to_string())?;
    }
    if let Some(a) = overrides.actuator {
        if s.controller.actuator == arm_interfaces::actuator::ActuatorLimits::default() {
            s.controller.actuator = a;
        }
    }
    let planned = s.validate().map_err(|e| bad(e.to_string()))?;
    let resolved = s.resolve_validated(&planned);
    let end_s = if s.planner.prepend_from_state {
        f64::INFINITY
    } else {
        s.planner.lead_s + planned.plan.trajectory.end_ns() as f64 * 1e-9 + s.settle_s
    };
    Ok(Draft {
        name: s.name.clone(),
        law: s.controller.law,
        mode: s.mode,
        robot: s.robot_source(),
        resolved,
        end_s,
    })
}

/// Parses a `--mode` value (`lockstep` or `realtime`).
pub fn parse_mode(s: &str) -> Result<Mode, String> {
    s.parse()
}

impl Draft {
    /// Writes the resolved scenario to `path`.
    pub fn write_resolved(&self, path: &Path) -> Result<(), CliError> {
        std::fs::write(path, &self.resolved).map_err(|e| CliError::output("write", path, e))
    }
}
