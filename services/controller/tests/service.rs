//! The `arm-controller` loop ([`arm_controller::service::run`]) on real iceoryx2 ports, with
//! this test playing the plant and the planner in a fresh domain: the lockstep start protocol,
//! the echo of each state's seq and stamp, refusal of an invalid trajectory, and no command for
//! a non-finite state, and the adaptive wait's contract: a command is notified unless the
//! state it answers says the plant is still polling for it.

use arm_controller::service::{run, ServiceArgs};
use arm_interfaces::{
    services, wait, ControlLaw, Domain, JointCommand, JointState, LoopWait, StatusBits, Trajectory,
};
use arm_runtime::StopFlag;
use iceoryx2::prelude::PortFactory;
use std::time::{Duration, Instant};

fn trajectory(id: u64) -> Trajectory {
    let mut t = Trajectory::empty(2);
    t.id = id;
    t.n_segments = 1;
    t.durations[0] = 1.0;
    t.coeffs[0][0] = [0.1, 0.0, 0.0, 1.0, -1.5, 0.6];
    t.coeffs[0][1] = [0.2, 0.0, 0.0, 0.0, 0.0, 0.0];
    t
}

fn state(seq: u64, q: [f64; 2]) -> JointState {
    let mut s = JointState::zeroed(2);
    s.seq = seq;
    s.stamp_ns = seq * 1_000_000;
    s.publish_mono_ns = arm_interfaces::clock::monotonic_ns();
    s.status = StatusBits::LOCKSTEP | StatusBits::SIMULATED | StatusBits::ENABLED;
    s.q[..2].copy_from_slice(&q);
    s
}

#[test]
fn the_loop_follows_the_lockstep_protocol_and_echoes_every_answered_state() {
    lockstep_protocol(LoopWait::Event);
}

#[test]
fn the_adaptive_wait_follows_the_same_lockstep_protocol() {
    lockstep_protocol(LoopWait::Adaptive);
}

#[test]
fn busy_polling_follows_the_same_lockstep_protocol() {
    lockstep_protocol(LoopWait::Spin);
}

fn lockstep_protocol(wait: LoopWait) {
    let domain = Domain::unique(&format!("ctl-{}", wait.name()));
    let stop = StopFlag::new();
    let args = ServiceArgs {
        domain: domain.name().to_string(),
        robot: "planar2".into(),
        law: Some(ControlLaw::Pd),
        wait,
        ..ServiceArgs::default()
    };
    let controller = {
        let stop = stop.clone();
        std::thread::spawn(move || run(&args, &stop))
    };

    let node = domain.node("test-plant").unwrap();
    let state_svc = services::joint_state(&node).unwrap();
    let state_pub = state_svc.publisher_builder().create().unwrap();
    let state_note = services::event(&node, services::JOINT_STATE)
        .unwrap()
        .notifier_builder()
        .default_event_id(services::EVENT_NEW_SAMPLE)
        .create()
        .unwrap();
    let cmd_sub = services::joint_command(&node)
        .unwrap()
        .subscriber_builder()
        .buffer_size(16)
        .create()
        .unwrap();
    let cmd_listen = services::event(&node, services::JOINT_COMMAND)
        .unwrap()
        .listener_builder()
        .create()
        .unwrap();
    let traj_pub = services::trajectory(&node)
        .unwrap()
        .publisher_builder()
        .create()
        .unwrap();

    // Wait (bounded) until the controller's state subscriber is connected.
    let t0 = Instant::now();
    while state_svc.dynamic_config().number_of_subscribers() == 0 {
        assert!(
            t0.elapsed() < Duration::from_secs(20),
            "controller never subscribed"
        );
        std::thread::yield_now();
    }
    let publish = |s: JointState| {
        state_pub.send_copy(s).unwrap();
        state_note.notify().unwrap();
    };
    // Waits up to `limit` for a command.
    let next_command = |limit: Duration| -> Option<JointCommand> {
        let t0 = Instant::now();
        loop {
            if let Some(s) = cmd_sub.receive().unwrap() {
                return Some(*s.payload());
            }
            if t0.elapsed() > limit {
                return None;
            }
            let _ = cmd_listen.timed_wait(|_| {}, Duration::from_millis(10));
        }
    };

    // Lockstep, no trajectory yet: state 0 is not answered ...
    publish(state(0, [0.0, 0.0]));
    assert!(
        next_command(Duration::from_millis(200)).is_none(),
        "answered before a trajectory"
    );
    // ... an invalid trajectory does not count ...
    let mut bad = trajectory(1);
    bad.durations[0] = -1.0;
    traj_pub.send_copy(bad).unwrap();
    assert!(
        next_command(Duration::from_millis(200)).is_none(),
        "answered with an invalid trajectory"
    );
    // ... and a valid one releases the answer to the waiting state 0.
    traj_pub.send_copy(trajectory(2)).unwrap();
    let cmd = next_command(Duration::from_secs(10)).expect("state 0 answered");
    assert_eq!((cmd.state_seq, cmd.state_stamp_ns, cmd.n_joints), (0, 0, 2));
    assert_eq!(cmd.law, ControlLaw::Pd as u32);
    assert!(cmd.is_finite());
    // q = 0 is 0.1 rad below the trajectory's start on joint 1: PD pushes up.
    assert!(cmd.tau[0] > 0.0, "{:?}", cmd.tau);

    // A non-finite state gets no command; the next good one does, with its seq and stamp.
    publish(state(1, [f64::NAN, 0.0]));
    assert!(
        next_command(Duration::from_millis(200)).is_none(),
        "answered a NaN state"
    );
    publish(state(2, [0.1, 0.2]));
    let cmd2 = next_command(Duration::from_secs(10)).expect("state 2 answered");
    assert_eq!((cmd2.state_seq, cmd2.state_stamp_ns), (2, 2_000_000));
    assert_eq!(cmd2.seq, cmd.seq + 1);
    // The command says until when the controller polls for the next state (adaptive: 0
    // while it backs off, after a poll of its lost the CPU on a busy machine; `wait::tests`
    // covers that rule).
    let advertised = match wait {
        LoopWait::Event => vec![0],
        LoopWait::Adaptive => vec![cmd2.publish_mono_ns + wait::ADAPTIVE_SPIN_NS, 0],
        LoopWait::Spin => vec![u64::MAX],
    };
    assert!(
        advertised.contains(&cmd2.spin_until_mono_ns),
        "{wait:?} advertised {} (publish {})",
        cmd2.spin_until_mono_ns,
        cmd2.publish_mono_ns
    );

    // A plant that says it polls for the answer gets it without an event ...
    let drain = || {
        let mut events = 0;
        let _ = cmd_listen.try_wait(|_| events += 1);
        events
    };
    drain();
    let mut polling = state(3, [0.1, 0.2]);
    polling.spin_until_mono_ns = arm_interfaces::clock::monotonic_ns() + 60_000_000_000;
    publish(polling);
    let t0 = Instant::now();
    let cmd3 = loop {
        if let Some(c) = cmd_sub.receive().unwrap() {
            break *c.payload();
        }
        assert!(
            t0.elapsed() < Duration::from_secs(20),
            "state 3 not answered"
        );
        std::thread::yield_now();
    };
    assert_eq!(cmd3.state_seq, 3);
    std::thread::sleep(Duration::from_millis(20));
    assert_eq!(drain(), 0, "a polling plant was notified");
    // ... and one that blocks at once (0) gets its event.
    publish(state(4, [0.1, 0.2]));
    let mut events = 0;
    let t0 = Instant::now();
    while events == 0 && t0.elapsed() < Duration::from_secs(20) {
        let _ = cmd_listen.timed_wait(|_| events += 1, Duration::from_millis(100));
    }
    assert!(events > 0, "a blocking plant was not notified");
    assert_eq!(
        next_command(Duration::from_secs(10)).map(|c| c.state_seq),
        Some(4)
    );

    stop.request();
    let counters = controller.join().unwrap().expect("clean stop");
    assert_eq!(counters.commands, 4);
    assert_eq!(counters.faults, 1);
    assert_eq!(counters.rejected_trajectories, 1);
    drop((
        state_pub, state_note, cmd_sub, cmd_listen, traj_pub, state_svc, node,
    ));
    domain.remove_leftovers();
}
