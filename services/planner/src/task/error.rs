//! [`TaskLoadError`]: why a task file was refused, each variant naming the file, the node
//! (from 1), the joint (from 1) and the value.

use arm_model::FileLoadError;

/// Why a task file was refused. Node and joint numbers count from 1.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TaskLoadError {
    /// Malformed TOML, an unknown key, a missing field or a value of the wrong type.
    #[error("{origin}: {}", source.to_string().trim_end())]
    Syntax {
        /// The file.
        origin: String,
        /// The parser's error (names the key and line).
        #[source]
        source: Box<toml::de::Error>,
    },
    /// The robot could not be loaded (unknown name, bad robot file).
    #[error("{origin}: robot: {source}")]
    Robot {
        /// The file.
        origin: String,
        /// The model's reason.
        source: Box<FileLoadError>,
    },
    /// Fewer than two nodes.
    #[error("{origin}: the task has {count} node(s); at least 2 are needed to move")]
    TooFewNodes {
        /// The file.
        origin: String,
        /// How many nodes it has.
        count: usize,
    },
    /// More segments than a [`arm_interfaces::Trajectory`] holds.
    #[error("{origin}: {segments} segments, more than the trajectory capacity of {max}")]
    TooManySegments {
        /// The file.
        origin: String,
        /// Segments in the task.
        segments: usize,
        /// The capacity, [`crate::MAX_SEGMENTS`].
        max: usize,
    },
    /// A key that must be there is missing, or two keys exclude each other.
    #[error("{origin}: node {node}: {reason}")]
    NodeKind {
        /// The file.
        origin: String,
        /// 1-based node number.
        node: usize,
        /// What is wrong.
        reason: String,
    },
    /// A unit that is not one of the allowed ones.
    #[error("{origin}: node {node}: unknown {field} '{unit}' (expected {expected})")]
    UnknownUnit {
        /// The file.
        origin: String,
        /// 1-based node number (0 for a top-level key).
        node: usize,
        /// The key, e.g. `joints_unit`.
        field: &'static str,
        /// The unit given.
        unit: String,
        /// The allowed units.
        expected: &'static str,
    },
    /// A joint node with the wrong number of values.
    #[error("{origin}: node {node}: {found} joint values, robot '{robot}' has {expected} joints")]
    JointCount {
        /// The file.
        origin: String,
        /// 1-based node number (0 for `ik_seed`).
        node: usize,
        /// The robot's name.
        robot: String,
        /// The robot's joint count.
        expected: usize,
        /// Values given.
        found: usize,
    },
    /// A value is NaN or infinite.
    #[error("{origin}: node {node}: {field}[{index}] is {value} (must be finite)")]
    NonFinite {
        /// The file.
        origin: String,
        /// 1-based node number (0 for a top-level key).
        node: usize,
        /// The key.
        field: &'static str,
        /// 1-based index in the array (the joint for `joints`).
        index: usize,
        /// The value.
        value: f64,
    },
    /// A node outside a joint's position limits.
    #[error("{origin}: node {node}: joint {joint} at {value_deg:.4}° ({value:.6} rad) is outside its limits [{min_deg:.4}°, {max_deg:.4}°]")]
    OutsideJointLimits {
        /// The file.
        origin: String,
        /// 1-based node number.
        node: usize,
        /// 1-based joint number.
        joint: usize,
        /// The position, rad.
        value: f64,
        /// The position, degrees.
        value_deg: f64,
        /// Lower limit, degrees.
        min_deg: f64,
        /// Upper limit, degrees.
        max_deg: f64,
    },
    /// IK found no solution for a Cartesian node.
    #[error("{origin}: node {node}: pose at ({x:.4}, {y:.4}, {z:.4}) m is unreachable: {reason}")]
    Unreachable {
        /// The file.
        origin: String,
        /// 1-based node number.
        node: usize,
        /// Target x, m.
        x: f64,
        /// Target y, m.
        y: f64,
        /// Target z, m.
        z: f64,
        /// The IK's reason.
        reason: String,
    },
    /// A quaternion that is not of unit length.
    #[error("{origin}: node {node}: quaternion has norm {norm} (expected 1 within 1e-6)")]
    BadQuaternion {
        /// The file.
        origin: String,
        /// 1-based node number.
        node: usize,
        /// Its norm.
        norm: f64,
    },
    /// A duration that is not finite and positive.
    #[error("{origin}: node {node}: {field} = {value} s (must be a finite value > 0)")]
    BadDuration {
        /// The file.
        origin: String,
        /// 1-based node number (0 for `segment_duration_s`).
        node: usize,
        /// The key.
        field: &'static str,
        /// The value, s.
        value: f64,
    },
    /// A duration on the first node, which no segment arrives at.
    #[error("{origin}: node 1: duration_s = {value} s, but no segment arrives at the first node (put it on node 2)")]
    DurationOnFirstNode {
        /// The file.
        origin: String,
        /// The value, s.
        value: f64,
    },
    /// A limit scale outside (0, 1].
    #[error("{origin}: {field} = {value} (must be in (0, 1])")]
    BadScale {
        /// The file.
        origin: String,
        /// The key.
        field: &'static str,
        /// The value.
        value: f64,
    },
}
