//! Free motion without friction or torque conserves energy: RK4 on `forward_dynamics`, every
//! built-in robot, seeded random starts.
//!
//! Energy E = ½ q̇ᵀ M(q) q̇ (armature included) − Σ mᵢ gᵀ cᵢ(q) (cᵢ: link i's centre of mass in
//! the base frame). Bound: over 1 s at dt = 0.25 ms (4000 RK4 steps) the drift |E(t) − E(0)|
//! stays below 1e-9 × the energy scale (kinetic energy at the start plus a potential-energy
//! swing Σ mᵢ |g| · 2 (|aᵢ| + |dᵢ| + |comᵢ|), 40–330 J here). Measured: at most 3e-11 × scale
//! (UR5, whose light wrist is the stiffest), 1e-15 on the PUMA. A wrong model (a sign error
//! in C, a missing term) drifts by percent.

mod common;

use arm_model::dynamics::forward_dynamics;
use arm_model::rnea::Terms;
use arm_model::{crba, kinematics, JointVector, Robot};
use common::{builtins, random_q, random_vec, rng};

fn energy(robot: &Robot, q: &JointVector, qd: &JointVector) -> f64 {
    let m = crba::mass_matrix(robot, q);
    let mut kinetic = 0.0;
    for i in 0..robot.n() {
        for j in 0..robot.n() {
            kinetic += 0.5 * qd[i] * m[(i, j)] * qd[j];
        }
    }
    let frames = kinematics::fk_frames(robot, q);
    let potential: f64 = robot
        .joints
        .iter()
        .enumerate()
        .map(|(i, j)| {
            -j.inertial.mass
                * robot.gravity.dot(
                    &(frames.base_from_link[i] * nalgebra::Point3::from(j.inertial.com)).coords,
                )
        })
        .sum();
    kinetic + potential
}

fn rk4_step(robot: &Robot, q: &mut JointVector, qd: &mut JointVector, dt: f64) {
    let tau = JointVector::zeros();
    let f = |q: &JointVector, qd: &JointVector| {
        forward_dynamics(robot, q, qd, &tau, Terms::NO_FRICTION)
    };
    let k1v = *qd;
    let k1a = f(q, qd);
    let k2v = *qd + k1a * (dt / 2.0);
    let k2a = f(&(*q + k1v * (dt / 2.0)), &k2v);
    let k3v = *qd + k2a * (dt / 2.0);
    let k3a = f(&(*q + k2v * (dt / 2.0)), &k3v);
    let k4v = *qd + k3a * dt;
    let k4a = f(&(*q + k3v * dt), &k4v);
    *q += (k1v + k2v * 2.0 + k3v * 2.0 + k4v) * (dt / 6.0);
    *qd += (k1a + k2a * 2.0 + k3a * 2.0 + k4a) * (dt / 6.0);
}

#[test]
fn free_motion_without_friction_conserves_energy() {
    let mut rng = rng(21);
    let dt = 2.5e-4;
    for sut in builtins() {
        for _ in 0..3 {
            let mut q = random_q(&sut, &mut rng);
            let mut qd = random_vec(&sut, &mut rng, 1.0);
            let e0 = energy(&sut, &q, &qd);
            let kinetic0 = e0 - energy(&sut, &q, &JointVector::zeros());
            let swing: f64 = sut
                .joints
                .iter()
                .map(|j| {
                    j.inertial.mass
                        * sut.gravity.norm()
                        * 2.0
                        * (j.dh.a.abs() + j.dh.d.abs() + j.inertial.com.norm())
                })
                .sum();
            let scale = kinetic0 + swing;
            let mut worst: f64 = 0.0;
            for _ in 0..4000 {
                rk4_step(&sut, &mut q, &mut qd, dt);
                worst = worst.max((energy(&sut, &q, &qd) - e0).abs());
            }
            assert!(
                worst < 1e-9 * scale,
                "{}: energy drift {worst:e} J (scale {scale:.3} J)",
                sut.name
            );
        }
    }
}
