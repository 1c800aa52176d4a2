//! Gravity, Coriolis, friction and forward dynamics, built on [`crate::rnea`] and [`crate::crba`].
//!
//! The equation of motion is `M(q) q̈ + C(q, q̇) q̇ + G(q) + F(q̇) = τ`, with the armature in M.
//!
//! # Examples
//!
//! ```
//! use arm_model::dynamics::{forward_dynamics, gravity};
//! use arm_model::rnea::{rnea_with, Terms};
//! use arm_model::{JointVector, Robot};
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let puma = Robot::builtin("puma560")?;
//! let q = JointVector::zeros();
//! let g = gravity(&puma, &q);
//! assert!((g[1] - 37.48367).abs() < 1e-4);
//! // hold the arm still against gravity: no acceleration
//! let qdd = forward_dynamics(&puma, &q, &JointVector::zeros(), &g, Terms::ALL);
//! assert!(qdd.norm() < 1e-9);
//! // forward then inverse dynamics returns τ
//! let qd = JointVector::from_column_slice(&[0.3, -0.2, 0.1, 0.4, -0.5, 0.6, 0.0]);
//! let tau = JointVector::from_column_slice(&[5.0, 20.0, 3.0, 0.5, 0.2, 0.1, 0.0]);
//! let qdd = forward_dynamics(&puma, &q, &qd, &tau, Terms::ALL);
//! let back = rnea_with(&puma, &q, &qd, &qdd, Terms::ALL);
//! assert!((back - tau).norm() < 1e-9);
//! # Ok(()) }
//! ```

use crate::kinematics::Chain;
use crate::rnea::{rnea_with, Terms};
use crate::{JointMatrix, JointVector, Mat3, Robot, Vec3, MAX_JOINTS};

/// Gravity torque G(q), N·m (= `rnea` with q̇ = q̈ = 0, no friction).
pub fn gravity(robot: &Robot, q: &JointVector) -> JointVector {
    crate::rnea::gravity_torque(robot, q)
}

/// Coriolis and centrifugal torque C(q, q̇) q̇, N·m.
/// (= `rnea_with(q, q̇, 0, Terms::INERTIAL)`.)
pub fn coriolis(robot: &Robot, q: &JointVector, qd: &JointVector) -> JointVector {
    rnea_with(robot, q, qd, &JointVector::zeros(), Terms::INERTIAL)
}

/// A Coriolis matrix C(q, q̇) (Christoffel form, so Ṁ − 2C is skew-symmetric).
///
/// Summed over the links: `m Jᵥᵀ J̇ᵥ + J_ωᵀ I J̇_ω + J_ωᵀ B(ω) J_ω` (base-frame Jacobians of each
/// link's centre of mass, `I` the link inertia in base axes) with
/// `B(ω) = ½ (ω×·I − I·ω× − (Iω)×)`, which makes `C(q, u) w = C(q, w) u`: the Christoffel
/// symbols are symmetric, so this is the Christoffel matrix, not just some factorisation.
/// `C(q, q̇) q̇` equals [`coriolis`]. The block past `n` is zero.
pub fn coriolis_matrix(robot: &Robot, q: &JointVector, qd: &JointVector) -> JointMatrix {
    let n = robot.n();
    let chain = Chain::new(robot, q);
    // Angular velocity of each link, and the velocity of each axis point (it moves with the
    // parent link), base frame.
    let mut omega = [Vec3::zeros(); MAX_JOINTS];
    let mut w = Vec3::zeros();
    for i in 0..n {
        w += chain.axis[i] * qd[i];
        omega[i] = w;
    }
    let point_velocity = |x: &Vec3, upto: usize| -> Vec3 {
        let mut v = Vec3::zeros();
        for j in 0..upto {
            v += chain.axis[j].cross(&(x - chain.point[j])) * qd[j];
        }
        v
    };
    let mut axis_dot = [Vec3::zeros(); MAX_JOINTS];
    let mut point_dot = [Vec3::zeros(); MAX_JOINTS];
    for j in 0..n {
        if j > 0 {
            axis_dot[j] = omega[j - 1].cross(&chain.axis[j]);
        }
        point_dot[j] = point_velocity(&chain.point[j], j);
    }

    let mut c = JointMatrix::zeros();
    for (b, joint) in robot.joints.iter().enumerate() {
        let link = &joint.inertial;
        let rot = &chain.rot[b];
        let com = chain.pos[b] + rot * link.com;
        let com_dot = point_velocity(&com, b + 1);
        let inertia = rot * link.inertia * rot.transpose();
        let wb = omega[b];
        let iw = inertia * wb;
        let bmat = (skew(&wb) * inertia - inertia * skew(&wb) - skew(&iw)) * 0.5;
        let mut jv = [Vec3::zeros(); MAX_JOINTS];
        let mut jv_dot = [Vec3::zeros(); MAX_JOINTS];
        for j in 0..=b {
            let r = com - chain.point[j];
            jv[j] = chain.axis[j].cross(&r);
            jv_dot[j] = axis_dot[j].cross(&r) + chain.axis[j].cross(&(com_dot - point_dot[j]));
        }
        for k in 0..=b {
            let zk = chain.axis[k];
            let row_rot = inertia * zk; // I z_k (I symmetric)
            let row_b = bmat.transpose() * zk;
            for j in 0..=b {
                c[(k, j)] += link.mass * jv[k].dot(&jv_dot[j])
                    + row_rot.dot(&axis_dot[j])
                    + row_b.dot(&chain.axis[j]);
            }
        }
    }
    c
}

fn skew(v: &Vec3) -> Mat3 {
    Mat3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// Friction torque F(q̇): viscous plus smoothed Coulomb, N·m.
///
/// `F_i = viscous_i q̇_i + Tc_i tanh(q̇_i / coulomb_smoothing)` with `Tc_i = coulomb_pos_i` for
/// q̇_i > 0 and `coulomb_neg_i` for q̇_i < 0 (continuous through 0). F enters the equation of
/// motion on the left (`τ = … + F`): it opposes the motion.
pub fn friction(robot: &Robot, qd: &JointVector) -> JointVector {
    let mut f = JointVector::zeros();
    let inv_eps = 1.0 / robot.coulomb_smoothing;
    for (i, joint) in robot.joints.iter().enumerate() {
        let v = qd[i];
        let tc = if v >= 0.0 {
            joint.coulomb_pos
        } else {
            joint.coulomb_neg
        };
        let coulomb = if tc == 0.0 {
            0.0
        } else {
            tc * (v * inv_eps).tanh()
        };
        f[i] = joint.viscous * v + coulomb;
    }
    f
}

/// Forward dynamics: q̈ = M⁻¹ (τ − C q̇ − G − F), rad/s², with the chosen terms.
///
/// One [`crate::crba::mass_matrix`], one bias [`rnea_with`] (q̈ = 0) and an in-place Cholesky
/// solve of the leading n×n block (the identity block past n contributes nothing); no
/// allocation. Entries past n are 0. If M is not positive definite (a broken model) the
/// result is NaN. [`FactoredDynamics`] is the same in two halves.
pub fn forward_dynamics(
    robot: &Robot,
    q: &JointVector,
    qd: &JointVector,
    tau: &JointVector,
    terms: Terms,
) -> JointVector {
    FactoredDynamics::new(robot, q, qd, terms).accel(tau)
}

/// Forward dynamics at one state, split where the torque comes in: everything that depends
/// only on (q, q̇) — M(q) and its Cholesky factor, the bias C q̇ + G + F — is done by
/// [`FactoredDynamics::new`], and [`FactoredDynamics::accel`] gives q̈ for any τ with two
/// triangular solves. So a simulator can do the first half while it waits for the torque.
/// `accel` equals [`forward_dynamics`] bit for bit.
#[derive(Debug, Clone, Copy)]
pub struct FactoredDynamics {
    /// The Cholesky factor L of M's leading n×n block (lower triangle), kg^½·m.
    factor: JointMatrix,
    /// C(q, q̇) q̇ + G(q) + F(q̇) with the chosen terms, N·m.
    bias: JointVector,
    n: usize,
    /// False if M was not positive definite (then `accel` is NaN).
    ok: bool,
}

impl FactoredDynamics {
    /// Factors M(q) and computes the bias torque at (q, q̇) with the chosen terms.
    pub fn new(robot: &Robot, q: &JointVector, qd: &JointVector, terms: Terms) -> Self {
        let n = robot.n();
        let trig = crate::kinematics::trig_table(robot, q);
        let mut factor = crate::crba::mass_matrix_with_trig(robot, &trig);
        let bias = crate::rnea::rnea_with_trig(robot, &trig, qd, &JointVector::zeros(), terms);
        let ok = cholesky_factor_in_place(&mut factor, n);
        FactoredDynamics {
            factor,
            bias,
            n,
            ok,
        }
    }

    /// q̈ = M⁻¹ (τ − bias), rad/s² (τ in N·m; entries past n are 0).
    #[inline]
    pub fn accel(&self, tau: &JointVector) -> JointVector {
        let mut x = JointVector::zeros();
        if !self.ok {
            for v in x.iter_mut().take(self.n) {
                *v = f64::NAN;
            }
            return x;
        }
        for i in 0..self.n {
            x[i] = tau[i] - self.bias[i];
        }
        cholesky_substitute(&self.factor, &mut x, self.n);
        x
    }

    /// The bias torque C(q, q̇) q̇ + G(q) + F(q̇) with the chosen terms, N·m.
    pub fn bias(&self) -> &JointVector {
        &self.bias
    }
}

/// Solves `M x = b` for the leading `n`×`n` block by Cholesky (M overwritten by L, b by x).
/// Returns false when the block is not positive definite.
pub(crate) fn cholesky_solve_in_place(m: &mut JointMatrix, b: &mut JointVector, n: usize) -> bool {
    if !cholesky_factor_in_place(m, n) {
        return false;
    }
    cholesky_substitute(m, b, n);
    true
}

/// Overwrites the lower triangle of M's leading `n`×`n` block with its Cholesky factor L
/// (M = L Lᵀ). Returns false when the block is not positive definite.
fn cholesky_factor_in_place(m: &mut JointMatrix, n: usize) -> bool {
    for j in 0..n {
        let mut d = m[(j, j)];
        for k in 0..j {
            d -= m[(j, k)] * m[(j, k)];
        }
        if d.is_nan() || d <= 0.0 {
            return false;
        }
        let d = d.sqrt();
        m[(j, j)] = d;
        let inv = 1.0 / d;
        for i in (j + 1)..n {
            let mut s = m[(i, j)];
            for k in 0..j {
                s -= m[(i, k)] * m[(j, k)];
            }
            m[(i, j)] = s * inv;
        }
    }
    true
}

/// Solves L Lᵀ x = b in place (b overwritten by x), L from [`cholesky_factor_in_place`].
#[inline]
fn cholesky_substitute(l: &JointMatrix, b: &mut JointVector, n: usize) {
    for i in 0..n {
        let mut s = b[i];
        for k in 0..i {
            s -= l[(i, k)] * b[k];
        }
        b[i] = s / l[(i, i)];
    }
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in (i + 1)..n {
            s -= l[(k, i)] * b[k];
        }
        b[i] = s / l[(i, i)];
    }
}
