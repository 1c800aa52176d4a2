//! Shared helpers for the model property tests: seeded random joint states for every built-in.
#![allow(dead_code)]

use arm_model::{JointVector, Robot};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Every built-in robot.
pub fn builtins() -> Vec<Robot> {
    Robot::BUILTINS
        .iter()
        .map(|name| Robot::builtin(name).unwrap())
        .collect()
}

/// A seeded generator (each test uses its own seed).
pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

/// A random position within the joint limits (entries past n are 0).
pub fn random_q(robot: &Robot, rng: &mut ChaCha8Rng) -> JointVector {
    let mut q = JointVector::zeros();
    for (i, j) in robot.joints.iter().enumerate() {
        q[i] = rng.gen_range(j.limits.q_min..j.limits.q_max);
    }
    q
}

/// A random vector with entries in ±`scale` (entries past n are 0).
pub fn random_vec(robot: &Robot, rng: &mut ChaCha8Rng, scale: f64) -> JointVector {
    let mut v = JointVector::zeros();
    for i in 0..robot.n() {
        v[i] = rng.gen_range(-scale..scale);
    }
    v
}
