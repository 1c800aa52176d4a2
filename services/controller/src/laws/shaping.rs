//! Actuator shaping: the controller fits its own τ to the drive ([`ActuatorLimits`]) after
//! saturation, so that the bridge's limiters stay a safety net that does not act.
//!
//! Per joint i, each cycle, on the saturated torque τ_i (|τ_i| ≤ τ_max,i):
//! 1. **Slew**: τ_i moves at most `slew_nm_per_cycle` from the torque sent last cycle
//!    (0 before the first command: the drive starts at zero torque).
//! 2. **Quantisation with error feedback**: with the drive's torque step ρ > 0, the sent
//!    torque is u = ρ · round((τ_i + ε_i) / ρ) and the residual ε_i ← τ_i + ε_i − u is kept
//!    for the next cycle (first-order ΣΔ). Over N cycles Σu = Στ + ε_0 − ε_N, so the average
//!    sent torque is exact within ρ / (2N). u stays inside the saturation and slew bounds
//!    (rounded inward to the grid); a cycle whose u had to be moved there starts the residual
//!    again from 0 (the limiter, not the grid, decided it).
//!
//! [`LimiterCounts`] counts, per joint, the cycles in which saturation and slew changed the
//! torque. With the default description (no limits) the shaper leaves τ untouched.
//! Allocation-free.

use arm_interfaces::{ActuatorLimits, MAX_JOINTS};
use arm_model::JointVector;

/// How often the controller's own limiters acted, per joint (cycles).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LimiterCounts {
    /// Cycles in which saturation at the torque limit changed joint i's torque.
    pub saturation: [u64; MAX_JOINTS],
    /// Cycles in which the slew limit changed joint i's torque.
    pub slew: [u64; MAX_JOINTS],
}

/// The slew limiter and the error-feedback quantiser of one path, with their state.
#[derive(Debug, Clone)]
pub struct ActuatorShaper {
    n: usize,
    slew: [f64; MAX_JOINTS],
    resolution: [f64; MAX_JOINTS],
    /// The torque sent last cycle, N·m.
    last: [f64; MAX_JOINTS],
    /// The quantisation residual ε carried to the next cycle, N·m.
    residual: [f64; MAX_JOINTS],
    /// Some joint has a finite slew limit or a torque step.
    active: bool,
    counts: LimiterCounts,
}

impl ActuatorShaper {
    /// The shaper of `limits` for `n` joints (its torque limits are applied by saturation).
    pub fn new(limits: &ActuatorLimits, n: usize) -> Self {
        let mut sut = ActuatorShaper {
            n,
            slew: [f64::INFINITY; MAX_JOINTS],
            resolution: [0.0; MAX_JOINTS],
            last: [0.0; MAX_JOINTS],
            residual: [0.0; MAX_JOINTS],
            active: false,
            counts: LimiterCounts::default(),
        };
        for i in 0..n {
            sut.slew[i] = limits.slew_nm_per_cycle[i];
            sut.resolution[i] = limits.resolution_nm[i];
            sut.active |= sut.slew[i] < f64::INFINITY || sut.resolution[i] > 0.0;
        }
        sut
    }

    /// Shapes the saturated torque `tau` (limits ±`limit`, N·m) for sending: slew, then
    /// quantisation. Counts saturation (`saturated`) and slew; remembers what is sent.
    /// Returns the joints the slew limit changed.
    #[inline]
    pub fn shape(
        &mut self,
        tau: &mut JointVector,
        limit: &JointVector,
        saturated: &[bool; MAX_JOINTS],
    ) -> [bool; MAX_JOINTS] {
        let mut slewed = [false; MAX_JOINTS];
        for i in 0..self.n {
            self.counts.saturation[i] += saturated[i] as u64;
        }
        if !self.active {
            return slewed;
        }
        for i in 0..self.n {
            let (lo_s, hi_s) = (self.last[i] - self.slew[i], self.last[i] + self.slew[i]);
            if tau[i] > hi_s {
                tau[i] = hi_s;
                slewed[i] = true;
            } else if tau[i] < lo_s {
                tau[i] = lo_s;
                slewed[i] = true;
            }
            self.counts.slew[i] += slewed[i] as u64;
            let res = self.resolution[i];
            if res > 0.0 {
                let lo = ((-limit[i]).max(lo_s) / res).ceil() * res;
                let hi = (limit[i].min(hi_s) / res).floor() * res;
                let want = tau[i] + self.residual[i];
                let u = (want / res).round() * res;
                if lo > hi {
                    // The bounds hold no grid point (slew below one step): the grid wins.
                    tau[i] = (tau[i] / res).round() * res;
                    self.residual[i] = 0.0;
                } else if u > hi || u < lo {
                    tau[i] = u.clamp(lo, hi);
                    self.residual[i] = 0.0;
                } else {
                    tau[i] = u;
                    self.residual[i] = want - u;
                }
            }
            self.last[i] = tau[i];
        }
        slewed
    }

    /// The counters so far.
    pub fn counts(&self) -> &LimiterCounts {
        &self.counts
    }

    /// The torque sent last cycle, N·m.
    pub fn last_sent(&self) -> &[f64; MAX_JOINTS] {
        &self.last
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn limits(slew: f64, res: f64) -> ActuatorLimits {
        let mut a = ActuatorLimits::unlimited(2);
        a.slew_nm_per_cycle = [slew; MAX_JOINTS];
        a.resolution_nm = [res; MAX_JOINTS];
        a
    }

    #[test]
    fn a_step_request_moves_by_exactly_the_slew_per_cycle() {
        let mut sut = ActuatorShaper::new(&limits(2.5, 0.0), 2);
        let lim = JointVector::from_element(100.0);
        let mut sent = Vec::new();
        for _ in 0..6 {
            let mut tau = JointVector::zeros();
            tau[0] = 10.0;
            tau[1] = -1.0;
            let s = sut.shape(&mut tau, &lim, &[false; MAX_JOINTS]);
            sent.push((tau[0], tau[1], s[0], s[1]));
        }
        assert_eq!(
            sent,
            vec![
                (2.5, -1.0, true, false),
                (5.0, -1.0, true, false),
                (7.5, -1.0, true, false),
                (10.0, -1.0, false, false),
                (10.0, -1.0, false, false),
                (10.0, -1.0, false, false),
            ]
        );
        // The fourth step lands exactly on the request: the limit did not change it.
        assert_eq!(sut.counts().slew[..2], [3, 0]);
    }

    #[test]
    fn quantised_torques_average_to_the_request_within_a_step_over_n() {
        let res = 0.05;
        let mut sut = ActuatorShaper::new(&limits(f64::INFINITY, res), 2);
        let lim = JointVector::from_element(100.0);
        let want = [1.2345, -0.0173];
        let n = 1000;
        let mut sum = [0.0; 2];
        for _ in 0..n {
            let mut tau = JointVector::zeros();
            tau[0] = want[0];
            tau[1] = want[1];
            sut.shape(&mut tau, &lim, &[false; MAX_JOINTS]);
            for i in 0..2 {
                let k = tau[i] / res;
                assert!(
                    (k - k.round()).abs() < 1e-9,
                    "{} is not on the grid",
                    tau[i]
                );
                sum[i] += tau[i];
            }
        }
        for i in 0..2 {
            let err = (sum[i] / n as f64 - want[i]).abs();
            assert!(err <= res / (2.0 * n as f64) + 1e-12, "joint {i}: {err}");
        }
        // Plain rounding would be off by 0.0155 and 0.0173 on every cycle.
    }

    #[test]
    fn quantisation_stays_inside_the_torque_limit() {
        let mut sut = ActuatorShaper::new(&limits(f64::INFINITY, 0.3), 1);
        let lim = JointVector::from_element(1.0);
        for _ in 0..10 {
            let mut tau = JointVector::zeros();
            tau[0] = 1.0;
            sut.shape(&mut tau, &lim, &[true; MAX_JOINTS]);
            assert!((tau[0] - 0.9).abs() < 1e-12, "{}", tau[0]);
        }
        assert_eq!(sut.counts().saturation[0], 10);
    }

    #[test]
    fn no_description_leaves_the_torque_untouched() {
        let mut sut = ActuatorShaper::new(&ActuatorLimits::default(), 2);
        let mut tau = JointVector::zeros();
        tau[0] = 1e9;
        tau[1] = 0.1 + 0.2;
        let before = tau;
        sut.shape(
            &mut tau,
            &JointVector::from_element(f64::INFINITY),
            &[false; 7],
        );
        assert_eq!(tau, before);
    }
}
