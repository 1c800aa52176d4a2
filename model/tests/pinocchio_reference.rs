//! URDF robots imported by arm-model against reference values from Pinocchio 4.1
//! (`model/tests/reference/pinocchio_values.json`, written by `pinocchio_reference.py` beside
//! it): tip pose, RNEA without friction, mass matrix and gravity on random states, to 1e-9.
//! Armature is set to zero on the Rust side (URDF has none, so Pinocchio's model has none).
//! The robots: the hand-written UR5 URDF (`model/robots/ur5.urdf`, joint axes along y), the
//! URDF export of paper6, and that UR5 with a camera and a two-finger gripper hanging off the
//! chain (Pinocchio's reduced model, fingers locked at 0). And the URDF UR5 against the
//! built-in D-H one, payload at the flange included.

use arm_model::rnea::{rnea_with, Terms};
use arm_model::{crba, dynamics, kinematics, JointVector, Robot};
use serde_json::Value;

const TOL: f64 = 1e-9;

fn repo(rel: &str) -> String {
    format!("{}/../{rel}", env!("CARGO_MANIFEST_DIR"))
}

fn vector(v: &Value) -> Vec<f64> {
    v.as_array()
        .expect("an array")
        .iter()
        .map(|x| x.as_f64().expect("a number"))
        .collect()
}

fn joints(v: &Value) -> JointVector {
    let mut out = JointVector::zeros();
    for (i, x) in vector(v).into_iter().enumerate() {
        out[i] = x;
    }
    out
}

fn assert_close(what: &str, got: f64, want: f64) {
    assert!(
        (got - want).abs() <= TOL,
        "{what}: arm-model {got} vs Pinocchio {want} (difference {:e})",
        (got - want).abs()
    );
}

fn values() -> Value {
    let text = std::fs::read_to_string(repo("model/tests/reference/pinocchio_values.json"))
        .expect("reference values");
    serde_json::from_str(&text).expect("valid JSON")
}

#[test]
fn imported_urdfs_match_pinocchio_to_1e_9() {
    let values = values();
    assert_eq!(values["pinocchio"], "4.1.0");
    let robots = values["robots"].as_array().expect("robots");
    assert_eq!(robots.len(), 3);
    for entry in robots {
        let file = entry["urdf"].as_str().expect("urdf");
        let spec = format!("{}#tip={}", repo(file), entry["tip"].as_str().expect("tip"));
        let mut sut = Robot::load(&spec).unwrap_or_else(|e| panic!("{file}: {e}"));
        assert_eq!(
            sut.n() as u64,
            entry["joints"].as_u64().expect("joints"),
            "{file}"
        );
        for joint in &mut sut.joints {
            joint.armature = 0.0;
        }
        let n = sut.n();
        for (k, s) in entry["samples"]
            .as_array()
            .expect("samples")
            .iter()
            .enumerate()
        {
            let (q, v, a) = (joints(&s["q"]), joints(&s["v"]), joints(&s["a"]));
            let at = |what: &str| format!("{file} sample {k}: {what}");
            let tool = kinematics::fk(&sut, &q);
            for (i, want) in vector(&s["tip_translation"]).into_iter().enumerate() {
                assert_close(&at("tip position"), tool.translation.vector[i], want);
            }
            let rot = tool.rotation.to_rotation_matrix();
            for (r, row) in s["tip_rotation"]
                .as_array()
                .expect("rows")
                .iter()
                .enumerate()
            {
                for (c, want) in vector(row).into_iter().enumerate() {
                    assert_close(&at("tip rotation"), rot[(r, c)], want);
                }
            }
            let tau = rnea_with(&sut, &q, &v, &a, Terms::NO_FRICTION);
            let m = crba::mass_matrix(&sut, &q);
            let g = dynamics::gravity(&sut, &q);
            for i in 0..n {
                assert_close(&at("rnea"), tau[i], vector(&s["rnea"])[i]);
                assert_close(&at("gravity"), g[i], vector(&s["gravity"])[i]);
                let row = vector(&s["mass_matrix"][i]);
                for (j, want) in row.into_iter().enumerate() {
                    assert_close(&at("mass matrix"), m[(i, j)], want);
                }
            }
        }
    }
}

#[test]
fn the_urdf_ur5_is_the_builtin_ur5() {
    let dh = Robot::builtin("ur5").unwrap();
    let urdf = Robot::load(&repo("model/robots/ur5.urdf")).unwrap();
    assert_eq!(urdf.n(), 6);
    let q = JointVector::from_column_slice(&[0.3, -1.1, 1.4, -0.6, 0.9, -2.0, 0.0]);
    let qd = JointVector::from_column_slice(&[0.5, -0.4, 0.3, 1.0, -0.7, 0.2, 0.0]);
    let (a, b) = (kinematics::fk(&dh, &q), kinematics::fk(&urdf, &q));
    assert!((a.translation.vector - b.translation.vector).norm() < 1e-12);
    assert!(a.rotation.angle_to(&b.rotation) < 1e-12);
    let (ta, tb) = (
        rnea_with(&dh, &q, &qd, &qd, Terms::ALL),
        rnea_with(&urdf, &q, &qd, &qd, Terms::ALL),
    );
    assert!((ta - tb).norm() < 1e-11, "{ta} vs {tb}");
    assert!((crba::mass_matrix(&dh, &q) - crba::mass_matrix(&urdf, &q)).norm() < 1e-12);
    // the last link's frame sits on the tip (tool0, the flange): a payload lands where the
    // D-H model puts it
    let tool = urdf.flange_from_tool;
    assert!(tool.translation.vector.norm() < 1e-15 && tool.rotation.angle() < 1e-15);
    let payload = arm_model::Vec3::new(0.01, -0.02, 0.05);
    let (pa, pb) = (
        dh.with_payload(1.0, payload),
        urdf.with_payload(1.0, payload),
    );
    let (ta, tb) = (
        rnea_with(&pa, &q, &qd, &qd, Terms::ALL),
        rnea_with(&pb, &q, &qd, &qd, Terms::ALL),
    );
    assert!((ta - tb).norm() < 1e-11, "with payload: {ta} vs {tb}");
}
