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
//!
//! Model-error correction (`delay_correction` = g, 0 = off): the nominal model is wrong (the
//! paper scenario's is 0.8× with no payload), so the predicted velocity drifts by the
//! acceleration error times d T, which the law reads as error in r. Each cycle the first
//! predicted step is kept and compared with the next measurement; the velocity innovation
//! integrates into an acceleration bias b ← b + g (q̇_meas − q̇_pred) / T (an integrating
//! observer, time constant T/g) that is added to q̈ in every predicted step. A cycle whose
//! measurement is not one period after the last one skips the update.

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
    gain: f64,
    /// Acceleration bias added to the model in every predicted step, rad/s².
    bias: JointVector,
    /// The first predicted step of the last prediction: (its time, s; its q̇, rad/s).
    expected: Option<(f64, JointVector)>,
}

impl DelayPredictor {
    /// A predictor over `d` cycles (1..=[`MAX_DELAY_CYCLES`]) with model-error correction
    /// gain `gain` (0: none); no command sent yet.
    pub fn new(d: usize, gain: f64) -> Self {
        assert!(
            (1..=RING).contains(&d),
            "delay {d} cycles out of 1..={RING}"
        );
        DelayPredictor {
            d,
            ring: [[0.0; MAX_JOINTS]; RING],
            next: 0,
            gain,
            bias: JointVector::zeros(),
            expected: None,
        }
    }

    /// Updates the acceleration bias from the measured `state` against the last prediction's
    /// first step (cycle `dt`, s; first `n` joints).
    #[inline]
    pub fn observe(&mut self, state: &MeasuredState, dt: f64, n: usize) {
        if let Some((t, qd)) = self.expected.take() {
            if self.gain > 0.0 && (state.t - t).abs() < 0.5 * dt {
                for i in 0..n {
                    self.bias[i] += self.gain * (state.qd[i] - qd[i]) / dt;
                }
            }
        }
    }

    /// The acceleration bias of the model-error correction, rad/s².
    pub fn bias(&self) -> &JointVector {
        &self.bias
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
        &mut self,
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
            let mut qdd = arm_model::dynamics::forward_dynamics(nominal, &s.q, &s.qd, &tau, terms);
            for i in 0..n {
                qdd[i] += self.bias[i];
                s.q[i] += s.qd[i] * dt + 0.5 * qdd[i] * dt * dt;
                s.qd[i] += qdd[i] * dt;
            }
            if j == 0 {
                self.expected = Some((state.t + dt, s.qd));
            }
        }
        s.t = state.t + self.d as f64 * dt;
        s
    }
}
