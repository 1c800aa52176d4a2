//! [`arm_controller::service::setup`]: what the controller process takes from its scenario
//! file (through `arm_runtime::ScenarioFile`) and its command line.

use arm_controller::service::{setup, ServiceArgs};
use arm_interfaces::ControlLaw;
use std::path::PathBuf;

/// Writes `text` as `<name>.toml` in a fresh folder of its own (removed with the returned
/// guard) and returns the path.
fn scenario(name: &str, text: &str) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::Builder::new()
        .prefix("arm-controller-setup-")
        .tempdir()
        .unwrap();
    let path = dir.path().join(format!("{name}.toml"));
    std::fs::write(&path, text).unwrap();
    (dir, path)
}

#[test]
fn without_a_scenario_the_command_line_robot_and_the_defaults_apply() {
    let args = ServiceArgs {
        robot: "planar2".into(),
        ..ServiceArgs::default()
    };
    let sut = setup(&args).unwrap();
    assert_eq!((sut.robot.name.as_str(), sut.rate_hz), ("planar2", 1000.0));
    assert_eq!(
        ServiceArgs::default().robot,
        arm_runtime::scenario_file::DEFAULT_ROBOT
    );
}

#[test]
fn the_scenarios_robot_rate_and_table_win_and_overrides_apply_last() {
    let (_dir, path) = scenario(
        "keys",
        "robot = \"arm3\"\nrate_hz = 500\n[controller]\nlaw = \"pd\"\nstale_after_ms = 50.0\n",
    );
    let args = ServiceArgs {
        scenario: Some(path),
        robot: "planar2".into(),
        law: Some(ControlLaw::ComputedTorque),
        ..ServiceArgs::default()
    };
    let sut = setup(&args).unwrap();
    assert_eq!((sut.robot.name.as_str(), sut.rate_hz), ("arm3", 500.0));
    assert_eq!(sut.config.law, ControlLaw::ComputedTorque);
    assert_eq!(sut.config.stale_after_ms, 50.0);
}

#[test]
fn a_bad_controller_key_is_refused_naming_the_file_and_the_table() {
    let (_dir, path) = scenario("badkey", "[controller]\nlamda = 1.0\n");
    let args = ServiceArgs {
        scenario: Some(path.clone()),
        ..ServiceArgs::default()
    };
    let msg = setup(&args).unwrap_err().to_string();
    assert!(
        msg.contains(&path.display().to_string())
            && msg.contains("[controller]")
            && msg.contains("lamda"),
        "{msg}"
    );
}
