//! # arm-planner: task files, inverse kinematics and multi-segment quintic trajectories
//!
//! The first stage of the paper's architecture (eqs. 12–14), as a pure library, plus the
//! third stage (did the end effector get there?) as a pure [`Monitor`]; the `arm-planner`
//! binary ([`service`]) only wires them to iceoryx2.
//!
//! - [`task`]: task files (TOML) → a validated [`Task`]: robot, nodes in joint space or
//!   Cartesian (solved by IK with branch continuity), durations. [`TaskLoadError`].
//! - [`quintic`]: eq. 14, the interior-node rule ([`InteriorRule`]), exact extremes.
//! - [`mod@plan`]: [`plan()`] / [`plan_from`] → a [`Plan`]: the wire [`arm_interfaces::Trajectory`] and a
//!   [`PlanReport`] (durations, stretching, peaks). [`PlanError`].
//! - [`config`]: [`PlannerConfig`], the scenario's `[planner]` table.
//! - [`monitor`]: progress reports and the verdict from measured states.
//!
//! # Examples
//!
//! ```no_run
//! use arm_planner::{plan, Task};
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let task = Task::load("launch/tasks/paper-table2.toml".as_ref())?;
//! let p = plan(&task)?;
//! println!("{}", p.report);
//! let mid = p.trajectory.sample_at(0.5 * p.trajectory.duration_s());
//! println!("q1 at mid-path: {:.4} rad", mid.q[0]);
//! # Ok(()) }
//! ```
#![warn(missing_docs)]

pub mod config;
pub mod monitor;
pub mod plan;
pub mod quintic;
pub mod service;
pub mod task;

pub use arm_interfaces::MAX_SEGMENTS;
pub use config::{PlannerConfig, PlannerConfigError, PlannerSettings, ScenarioReadError};
pub use monitor::{Monitor, Observation};
pub use plan::{
    plan, plan_from, plan_paths, DurationSource, PathLimits, Plan, PlanError, PlanReport,
    SegmentReport,
};
pub use quintic::InteriorRule;
pub use task::{Task, TaskLoadError, TaskNode};
