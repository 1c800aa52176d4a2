//! Limits and privileges of the user running `arm`: RLIMIT_RTPRIO and RLIMIT_MEMLOCK (as
//! `/proc/self/limits` shows them, with the capabilities of `/proc/self/status` that override
//! them), and whether SCHED_FIFO and `mlockall` actually succeed — tried on a throwaway thread
//! and undone.

use super::check::{Check, Machine};
use super::Needs;

/// CAP_NET_RAW (raw EtherCAT frames).
pub const CAP_NET_RAW: u32 = 13;
/// CAP_IPC_LOCK (lock memory past RLIMIT_MEMLOCK).
pub const CAP_IPC_LOCK: u32 = 14;
/// CAP_SYS_NICE (real-time priorities past RLIMIT_RTPRIO).
pub const CAP_SYS_NICE: u32 = 23;

/// A soft limit: a number, or unlimited (`None`).
pub type Limit = Option<u64>;

/// The soft limit named `name` (`Max realtime priority`) in `/proc/self/limits`.
pub fn soft_limit(m: &Machine, name: &str) -> Option<Limit> {
    let text = m.read("/proc/self/limits")?;
    let line = text.lines().find(|l| l.starts_with(name))?;
    let soft = line[name.len()..].split_whitespace().next()?;
    if soft == "unlimited" {
        Some(None)
    } else {
        soft.parse().ok().map(Some)
    }
}

/// The effective capability set (`CapEff` of `/proc/self/status`).
pub fn effective_caps(m: &Machine) -> u64 {
    m.read("/proc/self/status")
        .and_then(|s| {
            s.lines()
                .find_map(|l| l.strip_prefix("CapEff:"))
                .and_then(|h| u64::from_str_radix(h.trim(), 16).ok())
        })
        .unwrap_or(0)
}

/// True if capability `cap` is in `caps`.
pub fn has_cap(caps: u64, cap: u32) -> bool {
    caps & (1u64 << cap) != 0
}

fn mib(b: u64) -> String {
    format!("{:.0} MiB", b as f64 / (1024.0 * 1024.0))
}

/// RLIMIT_RTPRIO against the highest priority the profile asks for.
pub fn rtprio(m: &Machine, needs: &Needs) -> Check {
    const NAME: &str = "RLIMIT_RTPRIO";
    let Some(need) = needs.max_priority else {
        return Check::pass(NAME, "the profile asks for no real-time priority");
    };
    let fix = format!(
        "/etc/security/limits.d/rbf-arm.conf: '<user> - rtprio {need}' (log in again), or the unit's LimitRTPRIO={need}"
    );
    let asked = format!("the profile needs {need} ({})", needs.priority_use);
    if has_cap(effective_caps(m), CAP_SYS_NICE) {
        return Check::pass(NAME, format!("CAP_SYS_NICE: any priority; {asked}"));
    }
    match soft_limit(m, "Max realtime priority") {
        None => Check::warn(NAME, "cannot read /proc/self/limits", fix),
        Some(None) => Check::pass(NAME, format!("unlimited; {asked}")),
        Some(Some(l)) if l >= need as u64 => Check::pass(NAME, format!("{l}; {asked}")),
        Some(Some(0)) => Check::fail(
            NAME,
            format!("0: no real-time priority at all; {asked}"),
            fix,
        ),
        Some(Some(l)) => Check::warn(
            NAME,
            format!("{l}: priorities above it are refused; {asked}"),
            fix,
        ),
    }
}

/// RLIMIT_MEMLOCK against what one locked process needs.
pub fn memlock(m: &Machine, needs: &Needs) -> Check {
    const NAME: &str = "RLIMIT_MEMLOCK";
    if !needs.mlockall {
        return Check::pass(NAME, "the profile locks no memory");
    }
    let fix = "/etc/security/limits.d/rbf-arm.conf: '<user> - memlock unlimited' (log in again), or the unit's LimitMEMLOCK=infinity";
    let need = needs.memlock_bytes;
    if has_cap(effective_caps(m), CAP_IPC_LOCK) {
        return Check::pass(NAME, "CAP_IPC_LOCK: no limit applies");
    }
    match soft_limit(m, "Max locked memory") {
        None => Check::warn(NAME, "cannot read /proc/self/limits", fix),
        Some(None) => Check::pass(NAME, "unlimited"),
        Some(Some(l)) if l >= need => Check::warn(
            NAME,
            format!(
                "{}: enough for a process today (~{}), but locking fails once one grows past it",
                mib(l),
                mib(need)
            ),
            fix,
        ),
        Some(Some(l)) => Check::fail(
            NAME,
            format!(
                "{}: below the ~{} a locked process needs, mlockall fails",
                mib(l),
                mib(need)
            ),
            fix,
        ),
    }
}

/// What trying SCHED_FIFO (on a throwaway thread) and `mlockall` (undone at once) gave.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Tried {
    /// The settings tried, for the message (`SCHED_FIFO 91 on CPU 2`).
    pub what: String,
    /// The warnings of applying the priority and CPUs (empty: it worked).
    pub fifo: Vec<String>,
    /// `mlockall`'s error, if it failed (`None` when not tried).
    pub mlock: Option<Result<(), String>>,
}

/// Tries them on this machine: the settings on a throwaway thread, `mlockall` and
/// `munlockall`.
pub fn try_now(needs: &Needs) -> Tried {
    let settings = arm_runtime::realtime::RtSettings {
        fifo_priority: Some(needs.max_priority.unwrap_or(1)),
        cpus: needs.loop_cpus.clone(),
        mlockall: false,
    };
    let mut what = format!("SCHED_FIFO {}", settings.fifo_priority.unwrap_or(1));
    if !settings.cpus.is_empty() {
        what.push_str(&format!(" on CPU {:?}", settings.cpus));
    }
    let fifo = arm_runtime::realtime::probe(&settings);
    let mlock = needs.mlockall.then(|| {
        // SAFETY: plain syscalls; the lock is undone at once.
        let rc = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) };
        if rc == 0 {
            // SAFETY: as above.
            unsafe { libc::munlockall() };
            Ok(())
        } else {
            Err(std::io::Error::last_os_error().to_string())
        }
    });
    Tried { what, fifo, mlock }
}

/// The verdict on [`Tried`]: both work → pass; only `mlockall` fails → warn (page faults on
/// the loop); SCHED_FIFO fails → fail.
pub fn judge_tried(t: &Tried) -> Check {
    const NAME: &str = "SCHED_FIFO, mlockall (tried)";
    let fix = "grant CAP_SYS_NICE and CAP_IPC_LOCK (the unit's AmbientCapabilities), or raise rtprio and memlock in /etc/security/limits.d";
    let mlock = match &t.mlock {
        None => "mlockall not asked".to_string(),
        Some(Ok(())) => "mlockall ok".to_string(),
        Some(Err(e)) => format!("mlockall refused ({e})"),
    };
    if !t.fifo.is_empty() {
        Check::fail(
            NAME,
            format!("{} refused: {}; {mlock}", t.what, t.fifo.join("; ")),
            fix,
        )
    } else if matches!(t.mlock, Some(Err(_))) {
        Check::warn(
            NAME,
            format!("{} ok; {mlock}: page faults can stall the loop", t.what),
            fix,
        )
    } else {
        Check::pass(NAME, format!("{} ok; {mlock}", t.what))
    }
}

#[cfg(test)]
mod tests {
    use super::super::testing::{fake, needs_on};
    use super::*;
    use crate::command::doctor::check::Status;

    const LIMITS: &str =
        "Limit                     Soft Limit           Hard Limit           Units\n\
Max locked memory         MEM                  MEM                  bytes\n\
Max realtime priority     PRIO                 PRIO\n";

    fn machine(prio: &str, mem: &str, cap_eff: &str) -> (tempfile::TempDir, Machine) {
        let limits = LIMITS.replace("PRIO", prio).replace("MEM", mem);
        let status = format!("Name:\tarm\nCapEff:\t{cap_eff}\n");
        fake(&[("proc/self/limits", &limits), ("proc/self/status", &status)])
    }

    #[test]
    fn rtprio_at_the_profiles_priority_passes_below_warns_zero_fails() {
        let needs = needs_on(&[]); // priority 91
        assert_eq!(
            rtprio(&machine("95", "0", "0").1, &needs).status,
            Status::Pass
        );
        assert_eq!(
            rtprio(&machine("unlimited", "0", "0").1, &needs).status,
            Status::Pass
        );
        let c = rtprio(&machine("50", "0", "0").1, &needs);
        assert_eq!(c.status, Status::Warn, "{c:?}");
        let c = rtprio(&machine("0", "0", "0").1, &needs);
        assert_eq!(c.status, Status::Fail, "{c:?}");
        assert!(c.fix.contains("rtprio 91"), "{c:?}");
        // CAP_SYS_NICE (bit 23) overrides the limit.
        assert_eq!(
            rtprio(&machine("0", "0", "800000").1, &needs).status,
            Status::Pass
        );
    }

    #[test]
    fn memlock_unlimited_passes_finite_but_enough_warns_too_small_fails() {
        let needs = needs_on(&[]);
        assert_eq!(
            memlock(&machine("0", "unlimited", "0").1, &needs).status,
            Status::Pass
        );
        let big = (needs.memlock_bytes * 2).to_string();
        assert_eq!(
            memlock(&machine("0", &big, "0").1, &needs).status,
            Status::Warn
        );
        let c = memlock(&machine("0", "8388608", "0").1, &needs);
        assert_eq!(c.status, Status::Fail, "{c:?}");
        assert!(c.detail.starts_with("8 MiB"), "{c:?}");
        // CAP_IPC_LOCK (bit 14).
        assert_eq!(
            memlock(&machine("0", "0", "4000").1, &needs).status,
            Status::Pass
        );
    }

    #[test]
    fn tried_settings_pass_when_both_work_warn_without_mlock_fail_without_fifo() {
        let t = |fifo: Vec<String>, mlock| Tried {
            what: "SCHED_FIFO 91".into(),
            fifo,
            mlock,
        };
        assert_eq!(judge_tried(&t(vec![], Some(Ok(())))).status, Status::Pass);
        assert_eq!(
            judge_tried(&t(vec![], Some(Err("EPERM".into())))).status,
            Status::Warn
        );
        let c = judge_tried(&t(
            vec!["SCHED_FIFO priority 91 not applied (EPERM)".into()],
            None,
        ));
        assert_eq!(c.status, Status::Fail);
        assert!(c.detail.contains("EPERM"), "{c:?}");
    }

    #[test]
    fn trying_leaves_the_calling_thread_as_it_was() {
        // SAFETY: reads the calling thread's policy.
        let before = unsafe { libc::sched_getscheduler(0) };
        let t = try_now(&needs_on(&[]));
        assert!(t.what.starts_with("SCHED_FIFO 91"), "{t:?}");
        // SAFETY: as above.
        assert_eq!(unsafe { libc::sched_getscheduler(0) }, before);
    }
}
