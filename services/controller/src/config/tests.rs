//! Unit tests of [`super::ControllerConfig`]: defaults, validation naming the field, overrides.
#![allow(clippy::field_reassign_with_default)]

use super::*;

#[test]
fn an_empty_table_is_the_documented_default_and_valid() {
    let sut = ControllerConfig::from_toml_str("").unwrap();
    assert_eq!(sut, ControllerConfig::default());
    sut.validate().unwrap();
    assert_eq!(sut.law, ControlLaw::Rbf);
}

#[test]
fn unknown_keys_are_refused_with_their_name() {
    let err = ControllerConfig::from_toml_str("lamda = 3.0").unwrap_err();
    assert!(err.to_string().contains("lamda"), "{err}");
    let err = ControllerConfig::from_toml_str("[rbf]\nsigmaa = 3.0").unwrap_err();
    assert!(err.to_string().contains("sigmaa"), "{err}");
}

#[test]
fn negative_gain_zero_width_and_nan_are_refused_naming_the_field() {
    let mut sut = ControllerConfig::default();
    sut.lambda = JointGains::PerJoint(vec![40.0, -1.0]);
    assert!(sut
        .validate()
        .unwrap_err()
        .to_string()
        .contains("controller.lambda = -1"));
    let mut sut = ControllerConfig::default();
    sut.rbf.sigma = 0.0;
    assert!(sut
        .validate()
        .unwrap_err()
        .to_string()
        .contains("rbf.sigma = 0"));
    let mut sut = ControllerConfig::default();
    sut.omega_v = f64::NAN;
    assert!(sut
        .validate()
        .unwrap_err()
        .to_string()
        .contains("omega_v = NaN"));
    let mut sut = ControllerConfig::default();
    sut.robust.phi = -0.1;
    assert!(sut
        .validate()
        .unwrap_err()
        .to_string()
        .contains("robust.phi"));
}

#[test]
fn unknown_law_names_are_refused() {
    let err = ControllerConfig::from_toml_str("law = \"pi\"").unwrap_err();
    assert!(err.to_string().contains("pi"), "{err}");
}

#[test]
fn set_overrides_nested_keys_and_refuses_unknown_ones() {
    let mut sut = ControllerConfig::default();
    sut.set("robust.phi", "0.2").unwrap();
    sut.set("law", "pd-gravity").unwrap();
    sut.set("lambda", "[30, 20]").unwrap();
    sut.set("rbf.gamma", "10").unwrap();
    assert_eq!(sut.robust.phi, 0.2);
    assert_eq!(sut.law, ControlLaw::PdGravity);
    assert_eq!(sut.lambda.get(5), 20.0);
    assert_eq!(sut.rbf.gamma, 10.0);
    let err = sut.set("rbf.nope", "1").unwrap_err();
    assert!(err.to_string().contains("nope"), "{err}");
    let err = sut.set("law", "fast").unwrap_err();
    assert!(err.to_string().contains("law=fast"), "{err}");
}

#[test]
fn actuator_pid_and_delay_keys_parse_override_and_validate() {
    let mut sut = ControllerConfig::from_toml_str(
        "law = \"pid\"\nactuator = { slew_nm_per_cycle = [5.0, 4.0], resolution_nm = 0.01, \
         delay_cycles = 1 }\n[pid]\nki_factor = 0.5\n",
    )
    .unwrap();
    sut.validate().unwrap();
    assert_eq!(sut.law, ControlLaw::Pid);
    assert_eq!(sut.actuator.n_joints, 2);
    assert_eq!(sut.actuator.slew_nm_per_cycle[1], 4.0);
    assert_eq!(
        sut.delay_cycles.cycles(&sut.actuator),
        1,
        "taken from the actuator"
    );
    sut.set("delay_cycles", "3").unwrap();
    assert_eq!(sut.delay_cycles, DelaySetting::Cycles(3));
    sut.set("delay_cycles", "actuator").unwrap();
    assert_eq!(sut.delay_cycles.cycles(&sut.actuator), 1);
    sut.set("actuator.torque_limit_nm", "[100, 50]").unwrap();
    assert_eq!(sut.actuator.torque_limit_nm[1], 50.0);
    sut.set("pid.ki_factor", "2").unwrap();
    assert_eq!(sut.pid.ki_factor, 2.0);
    let mut bad = ControllerConfig::default();
    bad.actuator.resolution_nm[0] = -1.0;
    let err = bad.validate().unwrap_err().to_string();
    assert!(err.contains("actuator.resolution_nm[0]"), "{err}");
    let mut bad = ControllerConfig::default();
    bad.delay_cycles = DelaySetting::Cycles(40);
    assert!(bad
        .validate()
        .unwrap_err()
        .to_string()
        .contains("delay_cycles"));
}

#[test]
fn the_readme_example_of_the_actuator_keys_parses_and_validates() {
    let readme = include_str!("../../README.md");
    let start = readme.find("```toml\n").expect("a toml block") + 8;
    let end = start + readme[start..].find("```").expect("closed");
    let mut file: toml::Table = toml::from_str(&readme[start..end]).unwrap();
    let sut: ControllerConfig = file.remove("controller").unwrap().try_into().unwrap();
    sut.validate().unwrap();
    assert_eq!(sut.actuator.n_joints, 6);
    assert_eq!(sut.actuator.resolution_nm[3], 0.011);
    assert_eq!(sut.delay_cycles.cycles(&sut.actuator), 1);
}
