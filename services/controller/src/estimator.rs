//! [`TauEnvEstimator`]: the paper's environment-torque network (eqs. 8–11) in a form that can
//! be computed.
//!
//! Eq. 10 (Ŵ̇_e = K_e F_e W̃_e) needs the unknown W̃_e. The implementable form adapts on the
//! measured τ_e instead: Ŵ̇_e = K_e F_e H_e(x_e) (τ_e − Ŵ_eᵀ H_e(x_e))ᵀ, a least-mean-squares
//! fit of τ_e over x_e = [q, q̇, q̈_d] (3n inputs, scaled like the control network's
//! [q_d, q̇_d, q̈_d]). The law then subtracts the smooth estimate Ŵ_eᵀ H_e in place of the raw
//! measurement (`tau_env.source = "estimator"`). Allocation-free after construction.

use crate::config::TauEnvConfig;
use crate::network::RbfNetwork;
use arm_interfaces::{Setpoint, MAX_JOINTS};
use arm_model::JointVector;

/// An RBF estimate of the environment torque, trained online on its measurement.
#[derive(Debug, Clone)]
pub struct TauEnvEstimator {
    n: usize,
    net: RbfNetwork,
    x: Vec<f64>,
    gain: f64,
    last: [f64; MAX_JOINTS],
}

impl TauEnvEstimator {
    /// An estimator for `n` joints with the grid, width and learning rate of `cfg`.
    pub fn new(n: usize, cfg: &TauEnvConfig) -> Self {
        let mut scale = vec![1.0; 3 * n];
        scale[..n].fill(std::f64::consts::PI);
        let mut net = RbfNetwork::new(3 * n, n, cfg.nodes, cfg.sigma, &scale);
        net.set_grid(cfg.nodes);
        TauEnvEstimator {
            n,
            net,
            x: vec![0.0; 3 * n],
            gain: cfg.gain,
            last: [0.0; MAX_JOINTS],
        }
    }

    /// Takes the scales of q_d, q̇_d, q̈_d from the control network's scale vector (length 5n).
    pub fn set_scale(&mut self, control_scale: &[f64]) {
        let n = self.n;
        let mut s = [0.0; 3 * MAX_JOINTS];
        s[..3 * n].copy_from_slice(&control_scale[2 * n..5 * n]);
        self.net.set_scale(&s[..3 * n]);
    }

    /// Evaluates H_e at x_e = [q, q̇, q̈_d].
    pub fn evaluate(&mut self, q: &JointVector, qd: &JointVector, sp: &Setpoint) {
        let n = self.n;
        for i in 0..n {
            self.x[i] = q[i];
            self.x[n + i] = qd[i];
            self.x[2 * n + i] = sp.qdd[i];
        }
        self.net.evaluate(&self.x);
        for i in 0..n {
            self.last[i] = self.net.output(i);
        }
    }

    /// The estimate τ̂_e of joint `i` at the last evaluation, N·m.
    pub fn output(&self, i: usize) -> f64 {
        self.last[i]
    }

    /// One step of Ŵ̇_e = K_e F_e H_e (τ_e − Ŵ_eᵀ H_e)ᵀ over `dt` seconds.
    pub fn adapt(&mut self, tau_env: &JointVector, dt: f64) {
        let n = self.n;
        let mut err = [0.0; MAX_JOINTS];
        for i in 0..n {
            err[i] = tau_env[i] - self.last[i];
        }
        let gains = [self.gain; MAX_JOINTS];
        self.net
            .adapt_with(&gains[..n], &err[..n], 0.0, dt, &[false; MAX_JOINTS][..n]);
    }

    /// Forgets what was learned.
    pub fn reset(&mut self) {
        self.net.reset_weights();
        self.last = [0.0; MAX_JOINTS];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_estimate_converges_to_a_constant_environment_torque() {
        let cfg = TauEnvConfig::default();
        let mut sut = TauEnvEstimator::new(2, &cfg);
        let q = JointVector::from_column_slice(&[0.3, -0.2, 0., 0., 0., 0., 0.]);
        let sp = Setpoint::at_rest(&[]);
        let mut tau_e = JointVector::zeros();
        tau_e[0] = 2.0;
        tau_e[1] = -1.0;
        for _ in 0..5000 {
            sut.evaluate(&q, &JointVector::zeros(), &sp);
            sut.adapt(&tau_e, 1e-3);
        }
        sut.evaluate(&q, &JointVector::zeros(), &sp);
        assert!((sut.output(0) - 2.0).abs() < 1e-3, "{}", sut.output(0));
        assert!((sut.output(1) + 1.0).abs() < 1e-3, "{}", sut.output(1));
    }
}
