//! # arm-controller: the paper's adaptive robust RBF law and its baselines
//!
//! A pure library (no IPC) plus the thin `arm-controller` process ([`service`]):
//!
//! - [`config`]: [`ControllerConfig`], the scenario's `[controller]` table (serde, defaults,
//!   `validate()`, `key=value` overrides).
//! - [`controller`]: [`Controller`], every law behind one interface —
//!   [`Controller::update`]`(&MeasuredState, &Setpoint) -> ControlOutput` — with torque
//!   saturation, adaptation anti-windup and a fault policy for what the law learned.
//! - [`laws`]: the [`laws::Law`] trait, one file per law (`pd`, `pd-gravity`,
//!   `computed-torque` with the nominal model, `rbf` (eqs. 17–30), `rbf-no-robust`), the
//!   parts they share ([`laws::shared`]: e, ė, r, saturation, anti-windup) and the
//!   [`laws::REGISTRY`]: a new law is one file and one registration line.
//! - [`network`]: [`network::RbfNetwork`], the Gaussian network and its exactly integrated
//!   adaptive law.
//! - [`estimator`]: the implementable environment-torque estimator (eqs. 8–11).
//! - [`service`]: the process shell (iceoryx2 ports, stale-state watchdog, diagnostics);
//!   [`live`]: its live-tuning server (the rules are in [`controller::tuning`]).
//!
//! ## The default network (and why)
//! m nodes with centres on the planned trajectory: the scaled [0, 0, q_d, q̇_d, q̈_d] every
//! 0.5 s (23 nodes for the 11 s paper task), σ = 1.5 in scaled units; inputs scaled by e: 0.05
//! rad, ė: 0.5 rad/s, q_d, q̇_d, q̈_d: their peak |value| along the path. The network then acts
//! as a smooth, time-localised model of f(x) along the path, which is where it is needed; a
//! generic grid of 7 centres on the diagonal of [−1, 1]^(5n) is used before a trajectory is
//! known (or with `rbf.centres = "grid"`). A 6-joint cycle is 23 × 30 distances, 23 `exp`
//! and a 23 × 6 product and update: about a microsecond.
//!
//! # Examples
//!
//! ```no_run
//! use arm_controller::{Controller, ControllerConfig, MeasuredState};
//! use arm_interfaces::ControlLaw;
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let robot = arm_model::Robot::builtin("planar2")?;
//! let mut cfg = ControllerConfig::default();
//! cfg.law = ControlLaw::ComputedTorque;
//! let mut sut = Controller::new(&cfg, &robot, 1000.0)?;
//! let hold = arm_interfaces::Trajectory::empty(2).sample_at(0.0);
//! let out = sut.update(&MeasuredState::at_rest(0.0, &robot), &hold)?;
//! assert!(out.tau.iter().all(|t| t.is_finite()));
//! # Ok(()) }
//! ```
#![warn(missing_docs)]

pub mod config;
pub mod controller;
pub mod estimator;
pub mod laws;
pub mod live;
pub mod network;
pub mod service;

pub use config::{ControllerConfig, ControllerConfigError, JointGains};
pub use controller::{
    ControlOutput, ControlUpdateError, Controller, ControllerCreateError, MeasuredState,
};
