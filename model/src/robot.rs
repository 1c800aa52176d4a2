//! [`Robot`]: the description of a serial manipulator, loaded from TOML or a built-in.
//!
//! IMPLEMENTATION NOTE (for the model owner): parsing, validation and the built-ins are to be
//! written here; the struct layout below is the contract the other crates code against.

use crate::{Mat3, Transform, Vec3};

/// Which Denavit–Hartenberg convention the joint parameters follow.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DhConvention {
    /// Standard (distal) D-H: link i's frame at its distal end;
    /// `T_i = Rz(θ_i) Tz(d_i) Tx(a_i) Rx(α_i)`.
    Standard,
    /// Modified (proximal, Craig) D-H: `T_i = Rx(α_{i−1}) Tx(a_{i−1}) Rz(θ_i) Tz(d_i)`, with
    /// `a` and `alpha` of joint i holding `a_{i−1}` and `α_{i−1}`.
    Modified,
}

/// The D-H parameters of one revolute joint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dh {
    /// Link length a, m.
    pub a: f64,
    /// Link twist α, rad.
    pub alpha: f64,
    /// Link offset d, m.
    pub d: f64,
    /// Joint angle offset: θ = q + theta_offset, rad.
    pub theta_offset: f64,
}

/// Joint limits (joint side).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLimits {
    /// Lowest position, rad.
    pub q_min: f64,
    /// Highest position, rad.
    pub q_max: f64,
    /// Largest |velocity|, rad/s.
    pub qd_max: f64,
    /// Largest |acceleration|, rad/s².
    pub qdd_max: f64,
    /// Largest |torque|, N·m.
    pub tau_max: f64,
}

/// Inertial parameters of one link, in that link's D-H frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inertial {
    /// Mass, kg.
    pub mass: f64,
    /// Centre of mass in the link frame, m.
    pub com: Vec3,
    /// Inertia tensor about the centre of mass, in link-frame axes, kg·m².
    pub inertia: Mat3,
}

/// One revolute joint and the link it moves.
#[derive(Debug, Clone, PartialEq)]
pub struct Joint {
    /// Name (e.g. `shoulder`), defaults to `j1`, `j2`, ….
    pub name: String,
    /// Geometry.
    pub dh: Dh,
    /// Limits.
    pub limits: JointLimits,
    /// The link moved by this joint.
    pub inertial: Inertial,
    /// Motor (rotor) inertia reflected to the joint, G²·J_m, kg·m².
    pub armature: f64,
    /// Viscous friction coefficient (joint side), N·m·s/rad.
    pub viscous: f64,
    /// Coulomb friction for positive velocity (joint side), N·m (≥ 0).
    pub coulomb_pos: f64,
    /// Coulomb friction for negative velocity (joint side), N·m (≥ 0, applied as −coulomb_neg).
    pub coulomb_neg: f64,
}

/// A serial manipulator of 1 to `MAX_JOINTS` revolute joints.
#[derive(Debug, Clone, PartialEq)]
pub struct Robot {
    /// Name (`puma560`, or the file's `name`).
    pub name: String,
    /// D-H convention of every joint.
    pub convention: DhConvention,
    /// The joints, base to tip.
    pub joints: Vec<Joint>,
    /// Gravity acceleration in the base frame, m/s² (e.g. `[0, 0, −9.81]`).
    pub gravity: Vec3,
    /// Tool frame relative to the last link frame (flange), `flange_from_tool`.
    pub flange_from_tool: Transform,
    /// Velocity scale of the Coulomb smoothing: friction = Tc · tanh(q̇ / coulomb_smoothing), rad/s.
    pub coulomb_smoothing: f64,
}

/// Why a robot description was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum RobotLoadError {
    /// No built-in has that name and no file exists at that path.
    #[error("unknown robot '{0}': not a built-in ({builtins}) and no such file", builtins = Robot::BUILTINS.join(", "))]
    Unknown(String),
    /// The file could not be read.
    #[error("cannot read robot file '{path}': {reason}")]
    Io {
        /// The path.
        path: String,
        /// The OS's reason.
        reason: String,
    },
    /// The TOML is malformed, has an unknown key or a missing field.
    #[error("{origin}: {reason}")]
    Syntax {
        /// File path or built-in name.
        origin: String,
        /// The parser's message (names the key and line).
        reason: String,
    },
    /// A value is physically impossible or inconsistent.
    #[error("{origin}: joint {joint} ('{name}'), field '{field}': {reason}")]
    Invalid {
        /// File path or built-in name.
        origin: String,
        /// 1-based joint number (0 for robot-level fields).
        joint: usize,
        /// Joint name.
        name: String,
        /// The field, e.g. `inertia` or `limits.q_min`.
        field: String,
        /// What is wrong, quoting the value.
        reason: String,
    },
}

impl Robot {
    /// Names of the built-in robots.
    pub const BUILTINS: [&'static str; 5] = ["puma560", "paper6", "ur5", "planar2", "arm3"];

    /// Number of joints.
    pub fn n(&self) -> usize {
        self.joints.len()
    }
}
