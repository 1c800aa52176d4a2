//! Bad task files are refused before anything is planned, each with a message that names the
//! node (1-based, as the `[[node]]` tables are counted), the joint and the value.

use arm_planner::{Task, TaskLoadError};
use std::path::Path;

const J2: &str = "joints = [0, 90, -90, 0, 0, 0]\njoints_unit = \"deg\"\n";

fn load(text: &str) -> TaskLoadError {
    Task::from_toml(text, "bad.toml", Path::new(".")).expect_err("the task must be refused")
}

/// A two-node paper6 task with `extra` appended to the second node.
fn with_second_node(extra: &str) -> String {
    format!("robot = \"paper6\"\n[[node]]\n{J2}[[node]]\n{extra}")
}

fn assert_mentions(err: &TaskLoadError, parts: &[&str]) {
    let msg = err.to_string();
    for p in parts {
        assert!(msg.contains(p), "message {msg:?} should mention {p:?}");
    }
    assert!(
        msg.starts_with("bad.toml"),
        "message {msg:?} should name the file"
    );
}

#[test]
fn unknown_top_level_key_is_refused_by_name() {
    let e = load(&format!(
        "robot = \"paper6\"\nspeed = 2\n[[node]]\n{J2}[[node]]\n{J2}"
    ));
    assert!(matches!(e, TaskLoadError::Syntax { .. }));
    assert_mentions(&e, &["speed"]);
}

#[test]
fn unknown_node_key_is_refused_by_name() {
    let e = load(&with_second_node(
        "joint = [0, 0, 0, 0, 0, 0]\njoints_unit = \"deg\"\n",
    ));
    assert_mentions(&e, &["unknown field", "joint"]);
}

#[test]
fn unknown_robot_is_refused() {
    let e = load(&format!(
        "robot = \"puma999\"\n[[node]]\n{J2}[[node]]\n{J2}"
    ));
    assert!(matches!(e, TaskLoadError::Robot { .. }));
    assert_mentions(&e, &["puma999"]);
}

#[test]
fn empty_and_single_node_tasks_are_refused() {
    let e = load("robot = \"paper6\"\n");
    assert!(
        matches!(&e, TaskLoadError::TooFewNodes { origin, count: 0 } if origin == "bad.toml"),
        "{e:?}"
    );
    let e = load(&format!("robot = \"paper6\"\n[[node]]\n{J2}"));
    assert_mentions(&e, &["1 node", "at least 2"]);
}

#[test]
fn wrong_joint_count_names_node_and_counts() {
    let e = load(&with_second_node(
        "joints = [0, 90, -90, 0, 0]\njoints_unit = \"deg\"\n",
    ));
    assert_mentions(&e, &["node 2", "5 joint values", "'paper6' has 6"]);
}

#[test]
fn unknown_and_missing_units_are_refused() {
    let e = load(&with_second_node(
        "joints = [0, 90, -90, 0, 0, 0]\njoints_unit = \"grad\"\n",
    ));
    assert_mentions(&e, &["node 2", "joints_unit", "'grad'", "'deg' or 'rad'"]);
    let e = load(&with_second_node("joints = [0, 90, -90, 0, 0, 0]\n"));
    assert_mentions(&e, &["node 2", "joints_unit is missing"]);
    let e = load(&with_second_node(
        "position = [5, 1, 3]\nposition_unit = \"cm\"\nrpy = [180, 0, 0]\nrpy_unit = \"deg\"\n",
    ));
    assert_mentions(&e, &["node 2", "position_unit", "'cm'", "'mm' or 'm'"]);
}

#[test]
fn nan_and_infinite_values_name_node_joint_and_value() {
    let e = load(&with_second_node(
        "joints = [0, 90, nan, 0, 0, 0]\njoints_unit = \"deg\"\n",
    ));
    assert_mentions(&e, &["node 2", "joints[3]", "NaN"]);
    let e = load(&with_second_node(
        "joints = [0, 90, -90, 0, 0, inf]\njoints_unit = \"deg\"\n",
    ));
    assert_mentions(&e, &["node 2", "joints[6]", "inf"]);
}

#[test]
fn node_outside_joint_limits_names_joint_value_and_limits() {
    // paper6 joint 5 is limited to ±100°.
    let e = load(&with_second_node(
        "joints = [0, 90, -90, 0, 120, 0]\njoints_unit = \"deg\"\n",
    ));
    assert!(matches!(
        e,
        TaskLoadError::OutsideJointLimits {
            node: 2,
            joint: 5,
            ..
        }
    ));
    assert_mentions(
        &e,
        &["node 2", "joint 5", "120.0000°", "-100.0000°", "100.0000°"],
    );
}

#[test]
fn zero_negative_and_misplaced_durations_are_refused() {
    let e = load(&with_second_node(&format!("{J2}duration_s = 0.0\n")));
    assert_mentions(&e, &["node 2", "duration_s = 0", "> 0"]);
    let e = load(&with_second_node(&format!("{J2}duration_s = -1.5\n")));
    assert_mentions(&e, &["node 2", "duration_s = -1.5"]);
    let e = load(&format!(
        "robot = \"paper6\"\nsegment_duration_s = -1\n[[node]]\n{J2}[[node]]\n{J2}"
    ));
    assert_mentions(&e, &["segment_duration_s = -1"]);
    let e = load(&format!(
        "robot = \"paper6\"\n[[node]]\n{J2}duration_s = 1.0\n[[node]]\n{J2}"
    ));
    assert_mentions(&e, &["node 1", "no segment arrives at the first node"]);
}

#[test]
fn more_segments_than_the_trajectory_holds_are_refused() {
    let mut text = String::from("robot = \"paper6\"\n");
    for _ in 0..=arm_planner::MAX_SEGMENTS + 1 {
        text.push_str(&format!("[[node]]\n{J2}"));
    }
    let e = load(&text);
    assert!(matches!(
        e,
        TaskLoadError::TooManySegments {
            segments: 65,
            max: 64,
            ..
        }
    ));
    assert_mentions(&e, &["65 segments", "capacity of 64"]);
}

#[test]
fn unreachable_cartesian_node_names_node_and_position() {
    let e = load(&with_second_node(
        "position = [2000, 0, 500]\nposition_unit = \"mm\"\nrpy = [180, 0, 0]\nrpy_unit = \"deg\"\n",
    ));
    assert!(matches!(e, TaskLoadError::Unreachable { node: 2, .. }));
    assert_mentions(&e, &["node 2", "(2.0000, 0.0000, 0.5000) m", "unreachable"]);
}

#[test]
fn ambiguous_or_incomplete_nodes_are_refused() {
    let e = load(&with_second_node(&format!(
        "{J2}position = [0.5, 0, 0.5]\nposition_unit = \"m\"\n"
    )));
    assert_mentions(&e, &["node 2", "both 'joints' and 'position'"]);
    let e = load(&with_second_node("label = \"nothing\"\n"));
    assert_mentions(&e, &["node 2", "neither"]);
    let e = load(&with_second_node(
        "position = [0.5, 0, 0.3]\nposition_unit = \"m\"\n",
    ));
    assert_mentions(&e, &["node 2", "needs an orientation"]);
    let e = load(&with_second_node(
        "position = [0.5, 0, 0.3]\nposition_unit = \"m\"\nrpy = [0, 0, 0]\nrpy_unit = \"deg\"\nquaternion = [1, 0, 0, 0]\n",
    ));
    assert_mentions(&e, &["node 2", "both 'rpy' and 'quaternion'"]);
}

#[test]
fn quaternion_of_wrong_norm_is_refused_with_its_norm() {
    let e = load(&with_second_node(
        "position = [500, 0, 300]\nposition_unit = \"mm\"\nquaternion = [0, 2, 0, 0]\n",
    ));
    assert_mentions(&e, &["node 2", "norm 2"]);
}

#[test]
fn limit_scales_outside_zero_one_are_refused() {
    let e = load(&format!(
        "robot = \"paper6\"\nvelocity_scale = 1.5\n[[node]]\n{J2}[[node]]\n{J2}"
    ));
    assert_mentions(&e, &["velocity_scale = 1.5", "(0, 1]"]);
    let e = load(&format!(
        "robot = \"paper6\"\nacceleration_scale = 0\n[[node]]\n{J2}[[node]]\n{J2}"
    ));
    assert_mentions(&e, &["acceleration_scale = 0"]);
}

#[test]
fn malformed_toml_and_unknown_interior_rule_are_refused_with_the_line() {
    let e = load("robot = \"paper6\"\n[[node]\n");
    assert_mentions(&e, &["line 2"]);
    let e = load(&format!(
        "robot = \"paper6\"\ninterior = \"spline\"\n[[node]]\n{J2}[[node]]\n{J2}"
    ));
    assert_mentions(&e, &["spline", "minimum-jerk"]);
}

#[test]
fn missing_task_file_is_refused_with_its_path() {
    let e = Task::load(Path::new("/nonexistent/task.toml")).expect_err("no such file");
    assert_eq!(e.kind, arm_model::FileKind::Task);
    assert!(matches!(e.cause, arm_model::FileLoadCause::Io(_)), "{e:?}");
    assert!(
        e.to_string()
            .starts_with("cannot read task file '/nonexistent/task.toml'"),
        "{e}"
    );
}

#[test]
fn shipped_bad_files_are_all_refused() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/bad");
    let mut count = 0;
    for entry in std::fs::read_dir(dir).expect("tests/bad exists") {
        let path = entry.expect("readable").path();
        if path.extension().is_some_and(|e| e == "toml") {
            let text = std::fs::read_to_string(&path).expect("readable");
            let expect = text
                .lines()
                .next()
                .and_then(|l| l.strip_prefix("# expect: "))
                .unwrap_or_else(|| panic!("{} lacks a '# expect: ' first line", path.display()))
                .to_string();
            let e = Task::load(&path).expect_err("a bad file is refused");
            assert!(
                e.to_string().contains(&expect),
                "{}: {e} should contain {expect:?}",
                path.display()
            );
            count += 1;
        }
    }
    assert!(count >= 3, "only {count} bad files found");
}

/// A task file's `tip = "LINK"` names the end of a URDF robot's chain (as `--tip` does); a
/// link that is not in the URDF is refused by name.
#[test]
fn a_task_names_the_tip_of_a_urdf_robot_and_an_unknown_tip_is_refused() {
    let urdf = concat!(env!("CARGO_MANIFEST_DIR"), "/../../model/robots/ur5.urdf");
    let task = |tip: &str| {
        format!(
            "robot = {urdf:?}\ntip = {tip:?}\n[[node]]\n{J}[[node]]\n{J}",
            J = "joints = [0, 0, 0, 0, 0, 0]\njoints_unit = \"rad\"\n"
        )
    };
    // Ending at wrist_2_link leaves 5 joints, so the task's 6 values no longer fit.
    let short = Task::from_toml(&task("wrist_2_link"), "t.toml", Path::new("."));
    assert!(
        matches!(
            short,
            Err(TaskLoadError::JointCount {
                expected: 5,
                found: 6,
                ..
            })
        ),
        "{short:?}"
    );
    let full = Task::from_toml(&task("tool0"), "t.toml", Path::new(".")).unwrap();
    assert_eq!(full.robot.n(), 6);
    let e = Task::from_toml(&task("no_such_link"), "bad.toml", Path::new("."))
        .expect_err("an unknown tip");
    assert_mentions(&e, &["no_such_link"]);
}
