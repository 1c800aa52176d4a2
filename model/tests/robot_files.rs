//! Robot files: the shipped examples load, and each kind of mistake is refused with a message
//! that names the joint (1-based) and the field and quotes the value.

use arm_model::{dynamics, JointVector, Robot, RobotLoadError, Vec3};

/// A valid two-joint robot; `{J2}` is replaced by the body of the second joint.
const TEMPLATE: &str = r#"
name = "test2"
convention = "standard"

[[joint]]
name = "base"
a = 0.3
alpha_deg = 0
d = 0.1
q_min_deg = -90
q_max_deg = 90
qd_max_rad_s = 2
qdd_max_rad_s2 = 10
tau_max = 40
mass = 2.0
com = [-0.15, 0, 0]
inertia = { xx = 0.001, yy = 0.015, zz = 0.015 }

[[joint]]
{J2}
"#;

const GOOD_J2: &str = r#"name = "tip"
a = 0.2
alpha_deg = 0
d = 0
q_min_deg = -120
q_max_deg = 120
qd_max_deg_s = 180
qdd_max_rad_s2 = 10
tau_max = 20
mass = 1.5
com = [-0.1, 0, 0]
inertia = { xx = 0.001, yy = 0.005, zz = 0.005 }
viscous = 0.1"#;

fn with_j2(j2: &str) -> String {
    TEMPLATE.replace("{J2}", j2)
}

fn load_j2(j2: &str) -> Result<Robot, RobotLoadError> {
    Robot::from_toml_str(&with_j2(j2), "test.toml")
}

fn replace_line(key: &str, line: &str) -> String {
    GOOD_J2
        .lines()
        .map(|l| {
            if l.starts_with(&format!("{key} =")) {
                line.to_string()
            } else {
                l.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n")
}

fn expect_invalid(err: RobotLoadError, joint: usize, field: &str, quoted: &str) -> String {
    let msg = err.to_string();
    match &err {
        RobotLoadError::Invalid {
            joint: j, field: f, ..
        } => {
            assert_eq!((*j, f.as_str()), (joint, field), "{msg}");
        }
        other => panic!("expected Invalid, got {other:?}"),
    }
    assert!(msg.contains(&format!("joint {joint}")), "{msg}");
    assert!(
        msg.contains(quoted),
        "message '{msg}' does not quote '{quoted}'"
    );
    msg
}

#[test]
fn the_template_itself_is_valid() {
    let sut = load_j2(GOOD_J2).unwrap();
    assert_eq!(sut.n(), 2);
    assert_eq!(sut.joints[1].name, "tip");
    assert!((sut.joints[1].limits.qd_max - std::f64::consts::PI).abs() < 1e-15);
    assert_eq!(sut.joints[1].limits.q_max, 120f64.to_radians());
    assert_eq!(sut.gravity, Vec3::new(0.0, 0.0, -9.81));
}

#[test]
fn every_shipped_robot_file_loads_and_equals_its_builtin() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("robots");
    for name in Robot::BUILTINS {
        let path = dir.join(format!("{name}.toml"));
        let from_file = Robot::load(path.to_str().unwrap()).unwrap();
        assert_eq!(from_file, Robot::builtin(name).unwrap(), "{name}");
        assert_eq!(from_file.name, name);
    }
}

#[test]
fn unknown_robot_names_list_the_builtins() {
    let err = Robot::load("puma561").unwrap_err();
    assert!(matches!(
        err.invalid_as::<RobotLoadError>(),
        Some(RobotLoadError::Unknown(_))
    ));
    let msg = err.to_string();
    assert!(
        msg.contains("puma561") && msg.contains("puma560, paper6, ur5, planar2, arm3"),
        "{msg}"
    );
}

#[test]
fn a_missing_field_is_refused_naming_joint_and_field() {
    let j2: String = GOOD_J2
        .lines()
        .filter(|l| !l.starts_with("mass"))
        .collect::<Vec<_>>()
        .join("\n");
    let err = load_j2(&j2).unwrap_err();
    assert!(matches!(err, RobotLoadError::Syntax { .. }));
    assert_eq!(
        err.to_string(),
        "test.toml: joint 2 ('tip'): missing field 'mass'"
    );
}

#[test]
fn a_missing_angle_names_both_spellings() {
    let j2: String = GOOD_J2
        .lines()
        .filter(|l| !l.starts_with("alpha"))
        .collect::<Vec<_>>()
        .join("\n");
    let msg = load_j2(&j2).unwrap_err().to_string();
    assert!(
        msg.contains("joint 2 ('tip'): missing field 'alpha_deg' (or 'alpha_rad')"),
        "{msg}"
    );
}

#[test]
fn an_unknown_key_is_refused_naming_joint_and_key() {
    let err = load_j2(&replace_line("mass", "mas = 1.5")).unwrap_err();
    let msg = err.to_string();
    assert!(matches!(err, RobotLoadError::Syntax { .. }));
    assert!(msg.contains("joint 2 ('tip'): unknown key 'mas'"), "{msg}");
    let err = load_j2(&replace_line(
        "inertia",
        "inertia = { xx = 0.001, yy = 0.005, zz = 0.005, xw = 0 }",
    ))
    .unwrap_err();
    assert!(
        err.to_string()
            .contains("joint 2 ('tip'): unknown key 'inertia.xw'"),
        "{err}"
    );
    let top = with_j2(GOOD_J2).replace(
        "name = \"test2\"",
        "name = \"test2\"\ngravty = [0, 0, -9.81]",
    );
    let err = Robot::from_toml_str(&top, "test.toml").unwrap_err();
    assert!(
        err.to_string()
            .starts_with("test.toml: unknown key 'gravty'"),
        "{err}"
    );
}

#[test]
fn a_negative_mass_is_refused() {
    let err = load_j2(&replace_line("mass", "mass = -1.5")).unwrap_err();
    let msg = expect_invalid(err, 2, "mass", "mass = -1.5");
    assert_eq!(
        msg,
        "test.toml: joint 2 ('tip'), field 'mass': negative mass: mass = -1.5"
    );
}

#[test]
fn an_inertia_that_is_not_positive_definite_is_refused() {
    let err = load_j2(&replace_line(
        "inertia",
        "inertia = { xx = 0.001, yy = -0.005, zz = 0.005 }",
    ))
    .unwrap_err();
    let msg = expect_invalid(err, 2, "inertia", "yy = -0.005");
    assert!(msg.contains("not positive definite"), "{msg}");
    // positive diagonal but indefinite through a product of inertia
    let err = load_j2(&replace_line(
        "inertia",
        "inertia = { xx = 0.004, yy = 0.005, zz = 0.005, xy = 0.02 }",
    ))
    .unwrap_err();
    let msg = expect_invalid(err, 2, "inertia", "xy = 0.02");
    assert!(msg.contains("not positive definite"), "{msg}");
}

#[test]
fn an_inertia_violating_the_triangle_inequality_is_refused() {
    let err = load_j2(&replace_line(
        "inertia",
        "inertia = { xx = 0.001, yy = 0.001, zz = 0.005 }",
    ))
    .unwrap_err();
    let msg = expect_invalid(err, 2, "inertia", "zz = 0.005");
    assert!(msg.contains("triangle inequality"), "{msg}");
    // the exemption (for published data sets) accepts it
    let j2 = format!(
        "{}\ninertia_exemption = \"published that way\"",
        replace_line(
            "inertia",
            "inertia = { xx = 0.001, yy = 0.001, zz = 0.005 }"
        )
    );
    assert!(load_j2(&j2).is_ok());
}

#[test]
fn inverted_limits_are_refused() {
    let j2 =
        replace_line("q_min_deg", "q_min_deg = 100").replace("q_max_deg = 120", "q_max_deg = -100");
    let err = load_j2(&j2).unwrap_err();
    let msg = expect_invalid(err, 2, "q_min_deg", "q_min_deg = 100");
    assert!(
        msg.contains("inverted limits") && msg.contains("q_max_deg = -100"),
        "{msg}"
    );
}

#[test]
fn non_positive_rate_and_torque_limits_are_refused() {
    let err = load_j2(&replace_line("qd_max_deg_s", "qd_max_deg_s = 0")).unwrap_err();
    expect_invalid(err, 2, "qd_max_deg_s", "qd_max_deg_s = 0");
    let err = load_j2(&replace_line("tau_max", "tau_max = -3")).unwrap_err();
    expect_invalid(err, 2, "tau_max", "tau_max = -3");
    let err = load_j2(&replace_line("viscous", "viscous = -0.1")).unwrap_err();
    expect_invalid(err, 2, "viscous", "viscous = -0.1");
}

#[test]
fn more_than_seven_joints_are_refused() {
    let mut text = with_j2(GOOD_J2);
    for _ in 0..6 {
        text.push_str("\n[[joint]]\n");
        text.push_str(GOOD_J2);
        text.push('\n');
    }
    let err = Robot::from_toml_str(&text, "test.toml").unwrap_err();
    let msg = expect_invalid(err, 8, "joint", "8 joints");
    assert!(msg.contains("at most 7"), "{msg}");
}

#[test]
fn both_unit_spellings_of_one_quantity_are_refused() {
    let j2 = format!("{GOOD_J2}\nqd_max_rad_s = 3");
    let msg = load_j2(&j2).unwrap_err().to_string();
    assert!(
        msg.contains("joint 2 ('tip'): both 'qd_max_deg_s' and 'qd_max_rad_s' given"),
        "{msg}"
    );
}

#[test]
fn malformed_toml_is_refused_with_the_parsers_line() {
    let err = Robot::from_toml_str("name = \"x\"\nconvention = ", "bad.toml").unwrap_err();
    assert!(matches!(err, RobotLoadError::Syntax { .. }));
    assert!(err.to_string().starts_with("bad.toml: "), "{err}");
    assert!(err.to_string().contains("line 2"), "{err}");
}

#[test]
fn a_wrong_type_is_refused_quoting_it() {
    let err = load_j2(&replace_line("mass", "mass = \"heavy\"")).unwrap_err();
    assert!(
        err.to_string()
            .contains("joint 2 ('tip'): field 'mass' must be a number, got \"heavy\""),
        "{err}"
    );
}

#[test]
fn a_payload_adds_its_mass_and_gravity_load_at_the_flange() {
    let puma = Robot::builtin("puma560").unwrap();
    let sut = puma.with_payload(1.0, Vec3::new(0.0, 0.0, 0.1));
    assert!((sut.joints[5].inertial.mass - 1.09).abs() < 1e-12);
    // at q = 0 the flange sits 0.4521 m out along x from joint 2's axis: 1 kg adds ≈ 9.81·0.4521
    let q = JointVector::zeros();
    let extra = dynamics::gravity(&sut, &q) - dynamics::gravity(&puma, &q);
    assert!((extra[1] - 9.81 * 0.4521).abs() < 0.05, "{extra}");
    // the composite inertia stays positive definite
    let eig = nalgebra::SymmetricEigen::new(sut.joints[5].inertial.inertia).eigenvalues;
    assert!(eig.min() > 0.0);
    assert_eq!(puma.with_payload(0.0, Vec3::zeros()), puma);
}

#[test]
fn scaling_changes_only_masses_and_inertias() {
    let puma = Robot::builtin("puma560").unwrap();
    let sut = puma.scaled(0.8, 0.8);
    for (a, b) in puma.joints.iter().zip(&sut.joints) {
        assert!((b.inertial.mass - 0.8 * a.inertial.mass).abs() < 1e-15);
        assert!((b.inertial.inertia - a.inertial.inertia * 0.8).norm() < 1e-15);
        assert_eq!(
            (a.dh, a.armature, a.viscous, a.inertial.com),
            (b.dh, b.armature, b.viscous, b.inertial.com)
        );
    }
    let g = dynamics::gravity(&sut, &JointVector::zeros());
    assert!((g[1] - 0.8 * 37.48367).abs() < 1e-4);
}
