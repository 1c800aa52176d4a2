//! Inverse kinematics: closed form for PUMA-type arms (all 8 branches), damped least squares
//! for any arm.
//!
//! (Over 600 lines: the closed-form PUMA solution's eight branches and the numerical solver share
//! their frame and limit helpers; split apart they would each need the other's.)
//!
//! # Examples
//!
//! ```
//! use arm_model::{ik, kinematics, JointVector, Robot};
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let puma = Robot::builtin("paper6")?;
//! let q = JointVector::from_column_slice(&[0.3, 0.8, -0.4, 0.5, 0.6, -0.2, 0.0]);
//! let target = kinematics::fk(&puma, &q);
//! // the solution nearest the seed, within joint limits
//! let seed = q + JointVector::repeat(0.05);
//! let solved = ik::ik(&puma, &target, &seed)?;
//! assert!((solved - q).norm() < 1e-9);
//! // all eight closed-form branches (shoulder, elbow, wrist)
//! let all = ik::ik_all(&puma, &target)?;
//! assert_eq!(all.len(), 8);
//! for s in &all {
//!     let reached = kinematics::fk(&puma, &s.q);
//!     assert!((reached.translation.vector - target.translation.vector).norm() < 1e-9);
//! }
//! // any arm: damped least squares (UR5 here)
//! let ur5 = Robot::builtin("ur5")?;
//! let q = JointVector::from_column_slice(&[0.2, -1.2, 1.4, -0.6, 1.1, 0.3, 0.0]);
//! let target = kinematics::fk(&ur5, &q);
//! let solved = ik::ik(&ur5, &target, &(q + JointVector::repeat(0.1)))?;
//! let reached = kinematics::fk(&ur5, &solved);
//! assert!((reached.translation.vector - target.translation.vector).norm() < 1e-8);
//! # Ok(()) }
//! ```
//!
//! # Which solver
//!
//! [`ik`] uses the closed form when [`is_puma_type`] holds: six joints, standard D-H,
//! α₁ = ±90°, α₂ = 0, α₃ = ±90°, a spherical wrist (α₄, α₅ = ±90°, a₄ = a₅ = a₆ = 0, d₅ = 0).
//! Offsets a₁, d₁, d₂, d₃, a₃, d₄, d₆, joint-angle offsets and the tool offset are all
//! inverted (the paper's eq. 5 omits a₁ and d₁). Otherwise [`ik_numerical`] runs.
//!
//! # What a target means below six joints
//!
//! An arm with fewer than six joints cannot reach an arbitrary pose: for it the target is the
//! tool **position** only and the target's rotation is ignored. `planar2` moves in the base
//! x–y plane, so a target with z ≠ 0 is unreachable; `arm3` reaches positions in a shell
//! around its shoulder. Six or seven joints: the full pose (position and orientation).

use crate::kinematics::{tool_pose, JointTrig};
use crate::{DhConvention, JointVector, Mat3, Robot, Transform, Vec3};
use std::f64::consts::PI;

/// Why IK found no solution.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum IkError {
    /// The target position is out of the arm's reach.
    #[error("target out of reach: {0}")]
    Unreachable(String),
    /// The target is at a singularity where the solution is not unique or not defined.
    #[error("target at a singular configuration: {0}")]
    Singular(String),
    /// Every solution violates a joint limit.
    #[error("no solution within joint limits: {0}")]
    OutsideLimits(String),
    /// The numerical IK did not converge.
    #[error("numerical IK did not converge: {0}")]
    NoConvergence(String),
    /// A closed form was asked for a robot that is not PUMA-type (see [`is_puma_type`]).
    #[error("no closed-form IK for robot '{0}': it is not a PUMA-type arm (use the numerical IK)")]
    NoClosedForm(String),
}

/// One of the eight closed-form branches of a PUMA-type arm.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Branch {
    /// The other θ₁ (the arm reaching over its shoulder: "left" vs "right").
    pub shoulder_flipped: bool,
    /// The other elbow solution ("up" vs "down").
    pub elbow_flipped: bool,
    /// The other wrist solution (θ₄ + π, −θ₅, θ₆ + π).
    pub wrist_flipped: bool,
}

impl Branch {
    /// All eight branches, in the order of [`Branch::index`].
    pub const ALL: [Branch; 8] = {
        let mut all = [Branch {
            shoulder_flipped: false,
            elbow_flipped: false,
            wrist_flipped: false,
        }; 8];
        let mut i = 0;
        while i < 8 {
            all[i] = Branch {
                shoulder_flipped: i & 4 != 0,
                elbow_flipped: i & 2 != 0,
                wrist_flipped: i & 1 != 0,
            };
            i += 1;
        }
        all
    };

    /// 0..8: shoulder ×4 + elbow ×2 + wrist.
    pub fn index(&self) -> usize {
        (self.shoulder_flipped as usize) * 4
            + (self.elbow_flipped as usize) * 2
            + self.wrist_flipped as usize
    }
}

/// One closed-form solution.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IkSolution {
    /// Which branch.
    pub branch: Branch,
    /// The joint angles, rad: each the 2π-equivalent within limits nearest the reference
    /// (the seed, or 0 for [`ik_all`]); entries past 6 are 0.
    pub q: JointVector,
    /// Whether every joint of `q` is within its position limits.
    pub within_limits: bool,
}

/// Settings of the damped-least-squares solver.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IkOptions {
    /// Iterations per attempt.
    pub max_iterations: usize,
    /// Position tolerance, m.
    pub position_tolerance: f64,
    /// Orientation tolerance (rotation angle of the error), rad.
    pub orientation_tolerance: f64,
    /// Initial damping λ (Levenberg–Marquardt: adapted each step).
    pub damping: f64,
    /// Extra attempts from deterministic pseudo-random starts within limits after the seed fails.
    pub restarts: usize,
}

impl Default for IkOptions {
    fn default() -> Self {
        IkOptions {
            max_iterations: 300,
            position_tolerance: 1e-10,
            orientation_tolerance: 1e-10,
            damping: 1e-2,
            restarts: 16,
        }
    }
}

/// The solution of `base_from_tool = target` nearest `seed` within joint limits: closed form
/// when the robot is PUMA-type, numerical otherwise.
pub fn ik(robot: &Robot, target: &Transform, seed: &JointVector) -> Result<JointVector, IkError> {
    if is_puma_type(robot) {
        ik_closed_form(robot, target, seed)
    } else {
        ik_numerical(robot, target, seed, &IkOptions::default())
    }
}

/// Whether [`ik_all`] applies (see the module doc).
pub fn is_puma_type(robot: &Robot) -> bool {
    const TOL: f64 = 1e-12;
    if robot.n() != 6 || robot.convention != DhConvention::Standard {
        return false;
    }
    let j = &robot.joints;
    let sa = |i: usize| j[i].dh.alpha.sin();
    let ca = |i: usize| j[i].dh.alpha.cos();
    let right_angle = |i: usize| (sa(i).abs() - 1.0).abs() < TOL && ca(i).abs() < TOL;
    right_angle(0)
        && sa(1).abs() < TOL
        && ca(1) > 0.0
        && right_angle(2)
        && right_angle(3)
        && right_angle(4)
        && j[3].dh.a.abs() < TOL
        && j[4].dh.a.abs() < TOL
        && j[5].dh.a.abs() < TOL
        && j[4].dh.d.abs() < TOL
        && j[1].dh.a.abs() > TOL
}

/// Every closed-form solution of `base_from_tool = target` for a PUMA-type arm, in
/// [`Branch::ALL`] order: eight when a₁ = 0 (the PUMA 560); with a shoulder offset a₁ ≠ 0 one
/// shoulder branch may be out of reach, leaving four. At a wrist singularity (θ₅ = 0) θ₄ is
/// set to 0 and θ₆ takes the whole rotation. Solutions on the workspace boundary repeat.
pub fn ik_all(robot: &Robot, target: &Transform) -> Result<Vec<IkSolution>, IkError> {
    let raw = closed_form_raw(robot, target, 0.0)?;
    let zero = JointVector::zeros();
    Ok(raw
        .iter()
        .map(|(branch, theta)| {
            let (q, within_limits) = nearest_representative(robot, theta, &zero);
            IkSolution {
                branch: *branch,
                q,
                within_limits,
            }
        })
        .collect())
}

/// The closed-form solution within limits nearest `seed` (sum of squared joint distances).
pub fn ik_closed_form(
    robot: &Robot,
    target: &Transform,
    seed: &JointVector,
) -> Result<JointVector, IkError> {
    let raw = closed_form_raw(
        robot,
        target,
        seed[3] + robot.joints.get(3).map_or(0.0, |j| j.dh.theta_offset),
    )?;
    let mut best: Option<(f64, JointVector)> = None;
    let mut worst_violation = String::new();
    for (branch, theta) in &raw {
        let (q, ok) = nearest_representative(robot, theta, seed);
        if !ok {
            if worst_violation.is_empty() {
                worst_violation = describe_violation(robot, &q, branch);
            }
            continue;
        }
        let dist = (0..6).map(|i| (q[i] - seed[i]).powi(2)).sum::<f64>();
        if best.as_ref().is_none_or(|(d, _)| dist < *d) {
            best = Some((dist, q));
        }
    }
    best.map(|(_, q)| q).ok_or_else(|| {
        IkError::OutsideLimits(format!(
            "all 8 branches of '{}' violate a joint limit (e.g. {worst_violation})",
            robot.name
        ))
    })
}

fn describe_violation(robot: &Robot, q: &JointVector, branch: &Branch) -> String {
    for (i, j) in robot.joints.iter().enumerate() {
        if q[i] < j.limits.q_min || q[i] > j.limits.q_max {
            return format!(
                "branch {}: joint {} ('{}') at {:.2}° outside [{:.1}°, {:.1}°]",
                branch.index(),
                i + 1,
                j.name,
                q[i].to_degrees(),
                j.limits.q_min.to_degrees(),
                j.limits.q_max.to_degrees()
            );
        }
    }
    String::new()
}

/// Each joint: θ − offset shifted by 2πk into the limits, nearest `reference`; `false` when some
/// joint has no representative within its limits (then the one nearest the range is kept).
fn nearest_representative(
    robot: &Robot,
    theta: &[f64; 6],
    reference: &JointVector,
) -> (JointVector, bool) {
    let mut q = JointVector::zeros();
    let mut ok = true;
    for (i, j) in robot.joints.iter().enumerate().take(6) {
        let raw = wrap(theta[i] - j.dh.theta_offset);
        let (lo, hi) = (j.limits.q_min, j.limits.q_max);
        let mut best: Option<f64> = None;
        let k_lo = ((lo - raw) / (2.0 * PI)).floor() as i64 - 1;
        let k_hi = ((hi - raw) / (2.0 * PI)).ceil() as i64 + 1;
        for k in k_lo..=k_hi {
            let c = raw + 2.0 * PI * k as f64;
            if c >= lo - 1e-9 && c <= hi + 1e-9 {
                let c = c.clamp(lo, hi);
                if best.is_none_or(|b| (c - reference[i]).abs() < (b - reference[i]).abs()) {
                    best = Some(c);
                }
            }
        }
        q[i] = match best {
            Some(c) => c,
            None => {
                ok = false;
                raw
            }
        };
    }
    (q, ok)
}

/// Wraps to (−π, π].
fn wrap(x: f64) -> f64 {
    let y = (x + PI).rem_euclid(2.0 * PI) - PI;
    if y <= -PI {
        y + 2.0 * PI
    } else {
        y
    }
}

/// The eight solutions in θ (joint angle including its offset), not yet wrapped or limited.
/// `theta4_hint`: θ₄ used at a wrist singularity.
fn closed_form_raw(
    robot: &Robot,
    target: &Transform,
    theta4_hint: f64,
) -> Result<Vec<(Branch, [f64; 6])>, IkError> {
    if !is_puma_type(robot) {
        return Err(IkError::NoClosedForm(robot.name.clone()));
    }
    let j = &robot.joints;
    let sgn = |x: f64| if x >= 0.0 { 1.0 } else { -1.0 };
    let sa1 = sgn(j[0].dh.alpha.sin());
    let sa3 = sgn(j[2].dh.alpha.sin());
    let (a1, d1) = (j[0].dh.a, j[0].dh.d);
    let a2 = j[1].dh.a;
    let (a3, d4) = (j[2].dh.a, j[3].dh.d);
    let offset = j[1].dh.d + j[2].dh.d; // along joint 2's axis
    let d6 = j[5].dh.d;

    // Flange pose, then the wrist centre (origin of frames 4 and 5).
    let base_from_flange = target * robot.flange_from_tool.inverse();
    let r06 = base_from_flange.rotation.to_rotation_matrix().into_inner();
    let p6 = base_from_flange.translation.vector;
    let (sa6, ca6) = j[5].dh.alpha.sin_cos();
    let z5 = r06 * Vec3::new(0.0, sa6, ca6); // R06 Rx(−α6) e_z
    let pw = p6 - z5 * d6;

    let e = sa1 * offset;
    let r = pw.x.hypot(pw.y);
    let scale = a2.abs() + a3.abs() + d4.abs() + offset.abs() + a1.abs() + 1.0;
    if r < 1e-12 * scale {
        return Err(IkError::Singular(format!(
            "the wrist centre ({:.4}, {:.4}, {:.4}) m lies on joint 1's axis: θ1 is arbitrary",
            pw.x, pw.y, pw.z
        )));
    }
    if r < e.abs() - 1e-12 * scale {
        return Err(IkError::Unreachable(format!(
            "the wrist centre ({:.4}, {:.4}, {:.4}) m is {:.4} m from joint 1's axis, closer than the shoulder offset {:.4} m",
            pw.x,
            pw.y,
            pw.z,
            r,
            e.abs()
        )));
    }
    let phi = pw.y.atan2(pw.x);
    let asin_e = (e / r).clamp(-1.0, 1.0).asin();

    let k = -sa3 * sa1 * d4;
    let l3 = a3.hypot(k);
    let beta = k.atan2(a3);

    let mut out = Vec::with_capacity(8);
    let mut unreachable = String::new();
    for shoulder_flipped in [false, true] {
        let th1 = if shoulder_flipped {
            phi + PI - asin_e
        } else {
            phi + asin_e
        };
        let (s1, c1) = th1.sin_cos();
        let rho = pw.x * c1 + pw.y * s1 - a1;
        let h = pw.z - d1;
        let cos_g = (rho * rho + h * h - a2 * a2 - l3 * l3) / (2.0 * a2 * l3);
        if cos_g.abs() > 1.0 + 1e-10 {
            // With a1 ≠ 0 one shoulder branch may reach where the other cannot.
            unreachable = format!(
                "the wrist centre ({:.4}, {:.4}, {:.4}) m is {:.4} m from the shoulder; the arm reaches {:.4}..{:.4} m",
                pw.x,
                pw.y,
                pw.z,
                rho.hypot(h),
                (a2.abs() - l3).abs(),
                a2.abs() + l3
            );
            continue;
        }
        let g0 = cos_g.clamp(-1.0, 1.0).acos();
        for elbow_flipped in [false, true] {
            let g = if elbow_flipped { -g0 } else { g0 };
            let psi2 = h.atan2(rho) - (l3 * g.sin()).atan2(a2 + l3 * g.cos());
            let th2 = sa1 * psi2;
            let th3 = sa1 * (g - beta);
            // R03 from the first three joints
            let mut r03 = Mat3::identity();
            for (i, th) in [th1, th2, th3].into_iter().enumerate() {
                let t = JointTrig::new(&j[i], th - j[i].dh.theta_offset);
                r03 *= t.rot_std();
            }
            let w = r03.transpose() * r06 * rot_x(j[5].dh.alpha).transpose();
            for wrist_flipped in [false, true] {
                let [th4, th5, th6] = wrist(&j[3], &j[4], &w, theta4_hint, wrist_flipped);
                out.push((
                    Branch {
                        shoulder_flipped,
                        elbow_flipped,
                        wrist_flipped,
                    },
                    [th1, th2, th3, th4, th5, th6],
                ));
            }
        }
    }
    if out.is_empty() {
        return Err(IkError::Unreachable(unreachable));
    }
    out.sort_by_key(|(b, _)| b.index());
    Ok(out)
}

fn rot_x(alpha: f64) -> Mat3 {
    let (s, c) = alpha.sin_cos();
    Mat3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c)
}

fn rot_z(theta: f64) -> Mat3 {
    let (s, c) = theta.sin_cos();
    Mat3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}

/// Solves `W = Rz(θ4) Rx(α4) Rz(θ5) Rx(α5) Rz(θ6)` for (θ4, θ5, θ6).
fn wrist(
    j4: &crate::Joint,
    j5: &crate::Joint,
    w: &Mat3,
    theta4_hint: f64,
    flipped: bool,
) -> [f64; 3] {
    let sigma5 = if j5.dh.alpha.sin() >= 0.0 { 1.0 } else { -1.0 };
    // third column of W = (σ5 s5 c4, σ5 s5 s4, −σ4 σ5 c5)
    let s5_abs = w[(0, 2)].hypot(w[(1, 2)]);
    let eps = if flipped { -1.0 } else { 1.0 };
    let th4 = if s5_abs < 1e-10 {
        theta4_hint + if flipped { PI } else { 0.0 }
    } else {
        (eps * w[(1, 2)]).atan2(eps * w[(0, 2)])
    };
    let u = rot_x(j4.dh.alpha).transpose() * rot_z(th4).transpose() * w; // Rz(θ5) Rx(α5) Rz(θ6)
    let th5 = (sigma5 * u[(0, 2)]).atan2(-sigma5 * u[(1, 2)]);
    let v = rot_x(j5.dh.alpha).transpose() * rot_z(th5).transpose() * u; // Rz(θ6)
    let th6 = v[(1, 0)].atan2(v[(0, 0)]);
    [th4, th5, th6]
}

/// Damped-least-squares (Levenberg–Marquardt) IK from `seed`, joint limits enforced by
/// clamping each step; full pose for ≥ 6 joints, position only below (module doc). After the
/// seed, `options.restarts` deterministic starts are tried. Errors: [`IkError::Unreachable`]
/// when every attempt stalls at the same residual (the closest reachable point), or when the
/// target is farther than the arm's total length; [`IkError::NoConvergence`] otherwise.
pub fn ik_numerical(
    robot: &Robot,
    target: &Transform,
    seed: &JointVector,
    options: &IkOptions,
) -> Result<JointVector, IkError> {
    let n = robot.n();
    let full_pose = n >= 6;
    let target_rot = target.rotation.to_rotation_matrix().into_inner();
    let target_pos = target.translation.vector;

    let reach: f64 = robot
        .joints
        .iter()
        .map(|j| j.dh.a.abs() + j.dh.d.abs() + j.origin.xyz.norm())
        .sum::<f64>()
        + robot.flange_from_tool.translation.vector.norm();
    if target_pos.norm() > reach * (1.0 + 1e-9) + 1e-12 {
        return Err(IkError::Unreachable(format!(
            "target ({:.4}, {:.4}, {:.4}) m is {:.4} m from the base, beyond the arm's total length {:.4} m",
            target_pos.x,
            target_pos.y,
            target_pos.z,
            target_pos.norm(),
            reach
        )));
    }

    let (lo, hi) = robot.position_limits();
    let clamp = |q: &JointVector| -> JointVector {
        let mut out = *q;
        for i in 0..n {
            out[i] = out[i].clamp(lo[i], hi[i]);
        }
        for v in out.iter_mut().skip(n) {
            *v = 0.0;
        }
        out
    };
    let error = |q: &JointVector| -> ([f64; 6], f64, f64) {
        let (rot, pos) = tool_pose(robot, q);
        let ep = target_pos - pos;
        let eo = if full_pose {
            rotation_log(&(target_rot * rot.transpose()))
        } else {
            Vec3::zeros()
        };
        ([ep.x, ep.y, ep.z, eo.x, eo.y, eo.z], ep.norm(), eo.norm())
    };
    let rows = if full_pose { 6 } else { 3 };
    let cost = |e: &[f64; 6]| e[..rows].iter().map(|x| x * x).sum::<f64>();

    let mut rng_state: u64 = 0x9E37_79B9_7F4A_7C15;
    let mut next_uniform = || {
        rng_state ^= rng_state << 13;
        rng_state ^= rng_state >> 7;
        rng_state ^= rng_state << 17;
        (rng_state >> 11) as f64 / (1u64 << 53) as f64
    };

    let mut residuals: Vec<f64> = Vec::new();
    let mut best: Option<(f64, JointVector)> = None;
    for attempt in 0..=options.restarts {
        let start = if attempt == 0 {
            clamp(seed)
        } else {
            let mut q = JointVector::zeros();
            for i in 0..n {
                // stay off the limits so that the first steps can go either way
                let u = 0.1 + 0.8 * next_uniform();
                q[i] = lo[i] + (hi[i] - lo[i]) * u;
            }
            q
        };
        let mut q = start;
        let (mut e, mut ep, mut eo) = error(&q);
        let mut c = cost(&e);
        let mut lambda = options.damping;
        for _ in 0..options.max_iterations {
            if ep < options.position_tolerance && eo < options.orientation_tolerance {
                return Ok(q);
            }
            let jac = crate::jacobian::jacobian(robot, &q);
            // (JᵀJ + λ² I) dq = Jᵀ e on the leading n×n block
            let mut a = crate::JointMatrix::identity();
            let mut b = JointVector::zeros();
            for r in 0..n {
                for s in 0..n {
                    let mut sum = 0.0;
                    for k in 0..rows {
                        sum += jac[(k, r)] * jac[(k, s)];
                    }
                    a[(r, s)] = sum;
                }
                let mut sum = 0.0;
                for k in 0..rows {
                    sum += jac[(k, r)] * e[k];
                }
                b[r] = sum;
            }
            let gradient = b.norm();
            let mut improved = false;
            while lambda < 1e12 {
                let mut m = a;
                for r in 0..n {
                    m[(r, r)] += lambda * lambda;
                }
                let mut dq = b;
                if !crate::dynamics::cholesky_solve_in_place(&mut m, &mut dq, n) {
                    lambda *= 10.0;
                    continue;
                }
                let q_new = clamp(&(q + dq));
                let (e_new, ep_new, eo_new) = error(&q_new);
                let c_new = cost(&e_new);
                if c_new < c {
                    q = q_new;
                    (e, ep, eo, c) = (e_new, ep_new, eo_new, c_new);
                    lambda = (lambda * 0.3).max(1e-12);
                    improved = true;
                    break;
                }
                lambda *= 4.0;
            }
            if !improved || gradient < 1e-15 {
                break; // stalled: a local minimum, or the closest reachable point
            }
        }
        if ep < options.position_tolerance && eo < options.orientation_tolerance {
            return Ok(q);
        }
        residuals.push(c.sqrt());
        if best.as_ref().is_none_or(|(bc, _)| c < *bc) {
            best = Some((c, q));
        }
    }
    let best_residual = best.map_or(f64::NAN, |(c, _)| c.sqrt());
    // Several attempts stalling at the same residual: that is the closest reachable point.
    let agreeing = residuals
        .iter()
        .filter(|r| (*r - best_residual).abs() < 1e-6 * (1.0 + best_residual))
        .count();
    let what = if full_pose { "pose" } else { "position" };
    if agreeing >= residuals.len().min(3) {
        Err(IkError::Unreachable(format!(
            "{agreeing} of {} attempts stall {best_residual:.3e} from the target {what}: the closest the arm gets",
            residuals.len()
        )))
    } else {
        Err(IkError::NoConvergence(format!(
            "best residual {best_residual:.3e} (m / rad) after {} attempts of {} iterations",
            residuals.len(),
            options.max_iterations
        )))
    }
}

/// The rotation vector (axis · angle, rad) of a rotation matrix, accurate to round-off near
/// the identity (an `acos` of the trace would resolve only ~1e-8 rad).
fn rotation_log(r: &Mat3) -> Vec3 {
    let s = Vec3::new(
        r[(2, 1)] - r[(1, 2)],
        r[(0, 2)] - r[(2, 0)],
        r[(1, 0)] - r[(0, 1)],
    ) * 0.5;
    let c = (r.trace() - 1.0) * 0.5;
    let sn = s.norm();
    let angle = sn.atan2(c);
    if angle > PI - 1e-6 {
        // near π the skew part vanishes: take the axis from the symmetric part
        return nalgebra::Rotation3::from_matrix_unchecked(*r).scaled_axis();
    }
    if sn < 1e-300 {
        return Vec3::zeros();
    }
    s * (angle / sn)
}
