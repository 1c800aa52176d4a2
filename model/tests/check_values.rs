//! The PUMA 560 check values of `robot-models.md` (from Corke's Robotics Toolbox).

use arm_model::{crba, dynamics, kinematics, JointVector, Robot, Vec3};

fn q6(v: [f64; 6]) -> JointVector {
    let mut q = JointVector::zeros();
    q.fixed_rows_mut::<6>(0).copy_from_slice(&v);
    q
}

#[test]
fn puma560_gravity_at_zero_matches_the_toolbox() {
    let sut = Robot::builtin("puma560").unwrap();
    let g = dynamics::gravity(&sut, &JointVector::zeros());
    let expected = [0.0, 37.48367, 0.24893, 0.0, 0.0, 0.0];
    for i in 0..6 {
        assert!(
            (g[i] - expected[i]).abs() < 1e-5,
            "joint {}: {} vs {}",
            i + 1,
            g[i],
            expected[i]
        );
    }
}

#[test]
fn puma560_gravity_at_ready_pose_matches_the_toolbox() {
    let sut = Robot::builtin("puma560").unwrap();
    let half = std::f64::consts::FRAC_PI_2;
    let g = dynamics::gravity(&sut, &q6([0.0, half, -half, 0.0, 0.0, 0.0]));
    let expected = [0.0, -0.77524, 0.24893, 0.0, 0.0, 0.0];
    for i in 0..6 {
        assert!(
            (g[i] - expected[i]).abs() < 1e-5,
            "joint {}: {} vs {}",
            i + 1,
            g[i],
            expected[i]
        );
    }
}

#[test]
fn puma560_mass_diagonal_at_zero_matches_the_toolbox() {
    let sut = Robot::builtin("puma560").unwrap();
    let m = crba::mass_matrix(&sut, &JointVector::zeros());
    let expected = [3.96113, 4.45662, 0.93865, 0.19243, 0.17135, 0.1941];
    for i in 0..6 {
        assert!(
            (m[(i, i)] - expected[i]).abs() < 1e-5,
            "M[{i}][{i}] = {} vs {}",
            m[(i, i)],
            expected[i]
        );
    }
    assert_eq!(m[(6, 6)], 1.0);
}

#[test]
fn puma560_tool_at_zero_matches_the_toolbox() {
    let sut = Robot::builtin("puma560").unwrap();
    let t = kinematics::fk(&sut, &JointVector::zeros());
    assert!((t.translation.vector - Vec3::new(0.4521, -0.15005, 1.10363)).norm() < 1e-5);
    assert!(t.rotation.angle() < 1e-12);
}

#[test]
fn paper6_shares_the_puma_dynamics_and_widens_joint_4() {
    let puma = Robot::builtin("puma560").unwrap();
    let sut = Robot::builtin("paper6").unwrap();
    assert_eq!(sut.name, "paper6");
    assert_eq!(sut.joints[3].limits.q_min, -std::f64::consts::PI);
    assert_eq!(sut.joints[3].limits.q_max, std::f64::consts::PI);
    let taus: Vec<f64> = sut.joints.iter().map(|j| j.limits.tau_max).collect();
    assert_eq!(taus, vec![97.6, 186.4, 89.4, 24.2, 20.1, 21.3]);
    for (a, b) in puma.joints.iter().zip(&sut.joints) {
        assert_eq!(a.inertial, b.inertial);
        assert_eq!(
            (a.armature, a.viscous, a.coulomb_pos, a.coulomb_neg),
            (b.armature, b.viscous, b.coulomb_pos, b.coulomb_neg)
        );
        assert_eq!(a.dh, b.dh);
    }
}
