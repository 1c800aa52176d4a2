//! # arm-scenario: scenario files and the deterministic in-process run
//!
//! A scenario (TOML, `launch/scenarios/*.toml`) is the unit users run and compare: the true
//! robot, the task, the rate and clock mode, and one table per service (`[plant]`,
//! `[controller]`, `[planner]`, each owned by its library). This crate
//! - loads, overrides, validates and resolves it ([`Scenario`], [`mod@scenario`]);
//! - runs it in one process, deterministically, with the planner, controller and plant
//!   libraries in lockstep ([`run_in_process`] → [`RunLog`], metrics from `arm-analysis`).
//!
//! # Examples
//!
//! ```no_run
//! use arm_scenario::{run_in_process, Scenario};
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let mut s = Scenario::load("launch/scenarios/paper.toml".as_ref())?;
//! s.set("law", "pd")?;
//! let run = run_in_process(&s)?;
//! let m = run.metrics();
//! println!("approach {:?} s, steady-state max |e| {:.2e} rad", m.approach_time_s, m.steady_state_max_error_rad);
//! # Ok(()) }
//! ```
#![warn(missing_docs)]

pub mod run;
pub mod scenario;

pub use run::{metrics_table, run_in_process, run_validated, RunLog, ScenarioRunError};
pub use scenario::{Mode, Scenario, ScenarioOverrideError, ScenarioValidateError, Validated};
