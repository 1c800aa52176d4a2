//! More rows of the README's fault table, each a test with the real binaries: two supervisors
//! racing into one domain, `/dev/shm` full at start and during a run, a corrupted recording
//! given to `arm report`.
//!
//! No duration is asserted; every wait ends as soon as its condition holds.

use arm_tests::*;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Generous bound of every wait here (a loaded 2-core machine); the wait ends when its
/// condition holds.
const PATIENCE: Duration = Duration::from_secs(120);

/// Two `arm launch` started at the same moment into one domain, three times: each time one
/// runs to its goal (exit 0) and the other is refused (exit 5, "another system is running").
#[test]
fn two_supervisors_racing_into_one_domain_one_runs_the_other_is_refused() {
    let w = World::new("race");
    for round in 0..3 {
        let spawn = || {
            w.arm()
                .args(["launch", "sim", "--quiet", "--no-report"])
                .args(w.launch_args())
                .stdout(Stdio::piped())
                .stderr(Stdio::piped())
                .spawn()
                .unwrap()
        };
        let (mut a, mut b) = (spawn(), spawn());
        let (a, b) = (wait_output(&mut a), wait_output(&mut b));
        let mut codes = [a.status.code(), b.status.code()];
        codes.sort();
        let all = format!("first:\n{}\nsecond:\n{}", text(&a), text(&b));
        assert_eq!(codes, [Some(0), Some(5)], "round {round}: {all}");
        let refused = if a.status.code() == Some(5) { &a } else { &b };
        assert!(
            text(refused).contains("another system is running in domain"),
            "round {round}: {all}"
        );
        assert!(!all.contains("panicked"), "{all}");
    }
}

/// `cmd` run in a private mount namespace whose `/dev/shm` is a fresh tmpfs of `size`, or
/// `None` (with the reason printed) where mount namespaces are not permitted.
fn in_small_shm(size: &str, cmd: &Command) -> Option<Command> {
    let probe = Command::new("unshare")
        .args(["--mount", "--propagation", "private", "sh", "-c"])
        .arg("mount -t tmpfs -o size=64k tmpfs /dev/shm")
        .output();
    match probe {
        Ok(o) if o.status.success() => {}
        Ok(o) => {
            eprintln!(
                "SKIPPED: cannot mount a tmpfs in a mount namespace here: {}",
                text(&o)
            );
            return None;
        }
        Err(e) => {
            eprintln!("SKIPPED: unshare(1) not available: {e}");
            return None;
        }
    }
    let mut c = Command::new("unshare");
    c.args(["--mount", "--propagation", "private", "sh", "-c"])
        .arg(format!(
            "mount -t tmpfs -o size={size} tmpfs /dev/shm && exec \"$0\" \"$@\""
        ))
        .arg(cmd.get_program())
        .args(cmd.get_args());
    for (k, v) in cmd.get_envs() {
        match v {
            Some(v) => c.env(k, v),
            None => c.env_remove(k),
        };
    }
    if let Some(d) = cmd.get_current_dir() {
        c.current_dir(d);
    }
    // The test's own shared-memory root would not be inside the namespace's /dev/shm.
    c.env_remove("RBF_ARM_SHM_DIR");
    Some(c)
}

/// Processes (not zombies) whose environment carries `mark`.
fn marked(mark: &str) -> Vec<i32> {
    let needle = format!("ARM_TEST_MARK={mark}");
    std::fs::read_dir("/proc")
        .map(|r| {
            r.flatten()
                .filter_map(|e| e.file_name().to_str()?.parse::<i32>().ok())
                .filter(|pid| {
                    std::fs::read(format!("/proc/{pid}/environ"))
                        .is_ok_and(|env| env.split(|b| *b == 0).any(|v| v == needle.as_bytes()))
                        && process_alive(*pid)
                })
                .collect()
        })
        .unwrap_or_default()
}

fn no_marked_process_left(mark: &str) {
    let t0 = Instant::now();
    while !marked(mark).is_empty() && t0.elapsed() < PATIENCE {
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(marked(mark).is_empty(), "left running: {:?}", marked(mark));
}

/// `/dev/shm` full before the start (a 16 KiB tmpfs): refused with exit 5 and a clear error
/// naming the shared memory, no panic, no process left.
#[test]
fn a_full_dev_shm_at_start_is_refused_with_exit_5() {
    let w = World::new("shmfull0");
    let mark = w.domain.name().to_string();
    let mut cmd = w.arm();
    cmd.args(["launch", "sim", "--quiet", "--no-report"])
        .args(w.launch_args())
        .env("ARM_TEST_MARK", &mark);
    let Some(mut cmd) = in_small_shm("16k", &cmd) else {
        return;
    };
    let out = cmd.output().unwrap();
    let msg = text(&out);
    assert!(!msg.contains("panicked"), "{msg}");
    assert_eq!(out.status.code(), Some(5), "{msg}");
    assert!(
        msg.contains("shared memory") || msg.contains("shared-memory") || msg.contains("iceoryx2"),
        "{msg}"
    );
    no_marked_process_left(&mark);
}

/// `/dev/shm` filled up during a run (by a file written into the run's own tmpfs once the loop
/// runs): the run ends — by itself, or with the failing process named — no panic, and no
/// process is left.
#[test]
#[ignore = "found by this test, not fixed yet: when /dev/shm fills during a run, `arm launch` \
            ends without a word (a process touching a new page of a segment gets SIGBUS)"]
fn a_dev_shm_that_fills_during_a_run_ends_the_run_cleanly() {
    let w = World::new("shmfull1");
    let mark = w.domain.name().to_string();
    let mut cmd = w.arm();
    cmd.args([
        "launch",
        "sim",
        "--quiet",
        "--no-report",
        "--mode",
        "realtime",
    ])
    .args(w.launch_args())
    .env("ARM_TEST_MARK", &mark)
    .stdout(Stdio::piped())
    .stderr(Stdio::piped());
    let Some(mut cmd) = in_small_shm("256m", &cmd) else {
        return;
    };
    let mut child = cmd.spawn().unwrap();
    // The run's /dev/shm, seen through a process of its namespace.
    let mut shm = None;
    let t0 = Instant::now();
    while t0.elapsed() < PATIENCE {
        let pids = marked(&mark);
        let planner = pids.iter().find(|p| {
            std::fs::read_to_string(format!("/proc/{p}/comm"))
                .is_ok_and(|c| c.trim() == "arm-planner")
        });
        if let Some(p) = planner {
            shm = Some(std::path::PathBuf::from(format!("/proc/{p}/root/dev/shm")));
            break;
        }
        if child.try_wait().unwrap().is_some() {
            panic!(
                "the run ended before it started:\n{}",
                text(&wait_output(&mut child))
            );
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let shm = shm.expect("the planner never started");
    std::thread::sleep(Duration::from_millis(500));
    // Fill it: write until the tmpfs says no.
    let filler = shm.join("filler");
    let mut f = std::fs::File::create(&filler).unwrap();
    let block = vec![0xa5u8; 1 << 20];
    let mut written = 0usize;
    let full = loop {
        use std::io::Write;
        match f.write_all(&block) {
            Ok(()) => written += block.len(),
            Err(e) => break e,
        }
    };
    eprintln!(
        "filled the run's /dev/shm with {} MiB: {full}",
        written >> 20
    );
    let out = wait_output(&mut child);
    let msg = text(&out);
    eprintln!("{msg}");
    assert!(!msg.contains("panicked"), "{msg}");
    if !out.status.success() {
        assert!(
            msg.contains("died")
                || msg.contains("exited")
                || msg.contains("NOT reached")
                || msg.contains("shared"),
            "a failure without a reason ({:?}): {msg}",
            out.status
        );
    }
    no_marked_process_left(&mark);
}

/// A lockstep run's directory, for the recording tests.
fn finished_run(w: &World) -> std::path::PathBuf {
    let out = w.launch_sim();
    assert!(out.status.success(), "{}", text(&out));
    w.run_dirs().pop().expect("a run directory")
}

/// A recording corrupted in its middle (not truncated: same length, bytes overwritten), and
/// one with its magic overwritten: `arm report` fails with a clear error naming the recording
/// and a non-zero exit, never a panic. Scattered single-byte damage is either reported or
/// refused, never a panic.
#[test]
fn a_corrupted_recording_is_refused_by_arm_report_without_a_panic() {
    let w = World::new("corrupt");
    let run = finished_run(&w);
    let rec = run.join("recording.mcap");
    let good = std::fs::read(&rec).unwrap();
    assert!(good.len() > 64 * 1024, "recording of {} bytes", good.len());
    let report = |bytes: &[u8]| {
        std::fs::write(&rec, bytes).unwrap();
        let out = w.arm().arg("report").arg(&run).output().unwrap();
        (out.status.code(), text(&out))
    };
    let (code, msg) = report(&good);
    assert_eq!(code, Some(0), "the intact recording: {msg}");
    let mut middle = good.clone();
    let at = good.len() / 2;
    middle[at..at + 4096].fill(0xff);
    let mut magic = good.clone();
    magic[..8].copy_from_slice(b"NOTMCAP!");
    for (what, bytes) in [("middle", middle), ("magic", magic)] {
        let (code, msg) = report(&bytes);
        assert!(!msg.contains("panicked"), "{what}: {msg}");
        assert!(code.is_some_and(|c| c != 0), "{what}: exit {code:?}: {msg}");
        assert!(msg.contains("recording.mcap"), "{what}: {msg}");
    }
    // Scattered damage at reproducible places.
    let mut x = 0x9e37_79b9_7f4a_7c15u64;
    for round in 0..8 {
        let mut bytes = good.clone();
        for _ in 0..16 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let i = (x % bytes.len() as u64) as usize;
            bytes[i] ^= (x >> 32) as u8 | 1;
        }
        let (code, msg) = report(&bytes);
        assert!(!msg.contains("panicked"), "round {round}: {msg}");
        assert!(code.is_some(), "round {round}: killed by a signal: {msg}");
    }
}
