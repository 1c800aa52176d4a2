//! The control laws, one file each, behind the [`Law`] trait, and the [`REGISTRY`] that maps a
//! [`ControlLaw`] name to its constructor.
//!
//! A law computes only its own torque: the [`crate::Controller`] around it owns everything
//! the laws share (the measured-state checks, the tracking error and r in [`shared`], the
//! environment torque τ̂_e it subtracts, saturation, actuator shaping and anti-windup, the
//! fault policy) and calls, each cycle, [`Law::torque`] and then, once the command is sent,
//! [`Law::learn`] with the anti-windup hold decided from what was sent.
//!
//! | file | law | τ (before −τ̂_e) |
//! |---|---|---|
//! | [`pd`] | `pd` | K_v r |
//! | [`pd_gravity`] | `pd-gravity` | K_v r + Ĝ(q) |
//! | [`computed_torque`] | `computed-torque` | M̂(q)(q̈_d + Λė + K_v M̂_d⁻¹ r) + Ĉ(q, q̇)q̇ + Ĝ(q) + F̂(q̇) |
//! | [`rbf`] | `rbf` | Ŵᵀ H(x) + K_v r − v, v = −(ε_n + b_d) sat(r/φ) (eq. 26, 28) |
//! | [`rbf_no_robust`] | `rbf-no-robust` | Ŵᵀ H(x) + K_v r |
//! | [`pid`] | `pid` | K_v r + K_i ∫r dt, K_i = κ Λ K_v, with anti-windup |
//!
//! # Adding a law
//! Write `laws/<name>.rs` with a type implementing [`Law`] and a
//! `pub const ENTRY: LawEntry`, add `pub mod <name>;` and `<name>::ENTRY` to [`REGISTRY`]
//! below, and give the law a name in `arm_interfaces::ControlLaw` (the wire and CLI name).
//!
//! Nothing a law does per cycle may allocate, lock or log.

// Joint-indexed loops over several vectors read like the equations.
#![allow(clippy::needless_range_loop)]

pub mod computed_torque;
pub mod pd;
pub mod pd_gravity;
pub mod pid;
pub mod rbf;
pub mod rbf_no_robust;
pub mod shaping;
pub mod shared;

use crate::config::ControllerConfig;
use crate::controller::MeasuredState;
use crate::network::RbfNetwork;
use arm_interfaces::{ControlLaw, Setpoint, Trajectory, MAX_JOINTS};
use arm_model::rnea::Terms;
use arm_model::{JointVector, Robot};
pub use shared::{Gains, Tracking};

/// What a law reads in one cycle.
#[derive(Debug, Clone, Copy)]
pub struct LawInput<'a> {
    /// Number of joints.
    pub n: usize,
    /// The state the law acts on (measured, or predicted with delay compensation).
    pub state: &'a MeasuredState,
    /// The setpoint for that state.
    pub sp: &'a Setpoint,
    /// e, ė and r of `state` against `sp`.
    pub track: &'a Tracking,
    /// The per-joint gains.
    pub gains: &'a Gains,
    /// The controller's nominal model.
    pub nominal: &'a Robot,
    /// The terms of the nominal model's inverse dynamics.
    pub terms: Terms,
}

/// A law's torque of one cycle (entries past n are ignored).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LawTorque {
    /// τ before the environment torque is subtracted and before saturation, N·m.
    pub tau: JointVector,
    /// The network's output Ŵᵀ H (zero for laws without one), N·m.
    pub network: JointVector,
}

/// One adaptation step, from what the last command saw and sent.
#[derive(Debug, Clone, Copy)]
pub struct LearnStep<'a> {
    /// Number of joints.
    pub n: usize,
    /// The tracking error of the commanded cycle.
    pub track: &'a Tracking,
    /// Joints that must not learn this step (anti-windup, see [`shared`]).
    pub hold: &'a [bool; MAX_JOINTS],
    /// The step, s.
    pub dt: f64,
    /// The per-joint gains.
    pub gains: &'a Gains,
}

/// What a law is built from.
#[derive(Debug, Clone, Copy)]
pub struct LawSetup<'a> {
    /// The validated configuration.
    pub cfg: &'a ControllerConfig,
    /// Number of joints.
    pub n: usize,
    /// Input scales of the network input x = [e, ė, q_d, q̇_d, q̈_d] (length 5n) before any
    /// trajectory is known.
    pub scale: &'a [f64],
    /// The |τ| limit per joint the controller saturates at, N·m (∞: none).
    pub torque_limit: &'a JointVector,
}

/// A control law: its torque for one cycle, and its learning step (if it learns).
pub trait Law: std::fmt::Debug + Send {
    /// The law's name.
    fn id(&self) -> ControlLaw;

    /// The law needs M̂ (the nominal mass-matrix diagonal) whatever the gain scaling.
    fn needs_inertia(&self) -> bool {
        false
    }

    /// A new trajectory was taken (start-up work, not per cycle): `scale` holds the input
    /// scales of x = [e, ė, q_d, q̇_d, q̈_d] for it (length 5n).
    fn prepare(&mut self, trajectory: &Trajectory, scale: &[f64]) {
        let _ = (trajectory, scale);
    }

    /// The law's torque for `input` into `out` (both arrays start at zero). Allocation-free.
    fn torque(&mut self, input: &LawInput<'_>, out: &mut LawTorque);

    /// One step of the law's adaptive or integral state. Allocation-free.
    fn learn(&mut self, step: &LearnStep<'_>) {
        let _ = step;
    }

    /// The setpoint the next [`Self::torque`] will most likely get (sampled at the next
    /// state's time before that state exists): work that depends on it alone can be done now,
    /// off the loop's critical path. A wrong guess costs only the time. Allocation-free.
    fn prepare_setpoint(&mut self, sp: &Setpoint, n: usize) {
        let _ = (sp, n);
    }

    /// Forgets what the law learned (Ŵ = 0, integral = 0).
    fn reset(&mut self) {}

    /// Takes the live-tunable parameters the law keeps of its own from `cfg` (already
    /// validated), keeping what it learned (live tuning, [`crate::controller::tuning`]).
    fn retune(&mut self, cfg: &ControllerConfig) {
        let _ = cfg;
    }

    /// The law's RBF network, if it has one.
    fn network(&self) -> Option<&RbfNetwork> {
        None
    }

    /// A boxed copy (for `Clone` of the controller).
    fn clone_box(&self) -> Box<dyn Law>;
}

impl Clone for Box<dyn Law> {
    fn clone(&self) -> Self {
        self.clone_box()
    }
}

/// A registered law: its name and its constructor.
#[derive(Debug, Clone, Copy)]
pub struct LawEntry {
    /// The law's name.
    pub law: ControlLaw,
    /// Builds the law (start-up, may allocate).
    pub build: fn(&LawSetup<'_>) -> Box<dyn Law>,
}

/// Every law the controller can run: one line per law.
pub const REGISTRY: &[LawEntry] = &[
    pd::ENTRY,
    pd_gravity::ENTRY,
    computed_torque::ENTRY,
    rbf::ENTRY,
    rbf_no_robust::ENTRY,
    pid::ENTRY,
];

/// Builds `law` from the [`REGISTRY`]; `None` if no file implements it.
pub fn build(law: ControlLaw, setup: &LawSetup<'_>) -> Option<Box<dyn Law>> {
    REGISTRY
        .iter()
        .find(|e| e.law == law)
        .map(|e| (e.build)(setup))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_selectable_law_is_registered_once_and_builds_itself() {
        let cfg = ControllerConfig::default();
        let scale = [1.0; 10];
        let limit = JointVector::from_element(f64::INFINITY);
        let setup = LawSetup {
            cfg: &cfg,
            n: 2,
            scale: &scale,
            torque_limit: &limit,
        };
        for law in ControlLaw::ALL {
            assert_eq!(REGISTRY.iter().filter(|e| e.law == law).count(), 1, "{law}");
            assert_eq!(build(law, &setup).expect("registered").id(), law);
        }
    }
}
