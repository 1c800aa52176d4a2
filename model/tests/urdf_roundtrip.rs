//! Every built-in exported as URDF and imported again has the same kinematics and dynamics
//! (tool pose, Jacobian, RNEA with friction, mass matrix, gravity, Coriolis, forward dynamics)
//! to 1e-12, relative to the size of each value, on random states.

mod common;

use arm_model::rnea::{rnea, Terms};
use arm_model::urdf::{to_urdf, UrdfOptions};
use arm_model::{crba, dynamics, jacobian, kinematics, DhConvention, Robot};

fn close(what: &str, robot: &str, a: &[f64], b: &[f64]) {
    let scale = a.iter().fold(1.0_f64, |m, x| m.max(x.abs()));
    for (k, (x, y)) in a.iter().zip(b).enumerate() {
        assert!(
            (x - y).abs() <= 1e-12 * scale,
            "{robot}: {what}[{k}]: {x} (built-in) vs {y} (re-imported), scale {scale}"
        );
    }
}

fn reimport(robot: &Robot) -> Robot {
    let text = to_urdf(robot);
    Robot::from_urdf_str(
        &text,
        &format!("{}.urdf", robot.name),
        &UrdfOptions::default(),
    )
    .unwrap_or_else(|e| panic!("{}: {e}\n{text}", robot.name))
}

#[test]
fn every_builtin_survives_export_and_import_to_1e_12() {
    let mut rng = common::rng(20);
    for sut in common::builtins() {
        let back = reimport(&sut);
        assert_eq!(back.convention, DhConvention::General);
        assert_eq!(back.n(), sut.n());
        for (a, b) in sut.joints.iter().zip(&back.joints) {
            assert_eq!(a.name, b.name);
            assert_eq!(a.limits, b.limits, "{}: limits of {}", sut.name, a.name);
            assert_eq!(
                (a.armature, a.viscous, a.coulomb_pos, a.coulomb_neg),
                (b.armature, b.viscous, b.coulomb_pos, b.coulomb_neg)
            );
        }
        assert_eq!(sut.gravity, back.gravity);
        assert_eq!(sut.coulomb_smoothing, back.coulomb_smoothing);
        for _ in 0..20 {
            let q = common::random_q(&sut, &mut rng);
            let qd = common::random_vec(&sut, &mut rng, 2.0);
            let qdd = common::random_vec(&sut, &mut rng, 5.0);
            let (ta, tb) = (kinematics::fk(&sut, &q), kinematics::fk(&back, &q));
            let name = sut.name.as_str();
            close(
                "tool position",
                name,
                ta.translation.vector.as_slice(),
                tb.translation.vector.as_slice(),
            );
            let (ra, rb) = (
                ta.rotation.to_rotation_matrix(),
                tb.rotation.to_rotation_matrix(),
            );
            close(
                "tool rotation",
                name,
                ra.matrix().as_slice(),
                rb.matrix().as_slice(),
            );
            close(
                "jacobian",
                name,
                jacobian::jacobian(&sut, &q).as_slice(),
                jacobian::jacobian(&back, &q).as_slice(),
            );
            close(
                "rnea",
                name,
                rnea(&sut, &q, &qd, &qdd).as_slice(),
                rnea(&back, &q, &qd, &qdd).as_slice(),
            );
            close(
                "mass matrix",
                name,
                crba::mass_matrix(&sut, &q).as_slice(),
                crba::mass_matrix(&back, &q).as_slice(),
            );
            close(
                "gravity",
                name,
                dynamics::gravity(&sut, &q).as_slice(),
                dynamics::gravity(&back, &q).as_slice(),
            );
            close(
                "coriolis",
                name,
                dynamics::coriolis(&sut, &q, &qd).as_slice(),
                dynamics::coriolis(&back, &q, &qd).as_slice(),
            );
            close(
                "coriolis matrix",
                name,
                dynamics::coriolis_matrix(&sut, &q, &qd).as_slice(),
                dynamics::coriolis_matrix(&back, &q, &qd).as_slice(),
            );
            let tau = common::random_vec(&sut, &mut rng, 10.0);
            close(
                "forward dynamics",
                name,
                dynamics::forward_dynamics(&sut, &q, &qd, &tau, Terms::ALL).as_slice(),
                dynamics::forward_dynamics(&back, &q, &qd, &tau, Terms::ALL).as_slice(),
            );
        }
    }
}

#[test]
fn an_imported_robot_exports_and_imports_to_itself() {
    let mut rng = common::rng(21);
    for sut in common::builtins() {
        let once = reimport(&sut);
        let twice = reimport(&once);
        for _ in 0..5 {
            let q = common::random_q(&sut, &mut rng);
            let qd = common::random_vec(&sut, &mut rng, 2.0);
            let name = sut.name.as_str();
            close(
                "rnea",
                name,
                rnea(&once, &q, &qd, &qd).as_slice(),
                rnea(&twice, &q, &qd, &qd).as_slice(),
            );
            close(
                "tool position",
                name,
                kinematics::fk(&once, &q).translation.vector.as_slice(),
                kinematics::fk(&twice, &q).translation.vector.as_slice(),
            );
        }
    }
}

#[test]
fn no_friction_drops_damping_and_coulomb_friction() {
    let text = to_urdf(&Robot::builtin("paper6").unwrap());
    let options = UrdfOptions {
        friction: false,
        ..UrdfOptions::default()
    };
    let sut = Robot::from_urdf_str(&text, "paper6.urdf", &options).unwrap();
    assert!(sut
        .joints
        .iter()
        .all(|j| j.viscous == 0.0 && j.coulomb_pos == 0.0 && j.coulomb_neg == 0.0));
    assert!(
        sut.joints.iter().any(|j| j.armature > 0.0),
        "armature stays"
    );
}
