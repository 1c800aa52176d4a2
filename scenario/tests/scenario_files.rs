//! Scenario files: loading, resolving and determinism of the in-process run.

use arm_scenario::{run_in_process, Scenario, ScenarioValidateError};
use std::path::PathBuf;

fn scenario_path(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../launch/scenarios")
        .join(name)
}

#[test]
fn every_shipped_scenario_validates() {
    for name in ["paper.toml", "planar2.toml", "arm3.toml"] {
        let s = Scenario::load(&scenario_path(name)).unwrap();
        s.validate().unwrap_or_else(|e| panic!("{name}: {e}"));
    }
}

#[test]
fn resolve_writes_absolute_paths_and_the_initial_state_from_the_first_node() {
    let s = Scenario::load(&scenario_path("paper.toml")).unwrap();
    let v = s.validate().unwrap();
    let text = s.resolve().unwrap();
    let doc: toml::Table = toml::from_str(&text).unwrap();
    let task = doc["task"].as_str().unwrap();
    assert!(
        PathBuf::from(task).is_absolute() && PathBuf::from(task).exists(),
        "{task}"
    );
    let q0: Vec<f64> = doc["plant"]["initial"]["q_rad"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_float().unwrap())
        .collect();
    let first = v.task.nodes[0].q;
    for (i, q) in q0.iter().enumerate() {
        assert!((q - (first[i] + 0.1)).abs() < 1e-12, "joint {i}: {q}");
    }
    assert!(doc["plant"]["initial"].get("offset_rad").is_none());
    // The resolved file loads again, from anywhere, to the same run.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("resolved.toml");
    std::fs::write(&path, &text).unwrap();
    let again = Scenario::load(&path).unwrap();
    let v2 = again.validate().unwrap();
    assert_eq!(v2.q0, v.q0);
    assert_eq!(again.controller, s.controller);
}

#[test]
fn a_bad_value_is_refused_naming_the_field() {
    let mut s = Scenario::load(&scenario_path("planar2.toml")).unwrap();
    s.set("controller.rbf.sigma", "0").unwrap();
    let err = s.validate().unwrap_err();
    assert!(
        matches!(err, ScenarioValidateError::Controller { .. }),
        "{err}"
    );
    assert!(err.to_string().contains("rbf.sigma = 0"), "{err}");
    let mut s = Scenario::load(&scenario_path("planar2.toml")).unwrap();
    s.set("rate_hz", "-5").unwrap();
    assert!(s
        .validate()
        .unwrap_err()
        .to_string()
        .contains("rate_hz = -5"));
    let mut s = Scenario::load(&scenario_path("planar2.toml")).unwrap();
    s.set("robot", "paper6").unwrap();
    assert!(matches!(
        s.validate().unwrap_err(),
        ScenarioValidateError::JointMismatch { .. }
    ));
}

#[test]
fn the_in_process_run_is_deterministic() {
    let mut s = Scenario::load(&scenario_path("planar2.toml")).unwrap();
    s.set("settle_s", "0").unwrap();
    let a = run_in_process(&s).unwrap();
    let b = run_in_process(&s).unwrap();
    assert_eq!(a.log.q, b.log.q);
    assert_eq!(a.log.tau, b.log.tau);
    assert_eq!(a.log.t.first(), Some(&0.0));
}
