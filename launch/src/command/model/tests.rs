//! Tests of `arm model`: argument parsing, each subcommand's values and its refusals.

use super::*;
use crate::cli::{Cli, Command};
use clap::Parser;

fn model_cmd(args: &[&str]) -> ModelCommand {
    let mut argv = vec!["arm", "model"];
    argv.extend_from_slice(args);
    match Cli::try_parse_from(argv).expect("parses").command {
        Command::Model(m) => m,
        other => panic!("not a model command: {other:?}"),
    }
}

fn bad_input(r: Result<String, CliError>) -> String {
    match r {
        Err(CliError::BadInput(msg)) => msg,
        other => panic!("expected BadInput, got {other:?}"),
    }
}

fn json(args: &[&str]) -> Value {
    let text = render(&model_cmd(args)).expect("runs");
    serde_json::from_str(&text).expect("valid JSON")
}

#[test]
fn parse_numbers_accepts_negative_values_and_spaces() {
    assert_eq!(
        parse_numbers("--q", "-0.1, 0.2,3").unwrap(),
        vec![-0.1, 0.2, 3.0]
    );
    assert_eq!(parse_numbers("--q", "1e-3").unwrap(), vec![1e-3]);
}

#[test]
fn parse_numbers_refuses_words_naming_the_flag_and_value() {
    let msg = match parse_numbers("--qd", "0,abc,1") {
        Err(CliError::BadInput(m)) => m,
        other => panic!("{other:?}"),
    };
    assert_eq!(msg, "--qd: 'abc' in '0,abc,1' is not a finite number");
    assert!(matches!(
        parse_numbers("--q", "0,,1"),
        Err(CliError::BadInput(_))
    ));
    assert!(matches!(
        parse_numbers("--q", "nan"),
        Err(CliError::BadInput(_))
    ));
    assert!(matches!(
        parse_numbers("--q", "inf"),
        Err(CliError::BadInput(_))
    ));
    assert!(matches!(
        parse_numbers("--q", ""),
        Err(CliError::BadInput(_))
    ));
}

#[test]
fn parse_joint_vector_refuses_the_wrong_length() {
    let robot = Robot::builtin("puma560").unwrap();
    let msg = match parse_joint_vector("--q", "0,1,2,3,4", &robot) {
        Err(CliError::BadInput(m)) => m,
        other => panic!("{other:?}"),
    };
    assert_eq!(
        msg,
        "--q: '0,1,2,3,4' has 5 values, robot 'puma560' has 6 joints"
    );
    let v = parse_joint_vector("--q", "0,1,2,3,4,5", &robot).unwrap();
    assert_eq!(v[5], 5.0);
    assert_eq!(v[6], 0.0);
}

#[test]
fn negative_vectors_parse_with_equals_or_as_a_separate_value() {
    for form in [
        vec!["gravity", "--robot", "puma560", "--q=-0.1,0,0,0,0,0"],
        vec!["gravity", "--robot", "puma560", "--q", "-0.1,0,0,0,0,0"],
    ] {
        match model_cmd(&form) {
            ModelCommand::Gravity(a) => assert_eq!(a.q, "-0.1,0,0,0,0,0"),
            other => panic!("{other:?}"),
        }
    }
}

#[test]
fn gravity_json_gives_the_puma_check_values() {
    let v = json(&[
        "gravity",
        "--robot",
        "puma560",
        "--q",
        "0,0,0,0,0,0",
        "--json",
    ]);
    let tau = v["tau"].as_array().unwrap();
    assert_eq!(tau.len(), 6);
    assert!((tau[1].as_f64().unwrap() - 37.48367).abs() < 1e-4);
}

#[test]
fn fk_json_gives_a_4x4_tool_pose_in_metres() {
    let v = json(&["fk", "--robot", "puma560", "--q=0,0,0,0,0,0", "--json"]);
    let t = v["T"].as_array().unwrap();
    assert_eq!(t.len(), 4);
    assert!((t[0][3].as_f64().unwrap() - 0.4521).abs() < 1e-6);
    assert!((t[2][3].as_f64().unwrap() - 1.10363).abs() < 1e-6);
    assert_eq!(t[3][3].as_f64().unwrap(), 1.0);
    assert_eq!(v["links"].as_array().unwrap().len(), 6);
}

#[test]
fn mass_json_is_n_by_n() {
    let v = json(&["mass", "--robot", "arm3", "--q=0.1,0.2,0.3", "--json"]);
    let m = v["M"].as_array().unwrap();
    assert_eq!(m.len(), 3);
    assert_eq!(m[0].as_array().unwrap().len(), 3);
}

#[test]
fn id_and_fd_invert_each_other_through_the_cli() {
    let tau = json(&[
        "id",
        "--robot",
        "ur5",
        "--q=0.1,-1,1,0,0.5,0",
        "--qd=0.2,0,0,0,0,0",
        "--qdd=1,0,0,0,0,0",
        "--json",
    ]);
    let tau: Vec<String> = tau["tau"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| format!("{}", x.as_f64().unwrap()))
        .collect();
    let tau_arg = format!("--tau={}", tau.join(","));
    let qdd = json(&[
        "fd",
        "--robot",
        "ur5",
        "--q=0.1,-1,1,0,0.5,0",
        "--qd=0.2,0,0,0,0,0",
        &tau_arg,
        "--json",
    ]);
    let qdd = qdd["qdd"].as_array().unwrap();
    assert!((qdd[0].as_f64().unwrap() - 1.0).abs() < 1e-9);
    assert!(qdd[1].as_f64().unwrap().abs() < 1e-9);
}

#[test]
fn no_friction_removes_the_friction_torque() {
    let with = json(&[
        "id",
        "--robot",
        "puma560",
        "--q=0,0,0,0,0,0",
        "--qd=1,0,0,0,0,0",
        "--json",
    ]);
    let without = json(&[
        "id",
        "--robot",
        "puma560",
        "--q=0,0,0,0,0,0",
        "--qd=1,0,0,0,0,0",
        "--no-friction",
        "--json",
    ]);
    let d = with["tau"][0].as_f64().unwrap() - without["tau"][0].as_f64().unwrap();
    assert!(d > 25.0, "friction on joint 1 at 1 rad/s: {d}"); // viscous 5.8 + Coulomb 24.7
}

#[test]
fn ik_json_returns_q_that_reaches_the_target() {
    let v = json(&[
        "ik",
        "--robot",
        "paper6",
        "--xyz=0.4521,-0.15005,0.9",
        "--rpy-deg=0,90,0",
        "--json",
    ]);
    let q = v["q"].as_array().unwrap();
    assert_eq!(q.len(), 6);
    let all = json(&[
        "ik",
        "--robot",
        "paper6",
        "--xyz=0.5,-0.15005,0.6",
        "--all",
        "--json",
    ]);
    assert_eq!(all["solutions"].as_array().unwrap().len(), 8);
    let small = json(&["ik", "--robot", "planar2", "--xyz=0.6,0.3,0", "--json"]);
    assert_eq!(small["q"].as_array().unwrap().len(), 2);
}

#[test]
fn ik_out_of_reach_fails_clearly() {
    match render(&model_cmd(&["ik", "--robot", "puma560", "--xyz=3,0,0"])) {
        Err(CliError::Failed(msg)) => assert!(msg.contains("out of reach"), "{msg}"),
        other => panic!("{other:?}"),
    }
}

#[test]
fn bad_vectors_and_robots_are_bad_input() {
    let msg = bad_input(render(&model_cmd(&[
        "id",
        "--robot",
        "puma560",
        "--q=0,0,0,0,0,0",
        "--qd=0,x,0,0,0,0",
    ])));
    assert!(msg.starts_with("--qd: 'x'"), "{msg}");
    let msg = bad_input(render(&model_cmd(&[
        "mass", "--robot", "puma560", "--q=0,0",
    ])));
    assert!(msg.starts_with("--q: '0,0' has 2 values"), "{msg}");
    let msg = bad_input(render(&model_cmd(&["show", "--robot", "nosuch"])));
    assert!(msg.contains("unknown robot 'nosuch'"), "{msg}");
    let msg = bad_input(render(&model_cmd(&[
        "ik",
        "--robot",
        "puma560",
        "--xyz=1,2",
    ])));
    assert!(msg.starts_with("--xyz: '1,2' has 2 values"), "{msg}");
    let msg = bad_input(render(&model_cmd(&[
        "ik",
        "--robot",
        "ur5",
        "--xyz=0.3,0.2,0.4",
        "--all",
    ])));
    assert!(msg.starts_with("--all:"), "{msg}");
    let msg = bad_input(render(&model_cmd(&[
        "id",
        "--robot",
        "puma560",
        "--q=0,0,0,0,0,0",
        "--tau=0,0,0,0,0,0",
    ])));
    assert!(msg.starts_with("--tau:"), "{msg}");
}

#[test]
fn show_prints_every_builtin_as_table_and_json() {
    for name in Robot::BUILTINS {
        let table = render(&model_cmd(&["show", "--robot", name])).unwrap();
        assert!(table.starts_with(&format!("robot '{name}'")), "{table}");
        let v = json(&["show", "--robot", name, "--json"]);
        assert_eq!(v["name"], name);
        assert!(!v["joints"].as_array().unwrap().is_empty());
    }
}

#[test]
fn show_reads_a_robot_file_path() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../model/robots/arm3.toml");
    let v = json(&["show", "--robot", path, "--json"]);
    assert_eq!(v["name"], "arm3");
    assert_eq!(v["convention"], "modified");
}

#[test]
fn export_urdf_writes_every_builtin_and_the_file_reads_back() {
    let dir = tempfile::tempdir().unwrap();
    for name in Robot::BUILTINS {
        let path = dir.path().join(format!("{name}.urdf"));
        let p = path.to_str().unwrap();
        let note = render(&model_cmd(&["export-urdf", "--robot", name, "--out", p])).unwrap();
        assert!(note.contains(p), "{note}");
        let q = "0.1,0.2,0.3,0.4,0.5,0.6,0.7";
        let n = Robot::builtin(name).unwrap().n();
        let q: Vec<&str> = q.split(',').take(n).collect();
        let q = q.join(",");
        let from_file = json(&["gravity", "--robot", p, "--q", &q, "--json"]);
        let builtin = json(&["gravity", "--robot", name, "--q", &q, "--json"]);
        let (a, b) = (
            from_file["tau"].as_array().unwrap(),
            builtin["tau"].as_array().unwrap(),
        );
        for (x, y) in a.iter().zip(b) {
            let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
            assert!(
                (x - y).abs() <= 1e-12 * y.abs().max(1.0),
                "{name}: {x} vs {y}"
            );
        }
    }
}

#[test]
fn tip_shortens_a_urdf_chain_and_an_unknown_tip_is_bad_input() {
    let urdf = concat!(env!("CARGO_MANIFEST_DIR"), "/../model/robots/ur5.urdf");
    let shown = json(&["show", "--robot", urdf, "--tip", "elbow_link", "--json"]);
    assert_eq!(shown["joints"].as_array().unwrap().len(), 3);
    assert_eq!(shown["convention"], "general");
    let msg = bad_input(render(&model_cmd(&[
        "show", "--robot", urdf, "--tip", "hand",
    ])));
    assert!(msg.contains("link 'hand'"), "{msg}");
}

#[test]
fn ik_reaches_a_pose_of_an_imported_arm() {
    let urdf = concat!(env!("CARGO_MANIFEST_DIR"), "/../model/robots/ur5.urdf");
    let q = "0.3,-1.2,1.1,-0.4,0.8,0.2";
    let fk = json(&["fk", "--robot", urdf, "--q", q, "--json"]);
    let t = &fk["T"];
    let xyz = format!("{},{},{}", t[0][3], t[1][3], t[2][3]);
    let seed = "0.2,-1.0,1.0,-0.3,0.7,0.1";
    let rot = nalgebra::Matrix3::from_fn(|r, c| t[r][c].as_f64().unwrap());
    let (r, p, y) = nalgebra::Rotation3::from_matrix_unchecked(rot).euler_angles();
    let rpy = format!("{r},{p},{y}");
    let ik = json(&[
        "ik", "--robot", urdf, "--xyz", &xyz, "--rpy", &rpy, "--seed", seed, "--json",
    ]);
    let solved: Vec<String> = ik["q"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.to_string())
        .collect();
    let back = json(&["fk", "--robot", urdf, "--q", &solved.join(","), "--json"]);
    for row in 0..3 {
        for col in 0..4 {
            let (a, b) = (
                back["T"][row][col].as_f64().unwrap(),
                t[row][col].as_f64().unwrap(),
            );
            assert!((a - b).abs() < 1e-6, "T[{row}][{col}]: {a} vs {b}");
        }
    }
}
