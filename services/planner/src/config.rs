//! [`PlannerConfig`]: the `[planner]` table of a scenario file, and the few top-level scenario
//! keys the planner process reads ([`PlannerSettings`]).
//!
//! # Examples
//!
//! ```toml
//! task = "../tasks/paper-table2.toml"   # relative to the scenario file
//! robot = "paper6"
//! settle_s = 0.5
//!
//! [planner]
//! lead_s = 0.1
//! tolerance_mm = 1.0
//! joint_tolerance_rad = 0.01
//! prepend_from_state = false
//! status_hz = 20.0
//! ```

use arm_model::FileLoadError;
use arm_runtime::scenario_file::{RobotSpec, ScenarioFile, ScenarioValueError, DEFAULT_SETTLE_S};
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// Settings of the planner process (`[planner]` in a scenario). Every key is optional.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlannerConfig {
    /// Time from the state the plan is made on to the trajectory's start, s (default 0.1).
    pub lead_s: f64,
    /// End-effector position tolerance of the final verdict, mm (default 1.0).
    pub tolerance_mm: f64,
    /// Joint tolerance of the final verdict (largest |q_d − q|), rad (default 0.01).
    pub joint_tolerance_rad: f64,
    /// Prepend a segment from the measured state to the first node (default false: the
    /// trajectory starts at the first node, wherever the arm is).
    pub prepend_from_state: bool,
    /// Rate of the progress reports, per second of plant time (default 20).
    pub status_hz: f64,
    /// How long to wait for the first joint state, and after publishing for the next one (the
    /// lockstep loop starts when the controller has the trajectory), s of wall time (default 10).
    pub state_timeout_s: f64,
    /// Joint state silent this long while tracking → verdict failed, s of wall time (default 1).
    pub stale_after_s: f64,
}

impl Default for PlannerConfig {
    fn default() -> Self {
        PlannerConfig {
            lead_s: 0.1,
            tolerance_mm: 1.0,
            joint_tolerance_rad: 0.01,
            prepend_from_state: false,
            status_hz: 20.0,
            state_timeout_s: 10.0,
            stale_after_s: 1.0,
        }
    }
}

/// A `[planner]` value out of range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("[planner] {field} = {value}: {reason}")]
pub struct PlannerConfigError {
    /// The key.
    pub field: &'static str,
    /// The value.
    pub value: f64,
    /// The allowed range.
    pub reason: &'static str,
}

impl PlannerConfig {
    /// Checks every value; the error names the key and quotes the value.
    pub fn validate(&self) -> Result<(), PlannerConfigError> {
        let checks: [(&'static str, f64, bool, &'static str); 6] = [
            (
                "lead_s",
                self.lead_s,
                self.lead_s >= 0.0 && self.lead_s <= 60.0,
                "must be in [0, 60] s",
            ),
            (
                "tolerance_mm",
                self.tolerance_mm,
                self.tolerance_mm > 0.0,
                "must be > 0 mm",
            ),
            (
                "joint_tolerance_rad",
                self.joint_tolerance_rad,
                self.joint_tolerance_rad > 0.0,
                "must be > 0 rad",
            ),
            (
                "status_hz",
                self.status_hz,
                self.status_hz > 0.0 && self.status_hz <= 1000.0,
                "must be in (0, 1000] Hz",
            ),
            (
                "state_timeout_s",
                self.state_timeout_s,
                self.state_timeout_s > 0.0,
                "must be > 0 s",
            ),
            (
                "stale_after_s",
                self.stale_after_s,
                self.stale_after_s > 0.0,
                "must be > 0 s",
            ),
        ];
        for (field, value, ok, reason) in checks {
            if !(value.is_finite() && ok) {
                return Err(PlannerConfigError {
                    field,
                    value,
                    reason,
                });
            }
        }
        Ok(())
    }

    /// The end-effector tolerance in m.
    pub fn tolerance_m(&self) -> f64 {
        self.tolerance_mm * 1e-3
    }
}

/// Why the scenario file could not give the planner its settings.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ScenarioReadError {
    /// The file could not be read or parsed, or `[planner]` has an unknown key or a wrong type.
    #[error(transparent)]
    File(#[from] FileLoadError),
    /// A `[planner]` value out of range.
    #[error("{path}: {source}")]
    Config {
        /// The path.
        path: String,
        /// What is wrong.
        source: PlannerConfigError,
    },
    /// A top-level value (`settle_s`, `rate_hz`) out of range.
    #[error(transparent)]
    Value(#[from] ScenarioValueError),
}

/// What the planner process takes from a scenario: the task and the true robot (resolved
/// relative to the scenario file), the settle time and the `[planner]` table.
#[derive(Debug, Clone, PartialEq)]
pub struct PlannerSettings {
    /// The task file, if the scenario names one.
    pub task: Option<PathBuf>,
    /// The scenario's (true) robot; `None` without a scenario.
    pub robot: Option<RobotSpec>,
    /// Time after the trajectory's end before the verdict, s.
    pub settle_s: f64,
    /// The `[planner]` table.
    pub planner: PlannerConfig,
}

impl Default for PlannerSettings {
    fn default() -> Self {
        PlannerSettings {
            task: None,
            robot: None,
            settle_s: DEFAULT_SETTLE_S,
            planner: PlannerConfig::default(),
        }
    }
}

impl PlannerSettings {
    /// Reads the planner's keys from a scenario file.
    pub fn from_scenario(path: &Path) -> Result<Self, ScenarioReadError> {
        Self::from_file(&ScenarioFile::load(path)?)
    }

    /// Takes the planner's keys from a parsed scenario file and validates them.
    pub fn from_file(file: &ScenarioFile) -> Result<Self, ScenarioReadError> {
        let planner: PlannerConfig = file.section("planner")?;
        planner
            .validate()
            .map_err(|source| ScenarioReadError::Config {
                path: file.path.display().to_string(),
                source,
            })?;
        file.check_values()?;
        Ok(PlannerSettings {
            task: file.task.clone(),
            robot: Some(file.robot.clone()),
            settle_s: file.settle_s,
            planner,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn from_toml(text: &str, base: &Path) -> Result<PlannerSettings, ScenarioReadError> {
        PlannerSettings::from_file(&ScenarioFile::parse(text, Path::new("s.toml"), base)?)
    }

    #[test]
    fn defaults_are_valid_and_documented_values() {
        let c = PlannerConfig::default();
        assert!(c.validate().is_ok());
        assert_eq!((c.lead_s, c.tolerance_mm, c.status_hz), (0.1, 1.0, 20.0));
        assert!(!c.prepend_from_state);
    }

    #[test]
    fn scenario_keys_are_read_and_other_tables_ignored() {
        let s = from_toml(
            "name = \"x\"\ntask = \"t.toml\"\nrobot = \"paper6\"\nsettle_s = 0.25\nrate_hz = 1000\n\
             [plant]\nwhatever = 1\n[planner]\nlead_s = 0.2\n",
            Path::new("/base"),
        )
        .unwrap();
        assert_eq!(s.task, Some(PathBuf::from("/base/t.toml")));
        assert_eq!(s.robot, Some(RobotSpec::Builtin("paper6".into())));
        assert_eq!(s.settle_s, 0.25);
        assert_eq!(s.planner.lead_s, 0.2);
    }

    #[test]
    fn unknown_planner_key_and_bad_value_are_refused_by_name() {
        let e = from_toml("[planner]\nlead = 1\n", Path::new(".")).unwrap_err();
        assert!(e.to_string().contains("lead"), "{e}");
        let e = from_toml("[planner]\nstatus_hz = 0\n", Path::new(".")).unwrap_err();
        assert!(e.to_string().contains("status_hz = 0"), "{e}");
        let e = from_toml("settle_s = -1\n", Path::new(".")).unwrap_err();
        assert!(e.to_string().contains("settle_s = -1"), "{e}");
    }
}
