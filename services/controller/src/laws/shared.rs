//! The parts every law shares: the tracking error e = q_d − q, ė = q̇_d − q̇ and the sliding
//! variable r = ė + Λe (eqs. 17–18), the per-joint [`Gains`], the boundary layer that
//! replaces sgn(r), torque saturation and the anti-windup rule.
//!
//! Anti-windup, one rule for every limiter and every integral-like state (Ŵ, the PID
//! integral): joint i holds its learning when a limiter changed its torque (`limited[i]`)
//! and r_i points the same way as the part of the request the limiter cut off,
//! r_i (τ_law,i − τ_sent,i) > 0. Learning would push τ_i along sgn(r_i), further into the
//! limit. For saturation alone this is the long-standing r_i τ_i > 0 with τ_i saturated.

// Joint-indexed loops over several vectors read like the equations.
#![allow(clippy::needless_range_loop)]

use crate::config::BoundaryLayer;
use crate::controller::MeasuredState;
use arm_interfaces::{Setpoint, MAX_JOINTS};
use arm_model::JointVector;

/// The tracking error of one cycle (entries past n are 0).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Tracking {
    /// e = q_d − q, rad.
    pub e: JointVector,
    /// ė = q̇_d − q̇, rad/s.
    pub ed: JointVector,
    /// r = ė + Λe, rad/s.
    pub r: JointVector,
}

impl Tracking {
    /// e, ė and r for the first `n` joints of `state` against `sp`, with Λ = `lambda` (s⁻¹).
    #[inline]
    pub fn new(state: &MeasuredState, sp: &Setpoint, lambda: &JointVector, n: usize) -> Self {
        let mut t = Tracking {
            e: JointVector::zeros(),
            ed: JointVector::zeros(),
            r: JointVector::zeros(),
        };
        for i in 0..n {
            t.e[i] = sp.q[i] - state.q[i];
            t.ed[i] = sp.qd[i] - state.qd[i];
            t.r[i] = t.ed[i] + lambda[i] * t.e[i];
        }
        t
    }
}

/// The per-joint gains every law reads (set at construction and on each new trajectory).
#[derive(Debug, Clone, PartialEq)]
pub struct Gains {
    /// Λ, s⁻¹.
    pub lambda: JointVector,
    /// K_v, N·m·s/rad.
    pub kv: JointVector,
    /// Mean mass-matrix diagonal of the nominal model (along the path once prepared), kg·m²
    /// (1 when no law needs it).
    pub m_hat: JointVector,
    /// Adaptation gain per joint γ_i (F, or F · M̂_ii).
    pub gamma: [f64; MAX_JOINTS],
    /// ε_n + b_d per joint, N·m.
    pub robust_gain: JointVector,
    /// Boundary-layer width per joint, rad/s (0: sgn).
    pub phi: JointVector,
    /// Shape of the boundary layer.
    pub boundary: BoundaryLayer,
}

impl Gains {
    /// The boundary layer s(r) of joint i replacing sgn(r) (φ_i = 0: sgn).
    #[inline]
    pub fn boundary(&self, r: f64, i: usize) -> f64 {
        boundary(r, self.phi[i], self.boundary)
    }
}

/// The boundary layer s(r) replacing sgn(r): sat(r/φ) or tanh(r/φ), sgn(r) for φ ≤ 0.
#[inline]
pub fn boundary(r: f64, phi: f64, shape: BoundaryLayer) -> f64 {
    if phi <= 0.0 {
        if r > 0.0 {
            1.0
        } else if r < 0.0 {
            -1.0
        } else {
            0.0
        }
    } else {
        match shape {
            BoundaryLayer::Sat => (r / phi).clamp(-1.0, 1.0),
            BoundaryLayer::Tanh => (r / phi).tanh(),
        }
    }
}

/// Clamps `tau[i]` to ±`limit[i]` (N·m) for the first `n` joints; returns which were clamped.
#[inline]
pub fn saturate(tau: &mut JointVector, limit: &JointVector, n: usize) -> [bool; MAX_JOINTS] {
    let mut saturated = [false; MAX_JOINTS];
    for i in 0..n {
        let lim = limit[i];
        if tau[i].abs() > lim {
            tau[i] = lim.copysign(tau[i]);
            saturated[i] = true;
        }
    }
    saturated
}

/// The anti-windup rule of the module doc: joint i holds when `limited[i]` and
/// r_i (τ_law,i − τ_sent,i) > 0.
#[inline]
pub fn anti_windup_hold(
    limited: &[bool; MAX_JOINTS],
    r: &JointVector,
    tau_law: &JointVector,
    tau_sent: &JointVector,
    n: usize,
) -> [bool; MAX_JOINTS] {
    let mut hold = [false; MAX_JOINTS];
    for i in 0..n {
        hold[i] = limited[i] && r[i] * (tau_law[i] - tau_sent[i]) > 0.0;
    }
    hold
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn saturation_clamps_at_the_limit_and_flags_the_joint() {
        let mut tau = JointVector::zeros();
        tau[0] = 12.0;
        tau[1] = -3.0;
        let mut lim = JointVector::from_element(10.0);
        lim[1] = 2.0;
        let s = saturate(&mut tau, &lim, 3);
        assert_eq!((tau[0], tau[1], tau[2]), (10.0, -2.0, 0.0));
        assert_eq!(&s[..3], &[true, true, false]);
    }

    #[test]
    fn anti_windup_holds_only_when_r_pushes_into_the_limit() {
        let mut r = JointVector::zeros();
        let mut law = JointVector::zeros();
        let mut sent = JointVector::zeros();
        (r[0], law[0], sent[0]) = (1.0, 12.0, 10.0); // pushes further up: hold
        (r[1], law[1], sent[1]) = (-1.0, 12.0, 10.0); // r pulls back: learn
        (r[2], law[2], sent[2]) = (1.0, 12.0, 10.0); // not limited: learn
        let limited = [true, true, false, false, false, false, false];
        let h = anti_windup_hold(&limited, &r, &law, &sent, 3);
        assert_eq!(&h[..3], &[true, false, false]);
    }

    #[test]
    fn the_boundary_layer_is_sgn_at_zero_width() {
        assert_eq!(boundary(0.01, 0.0, BoundaryLayer::Sat), 1.0);
        assert_eq!(boundary(-0.01, 0.0, BoundaryLayer::Tanh), -1.0);
        assert_eq!(boundary(0.025, 0.1, BoundaryLayer::Sat), 0.25);
    }
}
