//! Inverse kinematics: closed form for PUMA-type arms (all 8 branches), damped least squares
//! for any arm.

use crate::{JointVector, Robot, Transform};

/// Why IK found no solution.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum IkError {
    /// The target position is out of the arm's reach.
    #[error("target out of reach: {0}")]
    Unreachable(String),
    /// The target is at a singularity where the solution is not unique or not defined.
    #[error("target at a singular configuration: {0}")]
    Singular(String),
    /// Every solution violates a joint limit.
    #[error("no solution within joint limits: {0}")]
    OutsideLimits(String),
    /// The numerical IK did not converge.
    #[error("numerical IK did not converge: {0}")]
    NoConvergence(String),
}

/// The solution of `base_from_tool = target` nearest `seed` within joint limits: closed form
/// when the robot is PUMA-type, numerical otherwise.
pub fn ik(robot: &Robot, target: &Transform, seed: &JointVector) -> Result<JointVector, IkError> {
    let _ = (robot, target, seed);
    todo!("model owner")
}
