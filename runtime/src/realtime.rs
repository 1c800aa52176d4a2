//! Real-time settings: SCHED_FIFO priority, CPU affinity, locked memory.

/// Environment variable asking a process to lock its memory at start-up (set by the supervisor;
/// `mlockall` does not survive `exec`, so the child must call it itself).
pub const MLOCKALL_ENV: &str = "RBF_ARM_MLOCKALL";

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
            tracing::warn!("{w}");
        }
    }
}
