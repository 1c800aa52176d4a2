//! Kinematics properties for every built-in robot: the Jacobian against finite differences of
//! FK, closed-form IK then FK for all 8 branches, and the numerical IK.

mod common;

use arm_model::ik::{self, Branch, IkError, IkOptions};
use arm_model::{jacobian, kinematics, JointVector, Robot, Transform, Vec3};
use common::{builtins, random_q, random_vec, rng};

/// Position error (m) and rotation error (Frobenius norm of the difference of the rotation
/// matrices, ≈ √2 × angle; free of the quaternion angle's 1e-8 resolution).
fn pose_error(a: &Transform, b: &Transform) -> (f64, f64) {
    let dp = (a.translation.vector - b.translation.vector).norm();
    let dr = (a.rotation.to_rotation_matrix().into_inner()
        - b.rotation.to_rotation_matrix().into_inner())
    .norm();
    (dp, dr)
}

#[test]
fn jacobian_matches_finite_differences_of_fk() {
    let mut rng = rng(11);
    let h = 1e-7;
    for sut in builtins() {
        for _ in 0..30 {
            let q = random_q(&sut, &mut rng);
            let j = jacobian::jacobian(&sut, &q);
            for i in 0..sut.n() {
                let mut e = JointVector::zeros();
                e[i] = h;
                let plus = kinematics::fk(&sut, &(q + e));
                let minus = kinematics::fk(&sut, &(q - e));
                let v = (plus.translation.vector - minus.translation.vector) / (2.0 * h);
                let w = (plus.rotation * minus.rotation.inverse()).scaled_axis() / (2.0 * h);
                let col = j.column(i);
                let err_v = (Vec3::new(col[0], col[1], col[2]) - v).norm();
                let err_w = (Vec3::new(col[3], col[4], col[5]) - w).norm();
                assert!(
                    err_v < 1e-6 && err_w < 1e-6,
                    "{} column {i}: {err_v:e}, {err_w:e}",
                    sut.name
                );
            }
            for i in sut.n()..7 {
                assert!(j.column(i).iter().all(|&x| x == 0.0));
            }
        }
    }
}

#[test]
fn fk_frames_agree_with_fk_and_the_tool_offset() {
    let mut rng = rng(12);
    for sut in builtins() {
        let q = random_q(&sut, &mut rng);
        let frames = kinematics::fk_frames(&sut, &q);
        let tool = kinematics::fk(&sut, &q);
        let (dp, dr) = pose_error(&frames.base_from_tool, &tool);
        assert!(dp < 1e-12 && dr < 1e-9);
        let via_flange = frames.base_from_link[sut.n() - 1] * sut.flange_from_tool;
        let (dp, dr) = pose_error(&via_flange, &tool);
        assert!(dp < 1e-12 && dr < 1e-9, "{}", sut.name);
        for i in sut.n()..7 {
            assert_eq!(frames.base_from_link[i], Transform::identity());
        }
    }
}

#[test]
fn only_the_puma_type_arms_have_a_closed_form() {
    for sut in builtins() {
        let expected = sut.name == "puma560" || sut.name == "paper6";
        assert_eq!(ik::is_puma_type(&sut), expected, "{}", sut.name);
    }
    let ur5 = Robot::builtin("ur5").unwrap();
    assert!(matches!(
        ik::ik_all(&ur5, &Transform::identity()),
        Err(IkError::NoClosedForm(_))
    ));
}

/// A PUMA variant with every offset the closed form must invert: a1, d1, d2, d3, a3, d4, d6,
/// joint-angle offsets, negative twists and a tool offset.
fn puma_with_offsets() -> Robot {
    let mut robot = Robot::builtin("puma560").unwrap();
    robot.joints[0].dh.a = 0.15;
    robot.joints[0].dh.alpha = -std::f64::consts::FRAC_PI_2;
    robot.joints[1].dh.d = 0.05;
    robot.joints[1].dh.theta_offset = 0.3;
    robot.joints[2].dh.alpha = std::f64::consts::FRAC_PI_2;
    robot.joints[3].dh.alpha = -std::f64::consts::FRAC_PI_2;
    robot.joints[4].dh.alpha = std::f64::consts::FRAC_PI_2;
    robot.joints[4].dh.theta_offset = -0.2;
    robot.joints[5].dh.d = 0.07;
    robot.flange_from_tool = Transform::from_parts(
        nalgebra::Translation3::new(0.01, -0.02, 0.12),
        nalgebra::UnitQuaternion::from_euler_angles(0.1, -0.2, 0.3),
    );
    for j in &mut robot.joints {
        j.limits.q_min = -2.0 * std::f64::consts::PI;
        j.limits.q_max = 2.0 * std::f64::consts::PI;
    }
    robot
}

#[test]
fn ik_then_fk_returns_the_pose_for_all_eight_branches() {
    let mut rng = rng(13);
    let robots = [
        Robot::builtin("puma560").unwrap(),
        Robot::builtin("paper6").unwrap(),
        puma_with_offsets(),
    ];
    for sut in &robots {
        assert!(ik::is_puma_type(sut));
        for _ in 0..200 {
            let q = random_q(sut, &mut rng);
            let target = kinematics::fk(sut, &q);
            let all = ik::ik_all(sut, &target).unwrap();
            if sut.joints[0].dh.a == 0.0 {
                assert_eq!(all.len(), 8);
            } else {
                assert!(all.len() == 8 || all.len() == 4, "{} branches", all.len());
            }
            for (k, s) in all.iter().enumerate() {
                if all.len() == 8 {
                    assert_eq!(s.branch, Branch::ALL[k]);
                }
                let (dp, dr) = pose_error(&kinematics::fk(sut, &s.q), &target);
                assert!(
                    dp < 1e-9 && dr < 1e-9,
                    "{} branch {k}: {dp:e} m, {dr:e} rad at q = {q}",
                    sut.name
                );
            }
            // the original configuration is one of them (mod 2π)
            let found = all.iter().any(|s| {
                (0..6).all(|i| {
                    let d = (s.q[i] - q[i]).rem_euclid(2.0 * std::f64::consts::PI);
                    !(1e-7..=2.0 * std::f64::consts::PI - 1e-7).contains(&d)
                })
            });
            assert!(found, "{}: q = {q} not among the branches", sut.name);
        }
    }
}

#[test]
fn the_eight_branches_are_distinct_away_from_singularities() {
    let sut = Robot::builtin("paper6").unwrap();
    let q = JointVector::from_column_slice(&[0.4, 0.9, -0.6, 0.5, 0.8, -0.3, 0.0]);
    let all = ik::ik_all(&sut, &kinematics::fk(&sut, &q)).unwrap();
    for a in 0..8 {
        for b in (a + 1)..8 {
            assert!(
                (all[a].q - all[b].q).norm() > 1e-3,
                "branches {a} and {b} coincide"
            );
        }
    }
}

#[test]
fn closed_form_ik_picks_the_solution_nearest_the_seed_within_limits() {
    let mut rng = rng(14);
    let sut = Robot::builtin("paper6").unwrap();
    for _ in 0..100 {
        let q = random_q(&sut, &mut rng);
        let target = kinematics::fk(&sut, &q);
        let seed = q + random_vec(&sut, &mut rng, 0.05);
        let solved = ik::ik(&sut, &target, &seed).unwrap();
        assert!(sut.within_limits(&solved, 0.0));
        // q itself is within limits and near the seed; unless the wrist is near-singular it wins
        let (dp, dr) = pose_error(&kinematics::fk(&sut, &solved), &target);
        assert!(dp < 1e-9 && dr < 1e-9);
        assert!((solved - seed).norm() <= (q - seed).norm() + 1e-9);
    }
}

#[test]
fn closed_form_ik_handles_the_wrist_singularity_by_keeping_the_seeds_theta4() {
    let sut = Robot::builtin("puma560").unwrap();
    let target = kinematics::fk(&sut, &JointVector::zeros()); // θ5 = 0
    let mut seed = JointVector::zeros();
    seed[3] = 0.4;
    let solved = ik::ik(&sut, &target, &seed).unwrap();
    let (dp, dr) = pose_error(&kinematics::fk(&sut, &solved), &target);
    assert!(dp < 1e-9 && dr < 1e-9);
    assert!(
        (solved[3] - 0.4).abs() < 1e-9 && (solved[5] + 0.4).abs() < 1e-9,
        "{solved}"
    );
}

#[test]
fn unreachable_targets_are_refused_clearly() {
    let sut = Robot::builtin("puma560").unwrap();
    let far = Transform::translation(3.0, 0.0, 0.5);
    let err = ik::ik(&sut, &far, &JointVector::zeros()).unwrap_err();
    assert!(matches!(err, IkError::Unreachable(_)), "{err}");
    assert!(err.to_string().contains("out of reach"));
    // inside the shoulder offset cylinder (|d3| = 0.15 m) around joint 1's axis
    let near_axis = Transform::translation(0.01, 0.0, 0.8);
    let err = ik::ik_all(&sut, &near_axis).unwrap_err();
    assert!(matches!(err, IkError::Unreachable(_)), "{err}");
}

#[test]
fn a_pose_reachable_only_outside_the_limits_is_refused() {
    let mut sut = Robot::builtin("puma560").unwrap();
    let q = JointVector::from_column_slice(&[0.4, 0.9, -0.6, 0.5, 0.8, -0.3, 0.0]);
    let target = kinematics::fk(&sut, &q);
    // θ1 is 0.4 rad or about 2.04 rad on every branch: allow neither
    sut.joints[0].limits.q_min = 1.0;
    sut.joints[0].limits.q_max = 1.1;
    let err = ik::ik(&sut, &target, &q).unwrap_err();
    assert!(matches!(err, IkError::OutsideLimits(_)), "{err}");
}

#[test]
fn numerical_ik_solves_full_poses_for_six_joint_arms() {
    let mut rng = rng(15);
    for name in ["ur5", "puma560"] {
        let sut = Robot::builtin(name).unwrap();
        for _ in 0..30 {
            let q = random_q(&sut, &mut rng);
            let target = kinematics::fk(&sut, &q);
            let seed = q + random_vec(&sut, &mut rng, 0.3);
            let solved = ik::ik_numerical(&sut, &target, &seed, &IkOptions::default()).unwrap();
            assert!(sut.within_limits(&solved, 0.0));
            let (dp, dr) = pose_error(&kinematics::fk(&sut, &solved), &target);
            assert!(dp < 1e-9 && dr < 1e-9, "{name}: {dp:e} m, {dr:e} rad");
        }
    }
}

#[test]
fn numerical_ik_solves_positions_for_small_arms() {
    let mut rng = rng(16);
    for name in ["planar2", "arm3"] {
        let sut = Robot::builtin(name).unwrap();
        for _ in 0..30 {
            let q = random_q(&sut, &mut rng);
            let mut target = kinematics::fk(&sut, &q);
            target.rotation = nalgebra::UnitQuaternion::from_euler_angles(0.3, 0.2, 0.1); // ignored
            let solved = ik::ik(&sut, &target, &JointVector::zeros()).unwrap();
            let reached = kinematics::fk(&sut, &solved).translation.vector;
            assert!(
                (reached - target.translation.vector).norm() < 1e-9,
                "{name}"
            );
        }
    }
}

#[test]
fn planar2_cannot_reach_out_of_its_plane() {
    let sut = Robot::builtin("planar2").unwrap();
    let target = Transform::translation(0.5, 0.3, 0.2);
    let err = ik::ik(&sut, &target, &JointVector::zeros()).unwrap_err();
    assert!(matches!(err, IkError::Unreachable(_)), "{err}");
    let too_far = Transform::translation(2.0, 0.0, 0.0);
    assert!(matches!(
        ik::ik(&sut, &too_far, &JointVector::zeros()),
        Err(IkError::Unreachable(_))
    ));
}
