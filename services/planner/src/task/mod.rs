//! Task files: the robot, the nodes to pass through and the segment durations, in TOML.
//!
//! (Over 600 lines: the file format's serde layout and its validation, which names every bad
//! field, belong together; the unit conversions would otherwise be written twice.)
//!
//! A task file names its robot (a built-in such as `paper6`, or a robot TOML or URDF file,
//! relative to the task file; `tip = "LINK"` ends a URDF robot's chain there), optionally scales the robot's velocity and acceleration limits, and lists at
//! least two nodes. Each node is either in joint space (`joints`, with `joints_unit` `"deg"` or
//! `"rad"`) or Cartesian (`position` with `position_unit` `"mm"` or `"m"`, and either `rpy`
//! with `rpy_unit` or a unit `quaternion` `[w, x, y, z]`): the tool pose `base_from_tool`,
//! solved by [`arm_model::ik::ik`] seeded with the previous node's solution, so that
//! consecutive nodes stay on one branch. A node's `duration_s` is the time of the segment
//! that arrives at it; without one, `segment_duration_s` applies, and without that the
//! duration comes from the joint velocity and acceleration limits.
//!
//! Roll-pitch-yaw are fixed-axis angles: `R = Rz(yaw) · Ry(pitch) · Rx(roll)`.
//!
//! Nodes, joints and segments are numbered from 1 in every message, as a user counts the
//! `[[node]]` tables of the file.
//!
//! # Examples
//!
//! ```toml
//! robot = "puma560"
//! velocity_scale = 0.5          # optional, (0, 1]
//! segment_duration_s = 1.0      # optional default for every segment
//!
//! [[node]]
//! joints = [0, 45, -90, 0, 30, 0]
//! joints_unit = "deg"
//!
//! [[node]]
//! label = "above the block"
//! position = [500, 100, 200]
//! position_unit = "mm"
//! rpy = [180, 0, 0]
//! rpy_unit = "deg"
//! duration_s = 2.0
//! ```
//!
//! ```no_run
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let task = arm_planner::Task::load("launch/tasks/paper-table2.toml".as_ref())?;
//! let plan = arm_planner::plan(&task)?;
//! println!("{}", plan.report);
//! # Ok(()) }
//! ```

use crate::quintic::InteriorRule;
use crate::MAX_SEGMENTS;
use arm_model::{FileKind, FileLoadError, JointVector, Robot, Transform};
use nalgebra::{Quaternion, Rotation3, Translation3, UnitQuaternion};
use serde::Deserialize;
use std::path::Path;

mod error;
pub use error::TaskLoadError;

/// Position error above which an IK solution is refused (m).
pub const IK_POSITION_RESIDUAL_M: f64 = 1e-6;
/// Orientation error above which an IK solution is refused (rad).
pub const IK_ORIENTATION_RESIDUAL_RAD: f64 = 1e-6;

/// The raw file, as written.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct TaskFile {
    name: Option<String>,
    robot: String,
    /// The end of a URDF robot's chain (as `--tip`).
    tip: Option<String>,
    velocity_scale: Option<f64>,
    acceleration_scale: Option<f64>,
    interior: Option<InteriorRule>,
    segment_duration_s: Option<f64>,
    ik_seed: Option<Vec<f64>>,
    ik_seed_unit: Option<String>,
    #[serde(default)]
    node: Vec<NodeFile>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct NodeFile {
    label: Option<String>,
    joints: Option<Vec<f64>>,
    joints_unit: Option<String>,
    position: Option<[f64; 3]>,
    position_unit: Option<String>,
    rpy: Option<[f64; 3]>,
    rpy_unit: Option<String>,
    quaternion: Option<[f64; 4]>,
    duration_s: Option<f64>,
}

/// One node of a task, solved to joint space.
#[derive(Debug, Clone, PartialEq)]
pub struct TaskNode {
    /// 1-based node number in the file.
    pub index: usize,
    /// The node's label, if the file gives one.
    pub label: Option<String>,
    /// Joint positions, rad (solved by IK for Cartesian nodes).
    pub q: JointVector,
    /// The tool pose `base_from_tool` asked for, for Cartesian nodes (m).
    pub target: Option<Transform>,
    /// Duration of the segment that arrives at this node, s (`None`: from the limits).
    pub duration_s: Option<f64>,
}

/// A validated task: every node inside the joint limits, every duration positive.
#[derive(Debug, Clone, PartialEq)]
pub struct Task {
    /// The file it came from (or the origin given to [`Task::from_toml`]).
    pub origin: String,
    /// The task's name (`name`, else the file stem).
    pub name: String,
    /// The robot planned for.
    pub robot: Robot,
    /// Factor on every joint's velocity limit, (0, 1].
    pub velocity_scale: f64,
    /// Factor on every joint's acceleration limit, (0, 1].
    pub acceleration_scale: f64,
    /// How interior velocities and accelerations are chosen.
    pub interior: InteriorRule,
    /// The nodes, at least 2.
    pub nodes: Vec<TaskNode>,
}

enum AngleUnit {
    Deg,
    Rad,
}

fn angle_unit(
    origin: &str,
    node: usize,
    field: &'static str,
    unit: Option<&str>,
) -> Result<AngleUnit, TaskLoadError> {
    match unit {
        Some("deg") => Ok(AngleUnit::Deg),
        Some("rad") => Ok(AngleUnit::Rad),
        Some(other) => Err(TaskLoadError::UnknownUnit {
            origin: origin.into(),
            node,
            field,
            unit: other.into(),
            expected: "'deg' or 'rad'",
        }),
        None => Err(TaskLoadError::NodeKind {
            origin: origin.into(),
            node,
            reason: format!("{field} is missing ('deg' or 'rad'): units are never implied"),
        }),
    }
}

fn to_rad(unit: &AngleUnit, v: f64) -> f64 {
    match unit {
        AngleUnit::Deg => v.to_radians(),
        AngleUnit::Rad => v,
    }
}

fn check_finite(
    origin: &str,
    node: usize,
    field: &'static str,
    values: &[f64],
) -> Result<(), TaskLoadError> {
    match values.iter().position(|v| !v.is_finite()) {
        Some(i) => Err(TaskLoadError::NonFinite {
            origin: origin.into(),
            node,
            field,
            index: i + 1,
            value: values[i],
        }),
        None => Ok(()),
    }
}

fn joint_vector(
    origin: &str,
    node: usize,
    robot: &Robot,
    values: &[f64],
    unit: &AngleUnit,
) -> Result<JointVector, TaskLoadError> {
    if values.len() != robot.n() {
        return Err(TaskLoadError::JointCount {
            origin: origin.into(),
            node,
            robot: robot.name.clone(),
            expected: robot.n(),
            found: values.len(),
        });
    }
    let mut q = JointVector::zeros();
    for (i, &v) in values.iter().enumerate() {
        q[i] = to_rad(unit, v);
    }
    Ok(q)
}

/// Checks `q` against the robot's position limits; the error names node and joint.
pub(crate) fn check_limits(
    origin: &str,
    node: usize,
    robot: &Robot,
    q: &JointVector,
) -> Result<(), TaskLoadError> {
    for (j, joint) in robot.joints.iter().enumerate() {
        let l = &joint.limits;
        if q[j] < l.q_min || q[j] > l.q_max {
            return Err(TaskLoadError::OutsideJointLimits {
                origin: origin.into(),
                node,
                joint: j + 1,
                value: q[j],
                value_deg: q[j].to_degrees(),
                min_deg: l.q_min.to_degrees(),
                max_deg: l.q_max.to_degrees(),
            });
        }
    }
    Ok(())
}

fn check_duration(
    origin: &str,
    node: usize,
    field: &'static str,
    d: Option<f64>,
) -> Result<(), TaskLoadError> {
    match d {
        Some(v) if !(v.is_finite() && v > 0.0) => Err(TaskLoadError::BadDuration {
            origin: origin.into(),
            node,
            field,
            value: v,
        }),
        _ => Ok(()),
    }
}

fn check_scale(origin: &str, field: &'static str, v: Option<f64>) -> Result<f64, TaskLoadError> {
    let v = v.unwrap_or(1.0);
    if v.is_finite() && v > 0.0 && v <= 1.0 {
        Ok(v)
    } else {
        Err(TaskLoadError::BadScale {
            origin: origin.into(),
            field,
            value: v,
        })
    }
}

impl Task {
    /// Reads and validates a task file; a relative robot file is resolved from its directory.
    pub fn load(path: &Path) -> Result<Task, FileLoadError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| FileLoadError::read(FileKind::Task, path, e))?;
        let base = path.parent().unwrap_or(Path::new("."));
        let mut task = Task::from_toml(&text, &path.display().to_string(), base)
            .map_err(|e| FileLoadError::invalid(FileKind::Task, path, e))?;
        if task.name.is_empty() {
            task.name = path
                .file_stem()
                .map(|s| s.to_string_lossy().to_string())
                .unwrap_or_default();
        }
        Ok(task)
    }

    /// Parses and validates task text; `origin` names it in errors, `base_dir` resolves a
    /// relative robot file.
    pub fn from_toml(text: &str, origin: &str, base_dir: &Path) -> Result<Task, TaskLoadError> {
        let file: TaskFile = toml::from_str(text).map_err(|e| TaskLoadError::Syntax {
            origin: origin.into(),
            source: Box::new(e),
        })?;
        let spec = arm_model::urdf::with_tip(&file.robot, file.tip.as_deref());
        let robot =
            Robot::load_relative(&spec, Some(base_dir)).map_err(|source| TaskLoadError::Robot {
                origin: origin.into(),
                source: Box::new(source),
            })?;
        let velocity_scale = check_scale(origin, "velocity_scale", file.velocity_scale)?;
        let acceleration_scale =
            check_scale(origin, "acceleration_scale", file.acceleration_scale)?;
        check_duration(origin, 0, "segment_duration_s", file.segment_duration_s)?;
        if file.node.len() < 2 {
            return Err(TaskLoadError::TooFewNodes {
                origin: origin.into(),
                count: file.node.len(),
            });
        }
        if file.node.len() - 1 > MAX_SEGMENTS {
            return Err(TaskLoadError::TooManySegments {
                origin: origin.into(),
                segments: file.node.len() - 1,
                max: MAX_SEGMENTS,
            });
        }
        let mut seed = JointVector::zeros();
        if let Some(values) = &file.ik_seed {
            let unit = angle_unit(origin, 0, "ik_seed_unit", file.ik_seed_unit.as_deref())?;
            check_finite(origin, 0, "ik_seed", values)?;
            seed = joint_vector(origin, 0, &robot, values, &unit)?;
        } else if let Some(u) = &file.ik_seed_unit {
            angle_unit(origin, 0, "ik_seed_unit", Some(u))?;
        }

        let mut nodes: Vec<TaskNode> = Vec::with_capacity(file.node.len());
        for (i, n) in file.node.iter().enumerate() {
            let index = i + 1;
            check_duration(origin, index, "duration_s", n.duration_s)?;
            if index == 1 {
                if let Some(value) = n.duration_s {
                    return Err(TaskLoadError::DurationOnFirstNode {
                        origin: origin.into(),
                        value,
                    });
                }
            }
            let kind_err = |reason: &str| TaskLoadError::NodeKind {
                origin: origin.into(),
                node: index,
                reason: reason.into(),
            };
            let (q, target) = match (&n.joints, &n.position) {
                (Some(_), Some(_)) => {
                    return Err(kind_err(
                        "has both 'joints' and 'position': a node is either in joint space or Cartesian",
                    ))
                }
                (None, None) => {
                    return Err(kind_err(
                        "has neither 'joints' nor 'position': give joint values or a tool pose",
                    ))
                }
                (Some(values), None) => {
                    if n.position_unit.is_some() || n.rpy.is_some() || n.quaternion.is_some() {
                        return Err(kind_err(
                            "a joint-space node takes no 'position_unit', 'rpy' or 'quaternion'",
                        ));
                    }
                    let unit = angle_unit(origin, index, "joints_unit", n.joints_unit.as_deref())?;
                    check_finite(origin, index, "joints", values)?;
                    (joint_vector(origin, index, &robot, values, &unit)?, None)
                }
                (None, Some(position)) => {
                    if n.joints_unit.is_some() {
                        return Err(kind_err("a Cartesian node takes no 'joints_unit'"));
                    }
                    let scale = match n.position_unit.as_deref() {
                        Some("m") => 1.0,
                        Some("mm") => 1e-3,
                        Some(other) => {
                            return Err(TaskLoadError::UnknownUnit {
                                origin: origin.into(),
                                node: index,
                                field: "position_unit",
                                unit: other.into(),
                                expected: "'mm' or 'm'",
                            })
                        }
                        None => {
                            return Err(kind_err(
                                "position_unit is missing ('mm' or 'm'): units are never implied",
                            ))
                        }
                    };
                    check_finite(origin, index, "position", position)?;
                    let rotation = match (&n.rpy, &n.quaternion) {
                        (Some(_), Some(_)) => {
                            return Err(kind_err("has both 'rpy' and 'quaternion': give one"))
                        }
                        (None, None) => {
                            return Err(kind_err(
                                "a Cartesian node needs an orientation: 'rpy' (with 'rpy_unit') or 'quaternion' [w, x, y, z]",
                            ))
                        }
                        (Some(rpy), None) => {
                            let unit = angle_unit(origin, index, "rpy_unit", n.rpy_unit.as_deref())?;
                            check_finite(origin, index, "rpy", rpy)?;
                            UnitQuaternion::from_rotation_matrix(&Rotation3::from_euler_angles(
                                to_rad(&unit, rpy[0]),
                                to_rad(&unit, rpy[1]),
                                to_rad(&unit, rpy[2]),
                            ))
                        }
                        (None, Some(wxyz)) => {
                            if n.rpy_unit.is_some() {
                                return Err(kind_err("'rpy_unit' without 'rpy'"));
                            }
                            check_finite(origin, index, "quaternion", wxyz)?;
                            let quat = Quaternion::new(wxyz[0], wxyz[1], wxyz[2], wxyz[3]);
                            let norm = quat.norm();
                            if (norm - 1.0).abs() > 1e-6 {
                                return Err(TaskLoadError::BadQuaternion {
                                    origin: origin.into(),
                                    node: index,
                                    norm,
                                });
                            }
                            UnitQuaternion::from_quaternion(quat)
                        }
                    };
                    let target = Transform::from_parts(
                        Translation3::new(
                            position[0] * scale,
                            position[1] * scale,
                            position[2] * scale,
                        ),
                        rotation,
                    );
                    let seed_q = nodes.last().map(|n| n.q).unwrap_or(seed);
                    let q = solve_ik(origin, index, &robot, &target, &seed_q)?;
                    (q, Some(target))
                }
            };
            check_limits(origin, index, &robot, &q)?;
            nodes.push(TaskNode {
                index,
                label: n.label.clone(),
                q,
                target,
                duration_s: if index == 1 {
                    None
                } else {
                    n.duration_s.or(file.segment_duration_s)
                },
            });
        }
        Ok(Task {
            origin: origin.into(),
            name: file.name.unwrap_or_default(),
            robot,
            velocity_scale,
            acceleration_scale,
            interior: file.interior.unwrap_or_default(),
            nodes,
        })
    }

    /// Velocity limit per joint after scaling, rad/s (entries past n are zero).
    pub fn velocity_limits(&self) -> JointVector {
        let mut v = JointVector::zeros();
        for (j, joint) in self.robot.joints.iter().enumerate() {
            v[j] = joint.limits.qd_max * self.velocity_scale;
        }
        v
    }

    /// Acceleration limit per joint after scaling, rad/s² (entries past n are zero).
    pub fn acceleration_limits(&self) -> JointVector {
        let mut a = JointVector::zeros();
        for (j, joint) in self.robot.joints.iter().enumerate() {
            a[j] = joint.limits.qdd_max * self.acceleration_scale;
        }
        a
    }
}

/// IK of one Cartesian node, with the residual checked: the pose the plan passes through is
/// the pose asked for.
fn solve_ik(
    origin: &str,
    node: usize,
    robot: &Robot,
    target: &Transform,
    seed: &JointVector,
) -> Result<JointVector, TaskLoadError> {
    let p = target.translation.vector;
    let unreachable = |reason: String| TaskLoadError::Unreachable {
        origin: origin.into(),
        node,
        x: p.x,
        y: p.y,
        z: p.z,
        reason,
    };
    let q = arm_model::ik::ik(robot, target, seed).map_err(|e| unreachable(e.to_string()))?;
    if (0..robot.n()).any(|j| !q[j].is_finite()) {
        return Err(unreachable("IK returned a non-finite joint value".into()));
    }
    let reached = arm_model::kinematics::fk(robot, &q);
    let dp = (reached.translation.vector - p).norm();
    let dr = reached.rotation.angle_to(&target.rotation);
    if dp > IK_POSITION_RESIDUAL_M || dr > IK_ORIENTATION_RESIDUAL_RAD {
        return Err(unreachable(format!(
            "closest IK solution misses by {:.3e} m and {:.3e} rad",
            dp, dr
        )));
    }
    Ok(q)
}
