//! The simulator of a cabinet end to end (`arm launch sim --cabinet FILE`, or a scenario's
//! `cabinet` key): the bridge with the cabinet's drives emulated closes the loop on simulated
//! time, deterministic like the plant; bad combinations are refused before anything starts.
//!
//! Each test has its own domain and temporary directory (`arm_tests::World`).

use arm_interfaces::StatusBits;
use arm_tests::*;
use std::path::PathBuf;

fn emulated_cabinet() -> PathBuf {
    workspace_root().join("launch/cabinets/emulated.toml")
}

/// `arm launch sim --quiet --no-report <args>` in `w`; asserts success, returns the run's
/// recording.
fn run_sim(w: &World, args: &[String]) -> arm_analysis::mcap_read::Run {
    let out = w
        .arm()
        .args(["launch", "sim", "--quiet", "--no-report"])
        .args(args)
        .args(w.launch_args())
        .output()
        .unwrap();
    assert!(out.status.success(), "{args:?}: {}", text(&out));
    let dir = w.run_dirs().pop().unwrap();
    assert!(
        dir.display().to_string().contains("sim-cabinet"),
        "{args:?}: the cabinet simulator ran ({})",
        dir.display()
    );
    assert!(
        dir.join("logs/bridge.log").is_file(),
        "the bridge closed the loop"
    );
    assert!(!dir.join("logs/plant.log").exists(), "no plant process");
    arm_analysis::mcap_read::read_run(&dir.join("recording.mcap")).unwrap()
}

/// `sim --cabinet emulated.toml` and a scenario naming the same cabinet (`cabinet = …`, a path
/// relative to the project root) run the bridge in lockstep on simulated time and record the
/// same states and commands, message by message (all but wall-clock stamps and latencies).
#[test]
fn the_cabinet_simulator_is_deterministic_whether_named_on_the_command_line_or_in_the_scenario() {
    let w = World::new("simcab");
    let by_flag = run_sim(
        &w,
        &["--cabinet".into(), emulated_cabinet().display().to_string()],
    );
    let scenario = paper_scenario(
        &w,
        "cab.toml",
        "cabinet = \"launch/cabinets/emulated.toml\"",
        "",
    );
    let by_key = run_sim(&w, &["--scenario".into(), scenario.display().to_string()]);
    let (a, b) = (&by_flag, &by_key);
    assert!(a.states.len() > 11_000, "{} states", a.states.len());
    // Simulated time from 0, one period per state, as the plant's.
    for (k, s) in a.states.iter().enumerate().take(2000) {
        assert_eq!(s.msg.stamp_ns, k as u64 * 1_000_000, "state {k}");
    }
    let bits = a.states.last().unwrap().msg.status_bits();
    assert!(
        bits.has(StatusBits::LOCKSTEP) && bits.has(StatusBits::SIMULATED),
        "{bits:?}"
    );
    // The first state after the enable applies torque: the drives' power-up (CiA 402
    // transitions, brake release) ran inside the enabling tick; the torque ramp follows.
    assert!(a.states[1].msg.status_bits().has(StatusBits::ENABLED));
    assert_same_states_and_commands(a, b);
}

fn refused(w: &World, args: &[String], expect: &[&str]) {
    w.assert_refused("sim", args, expect);
}

/// A cabinet that does not validate, one whose cycle does not match the scenario's rate, one
/// with another joint count than the robot, and a missing one: exit 2, nothing started.
#[test]
fn bad_cabinet_combinations_are_refused_before_anything_starts() {
    let w = World::new("simcab-bad");
    let valid = std::fs::read_to_string(emulated_cabinet()).unwrap();
    let write = |name: &str, text: String| {
        let p = w.dir.path().join(name);
        std::fs::write(&p, text).unwrap();
        p.display().to_string()
    };
    let bad_gear = write(
        "gear.toml",
        valid.replacen("gear_ratio = 62.6111", "gear_ratio = 0.0", 1),
    );
    refused(&w, &["--cabinet".into(), bad_gear], &["gear_ratio"]);
    let slow = write(
        "slow.toml",
        valid.replacen("cycle_time_s = 0.001", "cycle_time_s = 0.002", 1),
    );
    refused(&w, &["--cabinet".into(), slow], &["rate_hz", "500 Hz"]);
    let cabinet = emulated_cabinet().display().to_string();
    refused(
        &w,
        &[
            "--cabinet".into(),
            cabinet,
            "--scenario".into(),
            workspace_root()
                .join("launch/scenarios/planar2.toml")
                .display()
                .to_string(),
        ],
        &["6 axes", "2 joints"],
    );
    let scenario = paper_scenario(&w, "missing.toml", "cabinet = \"no/such/cabinet.toml\"", "");
    refused(
        &w,
        &["--scenario".into(), scenario.display().to_string()],
        &["the scenario's `cabinet`", "no/such/cabinet.toml"],
    );
}

/// An EtherCAT cabinet file gets a simulator of its drives too: `ethercat-emulated.toml` has
/// the same six drives as `emulated.toml` behind another transport, and its simulator records
/// exactly what the emulated cabinet's does.
#[test]
fn an_ethercat_cabinet_is_simulated_by_its_drives_whatever_its_transport() {
    let w = World::new("simcab-ecat");
    let cabinet = |name: &str| {
        vec![
            "--cabinet".to_string(),
            workspace_root()
                .join("launch/cabinets")
                .join(name)
                .display()
                .to_string(),
        ]
    };
    let ecat = run_sim(&w, &cabinet("ethercat-emulated.toml"));
    let emulated = run_sim(&w, &cabinet("emulated.toml"));
    assert!(ecat.states.len() > 11_000, "{} states", ecat.states.len());
    assert_same_states_and_commands(&ecat, &emulated);
}
