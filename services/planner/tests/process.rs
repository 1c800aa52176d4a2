//! The `arm-planner` process against a test that plays the plant: it publishes joint states on
//! a fresh domain, receives the trajectory and the planner's reports in this process, and
//! checks the exit codes.

use arm_interfaces::{services, Domain, JointState, PlannerPhase, PlannerStatus, Trajectory};
use arm_planner::{plan, Task};
use arm_runtime::exit;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use std::io::Read;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// Guard against a hang only (a broken planner), never a performance assertion.
const HANG_GUARD: Duration = Duration::from_secs(30);

const TASK: &str = "robot = \"planar2\"\n\
    [[node]]\njoints = [0, 0]\njoints_unit = \"deg\"\n\
    [[node]]\njoints = [20, -10]\njoints_unit = \"deg\"\nduration_s = 0.2\n\
    [[node]]\njoints = [30, 10]\njoints_unit = \"deg\"\nduration_s = 0.2\n";

/// The plant's side of the test, on its own domain; removes the domain's files on drop.
struct Plant {
    domain: Domain,
    _dir: tempfile::TempDir,
    task: PathBuf,
    scenario: PathBuf,
    node: Option<Node<ipc::Service>>,
}

impl Plant {
    fn new(tag: &str, planner_table: &str) -> Self {
        let dir = tempfile::tempdir().expect("temp dir");
        let task = dir.path().join("task.toml");
        std::fs::write(&task, TASK).expect("task written");
        let scenario = dir.path().join("scenario.toml");
        std::fs::write(
            &scenario,
            format!(
                "name = \"t\"\ntask = \"task.toml\"\nrobot = \"planar2\"\nsettle_s = 0.05\n\
                 [plant]\nignored = true\n[planner]\n{planner_table}\n"
            ),
        )
        .expect("scenario written");
        let domain = Domain::unique(tag);
        let node = domain.node("test-plant").expect("node");
        Plant {
            domain,
            _dir: dir,
            task,
            scenario,
            node: Some(node),
        }
    }

    /// A joint-state publisher, as the plant's.
    fn state_publisher(
        &self,
    ) -> iceoryx2::port::publisher::Publisher<ipc::Service, JointState, ()> {
        services::joint_state(self.node())
            .expect("state service")
            .publisher_builder()
            .create()
            .expect("state publisher")
    }

    fn node(&self) -> &Node<ipc::Service> {
        self.node.as_ref().expect("node alive")
    }

    fn spawn(&self, args: &[&str]) -> Child {
        Command::new(env!("CARGO_BIN_EXE_arm-planner"))
            .args(["--domain", self.domain.name()])
            .args(args)
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .expect("the planner binary starts")
    }

    fn spawn_scenario(&self) -> Child {
        self.spawn(&["--scenario", self.scenario.to_str().expect("utf-8")])
    }

    /// The library's plan of the test task, as the process must publish it.
    fn expected(&self, stamp_ns: u64, lead_s: f64) -> Trajectory {
        let task = Task::load(&self.task).expect("task");
        let mut t = plan(&task).expect("plans").trajectory;
        t.id = 1;
        t.start_ns = stamp_ns + arm_interfaces::clock::s_to_ns(lead_s);
        t
    }
}

impl Drop for Plant {
    fn drop(&mut self) {
        self.node = None;
        self.domain.remove_leftovers();
    }
}

fn state(seq: u64, stamp_ns: u64, q: &[f64]) -> JointState {
    let mut s = JointState::zeroed(q.len());
    s.seq = seq;
    s.stamp_ns = stamp_ns;
    s.status = arm_interfaces::StatusBits::ENABLED; // the planner starts on an enabled loop
    s.q[..q.len()].copy_from_slice(q);
    s
}

/// The exit code and stderr of `child` if it has exited.
fn exited(child: &mut Child) -> Option<(u8, String)> {
    let status = child.try_wait().expect("wait")?;
    let mut err = String::new();
    if let Some(mut e) = child.stderr.take() {
        let _ = e.read_to_string(&mut err);
    }
    Some((status.code().expect("exited, not killed") as u8, err))
}

fn wait_exit(child: &mut Child) -> (u8, String) {
    let t0 = Instant::now();
    loop {
        if let Some(out) = exited(child) {
            return out;
        }
        if t0.elapsed() > HANG_GUARD {
            let _ = child.kill();
            panic!("the planner did not exit");
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// Publishes `s` (history 1 keeps it for a late subscriber) and waits for the trajectory.
fn trajectory_after_state(
    plant: &Plant,
    child: &mut Child,
    s: JointState,
) -> (
    Trajectory,
    iceoryx2::port::publisher::Publisher<ipc::Service, JointState, ()>,
) {
    let node = plant.node();
    let state_pub = plant.state_publisher();
    let notifier = services::event(node, services::JOINT_STATE)
        .expect("state event")
        .notifier_builder()
        .create()
        .expect("notifier");
    let traj_sub = services::trajectory(node)
        .expect("trajectory service")
        .subscriber_builder()
        .create()
        .expect("trajectory subscriber");
    let traj_listener = services::event(node, services::TRAJECTORY)
        .expect("trajectory event")
        .listener_builder()
        .create()
        .expect("listener");
    state_pub.send_copy(s).expect("state sent");
    let _ = notifier.notify();
    let t0 = Instant::now();
    loop {
        // Late subscribers get the history sample when the publisher refreshes connections.
        let _ = state_pub.update_connections();
        if let Some(t) = traj_sub.receive().expect("receive") {
            return (*t.payload(), state_pub);
        }
        if let Some(status) = child.try_wait().expect("wait") {
            let mut err = String::new();
            child.stderr.take().map(|mut e| e.read_to_string(&mut err));
            panic!("the planner exited ({status}) without a trajectory: {err}");
        }
        assert!(t0.elapsed() < HANG_GUARD, "no trajectory from the planner");
        let _ = traj_listener.timed_wait(|_| {}, Duration::from_millis(20));
    }
}

/// Plays a plant in lockstep with the planner's reports: publishes 50 ms of states (1 kHz)
/// at positions `q_of(t)`, then waits for a report at least that recent, until it exits.
fn drive(
    plant: &Plant,
    child: &mut Child,
    state_pub: &iceoryx2::port::publisher::Publisher<ipc::Service, JointState, ()>,
    stamp0: u64,
    q_of: impl Fn(u64) -> Vec<f64>,
) -> (u8, String, Vec<PlannerStatus>) {
    let node = plant.node();
    let status_sub = services::planner_status(node)
        .expect("status service")
        .subscriber_builder()
        .buffer_size(256)
        .create()
        .expect("status subscriber");
    let status_listener = services::event(node, services::PLANNER_STATUS)
        .expect("status event")
        .listener_builder()
        .create()
        .expect("listener");
    let notifier = services::event(node, services::JOINT_STATE)
        .expect("state event")
        .notifier_builder()
        .create()
        .expect("notifier");
    let mut reports = Vec::new();
    let mut seq = 1;
    let t0 = Instant::now();
    loop {
        let batch_start = stamp0 + seq * 1_000_000;
        for _ in 0..50 {
            let t = stamp0 + seq * 1_000_000;
            state_pub.send_copy(state(seq, t, &q_of(t))).expect("sent");
            seq += 1;
        }
        let _ = notifier.notify();
        loop {
            while let Some(r) = status_sub.receive().expect("receive") {
                reports.push(*r.payload());
            }
            if reports.last().is_some_and(|r| r.stamp_ns >= batch_start) {
                break;
            }
            if child.try_wait().expect("wait").is_some() {
                let (code, err) = wait_exit(child);
                while let Some(r) = status_sub.receive().expect("receive") {
                    reports.push(*r.payload());
                }
                return (code, err, reports);
            }
            assert!(t0.elapsed() < HANG_GUARD, "the planner stopped reporting");
            let _ = status_listener.timed_wait(|_| {}, Duration::from_millis(20));
        }
    }
}

#[test]
fn planner_publishes_the_library_plan_to_another_process_intact() {
    let plant = Plant::new("pl-ok", "lead_s = 0.25");
    let mut child = plant.spawn_scenario();
    let stamp = 3_000_000_000;
    let (got, _pub) = trajectory_after_state(&plant, &mut child, state(0, stamp, &[0.0, 0.0]));
    assert_eq!(
        got,
        plant.expected(stamp, 0.25),
        "the received trajectory is the library's plan"
    );
    assert!(got.validate().is_ok());
    // A subscriber that connects after the publication (a late controller) still gets it.
    let late = services::trajectory(plant.node())
        .expect("trajectory service")
        .subscriber_builder()
        .create()
        .expect("late subscriber");
    let listener = services::event(plant.node(), services::PLANNER_STATUS)
        .expect("status event")
        .listener_builder()
        .create()
        .expect("listener");
    let t0 = Instant::now();
    let late_got = loop {
        if let Some(t) = late.receive().expect("receive") {
            break *t.payload();
        }
        assert!(
            t0.elapsed() < HANG_GUARD,
            "a late subscriber never got the trajectory"
        );
        let _ = listener.timed_wait(|_| {}, Duration::from_millis(20));
    };
    assert_eq!(late_got, got);
    // SIGTERM ends it cleanly and promptly, exit 0.
    // SAFETY: kill(2) on our own child's pid.
    unsafe { libc::kill(child.id() as i32, libc::SIGTERM) };
    let (code, _) = wait_exit(&mut child);
    assert_eq!(code, exit::OK);
}

#[test]
fn planner_reports_reached_and_exits_0_when_the_arm_follows_the_plan() {
    let plant = Plant::new("pl-done", "lead_s = 0.05\nstatus_hz = 50");
    let mut child = plant.spawn_scenario();
    let stamp0 = 1_000_000_000;
    let (traj, state_pub) =
        trajectory_after_state(&plant, &mut child, state(0, stamp0, &[0.0, 0.0]));
    let (code, err, reports) = drive(&plant, &mut child, &state_pub, stamp0, |t| {
        traj.sample(t).q[..2].to_vec()
    });
    assert_eq!(code, exit::OK, "stderr: {err}");
    let last = reports.last().expect("a verdict");
    assert_eq!(last.phase(), Some(PlannerPhase::Reached));
    assert!(last.ee_error_m < 1e-12 && last.max_joint_error < 1e-12);
    assert!(
        last.stamp_ns >= traj.end_ns() + 50_000_000,
        "verdict only after settling"
    );
    assert!(reports
        .iter()
        .any(|r| r.phase() == Some(PlannerPhase::Running)));
    assert!(reports
        .iter()
        .all(|r| r.trajectory_id == 1 && r.n_segments == 2));
    assert!(err.contains("reached"), "stderr: {err}");
}

#[test]
fn planner_reports_not_reached_and_fails_when_the_arm_stays_put() {
    let plant = Plant::new("pl-stuck", "lead_s = 0.05\ntolerance_mm = 1.0");
    let mut child = plant.spawn_scenario();
    let stamp0 = 0;
    let (_traj, state_pub) =
        trajectory_after_state(&plant, &mut child, state(0, stamp0, &[0.0, 0.0]));
    let (code, err, reports) = drive(&plant, &mut child, &state_pub, stamp0, |_| vec![0.0, 0.0]);
    assert_eq!(code, exit::FAILED, "stderr: {err}");
    let last = reports.last().expect("a verdict");
    assert_eq!(last.phase(), Some(PlannerPhase::NotReached));
    assert!((last.joint_error[0] - 30f64.to_radians()).abs() < 1e-12);
    assert!(last.ee_error_m > 1e-3 && last.ee_tolerance_m == 1e-3);
}

#[test]
fn planner_fails_with_peer_lost_when_the_state_stops() {
    let plant = Plant::new("pl-stale", "stale_after_s = 0.3\nstate_timeout_s = 5");
    let mut child = plant.spawn_scenario();
    let (_traj, state_pub) = trajectory_after_state(&plant, &mut child, state(0, 0, &[0.0, 0.0]));
    // The loop runs for a few ticks, then the plant goes silent.
    for seq in 1..=3 {
        state_pub
            .send_copy(state(seq, seq * 1_000_000, &[0.0, 0.0]))
            .expect("sent");
    }
    let (code, err) = wait_exit(&mut child);
    assert_eq!(code, exit::PEER_LOST, "stderr: {err}");
    assert!(err.contains("silent for more than 0.3 s"), "stderr: {err}");
}

#[test]
fn planner_gives_up_with_a_clear_error_when_no_state_arrives() {
    let plant = Plant::new("pl-none", "state_timeout_s = 0.3");
    let mut child = plant.spawn_scenario();
    let (code, err) = wait_exit(&mut child);
    assert_eq!(code, exit::PEER_LOST, "stderr: {err}");
    assert!(
        err.contains("no joint state") && err.contains(plant.domain.name()),
        "stderr: {err}"
    );
}

/// A realtime loop that latched a fault before it was ever enabled (it stalled, say): the
/// fault stays until an operator reset, so the planner does not wait out its 10 s for an enabled
/// state. It ends at once, "not reached", naming the fault, and publishes no trajectory.
#[test]
fn a_fault_latched_before_the_start_ends_the_wait_at_once_not_reached_naming_it() {
    // A wait that ran out would be exit 3 (peer lost), and only after the hang guard.
    let plant = Plant::new("pl-latched", "state_timeout_s = 600");
    let mut child = plant.spawn_scenario();
    let state_pub = plant.state_publisher();
    let mut s = state(7, 7_000_000, &[0.0, 0.0]);
    s.status = arm_interfaces::StatusBits::FAULT | arm_interfaces::StatusBits::HOLDING;
    s.fault_code = arm_interfaces::FaultCode::LoopStalled as u32;
    let t0 = Instant::now();
    let (code, err) = loop {
        let _ = state_pub.update_connections();
        let _ = state_pub.send_copy(s);
        if let Some(out) = exited(&mut child) {
            break out;
        }
        assert!(t0.elapsed() < HANG_GUARD, "the planner waited on");
        std::thread::sleep(Duration::from_millis(5));
    };
    assert_eq!(code, exit::FAILED, "stderr: {err}");
    assert!(
        err.contains("NOT reached") && err.contains("'loop-stalled'") && err.contains("state 7"),
        "stderr: {err}"
    );
    assert!(
        !services::exists(plant.node(), services::TRAJECTORY),
        "nothing was published"
    );
}

#[test]
fn bad_task_exits_bad_input_and_publishes_nothing() {
    let plant = Plant::new("pl-bad", "");
    let bad = plant.task.with_file_name("bad.toml");
    std::fs::write(
        &bad,
        "robot = \"planar2\"\n[[node]]\njoints = [0, 0]\njoints_unit = \"deg\"\n",
    )
    .expect("written");
    let mut child = plant.spawn(&[
        "--scenario",
        plant.scenario.to_str().unwrap(),
        "--task",
        bad.to_str().unwrap(),
    ]);
    let (code, err) = wait_exit(&mut child);
    assert_eq!(code, exit::BAD_INPUT, "stderr: {err}");
    assert!(
        err.contains("bad.toml") && err.contains("at least 2"),
        "stderr: {err}"
    );
    assert!(
        !services::exists(plant.node(), services::TRAJECTORY),
        "nothing was published"
    );
}

#[test]
fn bad_planner_table_exits_bad_input_naming_the_key() {
    let plant = Plant::new("pl-cfg", "lead_s = -1");
    let mut child = plant.spawn_scenario();
    let (code, err) = wait_exit(&mut child);
    assert_eq!(code, exit::BAD_INPUT, "stderr: {err}");
    assert!(err.contains("lead_s = -1"), "stderr: {err}");
}

#[test]
fn prepend_from_state_starts_the_trajectory_at_the_measured_joints() {
    let plant = Plant::new("pl-pre", "prepend_from_state = true");
    let mut child = plant.spawn_scenario();
    let measured = [0.1, -0.1];
    let (got, _pub) = trajectory_after_state(&plant, &mut child, state(0, 0, &measured));
    assert_eq!(
        got.n_segments, 3,
        "one segment from the measured state, then the task's two"
    );
    let start = got.sample_at(0.0);
    assert!((start.q[0] - 0.1).abs() < 1e-12 && (start.q[1] + 0.1).abs() < 1e-12);
    // SAFETY: kill(2) on our own child's pid.
    unsafe { libc::kill(child.id() as i32, libc::SIGINT) };
    let (code, _) = wait_exit(&mut child);
    assert_eq!(code, exit::OK, "SIGINT ends the planner cleanly");
}
