//! Stopping the commands that start processes: `arm launch`, `arm compare` and
//! `arm bench latency` each get SIGKILL, SIGTERM and SIGINT mid-run (while their service
//! processes run). On SIGTERM and SIGINT the command stops every child and removes every domain
//! it made, then exits 130; on SIGKILL its children stop by themselves (parent-death signal),
//! and the next run of the same command reclaims what the killed one left in the shared-memory
//! root.
//!
//! Each command runs with its own shared-memory root (`RBF_ARM_SHM_DIR`, a fresh temporary
//! directory) and the processes of a test are found by that variable in their environment, so
//! tests running in parallel never see each other's processes. No duration is asserted: every
//! wait ends as soon as its condition holds.

use arm_tests::*;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// Live processes (not zombies) whose environment has `RBF_ARM_SHM_DIR=<root>`, with their
/// command names.
fn processes_of(root: &Path) -> Vec<(i32, String)> {
    let needle = format!("RBF_ARM_SHM_DIR={}", root.display());
    let mut out = Vec::new();
    let Ok(entries) = std::fs::read_dir("/proc") else {
        return out;
    };
    for e in entries.flatten() {
        let Some(pid) = e.file_name().to_str().and_then(|s| s.parse::<i32>().ok()) else {
            continue;
        };
        let Ok(env) = std::fs::read(format!("/proc/{pid}/environ")) else {
            continue;
        };
        if env.split(|b| *b == 0).any(|v| v == needle.as_bytes()) && process_alive(pid) {
            let comm = std::fs::read_to_string(format!("/proc/{pid}/comm")).unwrap_or_default();
            out.push((pid, comm.trim().to_string()));
        }
    }
    out
}

/// Waits (generously, ending as soon as it holds) for `cond`; false if it never held.
fn wait_until(what: &str, mut cond: impl FnMut() -> bool) -> bool {
    let t0 = Instant::now();
    while t0.elapsed() < Duration::from_secs(180) {
        if cond() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    eprintln!("gave up waiting for: {what}");
    false
}

/// Entries of the shared-memory root (domain directories), and the flat `/dev/shm` segments of
/// the domains named in `domains`.
fn shm_leftovers(root: &Path, domains: &[String]) -> Vec<PathBuf> {
    let mut out: Vec<PathBuf> = std::fs::read_dir(root)
        .map(|r| r.flatten().map(|e| e.path()).collect())
        .unwrap_or_default();
    if let Ok(entries) = std::fs::read_dir("/dev/shm") {
        for e in entries.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            if domains
                .iter()
                .any(|d| name.starts_with(&format!("arm_{d}_")))
            {
                out.push(e.path());
            }
        }
    }
    out
}

fn domain_dirs(root: &Path) -> Vec<String> {
    std::fs::read_dir(root)
        .map(|r| {
            r.flatten()
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .collect()
        })
        .unwrap_or_default()
}

/// Starts `cmd` (its shared-memory root set to `root`) and waits until processes named
/// `running` are all up among its children; returns the child and every domain seen so far.
fn start_until(
    mut cmd: Command,
    root: &Path,
    running: &[&str],
    domains: &mut Vec<String>,
) -> Child {
    cmd.env("RBF_ARM_SHM_DIR", root)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    let mut child = cmd.spawn().expect("spawn");
    let mut ended = false;
    let up = wait_until(&format!("{running:?} running"), || {
        for d in domain_dirs(root) {
            if !domains.contains(&d) {
                domains.push(d);
            }
        }
        if child.try_wait().ok().flatten().is_some() {
            ended = true;
            return true;
        }
        let names: Vec<String> = processes_of(root).into_iter().map(|p| p.1).collect();
        running.iter().all(|r| names.iter().any(|n| n == r))
    });
    if ended || !up {
        let _ = child.kill();
        panic!(
            "the command never ran {running:?}:\n{}",
            text(&wait_output(&mut child))
        );
    }
    child
}

/// SIGKILL, then SIGTERM, then SIGINT to `make()`'s command mid-run (when `running` are up),
/// each time checking what the brief of issue 17 asks: no process of the command left, and
/// after SIGTERM/SIGINT (exit 130) no domain of it left in the shared-memory root or
/// `/dev/shm`; after SIGKILL the next run reclaims the killed one's domain.
fn stop_three_ways(tag: &str, running: &[&str], make: impl Fn(&World) -> Command) {
    let w = World::new(tag);
    let root = w.dir.path().join("shm");
    let mut domains = Vec::new();
    for sig in [libc::SIGKILL, libc::SIGTERM, libc::SIGINT] {
        let mut child = start_until(make(&w), &root, running, &mut domains);
        let pid = child.id() as i32;
        let children: Vec<(i32, String)> = processes_of(&root)
            .into_iter()
            .filter(|p| p.0 != pid)
            .collect();
        eprintln!("{tag}: signal {sig} to {pid}; children {children:?}");
        signal(pid, sig);
        let out = wait_output(&mut child);
        let msg = text(&out);
        assert!(!msg.contains("panicked"), "{tag} {sig}: {msg}");
        let gone = wait_until("every child gone", || processes_of(&root).is_empty());
        assert!(
            gone,
            "{tag}: after signal {sig} these outlived the command: {:?}\n{msg}",
            processes_of(&root)
        );
        if sig == libc::SIGKILL {
            continue;
        }
        assert_eq!(out.status.code(), Some(130), "{tag} {sig}: {msg}");
        let left = shm_leftovers(&root, &domains);
        assert!(
            left.is_empty(),
            "{tag}: after signal {sig} the domains {domains:?} left {left:?}\n{msg}"
        );
    }
}

#[test]
fn sigkill_sigterm_and_sigint_to_arm_launch_leave_no_process_and_no_domain() {
    stop_three_ways(
        "stop-launch",
        &["arm-plant", "arm-controller", "arm-planner", "arm-recorder"],
        |w| {
            let mut c = w.arm();
            c.args([
                "launch",
                "sim",
                "--quiet",
                "--no-report",
                "--mode",
                "realtime",
            ])
            .args(w.launch_args());
            c
        },
    );
}

#[test]
fn sigkill_sigterm_and_sigint_to_arm_compare_leave_no_process_and_no_domain() {
    stop_three_ways("stop-compare", &["arm-plant", "arm-controller"], |w| {
        let mut c = w.arm();
        c.args(["compare", "--laws", "pd,pid,rbf,pd-gravity,computed-torque"])
            .args(["--domain", w.domain.name()])
            .arg("--out")
            .arg(w.dir.path().join("compare"));
        c
    });
}

#[test]
fn sigkill_sigterm_and_sigint_to_arm_bench_leave_no_process_and_no_domain() {
    stop_three_ways("stop-bench", &["arm-plant", "arm-controller"], |w| {
        let mut c = w.arm();
        // The realtime path runs 20 s at 1 kHz: the processes are caught running.
        c.args(["bench", "latency", "--law", "pd", "--rate", "1000", "--out"])
            .arg(w.dir.path().join("bench"));
        c
    });
}
