//! [`CycleStats`]: mean, p99 and max of per-cycle durations, without allocating per cycle.

/// Collects durations (s) into a preallocated window; [`CycleStats::summary`] reads it and
/// [`CycleStats::reset`] starts a new window (once per diagnostics report).
#[derive(Debug, Clone)]
pub struct CycleStats {
    samples: Vec<f64>,
    scratch: Vec<f64>,
    len: usize,
    count: u64,
    sum: f64,
    max: f64,
}

/// The statistics of one window.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Summary {
    /// Samples in the window.
    pub count: u64,
    /// Mean, s.
    pub mean: f64,
    /// Median, s (over the kept samples).
    pub p50: f64,
    /// 99th percentile, s (over the kept samples).
    pub p99: f64,
    /// Maximum, s (over every sample of the window).
    pub max: f64,
}

impl CycleStats {
    /// A window keeping up to `capacity` samples for percentiles (mean and max see all).
    pub fn with_capacity(capacity: usize) -> Self {
        CycleStats {
            samples: vec![0.0; capacity.max(1)],
            scratch: vec![0.0; capacity.max(1)],
            len: 0,
            count: 0,
            sum: 0.0,
            max: 0.0,
        }
    }

    /// Adds one sample, s. Allocation-free.
    #[inline]
    pub fn record(&mut self, seconds: f64) {
        if self.len < self.samples.len() {
            self.samples[self.len] = seconds;
            self.len += 1;
        } else {
            // Window full: overwrite in a rotating fashion so late samples still count.
            let i = (self.count as usize) % self.samples.len();
            self.samples[i] = seconds;
        }
        self.count += 1;
        self.sum += seconds;
        if seconds > self.max {
            self.max = seconds;
        }
    }

    /// Mean, p50, p99 and max of the current window.
    pub fn summary(&mut self) -> Summary {
        if self.count == 0 {
            return Summary::default();
        }
        let kept = &mut self.scratch[..self.len];
        kept.copy_from_slice(&self.samples[..self.len]);
        kept.sort_unstable_by(|a, b| a.total_cmp(b));
        let pick =
            |p: f64| kept[((p * (kept.len() - 1) as f64).round() as usize).min(kept.len() - 1)];
        Summary {
            count: self.count,
            mean: self.sum / self.count as f64,
            p50: pick(0.5),
            p99: pick(0.99),
            max: self.max,
        }
    }

    /// Starts a new window.
    pub fn reset(&mut self) {
        self.len = 0;
        self.count = 0;
        self.sum = 0.0;
        self.max = 0.0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn summary_gives_mean_percentiles_and_max_of_the_window() {
        let mut sut = CycleStats::with_capacity(1000);
        for i in 1..=100 {
            sut.record(i as f64);
        }
        let s = sut.summary();
        assert_eq!(s.count, 100);
        assert_eq!(s.mean, 50.5);
        assert_eq!(s.max, 100.0);
        assert_eq!(s.p99, 99.0);
        assert!((s.p50 - 50.0).abs() <= 1.0);
        sut.reset();
        assert_eq!(sut.summary(), Summary::default());
    }
}
