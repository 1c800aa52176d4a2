//! More rows of the README's fault table, each a test with the real binaries: two supervisors
//! racing into one domain, `/dev/shm` full at start and during a run, a corrupted recording
//! given to `arm report`, a frozen (SIGSTOP) plant and bridge, and the e-stop and forged
//! operator requests through the bridge.
//!
//! No duration is asserted; every wait ends as soon as its condition holds.

use arm_interfaces::{
    services, FaultCode, JointState, OperatorCommand, OperatorRequest, StatusBits,
};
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
/// runs): every segment exists before the loop runs and the loop's processes lock their pages
/// (`mlockall`), so the run goes on to its end; a process that does fault on a page the full
/// tmpfs cannot give (SIGBUS) is a peer lost, named. Either way no panic, no silent failure, and
/// no process left.
#[test]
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

/// `arm launch <args>` started in `w` with its output (not `--quiet`: the loop closer's log
/// lines name its faults) into `<tmp>/launch.log`, and its processes marked for
/// [`no_marked_process_left`].
fn spawn_launch(w: &mut World, args: &[&str]) -> std::path::PathBuf {
    let log = w.dir.path().join("launch.log");
    let out = std::fs::File::create(&log).unwrap();
    let mut cmd = w.arm();
    cmd.arg("launch")
        .args(args)
        .arg("--no-report")
        .args(w.launch_args())
        .env("ARM_TEST_MARK", w.domain.name())
        .stdin(Stdio::null())
        .stdout(out.try_clone().unwrap())
        .stderr(out);
    w.spawn(cmd);
    log
}

/// The output so far of a run started with [`spawn_launch`].
fn launch_log(log: &std::path::Path) -> String {
    std::fs::read_to_string(log).unwrap_or_default()
}

type StateSub =
    iceoryx2::port::subscriber::Subscriber<iceoryx2::prelude::ipc::Service, JointState, ()>;

fn state_subscriber(node: &iceoryx2::prelude::Node<iceoryx2::prelude::ipc::Service>) -> StateSub {
    services::joint_state(node)
        .unwrap()
        .subscriber_builder()
        .buffer_size(services::LOSSLESS_BUFFER)
        .create()
        .unwrap()
}

/// Joint states received until `until` holds, or for at most `d`.
fn watch(sub: &StateSub, d: Duration, until: impl Fn(&[JointState]) -> bool) -> Vec<JointState> {
    let mut v = Vec::new();
    let t0 = Instant::now();
    while t0.elapsed() < d {
        while let Ok(Some(s)) = sub.receive() {
            v.push(*s);
        }
        if until(&v) {
            break;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    v
}

type TestNode = iceoryx2::prelude::Node<iceoryx2::prelude::ipc::Service>;

/// Waits until the loop closer `node_name` of the run started with [`spawn_launch`] runs (50
/// states powered and not holding); returns its pid, the test's own node in the domain (made
/// once the system is up: a node before it would be "another system") and a state subscriber.
fn wait_running(
    w: &mut World,
    log: &std::path::Path,
    node_name: &str,
) -> (i32, TestNode, StateSub) {
    let t0 = Instant::now();
    let pid = loop {
        if let Some(pid) = w.wait_for_node(node_name, Duration::from_millis(100)) {
            break pid;
        }
        let child = w.children_mut().last_mut().unwrap();
        if child.try_wait().unwrap().is_some() {
            panic!("the run ended before it started:\n{}", launch_log(log));
        }
        assert!(t0.elapsed() < PATIENCE, "no node '{node_name}'");
    };
    let observer = w.domain.node("test-observer").unwrap();
    let sub = state_subscriber(&observer);
    let running = |s: &JointState| s.status_bits().has(StatusBits::ENABLED) && !s.is_holding();
    let seen = watch(&sub, PATIENCE, |v| {
        v.iter().filter(|s| running(s)).count() >= 50
    });
    assert!(
        seen.iter().filter(|s| running(s)).count() >= 50,
        "the loop never ran: {} states, the last {:?}\n{}",
        seen.len(),
        seen.last(),
        launch_log(log)
    );
    (pid, observer, sub)
}

/// Waits for the run started with [`spawn_launch`] to end; its exit code (None: killed) and
/// output. Then nothing of it is left: no process, no node in the domain.
fn launch_ends(w: &mut World, log: &std::path::Path) -> (Option<i32>, String) {
    let status = w.children_mut().last_mut().unwrap().wait().unwrap();
    let out = launch_log(log);
    no_marked_process_left(w.domain.name());
    let me = std::process::id() as i32;
    assert!(
        w.domain
            .nodes()
            .iter()
            .all(|n| !n.alive || n.pid == Some(me)),
        "nodes left in the domain: {:?}\n{out}",
        w.domain.nodes()
    );
    assert!(!out.contains("panicked"), "{out}");
    (status.code(), out)
}

/// SIGSTOP of the realtime loop closer `node_name` for 0.8 s mid-run, then SIGCONT: it latches
/// `loop-stalled` (quick stop, then disabled, never running again), and the run ends with
/// exit 4 (fault) naming it; nothing is left.
fn a_frozen_clock_master(w: &mut World, args: &[&str], node_name: &str) {
    let log = spawn_launch(w, args);
    let (pid, _observer, sub) = wait_running(w, &log, node_name);
    signal(pid, libc::SIGSTOP);
    std::thread::sleep(Duration::from_millis(800));
    signal(pid, libc::SIGCONT);
    // Its next state says why, and from then on it never runs again.
    let states = watch(&sub, PATIENCE, |v| {
        v.iter()
            .position(|s| s.fault() == Some(FaultCode::LoopStalled))
            .is_some_and(|i| v.len() - i > 200)
    });
    let first = states
        .iter()
        .position(|s| s.fault() == Some(FaultCode::LoopStalled))
        .unwrap_or_else(|| {
            panic!(
                "no loop-stalled after the freeze; the last state {:?}\n{}",
                states.last(),
                launch_log(&log)
            )
        });
    for s in &states[first..] {
        assert!(
            s.is_holding() && !s.status_bits().has(StatusBits::ENABLED),
            "{node_name} runs again after the freeze at state {}: {}",
            s.seq,
            s.status_bits().describe()
        );
        assert_eq!(s.fault(), Some(FaultCode::LoopStalled), "state {}", s.seq);
    }
    let (code, out) = launch_ends(w, &log);
    eprintln!(
        "{node_name}: loop-stalled at state {}, {} states after it, exit {code:?}",
        states[first].seq,
        states.len() - first
    );
    // A latched fault is exit 4 (fault), named in the summary's error line.
    assert_eq!(code, Some(4), "{out}");
    assert!(out.contains("latched fault 'loop-stalled'"), "{out}");
    assert!(out.contains("reason=loop-stalled"), "{out}");
    assert!(
        out.contains(&format!("{node_name}: the loop did not run for")),
        "{out}"
    );
}

/// SIGSTOP of the plant (a realtime simulator, the clock master) for 0.8 s mid-run: on
/// SIGCONT it latches `loop-stalled` rather than resuming on commands that are 0.8 s old, and
/// the run ends non-zero naming it. The plant's `hold_after` is 50 cycles here, so that the
/// test sees the freeze and not a command timeout of a loaded machine (with the default 3, a
/// controller late by 3 ms on this 2-core VM latched `command-timeout` in 2 of 2 runs).
#[test]
fn a_frozen_plant_latches_loop_stalled_and_the_run_fails_naming_it() {
    let mut w = World::new("stop-plant");
    let scenario = paper_scenario(&w, "paper.toml", "", "");
    let text = std::fs::read_to_string(&scenario).unwrap();
    let edited = text.replacen("[plant]\n", "[plant]\nhold_after = 50\n", 1);
    assert_ne!(edited, text, "the [plant] table was found");
    std::fs::write(&scenario, edited).unwrap();
    let scenario = scenario.display().to_string();
    a_frozen_clock_master(
        &mut w,
        &["sim", "--mode", "realtime", "--scenario", &scenario],
        "plant",
    );
}

/// SIGSTOP of the bridge (the emulated cabinet's clock master) for 0.8 s mid-run: on SIGCONT
/// it latches `loop-stalled`, quick-stops and disables, and the run ends non-zero naming it.
#[test]
fn a_frozen_bridge_latches_loop_stalled_and_the_run_fails_naming_it() {
    let mut w = World::new("stop-bridge");
    let cabinet = workspace_root().join("launch/cabinets/emulated.toml");
    let cabinet = cabinet.display().to_string();
    a_frozen_clock_master(&mut w, &["hardware", "--cabinet", &cabinet], "bridge");
}

/// Sends `cmd` on the operator channel as a process without the launch's key would: unsigned,
/// repeated 20 times 5 ms apart as the supervisor repeats its own.
fn send_unsigned(node: &TestNode, cmd: OperatorCommand) {
    let publisher = services::operator(node)
        .unwrap()
        .publisher_builder()
        .create()
        .unwrap();
    for i in 0..20 {
        publisher.send_copy(OperatorRequest::new(i, cmd)).unwrap();
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// The e-stop through the bridge (`arm launch hardware`, the emulated cabinet), engaged as any
/// process may (e-stop engage is obeyed from anyone, unsigned): the bridge quick-stops, latches
/// `e-stop` and disables; forged (unsigned) enable, reset and e-stop release are refused and
/// counted (`foreign_op`) while the e-stop stays latched; the drives end disabled with zero
/// torque (the recording) and brakes engaged (the bridge's log); the run ends non-zero with the
/// e-stop named, about 2 s after it (the planner's fault linger), and nothing is left.
#[test]
fn the_e_stop_through_the_bridge_latches_and_forged_requests_cannot_release_it() {
    let mut w = World::new("estop");
    let cabinet = workspace_root().join("launch/cabinets/emulated.toml");
    let cabinet = cabinet.display().to_string();
    let log = spawn_launch(&mut w, &["hardware", "--cabinet", &cabinet]);
    let (_, node, sub) = wait_running(&mut w, &log, "bridge");
    send_unsigned(&node, OperatorCommand::EStopEngage);
    let estopped = |s: &JointState| {
        let b = s.status_bits();
        b.has(StatusBits::ESTOP) && b.has(StatusBits::FAULT) && s.fault() == Some(FaultCode::EStop)
    };
    let states = watch(&sub, PATIENCE, |v| {
        v.iter().position(estopped).is_some_and(|i| {
            v[i..]
                .iter()
                .any(|s| !s.status_bits().has(StatusBits::ENABLED))
        })
    });
    let at = states.iter().position(estopped).unwrap_or_else(|| {
        panic!(
            "the e-stop was not obeyed; the last state {:?}\n{}",
            states.last(),
            launch_log(&log)
        )
    });
    assert!(
        states[at].status_bits().has(StatusBits::QUICK_STOPPED),
        "{}",
        states[at].status_bits().describe()
    );
    // Forged requests from a process without the launch's key: refused, nothing changes.
    for cmd in [
        OperatorCommand::EStopRelease,
        OperatorCommand::Reset,
        OperatorCommand::Enable,
    ] {
        send_unsigned(&node, cmd);
    }
    let after = watch(&sub, Duration::from_millis(500), |_| false);
    assert!(!after.is_empty(), "no state after the forged requests");
    for s in after.iter().chain(&states[at..]) {
        assert!(
            estopped(s),
            "state {}: {}",
            s.seq,
            s.status_bits().describe()
        );
    }
    for s in &after {
        assert!(
            !s.status_bits().has(StatusBits::ENABLED) && s.is_holding(),
            "enabled again at state {}: {}",
            s.seq,
            s.status_bits().describe()
        );
    }
    let (code, out) = launch_ends(&mut w, &log);
    assert_eq!(code, Some(4), "{out}");
    assert!(out.contains("the bridge latched fault 'e-stop'"), "{out}");
    assert!(out.contains("bridge fault latched"), "{out}");
    assert!(out.contains("reason=e-stop"), "{out}");
    assert!(out.contains("foreign operator request refused"), "{out}");
    // The bridge's own log: quick stop, then disabled, and at the end brakes engaged.
    let run = w.run_dirs().pop().expect("a run directory");
    let bridge = std::fs::read_to_string(run.join("logs/bridge.log")).unwrap();
    let latched = bridge
        .find("reason=e-stop")
        .expect("the latch in the bridge's log");
    let disabled = bridge[latched..]
        .find("from=\"quick-stopping\" to=\"disabled\"")
        .or_else(|| bridge[..latched].rfind("from=\"quick-stopping\" to=\"disabled\""));
    assert!(
        disabled.is_some(),
        "never disabled after the e-stop:\n{bridge}"
    );
    assert!(
        bridge.contains("bridge stopped (disabled, brakes engaged)"),
        "{bridge}"
    );
    assert!(
        !bridge[latched..].contains("to=\"enabling\""),
        "enabled again after the e-stop:\n{bridge}"
    );
    // The recording: once the e-stop is in, never enabled again, and at the end zero torque.
    let rec = arm_analysis::mcap_read::read_run(&run.join("recording.mcap")).unwrap();
    let first = rec
        .states
        .iter()
        .position(|s| estopped(&s.msg))
        .expect("the e-stop in the recording");
    let tail = &rec.states[first..];
    assert!(tail.iter().all(|s| estopped(&s.msg)));
    // The run ends FAULT_LINGER_S after the e-stop, with the reaction and a diagnostics report
    // recorded, not at the paper trajectory's end, 11.5 s after its start.
    let linger = arm_planner::monitor::FAULT_LINGER_S;
    let lingered_s = (tail.last().unwrap().msg.stamp_ns - tail[0].msg.stamp_ns) as f64 * 1e-9;
    assert!(
        (linger - 1.0..=linger + 1.0).contains(&lingered_s),
        "the run went on {lingered_s:.3} s after the e-stop"
    );
    let last = &tail.last().unwrap().msg;
    assert!(!last.status_bits().has(StatusBits::ENABLED));
    assert!(
        last.tau_measured[..last.n()].iter().all(|t| *t == 0.0),
        "torque at the end: {:?}",
        &last.tau_measured[..last.n()]
    );
    // The forged requests were counted by the bridge (its diagnostics, recorded).
    let foreign_op = rec
        .diagnostics
        .iter()
        .filter(|d| d.msg.name() == "bridge")
        .flat_map(|d| {
            d.msg
                .counters()
                .filter(|c| c.name() == "foreign_op")
                .map(|c| c.value)
        })
        .max()
        .unwrap_or(0);
    eprintln!(
        "e-stop at state {}; {} states recorded after it; foreign_op {foreign_op}",
        rec.states[first].msg.seq,
        tail.len()
    );
    assert!(
        (3..=60).contains(&foreign_op),
        "foreign_op {foreign_op}: 3 kinds of forged request, 20 each"
    );
}
