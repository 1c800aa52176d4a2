//! The geometric Jacobian of the tool point.
//!
//! # Examples
//!
//! ```
//! use arm_model::{jacobian, JointVector, Robot};
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let ur5 = Robot::builtin("ur5")?;
//! let q = JointVector::from_column_slice(&[0.1, -1.0, 1.2, -0.3, 0.5, 0.2, 0.0]);
//! let j = jacobian::jacobian(&ur5, &q);
//! let qd = JointVector::from_column_slice(&[0.1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
//! let twist = j * qd; // [v; ω] of the tool, base frame
//! assert!((twist[5] - 0.1).abs() < 1e-12); // joint 1 turns about the base z axis
//! # Ok(()) }
//! ```

use crate::kinematics::Chain;
use crate::{Jacobian, JointVector, Robot};

/// Geometric Jacobian at `q`: `[v; ω] = J q̇`, tool point, base-frame axes. Columns past `n` are zero.
pub fn jacobian(robot: &Robot, q: &JointVector) -> Jacobian {
    let chain = Chain::new(robot, q);
    jacobian_of_chain(&chain)
}

pub(crate) fn jacobian_of_chain(chain: &Chain) -> Jacobian {
    let mut j = Jacobian::zeros();
    for i in 0..chain.n {
        let z = chain.axis[i];
        let v = z.cross(&(chain.tool_pos - chain.point[i]));
        j[(0, i)] = v.x;
        j[(1, i)] = v.y;
        j[(2, i)] = v.z;
        j[(3, i)] = z.x;
        j[(4, i)] = z.y;
        j[(5, i)] = z.z;
    }
    j
}
