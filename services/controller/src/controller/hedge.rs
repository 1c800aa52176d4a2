//! Slew hedging: the law must not fight its own actuator's slew limit.
//!
//! When the slew limit holds τ back, the arm accelerates less than the law asked, the error
//! grows by what the actuator could not deliver, and a high-gain law answers with more torque
//! that it cannot get either: through the rate limit the loop becomes a relay with a lag and
//! limit-cycles (on the paper scenario with the emulated cabinet's slews halved, joints 2, 4 and
//! 6 never leave it). This is pseudo-control hedging (Johnson & Calise): the reference the law
//! tracks is moved by the acceleration the actuator did not deliver, so the law sees only the
//! error it can act on.
//!
//! Per joint, each cycle, with τ_s the saturated torque and τ the torque sent after the slew
//! limit, the shortfall Δa = M̂(q)⁻¹ (τ_s − τ) (nominal mass matrix) drives a hedge offset δ of
//! the setpoint:
//!
//!   δ̈ = −Δa − 2ω δ̇ − ω² δ,   (q_d, q̇_d, q̈_d) → (q_d + δ, q̇_d + δ̇, q̈_d + δ̈)
//!
//! integrated once per cycle (semi-implicit Euler). Without a shortfall δ returns to 0,
//! critically damped at ω = k Λ_i (`slew_hedge_rate` k, default 0.7: on the emulated cabinet's
//! simulator k = 0.5 … 4 were measured; faster returns re-excite the saturation, 0.5 lengthens
//! the approach to 0.198 s), so steady tracking is that of the law. Only a path with a slew limit has a hedge: without one the controller is unchanged
//! to the bit. Allocation-free.

use arm_interfaces::{Setpoint, MAX_JOINTS};
use arm_model::rnea::Terms;
use arm_model::{JointVector, Robot};

/// The hedge offset of the setpoint and its dynamics (see the module doc).
#[derive(Debug, Clone)]
pub struct SlewHedge {
    n: usize,
    /// Return rate per joint, rad/s.
    omega: [f64; MAX_JOINTS],
    /// δ, rad.
    delta: [f64; MAX_JOINTS],
    /// δ̇, rad/s.
    delta_d: [f64; MAX_JOINTS],
    /// δ̈ of the last update, rad/s².
    delta_dd: [f64; MAX_JOINTS],
}

impl SlewHedge {
    /// A hedge at rest for `n` joints returning at `omega[i]` rad/s.
    pub fn new(n: usize, omega: &[f64]) -> Self {
        let mut w = [0.0; MAX_JOINTS];
        w[..n].copy_from_slice(&omega[..n]);
        SlewHedge {
            n,
            omega: w,
            delta: [0.0; MAX_JOINTS],
            delta_d: [0.0; MAX_JOINTS],
            delta_dd: [0.0; MAX_JOINTS],
        }
    }

    /// Sets the return rate per joint, rad/s, keeping the offset (live tuning of Λ).
    pub fn set_omega(&mut self, omega: &[f64]) {
        self.omega[..self.n].copy_from_slice(&omega[..self.n]);
    }

    /// `sp` moved by the hedge offset.
    #[inline]
    pub fn hedged(&self, sp: &Setpoint) -> Setpoint {
        let mut h = *sp;
        for i in 0..self.n {
            h.q[i] += self.delta[i];
            h.qd[i] += self.delta_d[i];
            h.qdd[i] += self.delta_dd[i];
        }
        h
    }

    /// One cycle of `dt` seconds: the shortfall of the sent torque `sent` against the
    /// saturated one `wanted` (N·m) at the configuration `q`, through `nominal`'s mass matrix.
    #[inline]
    pub fn update(
        &mut self,
        nominal: &Robot,
        q: &JointVector,
        wanted: &JointVector,
        sent: &JointVector,
        dt: f64,
    ) {
        let mut gap = JointVector::zeros();
        let mut any = false;
        for i in 0..self.n {
            gap[i] = wanted[i] - sent[i];
            any |= gap[i] != 0.0;
        }
        let shortfall = if any {
            let zero = JointVector::zeros();
            arm_model::dynamics::forward_dynamics(nominal, q, &zero, &gap, Terms::INERTIAL)
        } else {
            JointVector::zeros()
        };
        for i in 0..self.n {
            let w = self.omega[i];
            let a = -shortfall[i] - 2.0 * w * self.delta_d[i] - w * w * self.delta[i];
            let a = if a.is_finite() { a } else { 0.0 };
            self.delta_dd[i] = a;
            self.delta_d[i] += a * dt;
            self.delta[i] += self.delta_d[i] * dt;
        }
    }

    /// The hedge offset δ, rad.
    pub fn offset(&self) -> &[f64] {
        &self.delta[..self.n]
    }

    /// Back to rest (a new trajectory).
    pub fn reset(&mut self) {
        *self = SlewHedge::new(self.n, &self.omega);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn no_shortfall_leaves_the_setpoint_untouched_and_a_shortfall_slows_the_reference() {
        let robot = Robot::builtin("planar2").unwrap();
        let q = JointVector::zeros();
        let mut sut = SlewHedge::new(2, &[40.0, 40.0]);
        let tau = JointVector::from_element(5.0);
        sut.update(&robot, &q, &tau, &tau, 1e-3);
        let sp = Setpoint::at_rest(&[0.3, -0.2]);
        assert_eq!(sut.hedged(&sp), sp);
        // The actuator delivers 4 N·m less than wanted on joint 1: the reference accelerates
        // less (negative offset acceleration), by M⁻¹ of the gap in the first cycle.
        let mut sent = tau;
        sent[0] = 1.0;
        sut.update(&robot, &q, &tau, &sent, 1e-3);
        let gap = {
            let mut g = JointVector::zeros();
            g[0] = 4.0;
            g
        };
        let want = arm_model::dynamics::forward_dynamics(
            &robot,
            &q,
            &JointVector::zeros(),
            &gap,
            Terms::INERTIAL,
        );
        let h = sut.hedged(&sp);
        assert!(
            (h.qdd[0] + want[0]).abs() < 1e-12,
            "{} vs {}",
            h.qdd[0],
            -want[0]
        );
        assert!(h.qd[0] < 0.0 && h.q[0] < sp.q[0]);
    }

    #[test]
    fn the_offset_returns_to_zero_once_the_shortfall_ends() {
        let robot = Robot::builtin("planar2").unwrap();
        let q = JointVector::zeros();
        let mut sut = SlewHedge::new(2, &[40.0, 40.0]);
        let wanted = JointVector::from_element(10.0);
        for _ in 0..50 {
            sut.update(&robot, &q, &wanted, &JointVector::zeros(), 1e-3);
        }
        assert!(sut.offset()[0].abs() > 1e-4);
        for _ in 0..1000 {
            sut.update(&robot, &q, &wanted, &wanted, 1e-3);
        }
        assert!(sut.offset()[0].abs() < 1e-6, "{:?}", sut.offset());
    }
}
