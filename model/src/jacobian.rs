//! The geometric Jacobian of the tool point.

use crate::{Jacobian, JointVector, Robot};

/// Geometric Jacobian at `q`: `[v; ω] = J q̇`, tool point, base-frame axes. Columns past `n` are zero.
pub fn jacobian(robot: &Robot, q: &JointVector) -> Jacobian {
    let _ = (robot, q);
    todo!("model owner")
}
