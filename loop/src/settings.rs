//! [`LoopSettings`]: the clock, watchdog, limit and hold settings of a [`crate::LoopCore`], in SI
//! units, with the bounds every field must keep.
//!
//! The simulator builds them from the scenario's `[plant]` table, the bridge from the cabinet
//! file; the core never reads a file.

use arm_interfaces::MAX_JOINTS;

/// The most cycles any watchdog threshold counting single cycles may be (command age, reuse).
pub const MAX_WATCHDOG_CYCLES: u32 = 1000;
use arm_model::Robot;

/// The command watchdog's thresholds, in cycles.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct WatchdogSettings {
    /// A command may answer a state at most this many cycles old.
    pub command_max_age_cycles: u32,
    /// Missed cycles (no new valid command) that reuse the last torque.
    pub reuse_cycles: u32,
    /// Missed cycles after which the loop times out (latched). Between `reuse_cycles` and this
    /// it holds position; equal to `reuse_cycles` means no hold stage.
    pub timeout_cycles: u64,
    /// Whole cycles a realtime loop may find it missed (it did not run: stopped, or starved of
    /// the CPU) before it latches `LoopStalled` while powered
    /// ([`crate::LoopCore::missed_cycles`]); 1 to 1e6.
    pub stall_cycles: u64,
}

/// Per-joint limits the core enforces on every cycle (the safety net, not the controller's
/// shaping). Unused joints past `n` are ignored.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLimits {
    /// |τ| limit, N·m: a command over it is rejected; the applied torque is clamped to it.
    pub tau_max_nm: [f64; MAX_JOINTS],
    /// Largest change of the applied torque per cycle, N·m (`f64::INFINITY` = none).
    pub slew_nm_per_cycle: [f64; MAX_JOINTS],
    /// Over-speed limit, rad/s (`f64::INFINITY` = none): above it the loop latches `OverSpeed`.
    pub velocity_max_rad_s: [f64; MAX_JOINTS],
    /// Soft position limits, rad (`±f64::INFINITY` = none): outside them no torque pushes
    /// further out.
    pub position_min_rad: [f64; MAX_JOINTS],
    /// See `position_min_rad`.
    pub position_max_rad: [f64; MAX_JOINTS],
    /// Hard margin past the soft position limits, rad (`f64::INFINITY` = none): a joint
    /// further than this outside its soft limits while powered latches `PositionLimit`.
    pub position_margin_rad: f64,
    /// A position step larger than this factor × `velocity_max_rad_s` × the time since the last
    /// fresh sample is an impossible jump (an encoder glitch): latched `FeedbackFault`.
    pub feedback_jump_factor: f64,
}

impl JointLimits {
    /// Only torque limits: no slew, speed or position limits.
    pub fn torque_only(tau_max_nm: &[f64]) -> Self {
        let mut t = [0.0; MAX_JOINTS];
        t[..tau_max_nm.len()].copy_from_slice(tau_max_nm);
        JointLimits {
            tau_max_nm: t,
            slew_nm_per_cycle: [f64::INFINITY; MAX_JOINTS],
            velocity_max_rad_s: [f64::INFINITY; MAX_JOINTS],
            position_min_rad: [f64::NEG_INFINITY; MAX_JOINTS],
            position_max_rad: [f64::INFINITY; MAX_JOINTS],
            position_margin_rad: f64::INFINITY,
            feedback_jump_factor: f64::INFINITY,
        }
    }
}

/// The position hold of the watchdog's hold stage.
#[derive(Debug, Clone, PartialEq)]
pub struct HoldSettings {
    /// Stiffness, N·m/rad.
    pub stiffness_nm_per_rad: f64,
    /// Damping, N·m·s/rad.
    pub damping_nm_s_per_rad: f64,
    /// Gravity compensation from this model (same joint count), or none.
    pub gravity: Option<Robot>,
}

/// Everything a [`crate::LoopCore`] is configured with.
#[derive(Debug, Clone, PartialEq)]
pub struct LoopSettings {
    /// Control period, ns.
    pub period_ns: u64,
    /// Set the LOCKSTEP status bit (the shell waits for each answer).
    pub lockstep: bool,
    /// The command watchdog.
    pub watchdog: WatchdogSettings,
    /// The per-joint limits.
    pub limits: JointLimits,
    /// The hold stage.
    pub hold: HoldSettings,
}

/// A setting out of its bounds.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{field} = {value}: {expected}")]
pub struct LoopSettingsError {
    /// The field, as the configuration file names it.
    pub field: String,
    /// Its value.
    pub value: String,
    /// What is allowed.
    pub expected: &'static str,
}

impl LoopSettings {
    /// Checks every bound for a loop of `n` joints; the error names the field.
    pub fn validate(&self, n: usize) -> Result<(), LoopSettingsError> {
        let bad = |field: String, value: String, expected| {
            Err(LoopSettingsError {
                field,
                value,
                expected,
            })
        };
        if self.period_ns == 0 || self.period_ns > 1_000_000_000 {
            return bad(
                "period".into(),
                format!("{} ns", self.period_ns),
                "1 ns to 1 s",
            );
        }
        let w = &self.watchdog;
        if w.command_max_age_cycles > MAX_WATCHDOG_CYCLES {
            return bad(
                "command_max_age_cycles".into(),
                w.command_max_age_cycles.to_string(),
                "at most 1000 cycles",
            );
        }
        if w.reuse_cycles > MAX_WATCHDOG_CYCLES {
            return bad(
                "reuse_cycles".into(),
                w.reuse_cycles.to_string(),
                "at most 1000 cycles",
            );
        }
        if w.timeout_cycles < u64::from(w.reuse_cycles) || w.timeout_cycles > 1_000_000 {
            return bad(
                "hold (timeout cycles)".into(),
                w.timeout_cycles.to_string(),
                "at least reuse_cycles and at most 1e6 cycles",
            );
        }
        if w.stall_cycles == 0 || w.stall_cycles > 1_000_000 {
            return bad(
                "stall (cycles)".into(),
                w.stall_cycles.to_string(),
                "1 to 1e6 cycles",
            );
        }
        let l = &self.limits;
        for j in 0..n {
            let name = |what: &str| format!("joint {} {what}", j + 1);
            if !(l.tau_max_nm[j].is_finite() && l.tau_max_nm[j] > 0.0) {
                return bad(
                    name("torque limit"),
                    l.tau_max_nm[j].to_string(),
                    "a finite torque > 0 N·m",
                );
            }
            if l.slew_nm_per_cycle[j].is_nan() || l.slew_nm_per_cycle[j] <= 0.0 {
                return bad(
                    name("torque slew"),
                    l.slew_nm_per_cycle[j].to_string(),
                    "> 0 N·m per cycle",
                );
            }
            if l.velocity_max_rad_s[j].is_nan() || l.velocity_max_rad_s[j] <= 0.0 {
                return bad(
                    name("velocity limit"),
                    l.velocity_max_rad_s[j].to_string(),
                    "> 0 rad/s",
                );
            }
            if l.position_min_rad[j].is_nan()
                || l.position_max_rad[j].is_nan()
                || l.position_min_rad[j] >= l.position_max_rad[j]
            {
                return bad(
                    name("position limits"),
                    format!("[{}, {}]", l.position_min_rad[j], l.position_max_rad[j]),
                    "min < max, in rad",
                );
            }
        }
        if l.position_margin_rad.is_nan() || l.position_margin_rad <= 0.0 {
            return bad(
                "position_margin_rad".into(),
                l.position_margin_rad.to_string(),
                "> 0 rad (inf: none)",
            );
        }
        if l.feedback_jump_factor.is_nan() || l.feedback_jump_factor < 1.0 {
            return bad(
                "max_feedback_step_factor".into(),
                l.feedback_jump_factor.to_string(),
                "≥ 1",
            );
        }
        let h = &self.hold;
        for (field, v) in [
            ("hold stiffness", h.stiffness_nm_per_rad),
            ("hold damping", h.damping_nm_s_per_rad),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(field.into(), v.to_string(), "finite and ≥ 0");
            }
        }
        if let Some(r) = &h.gravity {
            if r.n() != n {
                return bad(
                    "hold gravity model".into(),
                    format!("{} joints", r.n()),
                    "the loop's joint count",
                );
            }
        }
        Ok(())
    }
}

impl LoopSettings {
    /// Torque limits only, no hold stage: commands are reused for `timeout_cycles − 1` missed
    /// cycles and may answer a state that many cycles old; the `timeout_cycles`-th missed cycle
    /// latches `CommandTimeout`. What the simulator uses without a cabinet.
    pub fn simple(period_ns: u64, tau_max_nm: &[f64], timeout_cycles: u32) -> Self {
        let t = timeout_cycles.max(1);
        LoopSettings {
            period_ns,
            lockstep: false,
            watchdog: WatchdogSettings {
                command_max_age_cycles: t - 1,
                reuse_cycles: t - 1,
                timeout_cycles: u64::from(t - 1),
                stall_cycles: u64::from(t - 1).max(1),
            },
            limits: JointLimits::torque_only(tau_max_nm),
            hold: HoldSettings {
                stiffness_nm_per_rad: 0.0,
                damping_nm_s_per_rad: 0.0,
                gravity: None,
            },
        }
    }
}
