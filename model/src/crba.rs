//! The joint-space mass matrix (composite rigid body algorithm).
//!
//! Composite inertias (mass, first moment and rotational inertia about the link-frame origin)
//! are accumulated from the tip, and each column is the composite's reaction to a unit motion
//! of its joint, carried back to the base. Equivalent to `n` calls of
//! `rnea_with(q, 0, e_i, Terms::INERTIAL)`, about ten times cheaper. In the D-H forms the
//! composites come first (the one being built kept in locals, not read back from the arrays),
//! then each column, from the last, is carried back to the base in locals; the turns through
//! a twist of 0 or ±90° are signed permutations, and the products by the exact zeros of a
//! usual twist (its sine or cosine), of a = 0 or d = 0 (the origin), and of a link's own
//! inertia about its origin (no first moment yet) are left out: the same numbers as full
//! products in the old order (`reference`, the tests). Skipping the zeros inside the column
//! loop (the origin's cross product, the twist's ±1) measured slower and is not done.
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

use crate::kinematics::{trig_table, JointTrig, Turn};
use crate::{DhConvention, JointMatrix, JointVector, Mat3, Robot, Vec3, MAX_JOINTS};

#[cfg(test)]
mod reference;

/// M(q) with armature on the diagonal, kg·m². The block past `n` is the identity.
pub fn mass_matrix(robot: &Robot, q: &JointVector) -> JointMatrix {
    mass_matrix_with_trig(robot, &trig_table(robot, q))
}

/// [`mass_matrix`] from a precomputed trig table (shared with RNEA by forward dynamics).
#[inline(always)]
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

    /// [`Sym3::shifted`] with h = 0 (a link's own inertia about its origin, p its centre of
    /// mass), without the products by h's exact zeros: the same numbers.
    #[inline(always)]
    fn shifted_from_com(&self, mass: f64, p: &Vec3) -> Sym3 {
        let diag = mass * p.norm_squared();
        let mp = p * mass;
        Sym3 {
            xx: self.xx + diag - mp.x * p.x,
            yy: self.yy + diag - mp.y * p.y,
            zz: self.zz + diag - mp.z * p.z,
            xy: self.xy - mp.x * p.y,
            xz: self.xz - mp.x * p.z,
            yz: self.yz - mp.y * p.z,
        }
    }

    /// [`Sym3::shifted`] by a standard D-H origin p = (a cos θ, a sin θ, d), without the
    /// products by p's exact zeros when a = 0 or d = 0: the same numbers.
    #[inline(always)]
    fn shifted_dh(&self, mass: f64, h: &Vec3, p: &Vec3, a: f64, d: f64) -> Sym3 {
        if a == 0.0 {
            // p = (±0, ±0, d)
            let diag = 2.0 * (h.z * d) + mass * (d * d);
            Sym3 {
                xx: self.xx + diag,
                yy: self.yy + diag,
                zz: self.zz + diag - 2.0 * h.z * d - d * mass * d,
                xy: self.xy,
                xz: self.xz - h.x * d,
                yz: self.yz - h.y * d,
            }
        } else if d == 0.0 {
            // p = (px, py, 0)
            let diag = 2.0 * (h.x * p.x + h.y * p.y) + mass * (p.x * p.x + p.y * p.y);
            let mp = p * mass;
            Sym3 {
                xx: self.xx + diag - 2.0 * h.x * p.x - mp.x * p.x,
                yy: self.yy + diag - 2.0 * h.y * p.y - mp.y * p.y,
                zz: self.zz + diag,
                xy: self.xy - (h.x * p.y + p.x * h.y) - mp.x * p.y,
                xz: self.xz - p.x * h.z,
                yz: self.yz - p.y * h.z,
            }
        } else {
            self.shifted(mass, h, p)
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

/// A standard D-H joint's unit-motion force in its own frame, (f, n) = (v m + w × h,
/// I w + h × v) with w = (0, sin α, cos α), v = (0, a cos α, −a sin α), h the first moment and
/// I the rotational inertia about the origin; for twists whose sine or cosine is an exact 0
/// without the products by the zeros: the same numbers.
#[inline(always)]
fn unit_force_std(w: &Vec3, v: &Vec3, mass: f64, h: &Vec3, r: &Sym3) -> (Vec3, Vec3) {
    if w.y == 0.0 {
        // w = (0, 0, cos α), v = (0, a cos α, ±0)
        (
            Vec3::new(-(w.z * h.y), v.y * mass + w.z * h.x, 0.0),
            Vec3::new(r.xz * w.z - h.z * v.y, r.yz * w.z, r.zz * w.z + h.x * v.y),
        )
    } else if w.z == 0.0 {
        // w = (0, sin α, 0), v = (0, ±0, −a sin α)
        (
            Vec3::new(w.y * h.z, 0.0, v.z * mass - w.y * h.x),
            Vec3::new(r.xy * w.y + h.y * v.z, r.yy * w.y - h.x * v.z, r.yz * w.y),
        )
    } else {
        (v * mass + w.cross(h), r.mul(w) + h.cross(v))
    }
}

/// Sᵀ F for a D-H joint's motion (w, v) in its own frame: modified, w = z and v = 0, so the
/// moment's z; standard, w = (0, sin α, cos α) and v = w × (a, d sin α, d cos α), whose first
/// components are zero (exactly so for the usual twists), so four products instead of six.
#[inline(always)]
fn motion_dot<const MODIFIED: bool>(w: &Vec3, v: &Vec3, f: &Vec3, nn: &Vec3) -> f64 {
    if MODIFIED {
        nn.z
    } else if w.y == 0.0 {
        // w = (0, 0, cos α), v = (0, a cos α, ±0)
        w.z * nn.z + v.y * f.y
    } else if w.z == 0.0 {
        // w = (0, sin α, 0), v = (0, ±0, −a sin α)
        w.y * nn.y + v.z * f.z
    } else {
        (w.y * nn.y + w.z * nn.z) + (v.y * f.y + v.z * f.z)
    }
}

#[inline(always)]
fn crba<const MODIFIED: bool>(robot: &Robot, trig: &[JointTrig; MAX_JOINTS]) -> JointMatrix {
    let n = robot.n();
    if n == 0 {
        return JointMatrix::identity();
    }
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
        rot_inertia[i] = Sym3::from_mat(&link.inertia).shifted_from_com(link.mass, &c);
    }

    // Composites, tip to base (each complete once the links beyond it are in), the one being
    // built carried in locals: its chain runs through registers, not through the arrays.
    let (mut mc, mut hc, mut ic) = (mass[n - 1], first[n - 1], rot_inertia[n - 1]);
    for i in (1..n).rev() {
        let t = &trig[i];
        let p = origin[i];
        let mi = mc;
        if MODIFIED {
            let h = mul_mod(t, &hc);
            let rotated = ic.rot_z(t.c, t.s).rot_x(t.ca, t.sa);
            hc = first[i - 1] + (h + p * mi);
            ic = rot_inertia[i - 1].add(&rotated.shifted(mi, &h, &p));
        } else {
            let h = mul_std(t, &hc);
            let rotated = ic.rot_x(t.ca, t.sa).rot_z(t.c, t.s);
            let (a, d) = (robot.joints[i].dh.a, robot.joints[i].dh.d);
            // h + p m without the products by p's exact zeros (a = 0 or d = 0)
            let moved = if a == 0.0 {
                Vec3::new(h.x, h.y, h.z + d * mi)
            } else if d == 0.0 {
                Vec3::new(h.x + p.x * mi, h.y + p.y * mi, h.z)
            } else {
                h + p * mi
            };
            hc = first[i - 1] + moved;
            ic = rot_inertia[i - 1].add(&rotated.shifted_dh(mi, &h, &p, a, d));
        }
        mc = mass[i - 1] + mi;
        (mass[i - 1], first[i - 1], rot_inertia[i - 1]) = (mc, hc, ic);
    }
    // Each column's force in its own frame, carried back to the base one frame at a time in
    // locals (the columns are independent of each other).
    let mut m = JointMatrix::identity();
    for i in (0..n).rev() {
        let (w, v) = (s_ang[i], s_lin[i]);
        let (mut f, mut nn) = if MODIFIED {
            // w = z, v = 0
            let r = &rot_inertia[i];
            (
                Vec3::new(-first[i].y, first[i].x, 0.0),
                Vec3::new(r.xz, r.yz, r.zz),
            )
        } else {
            unit_force_std(&w, &v, mass[i], &first[i], &rot_inertia[i])
        };
        m[(i, i)] = motion_dot::<MODIFIED>(&w, &v, &f, &nn) + robot.joints[i].armature;
        for j in (0..i).rev() {
            let t = &trig[j + 1];
            let o = origin[j + 1];
            let (fr, nr) = if MODIFIED {
                (mul_mod(t, &f), mul_mod(t, &nn))
            } else {
                (mul_std(t, &f), mul_std(t, &nn))
            };
            f = fr;
            nn = nr + o.cross(&fr);
            let mji = motion_dot::<MODIFIED>(&s_ang[j], &s_lin[j], &f, &nn);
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
    let turns = Turn::table(robot);
    let mut m = JointMatrix::identity();
    for i in (0..n).rev() {
        // a unit rotation about z through o(i): angular z, no linear velocity of o(i)
        let mut f = Vec3::z().cross(&first[i]);
        let mut nn = rot_inertia[i].mul(&Vec3::z());
        m[(i, i)] = nn.z + robot.joints[i].armature;
        for j in (0..i).rev() {
            let next = &robot.joints[j + 1].origin;
            let t = &trig[j + 1];
            let turn = turns[j + 1];
            let fr = t.mul_gen(&next.rot, turn, &f);
            nn = t.mul_gen(&next.rot, turn, &nn) + next.xyz.cross(&fr);
            f = fr;
            m[(j, i)] = nn.z;
            m[(i, j)] = nn.z;
        }
        if i > 0 {
            let origin = &robot.joints[i].origin;
            let t = &trig[i];
            let h = t.mul_gen(&origin.rot, turns[i], &first[i]);
            let about_z = rot_inertia[i].rot_z(t.c, t.s);
            let rotated = match turns[i] {
                Turn::Identity => about_z,
                Turn::XPlus90 => about_z.rot_x(0.0, 1.0),
                Turn::XMinus90 => about_z.rot_x(0.0, -1.0),
                Turn::General => about_z.rotated(&origin.rot),
            };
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
