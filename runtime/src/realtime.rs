//! Real-time settings: SCHED_FIFO priority, CPU affinity, locked memory.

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
    let mut warnings = Vec::new();
    if let Some(prio) = settings.fifo_priority {
        let param = libc::sched_param {
            sched_priority: prio,
        };
        // SAFETY: plain syscall on the calling thread with a valid parameter struct.
        let rc = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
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
            libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set)
        };
        if rc != 0 {
            warnings.push(format!(
                "CPU affinity {:?} not applied ({})",
                settings.cpus,
                std::io::Error::last_os_error()
            ));
        }
    }
    if settings.mlockall {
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
