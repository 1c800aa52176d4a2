//! The joint-space mass matrix (composite rigid body algorithm).
//!
//! Composite inertias (mass, first moment and rotational inertia about the link-frame origin)
//! are accumulated from the tip, and each column is the composite's reaction to a unit motion
//! of its joint, carried back to the base. Equivalent to `n` calls of
//! `rnea_with(q, 0, e_i, Terms::INERTIAL)`, about ten times cheaper. In the D-H forms the
//! composites come first, then every column is carried back one frame at a time (the columns
//! of one frame change are independent and can overlap in the CPU), the turns through a twist
//! of 0 or ±90° are signed permutations and the dot with a joint's motion skips its zero
//! components: the same numbers as full products in the old order (`reference`, the tests).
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

use crate::kinematics::{trig_table, JointTrig};
use crate::{DhConvention, JointMatrix, JointVector, Mat3, Robot, Vec3, MAX_JOINTS};

#[cfg(test)]
mod reference;

/// M(q) with armature on the diagonal, kg·m². The block past `n` is the identity.
pub fn mass_matrix(robot: &Robot, q: &JointVector) -> JointMatrix {
    mass_matrix_with_trig(robot, &trig_table(robot, q))
}

/// [`mass_matrix`] from a precomputed trig table (shared with RNEA by forward dynamics).
pub(crate) fn mass_matrix_with_trig(robot: &Robot, trig: &[JointTrig; MAX_JOINTS]) -> JointMatrix {
    match robot.convention {
        DhConvention::Standard => crba::<false>(robot, trig),
        DhConvention::Modified => crba::<true>(robot, trig),
        DhConvention::General => crba_general(robot, trig),
    }
}

/// A symmetric 3×3 matrix (rotational inertia), six numbers.
#[derive(Debug, Clone, Copy, Default)]
struct Sym3 {
    xx: f64,
    yy: f64,
    zz: f64,
    xy: f64,
    xz: f64,
    yz: f64,
}

impl Sym3 {
    fn from_mat(m: &Mat3) -> Sym3 {
        Sym3 {
            xx: m[(0, 0)],
            yy: m[(1, 1)],
            zz: m[(2, 2)],
            xy: m[(0, 1)],
            xz: m[(0, 2)],
            yz: m[(1, 2)],
        }
    }

    #[inline(always)]
    fn mul(&self, v: &Vec3) -> Vec3 {
        Vec3::new(
            self.xx * v.x + self.xy * v.y + self.xz * v.z,
            self.xy * v.x + self.yy * v.y + self.yz * v.z,
            self.xz * v.x + self.yz * v.y + self.zz * v.z,
        )
    }

    /// Rz(c, s) · self · Rzᵀ
    #[inline(always)]
    fn rot_z(&self, c: f64, s: f64) -> Sym3 {
        let (cc, ss, cs) = (c * c, s * s, c * s);
        Sym3 {
            xx: cc * self.xx - 2.0 * cs * self.xy + ss * self.yy,
            yy: ss * self.xx + 2.0 * cs * self.xy + cc * self.yy,
            zz: self.zz,
            xy: cs * (self.xx - self.yy) + (cc - ss) * self.xy,
            xz: c * self.xz - s * self.yz,
            yz: s * self.xz + c * self.yz,
        }
    }

    /// Rx(c, s) · self · Rxᵀ (exact and cheap for the usual twists 0 and ±90°, whose sine and
    /// cosine `sin_cos_exact` gives as exact 0 and ±1).
    #[inline(always)]
    fn rot_x(&self, c: f64, s: f64) -> Sym3 {
        if s == 0.0 && c == 1.0 {
            return *self;
        }
        if c == 0.0 {
            // α = ±90°: s = ±1, a signed permutation
            return Sym3 {
                xx: self.xx,
                yy: self.zz,
                zz: self.yy,
                xy: -s * self.xz,
                xz: s * self.xy,
                yz: -self.yz,
            };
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

    /// self + (2 h·p + m|p|²) 𝟙 − (h pᵀ + p hᵀ) − m p pᵀ: the parallel-axis shift of a body with
    /// mass m and first moment h (both about the old origin) to an origin moved by −p.
    #[inline(always)]
    fn shifted(&self, mass: f64, h: &Vec3, p: &Vec3) -> Sym3 {
        let diag = 2.0 * h.dot(p) + mass * p.norm_squared();
        let mp = p * mass;
        Sym3 {
            xx: self.xx + diag - 2.0 * h.x * p.x - mp.x * p.x,
            yy: self.yy + diag - 2.0 * h.y * p.y - mp.y * p.y,
            zz: self.zz + diag - 2.0 * h.z * p.z - mp.z * p.z,
            xy: self.xy - (h.x * p.y + p.x * h.y) - mp.x * p.y,
            xz: self.xz - (h.x * p.z + p.x * h.z) - mp.x * p.z,
            yz: self.yz - (h.y * p.z + p.y * h.z) - mp.y * p.z,
        }
    }

    /// R · self · Rᵀ for any rotation R.
    #[inline(always)]
    fn rotated(&self, r: &Mat3) -> Sym3 {
        let s = Mat3::new(
            self.xx, self.xy, self.xz, self.xy, self.yy, self.yz, self.xz, self.yz, self.zz,
        );
        Sym3::from_mat(&(r * s * r.transpose()))
    }

    #[inline(always)]
    fn add(&self, o: &Sym3) -> Sym3 {
        Sym3 {
            xx: self.xx + o.xx,
            yy: self.yy + o.yy,
            zz: self.zz + o.zz,
            xy: self.xy + o.xy,
            xz: self.xz + o.xz,
            yz: self.yz + o.yz,
        }
    }
}

/// Rx(α) applied to (y, z), by the twist: a D-H twist of 0, ±90° or 180° has an exact 0 in
/// its sine or cosine (`sin_cos_exact`), so the turn is a signed permutation or a scaling. The
/// same numbers as the full product (whose extra terms are exact zeros), in fewer operations on
/// the column recursion's critical path.
#[inline(always)]
fn rx(t: &JointTrig, y: f64, z: f64) -> (f64, f64) {
    if t.sa == 0.0 {
        (t.ca * y, t.ca * z)
    } else if t.ca == 0.0 {
        (-t.sa * z, t.sa * y)
    } else {
        (t.ca * y - t.sa * z, t.sa * y + t.ca * z)
    }
}

/// Standard D-H: R v with R = Rz(θ) Rx(α) ([`JointTrig::mul_std`] with [`rx`]).
#[inline(always)]
fn mul_std(t: &JointTrig, v: &Vec3) -> Vec3 {
    let (y, z) = rx(t, v.y, v.z);
    Vec3::new(t.c * v.x - t.s * y, t.s * v.x + t.c * y, z)
}

/// Modified D-H: R v with R = Rx(α) Rz(θ) ([`JointTrig::mul_mod`] with [`rx`]).
#[inline(always)]
fn mul_mod(t: &JointTrig, v: &Vec3) -> Vec3 {
    let x = t.c * v.x - t.s * v.y;
    let y = t.s * v.x + t.c * v.y;
    let (y, z) = rx(t, y, v.z);
    Vec3::new(x, y, z)
}

/// Sᵀ F for a D-H joint's motion (w, v) in its own frame: modified, w = z and v = 0, so the
/// moment's z; standard, w = (0, sin α, cos α) and v = w × (a, d sin α, d cos α), whose first
/// components are zero (exactly so for the usual twists), so four products instead of six.
#[inline(always)]
fn motion_dot<const MODIFIED: bool>(w: &Vec3, v: &Vec3, f: &Vec3, nn: &Vec3) -> f64 {
    if MODIFIED {
        nn.z
    } else {
        (w.y * nn.y + w.z * nn.z) + (v.y * f.y + v.z * f.z)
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
            // w = (0, sin α, cos α); v = w × (a, d sin α, d cos α) = (0, a cos α, −a sin α)
            s_ang[i] = Vec3::new(0.0, t.sa, t.ca);
            s_lin[i] = Vec3::new(0.0, a * t.ca, -(a * t.sa));
        }
        let link = &joint.inertial;
        let c = link.com;
        mass[i] = link.mass;
        first[i] = c * link.mass;
        // about the origin: I_c + m (|c|² 𝟙 − c cᵀ) = shift of I_c by p = c with h = 0
        rot_inertia[i] = Sym3::from_mat(&link.inertia).shifted(link.mass, &Vec3::zeros(), &c);
    }

    // Composites, tip to base (each complete once the links beyond it are in).
    for i in (1..n).rev() {
        let t = &trig[i];
        let (h, rotated) = if MODIFIED {
            (
                mul_mod(t, &first[i]),
                rot_inertia[i].rot_z(t.c, t.s).rot_x(t.ca, t.sa),
            )
        } else {
            (
                mul_std(t, &first[i]),
                rot_inertia[i].rot_x(t.ca, t.sa).rot_z(t.c, t.s),
            )
        };
        let p = origin[i];
        let mi = mass[i];
        mass[i - 1] += mi;
        first[i - 1] += h + p * mi;
        rot_inertia[i - 1] = rot_inertia[i - 1].add(&rotated.shifted(mi, &h, &p));
    }
    // Each column's force in its own frame, then every column carried back one frame at a
    // time: the columns of one frame change are independent of each other.
    let mut m = JointMatrix::identity();
    let mut f = [Vec3::zeros(); MAX_JOINTS];
    let mut nn = [Vec3::zeros(); MAX_JOINTS];
    for i in 0..n {
        let (w, v) = (s_ang[i], s_lin[i]);
        (f[i], nn[i]) = if MODIFIED {
            // w = z, v = 0
            let r = &rot_inertia[i];
            (
                Vec3::new(-first[i].y, first[i].x, 0.0),
                Vec3::new(r.xz, r.yz, r.zz),
            )
        } else {
            (
                v * mass[i] + w.cross(&first[i]),
                rot_inertia[i].mul(&w) + first[i].cross(&v),
            )
        };
        m[(i, i)] = motion_dot::<MODIFIED>(&w, &v, &f[i], &nn[i]) + robot.joints[i].armature;
    }
    for j in (0..n.saturating_sub(1)).rev() {
        let t = &trig[j + 1];
        let o = origin[j + 1];
        for i in j + 1..n {
            let (fr, nr) = if MODIFIED {
                (mul_mod(t, &f[i]), mul_mod(t, &nn[i]))
            } else {
                (mul_std(t, &f[i]), mul_std(t, &nn[i]))
            };
            f[i] = fr;
            nn[i] = nr + o.cross(&fr);
            let mji = motion_dot::<MODIFIED>(&s_ang[j], &s_lin[j], &fr, &nn[i]);
            m[(j, i)] = mji;
            m[(i, j)] = mji;
        }
    }
    m
}

/// CRBA of the general joint form (each joint `origin · Rz(θ)`, motion subspace the link's z
/// axis through its own origin): the modified-D-H recursion with a full origin rotation.
#[inline(always)]
fn crba_general(robot: &Robot, trig: &[JointTrig; MAX_JOINTS]) -> JointMatrix {
    let n = robot.n();
    let mut mass = [0.0; MAX_JOINTS];
    let mut first = [Vec3::zeros(); MAX_JOINTS]; // m·c, frame i
    let mut rot_inertia = [Sym3::default(); MAX_JOINTS]; // about o(i), frame i
    for (i, joint) in robot.joints.iter().enumerate() {
        let link = &joint.inertial;
        mass[i] = link.mass;
        first[i] = link.com * link.mass;
        rot_inertia[i] =
            Sym3::from_mat(&link.inertia).shifted(link.mass, &Vec3::zeros(), &link.com);
    }
    let mut m = JointMatrix::identity();
    for i in (0..n).rev() {
        // a unit rotation about z through o(i): angular z, no linear velocity of o(i)
        let mut f = Vec3::z().cross(&first[i]);
        let mut nn = rot_inertia[i].mul(&Vec3::z());
        m[(i, i)] = nn.z + robot.joints[i].armature;
        for j in (0..i).rev() {
            let next = &robot.joints[j + 1].origin;
            let t = &trig[j + 1];
            let fr = t.mul_gen(&next.rot, &f);
            nn = t.mul_gen(&next.rot, &nn) + next.xyz.cross(&fr);
            f = fr;
            m[(j, i)] = nn.z;
            m[(i, j)] = nn.z;
        }
        if i > 0 {
            let origin = &robot.joints[i].origin;
            let t = &trig[i];
            let h = t.mul_gen(&origin.rot, &first[i]);
            let rotated = rot_inertia[i].rot_z(t.c, t.s).rotated(&origin.rot);
            let p = origin.xyz;
            let mi = mass[i];
            mass[i - 1] += mi;
            first[i - 1] += h + p * mi;
            rot_inertia[i - 1] = rot_inertia[i - 1].add(&rotated.shifted(mi, &h, &p));
        }
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// The mass matrix equals the reference recursion (full rotations everywhere) to 1e-12 of
    /// the matrix's largest entry, on random states of every built-in robot and the UR5 from
    /// URDF.
    #[test]
    fn the_mass_matrix_equals_the_reference_recursion_on_random_states() {
        let mut robots: Vec<Robot> = Robot::BUILTINS
            .iter()
            .map(|name| Robot::builtin(name).unwrap())
            .collect();
        robots.push(Robot::load(concat!(env!("CARGO_MANIFEST_DIR"), "/robots/ur5.urdf")).unwrap());
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(18);
        let mut worst: f64 = 0.0;
        for robot in &robots {
            for _ in 0..500 {
                let mut q = JointVector::zeros();
                for j in 0..robot.n() {
                    q[j] = rng.gen_range(-std::f64::consts::PI..std::f64::consts::PI);
                }
                let trig = trig_table(robot, &q);
                let got = mass_matrix_with_trig(robot, &trig);
                let want = reference::mass_matrix(robot, &trig);
                let err = (got - want).abs().max() / want.abs().max();
                worst = worst.max(err);
                assert!(
                    err <= 1e-12,
                    "{}: relative error {err:e} at q = {:?}",
                    robot.name,
                    &q.as_slice()[..robot.n()]
                );
            }
        }
        eprintln!("largest relative difference {worst:e}");
    }
}
