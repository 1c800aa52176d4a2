//! `rbf`: the paper's adaptive robust law, τ = Ŵᵀ H(x) + K_v r − v with
//! v = −(ε_n + b_d) s(r/φ) (eqs. 26, 28; s the boundary layer of [`super::shared`]), and the
//! adaptive law Ŵ̇ = F H rᵀ − K F ‖r‖ Ŵ (eq. 27) integrated exactly by [`RbfNetwork::adapt`].
//!
//! Network input x = [e, ė, q_d, q̇_d, q̈_d] (5n values). Centres: on the planned trajectory
//! every `rbf.centre_spacing_s` (placed again by [`Law::prepare`], Ŵ restarts at zero), or a
//! generic grid. [`RbfLaw`] also serves `rbf-no-robust` ([`super::rbf_no_robust`]) with the
//! robust term off.

use super::{Law, LawEntry, LawInput, LawSetup, LawTorque, LearnStep};
use crate::config::{CentrePlacement, RbfConfig};
use crate::network::RbfNetwork;
use arm_interfaces::{ControlLaw, Setpoint, Trajectory};

/// The RBF law with or without its robust term.
#[derive(Debug, Clone)]
pub struct RbfLaw {
    robust: bool,
    n: usize,
    cfg: RbfConfig,
    net: RbfNetwork,
    /// The network input of the current cycle (5n).
    x: Vec<f64>,
    /// Centres being placed (max_nodes × 5n), kept to avoid allocating in `prepare`.
    centre_buf: Vec<f64>,
}

/// The registration of `rbf`.
pub const ENTRY: LawEntry = LawEntry {
    law: ControlLaw::Rbf,
    build,
};

fn build(setup: &LawSetup<'_>) -> Box<dyn Law> {
    Box::new(RbfLaw::new(setup, true))
}

impl RbfLaw {
    /// The law for `setup`, with the robust term v if `robust`. The network starts on the
    /// generic grid with the scales of `setup`.
    pub fn new(setup: &LawSetup<'_>, robust: bool) -> Self {
        let n = setup.n;
        let d = 5 * n;
        let rbf = &setup.cfg.rbf;
        let mut net = RbfNetwork::new(d, n, rbf.max_nodes, rbf.sigma, setup.scale);
        net.set_weight_bound(rbf.weight_bound);
        net.set_grid(rbf.grid_nodes);
        // [q_d, q̇_d, q̈_d] is known a cycle ahead ([`Law::prepare_setpoint`]).
        net.set_split(2 * n);
        RbfLaw {
            robust,
            n,
            cfg: rbf.clone(),
            net,
            x: vec![0.0; d],
            centre_buf: vec![0.0; d * rbf.max_nodes],
        }
    }
}

impl Law for RbfLaw {
    fn id(&self) -> ControlLaw {
        if self.robust {
            ControlLaw::Rbf
        } else {
            ControlLaw::RbfNoRobust
        }
    }

    fn prepare(&mut self, trajectory: &Trajectory, scale: &[f64]) {
        let n = self.n;
        self.net.set_scale(scale);
        match self.cfg.centres {
            CentrePlacement::Grid => self.net.set_grid(self.cfg.grid_nodes),
            CentrePlacement::Trajectory => {
                let total = trajectory.duration_s();
                let max = self.net.max_nodes();
                let mut count = (total / self.cfg.centre_spacing_s).floor() as usize + 1;
                count = count.clamp(2, max);
                let step = total / (count - 1) as f64;
                let d = 5 * n;
                for j in 0..count {
                    let sp = trajectory.sample_at(step * j as f64);
                    let c = &mut self.centre_buf[j * d..(j + 1) * d];
                    c[..2 * n].fill(0.0);
                    c[2 * n..3 * n].copy_from_slice(&sp.q[..n]);
                    c[3 * n..4 * n].copy_from_slice(&sp.qd[..n]);
                    c[4 * n..5 * n].copy_from_slice(&sp.qdd[..n]);
                }
                self.net
                    .set_centres(self.centre_buf[..count * d].chunks_exact(d));
            }
        }
    }

    #[inline]
    fn torque(&mut self, input: &LawInput<'_>, out: &mut LawTorque) {
        let n = input.n;
        let (t, sp, g) = (input.track, input.sp, input.gains);
        for i in 0..n {
            self.x[i] = t.e[i];
            self.x[n + i] = t.ed[i];
            self.x[2 * n + i] = sp.q[i];
            self.x[3 * n + i] = sp.qd[i];
            self.x[4 * n + i] = sp.qdd[i];
        }
        self.net.evaluate(&self.x);
        for i in 0..n {
            out.network[i] = self.net.output(i);
            out.tau[i] = out.network[i] + g.kv[i] * t.r[i];
            if self.robust {
                out.tau[i] += g.robust_gain[i] * g.boundary(t.r[i], i);
            }
        }
    }

    fn prepare_setpoint(&mut self, sp: &Setpoint, n: usize) {
        for i in 0..n {
            self.x[2 * n + i] = sp.q[i];
            self.x[3 * n + i] = sp.qd[i];
            self.x[4 * n + i] = sp.qdd[i];
        }
        self.net.prepare_tail(&self.x[2 * n..5 * n]);
    }

    #[inline]
    fn learn(&mut self, step: &LearnStep<'_>) {
        let n = step.n;
        self.net.adapt(
            &step.gains.gamma[..n],
            &step.track.r.as_slice()[..n],
            self.cfg.leakage,
            step.dt,
            &step.hold[..n],
        );
    }

    fn reset(&mut self) {
        self.net.reset_weights();
    }

    fn retune(&mut self, cfg: &crate::ControllerConfig) {
        // Only the live keys (leakage, σ, the bound on Ŵ): centres and nodes stay as placed.
        self.cfg.leakage = cfg.rbf.leakage;
        self.cfg.sigma = cfg.rbf.sigma;
        self.cfg.weight_bound = cfg.rbf.weight_bound;
        self.net.set_sigma(cfg.rbf.sigma);
        self.net.set_weight_bound(cfg.rbf.weight_bound);
    }

    fn network(&self) -> Option<&RbfNetwork> {
        Some(&self.net)
    }

    fn clone_box(&self) -> Box<dyn Law> {
        Box::new(self.clone())
    }
}
