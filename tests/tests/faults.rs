//! What happens when things go wrong: each row of the README's fault table is a test here.

use arm_interfaces::{services, ControlLaw, FaultCode, JointCommand, JointState, StatusBits};
use arm_tests::*;
use std::process::Stdio;
use std::time::{Duration, Instant};

/// Starts `arm launch sim` in realtime (a 12 s run) and waits until the planner is up.
fn start_realtime(w: &mut World, extra: &[&str]) {
    start_profile(w, "sim", extra)
}

/// Starts `arm launch <profile>` in realtime and waits until the planner is up.
fn start_profile(w: &mut World, profile: &str, extra: &[&str]) {
    let mut cmd = w.arm();
    cmd.args([
        "launch",
        profile,
        "--quiet",
        "--no-report",
        "--mode",
        "realtime",
    ])
    .args(extra)
    .args(w.launch_args())
    .stdout(Stdio::piped())
    .stderr(Stdio::piped());
    w.spawn(cmd);
    let t0 = Instant::now();
    while w
        .wait_for_node("planner", Duration::from_millis(100))
        .is_none()
    {
        let child = w.children_mut().last_mut().unwrap();
        if child.try_wait().unwrap().is_some() {
            panic!(
                "the run ended before it started:\n{}",
                text(&wait_output(child))
            );
        }
        assert!(
            t0.elapsed() < Duration::from_secs(120),
            "the run did not start"
        );
    }
}

/// Collects joint states for `d` (or until `until` holds).
fn watch(
    sub: &iceoryx2::port::subscriber::Subscriber<iceoryx2::prelude::ipc::Service, JointState, ()>,
    d: Duration,
    until: impl Fn(&[JointState]) -> bool,
) -> Vec<JointState> {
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

fn state_subscriber(
    node: &iceoryx2::prelude::Node<iceoryx2::prelude::ipc::Service>,
) -> iceoryx2::port::subscriber::Subscriber<iceoryx2::prelude::ipc::Service, JointState, ()> {
    services::joint_state(node)
        .unwrap()
        .subscriber_builder()
        .buffer_size(services::LOSSLESS_BUFFER)
        .create()
        .unwrap()
}

fn kill_mid_run(process: &str) -> (World, std::process::Output) {
    let mut w = World::new(&format!("kill-{process}"));
    let profile = if process == "bridge" {
        "hardware"
    } else {
        "sim"
    };
    start_profile(&mut w, profile, &[]);
    let pid = w
        .wait_for_node(process, Duration::from_secs(30))
        .unwrap_or_else(|| panic!("no node '{process}'"));
    states_flow(&w);
    // A different point of the run each time (0.3 to 2.3 s in), printed for reproduction.
    let delay = 300 + arm_interfaces::clock::monotonic_ns() % 2000;
    eprintln!("killing {process} {delay} ms into the run");
    std::thread::sleep(Duration::from_millis(delay));
    signal(pid, libc::SIGKILL);
    let out = wait_output(w.children_mut().last_mut().unwrap());
    (w, out)
}

/// Waits until joint states reach a subscriber that connected after the recorder did, so that
/// the recorder has states too whenever the test then kills something (a loaded machine can
/// delay the first ticks past the start of the planner).
fn states_flow(w: &World) {
    let node = w.domain.node("flow-observer").unwrap();
    let sub = state_subscriber(&node);
    let seen = watch(&sub, Duration::from_secs(30), |v| v.len() >= 10);
    assert!(seen.len() >= 10, "joint states do not flow");
}

/// The recording of the newest run reads (up to its last chunk if it was cut short) and holds
/// joint states.
fn recording_readable(w: &World) -> usize {
    let run = w.run_dirs().pop().expect("a run directory");
    let rec = arm_analysis::mcap_read::read_run(&run.join("recording.mcap"))
        .expect("the recording reads");
    assert!(
        !rec.states.is_empty(),
        "no joint state recorded; recorder log:\n{}",
        std::fs::read_to_string(run.join("logs/recorder.log")).unwrap_or_default()
    );
    rec.states.len()
}

fn relaunch_works(w: &World) {
    let out = w.launch_sim();
    assert!(out.status.success(), "relaunch failed:\n{}", text(&out));
}

/// `kill -9` of the plant: the supervisor exits non-zero (3) naming the plant and its signal,
/// stops the rest, the recording reads, and a relaunch in the same domain needs no cleanup.
#[test]
fn kill_9_of_the_plant_is_reported_and_a_relaunch_just_works() {
    let (w, out) = kill_mid_run("plant");
    let msg = text(&out);
    assert_eq!(out.status.code(), Some(3), "{msg}");
    assert!(msg.contains("'plant'") && msg.contains("SIGKILL"), "{msg}");
    recording_readable(&w);
    relaunch_works(&w);
}

/// `kill -9` of the bridge (hardware profile, emulated cabinet): the supervisor exits non-zero
/// (3) naming the bridge, the recording reads, and a relaunch needs no cleanup.
#[test]
fn kill_9_of_the_bridge_is_reported_and_a_relaunch_just_works() {
    let (w, out) = kill_mid_run("bridge");
    let msg = text(&out);
    assert_eq!(out.status.code(), Some(3), "{msg}");
    assert!(msg.contains("'bridge'") && msg.contains("SIGKILL"), "{msg}");
    recording_readable(&w);
    relaunch_works(&w);
}

/// `kill -9` of the recorder: the supervisor stops the run (3) naming the recorder, and the file
/// it left reads up to its last chunk.
#[test]
fn kill_9_of_the_recorder_leaves_a_readable_recording() {
    let (w, out) = kill_mid_run("recorder");
    let msg = text(&out);
    assert_eq!(out.status.code(), Some(3), "{msg}");
    assert!(
        msg.contains("'recorder'") && msg.contains("SIGKILL"),
        "{msg}"
    );
    assert!(recording_readable(&w) > 100);
    relaunch_works(&w);
}

/// `kill -9` of the planner (the job): the run fails naming the planner; the arm holds once
/// the controller is stopped; relaunch works.
#[test]
fn kill_9_of_the_planner_fails_the_run_naming_it() {
    let (w, out) = kill_mid_run("planner");
    let msg = text(&out);
    assert!(!out.status.success(), "{msg}");
    assert!(
        msg.contains("'planner'") && msg.contains("SIGKILL"),
        "{msg}"
    );
    recording_readable(&w);
    relaunch_works(&w);
}

/// `kill -9` of the supervisor itself: every child is told to stop (parent-death signal), no
/// process of the run is left, and a relaunch in the same domain needs no cleanup.
#[test]
fn kill_9_of_the_supervisor_stops_every_child() {
    let mut w = World::new("kill-arm");
    start_realtime(&mut w, &[]);
    states_flow(&w);
    let pids: Vec<i32> = w.domain.nodes().into_iter().filter_map(|n| n.pid).collect();
    let sup = w.children_mut().last().unwrap().id() as i32;
    signal(sup, libc::SIGKILL);
    let _ = w.children_mut().last_mut().unwrap().wait();
    let t0 = Instant::now();
    while pids.iter().any(|&p| process_alive(p)) && t0.elapsed() < Duration::from_secs(10) {
        std::thread::sleep(Duration::from_millis(10));
    }
    for p in &pids {
        assert!(!process_alive(*p), "process {p} outlived the supervisor");
    }
    recording_readable(&w);
    relaunch_works(&w);
}

/// SIGSTOP of the controller (frozen, not dead): the plant holds within 3 ticks with
/// "command timeout", latches 20 ms after the last command (a late answer before that would
/// resume control), and SIGCONT after the latch does not restart motion.
#[test]
fn a_frozen_controller_makes_the_plant_hold_and_sigcont_restarts_nothing() {
    let mut w = World::new("sigstop");
    start_realtime(&mut w, &[]);
    let ctl = w
        .wait_for_node("controller", Duration::from_secs(10))
        .unwrap();
    let node = w.domain.node("observer").unwrap();
    let sub = state_subscriber(&node);
    // Freeze the controller only once the loop runs: before its first command the plant holds
    // "not enabled", which a loaded machine can stretch past any fixed delay.
    let running = watch(&sub, Duration::from_secs(30), |v| {
        v.iter().filter(|s| !s.is_holding()).count() >= 50
    });
    assert!(
        running.iter().filter(|s| !s.is_holding()).count() >= 50,
        "the loop never ran: {} states, the last {:?}",
        running.len(),
        running.last()
    );
    signal(ctl, libc::SIGSTOP);
    let states = watch(&sub, Duration::from_secs(5), |v| {
        v.iter().any(|s| s.is_holding())
    });
    let hold = states
        .iter()
        .position(|s| s.is_holding())
        .expect("never held");
    let last_cmd = states[..hold]
        .iter()
        .rposition(|s| s.last_command_seq != states[hold].last_command_seq)
        .map(|i| i + 1)
        .unwrap_or(0);
    assert!(states[hold].seq - states[last_cmd].seq <= 3);
    assert_eq!(states[hold].fault(), Some(FaultCode::CommandTimeout));
    let latched = watch(&sub, Duration::from_secs(5), |v| {
        v.iter().any(|s| s.status_bits().has(StatusBits::FAULT))
    });
    assert!(
        latched
            .iter()
            .any(|s| s.status_bits().has(StatusBits::FAULT)),
        "the hold never latched"
    );
    signal(ctl, libc::SIGCONT);
    let after = watch(&sub, Duration::from_millis(400), |_| false);
    assert!(!after.is_empty());
    for s in &after {
        assert!(
            s.is_holding(),
            "motion restarted after SIGCONT at seq {}",
            s.seq
        );
        assert!(s.qd[..s.n()].iter().all(|v| *v == 0.0));
    }
}

/// Two systems in one domain: the second launch refuses with a clear message and exit code 5,
/// and the first goes on.
#[test]
fn a_second_system_in_the_same_domain_refuses_to_start() {
    let mut w = World::new("twice");
    start_realtime(&mut w, &[]);
    let out = w.launch_sim();
    assert_eq!(out.status.code(), Some(5), "{}", text(&out));
    assert!(
        text(&out).contains("another system is running in domain"),
        "{}",
        text(&out)
    );
    assert!(process_alive(
        w.wait_for_node("plant", Duration::from_secs(1)).unwrap()
    ));
}

/// A rogue process on the command channel — NaN, inf, huge torques, old sequence numbers, and
/// a second publisher — moves nothing: the plant stays held and counts every rejection.
#[test]
fn a_rogue_command_publisher_moves_nothing() {
    let mut w = World::new("rogue");
    // The plant reads a resolved scenario (initial state from the task), as the supervisor writes it.
    let mut paper =
        arm_scenario::Scenario::load(&workspace_root().join("launch/scenarios/paper.toml"))
            .unwrap();
    paper.set("mode", "realtime").unwrap();
    let scenario = w.dir.path().join("scenario.toml");
    std::fs::write(&scenario, paper.resolve().unwrap()).unwrap();
    let mut plant = std::process::Command::new(bin("arm-plant"));
    plant
        .args([
            "--domain",
            w.domain.name(),
            "--mode",
            "realtime",
            "--scenario",
        ])
        .arg(&scenario)
        .stdout(Stdio::null())
        .stderr(Stdio::null());
    w.spawn(plant);
    assert!(w.wait_for_node("plant", Duration::from_secs(30)).is_some());
    let node = w.domain.node("rogue").unwrap();
    let sub = state_subscriber(&node);
    let first = watch(&sub, Duration::from_secs(5), |v| !v.is_empty())[0];
    let n = first.n();
    let cmd_svc = services::joint_command(&node).unwrap();
    let rogue = cmd_svc.publisher_builder().create().unwrap();
    assert!(
        cmd_svc.publisher_builder().create().is_err(),
        "a second publisher was allowed on the command channel"
    );
    let bad: [f64; 4] = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 1e9];
    let mut sent = 0u64;
    for (k, v) in bad.iter().enumerate() {
        let latest = watch(&sub, Duration::from_millis(50), |v| !v.is_empty());
        let s = latest.last().copied().unwrap_or(first);
        let mut c = JointCommand::zeroed(n, ControlLaw::None);
        c.seq = 100 + k as u64;
        c.state_seq = s.seq;
        c.state_stamp_ns = s.stamp_ns;
        c.tau[0] = *v;
        rogue.send_copy(c).unwrap();
        sent += 1;
    }
    // An old sequence number answering an old state.
    let mut c = JointCommand::zeroed(n, ControlLaw::None);
    c.seq = 1;
    c.state_seq = 0;
    rogue.send_copy(c).unwrap();
    sent += 1;
    let states = watch(&sub, Duration::from_millis(500), |_| false);
    let last = states.last().expect("states keep coming");
    assert!(last.is_holding(), "the plant released its brake");
    assert_eq!(&last.q[..n], &first.q[..n], "the arm moved");
    assert!(
        last.commands_rejected >= sent,
        "{} rejected of {sent}",
        last.commands_rejected
    );
}

/// A forger racing `arm launch` for the command channel: it opens the service as soon as the
/// loop closer (`closer`: the plant, or the bridge) has made it and tries to take its one
/// publisher slot before the controller does, then sends a valid-looking stream (consecutive
/// `seq`, the latest state's `seq` and stamp, finite torques that would hold the arm against
/// gravity). Either the controller has the slot and the forger is refused one, or the forger
/// has it and its stream, unsigned, is never applied: the loop is never enabled and the arm
/// does not move, the stream latches `foreign-commands`, the launch fails naming the
/// controller and the channel, and nothing is left. Both ends are checked; the test says which
/// one it saw.
fn a_forger_races_for_the_command_channel(tag: &str, args: &[&str], closer: &str) {
    let mut w = World::new(tag);
    let mut cmd = w.arm();
    cmd.arg("launch")
        .args(args)
        .args(["--quiet", "--no-report"])
        .args(w.launch_args())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    w.spawn(cmd);
    // Join the domain once the loop closer is up (earlier, the supervisor would refuse to start
    // in a domain with a live node), and take the slot at once.
    let t0 = Instant::now();
    let (node, cmd_svc, forged) = loop {
        if w.domain.nodes().iter().any(|n| n.name == closer && n.alive) {
            let node = w.domain.node("forger").unwrap();
            let svc = services::joint_command(&node).unwrap();
            let publisher = svc.publisher_builder().create();
            break (node, svc, publisher.ok());
        }
        let child = w.children_mut().last_mut().unwrap();
        if child.try_wait().unwrap().is_some() {
            panic!(
                "the run ended before the plant: {}",
                text(&wait_output(child))
            );
        }
        assert!(t0.elapsed() < Duration::from_secs(120), "no {closer}");
        std::thread::sleep(Duration::from_micros(200));
    };
    let sub = state_subscriber(&node);
    let Some(forged) = forged else {
        // The controller was first: the channel has no slot for anyone else, for the whole run.
        eprintln!("the controller had the command channel first: the forger got no publisher");
        // Try again while the controller lives: once it has stopped, at the end of the run,
        // the slot is free again, and taking it then proves nothing.
        let mut refused = 0;
        loop {
            let again = cmd_svc.publisher_builder().create();
            let controlled = w
                .domain
                .nodes()
                .iter()
                .any(|n| n.name == "controller" && n.alive);
            assert!(
                again.is_err() || !controlled,
                "a second publisher on the command channel while the controller runs"
            );
            drop(again);
            if !controlled {
                break;
            }
            refused += 1;
            std::thread::sleep(Duration::from_millis(20));
        }
        assert!(refused > 0, "the controller ended before a second try");
        let out = wait_output(w.children_mut().last_mut().unwrap());
        assert!(out.status.success(), "{}", text(&out));
        return;
    };
    eprintln!("the forger had the command channel first");
    let first = watch(&sub, Duration::from_secs(10), |v| !v.is_empty())[0];
    let n = first.n();
    let mut states = vec![first];
    let mut seq = 0;
    // 1 kHz for as long as the launch lives (it must end by itself).
    let status = loop {
        let fresh = watch(&sub, Duration::from_millis(1), |v| !v.is_empty());
        states.extend_from_slice(&fresh);
        let s = *states.last().unwrap();
        seq += 1;
        let mut c = JointCommand::zeroed(n, ControlLaw::Rbf);
        c.seq = seq;
        c.state_seq = s.seq;
        c.state_stamp_ns = s.stamp_ns;
        c.tau[1] = 40.0;
        c.tau[2] = 10.0;
        let _ = forged.send_copy(c);
        if let Some(status) = w.children_mut().last_mut().unwrap().try_wait().unwrap() {
            break status;
        }
        assert!(
            seq < 120_000,
            "the launch never ended with the forger on its channel"
        );
    };
    let out = wait_output(w.children_mut().last_mut().unwrap());
    let msg = text(&out);
    assert!(
        !status.success(),
        "the launch succeeded without its controller: {msg}"
    );
    // The controller could not publish on the channel, and says which one; or the loop
    // closer latched the forged stream before the controller got that far (it starts up while
    // the forger sends at 1 kHz). The supervisor reports whichever came first, and either
    // stops the run.
    let refused =
        msg.contains("process 'controller' died") && msg.contains(services::JOINT_COMMAND);
    let latched = msg.contains(&format!(
        "latched fault '{}'",
        FaultCode::ForeignCommands.name()
    ));
    assert!(
        refused || latched,
        "neither the controller's refusal nor the latch: {msg}"
    );
    assert!(!msg.contains("panicked"), "{msg}");
    assert!(seq > 3, "the forger sent {seq} commands");
    for s in &states {
        assert!(
            !s.status_bits().has(StatusBits::ENABLED),
            "the {closer} was enabled at state {}: {}",
            s.seq,
            s.status_bits().describe()
        );
        assert_eq!(&s.q[..n], &first.q[..n], "the arm moved at state {}", s.seq);
    }
    let last = states.last().unwrap();
    assert!(
        last.commands_rejected > 0,
        "the {closer} rejected none of {seq} forged commands"
    );
    // A stream of unsigned commands is a latched fault of its own.
    assert_eq!(last.fault(), Some(FaultCode::ForeignCommands), "{msg}");
    eprintln!(
        "{seq} forged commands, {} rejected, {} states, last: {} ({:?}), exit {:?}: {}",
        last.commands_rejected,
        states.len(),
        last.status_bits().describe(),
        last.fault(),
        status.code(),
        msg.lines().find(|l| l.contains("arm: error")).unwrap_or("")
    );
}

/// [`a_forger_races_for_the_command_channel`] on the simulator (realtime).
#[test]
fn a_forger_that_takes_the_command_channel_first_moves_nothing_on_the_simulator() {
    a_forger_races_for_the_command_channel("squat", &["sim", "--mode", "realtime"], "plant");
}

/// [`a_forger_races_for_the_command_channel`] on the emulated cabinet, through the bridge.
#[test]
fn a_forger_that_takes_the_command_channel_first_moves_nothing_on_the_emulated_cabinet() {
    let cabinet = workspace_root().join("launch/cabinets/emulated.toml");
    let cabinet = cabinet.display().to_string();
    a_forger_races_for_the_command_channel(
        "squathw",
        &["hardware", "--cabinet", &cabinet],
        "bridge",
    );
}
