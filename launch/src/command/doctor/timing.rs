//! Timers: the resolution of `CLOCK_MONOTONIC` (`clock_getres`) and a short cyclictest-like
//! measurement of wake-up latency — absolute-deadline sleeps at the cycle, on a thread with the
//! profile's priority and CPU where the machine allows it.

use super::check::Check;
use super::Needs;
use std::time::Duration;

/// `CLOCK_MONOTONIC`'s resolution, ns.
pub fn clock_resolution_ns() -> u64 {
    arm_interfaces::clock::resolution_ns()
}

/// Resolution ≤ 1 µs (high-resolution timers) passes, up to a tenth of the cycle warns, more
/// fails.
pub fn judge_resolution(res_ns: u64, cycle_s: f64) -> Check {
    const NAME: &str = "timer resolution";
    let cycle_ns = (cycle_s * 1e9) as u64;
    let fix = "a kernel with CONFIG_HIGH_RES_TIMERS=y (every PREEMPT_RT kernel has it)";
    if res_ns <= 1_000 {
        Check::pass(NAME, format!("{res_ns} ns (high-resolution timers)"))
    } else if res_ns <= cycle_ns / 10 {
        Check::warn(
            NAME,
            format!("{res_ns} ns: coarse against the {cycle_ns} ns cycle"),
            fix,
        )
    } else {
        Check::fail(
            NAME,
            format!("{res_ns} ns: the {cycle_ns} ns cycle cannot be timed"),
            fix,
        )
    }
}

/// Wake-up latency of a measurement, ns.
#[derive(Debug, Clone, PartialEq)]
pub struct Jitter {
    /// Wake-ups measured.
    pub samples: usize,
    /// Largest latency, ns.
    pub max_ns: u64,
    /// 99th percentile, ns.
    pub p99_ns: u64,
    /// Mean, ns.
    pub mean_ns: u64,
    /// How the thread ran (`SCHED_FIFO 91 on CPU [2]`, or `SCHED_OTHER`).
    pub sched: String,
}

fn now_ns() -> u64 {
    arm_interfaces::clock::monotonic_ns()
}

/// Sleeps to absolute deadlines one `cycle_s` apart for `duration` and records how late each
/// wake-up was, on a thread with the profile's priority and CPUs if they can be had.
pub fn measure(needs: &Needs, cycle_s: f64, duration: Duration) -> Jitter {
    let settings = arm_runtime::realtime::RtSettings {
        fifo_priority: needs.max_priority,
        cpus: needs.loop_cpus.clone(),
        mlockall: false,
    };
    let period = (cycle_s * 1e9).max(1e5) as u64;
    let n = (duration.as_nanos() as u64 / period).max(1) as usize;
    let worker = std::thread::Builder::new()
        .name("doctor-jitter".into())
        .spawn(move || {
            let refused = arm_runtime::realtime::apply_to_current_thread(&settings);
            let sched = match (settings.fifo_priority, refused.is_empty()) {
                (Some(p), true) if settings.cpus.is_empty() => format!("SCHED_FIFO {p}"),
                (Some(p), true) => format!("SCHED_FIFO {p} on CPU {:?}", settings.cpus),
                _ => "SCHED_OTHER (real-time refused)".to_string(),
            };
            let mut lat = Vec::with_capacity(n);
            let mut deadline = now_ns() + period;
            for _ in 0..n {
                // The loop's own sleep, so the figure is the loop's wake-up latency.
                arm_interfaces::clock::sleep_until(deadline);
                let woke = now_ns();
                lat.push(woke.saturating_sub(deadline));
                deadline += period;
                // A wake-up later than a whole period restarts the schedule (as the loop does).
                if woke > deadline {
                    deadline = woke + period;
                }
            }
            (lat, sched)
        });
    let (mut lat, sched) = worker
        .ok()
        .and_then(|h| h.join().ok())
        .unwrap_or_else(|| (Vec::new(), "not measured".into()));
    lat.sort_unstable();
    let samples = lat.len();
    let pick = |q: f64| {
        lat.get(((samples as f64 - 1.0) * q).round() as usize)
            .copied()
            .unwrap_or(0)
    };
    Jitter {
        samples,
        max_ns: lat.last().copied().unwrap_or(0),
        p99_ns: pick(0.99),
        mean_ns: if samples == 0 {
            0
        } else {
            lat.iter().sum::<u64>() / samples as u64
        },
        sched,
    }
}

/// Max latency under 10 % of the cycle passes, under 50 % warns, more fails.
pub fn judge_jitter(j: &Jitter, cycle_s: f64, duration: Duration) -> Check {
    const NAME: &str = "wake-up jitter";
    let cycle_us = cycle_s * 1e6;
    let us = |ns: u64| ns as f64 / 1e3;
    let detail = format!(
        "max {:.0} µs, p99 {:.0} µs, mean {:.0} µs over {} wake-ups every {:.0} µs in {:.1} s ({})",
        us(j.max_ns),
        us(j.p99_ns),
        us(j.mean_ns),
        j.samples,
        cycle_us,
        duration.as_secs_f64(),
        j.sched
    );
    let fix = "PREEMPT_RT, an isolated CPU for the loop (isolcpus=…), C-states off (processor.max_cstate=1 intel_idle.max_cstate=0); confirm with cyclictest -m -p 90 -a 2 -i 1000 -D 10m";
    let max_us = us(j.max_ns);
    if j.samples == 0 {
        Check::warn(
            NAME,
            "not measured (the measuring thread did not start)",
            fix,
        )
    } else if max_us < 0.1 * cycle_us {
        Check::pass(NAME, detail)
    } else if max_us < 0.5 * cycle_us {
        Check::warn(NAME, detail, fix)
    } else {
        Check::fail(NAME, detail, fix)
    }
}

#[cfg(test)]
mod tests {
    use super::super::testing::needs_on;
    use super::*;
    use crate::command::doctor::check::Status;

    #[test]
    fn fine_timers_pass_coarse_ones_warn_jiffies_fail() {
        assert_eq!(judge_resolution(1, 0.001).status, Status::Pass);
        assert_eq!(judge_resolution(50_000, 0.001).status, Status::Warn);
        assert_eq!(judge_resolution(4_000_000, 0.001).status, Status::Fail);
    }

    #[test]
    fn jitter_is_judged_against_the_cycle_and_the_figures_are_printed() {
        let j = |max_ns| Jitter {
            samples: 2000,
            max_ns,
            p99_ns: 10_000,
            mean_ns: 5_000,
            sched: "SCHED_FIFO 91".into(),
        };
        let d = Duration::from_secs(2);
        let c = judge_jitter(&j(40_000), 0.001, d);
        assert_eq!(c.status, Status::Pass);
        assert!(
            c.detail
                .starts_with("max 40 µs, p99 10 µs, mean 5 µs over 2000"),
            "{c:?}"
        );
        assert_eq!(judge_jitter(&j(300_000), 0.001, d).status, Status::Warn);
        assert_eq!(judge_jitter(&j(800_000), 0.001, d).status, Status::Fail);
    }

    #[test]
    fn a_short_measurement_counts_its_wake_ups_and_orders_its_figures() {
        let j = measure(&needs_on(&[]), 0.001, Duration::from_millis(50));
        assert_eq!(j.samples, 50);
        assert!(j.p99_ns <= j.max_ns && j.mean_ns <= j.max_ns, "{j:?}");
    }

    #[test]
    fn this_machine_has_a_resolution() {
        assert!(clock_resolution_ns() > 0);
    }
}
