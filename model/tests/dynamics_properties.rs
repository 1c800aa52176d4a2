//! Dynamics properties for every built-in robot, on seeded random states: the algorithms
//! check each other (Pinocchio's unit-test pattern).

mod common;

use arm_model::rnea::{rnea_with, Terms};
use arm_model::{crba, dynamics, JointMatrix, JointVector};
use common::{builtins, random_q, random_vec, rng};

const STATES: usize = 50;

#[test]
fn mass_matrix_is_symmetric_positive_definite_with_identity_past_n() {
    let mut rng = rng(1);
    for sut in builtins() {
        let n = sut.n();
        for _ in 0..STATES {
            let q = random_q(&sut, &mut rng);
            let m = crba::mass_matrix(&sut, &q);
            assert!(
                (m - m.transpose()).abs().max() < 1e-12,
                "{}: M not symmetric",
                sut.name
            );
            let block = m.view((0, 0), (n, n)).into_owned();
            let eig = nalgebra::SymmetricEigen::new(block).eigenvalues;
            assert!(
                eig.min() > 0.0,
                "{}: M not positive definite, eigenvalues {eig}",
                sut.name
            );
            for i in 0..7 {
                for j in 0..7 {
                    if i >= n || j >= n {
                        assert_eq!(m[(i, j)], if i == j { 1.0 } else { 0.0 });
                    }
                }
            }
        }
    }
}

#[test]
fn mass_matrix_columns_equal_rnea_of_unit_accelerations() {
    let mut rng = rng(2);
    for sut in builtins() {
        for _ in 0..STATES {
            let q = random_q(&sut, &mut rng);
            let m = crba::mass_matrix(&sut, &q);
            for i in 0..sut.n() {
                let mut e = JointVector::zeros();
                e[i] = 1.0;
                let col = rnea_with(&sut, &q, &JointVector::zeros(), &e, Terms::INERTIAL);
                let err = (col - m.column(i)).abs().max();
                assert!(
                    err < 1e-12 * (1.0 + m.abs().max()),
                    "{}: column {i} off by {err}",
                    sut.name
                );
            }
        }
    }
}

#[test]
fn rnea_equals_m_qdd_plus_c_qd_plus_g_without_friction() {
    let mut rng = rng(3);
    for sut in builtins() {
        for _ in 0..STATES {
            let q = random_q(&sut, &mut rng);
            let qd = random_vec(&sut, &mut rng, 2.0);
            let qdd = random_vec(&sut, &mut rng, 5.0);
            let tau = rnea_with(&sut, &q, &qd, &qdd, Terms::NO_FRICTION);
            let m = crba::mass_matrix(&sut, &q);
            let mut m_qdd = m * qdd;
            m_qdd.rows_mut(sut.n(), 7 - sut.n()).fill(0.0);
            let c_qd = dynamics::coriolis(&sut, &q, &qd);
            let c_mat_qd = dynamics::coriolis_matrix(&sut, &q, &qd) * qd;
            let g = dynamics::gravity(&sut, &q);
            let sum = m_qdd + c_qd + g;
            let scale = 1.0 + tau.abs().max();
            assert!(
                (tau - sum).abs().max() < 1e-10 * scale,
                "{}: rnea {tau} vs {sum}",
                sut.name
            );
            assert!(
                (c_qd - c_mat_qd).abs().max() < 1e-10 * scale,
                "{}: C(q,q̇)q̇ {c_mat_qd} vs {c_qd}",
                sut.name
            );
        }
    }
}

#[test]
fn forward_then_inverse_dynamics_returns_tau() {
    let mut rng = rng(4);
    for sut in builtins() {
        for terms in [Terms::ALL, Terms::NO_FRICTION, Terms::INERTIAL] {
            for _ in 0..STATES {
                let q = random_q(&sut, &mut rng);
                let qd = random_vec(&sut, &mut rng, 2.0);
                let tau = random_vec(&sut, &mut rng, 20.0);
                let qdd = dynamics::forward_dynamics(&sut, &q, &qd, &tau, terms);
                let back = rnea_with(&sut, &q, &qd, &qdd, terms);
                let err = (back - tau).abs().max();
                assert!(err < 1e-9, "{}: τ back off by {err}", sut.name);
                assert!(qdd.rows(sut.n(), 7 - sut.n()).iter().all(|&x| x == 0.0));
            }
        }
    }
}

#[test]
fn one_factorisation_answers_every_torque_and_its_bias_is_rnea_at_rest() {
    let mut rng = rng(14);
    for sut in builtins() {
        for _ in 0..STATES {
            let q = random_q(&sut, &mut rng);
            let qd = random_vec(&sut, &mut rng, 2.0);
            let factored = dynamics::FactoredDynamics::new(&sut, &q, &qd, Terms::ALL);
            let bias = rnea_with(&sut, &q, &qd, &JointVector::zeros(), Terms::ALL);
            assert_eq!(factored.bias(), &bias, "{}", sut.name);
            // the bias alone accelerates nothing
            assert!(factored.accel(&bias).abs().max() < 1e-9, "{}", sut.name);
            for _ in 0..4 {
                let qdd = random_vec(&sut, &mut rng, 3.0);
                let tau = rnea_with(&sut, &q, &qd, &qdd, Terms::ALL);
                let back = factored.accel(&tau);
                let err = (back - qdd).abs().max();
                assert!(err < 1e-9, "{}: q̈ back off by {err}", sut.name);
            }
        }
    }
}

#[test]
fn m_dot_minus_two_c_is_skew_symmetric() {
    let mut rng = rng(5);
    let h = 1e-6;
    for sut in builtins() {
        for _ in 0..STATES {
            let q = random_q(&sut, &mut rng);
            let qd = random_vec(&sut, &mut rng, 2.0);
            let m_dot: JointMatrix = (crba::mass_matrix(&sut, &(q + qd * h))
                - crba::mass_matrix(&sut, &(q - qd * h)))
                / (2.0 * h);
            let c = dynamics::coriolis_matrix(&sut, &q, &qd);
            let s = m_dot - c * 2.0;
            let err = (s + s.transpose()).abs().max();
            assert!(
                err < 1e-6 * (1.0 + m_dot.abs().max()),
                "{}: Ṁ − 2C not skew, |S + Sᵀ| = {err}",
                sut.name
            );
        }
    }
}

#[test]
fn coriolis_matrix_is_the_christoffel_one() {
    // Christoffel symbols by central differences of M: C_kj = Σ_i ½(∂_i M_kj + ∂_j M_ki − ∂_k M_ij) q̇_i
    let mut rng = rng(6);
    let h = 1e-6;
    for sut in builtins() {
        let n = sut.n();
        for _ in 0..10 {
            let q = random_q(&sut, &mut rng);
            let qd = random_vec(&sut, &mut rng, 2.0);
            let dm: Vec<JointMatrix> = (0..n)
                .map(|i| {
                    let mut e = JointVector::zeros();
                    e[i] = h;
                    (crba::mass_matrix(&sut, &(q + e)) - crba::mass_matrix(&sut, &(q - e)))
                        / (2.0 * h)
                })
                .collect();
            let mut expected = JointMatrix::zeros();
            for k in 0..n {
                for j in 0..n {
                    for i in 0..n {
                        expected[(k, j)] +=
                            0.5 * (dm[i][(k, j)] + dm[j][(k, i)] - dm[k][(i, j)]) * qd[i];
                    }
                }
            }
            let c = dynamics::coriolis_matrix(&sut, &q, &qd);
            let err = (c - expected).abs().max();
            assert!(
                err < 1e-6 * (1.0 + expected.abs().max()),
                "{}: C off the Christoffel form by {err}",
                sut.name
            );
        }
    }
}

#[test]
fn friction_is_viscous_plus_smoothed_coulomb_with_separate_signs() {
    let sut = arm_model::Robot::builtin("puma560").unwrap();
    let mut qd = JointVector::zeros();
    qd[0] = 1.0; // far past the smoothing: tanh ≈ 1
    qd[1] = -1.0;
    let f = dynamics::friction(&sut, &qd);
    let (j1, j2) = (&sut.joints[0], &sut.joints[1]);
    assert!((f[0] - (j1.viscous + j1.coulomb_pos)).abs() < 1e-9);
    assert!((f[1] - (-j2.viscous - j2.coulomb_neg)).abs() < 1e-9);
    assert_eq!(
        dynamics::friction(&sut, &JointVector::zeros()),
        JointVector::zeros()
    );
}
