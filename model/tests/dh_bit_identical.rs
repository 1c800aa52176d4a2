//! The D-H built-ins' numbers, pinned: tool pose, Jacobian, RNEA, mass matrix, gravity, Coriolis
//! (vector and matrix) and forward dynamics at fixed states, as f64 bit patterns.
//!
//! - `reference/dh_bits.txt`, written by this model (dev profile) after the joint angles' sine
//!   and cosine moved to one pass over all joints (`trig::sin_cos_lanes`): bit-identical, so a
//!   change of any operation's order shows here (the sparse D-H paths give the same numbers as
//!   the full products).
//! - `reference/dh_bits_66f2421.txt`, written at commit 66f2421, before the general joint form
//!   and with glibc's `sincos`: the same numbers to rounding (the lanes' sine and cosine are
//!   within 2⁻⁵² of glibc's).
//!
//! `ARM_MODEL_WRITE_DH_BITS=<file> cargo test -p arm-model --test dh_bit_identical` writes the
//! current bits to `<file>`.

use arm_model::rnea::{rnea, Terms};
use arm_model::{crba, dynamics, jacobian, kinematics, JointVector, Robot};

/// Every output at state `k` of `robot`, in the file's order.
fn outputs(r: &Robot, k: usize) -> Vec<f64> {
    let f = |i: usize, s: f64| ((i as f64 + 1.0) * 0.37 + k as f64 * 1.3).sin() * s;
    let (mut q, mut qd, mut qdd) = (
        JointVector::zeros(),
        JointVector::zeros(),
        JointVector::zeros(),
    );
    for i in 0..r.n() {
        q[i] = f(i, 2.0);
        qd[i] = f(i + 7, 1.5);
        qdd[i] = f(i + 3, 4.0);
    }
    let mut vals: Vec<f64> = Vec::new();
    let t = kinematics::fk(r, &q);
    vals.extend(t.translation.vector.iter());
    vals.extend(t.rotation.coords.iter());
    vals.extend(jacobian::jacobian(r, &q).iter());
    vals.extend(rnea(r, &q, &qd, &qdd).iter());
    vals.extend(crba::mass_matrix(r, &q).iter());
    vals.extend(dynamics::gravity(r, &q).iter());
    vals.extend(dynamics::coriolis(r, &q, &qd).iter());
    vals.extend(dynamics::coriolis_matrix(r, &q, &qd).iter());
    vals.extend(dynamics::forward_dynamics(r, &q, &qd, &qdd, Terms::ALL).iter());
    vals
}

/// (robot, state, bits) of each line of a reference file.
fn reference(text: &str) -> Vec<(String, usize, Vec<u64>)> {
    text.lines()
        .filter(|l| !l.trim().is_empty())
        .map(|line| {
            let mut items = line.split_whitespace();
            let name = items.next().expect("robot").to_string();
            let k: usize = items.next().expect("state").parse().expect("a number");
            let bits = items
                .map(|h| u64::from_str_radix(h, 16).expect("hex bits"))
                .collect();
            (name, k, bits)
        })
        .collect()
}

#[test]
fn dh_builtins_are_bit_identical_to_their_pinned_numbers() {
    let rows = reference(include_str!("reference/dh_bits.txt"));
    if let Ok(path) = std::env::var("ARM_MODEL_WRITE_DH_BITS") {
        let mut text = String::new();
        for (name, k, _) in &rows {
            let got = outputs(&Robot::builtin(name).unwrap(), *k);
            let hex: Vec<String> = got
                .iter()
                .map(|g| format!("{:016x}", g.to_bits()))
                .collect();
            text += &format!("{name} {k} {}\n", hex.join(" "));
        }
        std::fs::write(&path, text).expect("write the reference");
        return;
    }
    for (name, k, want) in &rows {
        let got = outputs(&Robot::builtin(name).unwrap(), *k);
        assert_eq!(got.len(), want.len(), "{name} state {k}");
        for (i, (g, w)) in got.iter().zip(want).enumerate() {
            assert_eq!(
                g.to_bits(),
                *w,
                "{name} state {k} value {i}: {g:e} vs {:e} pinned",
                f64::from_bits(*w)
            );
        }
    }
    assert_eq!(rows.len(), 12, "puma560, paper6, ur5 × 4 states");
}

#[test]
fn dh_builtins_match_the_model_before_the_general_form_to_rounding() {
    let rows = reference(include_str!("reference/dh_bits_66f2421.txt"));
    let mut worst = 0.0f64;
    for (name, k, want) in &rows {
        let got = outputs(&Robot::builtin(name).unwrap(), *k);
        assert_eq!(got.len(), want.len(), "{name} state {k}");
        // each output against the largest of its kind's magnitudes (a matrix's entries share
        // one scale), so that a near-zero entry is held to the rounding of its neighbours
        let scale = want
            .iter()
            .map(|w| f64::from_bits(*w).abs())
            .fold(1.0, f64::max);
        for (i, (g, w)) in got.iter().zip(want).enumerate() {
            let w = f64::from_bits(*w);
            let err = (g - w).abs() / scale;
            worst = worst.max(err);
            assert!(
                err <= 1e-14,
                "{name} state {k} value {i}: {g:e} vs {w:e} at 66f2421"
            );
        }
    }
    assert_eq!(rows.len(), 12, "puma560, paper6, ur5 × 4 states");
    eprintln!(
        "largest difference from 66f2421, relative to each state's largest output: {worst:e}"
    );
}
