//! The report of one run: metrics and figures from its recording.
//!
//! Stages of [`report_run`]: read `RUN_DIR/recording.mcap` ([`crate::mcap_read`]) → rebuild the
//! [`TrackingLog`] ([`tracking_log`]: time from the trajectory's start, q_d/q̇_d sampled from
//! the recorded [`Trajectory`] at each state's stamp, τ and compute time from the command that
//! answers each state) → [`metrics::compute`] → write `metrics.json` and the figures:
//!
//! | file | content (paper figure) |
//! |---|---|
//! | `joint_angles.png` | desired vs actual angle per joint (Figs. 7–8) |
//! | `tracking_error.png` | tracking error per joint |
//! | `end_effector.png` | end-effector x, y, z desired vs actual (Fig. 12) |
//! | `planned.png` | planned position, velocity, acceleration per joint (Figs. 9–11) |
//! | `torque.png` | commanded torque per joint |
//!
//! # Examples
//!
//! ```no_run
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let robot = arm_model::Robot::load("paper6")?;
//! let m = arm_analysis::report::report_run(std::path::Path::new("runs/latest"), &robot)?;
//! print!("{}", arm_analysis::report::format_metrics(&m));
//! # Ok(()) }
//! ```

use crate::mcap_read::{read_run, Run, RunReadError};
use crate::metrics::{self, MetricOptions, Metrics, TrackingLog, MAX_JOINTS};
use crate::plot::{plot_panels, Panel, PlotError, Series};
use arm_interfaces::{clock, ControlLaw, JointCommand, PlannerPhase, Trajectory};
use arm_model::{JointVector, Robot};
use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The recording's file name in a run directory.
pub const RECORDING: &str = "recording.mcap";
/// The metrics' file name in a run directory.
pub const METRICS: &str = "metrics.json";

/// Why a run could not be reported on.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ReportError {
    /// The recording could not be read.
    #[error(transparent)]
    Read(#[from] RunReadError),
    /// The recording holds no trajectory, so there is nothing to track against.
    #[error("'{0}': the recording holds no trajectory (did the planner run?)")]
    NoTrajectory(PathBuf),
    /// The recording holds no joint state on or after the trajectory's start.
    #[error("'{0}': the recording holds no joint state during the trajectory")]
    NoStates(PathBuf),
    /// The robot has a different number of joints than the recording.
    #[error("robot '{robot}' has {robot_joints} joints but the recording has {recorded}")]
    JointMismatch {
        /// The robot's name.
        robot: String,
        /// Its joints.
        robot_joints: usize,
        /// Joints in the recorded states.
        recorded: usize,
    },
    /// An output file could not be written.
    #[error("cannot write '{path}': {reason}")]
    Write {
        /// The path.
        path: PathBuf,
        /// The reason.
        reason: String,
    },
    /// A figure could not be drawn.
    #[error(transparent)]
    Plot(#[from] PlotError),
}

/// A recording turned into what the metrics and figures need.
#[derive(Debug, Clone)]
pub struct Tracking {
    /// The per-state log (t from the trajectory's start).
    pub log: TrackingLog,
    /// The trajectory tracked (the last one recorded).
    pub trajectory: Trajectory,
    /// The law, from the commands (`None` if no command was recorded).
    pub law: Option<ControlLaw>,
    /// The planner's final verdict, if recorded.
    pub reached: Option<bool>,
    /// True if the recording ended cleanly (footer written).
    pub complete: bool,
    /// Trajectories recorded (more than one: a re-plan; the last is used).
    pub trajectories: usize,
    /// Live changes of the controller (`arm set`, `arm switch`), times from the trajectory's
    /// start.
    pub events: Vec<crate::events::TuningEvent>,
}

/// Rebuilds the [`TrackingLog`] of a recording: every state stamped on or after the last
/// trajectory's start, with q_d and q̇_d sampled from it at the state's stamp, τ from the
/// command answering the state (the previous command's τ if none did: the plant holds it), the
/// limiter bits of that command and of the state, and
/// compute time and latency (state publish → command publish) from that command. States
/// published before the trajectory was recorded (the lockstep start waits for the plan) add no
/// latency sample.
pub fn tracking_log(run: &Run, origin: &Path) -> Result<Tracking, ReportError> {
    let last = run
        .trajectories
        .last()
        .ok_or_else(|| ReportError::NoTrajectory(origin.to_path_buf()))?;
    let trajectory = last.msg;
    // A state published before the plan arrived waited for it (lockstep start): its latency
    // measures the planner's start-up, not the loop.
    let plan_received_ns = last.log_time_ns;
    let answers: HashMap<u64, &JointCommand> = run
        .commands
        .iter()
        .map(|c| (c.msg.state_seq, &c.msg))
        .collect();
    let n = run
        .states
        .first()
        .map(|s| s.msg.n())
        .unwrap_or(trajectory.n());
    let mut log = TrackingLog::new(n);
    let mut tau = [0.0; MAX_JOINTS];
    let mut cmd_limited = 0u32;
    for s in &run.states {
        let state = &s.msg;
        if state.stamp_ns < trajectory.start_ns {
            continue;
        }
        let sp = trajectory.sample(state.stamp_ns);
        if let Some(cmd) = answers.get(&state.seq) {
            tau = cmd.tau;
            cmd_limited = cmd.limited;
            log.compute_s.push(clock::ns_to_s(cmd.compute_ns));
            if state.publish_mono_ns >= plan_received_ns {
                log.loop_latency_s.push(clock::ns_to_s(
                    cmd.publish_mono_ns.saturating_sub(state.publish_mono_ns),
                ));
            }
        }
        log.t
            .push(clock::ns_to_s(state.stamp_ns - trajectory.start_ns));
        log.q.push(state.q);
        log.qd.push(state.qd);
        log.q_des.push(sp.q);
        log.qd_des.push(sp.qd);
        log.tau.push(tau);
        log.limited.push(cmd_limited | state.limited);
        log.stale_ticks.push(state.stale_ticks);
    }
    if log.is_empty() {
        return Err(ReportError::NoStates(origin.to_path_buf()));
    }
    let law = run
        .commands
        .last()
        .and_then(|c| ControlLaw::from_u32(c.msg.law));
    let reached = run
        .planner_status
        .iter()
        .rev()
        .find_map(|s| match s.msg.phase() {
            Some(PlannerPhase::Reached) => Some(true),
            Some(PlannerPhase::NotReached) | Some(PlannerPhase::Failed) => Some(false),
            _ => None,
        });
    Ok(Tracking {
        log,
        trajectory,
        law,
        reached,
        complete: run.complete,
        trajectories: run.trajectories.len(),
        events: crate::events::tuning_events(run, trajectory.start_ns),
    })
}

/// Reads `run_dir/recording.mcap` and rebuilds its [`Tracking`].
pub fn load_tracking(run_dir: &Path) -> Result<Tracking, ReportError> {
    let path = run_dir.join(RECORDING);
    let run = read_run(&path)?;
    tracking_log(&run, &path)
}

/// The metrics of a rebuilt recording.
pub fn metrics_of(tracking: &Tracking, robot: &Robot) -> Result<Metrics, ReportError> {
    if robot.n() != tracking.log.n_joints {
        return Err(ReportError::JointMismatch {
            robot: robot.name.clone(),
            robot_joints: robot.n(),
            recorded: tracking.log.n_joints,
        });
    }
    let opts = MetricOptions {
        law: tracking.law.map(|l| l.name()).unwrap_or("unknown").into(),
        reached: tracking.reached,
        ..MetricOptions::default()
    };
    let mut m = metrics::compute(&tracking.log, robot, &opts);
    m.tuning_events = tracking.events.clone();
    Ok(m)
}

/// Reports on `run_dir` (see the module doc): reads the recording, computes the metrics
/// for `robot` (the true robot, for the end-effector position), writes `metrics.json` and the
/// figures into `run_dir`, and returns the metrics.
pub fn report_run(run_dir: &Path, robot: &Robot) -> Result<Metrics, ReportError> {
    let tracking = load_tracking(run_dir)?;
    let m = metrics_of(&tracking, robot)?;
    let json = serde_json::to_string_pretty(&m).expect("metrics serialise");
    let path = run_dir.join(METRICS);
    std::fs::write(&path, json + "\n").map_err(|e| ReportError::Write {
        path,
        reason: e.to_string(),
    })?;
    write_figures(run_dir, &tracking, robot)?;
    Ok(m)
}

fn joint_name(robot: &Robot, i: usize) -> String {
    match robot.joints.get(i) {
        Some(j) if !j.name.is_empty() => format!("joint {} ({})", i + 1, j.name),
        _ => format!("joint {}", i + 1),
    }
}

fn column(rows: &[[f64; MAX_JOINTS]], i: usize) -> Vec<f64> {
    rows.iter().map(|r| r[i]).collect()
}

fn series(label: &str, t: &[f64], y: Vec<f64>) -> Series {
    Series {
        label: label.into(),
        t: t.to_vec(),
        y,
    }
}

/// Writes the five figures of the module doc into `dir`; returns their paths.
pub fn write_figures(
    dir: &Path,
    tracking: &Tracking,
    robot: &Robot,
) -> Result<Vec<PathBuf>, ReportError> {
    let log = &tracking.log;
    let n = log.n_joints.min(robot.n());
    let t = &log.t;
    let law = tracking.law.map(|l| l.name()).unwrap_or("unknown");
    let mut files = Vec::new();
    let mut figure = |name: &str, title: String, panels: Vec<Panel>| -> Result<(), ReportError> {
        let path = dir.join(name);
        plot_panels(&path, &title, "time from trajectory start (s)", &panels)?;
        files.push(path);
        Ok(())
    };

    let angles = (0..n)
        .map(|i| Panel {
            title: joint_name(robot, i),
            y_label: "angle (rad)".into(),
            series: vec![
                series("desired q_d", t, column(&log.q_des, i)),
                series("actual q", t, column(&log.q, i)),
            ],
        })
        .collect();
    figure(
        "joint_angles.png",
        format!("joint angle tracking: {} with {law}", robot.name),
        angles,
    )?;

    let errors = (0..n)
        .map(|i| Panel {
            title: joint_name(robot, i),
            y_label: "error q_d - q (rad)".into(),
            series: vec![series(
                "e",
                t,
                (0..log.len()).map(|k| log.error(k, i)).collect(),
            )],
        })
        .collect();
    figure(
        "tracking_error.png",
        format!("tracking error: {} with {law}", robot.name),
        errors,
    )?;

    let vector = |a: &[f64; MAX_JOINTS]| {
        let mut v = JointVector::zeros();
        v.as_mut_slice()[..n].copy_from_slice(&a[..n]);
        v
    };
    let tool = |rows: &[[f64; MAX_JOINTS]]| -> Vec<[f64; 3]> {
        rows.iter()
            .map(|q| {
                let p = arm_model::kinematics::fk(robot, &vector(q))
                    .translation
                    .vector;
                [p.x * 1e3, p.y * 1e3, p.z * 1e3]
            })
            .collect()
    };
    let (p_des, p) = (tool(&log.q_des), tool(&log.q));
    let ee = ["x", "y", "z"]
        .iter()
        .enumerate()
        .map(|(a, axis)| Panel {
            title: format!("end effector {axis}"),
            y_label: format!("{axis} (mm)"),
            series: vec![
                series("desired", t, p_des.iter().map(|v| v[a]).collect()),
                series("actual", t, p.iter().map(|v| v[a]).collect()),
            ],
        })
        .collect();
    figure(
        "end_effector.png",
        format!(
            "end-effector position (base frame): {} with {law}",
            robot.name
        ),
        ee,
    )?;

    // The plan itself, sampled every millisecond over its duration.
    let traj = &tracking.trajectory;
    let steps = (traj.duration_s() / 1e-3).ceil() as usize;
    let tp: Vec<f64> = (0..=steps).map(|k| k as f64 * 1e-3).collect();
    let samples: Vec<_> = tp.iter().map(|&s| traj.sample_at(s)).collect();
    let quantity = |title: &str, unit: &str, pick: &dyn Fn(usize, usize) -> f64| Panel {
        title: title.into(),
        y_label: unit.into(),
        series: (0..n)
            .map(|i| {
                series(
                    &format!("joint {}", i + 1),
                    &tp,
                    (0..samples.len()).map(|k| pick(k, i)).collect(),
                )
            })
            .collect(),
    };
    let planned = vec![
        quantity("planned position", "angle (rad)", &|k, i| samples[k].q[i]),
        quantity("planned velocity", "velocity (rad/s)", &|k, i| {
            samples[k].qd[i]
        }),
        quantity("planned acceleration", "acceleration (rad/s²)", &|k, i| {
            samples[k].qdd[i]
        }),
    ];
    figure(
        "planned.png",
        format!("planned trajectory ({} segments)", traj.segments()),
        planned,
    )?;

    let torque = (0..n)
        .map(|i| Panel {
            title: joint_name(robot, i),
            y_label: "torque (N·m)".into(),
            series: vec![series("commanded τ", t, column(&log.tau, i))],
        })
        .collect();
    figure(
        "torque.png",
        format!("commanded joint torque: {} with {law}", robot.name),
        torque,
    )?;
    Ok(files)
}

fn per_joint(v: &[f64], scale: f64, digits: usize) -> String {
    v.iter()
        .map(|x| format!("{:.*}", digits, x * scale))
        .collect::<Vec<_>>()
        .join("  ")
}

/// The metrics as a human-readable table (what `arm report` prints).
pub fn format_metrics(m: &Metrics) -> String {
    let mut s = String::new();
    let approach = m
        .approach_time_s
        .map(|t| format!("{t:.3} s"))
        .unwrap_or_else(|| "never".into());
    let mut reached = m.verdict().to_string();
    for why in &m.unhealthy {
        reached.push_str(&format!("\n{:<24} {why}", ""));
    }
    let limiters = if m.limiter_active_fraction.is_empty() {
        "not recorded".to_string()
    } else {
        per_joint(&m.limiter_active_fraction, 100.0, 1)
    };
    let rows: [(&str, String); 15] = [
        ("law", m.law.clone()),
        ("robot", format!("{} ({} joints)", m.robot, m.joints)),
        ("samples", format!("{} over {:.3} s", m.samples, m.duration_s)),
        ("max |e|", format!("{:.5} rad", m.max_error_rad)),
        (
            "approach time",
            format!("{approach} (|e_i| <= {} rad from then on)", m.threshold_rad),
        ),
        (
            "steady-state max |e|",
            format!(
                "{:.3} mrad (t >= {} s)",
                m.steady_state_max_error_rad * 1e3,
                m.steady_state_from_s
            ),
        ),
        ("  per joint (mrad)", per_joint(&m.steady_state_max_error_per_joint_rad, 1e3, 3)),
        ("RMS error (mrad)", per_joint(&m.rms_error_rad, 1e3, 3)),
        ("end-effector max error", format!("{:.3} mm", m.ee_max_error_mm)),
        ("torque RMS (N·m)", per_joint(&m.torque_rms_nm, 1.0, 2)),
        ("chattering (N·m/s)", per_joint(&m.chattering_nm_per_s, 1.0, 1)),
        ("limiters active (%)", limiters),
        ("stale commands", m.stale_commands.line()),
        (
            "compute / latency",
            format!(
                "compute mean {:.2} µs, p99 {:.2} µs; latency p50 {:.1} µs, p99 {:.1} µs, max {:.1} µs",
                m.compute_us.mean,
                m.compute_us.p99,
                m.loop_latency_us.p50,
                m.loop_latency_us.p99,
                m.loop_latency_us.max
            ),
        ),
        ("verdict", reached),
    ];
    for (k, v) in rows {
        let _ = writeln!(s, "{k:<24} {v}");
    }
    // Live changes (`arm set`, `arm switch`), one line each, after the verdict.
    for (i, e) in m.tuning_events.iter().enumerate() {
        let k = if i == 0 { "live changes" } else { "" };
        let _ = writeln!(s, "{k:<24} {}", e.line());
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::record::RunWriter;
    use arm_interfaces::{JointState, PlannerStatus};

    /// A 2-joint run on planar2: a 1 s ramp trajectory starting at 10 ms, states every 1 ms
    /// from 0 to 1.2 s, the actual position lagging by 1 mrad, commands answering every state
    /// but the last.
    fn write_fake_run(dir: &Path) {
        let mut w = RunWriter::create(&dir.join(RECORDING)).unwrap();
        let mut traj = Trajectory::empty(2);
        traj.id = 1;
        traj.start_ns = 10_000_000;
        traj.n_segments = 1;
        traj.durations[0] = 1.0;
        traj.coeffs[0][0] = [0.0, 0.5, 0.0, 0.0, 0.0, 0.0];
        traj.coeffs[0][1] = [0.2, 0.0, 0.0, 0.0, 0.0, 0.0];
        w.write(&traj, 1).unwrap();
        for k in 0..=1200u64 {
            let mut s = JointState::zeroed(2);
            s.seq = k;
            s.stamp_ns = k * 1_000_000;
            s.publish_mono_ns = 1_000_000 + k * 20_000;
            let sp = traj.sample(s.stamp_ns);
            s.q[0] = sp.q[0] - 0.001;
            s.q[1] = sp.q[1];
            w.write(&s, 0).unwrap();
            if k < 1200 {
                let mut c = JointCommand::zeroed(2, ControlLaw::Pd);
                c.seq = k;
                c.state_seq = k;
                c.publish_mono_ns = s.publish_mono_ns + 5_000;
                c.compute_ns = 2_000;
                c.tau[0] = 1.0;
                w.write(&c, 0).unwrap();
            }
        }
        let mut st = PlannerStatus::new(2);
        st.phase = PlannerPhase::Reached as u32;
        w.write(&st, 2).unwrap();
        w.finish().unwrap();
    }

    #[test]
    fn the_tracking_log_starts_at_the_trajectory_and_samples_it_at_each_state() {
        let dir = tempfile::tempdir().unwrap();
        write_fake_run(dir.path());
        let sut = load_tracking(dir.path()).unwrap();
        // States at 0..9 ms precede the start and are left out.
        assert_eq!(sut.log.len(), 1191);
        assert_eq!(sut.log.t[0], 0.0);
        assert!((sut.log.t[1190] - 1.19).abs() < 1e-12);
        assert!((sut.log.q_des[500][0] - 0.25).abs() < 1e-12);
        assert!((sut.log.qd_des[500][0] - 0.5).abs() < 1e-12);
        // The last state had no answer: it keeps the previous torque, adds no compute time.
        assert_eq!(sut.log.tau[1190][0], 1.0);
        assert_eq!(sut.log.compute_s.len(), 1190);
        assert!((sut.log.loop_latency_s[0] - 5e-6).abs() < 1e-15);
        assert_eq!(sut.law, Some(ControlLaw::Pd));
        assert_eq!(sut.reached, Some(true));
        assert!(sut.complete);
    }

    #[test]
    fn a_report_writes_metrics_json_and_every_figure() {
        let dir = tempfile::tempdir().unwrap();
        write_fake_run(dir.path());
        let robot = Robot::builtin("planar2").unwrap();
        let m = report_run(dir.path(), &robot).unwrap();
        assert!((m.max_error_rad - 0.001).abs() < 1e-9);
        assert_eq!(m.approach_time_s, Some(0.0));
        assert_eq!(m.law, "pd");
        assert_eq!(m.reached, Some(true));
        assert!((m.compute_us.mean - 2.0).abs() < 1e-9);
        let back: Metrics =
            serde_json::from_str(&std::fs::read_to_string(dir.path().join(METRICS)).unwrap())
                .unwrap();
        assert_eq!(back, m);
        for f in [
            "joint_angles.png",
            "tracking_error.png",
            "end_effector.png",
            "planned.png",
            "torque.png",
        ] {
            let bytes = std::fs::read(dir.path().join(f)).unwrap();
            assert_eq!(&bytes[1..4], b"PNG", "{f}");
        }
        let table = format_metrics(&m);
        assert!(table.contains("approach time"), "{table}");
        assert!(table.contains("reached"), "{table}");
    }

    #[test]
    fn a_robot_with_another_joint_count_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        write_fake_run(dir.path());
        let robot = Robot::builtin("arm3").unwrap();
        let err = report_run(dir.path(), &robot).unwrap_err();
        assert!(matches!(err, ReportError::JointMismatch { .. }), "{err}");
    }

    #[test]
    fn a_recording_without_a_trajectory_is_refused_with_its_path() {
        let dir = tempfile::tempdir().unwrap();
        let w = RunWriter::create(&dir.path().join(RECORDING)).unwrap();
        w.finish().unwrap();
        let err = load_tracking(dir.path()).unwrap_err();
        assert!(matches!(err, ReportError::NoTrajectory(_)));
        assert!(err.to_string().contains(RECORDING), "{err}");
    }
}
