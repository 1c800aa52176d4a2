//! `arm launch`: the main job end to end, and what the supervisor does when things go wrong.

use arm_interfaces::{services, FaultCode, JointState, StatusBits};
use arm_tests::*;
use std::process::Output;
use std::time::Duration;

/// A per-joint metric of `metrics.json` (one number per joint).
fn per_joint(m: &serde_json::Value, key: &str) -> Vec<f64> {
    m[key]
        .as_array()
        .unwrap_or_else(|| panic!("no {key}: {m}"))
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect()
}

fn metric(m: &serde_json::Value, key: &str) -> f64 {
    let v = &m[key];
    // A metric may be one number or an object with an overall value.
    v.as_f64()
        .or_else(|| v["overall"].as_f64())
        .or_else(|| v["max"].as_f64())
        .unwrap_or_else(|| panic!("metrics.json has no number '{key}': {m}"))
}

/// The paper scenario as separate processes in lockstep ends with the planner's verdict
/// "reached" and the controller issue's floors; the run directory holds the recording, the
/// metrics and the plots.
#[test]
fn paper_scenario_in_lockstep_reaches_the_goal_within_the_floors() {
    let w = World::new("paper");
    let out = w
        .arm()
        .args(["launch", "sim", "--quiet"])
        .args(w.launch_args())
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", text(&out));
    let run = w.run_dirs().pop().expect("a run directory");
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("metrics.json")).unwrap()).unwrap();
    assert_eq!(m["reached"], serde_json::Value::Bool(true), "{m}");
    assert_eq!(m["law"], "rbf");
    assert!(metric(&m, "approach_time_s") <= 0.2, "{m}");
    assert!(metric(&m, "steady_state_max_error_rad") <= 0.002, "{m}");
    // The simulator's path has no actuator limits the law runs into after the approach.
    let limiters = m["limiter_active_fraction"]
        .as_array()
        .expect("limiter activity");
    assert_eq!(limiters.len(), 6, "{m}");
    assert!(limiters.iter().all(|f| f.as_f64() == Some(0.0)), "{m}");
    assert!(run.join("recording.mcap").is_file());
    let pngs = std::fs::read_dir(&run)
        .unwrap()
        .flatten()
        .filter(|e| e.path().extension().is_some_and(|x| x == "png"))
        .count();
    assert!(pngs >= 4, "expected the plots in {}", run.display());
    assert!(
        text(&out).contains("approach"),
        "summary missing:\n{}",
        text(&out)
    );
    assert!(w.domain.live_peers().is_empty());
}

/// `kill -9` of the controller mid-run: the plant holds within 3 ticks of its last command, the
/// supervisor exits non-zero naming the controller and its signal, and a relaunch in the same
/// domain needs no cleanup.
#[test]
fn killing_the_controller_holds_the_plant_and_a_relaunch_just_works() {
    let mut w = World::new("kill-ctl");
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
    .stdout(std::process::Stdio::piped())
    .stderr(std::process::Stdio::piped());
    w.spawn(cmd);

    let ctl = w
        .wait_for_node("controller", Duration::from_secs(60))
        .expect("controller started");
    assert!(w
        .wait_for_node("planner", Duration::from_secs(60))
        .is_some());
    // Watch the joint state from here on.
    let node = w.domain.node("test-observer").unwrap();
    let sub = services::joint_state(&node)
        .unwrap()
        .subscriber_builder()
        .buffer_size(services::LOSSLESS_BUFFER)
        .create()
        .unwrap();
    // Kill it once it controls the enabled arm: killed before the supervisor's enable (which
    // comes late on a loaded machine), the hold came 3 ticks after the enable, counted here
    // from the last command accepted while disabled ("held 8 ticks after the last command").
    let mut states: Vec<JointState> = Vec::new();
    let t0 = std::time::Instant::now();
    while states
        .iter()
        .filter(|s| s.status_bits().has(StatusBits::ENABLED))
        .count()
        < 100
    {
        while let Ok(Some(s)) = sub.receive() {
            states.push(*s);
        }
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "the plant was never enabled"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    signal(ctl, libc::SIGKILL);

    let t0 = std::time::Instant::now();
    while t0.elapsed() < Duration::from_secs(20) {
        while let Ok(Some(s)) = sub.receive() {
            states.push(*s);
        }
        if held_after_enable(&states).is_some() {
            break;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    let hold = held_after_enable(&states).expect("the plant never held after the controller died");
    let last_cmd = states[..hold]
        .iter()
        .rposition(|s| s.last_command_seq != states[hold].last_command_seq)
        .map(|i| i + 1)
        .unwrap_or(0);
    assert!(
        states[hold].seq - states[last_cmd].seq <= 3,
        "held {} ticks after the last command; (seq, last command, stale ticks, status) \
         from 12 before it: {:?}",
        states[hold].seq - states[last_cmd].seq,
        states[last_cmd.saturating_sub(12)..=hold]
            .iter()
            .map(|s| (s.seq, s.last_command_seq, s.stale_ticks, s.status))
            .collect::<Vec<_>>()
    );
    assert_eq!(states[hold].fault(), Some(FaultCode::CommandTimeout));
    drop(sub);
    drop(node);

    let child = w.children_mut().last_mut().unwrap();
    let out = wait_output(child);
    assert!(!out.status.success());
    let msg = text(&out);
    assert!(
        msg.contains("'controller'") && msg.contains("SIGKILL"),
        "{msg}"
    );

    let again = w.launch_sim();
    assert!(again.status.success(), "relaunch failed:\n{}", text(&again));
}

/// SIGINT to the supervisor: every child exits, no process of the run is left, and no shared
/// memory of the domain is left behind; the exit status says it was interrupted.
#[test]
fn sigint_to_the_supervisor_stops_everything_and_leaves_nothing() {
    let mut w = World::new("sigint");
    let sup = launch_until_planned(&mut w, &["sim", "--mode", "realtime"]);
    let pids: Vec<i32> = w.domain.nodes().into_iter().filter_map(|n| n.pid).collect();
    assert!(pids.len() >= 4, "{pids:?}");
    signal(sup, libc::SIGINT);
    let child = w.children_mut().last_mut().unwrap();
    let out = wait_output(child);
    assert_eq!(out.status.code(), Some(130), "{}", text(&out));
    for pid in pids {
        assert!(!process_alive(pid), "process {pid} is still running");
    }
    assert!(w.domain.nodes().is_empty());
    assert!(
        w.domain.leftovers().is_empty(),
        "{:?}",
        w.domain.leftovers()
    );
}

/// Ctrl-C on the cabinet: the supervisor waits for the bridge's whole stop sequence (quick stop,
/// then disable), which the bridge logs as completed, and exits 130.
#[test]
fn sigint_on_the_cabinet_waits_for_the_bridges_quick_stop_and_disable() {
    let mut w = World::new("sigint-hw");
    let sup = launch_until_planned(&mut w, &["hardware"]);
    // Let the drives enable and run a moment.
    std::thread::sleep(Duration::from_millis(1500));
    signal(sup, libc::SIGINT);
    let child = w.children_mut().last_mut().unwrap();
    let out = wait_output(child);
    assert_eq!(out.status.code(), Some(130), "{}", text(&out));
    let run = w.run_dirs().pop().expect("a run directory");
    let log = std::fs::read_to_string(run.join("logs/bridge.log")).unwrap();
    assert!(
        log.contains("quick-stopping") && log.contains("stopped (disabled, brakes engaged)"),
        "the bridge did not log a completed stop:\n{log}"
    );
}

/// A bad task file: an error naming the node, exit code 2, and nothing started.
#[test]
fn a_bad_task_file_is_refused_before_anything_starts() {
    let w = World::new("bad-task");
    let task = w.dir.path().join("bad.toml");
    std::fs::write(
        &task,
        r#"robot = "paper6"

segment_duration_s = 1.0

[[node]]
joints = [0, 0, 0, 0, 0, 0]
joints_unit = "deg"

[[node]]
joints = [0, 500, 0, 0, 0, 0]
joints_unit = "deg"
"#,
    )
    .unwrap();
    let out = w
        .arm()
        .args(["launch", "sim", "--quiet", "--task"])
        .arg(&task)
        .args(w.launch_args())
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    let msg = text(&out);
    assert!(msg.contains("node 2") && msg.contains("500"), "{msg}");
    assert!(w.domain.nodes().is_empty());
    assert!(w.run_dirs().is_empty(), "a run directory was created");
}

/// `arm compare` runs every law on the same scenario through the real supervisor (separate
/// processes, lockstep) and prints one row per law, as markdown and CSV, with an overlay plot.
#[test]
fn arm_compare_gives_one_row_per_law() {
    let w = World::new("compare");
    let out = w
        .arm()
        .args([
            "compare",
            "--robot",
            "planar2",
            "--domain",
            w.domain.name(),
            "--out",
        ])
        .arg(w.dir.path().join("cmp"))
        .output()
        .unwrap();
    let msg = text(&out);
    assert!(out.status.success(), "{msg}");
    for law in [
        "rbf",
        "rbf-no-robust",
        "computed-torque",
        "pd-gravity",
        "pd",
    ] {
        assert!(
            msg.lines()
                .any(|l| l.starts_with('|') && l.contains(&format!(" {law} "))),
            "no row for {law}:\n{msg}"
        );
    }
    let files: Vec<String> = std::fs::read_dir(w.dir.path().join("cmp"))
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().to_string())
        .collect();
    assert!(files.iter().any(|f| f.ends_with(".csv")), "{files:?}");
    assert!(files.iter().any(|f| f.ends_with(".png")), "{files:?}");
}

/// `launch/cabinets/emulated.toml` with each axis's `key` (axis 0, 1, … in file order) set to
/// `edit(axis, value)`.
fn emulated_cabinet_edited(key: &str, edit: impl Fn(usize, f64) -> f64) -> String {
    let shipped =
        std::fs::read_to_string(workspace_root().join("launch/cabinets/emulated.toml")).unwrap();
    let prefix = format!("{key} = ");
    let mut axis = 0;
    let changed: String = shipped
        .lines()
        .map(|l| match l.split_once(&prefix) {
            Some((head, v)) if head.trim().is_empty() => {
                let v: f64 = v.split_whitespace().next().unwrap().parse().unwrap();
                axis += 1;
                format!("{head}{prefix}{}", edit(axis - 1, v))
            }
            _ => l.to_string(),
        })
        .collect::<Vec<_>>()
        .join("\n");
    assert_ne!(changed, shipped.trim_end(), "no {key} found");
    changed
}

/// `launch/cabinets/emulated.toml` with every axis's `key` multiplied by `factor`.
fn emulated_cabinet_with(key: &str, factor: f64) -> String {
    emulated_cabinet_edited(key, |_, v| v * factor)
}

/// Writes `cabinet` as `<name>.toml` in `w`'s directory and runs
/// `arm launch <profile> --quiet --cabinet <it>` in `w`'s domain.
fn launch_with_cabinet(w: &World, profile: &str, name: &str, cabinet: &str) -> Output {
    let path = w.dir.path().join(format!("{name}.toml"));
    std::fs::write(&path, cabinet).unwrap();
    w.arm()
        .args(["launch", profile, "--quiet", "--cabinet"])
        .arg(&path)
        .args(w.launch_args())
        .output()
        .unwrap()
}

/// The `metrics.json` of `w`'s newest run.
fn newest_metrics(w: &World) -> serde_json::Value {
    let run = w.run_dirs().pop().expect("a run directory");
    serde_json::from_str(&std::fs::read_to_string(run.join("metrics.json")).unwrap()).unwrap()
}

/// The simulator of the emulated cabinet (lockstep, so the figures are exact) with every slew
/// limit halved, and with a twice coarser torque step (rated torques doubled): both still reach
/// the goal healthy, steady-state within 1 mrad, the limiters under 1 % after the approach.
/// Halved slews limit-cycled for good before the controller hedged its setpoint by what the
/// slew withheld (`controller::hedge`).
#[test]
fn the_cabinet_with_halved_slews_or_a_coarser_torque_step_still_tracks_healthy() {
    let w = World::new("derated");
    for (name, key, factor) in [
        ("half-slew", "torque_slew_nm_per_cycle", 0.5),
        ("coarse-step", "rated_torque_nm", 2.0),
    ] {
        let out = launch_with_cabinet(&w, "sim", name, &emulated_cabinet_with(key, factor));
        assert!(out.status.success(), "{name}: {}", text(&out));
        let m = newest_metrics(&w);
        assert_eq!(m["reached"], serde_json::Value::Bool(true), "{name}: {m}");
        assert!(m["unhealthy"].as_array().unwrap().is_empty(), "{name}: {m}");
        assert!(
            metric(&m, "steady_state_max_error_rad") <= 1e-3,
            "{name}: {m}"
        );
        let limiters = m["limiter_active_fraction"].as_array().unwrap();
        assert!(
            limiters.iter().all(|f| f.as_f64().unwrap() <= 0.01),
            "{name}: {m}"
        );
    }
}

/// Lost and late bus frames mid-run, through the emulated cabinet's simulator (lockstep, exact):
/// one late frame at 3 s, one lost at 5 s, two lost at 7 s, three late at 9 s. A cycle without
/// a new sample publishes the last one with its own stamp, so the controller sees no phantom
/// error: the run tracks as the same cabinet without the faults does, to 1 % of its
/// steady-state maximum and torque RMS, with no limiter acting and no more chattering. With the
/// old positions under a new stamp the same run rang at the slew limits after every fault:
/// 2.57 mrad steady-state, limiters on 0.6 % of joint 1's cycles.
#[test]
fn lost_and_late_bus_frames_leave_the_tracking_as_it_is_without_them() {
    let w = World::new("stale-frames");
    let clean = emulated_cabinet_with("torque_slew_nm_per_cycle", 1.0);
    let out = launch_with_cabinet(&w, "sim", "clean", &clean);
    assert!(out.status.success(), "{}", text(&out));
    let base = newest_metrics(&w);
    let faults = [
        (3.0, "late", 1),
        (5.0, "drop", 1),
        (7.0, "drop", 2),
        (9.0, "late", 3),
    ];
    let mut faulty = clean.clone();
    for (at_s, kind, cycles) in faults {
        faulty.push_str(&format!(
            "\n[[transport.fault]]\nat_s = {at_s}\nkind = \"{kind}\"\ncycles = {cycles}\n"
        ));
    }
    let out = launch_with_cabinet(&w, "sim", "faulty", &faulty);
    let msg = text(&out);
    assert!(out.status.success(), "{msg}");
    let run = w.run_dirs().pop().unwrap();
    let m = newest_metrics(&w);
    // The faults happened: seven cycles without a new sample, each published with the stamp of
    // the sample it repeats.
    let rec = arm_recording::read_run(&run.join("recording.mcap")).unwrap();
    let repeats = rec
        .states
        .windows(2)
        .filter(|p| p[1].msg.stamp_ns == p[0].msg.stamp_ns)
        .inspect(|p| assert_eq!(p[1].msg.q, p[0].msg.q, "a repeat is the same sample"))
        .count();
    assert_eq!(repeats, 7, "{msg}");
    let ss = metric(&m, "steady_state_max_error_rad");
    let ss0 = metric(&base, "steady_state_max_error_rad");
    assert!(
        (ss - ss0).abs() <= 0.01 * ss0,
        "{ss} against {ss0} rad\n{msg}"
    );
    let (rms, rms0) = (
        per_joint(&m, "torque_rms_nm"),
        per_joint(&base, "torque_rms_nm"),
    );
    let (chat, chat0) = (
        per_joint(&m, "chattering_nm_per_s"),
        per_joint(&base, "chattering_nm_per_s"),
    );
    for j in 0..6 {
        assert!(
            (rms[j] - rms0[j]).abs() <= 0.01 * rms0[j],
            "joint {}\n{msg}",
            j + 1
        );
        assert!(
            chat[j] <= 1.02 * chat0[j],
            "joint {}: chattering\n{msg}",
            j + 1
        );
    }
    assert!(
        per_joint(&m, "limiter_active_fraction")
            .iter()
            .all(|f| *f == 0.0),
        "{msg}"
    );
}

/// A deliberately weak cabinet: the emulated one with joint 5's torque limit at 1.5 N·m (its
/// peaks need about 2.5). Through the cabinet's simulator (lockstep, exact) the controller takes
/// that limit from the cabinet and saturates on joint 5 in a third of the cycles: the goal is
/// reached late, and the run is "reached, unhealthy", joint 5 named, exit 4.
#[test]
fn a_weak_cabinet_is_reached_unhealthy_with_its_joint_named_and_exit_4() {
    let w = World::new("weakcab");
    let weak =
        emulated_cabinet_edited("torque_limit_nm", |axis, v| if axis == 4 { 1.5 } else { v });
    assert_eq!(
        weak.matches("\ntorque_limit_nm = ").count(),
        6,
        "six axes found"
    );
    assert!(weak.contains("\ntorque_limit_nm = 1.5\n"));
    let out = launch_with_cabinet(&w, "sim", "weak", &weak);
    let msg = text(&out);
    assert_eq!(out.status.code(), Some(4), "{msg}");
    assert!(msg.contains("reached, unhealthy"), "{msg}");
    assert!(
        msg.contains("joint 5: limiters changed the torque in"),
        "{msg}"
    );
    assert!(
        !msg.contains("joint 4:") && !msg.contains("joint 6:"),
        "{msg}"
    );
}

/// A cabinet whose torque slew limits are a fifth of the shipped emulated cabinet's: the
/// controller fights them in a torque limit cycle. The run may reach its goal, but it never ends
/// in a plain "reached" with exit 0: "reached, unhealthy" or a latched fault (exit 4, the joint
/// and the reason named) or "not reached" (exit 1).
#[test]
fn a_slew_starved_cabinet_never_ends_in_a_silent_reached() {
    let w = World::new("starved");
    let starved = emulated_cabinet_with("torque_slew_nm_per_cycle", 0.2);
    let out = launch_with_cabinet(&w, "hardware", "starved", &starved);
    let msg = text(&out);
    match out.status.code() {
        // Unhealthy, or stopped by a fault the starved torque let happen (over-speed).
        Some(4) => assert!(
            (msg.contains("unhealthy")
                && msg.contains("joint ")
                && (msg.contains("limit cycle") || msg.contains("limiters changed")))
                || (msg.contains("latched fault '") && msg.contains("stopped safely")),
            "{msg}"
        ),
        Some(1) => assert!(msg.contains("NOT reached"), "{msg}"),
        other => panic!("exit {other:?}, expected 4 (reached, unhealthy) or 1:\n{msg}"),
    }
}

/// The paper scenario with the controller's torque limit on joint 5 at 1.5 N·m (its peaks need
/// about 2.5): the law saturates through much of the run and the approach comes late, but the
/// goal is reached at the end. Saturation in 33 % of the cycles is not "reached": the run is
/// "reached, unhealthy", names joint 5 and the limiters, and exits 4. Lockstep, so the figures
/// are exact.
#[test]
fn a_run_whose_limiters_act_on_a_joint_is_reached_unhealthy_with_exit_4() {
    let w = World::new("saturated");
    let path = paper_scenario(
        &w,
        "saturated.toml",
        "",
        "[controller.actuator]\ntorque_limit_nm = [97.6, 186.4, 89.4, 24.2, 1.5, 21.3]\n",
    );
    let out = w
        .arm()
        .args(["launch", "sim", "--quiet", "--scenario"])
        .arg(&path)
        .args(w.launch_args())
        .output()
        .unwrap();
    let msg = text(&out);
    assert_eq!(out.status.code(), Some(4), "{msg}");
    assert!(msg.contains("reached, unhealthy"), "{msg}");
    assert!(
        msg.contains("joint 5: limiters changed the torque in 33.1 % of the cycles"),
        "{msg}"
    );
    let metrics = newest_metrics(&w);
    let fractions = metrics["limiter_active_fraction"].as_array().unwrap();
    assert_eq!(fractions.len(), 6);
    assert!(fractions[4].as_f64().unwrap() > 0.3, "{fractions:?}");
    for j in [0, 1, 2, 3, 5] {
        assert_eq!(fractions[j].as_f64(), Some(0.0), "joint {}", j + 1);
    }
}

/// The paper scenario on a URDF export of paper6 (`arm model export-urdf`, then `--robot
/// FILE.urdf`) gives the built-in's metrics: the same approach, errors and torques to 1e-9.
#[test]
fn the_paper_scenario_on_a_urdf_export_of_paper6_gives_the_built_ins_metrics() {
    let w = World::new("urdf");
    let urdf = w.dir.path().join("paper6.urdf");
    let out = w
        .arm()
        .args(["model", "export-urdf", "--robot", "paper6", "--out"])
        .arg(&urdf)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", text(&out));
    let mut metrics = Vec::new();
    for robot in [None, Some(&urdf)] {
        let mut cmd = w.arm();
        cmd.args(["launch", "sim", "--quiet"]).args(w.launch_args());
        if let Some(r) = robot {
            cmd.arg("--robot").arg(r);
        }
        let out = cmd.output().unwrap();
        assert!(out.status.success(), "{}", text(&out));
        metrics.push(newest_metrics(&w));
    }
    for key in [
        "approach_time_s",
        "max_error_rad",
        "steady_state_max_error_rad",
        "ee_max_error_mm",
    ] {
        let (a, b) = (metric(&metrics[0], key), metric(&metrics[1], key));
        assert!(
            (a - b).abs() <= 1e-9 * a.abs().max(1.0),
            "{key}: {a} vs {b}"
        );
    }
    let rms = |m: &serde_json::Value| -> Vec<f64> {
        m["torque_rms_nm"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect()
    };
    for (a, b) in rms(&metrics[0]).iter().zip(rms(&metrics[1])) {
        assert!(
            (a - b).abs() <= 1e-9 * a.abs().max(1.0),
            "torque RMS {a} vs {b}"
        );
    }
}

/// Two lockstep runs of the paper scenario end at the same simulated time and record the same
/// joint states and commands, message by message (everything but the wall-clock stamps and the
/// measured latencies and compute times).
#[test]
fn two_lockstep_runs_record_the_same_states_and_commands_to_the_last_sample() {
    let w = World::new("determ");
    let mut runs = Vec::new();
    for _ in 0..2 {
        let out = w.launch_sim();
        assert!(out.status.success(), "{}", text(&out));
        let dir = w.run_dirs().pop().unwrap();
        runs.push(arm_analysis::mcap_read::read_run(&dir.join("recording.mcap")).unwrap());
    }
    let (a, b) = (&runs[0], &runs[1]);
    assert!(a.states.len() > 11_000, "{} states", a.states.len());
    assert_same_states_and_commands(a, b);
}

/// Starts `arm launch <args> --quiet --no-report` and waits until its planner runs; returns the
/// supervisor's pid.
fn launch_until_planned(w: &mut World, args: &[&str]) -> i32 {
    let mut cmd = w.arm();
    cmd.arg("launch")
        .args(args)
        .args(["--quiet", "--no-report"])
        .args(w.launch_args())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped());
    let sup = w.spawn(cmd).id() as i32;
    assert!(w
        .wait_for_node("planner", Duration::from_secs(60))
        .is_some());
    sup
}

/// The first holding state after the plant ran (it starts disabled and holding until the
/// supervisor enables it).
fn held_after_enable(states: &[JointState]) -> Option<usize> {
    let enabled = states
        .iter()
        .position(|s| s.status_bits().has(StatusBits::ENABLED))?;
    states[enabled..]
        .iter()
        .position(|s| s.is_holding())
        .map(|i| i + enabled)
}

/// The floors of sim-to-real (the sim-to-real issue), on `emulated.toml` and on
/// `ethercat-emulated.toml` (the real EtherCAT MainDevice over the SubDevice emulator): the
/// paper scenario through the bridge in real time is healthy (exit 0), approaches within 0.2 s,
/// holds the steady state within 0.5 mrad, needs at most 1.15× the lockstep simulator's torque
/// RMS and 5× its chattering on every joint, and no limiter acts on more than 1 % of the cycles;
/// and `emulated.toml`'s own simulator (`sim --cabinet`, lockstep) predicts it: torque RMS within
/// 10 % per joint, steady-state maximum within 25 %. The realtime runs have the machine to
/// themselves ([`World::alone`]); on this shared VM one run in about ten meets a controller
/// answer that comes after its cycle and a steady-state peak after it, so one more run is
/// allowed per cabinet.
#[test]
fn the_emulated_cabinet_tracks_like_its_simulator_within_the_sim_to_real_floors() {
    let w = World::alone("floors");
    let cabinet = workspace_root().join("launch/cabinets/emulated.toml");
    let launch = |args: &[&str]| {
        let out = w
            .arm()
            .args(["launch"])
            .args(args)
            .arg("--quiet")
            .args(w.launch_args())
            .output()
            .unwrap();
        (out.status.code(), text(&out), newest_metrics(&w))
    };
    let (code, msg, sim) = launch(&["sim"]);
    assert_eq!(code, Some(0), "{msg}");
    let cab = cabinet.display().to_string();
    let (code, msg, simcab) = launch(&["sim", "--cabinet", &cab]);
    assert_eq!(code, Some(0), "{msg}");
    // `simcab`: the cabinet's own simulator's run, to compare with where there is one.
    let misses = |code: Option<i32>,
                  hw: &serde_json::Value,
                  simcab: Option<&serde_json::Value>|
     -> Vec<String> {
        let mut miss = vec![];
        let mut check = |ok: bool, what: String| {
            if !ok {
                miss.push(what)
            }
        };
        check(code == Some(0), format!("exit {code:?}"));
        check(
            hw["reached"] == serde_json::Value::Bool(true),
            "not reached".into(),
        );
        let Some(approach) = hw["approach_time_s"].as_f64() else {
            check(false, "no approach".into());
            return miss;
        };
        check(approach <= 0.2, format!("approach {approach} s"));
        let ss = metric(hw, "steady_state_max_error_rad");
        check(ss <= 0.5e-3, format!("steady-state {ss} rad"));
        if let Some(simcab) = simcab {
            let ss_sim = metric(simcab, "steady_state_max_error_rad");
            check(
                (ss - ss_sim).abs() <= 0.25 * ss_sim,
                format!("steady-state {ss} rad against the cabinet simulator's {ss_sim}"),
            );
        }
        let (rms, chat, lim) = (
            per_joint(hw, "torque_rms_nm"),
            per_joint(hw, "chattering_nm_per_s"),
            per_joint(hw, "limiter_active_fraction"),
        );
        let (rms_s, chat_s) = (
            per_joint(&sim, "torque_rms_nm"),
            per_joint(&sim, "chattering_nm_per_s"),
        );
        let rms_c = simcab.map(|m| per_joint(m, "torque_rms_nm"));
        for j in 0..6 {
            let k = j + 1;
            check(
                rms[j] <= 1.15 * rms_s[j],
                format!("joint {k}: torque RMS {} against {} N·m", rms[j], rms_s[j]),
            );
            check(
                chat[j] <= 5.0 * chat_s[j],
                format!("joint {k}: chattering {} against {}", chat[j], chat_s[j]),
            );
            check(lim[j] <= 0.01, format!("joint {k}: limiters {}", lim[j]));
            if let Some(rms_c) = &rms_c {
                check(
                    (rms[j] - rms_c[j]).abs() <= 0.10 * rms_c[j],
                    format!(
                        "joint {k}: torque RMS {} against the cabinet simulator's {}",
                        rms[j], rms_c[j]
                    ),
                );
            }
        }
        miss
    };
    let ethercat = workspace_root().join("launch/cabinets/ethercat-emulated.toml");
    let ethercat = ethercat.display().to_string();
    for (cab, simcab) in [(&cab, Some(&simcab)), (&ethercat, None)] {
        let mut seen = vec![];
        for attempt in 1..=2 {
            let (code, msg, hw) = launch(&["hardware", "--cabinet", cab]);
            let miss = misses(code, &hw, simcab);
            if miss.is_empty() {
                if attempt > 1 {
                    eprintln!("{cab}: floors met on run {attempt}; before: {seen:?}");
                }
                break;
            }
            seen.push(format!("run {attempt}: {miss:?}\n{msg}"));
            assert!(
                attempt < 2,
                "{cab}: the floors were missed twice:\n{}",
                seen.join("\n")
            );
        }
    }
}

/// Start-up and run on a busy machine, busy as a compile makes it: two CPU hogs at the normal
/// priority, a thread touching and freeing 256 MB over and over, and one writing and fsyncing
/// a file. A 1 kHz realtime run of the paper scenario started meanwhile reaches its goal: the
/// plant and the controller take the profile's SCHED_FIFO where the machine allows it (and say
/// so in their logs), the loop arms only at the enable, after the controller answers. The
/// machine is this test's alone ([`World::alone`]), hogs included.
#[test]
fn a_realtime_run_started_on_a_busy_machine_reaches_its_goal() {
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::sync::Arc;
    let w = World::alone("busy");
    let stop = Arc::new(AtomicBool::new(false));
    let mut load = vec![];
    for _ in 0..2 {
        let stop = Arc::clone(&stop);
        load.push(std::thread::spawn(move || {
            let mut x = 0u64;
            while !stop.load(Ordering::Relaxed) {
                x = x.wrapping_mul(6364136223846793005).wrapping_add(1);
                std::hint::black_box(x);
            }
        }));
    }
    {
        let stop = Arc::clone(&stop);
        load.push(std::thread::spawn(move || {
            while !stop.load(Ordering::Relaxed) {
                let mut v = vec![0u8; 256 << 20];
                for page in v.chunks_mut(4096) {
                    page[0] = 1;
                }
                std::hint::black_box(&v);
            }
        }));
    }
    {
        let stop = Arc::clone(&stop);
        let path = w.dir.path().join("fsync.bin");
        load.push(std::thread::spawn(move || {
            use std::io::Write;
            let block = vec![7u8; 1 << 20];
            while !stop.load(Ordering::Relaxed) {
                let mut f = std::fs::File::create(&path).unwrap();
                f.write_all(&block).unwrap();
                f.sync_all().unwrap();
            }
        }));
    }
    let out = w
        .arm()
        .args(["launch", "sim", "--mode", "realtime", "--quiet"])
        .args(w.launch_args())
        .output()
        .unwrap();
    stop.store(true, Ordering::Relaxed);
    for t in load {
        t.join().unwrap();
    }
    let msg = text(&out);
    let run = w.run_dirs().pop().expect("a run directory");
    let logs = ["plant", "controller"]
        .map(|p| std::fs::read_to_string(run.join(format!("logs/{p}.log"))).unwrap());
    for (p, log) in ["plant", "controller"].iter().zip(&logs) {
        assert!(
            log.contains("real-time settings applied") || log.contains("thread: "),
            "{p} says whether it got its real-time priority:\n{log}"
        );
    }
    assert_eq!(out.status.code(), Some(0), "{msg}\n{}", logs.join("\n"));
    assert_eq!(newest_metrics(&w)["reached"], serde_json::Value::Bool(true));
}
