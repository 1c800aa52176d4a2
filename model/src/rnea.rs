//! Inverse dynamics by the recursive Newton–Euler algorithm.

use crate::{JointVector, Robot};

/// Which terms inverse dynamics includes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Terms {
    /// Include gravity (`robot.gravity`).
    pub gravity: bool,
    /// Include viscous and smoothed Coulomb friction.
    pub friction: bool,
}

impl Terms {
    /// Everything: gravity and friction (and always armature).
    pub const ALL: Terms = Terms {
        gravity: true,
        friction: true,
    };
    /// Rigid body plus armature only: no gravity, no friction.
    pub const INERTIAL: Terms = Terms {
        gravity: false,
        friction: false,
    };
    /// Gravity but no friction: `M q̈ + C q̇ + G`.
    pub const NO_FRICTION: Terms = Terms {
        gravity: true,
        friction: false,
    };
}

/// τ = M(q) q̈ + C(q, q̇) q̇ + G(q) + F(q̇), with armature, N·m.
pub fn rnea(robot: &Robot, q: &JointVector, qd: &JointVector, qdd: &JointVector) -> JointVector {
    rnea_with(robot, q, qd, qdd, Terms::ALL)
}

/// Inverse dynamics with the chosen terms.
pub fn rnea_with(
    robot: &Robot,
    q: &JointVector,
    qd: &JointVector,
    qdd: &JointVector,
    terms: Terms,
) -> JointVector {
    let _ = (robot, q, qd, qdd, terms);
    todo!("model owner")
}
