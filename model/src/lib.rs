//! # arm-model: robot descriptions, kinematics and rigid-body dynamics
//!
//! The one physics library that the planner, the controller, the plant and the bridge share.
//! No IPC in here: pure functions of a [`Robot`] and joint vectors.
//!
//! - [`robot`]: the [`Robot`] description (standard or modified D-H, or the general joint form of
//!   a URDF import; limits, inertial parameters,
//!   armature, friction, tool offset, gravity), loaded from TOML, URDF or a built-in
//!   (`puma560`, `paper6`, `ur5`, `planar2`, `arm3`), validated with errors naming the joint and field.
//! - [`urdf`]: robots imported from URDF (the general joint form: an origin transform and an
//!   axis per joint) and built-ins exported as URDF.
//! - [`kinematics`]: forward kinematics of every link frame and the tool.
//! - [`jacobian`]: the geometric Jacobian of the tool.
//! - [`ik`]: closed-form inverse kinematics for PUMA-type arms (8 branches) and a damped
//!   least-squares numerical IK for any arm.
//! - [`rnea`], [`crba`], [`dynamics`]: inverse dynamics, mass matrix, gravity, Coriolis,
//!   friction and forward dynamics.
//!
//! Joint vectors are fixed-size ([`JointVector`], capacity [`MAX_JOINTS`]): the first
//! `robot.n()` entries are meaningful, the rest are zero. Fixed sizes keep every algorithm on
//! the stack, allocation-free, which the control loop requires. Units are SI throughout:
//! rad, rad/s, rad/s², N·m, m, kg, kg·m².
//!
//! # Examples
//!
//! ```
//! use arm_model::{Robot, JointVector, rnea, kinematics};
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let robot = Robot::builtin("puma560")?;
//! let q = JointVector::zeros();
//! let tau = rnea::rnea(&robot, &q, &JointVector::zeros(), &JointVector::zeros());
//! let base_from_tool = kinematics::fk(&robot, &q);
//! println!("gravity torque of joint 2: {:.3} N·m", tau[1]);
//! println!("tool at {:?} m", base_from_tool.translation.vector);
//! # Ok(()) }
//! ```
#![warn(missing_docs)]

pub mod crba;
pub mod dynamics;
pub mod file_error;
pub mod ik;
pub mod jacobian;
pub mod kinematics;
pub mod rnea;
pub mod robot;
mod robot_file;
mod trig;
pub mod urdf;

pub use file_error::{FileKind, FileLoadCause, FileLoadError};
pub use robot::{Dh, DhConvention, Inertial, Joint, JointLimits, Origin, Robot, RobotLoadError};

/// Capacity of every joint vector (equal to `arm_interfaces::MAX_JOINTS`).
pub const MAX_JOINTS: usize = 7;

/// A joint-space vector (rad, rad/s, rad/s² or N·m); entries past `robot.n()` are zero.
pub type JointVector = nalgebra::SVector<f64, MAX_JOINTS>;

/// A joint-space matrix (the mass matrix, kg·m²; the Coriolis matrix). For an `n`-joint robot
/// the block past `n` is the identity (mass matrix) or zero, so that a full-size factorisation
/// works for every `n` without allocating.
pub type JointMatrix = nalgebra::SMatrix<f64, MAX_JOINTS, MAX_JOINTS>;

/// A rigid transform; names say both frames (`base_from_tool`).
pub type Transform = nalgebra::Isometry3<f64>;

/// The geometric Jacobian: rows 0–2 linear velocity (m/s), rows 3–5 angular velocity (rad/s),
/// of the tool point in the base frame, per joint velocity.
pub type Jacobian = nalgebra::SMatrix<f64, 6, MAX_JOINTS>;

/// A 3-vector (m, N, …).
pub type Vec3 = nalgebra::Vector3<f64>;

/// A 3×3 matrix (rotation, inertia tensor).
pub type Mat3 = nalgebra::Matrix3<f64>;
