//! Delay compensation: a command computed from the state at cycle k takes effect at k + d. The
//! controller therefore computes its law at a prediction of the state at k + d instead of the
//! measured one (a model-based Smith predictor).
//!
//! Method: the torques that act on the arm during cycles k … k+d−1 are the d commands already
//! sent (computed at k−d … k−1; zero for those not sent yet: the drive starts at zero torque).
//! Starting from the measured (q, q̇), each of those cycles is integrated with the nominal
//! model's forward dynamics q̈ = M̂⁻¹(τ + τ_e − Ĉq̇ − Ĝ − F̂) (τ_e the measured environment
//! torque, held), the torque held over the cycle (as a drive holds it) and the acceleration
//! held too: q ← q + q̇ T + ½ q̈ T², q̇ ← q̇ + q̈ T. This is exact for a double integrator and
//! costs d forward-dynamics calls per cycle. The caller samples the setpoint at t + d T
//! ([`super::Controller::lookahead_s`]). Allocation-free.

use super::MeasuredState;
use arm_interfaces::actuator::MAX_DELAY_CYCLES;
use arm_interfaces::MAX_JOINTS;
use arm_model::rnea::Terms;
use arm_model::{JointVector, Robot};

const RING: usize = MAX_DELAY_CYCLES as usize;

/// The last d commands sent and the prediction d cycles ahead.
#[derive(Debug, Clone)]
pub struct DelayPredictor {
    d: usize,
    /// The last d commands, oldest at `next` (circular, length d used).
    ring: [[f64; MAX_JOINTS]; RING],
    next: usize,
}

impl DelayPredictor {
    /// A predictor over `d` cycles (1..=[`MAX_DELAY_CYCLES`]); no command sent yet.
    pub fn new(d: usize) -> Self {
        assert!(
            (1..=RING).contains(&d),
            "delay {d} cycles out of 1..={RING}"
        );
        DelayPredictor {
            d,
            ring: [[0.0; MAX_JOINTS]; RING],
            next: 0,
        }
    }

    /// The delay, cycles.
    pub fn cycles(&self) -> usize {
        self.d
    }

    /// Records the command just sent (it acts d cycles from now).
    #[inline]
    pub fn push(&mut self, tau: &JointVector) {
        let slot = &mut self.ring[self.next];
        slot.copy_from_slice(&tau.as_slice()[..MAX_JOINTS]);
        self.next = (self.next + 1) % self.d;
    }

    /// The state d cycles of `dt` seconds after `state`, under the commands already sent and
    /// the nominal model `nominal` (with `terms`), for the first `n` joints.
    #[inline]
    pub fn predict(
        &self,
        state: &MeasuredState,
        nominal: &Robot,
        terms: Terms,
        dt: f64,
        n: usize,
    ) -> MeasuredState {
        let mut s = *state;
        let mut tau = JointVector::zeros();
        for j in 0..self.d {
            let cmd = &self.ring[(self.next + j) % self.d];
            for i in 0..n {
                tau[i] = cmd[i] + state.tau_env[i];
            }
            let qdd = arm_model::dynamics::forward_dynamics(nominal, &s.q, &s.qd, &tau, terms);
            for i in 0..n {
                s.q[i] += s.qd[i] * dt + 0.5 * qdd[i] * dt * dt;
                s.qd[i] += qdd[i] * dt;
            }
        }
        s.t = state.t + self.d as f64 * dt;
        s
    }
}
