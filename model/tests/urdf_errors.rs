//! Bad URDFs are refused with an error that names the link or joint at fault.

use arm_model::urdf::UrdfOptions;
use arm_model::{Robot, RobotLoadError};

const INERTIAL: &str = r#"<inertial><origin xyz="0 0 0.1"/><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>"#;

fn link(name: &str) -> String {
    format!("<link name=\"{name}\">{INERTIAL}</link>\n")
}

fn joint(name: &str, kind: &str, parent: &str, child: &str) -> String {
    format!(
        "<joint name=\"{name}\" type=\"{kind}\"><origin xyz=\"0 0 0.2\"/><parent link=\"{parent}\"/><child link=\"{child}\"/><axis xyz=\"0 1 0\"/><limit lower=\"-2\" upper=\"2\" effort=\"10\" velocity=\"1\"/></joint>\n"
    )
}

/// `base` and links l1..l(kinds.len()), joint ji of kind kinds[i−1] from l(i−1) to li.
fn chain(kinds: &[&str]) -> String {
    let mut s = String::from("<robot name=\"test\">\n<link name=\"base\"/>\n");
    for (i, kind) in kinds.iter().enumerate() {
        let parent = if i == 0 {
            "base".to_string()
        } else {
            format!("l{i}")
        };
        s += &link(&format!("l{}", i + 1));
        s += &joint(
            &format!("j{}", i + 1),
            kind,
            &parent,
            &format!("l{}", i + 1),
        );
    }
    s
}

fn finish(body: String) -> String {
    body + "</robot>\n"
}

fn import(text: &str, tip: Option<&str>) -> Result<Robot, RobotLoadError> {
    let options = UrdfOptions {
        tip: tip.map(str::to_string),
        ..UrdfOptions::default()
    };
    Robot::from_urdf_str(text, "test.urdf", &options)
}

/// The error is [`RobotLoadError::Urdf`] about `element`, its reason containing `words`.
fn refused(text: &str, tip: Option<&str>, element: &str, words: &str) {
    match import(text, tip) {
        Err(RobotLoadError::Urdf {
            element: e, reason, ..
        }) => {
            assert_eq!(e, element, "reason: {reason}");
            assert!(reason.contains(words), "'{reason}' lacks '{words}'");
        }
        other => panic!("expected an error about {element}, got {other:?}"),
    }
}

#[test]
fn a_good_chain_imports() {
    let sut = import(&finish(chain(&["revolute", "continuous", "fixed"])), None).unwrap();
    assert_eq!(sut.n(), 2);
    assert_eq!(sut.joints[1].limits.q_max, std::f64::consts::TAU);
    // l3 (fixed) is folded into l2: both masses on joint 2
    assert_eq!(sut.joints[1].inertial.mass, 2.0);
}

#[test]
fn an_unknown_tip_is_named() {
    refused(
        &finish(chain(&["revolute"])),
        Some("gripper"),
        "link 'gripper'",
        "no such tip",
    );
}

#[test]
fn a_prismatic_or_planar_joint_on_the_chain_is_named() {
    let text = finish(chain(&["revolute", "prismatic", "revolute"]));
    refused(
        &text,
        Some("l3"),
        "joint 'j2'",
        "prismatic joint on the chain",
    );
    let text = finish(chain(&["revolute", "planar"]));
    refused(&text, Some("l2"), "joint 'j2'", "planar joint on the chain");
}

#[test]
fn the_default_tip_avoids_a_prismatic_branch() {
    let text = finish(chain(&["revolute", "revolute", "prismatic", "revolute"]));
    let sut = import(&text, None).unwrap();
    assert_eq!(
        sut.n(),
        2,
        "the chain ends at l2, before the prismatic joint"
    );
}

#[test]
fn more_than_seven_joints_name_the_eighth() {
    refused(
        &finish(chain(&["revolute"; 8])),
        None,
        "joint 'j8'",
        "more than 7",
    );
}

#[test]
fn a_moving_link_without_inertial_is_named() {
    let text = finish(chain(&["revolute", "revolute"])).replacen(
        &format!("<link name=\"l2\">{INERTIAL}</link>"),
        "<link name=\"l2\"/>",
        1,
    );
    refused(&text, None, "link 'l2'", "no <inertial>");
}

#[test]
fn a_non_physical_inertial_is_named() {
    let bad = r#"<inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.05"/></inertial>"#;
    let text = finish(chain(&["revolute", "revolute"])).replacen(INERTIAL, bad, 2);
    refused(&text, None, "link 'l1'", "triangle inequality");
    let negative = INERTIAL.replace("value=\"1\"", "value=\"-2\"");
    let text = finish(chain(&["revolute", "revolute"])).replacen(INERTIAL, &negative, 1);
    refused(&text, None, "link 'l1'", "≥ 0");
}

#[test]
fn a_cycle_is_named() {
    let mut s = chain(&["revolute", "revolute", "revolute"]);
    s += &link("a");
    s += &link("b");
    s += &joint("loop_ab", "revolute", "a", "b");
    s += &joint("loop_ba", "revolute", "b", "a");
    match import(&finish(s), None) {
        Err(RobotLoadError::Urdf {
            element, reason, ..
        }) => {
            assert!(element.starts_with("joint 'loop_"), "{element}");
            assert!(reason.contains("cycle"), "{reason}");
        }
        other => panic!("expected a cycle error, got {other:?}"),
    }
}

#[test]
fn two_roots_are_named() {
    let mut s = chain(&["revolute"]);
    s += "<link name=\"stray\"/>\n";
    refused(&finish(s), None, "link 'stray'", "two roots");
}

#[test]
fn a_joint_to_a_missing_link_is_named() {
    let mut s = chain(&["revolute"]);
    s += &joint("dangling", "fixed", "l1", "nowhere");
    refused(
        &finish(s),
        None,
        "joint 'dangling'",
        "'nowhere' does not exist",
    );
}

#[test]
fn inverted_limits_are_named() {
    let text = finish(chain(&["revolute"]))
        .replace("lower=\"-2\" upper=\"2\"", "lower=\"2\" upper=\"-2\"");
    refused(&text, None, "joint 'j1'", "lower < upper");
}

#[test]
fn a_file_that_is_not_urdf_is_a_syntax_error() {
    for text in [
        "name = \"arm\"\nconvention = \"standard\"\n",
        "<sdf version=\"1.6\"><model name=\"x\"/></sdf>",
        "<robot name=\"x\"><link name=\"a\"></robot>",
    ] {
        match import(text, None) {
            Err(RobotLoadError::Syntax { reason, .. }) => {
                assert!(reason.contains("not a URDF"), "{reason}")
            }
            other => panic!("{text}: expected a syntax error, got {other:?}"),
        }
    }
}

#[test]
fn a_urdf_file_loads_through_robot_load_with_options() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("arm.urdf");
    std::fs::write(&path, finish(chain(&["revolute", "revolute", "revolute"]))).unwrap();
    let p = path.to_str().unwrap();
    assert_eq!(Robot::load(p).unwrap().n(), 3);
    assert_eq!(Robot::load(&format!("{p}#tip=l2")).unwrap().n(), 2);
    let err = Robot::load(&format!("{p}#tip=l9")).unwrap_err().to_string();
    assert!(err.contains("link 'l9'"), "{err}");
    let err = Robot::load(&format!("{p}#colour=red"))
        .unwrap_err()
        .to_string();
    assert!(err.contains("unknown robot option"), "{err}");
    let rel = Robot::load_relative("arm.urdf#tip=l1", Some(dir.path())).unwrap();
    assert_eq!(rel.n(), 1);
}

#[test]
fn mesh_paths_are_kept_for_the_viewer() {
    let visual = r#"<visual><origin xyz="0.1 0 0"/><geometry><mesh filename="package://arm/meshes/l1.dae" scale="0.001 0.001 0.001"/></geometry></visual>"#;
    let text = finish(chain(&["revolute", "revolute"])).replacen(
        &format!("<link name=\"l1\">{INERTIAL}"),
        &format!("<link name=\"l1\">{INERTIAL}{visual}"),
        1,
    );
    let sut = import(&text, None).unwrap();
    assert_eq!(sut.meshes.len(), 1);
    let mesh = &sut.meshes[0];
    assert_eq!(
        (mesh.link, mesh.filename.as_str()),
        (1, "package://arm/meshes/l1.dae")
    );
    assert!((mesh.scale.x - 0.001).abs() < 1e-15);
    // joint 1 turns about y: the link frame is turned onto z, the mesh offset with it
    let p = mesh.link_from_mesh.translation.vector;
    assert!((p.norm() - 0.1).abs() < 1e-12, "{p}");
}
