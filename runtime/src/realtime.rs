//! Real-time settings: SCHED_FIFO priority, CPU affinity, locked memory.
//!
//! Scheduling is per thread: the supervisor hands a process its profile's settings through the
//! environment ([`ThreadRt::env`]), and only the threads that need them take them —
//! the cycle thread ([`apply_cycle_thread_from_env`], called by the loop shell and the
//! controller) and the bridge's EtherCAT exchange thread (one priority above it, same CPUs).
//! Threads the cycle thread starts afterwards inherit its settings (Linux): in the bridge,
//! the bus's own (ethercrab's `async-io` reactor, the in-process emulator), which stand on the
//! cycle's path. Every other thread (the supervisor, log streams, other processes) keeps the
//! normal scheduler. Locked memory (`mlockall`) is process-wide and applied at start-up
//! ([`apply_from_env`]).

/// Environment variable asking a process to lock its memory at start-up (set by the supervisor;
/// `mlockall` does not survive `exec`, so the child must call it itself).
pub const MLOCKALL_ENV: &str = "RBF_ARM_MLOCKALL";
/// Environment variable: the SCHED_FIFO priority (1..=99) of the process's cycle thread.
pub const PRIORITY_ENV: &str = "RBF_ARM_RT_PRIORITY";
/// Environment variable: the CPUs of the cycle thread, comma-separated (`2` or `2,3`).
pub const CPUS_ENV: &str = "RBF_ARM_RT_CPUS";
/// Environment variable: set to `1` when the profile requires its settings (`rt.required`): a
/// setting that cannot be applied then stops the process instead of a warning.
pub const REQUIRED_ENV: &str = "RBF_ARM_RT_REQUIRED";

/// False once a requested `mlockall` failed in this process (see [`apply_from_env`]).
static MLOCK_OK: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(true);

/// What a profile asks for a process.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RtSettings {
    /// SCHED_FIFO priority 1..=99, or `None` for the normal scheduler.
    pub fifo_priority: Option<i32>,
    /// CPUs to pin to (empty: no pinning).
    pub cpus: Vec<usize>,
    /// Lock all current and future memory (no page faults on the control path).
    pub mlockall: bool,
}

/// Applies what it may and returns one warning per setting it could not apply (e.g. without
/// CAP_SYS_NICE or a raised RLIMIT_MEMLOCK). Never fails: a non-real-time run still works.
pub fn apply(settings: &RtSettings) -> Vec<String> {
    apply_to(0, settings)
}

/// Pins process `pid` (0 = the caller) to one CPU, as [`apply_to`] with only `cpus` set.
pub fn pin_to_cpu(pid: i32, cpu: usize) -> Vec<String> {
    apply_to(
        pid,
        &RtSettings {
            cpus: vec![cpu],
            ..RtSettings::default()
        },
    )
}

/// Applies the scheduling settings to process `pid` (0 = the caller), as [`apply`]. `mlockall`
/// only ever applies to the caller.
pub fn apply_to(pid: i32, settings: &RtSettings) -> Vec<String> {
    let mut warnings = Vec::new();
    if let Some(prio) = settings.fifo_priority {
        let param = libc::sched_param {
            sched_priority: prio,
        };
        // SAFETY: plain syscall on the calling thread with a valid parameter struct.
        let rc = unsafe { libc::sched_setscheduler(pid, libc::SCHED_FIFO, &param) };
        if rc != 0 {
            warnings.push(format!(
                "SCHED_FIFO priority {prio} not applied ({}): grant CAP_SYS_NICE or set an rtprio limit in /etc/security/limits.conf",
                std::io::Error::last_os_error()
            ));
        }
    }
    if !settings.cpus.is_empty() {
        // SAFETY: cpu_set_t is plain data; CPU_SET writes within it for indices < CPU_SETSIZE.
        let rc = unsafe {
            let mut set: libc::cpu_set_t = std::mem::zeroed();
            for &c in &settings.cpus {
                if c < libc::CPU_SETSIZE as usize {
                    libc::CPU_SET(c, &mut set);
                }
            }
            libc::sched_setaffinity(pid, std::mem::size_of::<libc::cpu_set_t>(), &set)
        };
        if rc != 0 {
            warnings.push(format!(
                "CPU affinity {:?} not applied ({})",
                settings.cpus,
                std::io::Error::last_os_error()
            ));
        }
    }
    if settings.mlockall && pid == 0 {
        // SAFETY: plain syscall.
        let rc = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) };
        if rc != 0 {
            warnings.push(format!(
                "mlockall not applied ({}): raise RLIMIT_MEMLOCK (ulimit -l) or grant CAP_IPC_LOCK",
                std::io::Error::last_os_error()
            ));
        }
    }
    warnings
}

/// Applies the settings the supervisor asked for through the environment ([`MLOCKALL_ENV`]),
/// logging one warning per setting that could not be applied.
pub fn apply_from_env() {
    if std::env::var_os(MLOCKALL_ENV).is_some() {
        for w in apply(&RtSettings {
            fifo_priority: None,
            cpus: Vec::new(),
            mlockall: true,
        }) {
            MLOCK_OK.store(false, std::sync::atomic::Ordering::Relaxed);
            tracing::warn!("{w}");
        }
    }
}

/// Applies the scheduling part of `settings` (priority, CPUs) to the calling thread only;
/// `mlockall` is ignored (it is process-wide: [`apply_from_env`]). Returns one warning per
/// setting that could not be applied, naming it. Threads the caller starts afterwards inherit
/// the settings.
pub fn apply_to_current_thread(settings: &RtSettings) -> Vec<String> {
    // Linux: pid 0 in sched_setscheduler / sched_setaffinity is the calling thread.
    apply_to(
        0,
        &RtSettings {
            mlockall: false,
            ..settings.clone()
        },
    )
}

/// Tries `settings` on a throwaway thread (which then ends) and returns the warnings applying
/// them gave: what a thread of this process, or of a child with the same user, limits and
/// capabilities, would get. Nothing of the caller changes.
pub fn probe(settings: &RtSettings) -> Vec<String> {
    let s = settings.clone();
    match std::thread::Builder::new()
        .name("rt-probe".into())
        .spawn(move || apply_to_current_thread(&s))
    {
        Ok(h) => h
            .join()
            .unwrap_or_else(|_| vec!["the probe thread panicked".into()]),
        Err(e) => vec![format!("cannot start a probe thread: {e}")],
    }
}

/// The real-time settings of a process's cycle thread, as the profile gives them.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ThreadRt {
    /// Priority and CPUs (`mlockall` unused here).
    pub settings: RtSettings,
    /// Stop the process if a setting cannot be applied (else a warning).
    pub required: bool,
}

impl ThreadRt {
    /// The environment variables that hand these settings to a child process.
    pub fn env(&self) -> Vec<(String, String)> {
        let mut v = Vec::new();
        if let Some(p) = self.settings.fifo_priority {
            v.push((PRIORITY_ENV.to_string(), p.to_string()));
        }
        if !self.settings.cpus.is_empty() {
            let cpus: Vec<String> = self.settings.cpus.iter().map(|c| c.to_string()).collect();
            v.push((CPUS_ENV.to_string(), cpus.join(",")));
        }
        if self.required {
            v.push((REQUIRED_ENV.to_string(), "1".to_string()));
        }
        v
    }

    /// Parses the values of [`PRIORITY_ENV`], [`CPUS_ENV`] and [`REQUIRED_ENV`].
    pub fn parse(
        priority: Option<&str>,
        cpus: Option<&str>,
        required: Option<&str>,
    ) -> Result<ThreadRt, String> {
        let fifo_priority = match priority.map(str::trim).filter(|s| !s.is_empty()) {
            None => None,
            Some(p) => match p.parse::<i32>() {
                Ok(v) if (1..=99).contains(&v) => Some(v),
                _ => return Err(format!("{PRIORITY_ENV}='{p}': expected 1..=99")),
            },
        };
        let cpus = match cpus.map(str::trim).filter(|s| !s.is_empty()) {
            None => Vec::new(),
            Some(list) => list
                .split(',')
                .map(|c| {
                    c.trim()
                        .parse::<usize>()
                        .map_err(|_| format!("{CPUS_ENV}='{list}': expected CPU numbers, e.g. 2,3"))
                })
                .collect::<Result<_, _>>()?,
        };
        Ok(ThreadRt {
            settings: RtSettings {
                fifo_priority,
                cpus,
                mlockall: false,
            },
            required: required.is_some_and(|r| r.trim() == "1"),
        })
    }

    /// The settings the supervisor handed this process ([`ThreadRt::parse`] of the
    /// environment).
    pub fn from_env() -> Result<ThreadRt, String> {
        let var = |k: &str| std::env::var(k).ok();
        ThreadRt::parse(
            var(PRIORITY_ENV).as_deref(),
            var(CPUS_ENV).as_deref(),
            var(REQUIRED_ENV).as_deref(),
        )
    }

    /// The same CPUs with the priority raised by `by` (at most 99): a helper thread the cycle
    /// thread waits on, such as the EtherCAT exchange thread, runs just above it.
    pub fn raised(&self, by: i32) -> ThreadRt {
        let mut r = self.clone();
        r.settings.fifo_priority = r.settings.fifo_priority.map(|p| (p + by).clamp(1, 99));
        r
    }

    /// Applies the settings to the calling thread, logging one warning per setting that could
    /// not be applied, prefixed with `thread`. With `required`, those failures (and a failed
    /// `mlockall` of [`apply_from_env`]) are an error instead.
    pub fn apply_to_current_thread(&self, thread: &str) -> Result<(), RtRequiredError> {
        let mut failures = apply_to_current_thread(&self.settings);
        if self.required && !MLOCK_OK.load(std::sync::atomic::Ordering::Relaxed) {
            failures.push("mlockall failed at start-up".into());
        }
        if self.required && !failures.is_empty() {
            return Err(RtRequiredError {
                thread: thread.to_string(),
                failures,
            });
        }
        let asked = self.settings.fifo_priority.is_some() || !self.settings.cpus.is_empty();
        if asked && failures.is_empty() {
            // One line either way: granted here, or the warnings below.
            let policy = self
                .settings
                .fifo_priority
                .map_or("the normal scheduler".to_string(), |p| {
                    format!("SCHED_FIFO {p}")
                });
            let cpus = if self.settings.cpus.is_empty() {
                "any CPU".to_string()
            } else {
                format!("CPUs {:?}", self.settings.cpus)
            };
            tracing::info!("{thread} thread: real-time settings applied: {policy}, {cpus}");
        }
        for w in failures {
            tracing::warn!("{thread} thread: {w}");
        }
        Ok(())
    }
}

/// A real-time setting the profile requires (`rt.required = true`) could not be applied.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{thread} thread: the profile requires its real-time settings (rt.required): {}", failures.join("; "))]
pub struct RtRequiredError {
    /// The thread (`bridge`, `ecat-txrx`, …).
    pub thread: String,
    /// What could not be applied, and why.
    pub failures: Vec<String>,
}

/// Applies the cycle thread's settings from the environment ([`ThreadRt::from_env`]) to the
/// calling thread, which must be the one that runs the cycle. Without settings in the
/// environment it does nothing; a malformed variable is logged and ignored.
pub fn apply_cycle_thread_from_env(thread: &str) -> Result<(), RtRequiredError> {
    match ThreadRt::from_env() {
        Ok(rt) => rt.apply_to_current_thread(thread),
        Err(e) => {
            tracing::warn!("{thread} thread: real-time settings ignored: {e}");
            Ok(())
        }
    }
}

/// The nice value of processes that serve people, not the loop (the live viewer): on a
/// shared core the loop's processes, at the normal priority or above, always run first.
pub const BACKGROUND_NICE: i32 = 10;

/// Lowers the calling thread's scheduling priority to nice `nice` (on Linux a thread's own;
/// threads it creates afterwards inherit it, so call it first in `main`). Lowering needs no
/// privilege.
pub fn lower_priority(nice: i32) -> std::io::Result<()> {
    // SAFETY: plain syscall on the calling thread (who = 0).
    let rc = unsafe { libc::setpriority(libc::PRIO_PROCESS, 0, nice) };
    if rc == 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error())
    }
}

/// Lowers the calling thread (call it first in `main`, before logging starts its thread) to
/// [`BACKGROUND_NICE`], for a process that serves the loop's observers (recorder, planner,
/// viewer). The result is the line to log once logging is up: `Ok` to log as info, `Err` as a
/// warning.
pub fn lower_to_background(process: &str) -> Result<String, String> {
    match lower_priority(BACKGROUND_NICE) {
        Ok(()) => Ok(format!(
            "{process}: nice {BACKGROUND_NICE} (below the loop's processes)"
        )),
        Err(e) => Err(format!(
            "{process}: priority not lowered ({e}); it competes with the loop"
        )),
    }
}

/// Logs the outcome of [`lower_to_background`].
pub fn log_background(outcome: &Result<String, String>) {
    match outcome {
        Ok(m) => tracing::info!("{m}"),
        Err(m) => tracing::warn!("{m}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thread_settings_survive_the_environment_round_trip() {
        let rt = ThreadRt {
            settings: RtSettings {
                fifo_priority: Some(90),
                cpus: vec![2, 3],
                mlockall: false,
            },
            required: true,
        };
        let env = rt.env();
        let get = |k: &str| env.iter().find(|(n, _)| n == k).map(|(_, v)| v.as_str());
        assert_eq!(get(CPUS_ENV), Some("2,3"));
        let back = ThreadRt::parse(get(PRIORITY_ENV), get(CPUS_ENV), get(REQUIRED_ENV)).unwrap();
        assert_eq!(back, rt);
        assert_eq!(
            ThreadRt::parse(None, None, None).unwrap(),
            ThreadRt::default()
        );
    }

    #[test]
    fn malformed_thread_settings_are_refused_with_the_variable_named() {
        let e = ThreadRt::parse(Some("120"), None, None).unwrap_err();
        assert!(e.contains(PRIORITY_ENV), "{e}");
        let e = ThreadRt::parse(None, Some("2,x"), None).unwrap_err();
        assert!(e.contains(CPUS_ENV), "{e}");
    }

    #[test]
    fn a_helper_thread_runs_one_above_the_cycle_thread_capped_at_99() {
        let rt = ThreadRt::parse(Some("90"), Some("1"), None).unwrap();
        assert_eq!(rt.raised(1).settings.fifo_priority, Some(91));
        assert_eq!(rt.raised(1).settings.cpus, vec![1]);
        let top = ThreadRt::parse(Some("99"), None, None).unwrap();
        assert_eq!(top.raised(1).settings.fifo_priority, Some(99));
    }

    #[test]
    fn a_probe_changes_nothing_of_the_calling_thread() {
        // SAFETY: sched_getscheduler(0) reads the calling thread's policy.
        let before = unsafe { libc::sched_getscheduler(0) };
        let _ = probe(&RtSettings {
            fifo_priority: Some(10),
            cpus: vec![0],
            mlockall: false,
        });
        // SAFETY: as above.
        assert_eq!(unsafe { libc::sched_getscheduler(0) }, before);
    }

    #[test]
    fn a_required_setting_that_fails_is_an_error_naming_the_thread() {
        // A CPU past CPU_SETSIZE leaves the mask empty: the affinity fails whatever the privileges.
        let rt = ThreadRt {
            settings: RtSettings {
                fifo_priority: None,
                cpus: vec![libc::CPU_SETSIZE as usize + 1],
                mlockall: false,
            },
            required: true,
        };
        let e = std::thread::spawn(move || rt.apply_to_current_thread("bridge"))
            .join()
            .unwrap()
            .unwrap_err();
        assert_eq!(e.thread, "bridge");
        assert!(e.to_string().contains("CPU affinity"), "{e}");
    }

    #[test]
    fn a_thread_lowered_to_the_background_keeps_that_nice_and_its_threads_inherit_it() {
        let (own, child) = std::thread::spawn(|| {
            lower_priority(BACKGROUND_NICE).unwrap();
            // SAFETY: reads the calling thread's nice value.
            let own = unsafe { libc::getpriority(libc::PRIO_PROCESS, 0) };
            let child = std::thread::spawn(|| unsafe { libc::getpriority(libc::PRIO_PROCESS, 0) })
                .join()
                .unwrap();
            (own, child)
        })
        .join()
        .unwrap();
        assert_eq!(own, BACKGROUND_NICE);
        assert_eq!(child, BACKGROUND_NICE);
    }
}
