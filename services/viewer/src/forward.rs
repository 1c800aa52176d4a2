//! [`Decimator`]: which joint states the viewer forwards, and [`Forwarded`], which commands go
//! with them.
//!
//! A state is forwarded when it is the `decimate`-th since the last forwarded one AND at least
//! `1 / max_rate_hz` of wall-clock time has passed since then. With the defaults (every state,
//! at most 1 kHz) a realtime loop at 1 kHz is forwarded whole, and a lockstep run, which may tick
//! much faster in wall-clock time, is thinned to 1 kHz. A command is forwarded when the state it
//! answers was, so the plots of state, command, desired sample and error line up.
//!
//! # Examples
//!
//! ```
//! use arm_viewer::forward::Decimator;
//! let mut sut = Decimator::new(2, 1000.0); // every 2nd state, at most 1 kHz
//! let admitted: Vec<bool> = (0..4).map(|k| sut.admit(k * 1_000_000)).collect();
//! assert_eq!(admitted, [true, false, true, false]);
//! ```

use std::collections::VecDeque;

/// How many forwarded state numbers [`Forwarded`] remembers (a command answers a recent state).
pub const REMEMBERED: usize = 256;

/// Thins the joint-state stream (see the module doc).
#[derive(Debug, Clone, PartialEq)]
pub struct Decimator {
    every: u64,
    min_interval_ns: u64,
    since_last: u64,
    last_ns: Option<u64>,
}

impl Decimator {
    /// Every `every`-th state (1 = all; 0 reads as 1), at most `max_rate_hz` (Hz, > 0) in
    /// wall-clock time.
    pub fn new(every: u64, max_rate_hz: f64) -> Self {
        // A state stamped a few µs early still counts at the nominal rate (the loop's jitter).
        let interval = (1e9 / max_rate_hz) * 0.9;
        Decimator {
            every: every.max(1),
            min_interval_ns: if interval.is_finite() && interval > 0.0 {
                interval as u64
            } else {
                0
            },
            since_last: 0,
            last_ns: None,
        }
    }

    /// True if the state that arrived at `now_ns` (`CLOCK_MONOTONIC`) is forwarded.
    pub fn admit(&mut self, now_ns: u64) -> bool {
        self.since_last += 1;
        let first = self.last_ns.is_none();
        if !first && self.since_last < self.every {
            return false;
        }
        if let Some(last) = self.last_ns {
            if now_ns.saturating_sub(last) < self.min_interval_ns {
                return false;
            }
        }
        self.since_last = 0;
        self.last_ns = Some(now_ns);
        true
    }
}

/// The numbers of the most recently forwarded states.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Forwarded {
    seqs: VecDeque<u64>,
}

impl Forwarded {
    /// Nothing forwarded yet.
    pub fn new() -> Self {
        Forwarded {
            seqs: VecDeque::with_capacity(REMEMBERED),
        }
    }

    /// Notes that state `seq` was forwarded.
    pub fn note(&mut self, seq: u64) {
        if self.seqs.len() == REMEMBERED {
            self.seqs.pop_front();
        }
        self.seqs.push_back(seq);
    }

    /// True if state `seq` was forwarded (among the last [`REMEMBERED`]).
    pub fn contains(&self, seq: u64) -> bool {
        self.seqs.iter().rev().any(|s| *s == seq)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn by_default_every_state_of_a_1_khz_loop_is_forwarded() {
        let mut sut = Decimator::new(1, 1000.0);
        // 1 ms apart, with ±50 µs of jitter.
        let all = (0..1000u64).all(|k| sut.admit(k * 1_000_000 + (k % 3) * 50_000));
        assert!(all);
    }

    #[test]
    fn a_faster_stream_is_thinned_to_the_maximum_rate() {
        let mut sut = Decimator::new(1, 1000.0);
        // 10 kHz for 1 s of wall-clock time.
        let n = (0..10_000u64).filter(|k| sut.admit(k * 100_000)).count();
        assert!((900..=1112).contains(&n), "{n} forwarded");
    }

    #[test]
    fn decimation_forwards_every_nth_state() {
        let mut sut = Decimator::new(10, 1e6);
        let picked: Vec<u64> = (0..35u64).filter(|k| sut.admit(k * 1_000_000)).collect();
        assert_eq!(picked, [0, 10, 20, 30]);
    }

    #[test]
    fn a_command_goes_with_its_forwarded_state_only() {
        let mut sut = Forwarded::new();
        for s in (0..1000).step_by(2) {
            sut.note(s);
        }
        assert!(sut.contains(990) && sut.contains(750));
        assert!(!sut.contains(995));
        assert!(!sut.contains(0), "only the last {REMEMBERED} are kept");
    }
}
