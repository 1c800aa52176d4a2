//! The reference for [`super::mass_matrix`]'s tests: the same D-H recursion with every
//! rotation a full product (`JointTrig::mul_std`, `mul_mod`, and a full `Rx` of the inertia),
//! as the mass matrix was computed before its twists were special-cased.

use super::Sym3;
use crate::kinematics::JointTrig;
use crate::{DhConvention, JointMatrix, Robot, Vec3, MAX_JOINTS};

/// M(q) by the reference recursion, kg·m², from a trig table (the general form: the model's own).
pub(crate) fn mass_matrix(robot: &Robot, trig: &[JointTrig; MAX_JOINTS]) -> JointMatrix {
    match robot.convention {
        DhConvention::Standard => crba::<false>(robot, trig),
        DhConvention::Modified => crba::<true>(robot, trig),
        DhConvention::General => super::crba_general(robot, trig),
    }
}

impl Sym3 {
    /// Rx(c, s) · self · Rxᵀ, the full product.
    #[inline(always)]
    fn rot_x_full(&self, c: f64, s: f64) -> Sym3 {
        if s == 0.0 && c == 1.0 {
            return *self;
        }
        let (cc, ss, cs) = (c * c, s * s, c * s);
        Sym3 {
            xx: self.xx,
            yy: cc * self.yy - 2.0 * cs * self.yz + ss * self.zz,
            zz: ss * self.yy + 2.0 * cs * self.yz + cc * self.zz,
            xy: c * self.xy - s * self.xz,
            xz: s * self.xy + c * self.xz,
            yz: cs * (self.yy - self.zz) + (cc - ss) * self.yz,
        }
    }
}

#[inline(always)]
fn crba<const MODIFIED: bool>(robot: &Robot, trig: &[JointTrig; MAX_JOINTS]) -> JointMatrix {
    let n = robot.n();
    let mut origin = [Vec3::zeros(); MAX_JOINTS]; // o(i) in frame i−1
    let mut s_ang = [Vec3::zeros(); MAX_JOINTS]; // motion subspace of joint i, frame i
    let mut s_lin = [Vec3::zeros(); MAX_JOINTS]; //   (velocity of o(i) per unit q̇_i)
    let mut mass = [0.0; MAX_JOINTS];
    let mut first = [Vec3::zeros(); MAX_JOINTS]; // m·c, frame i
    let mut rot_inertia = [Sym3::default(); MAX_JOINTS]; // about o(i), frame i

    for (i, joint) in robot.joints.iter().enumerate() {
        let t = trig[i];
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
        let link = &joint.inertial;
        let c = link.com;
        mass[i] = link.mass;
        first[i] = c * link.mass;
        // about the origin: I_c + m (|c|² 𝟙 − c cᵀ) = shift of I_c by p = c with h = 0
        rot_inertia[i] = Sym3::from_mat(&link.inertia).shifted(link.mass, &Vec3::zeros(), &c);
    }

    let mut m = JointMatrix::identity();
    for i in (0..n).rev() {
        let (w, v) = (s_ang[i], s_lin[i]);
        let mut f = v * mass[i] + w.cross(&first[i]);
        let mut nn = rot_inertia[i].mul(&w) + first[i].cross(&v);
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
            let (h, rotated) = if MODIFIED {
                (
                    t.mul_mod(&first[i]),
                    rot_inertia[i].rot_z(t.c, t.s).rot_x_full(t.ca, t.sa),
                )
            } else {
                (
                    t.mul_std(&first[i]),
                    rot_inertia[i].rot_x_full(t.ca, t.sa).rot_z(t.c, t.s),
                )
            };
            let p = origin[i];
            let mi = mass[i];
            mass[i - 1] += mi;
            first[i - 1] += h + p * mi;
            rot_inertia[i - 1] = rot_inertia[i - 1].add(&rotated.shifted(mi, &h, &p));
        }
    }
    m
}
