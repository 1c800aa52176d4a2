//! Deterministic to the last sample: two lockstep runs of the paper scenario through the real
//! `arm launch sim` (every process, the recorder and the report on) end at the same simulated
//! time, the planner's verdict time, and give the same recording and the same metrics.
//!
//! Compared message by message: joint states and commands (everything but the wall-clock
//! stamps, the measured loop latency and compute time, and the command's MAC, which is keyed
//! by each launch's own key), the planner's status reports, and `metrics.json` apart from its
//! compute and latency figures.

use arm_interfaces::{JointCommand, JointState};
use arm_recording::{read_run, Run};
use arm_tests::{text, workspace_root, World};
use std::path::Path;

/// One finished run: its recording and its `metrics.json`.
struct Finished {
    run: Run,
    metrics: serde_json::Value,
}

fn launch_paper(w: &World) -> Finished {
    let out = w
        .arm()
        .args(["launch", "sim", "--quiet"])
        .args(w.launch_args())
        .output()
        .expect("arm launch sim");
    assert!(out.status.success(), "{}", text(&out));
    let dir = w.run_dirs().pop().expect("a run directory");
    let run = read_run(&dir.join("recording.mcap")).expect("the recording");
    assert!(run.complete, "the recording was finished");
    Finished {
        run,
        metrics: read_metrics(&dir.join("metrics.json")),
    }
}

fn read_metrics(path: &Path) -> serde_json::Value {
    let s = std::fs::read_to_string(path).expect("metrics.json");
    serde_json::from_str(&s).expect("metrics.json is JSON")
}

/// The state without what the wall clock decides.
fn state_in_plant_time(s: &JointState) -> JointState {
    JointState {
        publish_mono_ns: 0,
        loop_latency_ns: 0,
        ..*s
    }
}

/// The command without what the wall clock or the launch key decides.
fn command_in_plant_time(c: &JointCommand) -> JointCommand {
    JointCommand {
        publish_mono_ns: 0,
        state_publish_mono_ns: 0,
        compute_ns: 0,
        mac: 0,
        ..*c
    }
}

/// `metrics.json` without the measured compute time and loop latency.
fn metrics_in_plant_time(m: &serde_json::Value) -> serde_json::Value {
    let mut m = m.clone();
    let obj = m.as_object_mut().expect("metrics.json is an object");
    assert!(obj.remove("compute_us").is_some(), "compute_us in metrics");
    assert!(obj.remove("loop_latency_us").is_some(), "loop_latency_us");
    m
}

#[test]
fn two_lockstep_paper_runs_end_at_the_verdict_time_with_the_same_samples_and_metrics() {
    let w = World::new("determinism");
    let a = launch_paper(&w);
    let b = launch_paper(&w);

    // The run ends at the planner's verdict time: the trajectory's end plus `settle_s`.
    let traj = a.run.trajectories.first().expect("a trajectory").msg;
    let paper = workspace_root().join("launch/scenarios/paper.toml");
    let paper: toml::Table = std::fs::read_to_string(paper).unwrap().parse().unwrap();
    let settle_s = paper["settle_s"]
        .as_float()
        .expect("the paper scenario's settle_s");
    let settle_ns = (settle_s * 1e9).round() as u64;
    let verdict_ns = traj.end_ns() + settle_ns;
    let last = a.run.states.last().expect("states").msg;
    assert!(
        last.stamp_ns >= verdict_ns && last.stamp_ns < verdict_ns + 1_000_000,
        "the last state at {} ns, the verdict at {verdict_ns} ns",
        last.stamp_ns
    );

    let (sa, sb) = (&a.run.states, &b.run.states);
    assert_eq!(sa.len(), sb.len(), "joint-state counts");
    for (x, y) in sa.iter().zip(sb) {
        assert_eq!(
            state_in_plant_time(&x.msg),
            state_in_plant_time(&y.msg),
            "joint state {}",
            x.msg.seq
        );
    }
    let (ca, cb) = (&a.run.commands, &b.run.commands);
    assert_eq!(ca.len(), cb.len(), "joint-command counts");
    for (x, y) in ca.iter().zip(cb) {
        assert_eq!(
            command_in_plant_time(&x.msg),
            command_in_plant_time(&y.msg),
            "joint command {}",
            x.msg.seq
        );
    }
    let (pa, pb) = (&a.run.planner_status, &b.run.planner_status);
    assert_eq!(pa.len(), pb.len(), "planner-status counts");
    for (x, y) in pa.iter().zip(pb) {
        assert_eq!(x.msg, y.msg, "planner status {}", x.msg.seq);
    }

    assert_eq!(
        a.metrics["samples"].as_u64(),
        Some(sa.len() as u64),
        "metrics count every recorded state"
    );
    assert_eq!(
        metrics_in_plant_time(&a.metrics),
        metrics_in_plant_time(&b.metrics),
        "metrics.json apart from compute and latency"
    );
}
