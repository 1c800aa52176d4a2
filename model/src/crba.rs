//! The joint-space mass matrix (composite rigid body algorithm).

use crate::{JointMatrix, JointVector, Robot};

/// M(q) with armature on the diagonal, kg·m². The block past `n` is the identity.
pub fn mass_matrix(robot: &Robot, q: &JointVector) -> JointMatrix {
    let _ = (robot, q);
    todo!("model owner")
}
