//! The machine's own timer baseline for the realtime rows: while a realtime loop runs, one
//! thread per online CPU, pinned, at SCHED_FIFO just below the plant ([`CANARY_FIFO`]), does
//! nothing but sleep to absolute deadlines at the loop's rate. Its misses and jitter are what
//! the machine (its timers, its kernel, a hypervisor that takes the vCPU away) imposes on any
//! thread at that priority in the same seconds, so the loop's misses can be read against them.

use super::super::stats::Latency;
use arm_interfaces::clock::{monotonic_ns, sleep_until};
use arm_runtime::realtime::{apply_to_current_thread, RtSettings};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;

/// SCHED_FIFO priority of the canaries: below the plant's cycle thread (90), above the
/// controller (80); a canary's tick takes a microsecond, so it delays neither measurably.
pub const CANARY_FIFO: i32 = 85;

/// What the canaries saw, summed over the CPUs.
#[derive(Debug, Clone, Default)]
pub struct MachineTicks {
    /// Spacings over 1.5 periods (the loop's definition of a deadline miss).
    pub misses: u64,
    /// Spacings looked at.
    pub ticks: u64,
    /// |spacing − period|.
    pub jitter: Latency,
    /// True if every canary held SCHED_FIFO and its CPU.
    pub fifo: bool,
}

/// The running canaries; [`Canaries::finish`] stops them.
pub struct Canaries {
    stop: Arc<AtomicBool>,
    threads: Vec<JoinHandle<(MachineTicks, bool)>>,
}

impl Canaries {
    /// Starts one canary per online CPU ticking every `period_ns`, at SCHED_FIFO if `fifo`.
    pub fn start(period_ns: u64, fifo: bool) -> Canaries {
        // SAFETY: plain sysconf query.
        let cpus = unsafe { libc::sysconf(libc::_SC_NPROCESSORS_ONLN) }.max(1) as usize;
        let stop = Arc::new(AtomicBool::new(false));
        let threads = (0..cpus)
            .map(|cpu| {
                let stop = stop.clone();
                std::thread::spawn(move || tick(cpu, period_ns, fifo, &stop))
            })
            .collect();
        Canaries { stop, threads }
    }

    /// Stops the canaries and sums what they saw.
    pub fn finish(self) -> MachineTicks {
        self.stop.store(true, Ordering::Relaxed);
        let mut sum = MachineTicks {
            fifo: true,
            ..MachineTicks::default()
        };
        for t in self.threads {
            let Ok((m, held)) = t.join() else {
                sum.fifo = false;
                continue;
            };
            sum.misses += m.misses;
            sum.ticks += m.ticks;
            sum.jitter.merge(&m.jitter);
            sum.fifo &= held;
        }
        sum
    }
}

fn tick(cpu: usize, period_ns: u64, fifo: bool, stop: &AtomicBool) -> (MachineTicks, bool) {
    let held = apply_to_current_thread(&RtSettings {
        fifo_priority: fifo.then_some(CANARY_FIFO),
        cpus: vec![cpu],
        mlockall: false,
    })
    .is_empty()
        && fifo;
    let mut m = MachineTicks::default();
    let mut next = monotonic_ns() + period_ns;
    let mut last: Option<u64> = None;
    while !stop.load(Ordering::Relaxed) {
        sleep_until(next);
        let now = monotonic_ns();
        if let Some(prev) = last {
            let spacing = now - prev;
            m.ticks += 1;
            m.jitter.record_ns(spacing.abs_diff(period_ns));
            if spacing * 2 > period_ns * 3 {
                m.misses += 1;
            }
        }
        last = Some(now);
        next += period_ns;
        // Late by a whole period: restart the schedule from now (as the plant does).
        if now > next {
            next = now + period_ns;
        }
    }
    (m, held)
}
