//! More of the `arm-plant` process over real iceoryx2: two lockstep runs of one scenario give
//! bit-identical states across processes, and a realtime plant ticks on the monotonic clock,
//! starts disabled, enables on the operator's request, reports Diagnostics and holds when the
//! answers stop; a lockstep plant waits for a planner that falls behind.

use arm_interfaces::{
    services, ControlLaw, Diagnostics, Domain, FaultCode, JointCommand, JointState, LaunchKey,
    OperatorCommand, OperatorRequest, ProcessRole, StatusBits,
};
use arm_model::{dynamics, JointVector, Robot};
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::ipc;
use std::path::Path;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// A generous guard against hanging forever; it is not a performance assertion.
const GUARD: Duration = Duration::from_secs(20);

/// One spawned plant and the test's controller-side ports.
struct Rig {
    child: Option<Child>,
    domain: Domain,
    state_sub: Subscriber<ipc::Service, JointState, ()>,
    state_listener: Listener<ipc::Service>,
    cmd_pub: Publisher<ipc::Service, JointCommand, ()>,
    cmd_notifier: Notifier<ipc::Service>,
    op_pub: Publisher<ipc::Service, OperatorRequest, ()>,
    diag_sub: Subscriber<ipc::Service, Diagnostics, ()>,
    /// The launch key handed to the plant, which the test's commands are signed with.
    key: Option<LaunchKey>,
    _node: iceoryx2::node::Node<ipc::Service>,
}

impl Rig {
    fn spawn(args: &[&str], scenario: Option<&Path>) -> Rig {
        Rig::spawn_keyed(args, scenario, None)
    }

    /// Spawns the plant as the supervisor does when `key` is given: the key on stdin.
    fn spawn_keyed(args: &[&str], scenario: Option<&Path>, key: Option<LaunchKey>) -> Rig {
        Rig::spawn_with(args, scenario, key, "warn", Stdio::inherit())
    }

    /// Spawns the plant with `RUST_LOG=rust_log` and its stderr on `stderr`.
    fn spawn_with(
        args: &[&str],
        scenario: Option<&Path>,
        key: Option<LaunchKey>,
        rust_log: &str,
        stderr: Stdio,
    ) -> Rig {
        // A short tag: iceoryx2 event sockets fail for domain names past ~24 characters.
        let domain = Domain::unique("pr");
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_arm-plant"));
        cmd.args(["--domain", domain.name()]).args(args);
        // Lockstep runs enable at once (time stands still until then); the realtime test
        // enables by request, as the supervisor does.
        if !args.contains(&"realtime") {
            cmd.arg("--auto-enable");
        }
        if let Some(s) = scenario {
            cmd.arg("--scenario").arg(s);
        }
        if key.is_some() {
            cmd.env(
                arm_interfaces::auth::KEY_ENV,
                arm_interfaces::auth::KEY_FROM_STDIN,
            )
            .stdin(Stdio::piped());
        }
        let mut child = cmd
            .env("RUST_LOG", rust_log)
            .stdout(Stdio::null())
            .stderr(stderr)
            .spawn()
            .unwrap();
        if let (Some(k), Some(mut stdin)) = (&key, child.stdin.take()) {
            use std::io::Write;
            writeln!(stdin, "{}", k.to_hex()).unwrap();
        }
        let node = domain.node("test-controller").unwrap();
        let start = Instant::now();
        while !services::exists(&node, services::JOINT_STATE) {
            assert!(
                start.elapsed() < GUARD,
                "the plant never created its service"
            );
            std::thread::sleep(Duration::from_millis(2));
        }
        Rig {
            state_sub: services::joint_state(&node)
                .unwrap()
                .subscriber_builder()
                .buffer_size(1)
                .create()
                .unwrap(),
            state_listener: services::event(&node, services::JOINT_STATE)
                .unwrap()
                .listener_builder()
                .create()
                .unwrap(),
            cmd_pub: services::joint_command(&node)
                .unwrap()
                .publisher_builder()
                .create()
                .unwrap(),
            cmd_notifier: services::event(&node, services::JOINT_COMMAND)
                .unwrap()
                .notifier_builder()
                .create()
                .unwrap(),
            op_pub: services::operator(&node)
                .unwrap()
                .publisher_builder()
                .create()
                .unwrap(),
            diag_sub: services::diagnostics(&node)
                .unwrap()
                .subscriber_builder()
                .buffer_size(16)
                .create()
                .unwrap(),
            _node: node,
            child: Some(child),
            domain,
            key,
        }
    }

    fn next_state(&self) -> JointState {
        let deadline = Instant::now() + GUARD;
        loop {
            if let Some(s) = self.state_sub.receive().unwrap() {
                return *s.payload();
            }
            assert!(Instant::now() < deadline, "no state from the plant");
            let _ = self
                .state_listener
                .timed_wait(|_| {}, Duration::from_millis(20));
        }
    }

    fn answer(&self, s: &JointState, seq: u64, tau: &JointVector) {
        let mut cmd = JointCommand::zeroed(6, ControlLaw::PdGravity);
        cmd.seq = seq;
        cmd.state_seq = s.seq;
        cmd.state_stamp_ns = s.stamp_ns;
        cmd.state_publish_mono_ns = s.publish_mono_ns;
        cmd.publish_mono_ns = arm_interfaces::clock::monotonic_ns();
        cmd.tau[..6].copy_from_slice(&tau.as_slice()[..6]);
        if let Some(k) = &self.key {
            k.sign_command(&mut cmd);
        }
        self.cmd_pub.send_copy(cmd).unwrap();
        self.cmd_notifier.notify().unwrap();
    }

    fn terminate(&mut self) -> ExitStatus {
        let mut child = self.child.take().unwrap();
        // SAFETY: kill(2) on our own child.
        unsafe { libc::kill(child.id() as i32, libc::SIGTERM) };
        let deadline = Instant::now() + GUARD;
        loop {
            if let Some(st) = child.try_wait().unwrap() {
                return st;
            }
            if Instant::now() > deadline {
                let _ = child.kill();
                panic!("the plant ignored SIGTERM");
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    }
}

impl Drop for Rig {
    fn drop(&mut self) {
        if let Some(mut c) = self.child.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
        self.domain.remove_leftovers();
    }
}

const Q0: [f64; 6] = [0.0, 0.5, -1.0, 0.0, 0.5, 0.0];
const Q0_ARG: &str = "0,0.5,-1,0,0.5,0";
/// The plant on paper6 in real time at 1 kHz from [`Q0_ARG`].
const REALTIME_1KHZ: &[&str] = &[
    "--robot",
    "paper6",
    "--mode",
    "realtime",
    "--rate-hz",
    "1000",
    "--q0",
    Q0_ARG,
];

/// Gravity compensation at the state's position: the answer that holds the arm.
fn gravity(robot: &Robot, s: &JointState) -> JointVector {
    dynamics::gravity(robot, &JointVector::from_row_slice(&s.q))
}

/// PD + gravity on a nominal model 0.8× the true one: deterministic given the state.
fn control(nominal: &Robot, s: &JointState) -> JointVector {
    let q = JointVector::from_row_slice(&s.q);
    let qd = JointVector::from_row_slice(&s.qd);
    let mut target = JointVector::zeros();
    target.as_mut_slice()[..6].copy_from_slice(&Q0);
    target[0] += 0.3;
    let tau = (target - q) * 150.0 - qd * 20.0 + dynamics::gravity(nominal, &q);
    let lim = [97.6, 186.4, 89.4, 24.2, 20.1, 21.3];
    let mut out = JointVector::zeros();
    for j in 0..6 {
        out[j] = tau[j].clamp(-lim[j], lim[j]);
    }
    out
}

fn lockstep_run(scenario: &Path, steps: u64, extra: &[&str]) -> Vec<JointState> {
    let mut args = vec!["--q0", Q0_ARG];
    args.extend_from_slice(extra);
    let mut rig = Rig::spawn(&args, Some(scenario));
    let nominal = Robot::builtin("paper6").unwrap().scaled(0.8, 0.8);
    let mut states = Vec::new();
    for k in 0..steps {
        let s = rig.next_state();
        assert_eq!(s.seq, k);
        rig.answer(&s, k, &control(&nominal, &s));
        states.push(s);
    }
    states.push(rig.next_state());
    assert_eq!(rig.terminate().code(), Some(0));
    states
}

#[test]
fn lockstep_process_runs_blocking_adaptive_and_busy_polling_give_bit_identical_states() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = dir.path().join("scenario.toml");
    std::fs::write(
        &scenario,
        r#"
robot = "paper6"
mode = "lockstep"
rate_hz = 1000

[plant]
mass_scale = 1.1
payload = { mass_kg = 1.0, com_m = [0.0, 0.0, 0.05] }
disturbance = [
  { kind = "sinusoid", amplitude_nm = 5.0, frequency_hz = 0.5, phase_rad = 1.0 },
  { kind = "sinusoid", amplitude_nm = 5.0, frequency_hz = 0.5, phase_rad = 2.0 },
  { kind = "noise", std_dev_nm = 1.0, bandwidth_hz = 20.0, seed = 3 },
  { kind = "step", at_s = 0.1, magnitude_nm = 0.5 },
  { kind = "none" },
  { kind = "sinusoid", amplitude_nm = 0.5, frequency_hz = 0.5, phase_rad = 6.0 },
]
sensors = { encoder_resolution_rad = 1e-6, position_noise_rad = 1e-5, velocity_noise_rad_s = 1e-4, seed = 9 }
"#,
    )
    .unwrap();
    let a = lockstep_run(&scenario, 300, &["--wait", "event"]);
    let b = lockstep_run(&scenario, 300, &["--wait", "spin"]);
    let c = lockstep_run(&scenario, 300, &[]);
    assert_eq!(a.len(), b.len());
    assert_eq!(a.len(), c.len());
    for s in a.iter().chain(&b).chain(&c).filter(|s| s.seq > 0) {
        assert!(
            s.loop_latency_ns > 0,
            "state {} reports no loop round trip",
            s.seq
        );
    }
    for (x, y) in a.iter().zip(&b).chain(a.iter().zip(&c)) {
        // Everything but the wall-clock stamps, compared bit for bit.
        let mut x = *x;
        let mut y = *y;
        for s in [&mut x, &mut y] {
            s.publish_mono_ns = 0;
            s.loop_latency_ns = 0;
            s.spin_until_mono_ns = 0;
        }
        let bits = |s: &JointState| {
            s.q.iter()
                .chain(&s.qd)
                .chain(&s.tau_measured)
                .chain(&s.tau_env)
                .map(|v| v.to_bits())
                .collect::<Vec<_>>()
        };
        assert_eq!(bits(&x), bits(&y), "state {}", x.seq);
        assert_eq!(x, y);
    }
    let last = a.last().unwrap();
    assert!(!last.is_holding());
    assert!(last.q[0] - Q0[0] > 0.05, "the loop ran: q1 = {}", last.q[0]);
}

#[test]
fn realtime_process_ticks_enables_on_request_reports_diagnostics_and_holds_when_answers_stop() {
    let mut rig = Rig::spawn(REALTIME_1KHZ, None);
    let robot = Robot::builtin("paper6").unwrap();
    let first = rig.next_state();
    assert!(!first.status_bits().has(StatusBits::LOCKSTEP));
    // Answer the newest state until the plant's first diagnostics report (once a second).
    let mut seq = 0;
    let mut saw_enabled = false;
    let mut previous = first;
    let deadline = Instant::now() + GUARD;
    let report = loop {
        let s = rig.next_state();
        assert!(s.seq > previous.seq, "seq only grows");
        assert_eq!(s.stamp_ns, s.seq * 1_000_000, "stamp = seq · period");
        if seq < 20 {
            assert!(s.is_holding(), "disabled until the enable request");
        }
        if seq == 20 {
            rig.op_pub
                .send_copy(OperatorRequest::new(1, OperatorCommand::Enable))
                .unwrap();
        }
        saw_enabled |= s.status_bits().has(StatusBits::ENABLED);
        rig.answer(&s, seq, &gravity(&robot, &s));
        seq += 1;
        previous = s;
        if let Some(d) = rig.diag_sub.receive().unwrap() {
            break *d.payload();
        }
        assert!(Instant::now() < deadline, "no diagnostics report");
    };
    assert!(saw_enabled, "the request enables the plant");
    assert_eq!(report.role, ProcessRole::Plant as u32);
    assert_eq!(report.name(), "plant");
    assert!(report.cycles > 0 && report.period_mean_s > 0.0);
    assert!(
        report.latency_p50_s > 0.0,
        "loop latency from the echoed stamps"
    );
    let names: Vec<&str> = report.counters().map(|c| c.name()).collect();
    for name in ["rejected", "gaps", "stale", "cmd_age_max_us"] {
        assert!(names.contains(&name), "counter {name} in {names:?}");
    }
    // Stop answering: the watchdog holds the arm (not latched: commands would resume control),
    // then latches once REALTIME_TIMEOUT_S passed without a command.
    let held = loop {
        let s = rig.next_state();
        if s.is_holding() {
            break s;
        }
    };
    assert!(matches!(held.fault(), Some(FaultCode::CommandTimeout)));
    let latched = loop {
        let s = rig.next_state();
        if s.status_bits().has(StatusBits::FAULT) {
            break s;
        }
    };
    assert!(matches!(latched.fault(), Some(FaultCode::CommandTimeout)));
    let timeout = (arm_plant::sim::REALTIME_TIMEOUT_S * 1000.0) as u64;
    // The state answered, the tick that applies its command, then `timeout` missed cycles.
    assert!(
        (timeout..=timeout + 3).contains(&(latched.seq - previous.seq)),
        "latched {} cycles after the last answered state (timeout {timeout})",
        latched.seq - previous.seq
    );
    assert_eq!(rig.terminate().code(), Some(0));
}

#[test]
fn with_a_launch_key_forged_enables_and_a_valid_looking_foreign_stream_are_never_applied() {
    let key = LaunchKey::generate().unwrap();
    let mut rig = Rig::spawn_keyed(REALTIME_1KHZ, None, Some(key));
    let robot = Robot::builtin("paper6").unwrap();
    let gravity = |s: &JointState| gravity(&robot, s);
    let forged_request = |seq: u64, c: OperatorCommand| OperatorRequest::new(seq, c);
    let mut seq = 0;
    // Forged enable and reset requests (unsigned) while the controller answers: never enabled.
    for i in 0..100 {
        let s = rig.next_state();
        assert!(
            !s.status_bits().has(StatusBits::ENABLED),
            "a forged request enabled the plant"
        );
        let c = if i % 2 == 0 {
            OperatorCommand::Enable
        } else {
            OperatorCommand::Reset
        };
        rig.op_pub.send_copy(forged_request(i, c)).unwrap();
        rig.answer(&s, seq, &gravity(&s));
        seq += 1;
    }
    // The supervisor's signed enable works.
    let mut enable = OperatorRequest::new(1000, OperatorCommand::Enable);
    key.sign_operator(&mut enable);
    rig.op_pub.send_copy(enable).unwrap();
    let deadline = Instant::now() + GUARD;
    let mut running = loop {
        let s = rig.next_state();
        rig.answer(&s, seq, &gravity(&s));
        seq += 1;
        if s.status_bits().has(StatusBits::ENABLED) && !s.is_holding() {
            break s;
        }
        assert!(
            Instant::now() < deadline,
            "the signed enable was not obeyed"
        );
    };
    for _ in 0..50 {
        running = rig.next_state();
        rig.answer(&running, seq, &gravity(&running));
        seq += 1;
    }
    assert!(
        running.fault().is_none_or(|f| f == FaultCode::None),
        "{running:?}"
    );
    // A foreign stream: right stamps, seq ahead of the controller's, finite torque 30 N·m
    // past gravity on joint 2 (away from zero, so the latch's quick stop never looks like it),
    // unsigned. Never applied; a stream latches `foreign-commands`.
    let push = 30.0_f64.copysign(gravity(&running)[1]);
    let deadline = Instant::now() + GUARD;
    let latched = loop {
        let s = rig.next_state();
        let g = gravity(&s);
        assert!(
            (s.tau_measured[1] - g[1]) * push.signum() < 15.0,
            "a foreign torque reached joint 2: {} N·m against gravity {} N·m",
            s.tau_measured[1],
            g[1]
        );
        if s.fault() == Some(FaultCode::ForeignCommands) {
            break s;
        }
        let mut forged = JointCommand::zeroed(6, ControlLaw::PdGravity);
        forged.seq = seq + 1_000_000;
        forged.state_seq = s.seq;
        forged.state_stamp_ns = s.stamp_ns;
        forged.state_publish_mono_ns = s.publish_mono_ns;
        forged.publish_mono_ns = arm_interfaces::clock::monotonic_ns();
        forged.tau[..6].copy_from_slice(&g.as_slice()[..6]);
        forged.tau[1] += push;
        rig.cmd_pub.send_copy(forged).unwrap();
        rig.cmd_notifier.notify().unwrap();
        assert!(
            Instant::now() < deadline,
            "the foreign stream never latched"
        );
    };
    assert!(latched.status_bits().has(StatusBits::FAULT));
    assert_eq!(rig.terminate().code(), Some(0));
}

/// A cycle thread never waits on its log: the realtime plant's stderr is a pipe nobody reads
/// (a supervisor that stopped reading), and a stream of repeated enable requests makes its cycle
/// thread log a debug line for each ("no news"). Far more than the pipe's 64 KiB are logged, yet
/// the plant keeps publishing a state every period: the lines go through a lossy non-blocking
/// queue. With the log written from the cycle thread it stopped once the pipe was full.
#[test]
fn a_full_log_pipe_never_stops_the_cycle() {
    let rig = Rig::spawn_with(REALTIME_1KHZ, None, None, "debug", Stdio::piped());
    let robot = Robot::builtin("paper6").unwrap();
    let enable = OperatorRequest::new(1, OperatorCommand::Enable);
    rig.op_pub.send_copy(enable).unwrap();
    let (mut seq, mut requests, mut enabled) = (0u64, 0u64, false);
    let first = rig.next_state();
    let mut last = first;
    // 3 s of plant time with a request every state: some 3000 debug lines, 300 KB or more.
    while last.seq < first.seq + 3000 {
        let s = rig.next_state();
        assert!(s.seq > last.seq, "seq only grows");
        enabled |= s.status_bits().has(StatusBits::ENABLED);
        rig.answer(&s, seq, &gravity(&robot, &s));
        for _ in 0..4 {
            rig.op_pub.send_copy(enable).unwrap();
            requests += 1;
        }
        seq += 1;
        last = s;
    }
    assert!(requests >= 10_000, "{requests} requests");
    // The requests were read (the first enabled the plant; the repeats are what it logs). On a
    // loaded host the test's own answers may come late and the watchdog latch: no matter here.
    assert!(enabled, "the first request enabled the plant");
}

/// Lockstep flow control: the plant stops stepping while the planner's newest status report is
/// more than half a lossless buffer of states behind, steps on once the planner catches up, and
/// no longer waits for it after its verdict.
#[test]
fn a_lockstep_plant_waits_for_a_planner_that_falls_behind_until_its_verdict() {
    use arm_interfaces::{PlannerPhase, PlannerStatus};
    const SLACK: u64 = (services::LOSSLESS_BUFFER / 2) as u64;
    /// Longer than any stall of a step on a loaded machine, shorter than the plant's 1 s give-up.
    const STALLED: Duration = Duration::from_millis(400);
    let rig = Rig::spawn(
        &["--robot", "paper6", "--mode", "lockstep", "--q0", Q0_ARG],
        None,
    );
    let status_pub = services::planner_status(&rig._node)
        .unwrap()
        .publisher_builder()
        .create()
        .unwrap();
    let report = |stamp_ns: u64, phase: PlannerPhase| {
        let mut s = PlannerStatus::new(6);
        s.stamp_ns = stamp_ns;
        s.phase = phase as u32;
        status_pub.send_copy(s).unwrap();
    };
    let nominal = Robot::builtin("paper6").unwrap().scaled(0.8, 0.8);
    // Answers every state until none comes for `STALLED`; the last state answered.
    let step_until_stalled = |limit: u64| -> JointState {
        let mut s = rig.next_state();
        loop {
            rig.answer(&s, s.seq, &control(&nominal, &s));
            assert!(
                s.seq < limit,
                "the plant ran past state {limit} without waiting"
            );
            let deadline = Instant::now() + STALLED;
            let next = loop {
                if let Some(n) = rig.state_sub.receive().unwrap() {
                    break Some(*n.payload());
                }
                if Instant::now() > deadline {
                    break None;
                }
                let _ = rig
                    .state_listener
                    .timed_wait(|_| {}, Duration::from_millis(5));
            };
            match next {
                Some(n) => s = n,
                None => return s,
            }
        }
    };
    let first = rig.next_state();
    report(first.stamp_ns, PlannerPhase::Running);
    rig.answer(&first, first.seq, &control(&nominal, &first));
    let stalled = step_until_stalled(3 * SLACK);
    assert!(
        stalled.seq > SLACK && stalled.seq <= SLACK + 2 * 64,
        "the plant waited at state {} for a planner at state 0 (slack {SLACK})",
        stalled.seq
    );
    // The planner catches up: the plant steps on, and waits again a buffer later.
    report(stalled.stamp_ns, PlannerPhase::Running);
    let again = step_until_stalled(4 * SLACK);
    assert!(
        again.seq > stalled.seq + SLACK && again.seq <= stalled.seq + SLACK + 2 * 64,
        "after the planner caught up at {}, the plant waited at {}",
        stalled.seq,
        again.seq
    );
    // After the verdict the planner reads no more: the plant is not held back by it.
    report(again.stamp_ns, PlannerPhase::Reached);
    let mut s = rig.next_state();
    while s.seq < again.seq + 2 * SLACK {
        rig.answer(&s, s.seq, &control(&nominal, &s));
        s = rig.next_state();
    }
}
