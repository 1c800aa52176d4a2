//! The `arm-plant` process in lockstep, driven from the test over real iceoryx2: state 0 is
//! waiting for its answer, each answer yields the next state with seq + 1 and the stamp of
//! seq · period, silence ends in a latched hold that keeps being published, and SIGTERM ends the
//! process with exit code 0 after a last state.

use arm_interfaces::{services, ControlLaw, Domain, FaultCode, JointCommand, JointState};
use arm_model::{dynamics, JointVector, Robot};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// Kills the child on drop (a failing test must not leave a plant running).
struct Plant(Child);

impl Drop for Plant {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// A generous guard against hanging forever; it is not a performance assertion.
const GUARD: Duration = Duration::from_secs(20);

#[test]
fn lockstep_process_answers_states_then_holds_when_commands_stop_and_exits_on_sigterm() {
    // A short tag: iceoryx2 event sockets fail for domain names past ~24 characters.
    let domain = Domain::unique("pp");
    let dir = tempfile::tempdir().unwrap();
    let scenario = dir.path().join("scenario.toml");
    std::fs::write(
        &scenario,
        r#"
name = "plant process test"
robot = "paper6"
rate_hz = 1000
mode = "lockstep"
task = "ignored.toml"

[plant]
peer_timeout_s = 0.3

[controller]
anything = "is ignored by the plant"
"#,
    )
    .unwrap();
    let q0 = [0.0, 0.5, -1.0, 0.0, 0.5, 0.0];
    let q0_arg = q0.map(|v| v.to_string()).join(",");
    let mut plant = Plant(
        Command::new(env!("CARGO_BIN_EXE_arm-plant"))
            .args(["--auto-enable", "--domain", domain.name(), "--scenario"])
            .arg(&scenario)
            .args(["--q0", &q0_arg])
            .env("RUST_LOG", "warn")
            .stdout(Stdio::null())
            .spawn()
            .unwrap(),
    );

    let node = domain.node("test-controller").unwrap();
    let start = Instant::now();
    while !services::exists(&node, services::JOINT_STATE) {
        assert!(
            start.elapsed() < GUARD,
            "the plant never created its service"
        );
        std::thread::sleep(Duration::from_millis(2));
    }
    let state_sub = services::joint_state(&node)
        .unwrap()
        .subscriber_builder()
        .buffer_size(64)
        .create()
        .unwrap();
    let state_listener = services::event(&node, services::JOINT_STATE)
        .unwrap()
        .listener_builder()
        .create()
        .unwrap();
    let cmd_pub = services::joint_command(&node)
        .unwrap()
        .publisher_builder()
        .create()
        .unwrap();
    let cmd_notifier = services::event(&node, services::JOINT_COMMAND)
        .unwrap()
        .notifier_builder()
        .create()
        .unwrap();

    let next_state = |deadline: Instant| -> JointState {
        loop {
            if let Some(s) = state_sub.receive().unwrap() {
                return *s.payload();
            }
            assert!(Instant::now() < deadline, "no state from the plant");
            let _ = state_listener.timed_wait(|_| {}, Duration::from_millis(20));
        }
    };

    // Answer N states with gravity-compensating commands.
    let robot = Robot::builtin("paper6").unwrap();
    const N: u64 = 200;
    let mut last = None::<JointState>;
    for k in 0..N {
        let s = next_state(Instant::now() + GUARD);
        assert_eq!(s.seq, k, "states arrive in order, one per answer");
        assert_eq!(s.stamp_ns, k * 1_000_000, "stamp = seq · 1 ms");
        assert_eq!(s.n_joints, 6);
        if k == 0 {
            assert!(s.is_holding());
            assert_eq!(s.fault(), Some(FaultCode::NotEnabled));
            assert_eq!(s.q[..6], q0, "--q0 is the initial position");
        } else {
            assert!(!s.is_holding(), "state {k} holds: {:?}", s.fault());
            assert_eq!(s.last_command_seq, k - 1);
        }
        let q = JointVector::from_row_slice(&s.q);
        let g = dynamics::gravity(&robot, &q);
        let mut cmd = JointCommand::zeroed(6, ControlLaw::PdGravity);
        cmd.seq = k;
        cmd.state_seq = s.seq;
        cmd.state_stamp_ns = s.stamp_ns;
        cmd.state_publish_mono_ns = s.publish_mono_ns;
        cmd.publish_mono_ns = arm_interfaces::clock::monotonic_ns();
        cmd.tau[..6].copy_from_slice(&g.as_slice()[..6]);
        cmd_pub.send_copy(cmd).unwrap();
        cmd_notifier.notify().unwrap();
        last = Some(s);
    }
    // Gravity compensated: the arm barely moved in 0.2 s.
    let moved = (0..6)
        .map(|j| (last.unwrap().q[j] - q0[j]).abs())
        .fold(0.0, f64::max);
    assert!(moved < 0.02, "moved {moved} rad");

    // Stop answering: the plant integrates the last answer, then holds after the peer timeout.
    let s = next_state(Instant::now() + GUARD);
    assert_eq!(s.seq, N);
    let deadline = Instant::now() + GUARD;
    let held = loop {
        let s = next_state(deadline);
        if s.is_holding() {
            break s;
        }
    };
    assert_eq!(held.fault(), Some(FaultCode::PeerLost));
    assert!(held.seq > N, "the hold is published as a new tick");
    // It keeps publishing while held.
    let later = next_state(Instant::now() + GUARD);
    assert!(later.seq > held.seq && later.is_holding());

    // SIGTERM: a last state, then exit 0.
    // SAFETY: plain kill(2) on our own child's pid.
    unsafe { libc::kill(plant.0.id() as i32, libc::SIGTERM) };
    let deadline = Instant::now() + GUARD;
    let status = loop {
        if let Some(st) = plant.0.try_wait().unwrap() {
            break st;
        }
        assert!(Instant::now() < deadline, "the plant ignored SIGTERM");
        std::thread::sleep(Duration::from_millis(5));
    };
    assert_eq!(status.code(), Some(0));
    let mut final_state = None;
    while let Some(s) = state_sub.receive().unwrap() {
        final_state = Some(*s.payload());
    }
    let final_state = final_state.expect("a last state after SIGTERM");
    assert_eq!(
        final_state.fault(),
        Some(FaultCode::PeerLost),
        "the first hold reason stays"
    );
    assert!(final_state.is_holding());
    drop(plant);
    drop((state_sub, state_listener, cmd_pub, cmd_notifier, node));
    domain.remove_leftovers();
}
