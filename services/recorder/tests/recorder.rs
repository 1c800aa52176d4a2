//! The `arm-recorder` process, started as a real binary on its own domain: the test publishes
//! on the real iceoryx2 channels and reads the MCAP file back with `arm_recording::read_run`.

use arm_interfaces::clock::monotonic_ns;
use arm_interfaces::{
    services, ControlLaw, Diagnostics, Domain, JointCommand, JointState, ProcessRole, Trajectory,
};
use arm_recording::read_run;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// Generous bound for waits that normally take milliseconds; never asserted as a time limit.
const PATIENCE: Duration = Duration::from_secs(30);

fn spawn(domain: &Domain, out: &Path, flush_ms: u64) -> Child {
    Command::new(env!("CARGO_BIN_EXE_arm-recorder"))
        .args([
            "--domain",
            domain.name(),
            "--flush-ms",
            &flush_ms.to_string(),
        ])
        .arg("--out")
        .arg(out)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn arm-recorder")
}

/// Polls `cond` until it holds; panics with `what` if it never does.
fn wait_for(what: &str, mut cond: impl FnMut() -> bool) {
    let start = Instant::now();
    while !cond() {
        assert!(start.elapsed() < PATIENCE, "gave up waiting for {what}");
        std::thread::sleep(Duration::from_millis(2));
    }
}

fn state(seq: u64) -> JointState {
    let mut s = JointState::zeroed(6);
    s.seq = seq;
    s.stamp_ns = seq * 1_000_000;
    s.publish_mono_ns = monotonic_ns();
    s.q[0] = seq as f64 * 1e-4;
    s
}

fn command(seq: u64) -> JointCommand {
    let mut c = JointCommand::zeroed(6, ControlLaw::Rbf);
    c.seq = seq;
    c.state_seq = seq;
    c.publish_mono_ns = monotonic_ns();
    c.tau[2] = seq as f64;
    c
}

struct Publishers {
    _node: iceoryx2::prelude::Node<iceoryx2::prelude::ipc::Service>,
    state: iceoryx2::port::publisher::Publisher<iceoryx2::prelude::ipc::Service, JointState, ()>,
    command:
        iceoryx2::port::publisher::Publisher<iceoryx2::prelude::ipc::Service, JointCommand, ()>,
    trajectory:
        iceoryx2::port::publisher::Publisher<iceoryx2::prelude::ipc::Service, Trajectory, ()>,
    diagnostics:
        iceoryx2::port::publisher::Publisher<iceoryx2::prelude::ipc::Service, Diagnostics, ()>,
}

fn publishers(domain: &Domain) -> Publishers {
    let node = domain.node("test").unwrap();
    let state = services::joint_state(&node)
        .unwrap()
        .publisher_builder()
        .create()
        .unwrap();
    let command = services::joint_command(&node)
        .unwrap()
        .publisher_builder()
        .create()
        .unwrap();
    let trajectory = services::trajectory(&node)
        .unwrap()
        .publisher_builder()
        .create()
        .unwrap();
    let diagnostics = services::diagnostics(&node)
        .unwrap()
        .publisher_builder()
        .create()
        .unwrap();
    Publishers {
        _node: node,
        state,
        command,
        trajectory,
        diagnostics,
    }
}

fn sigterm(child: &Child) {
    // SAFETY: plain syscall on our own child's pid.
    unsafe { libc::kill(child.id() as i32, libc::SIGTERM) };
}

fn run_file(tag: &str) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join(format!("{tag}.mcap"));
    (dir, path)
}

#[test]
fn every_message_published_during_a_run_is_in_the_finished_recording() {
    let domain = Domain::unique("rec-all");
    let (_dir, out) = run_file("all");
    let mut sut = spawn(&domain, &out, 20);
    // The file appears only once every subscriber exists (the supervisor's readiness signal).
    wait_for("the recording file", || out.exists());
    let p = publishers(&domain);
    let mut traj = Trajectory::empty(6);
    traj.id = 1;
    traj.n_segments = 1;
    traj.durations[0] = 2.0;
    p.trajectory.send_copy(traj).unwrap();
    let mut d = Diagnostics::new(ProcessRole::Plant, "plant");
    d.seq = 1;
    p.diagnostics.send_copy(d).unwrap();
    const N: u64 = 3000;
    for k in 0..N {
        p.state.send_copy(state(k)).unwrap();
        p.command.send_copy(command(k)).unwrap();
    }
    // Stop only once the recorder has received everything: poll its diagnostics-free proxy,
    // the flushed file, until the last state is in it.
    wait_for("the last state in the file", || {
        read_run(&out)
            .map(|r| r.states.len() as u64 == N && r.commands.len() as u64 == N)
            .unwrap_or(false)
    });
    sigterm(&sut);
    let status = sut.wait().unwrap();
    assert!(status.success(), "recorder exit: {status:?}");

    let run = read_run(&out).unwrap();
    assert!(run.complete, "finished with footer: {:?}", run.stopped_by);
    assert_eq!(run.states.len() as u64, N);
    assert_eq!(run.commands.len() as u64, N);
    assert_eq!(run.trajectories.len(), 1);
    assert_eq!(run.trajectories[0].msg, traj);
    assert!(run.diagnostics.iter().any(|m| m.msg.name() == "plant"));
    for (k, s) in run.states.iter().enumerate() {
        assert_eq!(s.msg.seq, k as u64);
        assert_eq!(s.msg.q[0], k as f64 * 1e-4);
        assert_eq!(
            s.log_time_ns, s.msg.publish_mono_ns,
            "log time = publish stamp"
        );
    }
    for (k, c) in run.commands.iter().enumerate() {
        assert_eq!(c.msg.tau[2], k as f64);
    }
    drop(p);
    domain.remove_leftovers();
}

#[test]
fn a_recorder_killed_with_sigkill_leaves_a_file_readable_up_to_its_last_chunk() {
    let domain = Domain::unique("rec-kill");
    let (_dir, out) = run_file("kill");
    let mut sut = spawn(&domain, &out, 10);
    wait_for("the recording file", || out.exists());
    let p = publishers(&domain);
    const N: u64 = 2000;
    for k in 0..N {
        p.state.send_copy(state(k)).unwrap();
    }
    // Wait until a flushed chunk holds every state, then publish more that may sit unflushed.
    wait_for("a flushed chunk with every state", || {
        read_run(&out)
            .map(|r| r.states.len() as u64 == N)
            .unwrap_or(false)
    });
    for k in N..N + 500 {
        p.state.send_copy(state(k)).unwrap();
    }
    sut.kill().unwrap(); // SIGKILL
    sut.wait().unwrap();

    let run = read_run(&out).unwrap();
    assert!(
        !run.complete,
        "a killed recorder cannot have written the footer"
    );
    assert!(run.states.len() as u64 >= N);
    for (k, s) in run.states.iter().enumerate() {
        assert_eq!(
            s.msg.seq, k as u64,
            "a gap-free prefix of what was published"
        );
    }
    drop(p);
    domain.remove_leftovers();
}

fn stderr_of(mut child: Child) -> (Option<i32>, String) {
    use std::io::Read;
    let mut text = String::new();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut text)
        .unwrap();
    let status = child.wait().unwrap();
    (status.code(), text)
}

#[test]
fn an_unwritable_output_path_stops_the_recorder_with_an_error_naming_it() {
    let domain = Domain::unique("rec-bad");
    let out = Path::new("/nonexistent-rbf-arm-dir/run.mcap");
    let (code, text) = stderr_of(spawn(&domain, out, 50));
    assert_eq!(code, Some(arm_runtime::exit::FAILED as i32), "{text}");
    assert!(text.contains("/nonexistent-rbf-arm-dir/run.mcap"), "{text}");
    domain.remove_leftovers();
}

#[test]
fn a_full_disk_stops_the_recorder_with_a_clear_error() {
    // /dev/full opens like a file and fails every write with ENOSPC.
    if !Path::new("/dev/full").exists() {
        return;
    }
    let domain = Domain::unique("rec-full");
    let (code, text) = stderr_of(spawn(&domain, Path::new("/dev/full"), 50));
    assert_eq!(code, Some(arm_runtime::exit::FAILED as i32), "{text}");
    assert!(text.contains("No space left on device"), "{text}");
    domain.remove_leftovers();
}

#[test]
fn a_flush_interval_over_100_ms_is_refused() {
    let domain = Domain::unique("rec-flush");
    let (_dir, out) = run_file("flush");
    let (code, text) = stderr_of(spawn(&domain, &out, 500));
    assert_eq!(code, Some(arm_runtime::exit::BAD_INPUT as i32), "{text}");
    assert!(text.contains("--flush-ms 500"), "{text}");
    domain.remove_leftovers();
}

#[test]
fn an_existing_recording_is_never_overwritten() {
    let domain = Domain::unique("rec-exists");
    let (_dir, out) = run_file("exists");
    std::fs::write(&out, b"an earlier run").unwrap();
    let (code, text) = stderr_of(spawn(&domain, &out, 50));
    assert_eq!(code, Some(arm_runtime::exit::FAILED as i32), "{text}");
    assert!(text.contains("exists"), "{text}");
    assert_eq!(std::fs::read(&out).unwrap(), b"an earlier run");
    domain.remove_leftovers();
}

#[test]
fn a_sync_interval_of_zero_is_refused() {
    let domain = Domain::unique("rec-sync");
    let (_dir, out) = run_file("sync");
    let child = Command::new(env!("CARGO_BIN_EXE_arm-recorder"))
        .args(["--domain", domain.name(), "--sync-ms", "0", "--out"])
        .arg(&out)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn arm-recorder");
    let (code, text) = stderr_of(child);
    assert_eq!(code, Some(arm_runtime::exit::BAD_INPUT as i32), "{text}");
    assert!(text.contains("--sync-ms 0"), "{text}");
    assert!(!out.exists(), "no file for a refused command line");
    domain.remove_leftovers();
}
