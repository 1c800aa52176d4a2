//! The kernel and the CPUs: PREEMPT_RT, isolated CPUs against where the profile pins the loop,
//! and the CPU frequency governor. Everything is read below [`Machine::root`].

use super::check::{format_cpulist, parse_cpulist, Check, Machine};
use super::Needs;

const RT_FIX: &str =
    "install a PREEMPT_RT kernel (Debian: apt install linux-image-rt-amd64) and reboot";

/// PREEMPT_RT from `/sys/kernel/realtime` or the build string in `/proc/version`.
pub fn preempt_rt(m: &Machine) -> Check {
    const NAME: &str = "kernel";
    let realtime = m.read("/sys/kernel/realtime").as_deref() == Some("1");
    let Some(version) = m.read("/proc/version") else {
        return Check::warn(
            NAME,
            "cannot read /proc/version",
            "uname -v shows PREEMPT_RT on a real-time kernel",
        );
    };
    let release = version.split_whitespace().nth(2).unwrap_or("?").to_string();
    let words: Vec<&str> = version.split_whitespace().collect();
    if realtime || words.contains(&"PREEMPT_RT") {
        Check::pass(NAME, format!("{release}: PREEMPT_RT"))
    } else if let Some(model @ ("none" | "voluntary")) = dynamic_model(m)
        .as_deref()
        .filter(|_| words.contains(&"PREEMPT_DYNAMIC"))
    {
        // built preemptible, but running without (none) or with only voluntary preemption
        // points: a SCHED_FIFO thread waits until the running task reaches one
        let check = if model == "none" {
            Check::fail
        } else {
            Check::warn
        };
        check(
            NAME,
            format!(
                "{release}: PREEMPT_DYNAMIC running as preempt={model}: a woken SCHED_FIFO thread \
                 waits for the running task's next preemption point; a 1 kHz cycle will miss deadlines"
            ),
            "boot with preempt=full (or switch: echo full > /sys/kernel/debug/sched/preempt), or \
             install a PREEMPT_RT kernel (Debian: apt install linux-image-rt-amd64)",
        )
    } else if words.contains(&"PREEMPT_DYNAMIC") || words.contains(&"PREEMPT") {
        Check::warn(
            NAME,
            format!("{release}: preemptible, not PREEMPT_RT: wake-ups can be late by milliseconds under load"),
            RT_FIX,
        )
    } else {
        Check::fail(
            NAME,
            format!("{release}: no kernel preemption: a 1 kHz cycle will miss deadlines"),
            RT_FIX,
        )
    }
}

/// The preemption model a PREEMPT_DYNAMIC kernel runs: the entry in parentheses of
/// `/sys/kernel/debug/sched/preempt` ("none voluntary (full) lazy"), else the boot option
/// `preempt=` in `/proc/cmdline` (debugfs may be unmounted or locked down); `None` if neither
/// says.
fn dynamic_model(m: &Machine) -> Option<String> {
    let active = m.read("/sys/kernel/debug/sched/preempt").and_then(|t| {
        t.split_whitespace()
            .find_map(|w| w.strip_prefix('(')?.strip_suffix(')').map(str::to_string))
    });
    active.or_else(|| {
        m.read("/proc/cmdline")?
            .split_whitespace()
            .take_while(|w| *w != "--") // the rest goes to init
            .filter_map(|w| w.strip_prefix("preempt="))
            .last()
            .map(str::to_string)
    })
}

/// Isolated CPUs (`/sys/devices/system/cpu/isolated`) against the CPUs the profile pins the
/// loop to.
pub fn isolated_cpus(m: &Machine, needs: &Needs) -> Check {
    const NAME: &str = "isolated CPUs";
    let isolated = parse_cpulist(
        &m.read("/sys/devices/system/cpu/isolated")
            .unwrap_or_default(),
    );
    let online = parse_cpulist(&m.read("/sys/devices/system/cpu/online").unwrap_or_default());
    let pinned = &needs.loop_cpus;
    let iso = format_cpulist(&isolated);
    let isolate_fix = |cpus: &str| {
        format!(
            "kernel command line: isolcpus={cpus} nohz_full={cpus} rcu_nocbs={cpus}, then reboot"
        )
    };
    let missing: Vec<usize> = pinned
        .iter()
        .copied()
        .filter(|c| !online.contains(c))
        .collect();
    if !online.is_empty() && !missing.is_empty() {
        return Check::fail(
            NAME,
            format!(
                "the profile pins the loop to CPU {} which this machine does not have (online {})",
                format_cpulist(&missing),
                format_cpulist(&online)
            ),
            "in the profile: rt = { ..., cpus = [N] } with N an online CPU",
        );
    }
    if pinned.is_empty() {
        let fix = match isolated.first() {
            Some(c) => format!("in the profile's loop process: rt = {{ ..., cpus = [{c}] }}"),
            None => format!(
                "{}; then in the profile: rt = {{ ..., cpus = [N] }}",
                isolate_fix("N")
            ),
        };
        return Check::warn(
            NAME,
            format!("isolated: {iso}; the profile does not pin the loop"),
            fix,
        );
    }
    let shared: Vec<usize> = pinned
        .iter()
        .copied()
        .filter(|c| !isolated.contains(c))
        .collect();
    if shared.is_empty() {
        Check::pass(
            NAME,
            format!("loop on CPU {} (isolated: {iso})", format_cpulist(pinned)),
        )
    } else {
        Check::warn(
            NAME,
            format!(
                "loop on CPU {} but CPU {} is not isolated (isolated: {iso}): other tasks share it",
                format_cpulist(pinned),
                format_cpulist(&shared)
            ),
            isolate_fix(&format_cpulist(pinned)),
        )
    }
}

/// The frequency governor of the loop's CPUs (all online CPUs if the loop is not pinned).
pub fn governor(m: &Machine, needs: &Needs) -> Check {
    const NAME: &str = "CPU governor";
    const FIX: &str = "cpupower frequency-set -g performance (or: echo performance | sudo tee /sys/devices/system/cpu/cpu*/cpufreq/scaling_governor)";
    let cpus = if needs.loop_cpus.is_empty() {
        parse_cpulist(&m.read("/sys/devices/system/cpu/online").unwrap_or_default())
    } else {
        needs.loop_cpus.clone()
    };
    let mut seen = Vec::new();
    for c in &cpus {
        let dir = format!("/sys/devices/system/cpu/cpu{c}/cpufreq");
        if let Some(g) = m.read(format!("{dir}/scaling_governor")) {
            let driver = m.read(format!("{dir}/scaling_driver")).unwrap_or_default();
            seen.push((*c, g, driver));
        }
    }
    if seen.is_empty() {
        return Check::pass(
            NAME,
            "no cpufreq: the OS does not scale the frequency (fixed in firmware, or a VM)",
        );
    }
    // The legacy drivers' powersave pins the lowest frequency; the p-state drivers' powersave
    // is a dynamic policy (like schedutil).
    let pinned_low: Vec<String> = seen
        .iter()
        .filter(|(_, g, d)| g == "powersave" && !d.contains("pstate"))
        .map(|(c, g, d)| format!("cpu{c} {g} ({d})"))
        .collect();
    if !pinned_low.is_empty() {
        return Check::fail(
            NAME,
            format!("{}: held at the lowest frequency", pinned_low.join(", ")),
            FIX,
        );
    }
    let dynamic: Vec<String> = seen
        .iter()
        .filter(|(_, g, _)| g != "performance")
        .map(|(c, g, _)| format!("cpu{c} {g}"))
        .collect();
    if dynamic.is_empty() {
        Check::pass(
            NAME,
            format!("performance on CPU {}", format_cpulist(&cpus)),
        )
    } else {
        Check::warn(
            NAME,
            format!(
                "{}: the frequency follows the load, the first cycles after idle run slow",
                dynamic.join(", ")
            ),
            FIX,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::super::testing::{fake, needs_on};
    use super::*;
    use crate::command::doctor::check::Status;

    #[test]
    fn a_preempt_rt_kernel_passes_a_dynamic_one_warns_a_plain_one_fails() {
        let v = |s: &str| fake(&[("proc/version", s)]);
        let (_d, m) = v("Linux version 6.1.0-rt-amd64 (gcc) #1 SMP PREEMPT_RT Debian");
        assert_eq!(preempt_rt(&m).status, Status::Pass);
        let (_d, m) = fake(&[
            ("proc/version", "Linux version 6.1 #1 SMP"),
            ("sys/kernel/realtime", "1"),
        ]);
        assert_eq!(preempt_rt(&m).status, Status::Pass);
        let (_d, m) = v("Linux version 6.18.44 (gcc) #1 SMP PREEMPT_DYNAMIC @0");
        let c = preempt_rt(&m);
        assert_eq!(c.status, Status::Warn, "{c:?}");
        assert!(c.detail.starts_with("6.18.44"), "{c:?}");
        let (_d, m) = v("Linux version 5.10 (gcc) #1 SMP Tue");
        assert_eq!(preempt_rt(&m).status, Status::Fail);
        assert!(preempt_rt(&m).fix.contains("linux-image-rt"));
    }

    #[test]
    fn a_dynamic_kernel_running_without_preemption_fails_naming_the_mode() {
        let dynamic = "Linux version 7.3.0-fc (gcc) #1 SMP PREEMPT_DYNAMIC";
        // booted with preempt=none (a Firecracker guest's command line), debugfs locked down
        let (_d, m) = fake(&[
            ("proc/version", dynamic),
            (
                "proc/cmdline",
                "console=ttyS0 preempt=none quiet -- --init-arg preempt=full",
            ),
        ]);
        let c = preempt_rt(&m);
        assert_eq!(c.status, Status::Fail, "{c:?}");
        assert!(c.detail.contains("preempt=none"), "{c:?}");
        assert!(c.fix.contains("preempt=full"), "{c:?}");
        // the mode switched at run time wins over the boot option
        let (_d, m) = fake(&[
            ("proc/version", dynamic),
            ("proc/cmdline", "preempt=none"),
            (
                "sys/kernel/debug/sched/preempt",
                "none voluntary (full) lazy",
            ),
        ]);
        assert_eq!(preempt_rt(&m).status, Status::Warn);
        assert!(!preempt_rt(&m).detail.contains("preempt="));
        let (_d, m) = fake(&[
            ("proc/version", dynamic),
            ("proc/cmdline", "preempt=voluntary"),
        ]);
        assert_eq!(preempt_rt(&m).status, Status::Warn);
        assert!(preempt_rt(&m).detail.contains("preempt=voluntary"));
    }

    #[test]
    fn the_loop_on_an_isolated_cpu_passes_elsewhere_warns_on_a_missing_cpu_fails() {
        let files = [
            ("sys/devices/system/cpu/isolated", "2-3"),
            ("sys/devices/system/cpu/online", "0-3"),
        ];
        let (_d, m) = fake(&files);
        assert_eq!(isolated_cpus(&m, &needs_on(&[2])).status, Status::Pass);
        let c = isolated_cpus(&m, &needs_on(&[1]));
        assert_eq!(c.status, Status::Warn, "{c:?}");
        assert!(c.fix.contains("isolcpus=1"), "{c:?}");
        let c = isolated_cpus(&m, &needs_on(&[]));
        assert_eq!(c.status, Status::Warn);
        assert!(c.fix.contains("cpus = [2]"), "{c:?}");
        let c = isolated_cpus(&m, &needs_on(&[7]));
        assert_eq!(c.status, Status::Fail, "{c:?}");
    }

    #[test]
    fn performance_passes_schedutil_warns_a_legacy_powersave_fails() {
        let gov = |g: &str, d: &str| {
            fake(&[
                ("sys/devices/system/cpu/online", "0-1"),
                ("sys/devices/system/cpu/cpu1/cpufreq/scaling_governor", g),
                ("sys/devices/system/cpu/cpu1/cpufreq/scaling_driver", d),
            ])
        };
        let (_d, m) = gov("performance", "intel_pstate");
        assert_eq!(governor(&m, &needs_on(&[1])).status, Status::Pass);
        let (_d, m) = gov("schedutil", "acpi-cpufreq");
        assert_eq!(governor(&m, &needs_on(&[1])).status, Status::Warn);
        let (_d, m) = gov("powersave", "intel_pstate");
        assert_eq!(governor(&m, &needs_on(&[1])).status, Status::Warn);
        let (_d, m) = gov("powersave", "acpi-cpufreq");
        let c = governor(&m, &needs_on(&[]));
        assert_eq!(c.status, Status::Fail, "{c:?}");
        assert!(c.detail.contains("cpu1"), "{c:?}");
        let (_d, m) = fake(&[("sys/devices/system/cpu/online", "0-1")]);
        assert_eq!(governor(&m, &needs_on(&[])).status, Status::Pass);
    }
}
