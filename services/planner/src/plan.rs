//! Planning: from the nodes of a [`Task`] to a multi-segment quintic [`Trajectory`] that
//! respects every joint's velocity and acceleration limits, and a [`PlanReport`] saying how.
//!
//! Stages:
//! 1. Durations: the task's, or for a segment without one the shortest rest-to-rest quintic
//!    within the limits (`T = max_j max(15/8 · |Δq_j| / q̇max_j, √(10/√3 · |Δq_j| / q̈max_j))`,
//!    at least [`MIN_AUTO_DURATION_S`]).
//! 2. Interior velocities and accelerations by the task's [`InteriorRule`]
//!    (see [`crate::quintic`]), then one quintic per segment and joint (eq. 14).
//! 3. Stretching: every segment whose exact peak |q̇| or |q̈| exceeds a limit is stretched by
//!    the ratio that would fix it alone (`max(q̇/q̇max, √(q̈/q̈max))`), and stage 2 repeats. After
//!    [`MAX_STRETCH_ROUNDS`] rounds every duration is scaled by the remaining worst ratio, which
//!    is exact (both rules are time-scale equivariant), so stretching always ends. Durations
//!    only ever grow.
//! 4. The path between nodes is checked against the position limits (a quintic can overshoot).

use crate::quintic::{self, InteriorRule, NodeSolver, NodeState};
use crate::task::{check_limits, Task, TaskLoadError};
use arm_interfaces::{Trajectory, MAX_JOINTS, MAX_SEGMENTS};
use arm_model::JointVector;
use std::fmt;

/// Shortest duration given to a segment whose duration comes from the limits, s.
pub const MIN_AUTO_DURATION_S: f64 = 0.05;
/// Rounds of per-segment stretching before the uniform fallback.
pub const MAX_STRETCH_ROUNDS: usize = 30;
/// Relative margin added when stretching, so the peaks end just inside the limits.
pub const STRETCH_MARGIN: f64 = 1e-6;

/// Why a plan could not be made. Node, segment and joint numbers count from 1.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum PlanError {
    /// More segments than the trajectory holds (e.g. after prepending the start segment).
    #[error("{segments} segments, more than the trajectory capacity of {max}")]
    TooManySegments {
        /// Segments asked for.
        segments: usize,
        /// [`MAX_SEGMENTS`].
        max: usize,
    },
    /// The measured start (for a prepended segment) is invalid.
    #[error("start state: {0}")]
    BadStart(TaskLoadError),
    /// The measured start has a non-finite joint value.
    #[error("start state: joint {joint} is {value} (must be finite)")]
    NonFiniteStart {
        /// 1-based joint number.
        joint: usize,
        /// The value.
        value: f64,
    },
    /// The path between two nodes leaves a joint's position range.
    #[error("segment {segment} (node {from} → node {to}): joint {joint} reaches {value_deg:.4}° ({value:.6} rad), outside its limits [{min_deg:.4}°, {max_deg:.4}°]; add a node or change the durations")]
    PathOutsideLimits {
        /// 1-based segment number.
        segment: usize,
        /// Node it starts at (0: the measured start).
        from: usize,
        /// Node it ends at.
        to: usize,
        /// 1-based joint number.
        joint: usize,
        /// The extreme position, rad.
        value: f64,
        /// The extreme position, degrees.
        value_deg: f64,
        /// Lower limit, degrees.
        min_deg: f64,
        /// Upper limit, degrees.
        max_deg: f64,
    },
    /// A joint's velocity or acceleration limit is not positive: no duration can satisfy it.
    #[error("joint {joint}: {field} = {value} (must be > 0 to plan)")]
    BadLimit {
        /// 1-based joint number.
        joint: usize,
        /// `qd_max` or `qdd_max` (after scaling).
        field: &'static str,
        /// The value.
        value: f64,
    },
}

/// Where a segment's duration came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DurationSource {
    /// The task file.
    Given,
    /// The limits (no duration in the task).
    FromLimits,
}

/// One segment of a plan.
#[derive(Debug, Clone, PartialEq)]
pub struct SegmentReport {
    /// Node it starts at (1-based; 0 = the measured start of a prepended segment).
    pub from_node: usize,
    /// Node it ends at (1-based).
    pub to_node: usize,
    /// Final duration, s.
    pub duration_s: f64,
    /// Duration before stretching (given, or computed from the limits), s.
    pub requested_s: f64,
    /// Where `requested_s` came from.
    pub source: DurationSource,
    /// True when `duration_s > requested_s`.
    pub stretched: bool,
    /// Peak |q̇| per joint over the segment, rad/s.
    pub peak_qd: JointVector,
    /// Peak |q̈| per joint over the segment, rad/s².
    pub peak_qdd: JointVector,
}

/// How a plan came about: per segment its duration, whether it was stretched and its peaks.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanReport {
    /// Number of joints.
    pub n_joints: usize,
    /// The rule used at interior nodes.
    pub interior: InteriorRule,
    /// Per segment, in order.
    pub segments: Vec<SegmentReport>,
    /// Velocity limits used, rad/s.
    pub qd_limit: JointVector,
    /// Acceleration limits used, rad/s².
    pub qdd_limit: JointVector,
    /// Stretching rounds run (0: the durations were feasible as given).
    pub stretch_rounds: usize,
    /// True if the uniform fallback scaled every duration.
    pub uniform_fallback: bool,
}

impl PlanReport {
    /// True if any segment was stretched.
    pub fn stretched(&self) -> bool {
        self.segments.iter().any(|s| s.stretched)
    }

    /// Total duration, s.
    pub fn duration_s(&self) -> f64 {
        self.segments.iter().map(|s| s.duration_s).sum()
    }
}

impl fmt::Display for PlanReport {
    /// A table: one row per segment with duration, stretched flag, and per joint peak |q̇|
    /// (rad/s) and |q̈| (rad/s²); then the limits.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let n = self.n_joints;
        writeln!(
            f,
            "{} segments, {:.3} s, interior nodes: {}{}",
            self.segments.len(),
            self.duration_s(),
            self.interior.name(),
            if self.stretched() {
                " (durations stretched to respect the limits)"
            } else {
                ""
            }
        )?;
        write!(f, "{:>4} {:>9} {:>9} {:>9} {:>5} |", "seg", "nodes", "T [s]", "asked [s]", "str")?;
        for j in 1..=n {
            write!(f, " {:>8}", format!("qd{j}"))?;
        }
        write!(f, " |")?;
        for j in 1..=n {
            write!(f, " {:>8}", format!("qdd{j}"))?;
        }
        writeln!(f)?;
        for (k, s) in self.segments.iter().enumerate() {
            let src = match s.source {
                DurationSource::Given => "",
                DurationSource::FromLimits => "*",
            };
            write!(
                f,
                "{:>4} {:>9} {:>9.4} {:>8.4}{:1} {:>5} |",
                k + 1,
                format!("{}→{}", s.from_node, s.to_node),
                s.duration_s,
                s.requested_s,
                src,
                if s.stretched { "yes" } else { "no" }
            )?;
            for j in 0..n {
                write!(f, " {:>8.4}", s.peak_qd[j])?;
            }
            write!(f, " |")?;
            for j in 0..n {
                write!(f, " {:>8.4}", s.peak_qdd[j])?;
            }
            writeln!(f)?;
        }
        write!(f, "{:>44} |", "limit")?;
        for j in 0..n {
            write!(f, " {:>8.4}", self.qd_limit[j])?;
        }
        write!(f, " |")?;
        for j in 0..n {
            write!(f, " {:>8.4}", self.qdd_limit[j])?;
        }
        writeln!(f)?;
        write!(
            f,
            "peaks in rad/s and rad/s²; * = duration from the limits (no duration in the task)"
        )
    }
}

/// A planned trajectory and its report.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// The trajectory: `id` 0 and `start_ns` 0 until the process sets them.
    pub trajectory: Trajectory,
    /// How it came about.
    pub report: PlanReport,
}

/// Plans the task from its first node.
pub fn plan(task: &Task) -> Result<Plan, PlanError> {
    plan_inner(task, None)
}

/// Plans the task with a segment prepended from the measured joint positions `start` (rad) to
/// the first node; its duration comes from the limits.
pub fn plan_from(task: &Task, start: &JointVector) -> Result<Plan, PlanError> {
    let n = task.robot.n();
    if let Some(j) = (0..n).find(|&j| !start[j].is_finite()) {
        return Err(PlanError::NonFiniteStart {
            joint: j + 1,
            value: start[j],
        });
    }
    check_limits(&task.origin, 0, &task.robot, start).map_err(PlanError::BadStart)?;
    plan_inner(task, Some(start))
}

fn plan_inner(task: &Task, start: Option<&JointVector>) -> Result<Plan, PlanError> {
    let n = task.robot.n();
    let mut q_nodes: Vec<JointVector> = Vec::with_capacity(task.nodes.len() + 1);
    let mut node_ids: Vec<usize> = Vec::with_capacity(task.nodes.len() + 1);
    let mut asked: Vec<Option<f64>> = Vec::with_capacity(task.nodes.len());
    if let Some(s) = start {
        q_nodes.push(*s);
        node_ids.push(0);
    }
    for (i, node) in task.nodes.iter().enumerate() {
        if !q_nodes.is_empty() {
            asked.push(if i == 0 { None } else { node.duration_s });
        }
        q_nodes.push(node.q);
        node_ids.push(node.index);
    }
    let segments = q_nodes.len() - 1;
    if segments > MAX_SEGMENTS {
        return Err(PlanError::TooManySegments {
            segments,
            max: MAX_SEGMENTS,
        });
    }
    let qd_max = task.velocity_limits();
    let qdd_max = task.acceleration_limits();
    for j in 0..n {
        for (field, v) in [("qd_max", qd_max[j]), ("qdd_max", qdd_max[j])] {
            if !(v.is_finite() && v > 0.0) {
                return Err(PlanError::BadLimit {
                    joint: j + 1,
                    field,
                    value: v,
                });
            }
        }
    }
    let paths: Vec<Vec<f64>> = (0..n)
        .map(|j| q_nodes.iter().map(|q| q[j]).collect())
        .collect();
    let plan = plan_paths(&paths, &asked, &qd_max, &qdd_max, task.interior);
    let mut plan = plan;
    for (k, seg) in plan.report.segments.iter_mut().enumerate() {
        seg.from_node = node_ids[k];
        seg.to_node = node_ids[k + 1];
    }
    // Stage 4: the path between nodes stays within the position limits.
    for k in 0..segments {
        let t = plan.trajectory.durations[k];
        for (j, joint) in task.robot.joints.iter().enumerate() {
            let ex = quintic::extremes(&plan.trajectory.coeffs[k][j], t);
            let l = &joint.limits;
            let tol = 1e-9;
            let bad = if ex.q_min < l.q_min - tol {
                Some(ex.q_min)
            } else if ex.q_max > l.q_max + tol {
                Some(ex.q_max)
            } else {
                None
            };
            if let Some(value) = bad {
                return Err(PlanError::PathOutsideLimits {
                    segment: k + 1,
                    from: node_ids[k],
                    to: node_ids[k + 1],
                    joint: j + 1,
                    value,
                    value_deg: value.to_degrees(),
                    min_deg: l.q_min.to_degrees(),
                    max_deg: l.q_max.to_degrees(),
                });
            }
        }
    }
    Ok(plan)
}

/// The core planner on plain joint paths: `paths[j][i]` is joint j at node i (rad, every path
/// the same length ≥ 2), `asked[k]` the duration of segment k (s, `None`: from the limits),
/// limits per joint (rad/s, rad/s², all > 0). Node numbers in the report are 1-based positions
/// in `paths`. No checks of position limits (see [`plan`]).
pub fn plan_paths(
    paths: &[Vec<f64>],
    asked: &[Option<f64>],
    qd_max: &JointVector,
    qdd_max: &JointVector,
    rule: InteriorRule,
) -> Plan {
    let n = paths.len();
    assert!((1..=MAX_JOINTS).contains(&n), "1..={MAX_JOINTS} joints");
    let n_nodes = paths[0].len();
    let segments = n_nodes - 1;
    assert!((1..=MAX_SEGMENTS).contains(&segments) && asked.len() == segments);

    // Stage 1: requested durations.
    let requested: Vec<f64> = (0..segments)
        .map(|k| {
            asked[k].unwrap_or_else(|| {
                let mut t: f64 = MIN_AUTO_DURATION_S;
                for j in 0..n {
                    let dq = (paths[j][k + 1] - paths[j][k]).abs();
                    t = t
                        .max(15.0 / 8.0 * dq / qd_max[j])
                        .max((10.0 / 3f64.sqrt() * dq / qdd_max[j]).sqrt());
                }
                t
            })
        })
        .collect();

    // Stages 2–3.
    let mut durations = requested.clone();
    let mut rounds = 0;
    let mut uniform_fallback = false;
    let mut traj;
    let mut peaks;
    loop {
        traj = build(paths, &durations, rule);
        peaks = segment_peaks(&traj, n);
        let ratios: Vec<f64> = peaks
            .iter()
            .map(|(pv, pa)| {
                (0..n)
                    .map(|j| (pv[j] / qd_max[j]).max((pa[j] / qdd_max[j]).sqrt()))
                    .fold(0.0, f64::max)
            })
            .collect();
        let worst = ratios.iter().cloned().fold(0.0, f64::max);
        if worst <= 1.0 {
            break;
        }
        if rounds >= MAX_STRETCH_ROUNDS {
            let s = worst * (1.0 + STRETCH_MARGIN);
            for d in durations.iter_mut() {
                *d *= s;
            }
            uniform_fallback = true;
            traj = build(paths, &durations, rule);
            peaks = segment_peaks(&traj, n);
            break;
        }
        rounds += 1;
        for (d, r) in durations.iter_mut().zip(&ratios) {
            if *r > 1.0 {
                *d *= r * (1.0 + STRETCH_MARGIN);
            }
        }
    }

    let report = PlanReport {
        n_joints: n,
        interior: rule,
        segments: (0..segments)
            .map(|k| SegmentReport {
                from_node: k + 1,
                to_node: k + 2,
                duration_s: durations[k],
                requested_s: requested[k],
                source: if asked[k].is_some() {
                    DurationSource::Given
                } else {
                    DurationSource::FromLimits
                },
                stretched: durations[k] > requested[k],
                peak_qd: peaks[k].0,
                peak_qdd: peaks[k].1,
            })
            .collect(),
        qd_limit: *qd_max,
        qdd_limit: *qdd_max,
        stretch_rounds: rounds,
        uniform_fallback,
    };
    Plan {
        trajectory: traj,
        report,
    }
}

/// Builds the trajectory for fixed durations: interior node states, then eq. 14 per segment.
fn build(paths: &[Vec<f64>], durations: &[f64], rule: InteriorRule) -> Trajectory {
    let n = paths.len();
    let mut traj = Trajectory::empty(n);
    traj.n_segments = durations.len() as u32;
    traj.durations[..durations.len()].copy_from_slice(durations);
    let solver = NodeSolver::new(durations, rule);
    for (j, path) in paths.iter().enumerate() {
        let states: Vec<NodeState> = solver.solve(path);
        for (k, &t) in durations.iter().enumerate() {
            traj.coeffs[k][j] = quintic::coefficients(states[k], states[k + 1], t);
        }
    }
    traj
}

/// Exact peak |q̇| and |q̈| per segment and joint.
fn segment_peaks(traj: &Trajectory, n: usize) -> Vec<(JointVector, JointVector)> {
    (0..traj.segments())
        .map(|k| {
            let mut pv = JointVector::zeros();
            let mut pa = JointVector::zeros();
            for j in 0..n {
                let ex = quintic::extremes(&traj.coeffs[k][j], traj.durations[k]);
                pv[j] = ex.qd_peak;
                pa[j] = ex.qdd_peak;
            }
            (pv, pa)
        })
        .collect()
}
