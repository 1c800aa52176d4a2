//! [`Scenario`]: a whole scenario file — top-level keys and the `[plant]`, `[controller]` and
//! `[planner]` tables as owned by their libraries — loaded, overridden, validated and resolved.
//!
//! Stages: [`Scenario::load`] parses (unknown keys refused everywhere), [`Scenario::set`]
//! applies `key=value` overrides (`law=pd`, `controller.robust.phi=0`, `mode=realtime`, …),
//! [`Scenario::validate`] loads the robot and the task and checks every table against them,
//! [`Scenario::resolve`] writes the resolved file every process of a run reads (absolute task
//! and robot paths, `[plant.initial] q_rad` = the task's first node + the offset).
//!
//! # Examples
//!
//! ```no_run
//! use arm_scenario::Scenario;
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let mut s = Scenario::load("launch/scenarios/paper.toml".as_ref())?;
//! s.set("law", "pd")?;
//! let checked = s.validate()?;
//! println!("{} joints, {} s of trajectory", checked.robot.n(), checked.plan.trajectory.duration_s());
//! std::fs::write("/tmp/resolved.toml", s.resolve()?)?;
//! # Ok(()) }
//! ```

// Errors name the file and field and are built once per run, never on a hot path.
#![allow(clippy::result_large_err)]

use arm_controller::ControllerConfig;
use arm_model::{FileLoadError, JointVector, Robot};
use arm_planner::{PlannerConfig, Task};
use arm_plant::PlantConfig;
pub use arm_runtime::scenario_file::Mode;
use arm_runtime::scenario_file::{RobotSpec, ScenarioFile, ScenarioValueError};
use std::path::{Path, PathBuf};

/// A scenario: what to run (robot, task, rate, mode) and every service's table.
#[derive(Debug, Clone)]
pub struct Scenario {
    /// Where it was loaded from (`None` for text).
    pub path: Option<PathBuf>,
    /// Folder that relative paths in the file are resolved from.
    pub base_dir: PathBuf,
    /// `name` (default: the file stem).
    pub name: String,
    /// `description`, free text.
    pub description: Option<String>,
    /// The true robot: a built-in name or a robot file (resolved against `base_dir`).
    pub robot: RobotSpec,
    /// The task file (resolved against `base_dir`), if named.
    pub task: Option<PathBuf>,
    /// The cabinet file (resolved against `base_dir`), if named.
    pub cabinet: Option<PathBuf>,
    /// Control rate, Hz.
    pub rate_hz: f64,
    /// Clock mode.
    pub mode: Mode,
    /// Time after the trajectory's end before the verdict, s.
    pub settle_s: f64,
    /// `[plant]`.
    pub plant: PlantConfig,
    /// `[controller]`.
    pub controller: ControllerConfig,
    /// `[planner]`.
    pub planner: PlannerConfig,
    /// The file as parsed plus overrides (keeps keys this crate does not interpret).
    file: ScenarioFile,
}

/// Why an override does not apply.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("override {key}={value}: {reason}")]
pub struct ScenarioOverrideError {
    /// The key as given.
    pub key: String,
    /// The value as given.
    pub value: String,
    /// Why.
    pub reason: String,
}

/// Why a scenario is not runnable. Each variant names the file and the field.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ScenarioValidateError {
    /// A top-level value is out of range.
    #[error(transparent)]
    Invalid(#[from] ScenarioValueError),
    /// No task file is named.
    #[error("{0}: no `task` given")]
    NoTask(String),
    /// The robot could not be loaded.
    #[error("{origin}: robot: {source}")]
    Robot {
        /// The scenario.
        origin: String,
        /// Why.
        source: FileLoadError,
    },
    /// The task could not be loaded.
    #[error("{origin}: task: {source}")]
    Task {
        /// The scenario.
        origin: String,
        /// Why.
        source: FileLoadError,
    },
    /// The task's robot and the scenario's robot have different joint counts.
    #[error("{origin}: the task plans for {task} joints, robot '{robot}' has {n}")]
    JointMismatch {
        /// The scenario.
        origin: String,
        /// Task joints.
        task: usize,
        /// Robot name.
        robot: String,
        /// Robot joints.
        n: usize,
    },
    /// The task cannot be planned.
    #[error("{origin}: task: {source}")]
    Plan {
        /// The scenario.
        origin: String,
        /// Why.
        source: arm_planner::PlanError,
    },
    /// `[plant]` is invalid.
    #[error("{origin}: {source}")]
    Plant {
        /// The scenario.
        origin: String,
        /// Why.
        source: arm_plant::PlantConfigError,
    },
    /// `[controller]` is invalid.
    #[error("{origin}: {source}")]
    Controller {
        /// The scenario.
        origin: String,
        /// Why.
        source: arm_controller::controller::ControllerCreateError,
    },
    /// `[planner]` is invalid.
    #[error("{origin}: {source}")]
    Planner {
        /// The scenario.
        origin: String,
        /// Why.
        source: arm_planner::PlannerConfigError,
    },
}

/// What [`Scenario::validate`] loaded: ready to run.
#[derive(Debug, Clone)]
pub struct Validated {
    /// The true robot's description (the plant adds its payload and scaling).
    pub robot: Robot,
    /// The task.
    pub task: Task,
    /// The planned trajectory (`id` 0, `start_ns` 0) and its report.
    pub plan: arm_planner::Plan,
    /// The plant's initial joint positions, rad.
    pub q0: JointVector,
    /// The absolute task path.
    pub task_path: PathBuf,
}

impl Scenario {
    /// Reads a scenario file.
    pub fn load(path: &Path) -> Result<Scenario, FileLoadError> {
        Scenario::from_file(ScenarioFile::load(path)?, true)
    }

    /// Parses scenario text; `origin` names it in errors, `base_dir` resolves relative paths.
    pub fn from_toml(text: &str, origin: &str, base_dir: &Path) -> Result<Scenario, FileLoadError> {
        Scenario::from_file(
            ScenarioFile::parse(text, Path::new(origin), base_dir)?,
            false,
        )
    }

    /// Reads every table of `file` into its library's type; `from_disk`: `file.path` is a file
    /// (its stem names an unnamed scenario).
    fn from_file(file: ScenarioFile, from_disk: bool) -> Result<Scenario, FileLoadError> {
        let name = file.name.clone().unwrap_or_else(|| {
            if from_disk {
                file.path
                    .file_stem()
                    .map(|n| n.to_string_lossy().to_string())
                    .unwrap_or_default()
            } else {
                String::new()
            }
        });
        Ok(Scenario {
            path: from_disk.then(|| file.path.clone()),
            base_dir: file.base_dir.clone(),
            name,
            description: file.description.clone(),
            robot: file.robot.clone(),
            task: file.task.clone(),
            cabinet: file.cabinet.clone(),
            rate_hz: file.rate_hz,
            mode: file.mode(),
            settle_s: file.settle_s,
            plant: file.section("plant")?,
            controller: file.section("controller")?,
            planner: file.section("planner")?,
            file,
        })
    }

    /// The name used in errors: the path, or the scenario's name.
    pub fn origin(&self) -> String {
        self.path
            .as_ref()
            .map(|p| p.display().to_string())
            .unwrap_or_else(|| self.name.clone())
    }

    /// Applies one override. Keys: the top-level ones (`robot`, `task`, `cabinet`, `rate_hz`,
    /// `mode`, `settle_s`, `name`), `law` (short for `controller.law`), and any dotted key of a
    /// table (`controller.robust.phi`, `plant.substeps`, `planner.lead_s`). The value is TOML; a
    /// bare word is taken as a string. A relative `task`, `cabinet` or robot path given here is
    /// relative to the current directory.
    pub fn set(&mut self, key: &str, value: &str) -> Result<(), ScenarioOverrideError> {
        let err = |reason: String| ScenarioOverrideError {
            key: key.to_string(),
            value: value.to_string(),
            reason,
        };
        let mut parsed: toml::Value = toml::from_str::<toml::Table>(&format!("v = {value}"))
            .ok()
            .and_then(|mut t| t.remove("v"))
            .unwrap_or_else(|| toml::Value::String(value.to_string()));
        let key_path = match key {
            "law" => "controller.law",
            k => k,
        };
        if matches!(key_path, "task" | "cabinet" | "robot") {
            if let toml::Value::String(s) = &parsed {
                let p = Path::new(s);
                let is_file = key_path != "robot" || s.contains('/') || s.ends_with(".toml");
                if is_file && p.is_relative() {
                    let abs = std::env::current_dir()
                        .map(|d| d.join(p))
                        .unwrap_or(p.into());
                    parsed = toml::Value::String(abs.display().to_string());
                }
            }
        }
        let mut doc = self.file.table().clone();
        let parts: Vec<&str> = key_path.split('.').collect();
        let mut table = &mut doc;
        for part in &parts[..parts.len() - 1] {
            let entry = table
                .entry(part.to_string())
                .or_insert_with(|| toml::Value::Table(toml::Table::new()));
            table = entry
                .as_table_mut()
                .ok_or_else(|| err(format!("'{part}' is not a table")))?;
        }
        table.insert(parts[parts.len() - 1].to_string(), parsed);
        let file = ScenarioFile::from_table(doc, &self.file.path, &self.base_dir)
            .map_err(|e| err(e.cause.to_string()))?;
        let mut next = Scenario::from_file(file, false).map_err(|e| err(e.cause.to_string()))?;
        next.path = self.path.clone();
        if next.name.is_empty() {
            next.name = self.name.clone();
        }
        *self = next;
        Ok(())
    }

    /// The robot as a built-in name or an absolute file path.
    pub fn robot_source(&self) -> String {
        self.robot.source()
    }

    /// The absolute task path, if a task is named.
    pub fn task_path(&self) -> Option<PathBuf> {
        self.task.clone()
    }

    /// Loads the robot and the task, plans it, and checks every table against them.
    pub fn validate(&self) -> Result<Validated, ScenarioValidateError> {
        let origin = self.origin();
        self.file.check_values()?;
        let robot = self
            .robot
            .load()
            .map_err(|source| ScenarioValidateError::Robot {
                origin: origin.clone(),
                source,
            })?;
        let task_path = self
            .task_path()
            .ok_or_else(|| ScenarioValidateError::NoTask(origin.clone()))?;
        let task = Task::load(&task_path).map_err(|source| ScenarioValidateError::Task {
            origin: origin.clone(),
            source,
        })?;
        if task.robot.n() != robot.n() {
            return Err(ScenarioValidateError::JointMismatch {
                origin,
                task: task.robot.n(),
                robot: robot.name.clone(),
                n: robot.n(),
            });
        }
        self.planner
            .validate()
            .map_err(|source| ScenarioValidateError::Planner {
                origin: origin.clone(),
                source,
            })?;
        let plant_err = |source| ScenarioValidateError::Plant {
            origin: origin.clone(),
            source,
        };
        self.plant.validate().map_err(plant_err)?;
        self.plant.validate_for(robot.n()).map_err(plant_err)?;
        let q0 = self.initial_q(&robot, &task).map_err(plant_err)?;
        arm_plant::Plant::new(&robot, &self.plant, q0).map_err(plant_err)?;
        arm_controller::Controller::new(&self.controller, &robot, self.rate_hz).map_err(
            |source| ScenarioValidateError::Controller {
                origin: origin.clone(),
                source,
            },
        )?;
        let plan = if self.planner.prepend_from_state {
            arm_planner::plan_from(&task, &q0)
        } else {
            arm_planner::plan(&task)
        }
        .map_err(|source| ScenarioValidateError::Plan {
            origin: origin.clone(),
            source,
        })?;
        Ok(Validated {
            robot,
            task,
            plan,
            q0,
            task_path,
        })
    }

    /// The plant's initial position: `[plant.initial] q_rad` if given, else the task's first
    /// node, plus `offset_rad`.
    fn initial_q(
        &self,
        robot: &Robot,
        task: &Task,
    ) -> Result<JointVector, arm_plant::PlantConfigError> {
        let n = robot.n();
        let first = task.nodes[0].q;
        let base: Vec<f64> = match &self.plant.initial.q_rad {
            Some(q) => q.clone(),
            None => first.as_slice()[..n].to_vec(),
        };
        self.plant.initial.resolve(n, Some(&base))
    }

    /// Validates, then returns the resolved scenario as TOML: absolute `task` (and robot file)
    /// paths, `[plant.initial] q_rad` = resolved initial position (no `offset_rad`), every
    /// override applied and every table written out in full.
    pub fn resolve(&self) -> Result<String, ScenarioValidateError> {
        Ok(self.resolve_validated(&self.validate()?))
    }

    /// [`Self::resolve`] with what [`Self::validate`] already gave.
    pub fn resolve_validated(&self, v: &Validated) -> String {
        let mut doc = self.file.table().clone();
        doc.insert("name".into(), toml::Value::String(self.name.clone()));
        doc.insert("robot".into(), toml::Value::String(self.robot_source()));
        doc.insert(
            "task".into(),
            toml::Value::String(v.task_path.display().to_string()),
        );
        if let Some(c) = &self.cabinet {
            doc.insert(
                "cabinet".into(),
                toml::Value::String(c.display().to_string()),
            );
        }
        doc.insert("rate_hz".into(), toml::Value::Float(self.rate_hz));
        doc.insert("mode".into(), toml::Value::String(self.mode.name().into()));
        doc.insert("settle_s".into(), toml::Value::Float(self.settle_s));
        let mut plant = self.plant.clone();
        plant.initial.q_rad = Some(v.q0.as_slice()[..v.robot.n()].to_vec());
        plant.initial.offset_rad = None;
        if let Ok(t) = toml::Value::try_from(&plant) {
            doc.insert("plant".into(), t);
        }
        if let Ok(t) = toml::Value::try_from(&self.controller) {
            doc.insert("controller".into(), t);
        }
        toml::to_string(&doc).expect("a TOML table always serialises")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sut(text: &str) -> Result<Scenario, FileLoadError> {
        Scenario::from_toml(text, "test.toml", Path::new("/tmp"))
    }

    #[test]
    fn defaults_fill_every_missing_key() {
        let s = sut("").unwrap();
        assert_eq!(
            (s.robot.source().as_str(), s.rate_hz, s.mode, s.settle_s),
            ("paper6", 1000.0, Mode::Lockstep, 0.5)
        );
        assert_eq!(s.controller, ControllerConfig::default());
    }

    #[test]
    fn unknown_keys_are_refused_at_every_level() {
        for text in [
            "rate = 5",
            "[controller]\nlamda = 1",
            "[plant]\nsubstep = 1",
            "[planner]\nlead = 1",
        ] {
            let err = sut(text).unwrap_err().to_string();
            let key = text
                .rsplit(['\n', '['])
                .next()
                .unwrap()
                .split(' ')
                .next()
                .unwrap();
            assert!(err.contains(key), "{text}: {err}");
        }
    }

    #[test]
    fn overrides_reach_every_table_and_refuse_unknown_keys() {
        let mut s = sut("[controller]\nlambda = 20.0\n").unwrap();
        s.set("law", "pd").unwrap();
        s.set("controller.robust.phi", "0").unwrap();
        s.set("mode", "realtime").unwrap();
        s.set("plant.substeps", "2").unwrap();
        s.set("planner.lead_s", "0.0").unwrap();
        s.set("rate_hz", "500").unwrap();
        assert_eq!(s.controller.law, arm_interfaces::ControlLaw::Pd);
        assert_eq!(s.controller.lambda.get(0), 20.0);
        assert_eq!(s.controller.robust.phi, 0.0);
        assert_eq!(s.mode, Mode::Realtime);
        assert_eq!(s.plant.substeps, 2);
        assert_eq!(s.planner.lead_s, 0.0);
        assert_eq!(s.rate_hz, 500.0);
        let err = s.set("controller.nope", "1").unwrap_err();
        assert!(err.to_string().contains("nope"), "{err}");
        let err = s.set("mode", "fast").unwrap_err();
        assert!(err.to_string().contains("fast"), "{err}");
        // a refused override leaves the scenario as it was
        assert_eq!(s.mode, Mode::Realtime);
    }
}
