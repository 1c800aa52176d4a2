//! [`Trajectory`]: a whole multi-segment quintic joint trajectory, sent once by the planner.
//!
//! The controller keeps the newest trajectory and samples it at each state's time, so a slow or
//! dead planner never stalls the control loop. Segment `k` covers
//! `[start + Σ_{j<k} T_j, start + Σ_{j≤k} T_j)` and holds, per joint, the coefficients of
//! `θ(τ) = a0 + a1 τ + … + a5 τ⁵` in the segment's local time `τ` (s). Before the start the
//! trajectory holds its first point, after the end its last point, both at rest.

use crate::{JointArray, MAX_JOINTS, MAX_SEGMENTS, QUINTIC_COEFFS};
use iceoryx2::prelude::ZeroCopySend;

/// One quintic per joint: `coeffs[joint][k]` multiplies `τᵏ` (rad/sᵏ).
pub type SegmentCoeffs = [[f64; QUINTIC_COEFFS]; MAX_JOINTS];

/// Desired position, velocity and acceleration at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Setpoint {
    /// Desired joint positions q_d, rad.
    pub q: JointArray,
    /// Desired joint velocities q̇_d, rad/s.
    pub qd: JointArray,
    /// Desired joint accelerations q̈_d, rad/s².
    pub qdd: JointArray,
    /// Index of the active segment (`n_segments` after the end, 0 before the start).
    pub segment: usize,
    /// Fraction of the whole trajectory's duration elapsed, 0..=1.
    pub progress: f64,
}

impl Setpoint {
    /// Standing still at `q` (rad, the first `q.len()` joints; the rest 0), segment 0.
    pub fn at_rest(q: &[f64]) -> Self {
        let mut sp = Setpoint {
            q: [0.0; MAX_JOINTS],
            qd: [0.0; MAX_JOINTS],
            qdd: [0.0; MAX_JOINTS],
            segment: 0,
            progress: 0.0,
        };
        sp.q[..q.len()].copy_from_slice(q);
        sp
    }
}

/// Why a received [`Trajectory`] is unusable.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum TrajectoryError {
    /// `n_joints` is 0 or over the capacity.
    #[error("trajectory has {0} joints (expected 1..={MAX_JOINTS})")]
    BadJointCount(u32),
    /// `n_segments` is 0 or over the capacity.
    #[error("trajectory has {0} segments (expected 1..={MAX_SEGMENTS})")]
    BadSegmentCount(u32),
    /// A duration is not finite or not positive.
    #[error("segment {segment} has duration {duration} s (expected a finite value > 0)")]
    BadDuration {
        /// Segment index.
        segment: usize,
        /// The offending duration, s.
        duration: f64,
    },
    /// A coefficient is not finite.
    #[error("segment {segment}, joint {joint}: non-finite coefficient")]
    NonFinite {
        /// Segment index.
        segment: usize,
        /// Joint index (0-based).
        joint: usize,
    },
}

/// A multi-segment quintic joint trajectory (paper eqs. 12–14).
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("rbf_arm::Trajectory/v1")]
#[repr(C)]
pub struct Trajectory {
    /// Identifier of this plan, +1 per trajectory the planner publishes (0 = none).
    pub id: u64,
    /// Start of segment 0 in the plant's time base, ns.
    pub start_ns: u64,
    /// Number of meaningful joints.
    pub n_joints: u32,
    /// Number of meaningful segments.
    pub n_segments: u32,
    /// Segment durations T_k, s.
    pub durations: [f64; MAX_SEGMENTS],
    /// Per segment, per joint, the quintic coefficients in local time.
    pub coeffs: [SegmentCoeffs; MAX_SEGMENTS],
}

impl Trajectory {
    /// An empty trajectory (no segments) for `n` joints.
    pub fn empty(n_joints: usize) -> Self {
        assert!(n_joints <= MAX_JOINTS);
        Trajectory {
            id: 0,
            start_ns: 0,
            n_joints: n_joints as u32,
            n_segments: 0,
            durations: [0.0; MAX_SEGMENTS],
            coeffs: [[[0.0; QUINTIC_COEFFS]; MAX_JOINTS]; MAX_SEGMENTS],
        }
    }

    /// Number of joints as `usize`, clamped to the capacity.
    pub fn n(&self) -> usize {
        (self.n_joints as usize).min(MAX_JOINTS)
    }

    /// Number of segments as `usize`, clamped to the capacity.
    pub fn segments(&self) -> usize {
        (self.n_segments as usize).min(MAX_SEGMENTS)
    }

    /// Total duration, s.
    pub fn duration_s(&self) -> f64 {
        self.durations[..self.segments()].iter().sum()
    }

    /// End of the last segment in the plant's time base, ns.
    pub fn end_ns(&self) -> u64 {
        self.start_ns + crate::clock::s_to_ns(self.duration_s())
    }

    /// Checks counts, durations and coefficients; a controller uses only a valid trajectory.
    pub fn validate(&self) -> Result<(), TrajectoryError> {
        if self.n_joints == 0 || self.n_joints as usize > MAX_JOINTS {
            return Err(TrajectoryError::BadJointCount(self.n_joints));
        }
        if self.n_segments == 0 || self.n_segments as usize > MAX_SEGMENTS {
            return Err(TrajectoryError::BadSegmentCount(self.n_segments));
        }
        for k in 0..self.segments() {
            let d = self.durations[k];
            if !(d.is_finite() && d > 0.0) {
                return Err(TrajectoryError::BadDuration {
                    segment: k,
                    duration: d,
                });
            }
            for j in 0..self.n() {
                if self.coeffs[k][j].iter().any(|c| !c.is_finite()) {
                    return Err(TrajectoryError::NonFinite {
                        segment: k,
                        joint: j,
                    });
                }
            }
        }
        Ok(())
    }

    /// Samples q_d, q̇_d, q̈_d at `t_ns` (plant time base). Before the start it returns the first
    /// point at rest, after the end the last point at rest. Allocation-free.
    pub fn sample(&self, t_ns: u64) -> Setpoint {
        let t = if t_ns >= self.start_ns {
            crate::clock::ns_to_s(t_ns - self.start_ns)
        } else {
            -crate::clock::ns_to_s(self.start_ns - t_ns)
        };
        self.sample_at(t)
    }

    /// Samples at `t` seconds from the trajectory's start (negative: before it).
    pub fn sample_at(&self, t: f64) -> Setpoint {
        let mut sp = Setpoint::at_rest(&[]);
        let ns = self.segments();
        if ns == 0 {
            return sp;
        }
        let total = self.duration_s();
        let (seg, tau, at_rest) = if t <= 0.0 {
            (0, 0.0, true)
        } else {
            let mut t0 = 0.0;
            let mut found = None;
            for k in 0..ns {
                let d = self.durations[k];
                if t < t0 + d {
                    found = Some((k, t - t0));
                    break;
                }
                t0 += d;
            }
            match found {
                Some((k, tau)) => (k, tau, false),
                None => (ns - 1, self.durations[ns - 1], true),
            }
        };
        for j in 0..self.n() {
            let c = &self.coeffs[seg][j];
            let (p, v, a) = eval_quintic(c, tau);
            sp.q[j] = p;
            if !at_rest {
                sp.qd[j] = v;
                sp.qdd[j] = a;
            }
        }
        sp.segment = if t >= total { ns } else { seg };
        sp.progress = if total > 0.0 {
            (t / total).clamp(0.0, 1.0)
        } else {
            1.0
        };
        sp
    }
}

/// Evaluates a quintic and its first two derivatives at `tau` (Horner's scheme).
pub fn eval_quintic(c: &[f64; QUINTIC_COEFFS], tau: f64) -> (f64, f64, f64) {
    let p = c[0] + tau * (c[1] + tau * (c[2] + tau * (c[3] + tau * (c[4] + tau * c[5]))));
    let v = c[1] + tau * (2.0 * c[2] + tau * (3.0 * c[3] + tau * (4.0 * c[4] + tau * 5.0 * c[5])));
    let a = 2.0 * c[2] + tau * (6.0 * c[3] + tau * (12.0 * c[4] + tau * 20.0 * c[5]));
    (p, v, a)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ramp() -> Trajectory {
        // joint 0: θ = 1 + 2τ over 1 s, then θ = 3 (constant) over 0.5 s.
        let mut t = Trajectory::empty(1);
        t.n_segments = 2;
        t.durations[0] = 1.0;
        t.durations[1] = 0.5;
        t.coeffs[0][0] = [1.0, 2.0, 0.0, 0.0, 0.0, 0.0];
        t.coeffs[1][0] = [3.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        t.start_ns = 1_000_000_000;
        t
    }

    #[test]
    fn sampling_picks_the_segment_and_holds_at_both_ends() {
        let t = ramp();
        assert!(t.validate().is_ok());
        let before = t.sample(0);
        assert_eq!((before.q[0], before.qd[0], before.segment), (1.0, 0.0, 0));
        let mid = t.sample(1_500_000_000);
        assert!((mid.q[0] - 2.0).abs() < 1e-12 && (mid.qd[0] - 2.0).abs() < 1e-12);
        assert_eq!(t.sample(2_200_000_000).segment, 1);
        let after = t.sample(9_000_000_000);
        assert_eq!((after.q[0], after.qd[0], after.segment), (3.0, 0.0, 2));
        assert_eq!(after.progress, 1.0);
        assert_eq!(t.end_ns(), 2_500_000_000);
    }

    #[test]
    fn invalid_trajectories_are_refused_with_the_segment_named() {
        let mut t = ramp();
        t.durations[1] = 0.0;
        assert_eq!(
            t.validate(),
            Err(TrajectoryError::BadDuration {
                segment: 1,
                duration: 0.0
            })
        );
        let mut t = ramp();
        t.coeffs[0][0][3] = f64::NAN;
        assert_eq!(
            t.validate(),
            Err(TrajectoryError::NonFinite {
                segment: 0,
                joint: 0
            })
        );
        assert_eq!(
            Trajectory::empty(2).validate(),
            Err(TrajectoryError::BadSegmentCount(0))
        );
    }

    #[test]
    fn quintic_derivatives_match_finite_differences() {
        let c = [0.3, -1.0, 2.0, 0.5, -0.25, 0.1];
        let h = 1e-6;
        let (_, v, a) = eval_quintic(&c, 0.7);
        let (pp, vp, _) = eval_quintic(&c, 0.7 + h);
        let (pm, vm, _) = eval_quintic(&c, 0.7 - h);
        assert!((v - (pp - pm) / (2.0 * h)).abs() < 1e-7);
        assert!((a - (vp - vm) / (2.0 * h)).abs() < 1e-7);
    }
}
