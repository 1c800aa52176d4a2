//! Tracking metrics of one run (the paper's Table 1, made precise in
//! `shared/notes/controller.md`, "The paper scenario and its metrics").
//!
//! With the joint error `e_i(t) = q_d,i(t) − q_i(t)`:
//! - `max_error_rad`: `max_{t,i} |e_i(t)|` over the whole log;
//! - `approach_time_s`: the first sample time `t_a` after which every `|e_i(t)| ≤ threshold`
//!   (0.01 rad) for the rest of the run; `None` if the last sample still violates it;
//! - `steady_state_max_error_rad`, `rms_error_rad`: over `t ≥ steady_state_from_s` (1 s), not
//!   from `t_a` (just after `t_a` the error is still close to the threshold by construction);
//! - `ee_max_error_mm`: `max_t ‖p(q_d) − p(q)‖` with `p` the tool position of
//!   [`arm_model::kinematics::fk`];
//! - `torque_rms_nm`: RMS of each joint's commanded torque over the log;
//! - `chattering_nm_per_s`: total variation of each joint's torque, `Σ_k |τ_{k+1} − τ_k|`,
//!   divided by the logged duration;
//! - `torque_oscillation`, `limiter_active_fraction`, `unhealthy`: the limit-cycle check and the
//!   limiter activity of [`crate::health`] per joint, after the approach, and the reasons (if
//!   any) that make a reached goal "reached, unhealthy";
//! - `compute_us`: mean and p99 of the controller's compute time per cycle;
//! - `loop_latency_us`: p50, p99 and max of the state-publish → answering-command latency.
//!
//! Percentiles use the nearest-rank rule on the sorted samples.
//!
//! # Examples
//!
//! ```no_run
//! use arm_analysis::metrics::{compute, MetricOptions, TrackingLog};
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let robot = arm_model::Robot::load("paper6")?;
//! let log = TrackingLog::new(6);
//! let m = compute(&log, &robot, &MetricOptions::default());
//! println!("{}", serde_json::to_string_pretty(&m)?);
//! # Ok(()) }
//! ```

use crate::health::{
    limit_cycle_reason, limiter_active_fraction, limiter_reason, torque_oscillation,
    JointOscillation, OscillationCriteria, MAX_LIMITER_ACTIVE_FRACTION,
};
use arm_model::{JointVector, Robot};
use serde::{Deserialize, Serialize};

/// Capacity of every per-sample joint array (equal to `arm_interfaces::MAX_JOINTS`).
pub const MAX_JOINTS: usize = arm_interfaces::MAX_JOINTS;

/// The samples of one run, one entry per joint state (`t`, `q`, `q_des`, `qd`, `qd_des` and
/// `tau` have the same length; `compute_s` and `loop_latency_s` have one entry per state a
/// command answered, so they may be shorter). Entries of the joint arrays past `n_joints` are
/// ignored.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct TrackingLog {
    /// Number of meaningful joints.
    pub n_joints: usize,
    /// Sample time from the trajectory's start, s.
    pub t: Vec<f64>,
    /// Measured joint positions q, rad.
    pub q: Vec<[f64; MAX_JOINTS]>,
    /// Desired joint positions q_d, rad.
    pub q_des: Vec<[f64; MAX_JOINTS]>,
    /// Measured joint velocities q̇, rad/s.
    pub qd: Vec<[f64; MAX_JOINTS]>,
    /// Desired joint velocities q̇_d, rad/s.
    pub qd_des: Vec<[f64; MAX_JOINTS]>,
    /// Commanded joint torques τ (the command answering the state), N·m.
    pub tau: Vec<[f64; MAX_JOINTS]>,
    /// Per sample, the joints (bit j) whose torque a limiter changed: the answering command's
    /// `limited` bits or'd with the state's. Empty for logs that do not have them (then no
    /// limiter activity is reported).
    #[serde(default)]
    pub limited: Vec<u32>,
    /// Controller compute time of that command, s.
    pub compute_s: Vec<f64>,
    /// State publish → answering command publish, s.
    pub loop_latency_s: Vec<f64>,
    /// Per sample, the loop's count so far of cycles that ran on a held or reused command
    /// because no fresh one came (the state's `stale_ticks`). Empty for logs without it.
    #[serde(default)]
    pub stale_ticks: Vec<u64>,
}

impl TrackingLog {
    /// An empty log for `n_joints` joints.
    pub fn new(n_joints: usize) -> Self {
        TrackingLog {
            n_joints,
            ..Default::default()
        }
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.t.len()
    }

    /// True if the log has no samples.
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }

    /// The joint error `q_d − q` of sample `k`, joint `i`, rad.
    pub fn error(&self, k: usize, i: usize) -> f64 {
        self.q_des[k][i] - self.q[k][i]
    }

    /// The error norm `‖q_d − q‖` of every sample, rad (for overlay plots).
    pub fn error_norm(&self) -> Vec<f64> {
        (0..self.len())
            .map(|k| {
                (0..self.n())
                    .map(|i| self.error(k, i).powi(2))
                    .sum::<f64>()
                    .sqrt()
            })
            .collect()
    }

    fn n(&self) -> usize {
        self.n_joints.min(MAX_JOINTS)
    }
}

/// What [`compute`] needs besides the log and the robot.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MetricOptions {
    /// Control law name, copied into [`Metrics::law`].
    pub law: String,
    /// Threshold of the approach time, rad (0.01).
    pub threshold_rad: f64,
    /// Start of the steady state, s from the trajectory's start (1.0).
    pub steady_state_from_s: f64,
    /// The planner's verdict, if known.
    pub reached: Option<bool>,
}

impl Default for MetricOptions {
    fn default() -> Self {
        MetricOptions {
            law: String::new(),
            threshold_rad: 0.01,
            steady_state_from_s: 1.0,
            reached: None,
        }
    }
}

/// Mean and 99th percentile, µs.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct MeanP99 {
    /// Mean, µs.
    pub mean: f64,
    /// 99th percentile, µs.
    pub p99: f64,
}

/// Median, 99th percentile and maximum, µs.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Percentiles {
    /// Median, µs.
    pub p50: f64,
    /// 99th percentile, µs.
    pub p99: f64,
    /// Maximum, µs.
    pub max: f64,
}

/// The metrics of one run. Per-joint vectors have `joints` entries. A statistic over no
/// samples (e.g. a run shorter than the steady-state start) is 0.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Metrics {
    /// Control law name.
    pub law: String,
    /// Robot name.
    pub robot: String,
    /// Number of joints.
    pub joints: usize,
    /// Number of samples in the log.
    pub samples: usize,
    /// Logged duration (last minus first sample time), s.
    pub duration_s: f64,
    /// `max_{t,i} |e_i(t)|`, rad.
    pub max_error_rad: f64,
    /// `max_t |e_i(t)|` per joint, rad.
    pub max_error_per_joint_rad: Vec<f64>,
    /// First time after which every `|e_i| ≤ threshold` for the rest of the run, s from the
    /// trajectory's start; `None` if never.
    pub approach_time_s: Option<f64>,
    /// The threshold used for `approach_time_s`, rad.
    pub threshold_rad: f64,
    /// `max |e|` over `t ≥ steady_state_from_s` and every joint, rad.
    pub steady_state_max_error_rad: f64,
    /// `max |e_i|` over `t ≥ steady_state_from_s`, per joint, rad.
    pub steady_state_max_error_per_joint_rad: Vec<f64>,
    /// RMS of `e_i` over `t ≥ steady_state_from_s`, per joint, rad.
    pub rms_error_rad: Vec<f64>,
    /// Start of the steady state used above, s.
    pub steady_state_from_s: f64,
    /// `max_t ‖p(q_d) − p(q)‖` of the tool position, mm.
    pub ee_max_error_mm: f64,
    /// RMS of the commanded torque, per joint, N·m.
    pub torque_rms_nm: Vec<f64>,
    /// Total variation of the commanded torque per second, per joint, N·m/s.
    pub chattering_nm_per_s: Vec<f64>,
    /// Controller compute time per cycle, µs.
    pub compute_us: MeanP99,
    /// State publish → answering command publish, µs.
    pub loop_latency_us: Percentiles,
    /// The planner's verdict (goal reached within tolerance), if known.
    pub reached: Option<bool>,
    /// The torque limit-cycle figures per joint, after the approach ([`crate::health`]).
    #[serde(default)]
    pub torque_oscillation: Vec<JointOscillation>,
    /// Per joint, the fraction of the cycles after the approach in which a limiter changed its
    /// torque ([`crate::health`]).
    #[serde(default)]
    pub limiter_active_fraction: Vec<f64>,
    /// Why the run is unhealthy (one line per joint and reason); empty when healthy.
    #[serde(default)]
    pub unhealthy: Vec<String>,
    /// Live changes of the controller during the run (`arm set`, `arm switch`), applied or
    /// refused, in order.
    #[serde(default)]
    pub tuning_events: Vec<crate::events::TuningEvent>,
    /// Cycles the loop ran without a fresh command over the samples ([`StaleCommands`]).
    #[serde(default)]
    pub stale_commands: StaleCommands,
}

/// The cycles a loop ran on a held or reused command because no fresh one came: the
/// controller stalled, or its commands were lost or late. In the summary, since a few such
/// cycles at a bad time show in the tracking error.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct StaleCommands {
    /// Such cycles in all.
    pub cycles: u64,
    /// The longest run of them in a row.
    pub longest_cycles: u64,
    /// Sample time of the longest run's first cycle, from the trajectory's start, s.
    pub longest_at_s: Option<f64>,
    /// Its length in time (its cycles times the mean sample spacing), s.
    pub longest_s: f64,
}

impl StaleCommands {
    /// Counts them in `log` (nothing if it has no `stale_ticks`).
    pub fn of(log: &TrackingLog) -> Self {
        let mut sc = StaleCommands::default();
        let st = &log.stale_ticks;
        let len = st.len().min(log.len());
        if len < 2 {
            return sc;
        }
        let (mut run, mut run_start) = (0u64, 0usize);
        for k in 1..len {
            let d = st[k].saturating_sub(st[k - 1]);
            if d == 0 {
                run = 0;
                continue;
            }
            if run == 0 {
                run_start = k;
            }
            run += d;
            sc.cycles += d;
            if run > sc.longest_cycles {
                sc.longest_cycles = run;
                sc.longest_at_s = Some(log.t[run_start]);
            }
        }
        let spacing = (log.t[len - 1] - log.t[0]) / (len - 1) as f64;
        sc.longest_s = sc.longest_cycles as f64 * spacing;
        sc
    }

    /// One line for the summary: `none`, or how many and the longest run.
    pub fn line(&self) -> String {
        match self.longest_at_s {
            Some(at) if self.cycles > 0 => format!(
                "{} cycle{} on a held command; longest {} in a row ({:.1} ms) from {at:.3} s",
                self.cycles,
                if self.cycles == 1 { "" } else { "s" },
                self.longest_cycles,
                self.longest_s * 1e3
            ),
            _ => "none".into(),
        }
    }
}

impl Metrics {
    /// The verdict in words: `reached`, `reached, unhealthy`, `NOT reached` or `unknown`.
    pub fn verdict(&self) -> &'static str {
        match self.reached {
            Some(true) if self.unhealthy.is_empty() => "reached",
            Some(true) => "reached, unhealthy",
            Some(false) => "NOT reached",
            None => "unknown",
        }
    }
}

/// Computes every metric of `log` (see the module doc) for `robot` (used for the tool position).
pub fn compute(log: &TrackingLog, robot: &Robot, opts: &MetricOptions) -> Metrics {
    let mut m = joint_metrics(log, opts);
    m.robot = robot.name.clone();
    m.ee_max_error_mm = ee_max_error_m(log, robot) * 1e3;
    health(&mut m, log, robot);
    m.stale_commands = StaleCommands::of(log);
    m
}

/// The limit-cycle check and the limiter activity of every joint over the samples after the
/// approach (or after the steady-state start, if that is earlier).
fn health(m: &mut Metrics, log: &TrackingLog, robot: &Robot) {
    let len = log.tau.len().min(log.len());
    // A late approach must not hide what happened before it: the window starts at the
    // steady-state start at the latest.
    let from_s = m
        .approach_time_s
        .map_or(m.steady_state_from_s, |t| t.min(m.steady_state_from_s));
    let Some(start) = log.t[..len].iter().position(|&t| t >= from_s) else {
        return;
    };
    if len < start + 3 {
        return;
    }
    let c = OscillationCriteria::default();
    let n = m.joints.min(robot.n());
    m.torque_oscillation = (0..n)
        .map(|i| {
            let tau: Vec<f64> = log.tau[start..len].iter().map(|t| t[i]).collect();
            torque_oscillation(&log.t[start..len], &tau, robot.joints[i].limits.tau_max, &c)
        })
        .collect();
    m.unhealthy = m
        .torque_oscillation
        .iter()
        .enumerate()
        .filter(|(_, o)| o.unhealthy())
        .map(|(i, o)| limit_cycle_reason(i, o))
        .collect();
    if log.limited.len() >= len {
        m.limiter_active_fraction = limiter_active_fraction(&log.limited[start..len], n);
        let over = m
            .limiter_active_fraction
            .iter()
            .enumerate()
            .filter(|(_, f)| **f > MAX_LIMITER_ACTIVE_FRACTION)
            .map(|(i, f)| limiter_reason(i, *f));
        m.unhealthy.extend(over);
    }
}

/// Every metric except the robot's name and the end-effector error.
fn joint_metrics(log: &TrackingLog, opts: &MetricOptions) -> Metrics {
    let n = log.n();
    let len = log.len();
    let mut m = Metrics {
        law: opts.law.clone(),
        joints: n,
        samples: len,
        threshold_rad: opts.threshold_rad,
        steady_state_from_s: opts.steady_state_from_s,
        reached: opts.reached,
        max_error_per_joint_rad: vec![0.0; n],
        steady_state_max_error_per_joint_rad: vec![0.0; n],
        rms_error_rad: vec![0.0; n],
        torque_rms_nm: vec![0.0; n],
        chattering_nm_per_s: vec![0.0; n],
        ..Default::default()
    };
    if len == 0 {
        return m;
    }
    m.duration_s = log.t[len - 1] - log.t[0];

    let mut ss_sq = vec![0.0; n];
    let mut ss_count = 0usize;
    let mut last_violation: Option<usize> = None;
    for k in 0..len {
        let steady = log.t[k] >= opts.steady_state_from_s;
        if steady {
            ss_count += 1;
        }
        for (i, sq) in ss_sq.iter_mut().enumerate() {
            let e = log.error(k, i).abs();
            m.max_error_per_joint_rad[i] = m.max_error_per_joint_rad[i].max(e);
            if e > opts.threshold_rad || !e.is_finite() {
                last_violation = Some(k);
            }
            if steady {
                let ss = &mut m.steady_state_max_error_per_joint_rad[i];
                *ss = ss.max(e);
                *sq += e * e;
            }
        }
    }
    m.max_error_rad = m.max_error_per_joint_rad.iter().fold(0.0, |a, &b| a.max(b));
    m.steady_state_max_error_rad = m
        .steady_state_max_error_per_joint_rad
        .iter()
        .fold(0.0, |a, &b| a.max(b));
    if ss_count > 0 {
        for (rms, sq) in m.rms_error_rad.iter_mut().zip(&ss_sq) {
            *rms = (sq / ss_count as f64).sqrt();
        }
    }
    m.approach_time_s = match last_violation {
        None => Some(log.t[0]),
        Some(k) if k + 1 < len => Some(log.t[k + 1]),
        Some(_) => None,
    };

    let tau_len = log.tau.len().min(len);
    if tau_len > 0 {
        for i in 0..n {
            let sq: f64 = log.tau[..tau_len].iter().map(|t| t[i] * t[i]).sum();
            m.torque_rms_nm[i] = (sq / tau_len as f64).sqrt();
            if m.duration_s > 0.0 {
                let tv: f64 = log.tau[..tau_len]
                    .windows(2)
                    .map(|w| (w[1][i] - w[0][i]).abs())
                    .sum();
                m.chattering_nm_per_s[i] = tv / m.duration_s;
            }
        }
    }

    let compute_us: Vec<f64> = log.compute_s.iter().map(|s| s * 1e6).collect();
    m.compute_us = MeanP99 {
        mean: mean(&compute_us),
        p99: percentile(&compute_us, 0.99),
    };
    let latency_us: Vec<f64> = log.loop_latency_s.iter().map(|s| s * 1e6).collect();
    m.loop_latency_us = Percentiles {
        p50: percentile(&latency_us, 0.5),
        p99: percentile(&latency_us, 0.99),
        max: latency_us.iter().copied().fold(0.0, f64::max),
    };
    m
}

/// `max_t ‖p(q_d) − p(q)‖` of the tool position, m.
fn ee_max_error_m(log: &TrackingLog, robot: &Robot) -> f64 {
    let n = log.n().min(robot.n());
    let vector = |a: &[f64; MAX_JOINTS]| {
        let mut v = JointVector::zeros();
        for i in 0..n {
            v[i] = a[i];
        }
        v
    };
    let mut max = 0.0f64;
    for k in 0..log.len() {
        let p = arm_model::kinematics::fk(robot, &vector(&log.q[k]))
            .translation
            .vector;
        let p_des = arm_model::kinematics::fk(robot, &vector(&log.q_des[k]))
            .translation
            .vector;
        max = max.max((p_des - p).norm());
    }
    max
}

/// Arithmetic mean (0 for no samples).
pub fn mean(values: &[f64]) -> f64 {
    if values.is_empty() {
        0.0
    } else {
        values.iter().sum::<f64>() / values.len() as f64
    }
}

/// Nearest-rank percentile `p` in (0, 1] (0 for no samples).
pub fn percentile(values: &[f64], p: f64) -> f64 {
    if values.is_empty() {
        return 0.0;
    }
    let mut sorted = values.to_vec();
    sorted.sort_unstable_by(|a, b| a.total_cmp(b));
    let rank = (p * sorted.len() as f64).ceil() as usize;
    sorted[rank.clamp(1, sorted.len()) - 1]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 2-joint log at 1 kHz over `duration` s where joint `i`'s error is `err(t, i)` and its
    /// torque `tau(t, i)`.
    fn synthetic(
        duration: f64,
        err: impl Fn(f64, usize) -> f64,
        tau: impl Fn(f64, usize) -> f64,
    ) -> TrackingLog {
        let mut log = TrackingLog::new(2);
        let steps = (duration * 1000.0).round() as usize;
        for k in 0..=steps {
            let t = k as f64 * 1e-3;
            let mut q = [0.0; MAX_JOINTS];
            let mut q_des = [0.0; MAX_JOINTS];
            let mut torque = [0.0; MAX_JOINTS];
            for i in 0..2 {
                q_des[i] = (t + i as f64).sin();
                q[i] = q_des[i] - err(t, i);
                torque[i] = tau(t, i);
            }
            // Garbage past n_joints must be ignored.
            q[5] = 100.0;
            log.t.push(t);
            log.q.push(q);
            log.q_des.push(q_des);
            log.qd.push([0.0; MAX_JOINTS]);
            log.qd_des.push([0.0; MAX_JOINTS]);
            log.tau.push(torque);
            log.compute_s.push(1e-6 * (1 + k % 100) as f64);
            log.loop_latency_s.push(1e-5);
        }
        log
    }

    #[test]
    fn cycles_on_a_held_command_are_counted_with_the_longest_run_and_its_time() {
        let mut log = synthetic(1.0, |_, _| 0.0, |_, _| 0.0);
        // One stale cycle at 0.2 s, then six in a row from 0.5 s.
        let mut count = 0u64;
        log.stale_ticks = (0..log.len())
            .map(|k| {
                if k == 200 || (500..506).contains(&k) {
                    count += 1;
                }
                count
            })
            .collect();
        let sc = StaleCommands::of(&log);
        assert_eq!((sc.cycles, sc.longest_cycles), (7, 6));
        assert_eq!(sc.longest_at_s, Some(0.5));
        assert!((sc.longest_s - 6e-3).abs() < 1e-12, "{}", sc.longest_s);
        assert_eq!(
            sc.line(),
            "7 cycles on a held command; longest 6 in a row (6.0 ms) from 0.500 s"
        );
        // A run that always had a fresh command, or a log without the counter, has none.
        log.stale_ticks = vec![3; log.len()];
        assert_eq!(StaleCommands::of(&log), StaleCommands::default());
        log.stale_ticks.clear();
        assert_eq!(StaleCommands::of(&log).line(), "none");
    }

    #[test]
    fn approach_time_is_the_first_time_after_which_every_error_stays_under_the_threshold() {
        // Joint 0 decays as 0.1 e^{-20 t}: under 0.01 from t = ln(10)/20 = 0.1151 s; joint 1
        // has a blip of 0.02 at t = 0.05 s and is small otherwise.
        let log = synthetic(
            2.0,
            |t, i| match i {
                0 => 0.1 * (-20.0 * t).exp(),
                _ if (t - 0.05).abs() < 1e-9 => -0.02,
                _ => 0.001,
            },
            |_, _| 0.0,
        );
        let sut = joint_metrics(&log, &MetricOptions::default());
        let t_a = sut.approach_time_s.unwrap();
        assert!((t_a - 0.116).abs() < 1e-9, "t_a = {t_a}");
        assert!((sut.max_error_rad - 0.1).abs() < 1e-12);
        assert_eq!(sut.max_error_per_joint_rad.len(), 2);
    }

    #[test]
    fn a_run_that_ends_over_the_threshold_never_approaches() {
        let log = synthetic(1.5, |t, _| if t > 1.4 { 0.05 } else { 0.0 }, |_, _| 0.0);
        let sut = joint_metrics(&log, &MetricOptions::default());
        assert_eq!(sut.approach_time_s, None);
        let log = synthetic(1.5, |_, _| 0.0, |_, _| 0.0);
        assert_eq!(
            joint_metrics(&log, &MetricOptions::default()).approach_time_s,
            Some(0.0)
        );
    }

    #[test]
    fn steady_state_max_and_rms_count_only_samples_from_one_second() {
        // A large error before 1 s, then a sinusoid of amplitude 2 mrad on joint 1 (RMS
        // 2/√2 mrad over whole periods) and a constant 1 mrad on joint 0.
        let log = synthetic(
            3.0,
            |t, i| {
                if t < 1.0 {
                    0.3
                } else if i == 0 {
                    0.001
                } else {
                    0.002 * (2.0 * std::f64::consts::PI * 10.0 * t).sin()
                }
            },
            |_, _| 0.0,
        );
        let sut = joint_metrics(&log, &MetricOptions::default());
        assert!((sut.max_error_rad - 0.3).abs() < 1e-12);
        assert!((sut.steady_state_max_error_rad - 0.002).abs() < 1e-9);
        assert!((sut.steady_state_max_error_per_joint_rad[0] - 0.001).abs() < 1e-12);
        assert!((sut.rms_error_rad[0] - 0.001).abs() < 1e-12);
        let rms1 = sut.rms_error_rad[1];
        assert!((rms1 - 0.002 / 2f64.sqrt()).abs() < 2e-6, "rms = {rms1}");
    }

    #[test]
    fn chattering_is_the_total_variation_of_torque_per_second() {
        // Joint 0: a square wave of ±1 N·m toggling every 10 ms (100 steps of 2 N·m per
        // second); joint 1: a smooth ramp from 0 to 4 N·m over 2 s (variation 2 N·m/s).
        let log = synthetic(
            2.0,
            |_, _| 0.0,
            |t, i| {
                if i == 0 {
                    if ((t * 1000.0).round() as i64 / 10) % 2 == 0 {
                        1.0
                    } else {
                        -1.0
                    }
                } else {
                    2.0 * t
                }
            },
        );
        let sut = joint_metrics(&log, &MetricOptions::default());
        assert!((sut.chattering_nm_per_s[0] - 200.0).abs() < 1e-9, "{sut:?}");
        assert!((sut.chattering_nm_per_s[1] - 2.0).abs() < 1e-9);
        assert!((sut.torque_rms_nm[0] - 1.0).abs() < 1e-12);
        let ramp_rms = (4.0f64 * 4.0 / 3.0).sqrt(); // RMS of 2t over [0, 2]
        assert!((sut.torque_rms_nm[1] - ramp_rms).abs() < 1e-2);
    }

    #[test]
    fn compute_and_latency_statistics_use_nearest_rank_percentiles() {
        let log = synthetic(0.999, |_, _| 0.0, |_, _| 0.0);
        let sut = joint_metrics(&log, &MetricOptions::default());
        // compute_s cycles 1..=100 µs exactly ten times over 1000 samples.
        assert!((sut.compute_us.mean - 50.5).abs() < 1e-9);
        assert!((sut.compute_us.p99 - 99.0).abs() < 1e-9);
        assert!((sut.loop_latency_us.p50 - 10.0).abs() < 1e-9);
        assert!((sut.loop_latency_us.max - 10.0).abs() < 1e-9);
        assert_eq!(percentile(&[3.0, 1.0, 2.0], 0.5), 2.0);
        assert_eq!(percentile(&[], 0.5), 0.0);
    }

    #[test]
    fn an_empty_log_gives_zeros_and_no_approach_time() {
        let sut = joint_metrics(&TrackingLog::new(3), &MetricOptions::default());
        assert_eq!(sut.joints, 3);
        assert_eq!(sut.samples, 0);
        assert_eq!(sut.approach_time_s, None);
        assert_eq!(sut.rms_error_rad, vec![0.0; 3]);
    }

    #[test]
    fn end_effector_error_is_the_tool_distance_from_forward_kinematics() {
        // planar2: links of 0.5 m and 0.4 m in a plane, no tool offset. Stretched out, an error
        // δ on the shoulder moves the tool 2 · 0.9 m · sin(δ/2) along the chord.
        let robot = Robot::builtin("planar2").unwrap();
        let mut log = synthetic(0.5, |t, i| if i == 0 { 0.2 * t } else { 0.0 }, |_, _| 0.0);
        for k in 0..log.len() {
            log.q_des[k][1] = 0.0;
            log.q[k][1] = 0.0;
            log.q[k][0] = log.q_des[k][0] - 0.2 * log.t[k];
        }
        let sut = compute(&log, &robot, &MetricOptions::default());
        let expected_mm = 2.0 * 900.0 * (0.1f64 / 2.0).sin(); // δ = 0.2 rad/s · 0.5 s
        assert!(
            (sut.ee_max_error_mm - expected_mm).abs() < 1e-6,
            "{} vs {expected_mm}",
            sut.ee_max_error_mm
        );
        assert_eq!(sut.robot, "planar2");
    }

    #[test]
    fn metrics_survive_a_json_round_trip() {
        let log = synthetic(1.2, |t, _| 0.01 * t, |t, _| t);
        let m = joint_metrics(
            &log,
            &MetricOptions {
                law: "rbf".into(),
                reached: Some(true),
                ..Default::default()
            },
        );
        let json = serde_json::to_string(&m).unwrap();
        let back: Metrics = serde_json::from_str(&json).unwrap();
        assert_eq!(back, m);
        assert!(json.contains("\"law\":\"rbf\""));
    }
}
