//! Latency statistics of one benchmark path: an HDR histogram of nanosecond samples, the
//! summary row written to `latency.json`, ratios to a baseline, and the change between two runs.
//!
//! # Examples
//!
//! ```
//! use arm_launch::bench::stats::{Latency, PathResult};
//! let mut sut = Latency::new();
//! for ns in [1_000, 2_000, 3_000] {
//!     sut.record_ns(ns);
//! }
//! let row = PathResult::from_latency("iox/event", "event", &sut);
//! assert_eq!(row.samples, 3);
//! assert!((row.p50_us - 2.0).abs() < 0.01);
//! ```

use hdrhistogram::Histogram;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// Highest value a histogram tracks, ns (60 s: anything longer is clamped).
const HIGHEST_NS: u64 = 60_000_000_000;

/// A latency distribution in nanoseconds (3 significant digits, 1 ns .. 60 s).
#[derive(Debug, Clone)]
pub struct Latency {
    hist: Histogram<u64>,
}

impl Default for Latency {
    fn default() -> Self {
        Self::new()
    }
}

impl Latency {
    /// An empty distribution. Allocates once; recording never allocates.
    pub fn new() -> Self {
        Latency {
            hist: Histogram::new_with_bounds(1, HIGHEST_NS, 3).expect("static histogram bounds"),
        }
    }

    /// Adds one sample, ns (0 is recorded as 1 ns, values over 60 s as 60 s).
    #[inline]
    pub fn record_ns(&mut self, ns: u64) {
        self.hist.saturating_record(ns.clamp(1, HIGHEST_NS));
    }

    /// Adds every sample of `other`.
    pub fn merge(&mut self, other: &Latency) {
        // Same bounds on both sides: adding cannot fail.
        let _ = self.hist.add(&other.hist);
    }

    /// Number of samples.
    pub fn len(&self) -> u64 {
        self.hist.len()
    }

    /// True if nothing was recorded.
    pub fn is_empty(&self) -> bool {
        self.hist.is_empty()
    }

    /// The value at quantile `q` (0..=1), µs; 0 when empty.
    pub fn quantile_us(&self, q: f64) -> f64 {
        if self.is_empty() {
            return 0.0;
        }
        self.hist.value_at_quantile(q) as f64 / 1000.0
    }

    /// The largest sample, µs; 0 when empty.
    pub fn max_us(&self) -> f64 {
        if self.is_empty() {
            return 0.0;
        }
        self.hist.max() as f64 / 1000.0
    }

    /// The mean, µs; 0 when empty.
    pub fn mean_us(&self) -> f64 {
        if self.is_empty() {
            return 0.0;
        }
        self.hist.mean() / 1000.0
    }

    /// The empirical CDF as `(value_us, fraction ≤ value)` points, one per recorded bucket,
    /// in increasing order (for plots).
    pub fn cdf_us(&self) -> Vec<(f64, f64)> {
        let n = self.len() as f64;
        if n == 0.0 {
            return Vec::new();
        }
        let mut out = Vec::new();
        let mut seen = 0u64;
        for v in self.hist.iter_recorded() {
            seen += v.count_at_value();
            out.push((
                self.hist.highest_equivalent(v.value_iterated_to()) as f64 / 1000.0,
                seen as f64 / n,
            ));
        }
        out
    }
}

/// One row of `latency.json`: the summary of one measured path.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PathResult {
    /// Path name, e.g. `iox/event`, `loop/lockstep/rbf`.
    pub path: String,
    /// Wait strategy: `event`, `spin`, `blocking` (sockets) or `-`.
    pub wait: String,
    /// Samples measured (0 if skipped).
    pub samples: u64,
    /// Median, µs.
    pub p50_us: f64,
    /// 90th percentile, µs.
    pub p90_us: f64,
    /// 99th percentile, µs.
    pub p99_us: f64,
    /// 99.9th percentile, µs.
    pub p999_us: f64,
    /// Maximum, µs.
    pub max_us: f64,
    /// The path this one is compared with, if any.
    pub baseline: Option<String>,
    /// `p50 / baseline p50`, if there is a baseline with samples.
    pub ratio_p50: Option<f64>,
    /// Why the path was not measured (binary missing, start-up failed, …).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub skipped: Option<String>,
    /// Free text: what the numbers mean, limits hit.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub note: Option<String>,
    /// Further figures of the path (`sim_speed`, `deadline_misses`, `jitter_p99_us`, …).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub extra: BTreeMap<String, f64>,
}

impl PathResult {
    /// The summary of `lat` for path `path` measured with wait strategy `wait`.
    pub fn from_latency(path: &str, wait: &str, lat: &Latency) -> Self {
        PathResult {
            path: path.to_string(),
            wait: wait.to_string(),
            samples: lat.len(),
            p50_us: lat.quantile_us(0.50),
            p90_us: lat.quantile_us(0.90),
            p99_us: lat.quantile_us(0.99),
            p999_us: lat.quantile_us(0.999),
            max_us: lat.max_us(),
            baseline: None,
            ratio_p50: None,
            skipped: None,
            note: None,
            extra: BTreeMap::new(),
        }
    }

    /// A row for a path that could not be measured, saying why.
    pub fn skipped(path: &str, wait: &str, reason: impl Into<String>) -> Self {
        let mut r = PathResult::from_latency(path, wait, &Latency::new());
        r.skipped = Some(reason.into());
        r
    }

    /// Names `baseline` as this path's baseline (the ratio is filled by [`fill_ratios`]).
    pub fn with_baseline(mut self, baseline: &str) -> Self {
        self.baseline = Some(baseline.to_string());
        self
    }

    /// Adds a note.
    pub fn with_note(mut self, note: impl Into<String>) -> Self {
        self.note = Some(note.into());
        self
    }
}

/// `a / b`, or `None` when `b` is not a positive finite number.
pub fn ratio(a: f64, b: f64) -> Option<f64> {
    (b.is_finite() && b > 0.0 && a.is_finite()).then(|| a / b)
}

/// Fills `ratio_p50` of every row whose `baseline` names a measured row of `rows`.
pub fn fill_ratios(rows: &mut [PathResult]) {
    let p50: BTreeMap<String, (u64, f64)> = rows
        .iter()
        .map(|r| (r.path.clone(), (r.samples, r.p50_us)))
        .collect();
    for r in rows.iter_mut() {
        r.ratio_p50 = match (&r.baseline, r.samples) {
            (Some(b), n) if n > 0 => match p50.get(b) {
                Some(&(bn, bp50)) if bn > 0 => ratio(r.p50_us, bp50),
                _ => None,
            },
            _ => None,
        };
    }
}

/// A path's p50 against its baseline's, measured in interleaved rounds (baseline, path,
/// baseline, path, …) so that a shared machine's minute-to-minute swings fall on both alike:
/// one ratio per round, summarised by its median and range.
#[derive(Debug, Clone, PartialEq)]
pub struct RoundRatios {
    /// The path (`loop/lockstep/rbf`).
    pub path: String,
    /// Its baseline (`iox/event`).
    pub baseline: String,
    /// Samples per side and round.
    pub samples_per_round: usize,
    /// Per round: (path p50, baseline p50), µs.
    pub rounds: Vec<(f64, f64)>,
}

impl RoundRatios {
    /// The ratio of each round (path p50 / baseline p50).
    pub fn ratios(&self) -> Vec<f64> {
        self.rounds
            .iter()
            .filter(|(_, b)| *b > 0.0)
            .map(|(p, b)| p / b)
            .collect()
    }

    /// Median, smallest and largest ratio over the rounds; `None` without a round.
    pub fn spread(&self) -> Option<(f64, f64, f64)> {
        let mut r = self.ratios();
        if r.is_empty() {
            return None;
        }
        r.sort_by(f64::total_cmp);
        let n = r.len();
        let median = if n % 2 == 1 {
            r[n / 2]
        } else {
            0.5 * (r[n / 2 - 1] + r[n / 2])
        };
        Some((median, r[0], r[n - 1]))
    }

    /// One line for the terminal.
    pub fn render(&self) -> String {
        match self.spread() {
            Some((median, lo, hi)) => format!(
                "interleaved: {} against {} in {} rounds of {} samples each (baseline, path, \
                 baseline, …): p50 ratio median {median:.2}x, range {lo:.2}-{hi:.2}x (p50 µs \
                 per round, path/baseline: {})",
                self.path,
                self.baseline,
                self.rounds.len(),
                self.samples_per_round,
                self.rounds
                    .iter()
                    .map(|(p, b)| format!("{p:.2}/{b:.2}"))
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
            None => format!(
                "interleaved: {} against {}: no round measured",
                self.path, self.baseline
            ),
        }
    }
}

/// Why `latency.json` could not be written or read.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum LatencyFileError {
    /// The file could not be read or written.
    #[error("'{path}': {source}")]
    Io {
        /// The file.
        path: String,
        /// The OS error.
        source: std::io::Error,
    },
    /// The file is not a JSON array of path rows.
    #[error("'{path}': not a latency.json file: {reason}")]
    Parse {
        /// The file.
        path: String,
        /// serde_json's reason (with line and column).
        reason: String,
    },
}

/// Serializes the rows as a pretty JSON array.
pub fn to_json(rows: &[PathResult]) -> String {
    serde_json::to_string_pretty(rows).expect("path rows always serialize")
}

/// Parses a JSON array of rows; `origin` names the source in the error.
pub fn from_json(text: &str, origin: &str) -> Result<Vec<PathResult>, LatencyFileError> {
    serde_json::from_str(text).map_err(|e| LatencyFileError::Parse {
        path: origin.to_string(),
        reason: e.to_string(),
    })
}

/// Writes the rows to `path` as JSON.
pub fn write_json(path: &Path, rows: &[PathResult]) -> Result<(), LatencyFileError> {
    std::fs::write(path, to_json(rows) + "\n").map_err(|source| LatencyFileError::Io {
        path: path.display().to_string(),
        source,
    })
}

/// Reads a `latency.json` file.
pub fn read_json(path: &Path) -> Result<Vec<PathResult>, LatencyFileError> {
    let text = std::fs::read_to_string(path).map_err(|source| LatencyFileError::Io {
        path: path.display().to_string(),
        source,
    })?;
    from_json(&text, &path.display().to_string())
}

/// The change of one path between an old and a new run.
#[derive(Debug, Clone, PartialEq)]
pub struct PathChange {
    /// Path name.
    pub path: String,
    /// Old and new p50, µs (`None` where the path is missing or was skipped).
    pub p50_us: (Option<f64>, Option<f64>),
    /// Old and new p99, µs.
    pub p99_us: (Option<f64>, Option<f64>),
    /// Old and new max, µs.
    pub max_us: (Option<f64>, Option<f64>),
}

impl PathChange {
    /// Relative change of p50 (`new / old - 1`), if both were measured.
    pub fn p50_change(&self) -> Option<f64> {
        rel(self.p50_us)
    }

    /// Relative change of p99, if both were measured.
    pub fn p99_change(&self) -> Option<f64> {
        rel(self.p99_us)
    }
}

fn rel((old, new): (Option<f64>, Option<f64>)) -> Option<f64> {
    ratio(new?, old?).map(|r| r - 1.0)
}

/// Pairs the rows of two runs by path: every path of `new` in its order, then the paths only
/// `old` has.
pub fn compare(old: &[PathResult], new: &[PathResult]) -> Vec<PathChange> {
    let measured = |r: &PathResult| r.samples > 0 && r.skipped.is_none();
    let pick = |rows: &[PathResult], path: &str, f: fn(&PathResult) -> f64| {
        rows.iter().find(|r| r.path == path && measured(r)).map(f)
    };
    let mut paths: Vec<String> = new.iter().map(|r| r.path.clone()).collect();
    for r in old {
        if !paths.contains(&r.path) {
            paths.push(r.path.clone());
        }
    }
    paths
        .into_iter()
        .map(|p| PathChange {
            p50_us: (pick(old, &p, |r| r.p50_us), pick(new, &p, |r| r.p50_us)),
            p99_us: (pick(old, &p, |r| r.p99_us), pick(new, &p, |r| r.p99_us)),
            max_us: (pick(old, &p, |r| r.max_us), pick(new, &p, |r| r.max_us)),
            path: p,
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn uniform(n: u64, step_ns: u64) -> Latency {
        let mut l = Latency::new();
        for k in 1..=n {
            l.record_ns(k * step_ns);
        }
        l
    }

    #[test]
    fn percentiles_of_a_uniform_distribution_are_its_quantiles() {
        let sut = uniform(10_000, 1_000); // 1 µs .. 10 ms
        let close = |a: f64, b: f64| (a - b).abs() <= b * 0.002;
        assert!(
            close(sut.quantile_us(0.5), 5_000.0),
            "{}",
            sut.quantile_us(0.5)
        );
        assert!(close(sut.quantile_us(0.9), 9_000.0));
        assert!(close(sut.quantile_us(0.99), 9_900.0));
        assert!(close(sut.quantile_us(0.999), 9_990.0));
        assert!(close(sut.max_us(), 10_000.0));
        assert_eq!(sut.len(), 10_000);
    }

    #[test]
    fn an_empty_distribution_reports_zeros_not_a_panic() {
        let sut = Latency::new();
        assert_eq!(sut.quantile_us(0.99), 0.0);
        assert_eq!(sut.max_us(), 0.0);
        assert!(sut.cdf_us().is_empty());
    }

    #[test]
    fn the_cdf_rises_monotonically_to_one() {
        let sut = uniform(1000, 137);
        let cdf = sut.cdf_us();
        assert!(cdf.windows(2).all(|w| w[0].0 < w[1].0 && w[0].1 <= w[1].1));
        assert_eq!(cdf.last().unwrap().1, 1.0);
    }

    #[test]
    fn ratios_use_the_named_baseline_and_skip_missing_ones() {
        let mut rows = vec![
            PathResult::from_latency("base", "event", &uniform(100, 100)),
            PathResult::from_latency("loop", "event", &uniform(100, 200)).with_baseline("base"),
            PathResult::from_latency("orphan", "event", &uniform(100, 200)).with_baseline("absent"),
            PathResult::skipped("skipped", "event", "no binary").with_baseline("base"),
        ];
        fill_ratios(&mut rows);
        let r = rows[1].ratio_p50.unwrap();
        assert!((r - 2.0).abs() < 0.01, "{r}");
        assert_eq!(rows[0].ratio_p50, None);
        assert_eq!(rows[2].ratio_p50, None);
        assert_eq!(rows[3].ratio_p50, None);
        assert_eq!(ratio(1.0, 0.0), None);
    }

    #[test]
    fn rows_survive_a_json_round_trip() {
        let mut row = PathResult::from_latency("loop/lockstep/rbf", "event", &uniform(50, 999))
            .with_baseline("iox/event")
            .with_note("bench-side receipt");
        row.extra.insert("sim_speed".into(), 42.5);
        let rows = vec![
            row,
            PathResult::skipped("fan-out", "event", "arm-recorder missing"),
        ];
        let text = to_json(&rows);
        for key in [
            "path",
            "wait",
            "samples",
            "p50_us",
            "p90_us",
            "p99_us",
            "p999_us",
            "max_us",
            "baseline",
            "ratio_p50",
        ] {
            assert!(
                text.contains(&format!("\"{key}\"")),
                "key {key} missing in {text}"
            );
        }
        assert_eq!(from_json(&text, "mem").unwrap(), rows);
    }

    #[test]
    fn a_file_that_is_not_a_row_array_is_refused_with_its_name() {
        let err = from_json("{\"path\": 1}", "old.json").unwrap_err();
        assert!(err.to_string().contains("old.json"), "{err}");
    }

    #[test]
    fn compare_pairs_paths_and_reports_relative_change() {
        let old = vec![
            PathResult::from_latency("a", "event", &uniform(100, 100)),
            PathResult::from_latency("gone", "event", &uniform(100, 100)),
        ];
        let new = vec![
            PathResult::from_latency("a", "event", &uniform(100, 150)),
            PathResult::from_latency("fresh", "event", &uniform(100, 100)),
        ];
        let sut = compare(&old, &new);
        let names: Vec<&str> = sut.iter().map(|c| c.path.as_str()).collect();
        assert_eq!(names, ["a", "fresh", "gone"]);
        let a = sut[0].p50_change().unwrap();
        assert!((a - 0.5).abs() < 0.01, "{a}");
        assert_eq!(sut[1].p50_us.0, None);
        assert_eq!(sut[2].p50_us.1, None);
        assert_eq!(sut[1].p50_change(), None);
    }

    #[test]
    fn round_ratios_give_the_median_and_range_of_the_per_round_ratios() {
        let mut r = RoundRatios {
            path: "loop/lockstep/rbf".into(),
            baseline: "iox/event".into(),
            samples_per_round: 100,
            rounds: vec![
                (12.0, 10.0),
                (9.0, 10.0),
                (20.0, 20.0),
                (30.0, 20.0),
                (22.0, 20.0),
            ],
        };
        // 1.2, 0.9, 1.0, 1.5, 1.1: median 1.1, range 0.9-1.5.
        let (m, lo, hi) = r.spread().unwrap();
        assert!((m - 1.1).abs() < 1e-12 && (lo - 0.9).abs() < 1e-12 && (hi - 1.5).abs() < 1e-12);
        assert!(
            r.render().contains("median 1.10x, range 0.90-1.50x"),
            "{}",
            r.render()
        );
        // An even count takes the mean of the middle two; a zero baseline is no round.
        r.rounds = vec![(10.0, 10.0), (30.0, 10.0), (5.0, 0.0)];
        assert_eq!(r.spread().unwrap().0, 2.0);
        r.rounds.clear();
        assert!(r.spread().is_none());
    }
}
