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
#[derive(Debug, thiserror::Error)]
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
    BadStart(Box<TaskLoadError>),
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
    /// True if the minimum-jerk rule was asked for and replaced by the heuristic because
    /// stretching did not converge with it.
    pub switched_to_heuristic: bool,
    /// Joints (1-based) that fell back to [`InteriorRule::Monotone`] because the rule's path
    /// would have left their position range.
    pub monotone_joints: Vec<usize>,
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
            "{} segments, {:.3} s, interior nodes: {}{}{}",
            self.segments.len(),
            self.duration_s(),
            self.interior.name(),
            if self.switched_to_heuristic {
                " (minimum-jerk asked; replaced because stretching did not converge with it)"
            } else {
                ""
            },
            if self.monotone_joints.is_empty() {
                String::new()
            } else {
                format!(
                    " (monotone on joint(s) {:?}: the rule would overshoot a position limit)",
                    self.monotone_joints
                )
            },
        )?;
        writeln!(
            f,
            "{}",
            if self.stretched() {
                "durations stretched to respect the velocity/acceleration limits"
            } else {
                "durations as asked: within the velocity/acceleration limits"
            }
        )?;
        write!(
            f,
            "{:>4} {:>9} {:>9} {:>9} {:>5} |",
            "seg", "nodes", "T [s]", "asked [s]", "str"
        )?;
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
    check_limits(&task.origin, 0, &task.robot, start)
        .map_err(|e| PlanError::BadStart(Box::new(e)))?;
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
    let (q_min, q_max) = task.robot.position_limits();
    let limits = PathLimits {
        qd_max,
        qdd_max,
        q_min,
        q_max,
    };
    let mut plan = plan_paths(&paths, &asked, &limits, task.interior);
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

/// Per-joint limits the planner respects (entries past n unused).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathLimits {
    /// Velocity limits, rad/s (> 0).
    pub qd_max: JointVector,
    /// Acceleration limits, rad/s² (> 0).
    pub qdd_max: JointVector,
    /// Lowest positions, rad (−∞ for none): a joint whose path would go below falls back to
    /// [`InteriorRule::Monotone`].
    pub q_min: JointVector,
    /// Highest positions, rad (+∞ for none).
    pub q_max: JointVector,
}

impl PathLimits {
    /// Velocity and acceleration limits only, no position range.
    pub fn rates(qd_max: JointVector, qdd_max: JointVector) -> Self {
        PathLimits {
            qd_max,
            qdd_max,
            q_min: JointVector::repeat(f64::NEG_INFINITY),
            q_max: JointVector::repeat(f64::INFINITY),
        }
    }
}

/// The core planner on plain joint paths: `paths[j][i]` is joint j at node i (rad, every path
/// the same length ≥ 2), `asked[k]` the duration of segment k (s, `None`: from the limits).
/// Node numbers in the report are 1-based positions in `paths`.
///
/// Stretching runs in rounds: each round stretches the segment with the worst ratio
/// `max_j max(peak q̇/q̇max, √(peak q̈/q̈max))` by that ratio (a violation at a node is shared by
/// two segments; stretching only the worst one avoids growing a neighbour that is not the
/// cause), until none exceeds 1 or [`MAX_STRETCH_ROUNDS`] per segment ran out, then the
/// uniform fallback.
pub fn plan_paths(
    paths: &[Vec<f64>],
    asked: &[Option<f64>],
    limits: &PathLimits,
    rule: InteriorRule,
) -> Plan {
    let (qd_max, qdd_max) = (&limits.qd_max, &limits.qdd_max);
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

    // Stage 2: no segment shorter than its largest move at full speed (necessary for any
    // rule: a joint cannot cover |Δq| faster than |Δq| / q̇max).
    let mut durations: Vec<f64> = (0..segments)
        .map(|k| {
            (0..n).fold(requested[k], |t, j| {
                t.max((paths[j][k + 1] - paths[j][k]).abs() / qd_max[j] * (1.0 + STRETCH_MARGIN))
            })
        })
        .collect();

    // Stage 3: stretch the worst segment until none exceeds a limit.
    let ratio_of = |peaks: &[(JointVector, JointVector)]| -> Vec<f64> {
        peaks
            .iter()
            .map(|(pv, pa)| {
                (0..n)
                    .map(|j| (pv[j] / qd_max[j]).max((pa[j] / qdd_max[j]).sqrt()))
                    .fold(0.0, f64::max)
            })
            .collect()
    };
    let worst_of = |ratios: &[f64]| {
        ratios.iter().cloned().enumerate().fold(
            (0, 0.0),
            |best, (k, r)| if r > best.1 { (k, r) } else { best },
        )
    };
    let max_rounds = MAX_STRETCH_ROUNDS * segments;
    let mut rule = rule;
    let mut switched = false;
    let mut rounds = 0;
    let mut uniform_fallback = false;
    let (mut traj, mut fallback) = build(paths, &durations, rule, limits);
    let mut peaks = segment_peaks(&traj, n);
    loop {
        let ratios = ratio_of(&peaks);
        let (worst_k, worst) = worst_of(&ratios);
        if worst <= 1.0 {
            break;
        }
        if rounds >= max_rounds {
            let s = worst * (1.0 + STRETCH_MARGIN);
            for d in durations.iter_mut() {
                *d *= s;
            }
            uniform_fallback = true;
            (traj, fallback) = build(paths, &durations, rule, limits);
            peaks = segment_peaks(&traj, n);
            break;
        }
        rounds += 1;
        let mut trial = durations.clone();
        trial[worst_k] *= worst * (1.0 + STRETCH_MARGIN);
        let (t2, f2) = build(paths, &trial, rule, limits);
        let p2 = segment_peaks(&t2, n);
        if worst_of(&ratio_of(&p2)).1 >= worst && rule == InteriorRule::MinimumJerk {
            // Minimum jerk is global: a short segment pushes its effort onto its neighbours,
            // and stretching those makes them cheaper still. Switch to the local rule.
            rule = InteriorRule::Heuristic;
            switched = true;
            (traj, fallback) = build(paths, &durations, rule, limits);
            peaks = segment_peaks(&traj, n);
            continue;
        }
        durations = trial;
        (traj, fallback, peaks) = (t2, f2, p2);
    }

    let report = PlanReport {
        n_joints: n,
        interior: rule,
        switched_to_heuristic: switched,
        monotone_joints: (0..n).filter(|&j| fallback[j]).map(|j| j + 1).collect(),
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
/// A joint whose path would leave its position range is rebuilt with the monotone rule;
/// returns which joints were.
fn build(
    paths: &[Vec<f64>],
    durations: &[f64],
    rule: InteriorRule,
    limits: &PathLimits,
) -> (Trajectory, [bool; MAX_JOINTS]) {
    let n = paths.len();
    let mut traj = Trajectory::empty(n);
    let mut fallback = [false; MAX_JOINTS];
    traj.n_segments = durations.len() as u32;
    traj.durations[..durations.len()].copy_from_slice(durations);
    let solver = NodeSolver::new(durations, rule);
    let mut monotone: Option<NodeSolver> = None;
    for (j, path) in paths.iter().enumerate() {
        let fill = |traj: &mut Trajectory, states: &[NodeState]| {
            for (k, &t) in durations.iter().enumerate() {
                traj.coeffs[k][j] = quintic::coefficients(states[k], states[k + 1], t);
            }
        };
        fill(&mut traj, &solver.solve(path));
        if rule == InteriorRule::Monotone {
            continue;
        }
        let leaves = durations.iter().enumerate().any(|(k, &t)| {
            let ex = quintic::extremes(&traj.coeffs[k][j], t);
            ex.q_min < limits.q_min[j] || ex.q_max > limits.q_max[j]
        });
        if leaves {
            let mono =
                monotone.get_or_insert_with(|| NodeSolver::new(durations, InteriorRule::Monotone));
            fill(&mut traj, &mono.solve(path));
            fallback[j] = true;
        }
    }
    (traj, fallback)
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
