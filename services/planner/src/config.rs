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
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ScenarioReadError {
    /// The file could not be read.
    #[error("cannot read scenario file '{path}': {reason}")]
    Io {
        /// The path.
        path: String,
        /// The OS's reason.
        reason: String,
    },
    /// Malformed TOML, or a key of the wrong type.
    #[error("{path}: {reason}")]
    Syntax {
        /// The path.
        path: String,
        /// The parser's message.
        reason: String,
    },
    /// A `[planner]` value out of range.
    #[error("{path}: {source}")]
    Config {
        /// The path.
        path: String,
        /// What is wrong.
        source: PlannerConfigError,
    },
    /// `settle_s` is negative or not finite.
    #[error("{path}: settle_s = {value} (must be a finite value ≥ 0 s)")]
    BadSettle {
        /// The path.
        path: String,
        /// The value.
        value: f64,
    },
}

/// What the planner process takes from a scenario: the task (resolved relative to the
/// scenario file), the true robot's name, the settle time and the `[planner]` table.
#[derive(Debug, Clone, PartialEq)]
pub struct PlannerSettings {
    /// The task file, if the scenario names one.
    pub task: Option<PathBuf>,
    /// The scenario's (true) robot, a built-in name or a path resolved like `task`.
    pub robot: Option<String>,
    /// Time after the trajectory's end before the verdict, s (default 0.5).
    pub settle_s: f64,
    /// The `[planner]` table.
    pub planner: PlannerConfig,
}

impl Default for PlannerSettings {
    fn default() -> Self {
        PlannerSettings {
            task: None,
            robot: None,
            settle_s: 0.5,
            planner: PlannerConfig::default(),
        }
    }
}

#[derive(Deserialize)]
struct ScenarioView {
    task: Option<String>,
    robot: Option<String>,
    settle_s: Option<f64>,
    planner: Option<PlannerConfig>,
}

impl PlannerSettings {
    /// Reads the planner's keys from a scenario file, ignoring every other key and table.
    pub fn from_scenario(path: &Path) -> Result<Self, ScenarioReadError> {
        let p = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| ScenarioReadError::Io {
            path: p.clone(),
            reason: e.to_string(),
        })?;
        let base = path.parent().unwrap_or(Path::new("."));
        Self::from_toml(&text, &p, base)
    }

    /// Same as [`Self::from_scenario`] on text; `base_dir` resolves relative paths.
    pub fn from_toml(text: &str, origin: &str, base_dir: &Path) -> Result<Self, ScenarioReadError> {
        let view: ScenarioView = toml::from_str(text).map_err(|e| ScenarioReadError::Syntax {
            path: origin.into(),
            reason: e.to_string().trim_end().to_string(),
        })?;
        let planner = view.planner.unwrap_or_default();
        planner
            .validate()
            .map_err(|source| ScenarioReadError::Config {
                path: origin.into(),
                source,
            })?;
        let settle_s = view.settle_s.unwrap_or(0.5);
        if !(settle_s.is_finite() && settle_s >= 0.0) {
            return Err(ScenarioReadError::BadSettle {
                path: origin.into(),
                value: settle_s,
            });
        }
        let resolve = |s: &str| {
            let p = Path::new(s);
            if p.is_absolute() {
                p.to_path_buf()
            } else {
                base_dir.join(p)
            }
        };
        Ok(PlannerSettings {
            task: view.task.as_deref().map(resolve),
            robot: view.robot.map(|r| {
                if arm_model::Robot::BUILTINS.contains(&r.as_str()) {
                    r
                } else {
                    resolve(&r).display().to_string()
                }
            }),
            settle_s,
            planner,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_documented_values() {
        let c = PlannerConfig::default();
        assert!(c.validate().is_ok());
        assert_eq!((c.lead_s, c.tolerance_mm, c.status_hz), (0.1, 1.0, 20.0));
        assert!(!c.prepend_from_state);
    }

    #[test]
    fn scenario_keys_are_read_and_other_tables_ignored() {
        let s = PlannerSettings::from_toml(
            "name = \"x\"\ntask = \"t.toml\"\nrobot = \"paper6\"\nsettle_s = 0.25\nrate_hz = 1000\n\
             [plant]\nwhatever = 1\n[planner]\nlead_s = 0.2\n",
            "s.toml",
            Path::new("/base"),
        )
        .unwrap();
        assert_eq!(s.task, Some(PathBuf::from("/base/t.toml")));
        assert_eq!(s.robot.as_deref(), Some("paper6"));
        assert_eq!(s.settle_s, 0.25);
        assert_eq!(s.planner.lead_s, 0.2);
    }

    #[test]
    fn unknown_planner_key_and_bad_value_are_refused_by_name() {
        let e = PlannerSettings::from_toml("[planner]\nlead = 1\n", "s.toml", Path::new("."))
            .unwrap_err();
        assert!(e.to_string().contains("lead"), "{e}");
        let e = PlannerSettings::from_toml("[planner]\nstatus_hz = 0\n", "s.toml", Path::new("."))
            .unwrap_err();
        assert!(e.to_string().contains("status_hz = 0"), "{e}");
    }
}
