//! Inverse dynamics by the recursive Newton–Euler algorithm.
//!
//! The recursion runs in the D-H link frames (standard: Corke's form, the joint axis through
//! the parent's origin; modified: Craig's form, the axis through the link's own origin; the
//! general form like the modified one, with a full origin rotation in place of Rx(α)), with
//! gravity entered as an upward acceleration of the base. Armature adds `armature_i · q̈_i`;
//! friction is [`crate::dynamics::friction`].
//!
//! # Examples
//!
//! ```
//! use arm_model::rnea::{rnea, rnea_with, Terms};
//! use arm_model::{JointVector, Robot};
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let puma = Robot::builtin("puma560")?;
//! let q = JointVector::zeros();
//! let qd = JointVector::from_column_slice(&[0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
//! let qdd = JointVector::zeros();
//! let tau = rnea(&puma, &q, &qd, &qdd); // gravity, Coriolis and friction
//! let tau_rigid = rnea_with(&puma, &q, &qd, &qdd, Terms::NO_FRICTION);
//! assert!(tau[0] > tau_rigid[0]); // Coulomb and viscous friction oppose q̇₁ > 0
//! # Ok(()) }
//! ```

use crate::kinematics::{trig_table, JointTrig, Turn};
use crate::{DhConvention, JointVector, Robot, Vec3, MAX_JOINTS};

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

/// Inverse dynamics with the chosen terms: τ = M q̈ + C q̇ [+ G] [+ F], armature always
/// included, N·m (`q`, `qd`, `qdd`: n meaningful entries; entries past n of τ are 0).
/// `rnea_with(q, q̇, 0, Terms::INERTIAL)` is [`crate::dynamics::coriolis`];
/// `rnea_with(q, 0, 0, Terms::NO_FRICTION)` is [`crate::dynamics::gravity`].
pub fn rnea_with(
    robot: &Robot,
    q: &JointVector,
    qd: &JointVector,
    qdd: &JointVector,
    terms: Terms,
) -> JointVector {
    debug_assert!(robot.n() <= MAX_JOINTS);
    rnea_with_trig(robot, &trig_table(robot, q), qd, qdd, terms)
}

/// [`rnea_with`] from a precomputed trig table (shared with CRBA by forward dynamics).
pub(crate) fn rnea_with_trig(
    robot: &Robot,
    trig: &[JointTrig; MAX_JOINTS],
    qd: &JointVector,
    qdd: &JointVector,
    terms: Terms,
) -> JointVector {
    let mut tau = match robot.convention {
        DhConvention::Standard => rnea_rigid::<false, true>(robot, trig, qd, qdd, terms.gravity),
        DhConvention::Modified => rnea_rigid::<true, true>(robot, trig, qd, qdd, terms.gravity),
        DhConvention::General => rnea_general::<true>(robot, trig, qd, qdd, terms.gravity),
    };
    for (i, joint) in robot.joints.iter().enumerate() {
        tau[i] += joint.armature * qdd[i];
    }
    if terms.friction {
        tau += crate::dynamics::friction(robot, qd);
    }
    tau
}

/// The gravity torque alone: [`rnea_rigid`] at rest, with every velocity term skipped.
pub(crate) fn gravity_torque(robot: &Robot, q: &JointVector) -> JointVector {
    let trig = trig_table(robot, q);
    let zero = JointVector::zeros();
    match robot.convention {
        DhConvention::Standard => rnea_rigid::<false, false>(robot, &trig, &zero, &zero, true),
        DhConvention::Modified => rnea_rigid::<true, false>(robot, &trig, &zero, &zero, true),
        DhConvention::General => rnea_general::<false>(robot, &trig, &zero, &zero, true),
    }
}

/// The force and the moment (about the link-frame origin) that accelerate one link, given the
/// acceleration of its frame origin, its angular velocity and acceleration (link frame).
#[inline(always)]
fn link_wrench(link: &crate::Inertial, acc: &Vec3, w: &Vec3, dw: &Vec3) -> (Vec3, Vec3) {
    let c = link.com;
    let acc_com = acc + dw.cross(&c) + w.cross(&w.cross(&c));
    let f = acc_com * link.mass;
    let iw = link.inertia * w;
    (f, link.inertia * dw + w.cross(&iw) + c.cross(&f))
}

/// Rigid-body RNEA of the general joint form (each joint `origin · Rz(θ)`, the axis through the
/// link's own origin), without armature or friction. `MOVING = false` assumes q̇ = q̈ = 0.
#[inline(always)]
fn rnea_general<const MOVING: bool>(
    robot: &Robot,
    trig: &[JointTrig; MAX_JOINTS],
    qd: &JointVector,
    qdd: &JointVector,
    gravity: bool,
) -> JointVector {
    let n = robot.n();
    let turns = Turn::table(robot);
    let mut force = [Vec3::zeros(); MAX_JOINTS];
    let mut moment = [Vec3::zeros(); MAX_JOINTS];
    let mut w = Vec3::zeros();
    let mut dw = Vec3::zeros();
    let mut acc = if gravity {
        -robot.gravity
    } else {
        Vec3::zeros()
    };
    for (i, joint) in robot.joints.iter().enumerate() {
        let t = trig[i];
        let (rot, p, turn) = (&joint.origin.rot, joint.origin.xyz, turns[i]);
        let link = &joint.inertial;
        let c = link.com;
        if !MOVING {
            acc = t.tmul_gen(rot, turn, &acc);
            let f = acc * link.mass;
            force[i] = f;
            moment[i] = c.cross(&f);
            continue;
        }
        acc = t.tmul_gen(rot, turn, &(acc + dw.cross(&p) + w.cross(&w.cross(&p))));
        let wp = t.tmul_gen(rot, turn, &w);
        let spin = Vec3::new(0.0, 0.0, qd[i]);
        w = wp + spin;
        dw = t.tmul_gen(rot, turn, &dw) + wp.cross(&spin) + Vec3::new(0.0, 0.0, qdd[i]);
        (force[i], moment[i]) = link_wrench(link, &acc, &w, &dw);
    }
    let mut tau = JointVector::zeros();
    let mut f = Vec3::zeros(); // force on link i+1 from link i, frame i+1
    let mut m = Vec3::zeros(); // its moment about o(i+1), frame i+1
    for i in (0..n).rev() {
        let (fi, mi) = if i + 1 < n {
            let next = &robot.joints[i + 1].origin;
            let t = &trig[i + 1];
            let turn = turns[i + 1];
            let fc = t.mul_gen(&next.rot, turn, &f);
            (
                force[i] + fc,
                moment[i] + t.mul_gen(&next.rot, turn, &m) + next.xyz.cross(&fc),
            )
        } else {
            (force[i], moment[i])
        };
        tau[i] = mi.z;
        m = mi;
        f = fi;
    }
    tau
}

/// Rigid-body RNEA without armature or friction. `MODIFIED` selects the D-H convention;
/// `MOVING = false` assumes q̇ = q̈ = 0 and skips every velocity term.
#[inline(always)]
fn rnea_rigid<const MODIFIED: bool, const MOVING: bool>(
    robot: &Robot,
    trig: &[JointTrig; MAX_JOINTS],
    qd: &JointVector,
    qdd: &JointVector,
    gravity: bool,
) -> JointVector {
    let n = robot.n();
    // Per joint: standard: o(i−1) → o(i) in frame i; modified: o(i) in frame i−1.
    let mut offset = [Vec3::zeros(); MAX_JOINTS];
    let mut force = [Vec3::zeros(); MAX_JOINTS];
    let mut moment = [Vec3::zeros(); MAX_JOINTS];

    let mut w = Vec3::zeros();
    let mut dw = Vec3::zeros();
    let mut acc = if gravity {
        -robot.gravity
    } else {
        Vec3::zeros()
    };
    for (i, joint) in robot.joints.iter().enumerate() {
        let t = trig[i];
        let (a, d) = (joint.dh.a, joint.dh.d);
        let link = &joint.inertial;
        if !MOVING {
            acc = if MODIFIED {
                t.tmul_mod(&acc)
            } else {
                t.tmul_std(&acc)
            };
            offset[i] = if MODIFIED {
                Vec3::new(a, -t.sa * d, t.ca * d)
            } else {
                Vec3::new(a, d * t.sa, d * t.ca)
            };
            let f = acc * link.mass;
            force[i] = f;
            moment[i] = link.com.cross(&f);
            continue;
        }
        if MODIFIED {
            let p = Vec3::new(a, -t.sa * d, t.ca * d);
            acc = t.tmul_mod(&(acc + dw.cross(&p) + w.cross(&w.cross(&p))));
            let wp = t.tmul_mod(&w);
            let spin = Vec3::new(0.0, 0.0, qd[i]);
            w = wp + spin;
            dw = t.tmul_mod(&dw) + wp.cross(&spin) + Vec3::new(0.0, 0.0, qdd[i]);
            offset[i] = p;
        } else {
            let z = Vec3::new(0.0, t.sa, t.ca);
            let r = Vec3::new(a, d * t.sa, d * t.ca);
            let wp = t.tmul_std(&w);
            let spin = z * qd[i];
            w = wp + spin;
            dw = t.tmul_std(&dw) + z * qdd[i] + wp.cross(&spin);
            acc = dw.cross(&r) + w.cross(&w.cross(&r)) + t.tmul_std(&acc);
            offset[i] = r;
        }
        (force[i], moment[i]) = link_wrench(link, &acc, &w, &dw);
    }

    let mut tau = JointVector::zeros();
    let mut f = Vec3::zeros(); // force on link i+1 from link i, frame i+1
    let mut m = Vec3::zeros(); // its moment: standard about o(i); modified about o(i+1)
    for i in (0..n).rev() {
        let (fi, mi) = if i + 1 < n {
            let t = &trig[i + 1];
            if MODIFIED {
                let fc = t.mul_mod(&f);
                (
                    force[i] + fc,
                    moment[i] + t.mul_mod(&m) + offset[i + 1].cross(&fc),
                )
            } else {
                (force[i] + t.mul_std(&f), moment[i] + t.mul_std(&m))
            }
        } else {
            (force[i], moment[i])
        };
        if MODIFIED {
            tau[i] = mi.z;
            m = mi;
        } else {
            // moment about o(i−1), the point where joint i's axis crosses
            let about_axis = mi + offset[i].cross(&fi);
            let t = &trig[i];
            tau[i] = t.sa * about_axis.y + t.ca * about_axis.z;
            m = about_axis;
        }
        f = fi;
    }
    tau
}
