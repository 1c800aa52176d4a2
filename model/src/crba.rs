//! The joint-space mass matrix (composite rigid body algorithm).
//!
//! Composite inertias (mass, first moment and rotational inertia about the link-frame origin)
//! are accumulated from the tip, and each column is the composite's reaction to a unit motion
//! of its joint, carried back to the base. Equivalent to `n` calls of
//! `rnea_with(q, 0, e_i, Terms::INERTIAL)`, about ten times cheaper.
//!
//! # Examples
//!
//! ```
//! use arm_model::{crba, JointVector, Robot};
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let puma = Robot::builtin("puma560")?;
//! let m = crba::mass_matrix(&puma, &JointVector::zeros());
//! assert!((m[(0, 0)] - 3.96113).abs() < 1e-4); // armature included
//! assert_eq!(m[(6, 6)], 1.0); // the block past n is the identity
//! # Ok(()) }
//! ```

use crate::kinematics::JointTrig;
use crate::{DhConvention, JointMatrix, JointVector, Mat3, Robot, Vec3, MAX_JOINTS};

/// M(q) with armature on the diagonal, kg·m². The block past `n` is the identity.
pub fn mass_matrix(robot: &Robot, q: &JointVector) -> JointMatrix {
    match robot.convention {
        DhConvention::Standard => crba::<false>(robot, q),
        DhConvention::Modified => crba::<true>(robot, q),
    }
}

#[inline(always)]
fn crba<const MODIFIED: bool>(robot: &Robot, q: &JointVector) -> JointMatrix {
    let n = robot.n();
    let mut trig = [JointTrig::default(); MAX_JOINTS];
    let mut origin = [Vec3::zeros(); MAX_JOINTS]; // o(i) in frame i−1
    let mut s_ang = [Vec3::zeros(); MAX_JOINTS]; // motion subspace of joint i, frame i
    let mut s_lin = [Vec3::zeros(); MAX_JOINTS]; //   (velocity of o(i) per unit q̇_i)
    let mut mass = [0.0; MAX_JOINTS];
    let mut first = [Vec3::zeros(); MAX_JOINTS]; // m·c, frame i
    let mut rot_inertia = [Mat3::zeros(); MAX_JOINTS]; // about o(i), frame i

    for (i, joint) in robot.joints.iter().enumerate() {
        let t = JointTrig::new(joint, q[i]);
        let (a, d) = (joint.dh.a, joint.dh.d);
        if MODIFIED {
            origin[i] = Vec3::new(a, -t.sa * d, t.ca * d);
            s_ang[i] = Vec3::z();
            s_lin[i] = Vec3::zeros();
        } else {
            origin[i] = Vec3::new(a * t.c, a * t.s, d);
            let z = Vec3::new(0.0, t.sa, t.ca);
            s_ang[i] = z;
            s_lin[i] = z.cross(&Vec3::new(a, d * t.sa, d * t.ca));
        }
        trig[i] = t;
        let link = &joint.inertial;
        let c = link.com;
        mass[i] = link.mass;
        first[i] = c * link.mass;
        rot_inertia[i] =
            link.inertia + (Mat3::identity() * c.norm_squared() - c * c.transpose()) * link.mass;
    }

    let mut m = JointMatrix::identity();
    for i in (0..n).rev() {
        let (w, v) = (s_ang[i], s_lin[i]);
        let mut f = v * mass[i] + w.cross(&first[i]);
        let mut nn = rot_inertia[i] * w + first[i].cross(&v);
        m[(i, i)] = w.dot(&nn) + v.dot(&f) + robot.joints[i].armature;
        for j in (0..i).rev() {
            let t = &trig[j + 1];
            let (fr, nr) = if MODIFIED {
                (t.mul_mod(&f), t.mul_mod(&nn))
            } else {
                (t.mul_std(&f), t.mul_std(&nn))
            };
            f = fr;
            nn = nr + origin[j + 1].cross(&fr);
            let mji = s_ang[j].dot(&nn) + s_lin[j].dot(&f);
            m[(j, i)] = mji;
            m[(i, j)] = mji;
        }
        if i > 0 {
            let t = &trig[i];
            let r = if MODIFIED { t.rot_mod() } else { t.rot_std() };
            let p = origin[i];
            let h = r * first[i];
            let mi = mass[i];
            mass[i - 1] += mi;
            first[i - 1] += h + p * mi;
            let hp = h * p.transpose();
            rot_inertia[i - 1] += r * rot_inertia[i] * r.transpose()
                + Mat3::identity() * (2.0 * h.dot(&p) + mi * p.norm_squared())
                - hp
                - hp.transpose()
                - p * p.transpose() * mi;
        }
    }
    m
}
