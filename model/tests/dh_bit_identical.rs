//! The D-H built-ins give bit-identical results to the model before the general joint form was
//! added: tool pose, Jacobian, RNEA, mass matrix, gravity, Coriolis (vector and matrix) and
//! forward dynamics at fixed states, against the f64 bit patterns in
//! `model/tests/reference/dh_bits.txt` (written by the model at commit 66f2421, with the same
//! states as below, in the dev profile).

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

#[test]
fn dh_builtins_are_bit_identical_to_before_the_general_form() {
    let text = include_str!("reference/dh_bits.txt");
    let mut rows = 0;
    for line in text.lines().filter(|l| !l.trim().is_empty()) {
        let mut items = line.split_whitespace();
        let name = items.next().expect("robot");
        let k: usize = items.next().expect("state").parse().expect("a number");
        let want: Vec<u64> = items
            .map(|h| u64::from_str_radix(h, 16).expect("hex bits"))
            .collect();
        let got = outputs(&Robot::builtin(name).unwrap(), k);
        assert_eq!(got.len(), want.len(), "{name} state {k}");
        for (i, (g, w)) in got.iter().zip(&want).enumerate() {
            assert_eq!(
                g.to_bits(),
                *w,
                "{name} state {k} value {i}: {g:e} vs {:e} before",
                f64::from_bits(*w)
            );
        }
        rows += 1;
    }
    assert_eq!(rows, 12, "puma560, paper6, ur5 × 4 states");
}
