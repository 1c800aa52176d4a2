//! Start-up work of the controller: the nominal model, the per-joint [`Gains`] from M̂ (the
//! mean nominal mass-matrix diagonal, along the planned path once one is known) and the
//! input scales of the RBF network. Allocation-free except `default_scale`; not per cycle.

// Joint-indexed loops over several vectors read like the equations.
#![allow(clippy::needless_range_loop)]

use crate::config::{AdaptationScaling, ControllerConfig, GainScaling};
use crate::laws::Gains;
use arm_interfaces::{Trajectory, MAX_JOINTS};
use arm_model::{JointVector, Robot};

/// The nominal model: `robot` with link masses × `mass_scale` and inertia tensors ×
/// `inertia_scale` (geometry, friction, armature and limits unchanged).
pub fn nominal_model(robot: &Robot, mass_scale: f64, inertia_scale: f64) -> Robot {
    robot.scaled(mass_scale, inertia_scale)
}

pub(crate) fn to_vector(a: &[f64; MAX_JOINTS], n: usize) -> JointVector {
    let mut v = JointVector::zeros();
    for i in 0..n {
        v[i] = a[i];
    }
    v
}

/// M̂: the mean nominal mass-matrix diagonal along `trajectory` (200 samples), or at q = 0
/// without one; 1 on every joint when `needed` is false. kg·m².
pub(crate) fn inertia_estimate(
    nominal: &Robot,
    n: usize,
    trajectory: Option<&Trajectory>,
    needed: bool,
) -> JointVector {
    let mut m_hat = JointVector::zeros();
    if !needed {
        for i in 0..n {
            m_hat[i] = 1.0;
        }
        return m_hat;
    }
    match trajectory {
        Some(t) => {
            let samples = 200usize;
            let total = t.duration_s();
            for k in 0..=samples {
                let sp = t.sample_at(total * k as f64 / samples as f64);
                let q = to_vector(&sp.q, n);
                let m = arm_model::crba::mass_matrix(nominal, &q);
                for i in 0..n {
                    m_hat[i] += m[(i, i)] / (samples + 1) as f64;
                }
            }
        }
        None => {
            let m = arm_model::crba::mass_matrix(nominal, &JointVector::zeros());
            for i in 0..n {
                m_hat[i] = m[(i, i)];
            }
        }
    }
    m_hat
}

/// Sets `g.m_hat` and the gains that follow from it: K_v (ω_v M̂_ii or fixed), γ_i and the
/// boundary-layer width φ_i (widened to 2(ε_n + b_d)_i / K_v,i with `robust.limit_slope`).
pub(crate) fn apply_inertia(g: &mut Gains, cfg: &ControllerConfig, m_hat: JointVector, n: usize) {
    g.m_hat = m_hat;
    for i in 0..n {
        g.kv[i] = match cfg.gain_scaling {
            GainScaling::Inertia => cfg.omega_v * m_hat[i],
            GainScaling::Fixed => cfg.kv.get(i),
        };
        g.gamma[i] = match cfg.rbf.adaptation {
            AdaptationScaling::Inertia => cfg.rbf.gamma * m_hat[i],
            AdaptationScaling::Uniform => cfg.rbf.gamma,
        };
        let phi = cfg.robust.phi;
        g.phi[i] = if phi > 0.0 && cfg.robust.limit_slope {
            phi.max(2.0 * g.robust_gain[i] / g.kv[i])
        } else {
            phi
        };
    }
}

/// The gains of `cfg` before M̂ is known (Λ, ε_n + b_d, the boundary shape; K_v, γ and φ are
/// set by [`apply_inertia`]).
pub(crate) fn initial_gains(cfg: &ControllerConfig, n: usize) -> Gains {
    let mut g = Gains {
        lambda: JointVector::zeros(),
        kv: JointVector::zeros(),
        m_hat: JointVector::zeros(),
        gamma: [0.0; MAX_JOINTS],
        robust_gain: JointVector::zeros(),
        phi: JointVector::zeros(),
        boundary: cfg.robust.boundary,
    };
    for i in 0..n {
        g.lambda[i] = cfg.lambda.get(i);
        g.robust_gain[i] = cfg.robust.epsilon_n.get(i) + cfg.robust.b_d.get(i);
    }
    g
}

/// Input scales (length 5n) from the configuration and, for the automatic ones, the trajectory.
pub(crate) fn default_scale(
    n: usize,
    cfg: &ControllerConfig,
    trajectory: Option<&Trajectory>,
) -> Vec<f64> {
    let mut s = vec![0.0; 5 * n];
    default_scale_into(&mut s, n, cfg, trajectory);
    s
}

/// [`default_scale`] into `s` (length 5n): e, ė as configured; q_d, q̇_d, q̈_d as configured
/// or their peak |value| along the trajectory (400 samples) with floors 0.5, 0.5, 1.
pub(crate) fn default_scale_into(
    s: &mut [f64],
    n: usize,
    cfg: &ControllerConfig,
    trajectory: Option<&Trajectory>,
) {
    let sc = &cfg.rbf.scale;
    let mut peak = [[0.0f64; MAX_JOINTS]; 3];
    if let Some(t) = trajectory {
        let samples = 400usize;
        let total = t.duration_s();
        for k in 0..=samples {
            let sp = t.sample_at(total * k as f64 / samples as f64);
            for i in 0..n {
                peak[0][i] = peak[0][i].max(sp.q[i].abs());
                peak[1][i] = peak[1][i].max(sp.qd[i].abs());
                peak[2][i] = peak[2][i].max(sp.qdd[i].abs());
            }
        }
    }
    let pick = |given: f64, peak: f64, floor: f64| {
        if given > 0.0 {
            given
        } else {
            peak.max(floor)
        }
    };
    for i in 0..n {
        s[i] = sc.e;
        s[n + i] = sc.ed;
        s[2 * n + i] = pick(sc.q, peak[0][i], 0.5);
        s[3 * n + i] = pick(sc.qd, peak[1][i], 0.5);
        s[4 * n + i] = pick(sc.qdd, peak[2][i], 1.0);
    }
}
