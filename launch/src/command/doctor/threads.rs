//! With `--domain D`: each running process of the domain, thread by thread, from
//! `/proc/PID/task/TID/stat` (policy, real-time priority) and `status` (`Cpus_allowed_list`),
//! against the profile: the cycle thread (the main thread) has the profile's SCHED_FIFO
//! priority and CPUs, the bridge's `ecat-txrx` thread one priority above on the same CPUs, the
//! bus threads the cycle thread starts ([`INHERITING`]) its settings or none, and every other
//! thread — the supervisor's included — the normal scheduler.

use super::check::{format_cpulist, parse_cpulist, Check, Machine};
use crate::profile::{Profile, RtSpec};

/// Threads the bridge's cycle thread starts while it opens the bus, which inherit its settings:
/// ethercrab's I/O reactor (`async-io`, which wakes `ecat-txrx` on each frame) and the
/// in-process SubDevice emulator (`ecat-emu`, standing in for the drives).
pub const INHERITING: [&str; 2] = ["async-io", "ecat-emu"];

/// One thread as `/proc` shows it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ThreadInfo {
    /// Thread id.
    pub tid: i32,
    /// Its name (`comm`).
    pub comm: String,
    /// Scheduling policy (0 SCHED_OTHER, 1 SCHED_FIFO, 2 SCHED_RR, 3 BATCH, 5 IDLE, 6 DEADLINE).
    pub policy: i32,
    /// Real-time priority (0 for the normal scheduler).
    pub rt_priority: u32,
    /// CPUs it may run on.
    pub cpus: Vec<usize>,
}

impl ThreadInfo {
    fn is_realtime(&self) -> bool {
        matches!(self.policy, 1 | 2 | 6)
    }

    fn describe(&self) -> String {
        let policy = match self.policy {
            0 => "SCHED_OTHER".to_string(),
            1 => format!("SCHED_FIFO {}", self.rt_priority),
            2 => format!("SCHED_RR {}", self.rt_priority),
            3 => "SCHED_BATCH".to_string(),
            5 => "SCHED_IDLE".to_string(),
            6 => "SCHED_DEADLINE".to_string(),
            p => format!("policy {p}"),
        };
        format!(
            "'{}' {policy} CPU {}",
            self.comm,
            format_cpulist(&self.cpus)
        )
    }
}

/// Parses one `/proc/PID/task/TID/stat` line (the name may hold spaces and parentheses).
pub fn parse_stat(line: &str) -> Option<(i32, String, i32, u32)> {
    let open = line.find('(')?;
    let close = line.rfind(')')?;
    let tid = line[..open].trim().parse().ok()?;
    let comm = line[open + 1..close].to_string();
    // Fields after the name start at field 3 (state); rt_priority is 40, policy 41.
    let rest: Vec<&str> = line[close + 1..].split_whitespace().collect();
    let rt_priority = rest.get(37)?.parse().ok()?;
    let policy = rest.get(38)?.parse().ok()?;
    Some((tid, comm, policy, rt_priority))
}

/// The threads of process `pid`, main thread first.
pub fn read_threads(m: &Machine, pid: i32) -> Vec<ThreadInfo> {
    let mut tids: Vec<i32> = std::fs::read_dir(m.path(format!("/proc/{pid}/task")))
        .map(|r| {
            r.flatten()
                .filter_map(|e| e.file_name().to_str()?.parse().ok())
                .collect()
        })
        .unwrap_or_default();
    tids.sort_by_key(|t| (*t != pid, *t));
    tids.into_iter()
        .filter_map(|tid| {
            let base = format!("/proc/{pid}/task/{tid}");
            let (tid, comm, policy, rt_priority) = parse_stat(&m.read(format!("{base}/stat"))?)?;
            let cpus = m
                .read(format!("{base}/status"))
                .and_then(|s| {
                    s.lines()
                        .find_map(|l| l.strip_prefix("Cpus_allowed_list:"))
                        .map(parse_cpulist)
                })
                .unwrap_or_default();
            Some(ThreadInfo {
                tid,
                comm,
                policy,
                rt_priority,
                cpus,
            })
        })
        .collect()
}

/// The profile's rt settings of a process (`None`: not in the profile, e.g. the supervisor).
pub fn rt_of<'a>(profile: &'a Profile, process: &str) -> Option<&'a RtSpec> {
    profile
        .processes
        .iter()
        .find(|p| p.name == process)
        .map(|p| &p.rt)
}

/// The mode of the run in a domain, from its loop closer's command line (`--mode lockstep` or
/// `--mode=lockstep`: the plant's or the bridge's); realtime if there is none or it cannot be
/// read.
pub fn domain_mode(m: &Machine, nodes: &[arm_interfaces::domain::NodeInfo]) -> arm_scenario::Mode {
    let lockstep = nodes
        .iter()
        .filter(|n| n.alive && (n.name == "plant" || n.name == "bridge"))
        .filter_map(|n| m.read(format!("/proc/{}/cmdline", n.pid?)))
        .any(|cmdline| {
            let args: Vec<&str> = cmdline.split('\0').collect();
            args.contains(&"--mode=lockstep")
                || args.windows(2).any(|w| w == ["--mode", "lockstep"])
        });
    if lockstep {
        arm_scenario::Mode::Lockstep
    } else {
        arm_scenario::Mode::Realtime
    }
}

/// `rt` as a run of `mode` applies it ([`RtSpec::fifo_priority_in`]).
pub fn in_mode(rt: &RtSpec, mode: arm_scenario::Mode) -> RtSpec {
    RtSpec {
        fifo_priority: rt.fifo_priority_in(mode),
        ..rt.clone()
    }
}

/// One process's threads against its rt settings (see the module doc).
pub fn judge_process(name: &str, pid: i32, threads: &[ThreadInfo], rt: Option<&RtSpec>) -> Check {
    let check = format!("threads of {name}");
    if threads.is_empty() {
        return Check::warn(
            &check,
            format!("pid {pid}: no threads readable in /proc/{pid}/task"),
            "run arm doctor as the stack's user (or root)",
        );
    }
    let prio = rt.and_then(|r| r.fifo_priority);
    let expected = |t: &ThreadInfo| -> Option<u32> {
        let p = prio? as u32;
        if t.tid == pid {
            Some(p)
        } else if t.comm == "ecat-txrx" {
            Some((p + 1).min(99))
        } else {
            None
        }
    };
    let want_cpus = rt.map(|r| r.cpus.clone()).unwrap_or_default();
    let mut wrong_rt = Vec::new();
    let mut missing = Vec::new();
    let mut rt_threads = Vec::new();
    let mut others = 0;
    for t in threads {
        if prio.is_some_and(|p| t.policy == 0 || (t.policy == 1 && t.rt_priority == p as u32))
            && t.tid != pid
            && INHERITING.contains(&t.comm.as_str())
        {
            if t.policy == 1 {
                rt_threads.push(format!("{} (inherited)", t.describe()));
            } else {
                others += 1;
            }
            continue;
        }
        match expected(t) {
            None if t.is_realtime() => wrong_rt.push(t.describe()),
            None => others += 1,
            Some(p) => {
                let mut cpus = want_cpus.clone();
                cpus.sort_unstable();
                if t.policy != 1 || t.rt_priority != p || (!cpus.is_empty() && t.cpus != cpus) {
                    missing.push(format!(
                        "{} (the profile: SCHED_FIFO {p}{})",
                        t.describe(),
                        if cpus.is_empty() {
                            String::new()
                        } else {
                            format!(" CPU {}", format_cpulist(&cpus))
                        }
                    ));
                } else {
                    rt_threads.push(t.describe());
                }
            }
        }
    }
    let summary = format!(
        "pid {pid}: {}{others} other thread(s) on the normal scheduler",
        rt_threads
            .iter()
            .map(|s| format!("{s}, "))
            .collect::<String>()
    );
    if !wrong_rt.is_empty() {
        Check::fail(
            &check,
            format!("pid {pid}: {} real-time, but only the cycle thread (and the bridge's bus threads) may be", wrong_rt.join(", ")),
            "real-time settings are per thread (arm_runtime::realtime::ThreadRt); a thread spawned from the cycle thread inherits them: spawn it before, or reset it",
        )
    } else if !missing.is_empty() {
        let fix = "grant CAP_SYS_NICE or an rtprio limit (see the RLIMIT_RTPRIO check); the process logged why at start";
        let detail = format!("pid {pid}: {}", missing.join(", "));
        if rt.is_some_and(|r| r.required) {
            Check::fail(&check, detail, fix)
        } else {
            Check::warn(&check, detail, fix)
        }
    } else {
        Check::pass(&check, summary)
    }
}

#[cfg(test)]
mod tests {
    use super::super::testing::fake;
    use super::*;
    use crate::command::doctor::check::Status;

    fn stat(tid: i32, comm: &str, prio: u32, policy: i32) -> String {
        // 52 fields as in Linux 6.x; rt_priority is field 40, policy 41.
        let mut f: Vec<String> = (3..=52).map(|_| "0".to_string()).collect();
        f[0] = "S".into();
        f[37] = prio.to_string();
        f[38] = policy.to_string();
        format!("{tid} ({comm}) {}", f.join(" "))
    }

    fn process(threads: &[(i32, &str, u32, i32, &str)]) -> (tempfile::TempDir, Machine) {
        let mut files = Vec::new();
        for (tid, comm, prio, policy, cpus) in threads {
            files.push((
                format!("proc/100/task/{tid}/stat"),
                stat(*tid, comm, *prio, *policy),
            ));
            files.push((
                format!("proc/100/task/{tid}/status"),
                format!("Name:\t{comm}\nCpus_allowed_list:\t{cpus}\n"),
            ));
        }
        let refs: Vec<(&str, &str)> = files
            .iter()
            .map(|(a, b)| (a.as_str(), b.as_str()))
            .collect();
        fake(&refs)
    }

    fn bridge_rt(required: bool) -> RtSpec {
        RtSpec {
            fifo_priority: Some(90),
            cpus: vec![1],
            mlockall: true,
            required,
            lockstep: false,
        }
    }

    #[test]
    fn a_stat_line_with_spaces_in_the_name_parses() {
        let s = stat(7, "a (b) c", 80, 1);
        assert_eq!(parse_stat(&s), Some((7, "a (b) c".into(), 1, 80)));
    }

    #[test]
    fn the_cycle_and_exchange_threads_real_time_the_rest_normal_passes() {
        let (_d, m) = process(&[
            (100, "arm-bridge", 90, 1, "1"),
            (101, "ecat-txrx", 91, 1, "1"),
            (102, "helper", 0, 0, "0-1"),
            (103, "async-io", 90, 1, "1"),
        ]);
        let threads = read_threads(&m, 100);
        assert_eq!(threads[0].tid, 100);
        let c = judge_process("bridge", 100, &threads, Some(&bridge_rt(false)));
        assert_eq!(c.status, Status::Pass, "{c:?}");
        assert!(
            c.detail.contains("'ecat-txrx' SCHED_FIFO 91 CPU 1"),
            "{c:?}"
        );
        assert!(
            c.detail
                .contains("'async-io' SCHED_FIFO 90 CPU 1 (inherited)"),
            "{c:?}"
        );
    }

    #[test]
    fn a_bus_thread_above_the_cycle_thread_fails() {
        let (_d, m) = process(&[
            (100, "arm-bridge", 90, 1, "1"),
            (103, "async-io", 95, 1, "1"),
        ]);
        let c = judge_process(
            "bridge",
            100,
            &read_threads(&m, 100),
            Some(&bridge_rt(false)),
        );
        assert_eq!(c.status, Status::Fail, "{c:?}");
    }

    #[test]
    fn a_cycle_thread_without_its_priority_warns_or_fails_when_required() {
        let (_d, m) = process(&[(100, "arm-bridge", 0, 0, "0-1")]);
        let threads = read_threads(&m, 100);
        let c = judge_process("bridge", 100, &threads, Some(&bridge_rt(false)));
        assert_eq!(c.status, Status::Warn, "{c:?}");
        assert!(
            c.detail.contains("the profile: SCHED_FIFO 90 CPU 1"),
            "{c:?}"
        );
        let c = judge_process("bridge", 100, &threads, Some(&bridge_rt(true)));
        assert_eq!(c.status, Status::Fail);
    }

    #[test]
    fn a_lockstep_run_expects_its_loop_on_the_normal_scheduler_unless_the_profile_asks() {
        let (_d, m) = fake(&[
            (
                "proc/100/cmdline",
                "arm-bridge\0--mode\0lockstep\0--domain\0d\0",
            ),
            ("proc/100/task/100/stat", &stat(100, "arm-bridge", 0, 0)),
            ("proc/100/task/100/status", "Cpus_allowed_list:\t1\n"),
            ("proc/200/cmdline", "arm-bridge\0--mode\0realtime\0"),
            ("proc/300/cmdline", "arm-plant\0--mode=lockstep\0"),
        ]);
        let node = |pid| arm_interfaces::domain::NodeInfo {
            name: "bridge".into(),
            pid: Some(pid),
            alive: true,
        };
        let lockstep = domain_mode(&m, &[node(100)]);
        assert_eq!(lockstep, arm_scenario::Mode::Lockstep);
        assert_eq!(domain_mode(&m, &[node(200)]), arm_scenario::Mode::Realtime);
        assert_eq!(domain_mode(&m, &[]), arm_scenario::Mode::Realtime);
        assert_eq!(domain_mode(&m, &[node(300)]), arm_scenario::Mode::Lockstep);
        let threads = read_threads(&m, 100);
        let rt = in_mode(&bridge_rt(true), lockstep);
        let c = judge_process("bridge", 100, &threads, Some(&rt));
        assert_eq!(c.status, Status::Pass, "{c:?}");
        let asks = RtSpec {
            lockstep: true,
            ..bridge_rt(true)
        };
        let c = judge_process("bridge", 100, &threads, Some(&in_mode(&asks, lockstep)));
        assert_eq!(c.status, Status::Fail, "{c:?}");
    }

    #[test]
    fn another_thread_in_real_time_fails() {
        let (_d, m) = process(&[(100, "arm", 0, 0, "0-1"), (103, "stream", 50, 1, "0-1")]);
        let c = judge_process("arm-supervisor", 100, &read_threads(&m, 100), None);
        assert_eq!(c.status, Status::Fail, "{c:?}");
        assert!(c.detail.contains("'stream' SCHED_FIFO 50"), "{c:?}");
    }
}
