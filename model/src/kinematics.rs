//! Forward kinematics: every link frame and the tool pose (paper eqs. 1–3).
//!
//! Standard D-H: `link(i−1)_from_link(i) = Rz(θ_i) Tz(d_i) Tx(a_i) Rx(α_i)`; modified (Craig)
//! D-H: `Rx(α_{i−1}) Tx(a_{i−1}) Rz(θ_i) Tz(d_i)`; the general (URDF) form:
//! `origin_i · Rz(θ_i)`; θ_i = q_i + theta_offset_i. Then
//! `base_from_tool = base_from_link(n) · flange_from_tool`.
//!
//! # Examples
//!
//! ```
//! use arm_model::{kinematics, JointVector, Robot};
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let puma = Robot::builtin("puma560")?;
//! let base_from_tool = kinematics::fk(&puma, &JointVector::zeros());
//! let p = base_from_tool.translation.vector;
//! assert!((p - arm_model::Vec3::new(0.4521, -0.15005, 1.10363)).norm() < 1e-5);
//! // every link frame
//! let frames = kinematics::fk_frames(&puma, &JointVector::zeros());
//! assert_eq!(frames.base_from_link[5], base_from_tool); // no tool offset on the PUMA
//! # Ok(()) }
//! ```

use crate::trig::{sin_cos, sin_cos_exact, sin_cos_lanes, LANES};
use crate::{DhConvention, JointVector, Mat3, Robot, Transform, Vec3, MAX_JOINTS};

/// `base_from_link[i]` for i = 0..n (link i's D-H frame, i.e. after joint i), and
/// `base_from_tool` (after the tool offset). Entries past `n` are the identity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Frames {
    /// Frame of each link in the base frame.
    pub base_from_link: [Transform; MAX_JOINTS],
    /// The tool frame in the base frame.
    pub base_from_tool: Transform,
}

/// All link frames and the tool frame at `q` (rad; `q`: n meaningful entries).
pub fn fk_frames(robot: &Robot, q: &JointVector) -> Frames {
    let chain = Chain::new(robot, q);
    let mut base_from_link = [Transform::identity(); MAX_JOINTS];
    for (i, frame) in base_from_link.iter_mut().enumerate().take(robot.n()) {
        *frame = to_isometry(&chain.rot[i], &chain.pos[i]);
    }
    Frames {
        base_from_link,
        base_from_tool: to_isometry(&chain.tool_rot, &chain.tool_pos),
    }
}

/// The tool pose `base_from_tool` at `q` (translation in m).
pub fn fk(robot: &Robot, q: &JointVector) -> Transform {
    let (rot, pos) = tool_pose(robot, q);
    to_isometry(&rot, &pos)
}

/// The tool pose as a rotation matrix and a position (m): the fast path of [`fk`].
pub fn tool_pose(robot: &Robot, q: &JointVector) -> (Mat3, Vec3) {
    match (robot.convention, robot.n()) {
        (DhConvention::Standard, 6) => tool_pose_n::<6>(robot, q),
        _ => tool_pose_n::<0>(robot, q),
    }
}

/// [`tool_pose`]; `N` > 0: for exactly `N` joints (loops of a length the compiler knows),
/// `N` = 0: for any number.
#[inline(always)]
fn tool_pose_n<const N: usize>(robot: &Robot, q: &JointVector) -> (Mat3, Vec3) {
    let n = if N > 0 { N } else { robot.n() };
    let joints = &robot.joints[..n];
    let trig = trig_table(robot, q);
    let mut rot = Mat3::identity();
    let mut pos = Vec3::zeros();
    match robot.convention {
        DhConvention::Standard => {
            if n > 0 {
                // the first joint from the identity: its own rotation and origin
                rot = trig[0].rot_std();
                pos = trig[0].origin_std(&joints[0]);
            }
            for (joint, t) in joints.iter().zip(&trig).skip(1) {
                step_std(&mut rot, &mut pos, t, joint.dh.a, joint.dh.d);
            }
        }
        DhConvention::Modified => {
            for (joint, t) in joints.iter().zip(&trig) {
                pos += rot * t.origin_mod(joint);
                rot *= t.rot_mod();
            }
        }
        DhConvention::General => {
            for (joint, t) in joints.iter().zip(&trig) {
                step_general(&mut rot, &mut pos, t, &joint.origin);
            }
        }
    }
    let tool = &robot.flange_from_tool;
    if *tool == Transform::identity() {
        // rot · 𝟙 and pos + rot · 0: the same numbers
        return (rot, pos);
    }
    let tool_pos = pos + rot * tool.translation.vector;
    let tool_rot = rot * tool.rotation.to_rotation_matrix().into_inner();
    (tool_rot, tool_pos)
}

/// One standard D-H joint on the chain: `pos += rot · (a cos θ, a sin θ, d)`,
/// `rot = rot · Rz(θ) Rx(α)`. For a = 0 or d = 0, and twists of 0 or ±90° (whose sine and
/// cosine are exact 0 and ±1, `sin_cos_exact`), the terms that are exact zeros of the full
/// products are left out and the products by ±1 are copies: the same numbers as the full
/// products in nalgebra's order (`model/tests/dh_bit_identical.rs`), 12 products for the
/// rotation instead of 27.
#[inline(always)]
fn step_std(rot: &mut Mat3, pos: &mut Vec3, t: &JointTrig, a: f64, d: f64) {
    let (r0, r1, r2) = (
        rot.column(0).into_owned(),
        rot.column(1).into_owned(),
        rot.column(2).into_owned(),
    );
    *pos += if a == 0.0 {
        r2 * d
    } else if d == 0.0 {
        r0 * (a * t.c) + r1 * (a * t.s)
    } else {
        r0 * (a * t.c) + r1 * (a * t.s) + r2 * d
    };
    if t.sa == 0.0 && t.ca == 1.0 {
        // α = 0: rot · Rz(θ)
        let x = r0 * t.c + r1 * t.s;
        let y = r1 * t.c - r0 * t.s;
        *rot = Mat3::from_columns(&[x, y, r2]);
    } else if t.ca == 0.0 && (t.sa == 1.0 || t.sa == -1.0) {
        // α = ±90°: the second column is ±r2, the third ∓ the second of rot · Rz(θ)
        let x = r0 * t.c + r1 * t.s;
        let y = r1 * t.c - r0 * t.s;
        *rot = if t.sa == 1.0 {
            Mat3::from_columns(&[x, r2, -y])
        } else {
            Mat3::from_columns(&[x, -r2, y])
        };
    } else {
        *rot *= t.rot_std();
    }
}

/// One joint of the general form on the chain: `pos += rot · xyz`, `rot = rot · origin · Rz(θ)`.
/// A URDF's fixed placements are mostly turns about x by 0 or ±90° (an axis along y or z, an
/// rpy of ±π/2): for those, and for zero offsets, the terms that are exact zeros of the full
/// products are left out and the products by ±1 are copies, as in [`step_std`]; any other
/// placement takes the full products.
#[inline(always)]
fn step_general(rot: &mut Mat3, pos: &mut Vec3, t: &JointTrig, origin: &crate::Origin) {
    let p = &origin.xyz;
    *pos += match (p.x == 0.0, p.y == 0.0) {
        (true, true) => rot.column(2) * p.z,
        (false, true) if p.z == 0.0 => rot.column(0) * p.x,
        _ => *rot * p,
    };
    *rot = t.after_rz(&Turn::of(&origin.rot).after(rot, &origin.rot));
}

/// A general joint's fixed placement rotation `f`, by what the products with it may leave out.
/// A URDF's placements are mostly the identity or a quarter turn about x (an axis along y or
/// z, an rpy of ±π/2, imported exactly): then `f · v` and `fᵀ · v` are copies and negations,
/// the same numbers as the full products, whose other terms are exact zeros.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Turn {
    /// f = 𝟙.
    Identity,
    /// f = Rx(+90°).
    XPlus90,
    /// f = Rx(−90°).
    XMinus90,
    /// Anything else: full products.
    General,
}

impl Turn {
    /// What `f` is, by its exact entries.
    pub fn of(f: &Mat3) -> Turn {
        if f.column(0) != Vec3::x() || f[(0, 1)] != 0.0 || f[(0, 2)] != 0.0 {
            return Turn::General;
        }
        match (f[(1, 1)], f[(2, 1)], f[(1, 2)], f[(2, 2)]) {
            (1.0, 0.0, 0.0, 1.0) => Turn::Identity,
            (0.0, 1.0, -1.0, 0.0) => Turn::XPlus90,
            (0.0, -1.0, 1.0, 0.0) => Turn::XMinus90,
            _ => Turn::General,
        }
    }

    /// Every joint's placement, once per call of an algorithm (entries past n: identity).
    pub fn table(robot: &Robot) -> [Turn; MAX_JOINTS] {
        let mut turns = [Turn::Identity; MAX_JOINTS];
        for (turn, joint) in turns.iter_mut().zip(&robot.joints) {
            *turn = Turn::of(&joint.origin.rot);
        }
        turns
    }

    /// f · v, with `f` the placement this turn was taken of.
    #[inline(always)]
    pub fn mul(self, f: &Mat3, v: &Vec3) -> Vec3 {
        match self {
            Turn::Identity => *v,
            Turn::XPlus90 => Vec3::new(v.x, -v.z, v.y),
            Turn::XMinus90 => Vec3::new(v.x, v.z, -v.y),
            Turn::General => f * v,
        }
    }

    /// m · f: for the quarter turns, m's columns copied and negated.
    #[inline(always)]
    pub fn after(self, m: &Mat3, f: &Mat3) -> Mat3 {
        let col = |j: usize| m.column(j).into_owned();
        match self {
            Turn::Identity => *m,
            Turn::XPlus90 => Mat3::from_columns(&[col(0), col(2), -col(1)]),
            Turn::XMinus90 => Mat3::from_columns(&[col(0), -col(2), col(1)]),
            Turn::General => m * f,
        }
    }

    /// fᵀ · v.
    #[inline(always)]
    pub fn tr_mul(self, f: &Mat3, v: &Vec3) -> Vec3 {
        match self {
            Turn::Identity => *v,
            Turn::XPlus90 => Vec3::new(v.x, v.z, -v.y),
            Turn::XMinus90 => Vec3::new(v.x, -v.z, v.y),
            Turn::General => f.tr_mul(v),
        }
    }
}

pub(crate) fn to_isometry(rot: &Mat3, pos: &Vec3) -> Transform {
    let r = nalgebra::Rotation3::from_matrix_unchecked(*rot);
    Transform::from_parts(
        nalgebra::Translation3::from(*pos),
        nalgebra::UnitQuaternion::from_rotation_matrix(&r),
    )
}

/// The trigonometry of one joint at one angle: θ = q + offset and the twist α.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct JointTrig {
    pub c: f64,
    pub s: f64,
    pub ca: f64,
    pub sa: f64,
}

impl JointTrig {
    #[inline(always)]
    pub fn new(joint: &crate::Joint, q: f64) -> JointTrig {
        let (s, c) = sin_cos(q + joint.dh.theta_offset);
        JointTrig::with_angle(joint, s, c)
    }

    /// From the sine and cosine of θ = q + offset; the twist's come exact (`sin_cos_exact`).
    #[inline(always)]
    fn with_angle(joint: &crate::Joint, s: f64, c: f64) -> JointTrig {
        let (sa, ca) = sin_cos_exact(joint.dh.alpha);
        JointTrig { c, s, ca, sa }
    }

    /// Standard D-H: `parent_from_child` rotation Rz(θ)·Rx(α).
    #[inline(always)]
    pub fn rot_std(&self) -> Mat3 {
        let JointTrig { c, s, ca, sa } = *self;
        Mat3::new(c, -s * ca, s * sa, s, c * ca, -c * sa, 0.0, sa, ca)
    }

    /// Standard D-H: the child origin in the parent frame.
    #[inline(always)]
    pub fn origin_std(&self, joint: &crate::Joint) -> Vec3 {
        Vec3::new(joint.dh.a * self.c, joint.dh.a * self.s, joint.dh.d)
    }

    /// Modified D-H: `parent_from_child` rotation Rx(α)·Rz(θ).
    #[inline(always)]
    pub fn rot_mod(&self) -> Mat3 {
        let JointTrig { c, s, ca, sa } = *self;
        Mat3::new(c, -s, 0.0, ca * s, ca * c, -sa, sa * s, sa * c, ca)
    }

    /// Modified D-H: the child origin in the parent frame.
    #[inline(always)]
    pub fn origin_mod(&self, joint: &crate::Joint) -> Vec3 {
        Vec3::new(joint.dh.a, -self.sa * joint.dh.d, self.ca * joint.dh.d)
    }

    /// `m · Rz(θ)`: the columns of `m` turned by θ about its z column.
    #[inline(always)]
    pub fn after_rz(&self, m: &Mat3) -> Mat3 {
        let (c, s) = (self.c, self.s);
        let (x, y) = (m.column(0), m.column(1));
        let nx = x * c + y * s;
        let ny = y * c - x * s;
        Mat3::from_columns(&[nx, ny, m.column(2).into_owned()])
    }

    /// General form: Rᵀ v with R = origin · Rz(θ) (`turn`: what `origin` is).
    #[inline(always)]
    pub fn tmul_gen(&self, origin: &Mat3, turn: Turn, v: &Vec3) -> Vec3 {
        let u = turn.tr_mul(origin, v);
        Vec3::new(
            self.c * u.x + self.s * u.y,
            -self.s * u.x + self.c * u.y,
            u.z,
        )
    }

    /// General form: R v with R = origin · Rz(θ) (`turn`: what `origin` is).
    #[inline(always)]
    pub fn mul_gen(&self, origin: &Mat3, turn: Turn, v: &Vec3) -> Vec3 {
        let u = Vec3::new(
            self.c * v.x - self.s * v.y,
            self.s * v.x + self.c * v.y,
            v.z,
        );
        turn.mul(origin, &u)
    }

    /// Standard: Rᵀ v with R = Rz(θ) Rx(α).
    #[inline(always)]
    pub fn tmul_std(&self, v: &Vec3) -> Vec3 {
        let x = self.c * v.x + self.s * v.y;
        let y = -self.s * v.x + self.c * v.y;
        Vec3::new(x, self.ca * y + self.sa * v.z, -self.sa * y + self.ca * v.z)
    }

    /// Standard: R v with R = Rz(θ) Rx(α).
    #[inline(always)]
    pub fn mul_std(&self, v: &Vec3) -> Vec3 {
        let y = self.ca * v.y - self.sa * v.z;
        let z = self.sa * v.y + self.ca * v.z;
        Vec3::new(self.c * v.x - self.s * y, self.s * v.x + self.c * y, z)
    }

    /// Modified: Rᵀ v with R = Rx(α) Rz(θ).
    #[inline(always)]
    pub fn tmul_mod(&self, v: &Vec3) -> Vec3 {
        let y = self.ca * v.y + self.sa * v.z;
        let z = -self.sa * v.y + self.ca * v.z;
        Vec3::new(self.c * v.x + self.s * y, -self.s * v.x + self.c * y, z)
    }

    /// Modified: R v with R = Rx(α) Rz(θ).
    #[inline(always)]
    pub fn mul_mod(&self, v: &Vec3) -> Vec3 {
        let x = self.c * v.x - self.s * v.y;
        let y = self.s * v.x + self.c * v.y;
        Vec3::new(x, self.ca * y - self.sa * v.z, self.sa * y + self.ca * v.z)
    }
}

/// The trigonometry of every joint at `q`, all angles in one pass (`sin_cos_lanes`); entries
/// past n are default.
#[inline(always)]
pub(crate) fn trig_table(robot: &Robot, q: &JointVector) -> [JointTrig; MAX_JOINTS] {
    let mut theta = [0.0; LANES];
    for (i, joint) in robot.joints.iter().enumerate() {
        theta[i] = q[i] + joint.dh.theta_offset;
    }
    let (s, c) = sin_cos_lanes(&theta);
    let mut trig = [JointTrig::default(); MAX_JOINTS];
    for (i, joint) in robot.joints.iter().enumerate() {
        trig[i] = JointTrig::with_angle(joint, s[i], c[i]);
    }
    trig
}

/// The chain in the base frame: link frames, joint axes and a point on each axis.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Chain {
    pub n: usize,
    /// `base_from_link[i]` rotation.
    pub rot: [Mat3; MAX_JOINTS],
    /// `base_from_link[i]` origin, m.
    pub pos: [Vec3; MAX_JOINTS],
    /// Joint i's axis (unit), base frame.
    pub axis: [Vec3; MAX_JOINTS],
    /// A point on joint i's axis, base frame, m.
    pub point: [Vec3; MAX_JOINTS],
    pub tool_rot: Mat3,
    pub tool_pos: Vec3,
}

impl Chain {
    pub fn new(robot: &Robot, q: &JointVector) -> Chain {
        let n = robot.n();
        let mut chain = Chain {
            n,
            rot: [Mat3::identity(); MAX_JOINTS],
            pos: [Vec3::zeros(); MAX_JOINTS],
            axis: [Vec3::z(); MAX_JOINTS],
            point: [Vec3::zeros(); MAX_JOINTS],
            tool_rot: Mat3::identity(),
            tool_pos: Vec3::zeros(),
        };
        let trig = trig_table(robot, q);
        let mut rot = Mat3::identity();
        let mut pos = Vec3::zeros();
        for (i, (joint, t)) in robot.joints.iter().zip(&trig).enumerate() {
            match robot.convention {
                DhConvention::Standard => {
                    chain.axis[i] = rot.column(2).into_owned();
                    chain.point[i] = pos;
                    pos += rot * t.origin_std(joint);
                    rot *= t.rot_std();
                }
                DhConvention::Modified => {
                    pos += rot * t.origin_mod(joint);
                    rot *= t.rot_mod();
                    chain.axis[i] = rot.column(2).into_owned();
                    chain.point[i] = pos;
                }
                DhConvention::General => {
                    step_general(&mut rot, &mut pos, t, &joint.origin);
                    chain.axis[i] = rot.column(2).into_owned();
                    chain.point[i] = pos;
                }
            }
            chain.rot[i] = rot;
            chain.pos[i] = pos;
        }
        let tool = &robot.flange_from_tool;
        chain.tool_pos = pos + rot * tool.translation.vector;
        chain.tool_rot = rot * tool.rotation.to_rotation_matrix().into_inner();
        chain
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Origin;
    use nalgebra::{Rotation3, UnitQuaternion};

    #[test]
    fn a_general_joint_gives_the_numbers_of_the_full_products_for_every_placement() {
        let turn = |axis: Vec3, angle: f64| {
            Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(axis), angle)
        };
        let placements = [
            Mat3::identity(),
            Mat3::new(1.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 1.0, 0.0), // Rx(+90°), exact
            Mat3::new(1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, -1.0, 0.0), // Rx(−90°), exact
            turn(Vec3::x(), 0.3).into_inner(),
            turn(Vec3::y(), std::f64::consts::FRAC_PI_2).into_inner(),
            turn(Vec3::new(0.2, -0.5, 0.8), 1.1).into_inner(),
        ];
        let offsets = [
            Vec3::zeros(),
            Vec3::new(0.0, 0.0, 0.089),
            Vec3::new(-0.425, 0.0, 0.0),
            Vec3::new(0.0, 0.082, 0.095),
            Vec3::new(0.1, -0.2, 0.3),
        ];
        for k in 0..20 {
            let before =
                UnitQuaternion::from_euler_angles(0.3 * k as f64, -0.7 + 0.1 * k as f64, 1.3)
                    .to_rotation_matrix()
                    .into_inner();
            let at = Vec3::new(0.1 * k as f64, -0.3, 0.7);
            let (sin, cos) = (-2.0 + 0.23 * k as f64).sin_cos();
            let t = JointTrig {
                c: cos,
                s: sin,
                ca: 1.0,
                sa: 0.0,
            };
            for rot in placements {
                for xyz in offsets {
                    let origin = Origin { xyz, rot };
                    let (mut r, mut p) = (before, at);
                    step_general(&mut r, &mut p, &t, &origin);
                    assert_eq!(p, at + before * xyz, "offset {xyz:?}");
                    assert_eq!(r, t.after_rz(&(before * rot)), "placement {rot:?}");
                }
            }
        }
    }

    #[test]
    fn a_turn_gives_the_numbers_of_the_full_products_and_knows_its_placement() {
        let quarter = std::f64::consts::FRAC_PI_2;
        let exact = [
            (Mat3::identity(), Turn::Identity),
            (
                Mat3::new(1.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 1.0, 0.0),
                Turn::XPlus90,
            ),
            (
                Mat3::new(1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, -1.0, 0.0),
                Turn::XMinus90,
            ),
            // a quarter turn about x in floating point is not exact: full products
            (
                Rotation3::from_axis_angle(&Vec3::x_axis(), quarter).into_inner(),
                Turn::General,
            ),
            (
                Rotation3::from_axis_angle(&Vec3::y_axis(), quarter).into_inner(),
                Turn::General,
            ),
        ];
        for (f, turn) in exact {
            assert_eq!(Turn::of(&f), turn, "{f:?}");
            for k in 0..10 {
                let v = Vec3::new(0.3 * k as f64 - 1.0, 2.0 - 0.7 * k as f64, 0.11 * k as f64);
                assert_eq!(turn.mul(&f, &v), f * v);
                assert_eq!(turn.tr_mul(&f, &v), f.transpose() * v);
            }
            let m = UnitQuaternion::from_euler_angles(0.4, -1.1, 2.3)
                .to_rotation_matrix()
                .into_inner();
            assert_eq!(turn.after(&m, &f), m * f);
        }
    }
}
