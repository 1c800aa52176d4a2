//! Gravity, Coriolis, friction and forward dynamics, built on [`crate::rnea`] and [`crate::crba`].

use crate::rnea::Terms;
use crate::{JointMatrix, JointVector, Robot};

/// Gravity torque G(q), N·m (= `rnea` with q̇ = q̈ = 0, no friction).
pub fn gravity(robot: &Robot, q: &JointVector) -> JointVector {
    let _ = (robot, q);
    todo!("model owner")
}

/// Coriolis and centrifugal torque C(q, q̇) q̇, N·m.
pub fn coriolis(robot: &Robot, q: &JointVector, qd: &JointVector) -> JointVector {
    let _ = (robot, q, qd);
    todo!("model owner")
}

/// A Coriolis matrix C(q, q̇) (Christoffel form, so Ṁ − 2C is skew-symmetric).
pub fn coriolis_matrix(robot: &Robot, q: &JointVector, qd: &JointVector) -> JointMatrix {
    let _ = (robot, q, qd);
    todo!("model owner")
}

/// Friction torque F(q̇): viscous plus smoothed Coulomb, N·m.
pub fn friction(robot: &Robot, qd: &JointVector) -> JointVector {
    let _ = (robot, qd);
    todo!("model owner")
}

/// Forward dynamics: q̈ = M⁻¹ (τ − C q̇ − G − F), rad/s², with the chosen terms.
pub fn forward_dynamics(
    robot: &Robot,
    q: &JointVector,
    qd: &JointVector,
    tau: &JointVector,
    terms: Terms,
) -> JointVector {
    let _ = (robot, q, qd, tau, terms);
    todo!("model owner")
}
