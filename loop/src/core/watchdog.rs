//! The watchdog and the limits of a [`LoopCore`] cycle: which torque (fresh, reused, the
//! position hold) and the safety net on it (the clamp, the slew limit, then the soft position
//! limits, which cut outward torque at once).

// Joint-indexed loops over several parallel fixed-size arrays read best with an index.
#![allow(clippy::needless_range_loop)]

use super::{LoopCore, WatchdogStage};
use crate::gate::slew_limit;
use crate::hardware::Hardware;
use arm_interfaces::MAX_JOINTS;
use arm_model::JointVector;

impl<H: Hardware> LoopCore<H> {
    /// The torque of the watchdog stage (target, reused, or hold). Unarmed, the newest target
    /// passes and nothing is counted.
    pub(super) fn watchdog_torque(&mut self, new: bool, armed: bool, tau: &mut [f64; MAX_JOINTS]) {
        let n = self.n;
        if !armed {
            self.stage = WatchdogStage::Fresh;
            if self.have_target {
                tau[..n].copy_from_slice(&self.target[..n]);
            }
            return;
        }
        if new {
            self.missed = 0;
        } else {
            self.missed += 1;
        }
        let w = &self.settings.watchdog;
        let was_hold = self.stage == WatchdogStage::Hold;
        self.stage = if self.missed == 0 && self.have_target {
            WatchdogStage::Fresh
        } else if self.missed <= u64::from(w.reuse_cycles) && self.have_target {
            WatchdogStage::Reuse
        } else if self.missed <= w.timeout_cycles {
            WatchdogStage::Hold
        } else {
            WatchdogStage::TimedOut
        };
        if self.stage != WatchdogStage::Fresh {
            self.state.stale_ticks += 1;
        }
        match self.stage {
            WatchdogStage::Fresh | WatchdogStage::Reuse => {
                tau[..n].copy_from_slice(&self.target[..n]);
            }
            WatchdogStage::Hold => {
                if !was_hold {
                    self.hold_q = self.q;
                }
                self.hold_torque(tau);
            }
            WatchdogStage::TimedOut => {}
        }
    }

    /// Gravity compensation (if a model is given) plus a PD around where the hold began.
    pub(super) fn hold_torque(&self, out: &mut [f64; MAX_JOINTS]) {
        let h = &self.settings.hold;
        let mut g = JointVector::zeros();
        if let Some(robot) = &h.gravity {
            let mut q = JointVector::zeros();
            q.as_mut_slice()[..self.n].copy_from_slice(&self.q[..self.n]);
            g = arm_model::dynamics::gravity(robot, &q);
        }
        for j in 0..self.n {
            out[j] = g[j] + h.stiffness_nm_per_rad * (self.hold_q[j] - self.q[j])
                - h.damping_nm_s_per_rad * self.qd[j];
        }
    }

    /// The torque clamp and the slew limit into `self.applied`, then the soft position limits
    /// (outward torque cut at once, not slewed down); returns the joints whose torque they
    /// changed (bit j), each counted per joint.
    pub(super) fn limit(&mut self, tau: &mut [f64; MAX_JOINTS]) -> u32 {
        let l = &self.settings.limits;
        let mut clamped = 0u32;
        for j in 0..self.n {
            let wanted = tau[j];
            tau[j] = tau[j].clamp(-l.tau_max_nm[j], l.tau_max_nm[j]);
            if tau[j] != wanted {
                clamped |= 1 << j;
            }
        }
        let n = self.n;
        let slewed = slew_limit(&mut self.applied[..n], &tau[..n], &l.slew_nm_per_cycle[..n]);
        if slewed != 0 {
            self.counters.slew_limited += 1;
        }
        let mut cut = false;
        for j in 0..n {
            let outward = (self.q[j] < l.position_min_rad[j] && self.applied[j] < 0.0)
                || (self.q[j] > l.position_max_rad[j] && self.applied[j] > 0.0);
            if outward {
                self.applied[j] = 0.0;
                clamped |= 1 << j;
                cut = true;
            }
        }
        if cut {
            self.counters.position_limited += 1;
        }
        for j in 0..n {
            self.counters.clamped[j] += u64::from(clamped >> j & 1);
            self.counters.slewed[j] += u64::from(slewed >> j & 1);
        }
        clamped | slewed
    }

    pub(super) fn outside_soft_limits(&self) -> bool {
        let l = &self.settings.limits;
        (0..self.n).any(|j| self.q[j] < l.position_min_rad[j] || self.q[j] > l.position_max_rad[j])
    }
}
