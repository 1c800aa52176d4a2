//! The health of a run: did the controller track *without* fighting its actuators?
//!
//! The planner's "reached" says the goal was met, not how. A controller in a torque limit cycle
//! — bang-bang through a slew limiter, or hunting between a drive's torque steps — can still
//! bring the error inside the tolerance while the arm vibrates. So, per joint, over the samples
//! after the approach (`t ≥ min(approach_time_s, steady_state_from_s)`; a run that approaches
//! late, or never, is judged from `steady_state_from_s`, so that a slow approach cannot hide
//! the limiters that made it slow):
//!
//! - `reversals_per_s`: how often the commanded torque's increment Δτ_k = τ_{k+1} − τ_k changes
//!   sign, counting only increments larger than a dead band (0.5 % of the joint's torque limit,
//!   so that quantisation dither and sensor noise do not count);
//! - `variation_per_limit_per_s`: the total variation Σ|Δτ_k| per second divided by the joint's
//!   torque limit — how many full-scale swings per second the torque makes.
//!
//! A joint is in a **torque limit cycle** when both are high: at least 10 reversals per second
//! (an oscillation of 5 Hz or faster) *and* at least 5 torque limits of variation per second.
//! The two conditions separate the cases that one alone would confuse: a smooth fast trajectory
//! has a large variation but few reversals; dither around a drive's torque step reverses every
//! cycle with a tiny variation. On the paper scenario the simulator's joints make no reversal
//! beyond the dead band and 0.06–0.19 limits per second; the relay oscillation through the
//! emulated cabinet's slew limiter (`launch/cabinets/emulated.toml`) makes about 29 reversals and
//! 44–51 limits per second on joints 1 and 2.
//!
//! Limiter activity: `limiter_active_fraction`, per joint, is the fraction of the cycles after
//! the approach in which any limiter changed the joint's torque — the controller's saturation
//! or slew (the command's `limited` bits) or the loop's clamp, soft limit or slew (the state's).
//! A controller that fits its actuator keeps it near 0; above [`MAX_LIMITER_ACTIVE_FRACTION`]
//! (5 %) the torque is shaped by limiters rather than by the law.
//!
//! A limit cycle can also come in **bursts**: a disturbance (a phantom error from a stale sample,
//! a lost command) sets a joint ringing at its slew limit for a few tens of cycles, then it
//! settles. Averaged over a 10 s run that is nothing, but the torque plot shows it. So the same
//! two figures are also taken over every window of `burst_window_s` (50 ms): at least 10
//! reversals (a 100 Hz oscillation or faster) *and* half a torque limit of variation in one
//! window is a **ringing burst**, named with its time. On the paper scenario the simulator and
//! the emulated cabinets (realtime and lockstep) make at most 2 reversals in any window after
//! the approach (and up to 0.63 limits of variation, in smooth swings). The emulated cabinet's
//! simulator with lost and late frames, while a stale sample still went out under a new stamp,
//! rang on every joint 1 ms after the first late frame: 28–30 reversals, 1.0–3.6 limits.
//!
//! A run that reaches its goal with a limit cycle or a ringing burst, or limiter activity over
//! 5 %, on any joint is **reached, unhealthy**: the summary names the joint and the figures, and
//! `arm launch` exits 4.

use serde::{Deserialize, Serialize};

/// The thresholds of the limit-cycle check (see the module doc).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct OscillationCriteria {
    /// Dead band of Δτ, as a fraction of the joint's torque limit (0.005).
    pub deadband_fraction: f64,
    /// Reversals of Δτ per second at or above which the torque oscillates (10).
    pub min_reversals_per_s: f64,
    /// Total variation per second, in torque limits, at or above which it matters (5).
    pub min_variation_per_limit_per_s: f64,
    /// The window of the burst check, s (0.05).
    pub burst_window_s: f64,
    /// Reversals in one window at or above which the torque rings (10).
    pub min_burst_reversals: u32,
    /// Variation in one window, in torque limits, at or above which the ringing matters (0.5).
    pub min_burst_variation_per_limit: f64,
}

impl Default for OscillationCriteria {
    fn default() -> Self {
        OscillationCriteria {
            deadband_fraction: 0.005,
            min_reversals_per_s: 10.0,
            min_variation_per_limit_per_s: 5.0,
            burst_window_s: 0.05,
            min_burst_reversals: 10,
            min_burst_variation_per_limit: 0.5,
        }
    }
}

/// One joint's torque oscillation figures.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct JointOscillation {
    /// Sign changes of Δτ (beyond the dead band) per second.
    pub reversals_per_s: f64,
    /// Σ|Δτ| per second over the torque limit, 1/s.
    pub variation_per_limit_per_s: f64,
    /// Both at or over their thresholds.
    pub limit_cycle: bool,
    /// The most reversals in one burst window.
    #[serde(default)]
    pub burst_reversals: u32,
    /// The variation in that window, in torque limits.
    #[serde(default)]
    pub burst_variation_per_limit: f64,
    /// When that window starts, s (the time axis of the samples given).
    #[serde(default)]
    pub burst_at_s: f64,
    /// The window's reversals and variation both at or over their thresholds.
    #[serde(default)]
    pub ringing: bool,
}

impl JointOscillation {
    /// A limit cycle, sustained or in a burst.
    pub fn unhealthy(&self) -> bool {
        self.limit_cycle || self.ringing
    }
}

/// The oscillation figures of one joint's commanded torque `tau` (N·m) sampled at the times
/// `t` (s, increasing, one per cycle), for a joint whose torque limit is `tau_max_nm`.
pub fn torque_oscillation(
    t: &[f64],
    tau: &[f64],
    tau_max_nm: f64,
    c: &OscillationCriteria,
) -> JointOscillation {
    let len = tau.len().min(t.len());
    let duration_s = if len > 0 { t[len - 1] - t[0] } else { 0.0 };
    if len < 3 || duration_s <= 0.0 || tau_max_nm <= 0.0 || !tau_max_nm.is_finite() {
        return JointOscillation::default();
    }
    let deadband = c.deadband_fraction * tau_max_nm;
    // Per increment k (from sample k to k + 1): its size and whether it reversed the last one
    // beyond the dead band.
    let mut reversed = vec![false; len - 1];
    let mut size = vec![0.0; len - 1];
    let mut last_sign = 0.0f64;
    for k in 0..len - 1 {
        let d = tau[k + 1] - tau[k];
        size[k] = d.abs();
        if d.abs() > deadband {
            let sign = d.signum();
            reversed[k] = last_sign != 0.0 && sign != last_sign;
            last_sign = sign;
        }
    }
    let reversals = reversed.iter().filter(|r| **r).count();
    let variation: f64 = size.iter().sum();
    let reversals_per_s = reversals as f64 / duration_s;
    let variation_per_limit_per_s = variation / duration_s / tau_max_nm;
    // The burst window as a number of increments, from the mean sample spacing.
    let window =
        ((c.burst_window_s / (duration_s / (len - 1) as f64)).round() as usize).clamp(1, len - 1);
    let rings = |reversals: u32, variation: f64| {
        reversals >= c.min_burst_reversals
            && variation / tau_max_nm >= c.min_burst_variation_per_limit
    };
    let (mut in_window, mut var_window) = (0u32, 0.0);
    // The worst window: a ringing one before any other (one with many reversals of dither
    // must not hide a real ring elsewhere), then the most reversals, then the most variation.
    let (mut best, mut best_var, mut best_at) = (0u32, 0.0, 0usize);
    for k in 0..len - 1 {
        in_window += u32::from(reversed[k]);
        var_window += size[k];
        if k >= window {
            in_window -= u32::from(reversed[k - window]);
            var_window -= size[k - window];
        }
        let key = (rings(in_window, var_window), in_window, var_window);
        if k + 1 >= window && key > (rings(best, best_var), best, best_var) {
            (best, best_var, best_at) = (in_window, var_window, k + 1 - window);
        }
    }
    let burst_variation_per_limit = best_var.max(0.0) / tau_max_nm;
    JointOscillation {
        reversals_per_s,
        variation_per_limit_per_s,
        limit_cycle: reversals_per_s >= c.min_reversals_per_s
            && variation_per_limit_per_s >= c.min_variation_per_limit_per_s,
        burst_reversals: best,
        burst_variation_per_limit,
        burst_at_s: t[best_at],
        ringing: rings(best, best_var),
    }
}

/// Limiter activity after the approach above which a run is unhealthy (fraction of cycles).
pub const MAX_LIMITER_ACTIVE_FRACTION: f64 = 0.05;

/// Per joint (`n`), the fraction of `limited` masks (bit j: joint j) with the joint's bit set.
pub fn limiter_active_fraction(limited: &[u32], n: usize) -> Vec<f64> {
    (0..n)
        .map(|j| {
            let active = limited.iter().filter(|m| *m >> j & 1 == 1).count();
            if limited.is_empty() {
                0.0
            } else {
                active as f64 / limited.len() as f64
            }
        })
        .collect()
}

/// The reason a run is unhealthy because limiters acted on joint `joint` (0-based) in
/// `fraction` of the cycles.
pub fn limiter_reason(joint: usize, fraction: f64) -> String {
    format!(
        "joint {}: limiters changed the torque in {:.1} % of the cycles after the approach (over {:.0} %)",
        joint + 1,
        fraction * 100.0,
        MAX_LIMITER_ACTIVE_FRACTION * 100.0
    )
}

/// The reason a run is unhealthy because of joint `joint` (0-based), for the summary: the
/// sustained limit cycle if there is one, else the worst ringing burst.
pub fn limit_cycle_reason(joint: usize, o: &JointOscillation) -> String {
    if o.limit_cycle || !o.ringing {
        return format!(
            "joint {}: torque limit cycle ({:.0} reversals/s, {:.1} torque limits/s of variation)",
            joint + 1,
            o.reversals_per_s,
            o.variation_per_limit_per_s
        );
    }
    format!(
        "joint {}: torque rang at {:.3} s ({} reversals, {:.1} torque limits of variation in {:.0} ms)",
        joint + 1,
        o.burst_at_s,
        o.burst_reversals,
        o.burst_variation_per_limit,
        OscillationCriteria::default().burst_window_s * 1e3
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn limiter_activity_is_counted_per_joint_bit() {
        // joint 1 limited in 2 of 4 cycles, joint 3 in 1, joint 2 never.
        let masks = [0b001, 0b101, 0, 0];
        assert_eq!(limiter_active_fraction(&masks, 3), vec![0.5, 0.0, 0.25]);
        assert_eq!(limiter_active_fraction(&[], 2), vec![0.0, 0.0]);
        assert!(
            limiter_reason(0, 0.5).starts_with("joint 1: limiters changed the torque in 50.0 %")
        );
    }

    const DT: f64 = 1e-3;

    fn signal(seconds: f64, f: impl Fn(f64) -> f64) -> (Vec<f64>, f64) {
        let n = (seconds / DT) as usize;
        (
            (0..n).map(|k| f(k as f64 * DT)).collect(),
            (n - 1) as f64 * DT,
        )
    }

    fn check(tau: &(Vec<f64>, f64)) -> JointOscillation {
        let t: Vec<f64> = (0..tau.0.len()).map(|k| k as f64 * DT).collect();
        torque_oscillation(&t, &tau.0, 186.4, &OscillationCriteria::default())
    }

    #[test]
    fn a_relay_oscillation_through_a_slew_limit_is_a_limit_cycle() {
        // ±186 N·m as a triangle, at the emulated cabinet's 15 Hz and at 50 Hz.
        for hz in [15.0, 50.0] {
            let tri = signal(2.0, |t| {
                let x = t * hz;
                186.0 * (4.0 * (x - (x + 0.5).floor()).abs() - 1.0)
            });
            let o = check(&tri);
            assert!(o.limit_cycle, "{hz} Hz: {o:?}");
            assert!((o.reversals_per_s - 2.0 * hz).abs() < 2.0, "{hz} Hz: {o:?}");
            assert!(
                (o.variation_per_limit_per_s - 4.0 * hz).abs() < 2.0,
                "{hz} Hz: {o:?}"
            );
        }
    }

    #[test]
    fn smooth_tracking_torque_with_noise_is_healthy() {
        // The paper's disturbance-like load: 30 N·m at 0.5 Hz, plus ±0.05 N·m of dither.
        let smooth = signal(5.0, |t| {
            let dither = if (t / DT) as u64 % 2 == 0 {
                0.05
            } else {
                -0.05
            };
            30.0 * (std::f64::consts::PI * t).sin() + dither
        });
        let o = check(&smooth);
        assert!(!o.limit_cycle, "{o:?}");
        assert!(o.variation_per_limit_per_s < 1.0, "{o:?}");
    }

    #[test]
    fn dither_between_drive_torque_steps_is_below_the_dead_band() {
        // Half a newton-metre up and down every cycle (a coarse drive's steps, hunting).
        let dither = signal(2.0, |t| if (t / DT) as u64 % 2 == 0 { 10.0 } else { 10.5 });
        let o = check(&dither);
        assert_eq!(o.reversals_per_s, 0.0, "{o:?}");
        assert!(!o.limit_cycle, "{o:?}");
    }

    #[test]
    fn a_small_oscillation_above_the_dead_band_reverses_but_is_no_limit_cycle() {
        // 1 N·m square wave at 125 Hz: 250 reversals/s, 1.3 torque limits/s of variation.
        let small = signal(2.0, |t| if (t / DT) as u64 % 8 < 4 { 0.0 } else { 1.0 });
        let o = check(&small);
        assert!(o.reversals_per_s > 240.0, "{o:?}");
        assert!(o.variation_per_limit_per_s < 2.0, "{o:?}");
        assert!(!o.limit_cycle);
    }

    #[test]
    fn a_fast_monotone_swing_is_no_limit_cycle() {
        // Full scale to full scale in 0.2 s, five times a second, in one direction each.
        let ramp = signal(1.0, |t| {
            186.0 * (2.0 * std::f64::consts::PI * 2.5 * t).sin()
        });
        let o = check(&ramp);
        assert!(o.variation_per_limit_per_s > 5.0, "{o:?}");
        assert!(o.reversals_per_s < 10.0, "{o:?}");
        assert!(!o.limit_cycle);
    }

    #[test]
    fn too_few_samples_or_no_limit_give_no_figures() {
        let c = OscillationCriteria::default();
        assert_eq!(
            torque_oscillation(&[0.0, 1.0], &[1.0, -1.0], 10.0, &c),
            JointOscillation::default()
        );
        assert_eq!(
            torque_oscillation(&[0.0, 0.5, 1.0], &[1.0, -1.0, 1.0], 0.0, &c),
            JointOscillation::default()
        );
    }

    #[test]
    fn a_short_ring_at_the_slew_limit_in_a_quiet_run_is_a_ringing_burst_named_with_its_time() {
        // 10 s of smooth torque with 12 cycles of ±10 N·m every other cycle from 3 s on (what a
        // stale sample under a new stamp set off): nothing in the run's averages, a burst in
        // its window.
        let ring = signal(10.0, |t| {
            let k = (t / DT).round() as i64 - 3000;
            let base = 30.0 * (0.5 * t).sin();
            if (0..12).contains(&k) {
                base + if k % 2 == 0 { 10.0 } else { -10.0 }
            } else {
                base
            }
        });
        let o = check(&ring);
        assert!(!o.limit_cycle, "{o:?}");
        assert!(o.reversals_per_s < 2.0, "{o:?}");
        assert!(o.ringing, "{o:?}");
        assert!(o.burst_reversals >= 11, "{o:?}");
        assert!((o.burst_at_s - 3.0).abs() <= 0.05, "{o:?}");
        let why = limit_cycle_reason(0, &o);
        assert!(why.starts_with("joint 1: torque rang at 2.9"), "{why}");
        // The same ring half the size stays under the variation threshold: 12 cycles of
        // ±2 N·m are 0.25 torque limits here.
        let small = signal(10.0, |t| {
            let k = (t / DT).round() as i64 - 3000;
            if (0..12).contains(&k) && k % 2 == 0 {
                2.0
            } else {
                0.0
            }
        });
        let o = check(&small);
        assert!(o.burst_reversals >= 10 && !o.ringing, "{o:?}");
        // Dither beyond the dead band reverses more often than the ring (every cycle for
        // 0.2 s at 1 s, a tenth of a torque limit's swing in 50 ms) and must not hide it.
        let both = signal(10.0, |t| {
            let k = (t / DT).round() as i64;
            match k {
                1000..1200 if k % 2 == 0 => 0.5,
                1000..1200 => -0.5,
                3000..3012 if k % 2 == 0 => 10.0,
                3000..3012 => -10.0,
                _ => 0.0,
            }
        });
        let o = check(&both);
        assert!(o.ringing, "{o:?}");
        assert!((o.burst_at_s - 3.0).abs() <= 0.05, "{o:?}");
    }
}
