//! [`VelocityEstimate`]: the velocity an emulated drive reports (0x606C), as a drive computes
//! it from its encoder.
//!
//! A drive has no velocity sensor: it differentiates encoder counts. With a window of N cycles
//! (`velocity_window_cycles` of the cabinet's `[[axis]]`) the reported velocity is the position
//! difference over the last N cycles, `(c_k − c_{k−N}) / (N · dt)` counts/s, rounded: quantised
//! to one count per window and lagging by half the window, as on a drive without a velocity
//! observer. A window of 0 reports the sensed velocity itself (an ideal estimate, the default).
//!
//! Fixed-size history, nothing allocates.

/// The longest velocity window, cycles.
pub const MAX_VELOCITY_WINDOW: u32 = 64;

const SLOTS: usize = MAX_VELOCITY_WINDOW as usize + 1;

/// A drive's velocity estimate from its encoder counts; see the module doc.
#[derive(Debug, Clone)]
pub struct VelocityEstimate {
    window: usize,
    counts: [i32; SLOTS],
    next: usize,
    filled: usize,
}

impl VelocityEstimate {
    /// An estimate over `window` cycles (0 = the sensed velocity; at most
    /// [`MAX_VELOCITY_WINDOW`], larger values are clamped).
    pub fn new(window: u32) -> Self {
        VelocityEstimate {
            window: window.min(MAX_VELOCITY_WINDOW) as usize,
            counts: [0; SLOTS],
            next: 0,
            filled: 0,
        }
    }

    /// Records this cycle's encoder position, counts.
    pub fn record(&mut self, counts: i32) {
        self.counts[self.next] = counts;
        self.next = (self.next + 1) % SLOTS;
        self.filled = (self.filled + 1).min(SLOTS);
    }

    /// The velocity to report, counts/s: `sensed` (counts/s) with a window of 0, before two
    /// positions were recorded, or without a cycle time `dt` (s) yet; else the difference over
    /// the window (or over the positions recorded so far, if fewer).
    pub fn counts_per_s(&self, sensed: i32, dt: f64) -> i32 {
        if self.window == 0 || self.filled < 2 || dt <= 0.0 {
            return sensed;
        }
        let span = self.window.min(self.filled - 1);
        let newest = (self.next + SLOTS - 1) % SLOTS;
        let oldest = (newest + SLOTS - span) % SLOTS;
        let diff = self.counts[newest].wrapping_sub(self.counts[oldest]) as f64;
        let v = (diff / (span as f64 * dt)).round();
        v.clamp(i32::MIN as f64, i32::MAX as f64) as i32
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_zero_window_reports_the_sensed_velocity() {
        let mut v = VelocityEstimate::new(0);
        v.record(0);
        v.record(100);
        assert_eq!(v.counts_per_s(1234, 0.001), 1234);
    }

    #[test]
    fn the_estimate_is_the_difference_over_the_window_quantised_to_one_count() {
        // 2.5 counts per 1 ms cycle = 2500 counts/s; one cycle sees 2 or 3 counts.
        let mut one = VelocityEstimate::new(1);
        let mut four = VelocityEstimate::new(4);
        let mut seen = Vec::new();
        for k in 0..12 {
            let c = (k as f64 * 2.5).floor() as i32;
            one.record(c);
            four.record(c);
            if k >= 4 {
                seen.push(one.counts_per_s(0, 0.001));
                assert_eq!(four.counts_per_s(0, 0.001), 2500, "cycle {k}");
            }
        }
        assert!(seen.iter().all(|&v| v == 2000 || v == 3000), "{seen:?}");
    }

    #[test]
    fn a_drive_with_a_window_reports_its_encoder_differentiated() {
        use crate::drive::{DriveModel, DriveParams};
        use crate::units::AxisUnits;
        let units = AxisUnits {
            rated_torque_nm: 1.0,
            gear_ratio: 100.0,
            counts_per_rev: 4096,
            direction: 1,
        };
        let mut p = DriveParams::new(units, 80.0);
        p.velocity_window_cycles = 2;
        let mut d = DriveModel::new(p);
        let mut ideal = DriveModel::new(DriveParams::new(units, 80.0));
        let qd = 0.01; // rad/s: 652 counts/s, 0.65 counts per cycle
        for k in 0..10 {
            let q = qd * k as f64 * 0.001;
            for m in [&mut d, &mut ideal] {
                m.tick(0.001, q, qd, 1.0);
                m.sense(q, qd);
            }
        }
        assert_eq!(
            ideal.inputs().velocity_actual,
            652,
            "the sensed velocity, rounded"
        );
        let v = d.inputs().velocity_actual;
        assert!(
            v % 500 == 0,
            "one count per 2 ms window is 500 counts/s: {v}"
        );
    }

    #[test]
    fn before_a_full_window_the_positions_recorded_so_far_count() {
        let mut v = VelocityEstimate::new(10);
        v.record(5);
        assert_eq!(
            v.counts_per_s(77, 0.001),
            77,
            "one position: the sensed velocity"
        );
        v.record(8);
        v.record(11);
        assert_eq!(v.counts_per_s(77, 0.001), 3000);
        assert_eq!(v.counts_per_s(77, 0.0), 77, "no cycle time yet");
    }
}
