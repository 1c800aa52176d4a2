//! Bad input through the real `arm`: every bad task, robot, cabinet file and command-line
//! argument gets a clear error naming the item, exit code 2, and nothing is started (no node
//! in the domain, no run directory).

use arm_tests::*;
use std::path::PathBuf;

const HEAD: &str = "robot = \"paper6\"\nsegment_duration_s = 1.0\n";
const NODE: &str = "[[node]]\njoints = [0, 10, 0, 0, 0, 0]\njoints_unit = \"deg\"\n";

fn node(joints: &str, extra: &str) -> String {
    format!("[[node]]\njoints = [{joints}]\njoints_unit = \"deg\"\n{extra}")
}

/// Runs `arm launch <profile> <args>` and checks exit 2, the expected words, nothing started.
fn refused(w: &World, profile: &str, args: &[String], expect: &[&str]) {
    w.assert_refused(profile, args, expect);
}

fn file(w: &World, name: &str, text: &str) -> PathBuf {
    let p = w.dir.path().join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// Fifteen kinds of bad task file.
#[test]
fn bad_task_files_are_refused_naming_the_node_and_value() {
    let w = World::new("badtask");
    let too_many: String =
        std::iter::once("robot = \"planar2\"\nsegment_duration_s = 0.1\n".to_string())
            .chain(
                (0..70)
                    .map(|i| format!("[[node]]\njoints = [{}, 0]\njoints_unit = \"deg\"\n", i % 2)),
            )
            .collect();
    let cases: Vec<(&str, String, Vec<&str>)> = vec![
        ("empty", HEAD.to_string(), vec!["0 node"]),
        ("one-node", format!("{HEAD}{NODE}"), vec!["1 node"]),
        ("unknown-key", format!("{HEAD}{NODE}colour = 1\n{NODE}"), vec!["colour"]),
        ("out-of-limits", format!("{HEAD}{NODE}{}", node("0, 500, 0, 0, 0, 0", "")), vec!["node 2", "500"]),
        ("nan", format!("{HEAD}{NODE}{}", node("0, nan, 0, 0, 0, 0", "")), vec!["node 2", "NaN"]),
        ("inf", format!("{HEAD}{NODE}{}", node("0, inf, 0, 0, 0, 0", "")), vec!["node 2", "inf"]),
        ("wrong-count", format!("{HEAD}{NODE}{}", node("0, 10, 0", "")), vec!["node 2", "3 joint values"]),
        ("bad-unit", format!("{HEAD}{NODE}[[node]]\njoints = [0, 1, 0, 0, 0, 0]\njoints_unit = \"grad\"\n"), vec!["node 2", "grad"]),
        ("no-unit", format!("{HEAD}[[node]]\njoints = [0, 1, 0, 0, 0, 0]\n{NODE}"), vec!["node 1", "joints_unit"]),
        ("zero-duration", format!("robot = \"paper6\"\n{NODE}{}", node("0, 20, 0, 0, 0, 0", "duration_s = 0.0\n")), vec!["node 2", "duration_s = 0"]),
        ("negative-duration", format!("robot = \"paper6\"\n{NODE}{}", node("0, 20, 0, 0, 0, 0", "duration_s = -1.0\n")), vec!["node 2", "-1"]),
        ("unknown-robot", format!("robot = \"puma999\"\nsegment_duration_s = 1.0\n{NODE}{NODE}"), vec!["puma999"]),
        ("unreachable", format!("robot = \"puma560\"\nsegment_duration_s = 1.0\n{NODE}[[node]]\nposition = [5000, 0, 0]\nposition_unit = \"mm\"\nrpy = [0, 0, 0]\nrpy_unit = \"deg\"\n"), vec!["node 2", "unreachable"]),
        ("syntax", format!("{HEAD}[[node]\njoints = [0"), vec!["bad-syntax.toml"]),
        ("too-many-segments", too_many, vec!["69 segments", "64"]),
    ];
    assert!(cases.len() >= 15);
    for (name, text, expect) in cases {
        let path = file(&w, &format!("bad-{name}.toml"), &text);
        let mut expect = expect;
        let shown = path.display().to_string();
        expect.push(&shown);
        refused(
            &w,
            "sim",
            &["--task".into(), path.display().to_string()],
            &expect,
        );
    }
}

/// Ten kinds of bad robot file.
#[test]
fn bad_robot_files_are_refused_naming_the_joint_and_field() {
    let w = World::new("badrobot");
    let valid =
        std::fs::read_to_string(workspace_root().join("model/robots/planar2.toml")).unwrap();
    let joint =
        valid[valid.find("[[joint]]").unwrap()..valid.rfind("[[joint]]").unwrap()].to_string();
    let eight_joints = format!(
        "{}{}",
        &valid[..valid.find("[[joint]]").unwrap()],
        joint.repeat(8)
    );
    let cases: Vec<(&str, String, Vec<&str>)> = vec![
        (
            "negative-mass",
            valid.replacen("mass = 2.0", "mass = -2.0", 1),
            vec!["joint 1", "mass", "-2"],
        ),
        (
            "missing-field",
            valid.replacen("tau_max = 30.0\n", "", 1),
            vec!["tau_max"],
        ),
        (
            "unknown-key",
            valid.replacen("armature = 0.02", "armature = 0.02\nwheels = 4", 1),
            vec!["wheels"],
        ),
        (
            "inverted-limits",
            valid.replacen("q_min_deg = -170.0", "q_min_deg = 175.0", 1),
            vec!["joint 1", "q_min"],
        ),
        (
            "inertia-not-pd",
            valid.replacen("xx = 0.0009", "xx = -0.0009", 1),
            vec!["joint 1", "inertia"],
        ),
        (
            "triangle-inequality",
            valid.replacen("xx = 0.0009, yy = 0.0421167", "xx = 0.1, yy = 0.0421167", 1),
            vec!["joint 1", "inertia"],
        ),
        ("too-many-joints", eight_joints, vec!["8"]),
        (
            "nan-length",
            valid.replacen("a = 0.4", "a = nan", 1),
            vec!["joint 2", "a"],
        ),
        (
            "zero-torque-limit",
            valid.replacen("tau_max = 50.0", "tau_max = 0.0", 1),
            vec!["joint 1", "tau_max"],
        ),
        (
            "bad-convention",
            valid.replacen("convention = \"standard\"", "convention = \"sideways\"", 1),
            vec!["sideways"],
        ),
    ];
    for (name, text, expect) in cases {
        let path = file(&w, &format!("robot-{name}.toml"), &text);
        refused(
            &w,
            "sim",
            &["--robot".into(), path.display().to_string()],
            &expect,
        );
    }
}

/// Five kinds of bad cabinet file.
#[test]
fn bad_cabinet_files_are_refused_naming_the_field() {
    let w = World::new("badcab");
    let valid =
        std::fs::read_to_string(workspace_root().join("launch/cabinets/emulated.toml")).unwrap();
    let cases: Vec<(&str, String, Vec<&str>)> = vec![
        (
            "zero-gear",
            valid.replacen("gear_ratio = 62.6111", "gear_ratio = 0.0", 1),
            vec!["gear_ratio"],
        ),
        (
            "bad-direction",
            valid.replacen(
                "direction = -1\ntorque_limit_nm",
                "direction = 2\ntorque_limit_nm",
                1,
            ),
            vec!["direction"],
        ),
        (
            "unknown-key",
            valid.replacen(
                "cycle_time_s = 0.001",
                "cycle_time_s = 0.001\nturbo = true",
                1,
            ),
            vec!["turbo"],
        ),
        (
            "negative-cycle",
            valid.replacen("cycle_time_s = 0.001", "cycle_time_s = -0.001", 1),
            vec!["cycle_time_s"],
        ),
        (
            "bad-transport",
            valid.replacen("kind = \"emulated\"", "kind = \"carrier-pigeon\"", 1),
            vec!["carrier-pigeon"],
        ),
    ];
    for (name, text, expect) in cases {
        let path = file(&w, &format!("cabinet-{name}.toml"), &text);
        refused(
            &w,
            "hardware",
            &["--cabinet".into(), path.display().to_string()],
            &expect,
        );
    }
}

/// Bad command-line arguments: a clear error, exit code 2, nothing started.
#[test]
fn bad_arguments_are_refused() {
    let w = World::new("badargs");
    let s = |v: &[&str]| v.iter().map(|x| x.to_string()).collect::<Vec<_>>();
    refused(&w, "sim", &s(&["--law", "lqr"]), &["lqr"]);
    refused(&w, "sim", &s(&["--mode", "fast"]), &["fast"]);
    refused(
        &w,
        "sim",
        &s(&["--ready-timeout-s=-1"]),
        &["ready-timeout-s"],
    );
    // Finite but absurd: refused with the flag named, never a panic.
    refused(
        &w,
        "sim",
        &s(&["--ready-timeout-s=1e300"]),
        &["ready-timeout-s"],
    );
    refused(
        &w,
        "sim",
        &s(&["--scenario", "/nonexistent/s.toml"]),
        &["/nonexistent/s.toml"],
    );
    refused(&w, "sim", &s(&["--cabinet", "x.toml"]), &["--cabinet"]);
    refused(&w, "warp-drive", &[], &["warp-drive"]);
    refused(&w, "hardware", &s(&["--mode", "lockstep"]), &["lockstep"]);
    let out = w
        .arm()
        .args(["launch", "sim", "--domain", "no spaces"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    assert!(text(&out).contains("no spaces"));
}

#[test]
fn absurd_durations_are_refused_by_every_command_without_a_panic() {
    let w = World::new("absurd");
    for args in [
        vec!["top", "--once", "--interval-s", "1e300"],
        vec!["compare", "--laws", "pd", "--ready-timeout-s", "1e300"],
    ] {
        let out = w.arm().args(&args).output().unwrap();
        let msg = text(&out);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {msg}");
        assert!(!msg.contains("panicked"), "{args:?}: {msg}");
        assert!(msg.contains(args[args.len() - 2]), "{args:?}: {msg}");
    }
}

/// A shared-memory base directory that group or others may write (anyone could replace the
/// domain's service files), that another user owns, or whose path is too long for iceoryx2's
/// event sockets, is refused before anything starts: exit 5, the path and the fix named, no
/// run directory; one created by rbf-arm is 0700.
#[test]
fn an_unsafe_shared_memory_root_is_refused_before_anything_starts() {
    use std::os::unix::fs::{MetadataExt, PermissionsExt};
    let w = World::new("shmroot");
    let open = w.dir.path().join("open");
    std::fs::create_dir(&open).unwrap();
    std::fs::set_permissions(&open, std::fs::Permissions::from_mode(0o777)).unwrap();
    let launch = |root: &std::path::Path| {
        w.arm()
            .env("RBF_ARM_SHM_DIR", root)
            .args(["launch", "sim", "--quiet"])
            .args(w.launch_args())
            .output()
            .unwrap()
    };
    let out = launch(&open);
    let msg = text(&out);
    assert_eq!(out.status.code(), Some(5), "{msg}");
    assert!(
        msg.contains(open.to_str().unwrap()) && msg.contains("lets group or others write"),
        "{msg}"
    );
    assert!(msg.contains("chmod 700"), "{msg}");
    assert!(w.run_dirs().is_empty(), "a run directory was made");
    // Running as root, a directory handed to another user is refused too.
    // SAFETY: geteuid has no preconditions.
    if unsafe { libc::geteuid() } == 0 {
        let theirs = w.dir.path().join("theirs");
        std::fs::create_dir(&theirs).unwrap();
        std::os::unix::fs::chown(&theirs, Some(65534), None).unwrap();
        let msg = text(&launch(&theirs));
        assert!(msg.contains("owned by uid 65534"), "{msg}");
    }
    // A base too long for iceoryx2's event sockets is refused too, naming the fix, before it
    // is made (it failed at the plant's first listener with `ResourceCreationFailed`).
    let long = w.dir.path().join("x".repeat(60));
    let msg = text(&launch(&long));
    assert!(
        msg.contains("is too long") && msg.contains("RBF_ARM_SHM_DIR"),
        "{msg}"
    );
    assert!(!long.exists(), "the too-long base was made");
    assert!(w.run_dirs().is_empty(), "a run directory was made");
    // A fresh base is made owner-only. On tmpfs, as a base should be: under the temporary
    // directory it was on ext4 here, where iceoryx2's node and service files cost milliseconds
    // each, and twice the run's first answer never came within 10 s while the suite fsynced.
    struct Removed(std::path::PathBuf);
    impl Drop for Removed {
        fn drop(&mut self) {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
    // Short: the event sockets below it must fit a Unix socket path (108 bytes).
    let fresh = Removed(std::path::PathBuf::from(format!(
        "/dev/shm/rf{}",
        std::process::id()
    )));
    let out = launch(&fresh.0);
    assert!(out.status.success(), "{}", text(&out));
    assert_eq!(std::fs::metadata(&fresh.0).unwrap().mode() & 0o777, 0o700);
}

/// One binary run that must be refused: exit 2, `flag` (or one of `a|b`) in its message, no
/// panic. A service
/// binary that accepted the value would start running: it is given ample time to refuse, then
/// killed, and the row fails.
fn refused_numeric(w: &World, binary: &str, args: &[&str], flag: &str) {
    let mut cmd = std::process::Command::new(bin(binary));
    cmd.args(args)
        .env("RBF_ARM_HOME", workspace_root())
        .current_dir(w.dir.path())
        .stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped());
    let mut child = cmd.spawn().unwrap();
    let t0 = std::time::Instant::now();
    while child.try_wait().unwrap().is_none() {
        if t0.elapsed() > std::time::Duration::from_secs(120) {
            let _ = child.kill();
            panic!(
                "{binary} {args:?} was accepted (still running):\n{}",
                text(&wait_output(&mut child))
            );
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let out = wait_output(&mut child);
    let msg = text(&out);
    assert!(!msg.contains("panicked"), "{binary} {args:?}: {msg}");
    assert_eq!(out.status.code(), Some(2), "{binary} {args:?}: {msg}");
    // `a|b`: either names it (an initial position names its joint, not the flag).
    assert!(
        flag.split('|').any(|f| msg.contains(f)),
        "{binary} {args:?}: expected '{flag}' in: {msg}"
    );
}

/// Every numeric argument of every binary, fed NaN, infinities, negative and absurdly large
/// values: a clear error naming the flag, exit 2, never a panic, nothing started.
#[test]
fn every_numeric_argument_of_every_binary_is_range_checked() {
    let w = World::new("numargs");
    let d = w.domain.name();
    let out = w.dir.path().join("out").display().to_string();
    let cabinet = workspace_root().join("launch/cabinets/emulated.toml");
    let cabinet = cabinet.to_str().unwrap();
    let bad_f64 = ["nan", "inf", "-inf", "-1", "1e300"];
    // (binary, arguments before the value, flag, values, arguments after)
    let mut rows: Vec<(&str, Vec<&str>, &str, Vec<&str>)> = vec![
        (
            "arm",
            vec!["launch", "sim", "--domain", d],
            "--ready-timeout-s",
            bad_f64.to_vec(),
        ),
        (
            "arm",
            vec!["compare", "--laws", "pd", "--domain", d],
            "--ready-timeout-s",
            bad_f64.to_vec(),
        ),
        (
            "arm",
            vec!["top", "--once", "--domain", d],
            "--interval-s",
            bad_f64.to_vec(),
        ),
        ("arm", vec!["doctor"], "--jitter-s", bad_f64.to_vec()),
        (
            "arm",
            vec!["bench", "latency", "--out", &out],
            "--rate",
            bad_f64.to_vec(),
        ),
        (
            "arm",
            vec!["bench", "latency", "--out", &out],
            "--samples",
            vec![
                "nan",
                "-1",
                "0",
                "1e300",
                "99999999999999999999999",
                "1000000000000",
            ],
        ),
        (
            "arm",
            vec!["bench", "latency", "--out", &out],
            "--pin",
            vec!["-1", "nan", "4096", "1e300"],
        ),
        (
            "arm",
            vec!["model", "fk", "--robot", "paper6"],
            "--q",
            vec!["nan,0,0,0,0,0", "0,inf,0,0,0,0", "1e300,0,0,0,0,0"],
        ),
        (
            "arm",
            vec!["model", "id", "--robot", "paper6", "--q", "0,0,0,0,0,0"],
            "--qd",
            vec!["nan,0,0,0,0,0", "0,0,0,0,0,-1e300"],
        ),
        (
            "arm",
            vec!["model", "id", "--robot", "paper6", "--q", "0,0,0,0,0,0"],
            "--qdd",
            vec!["0,0,nan,0,0,0", "0,0,1e300,0,0,0"],
        ),
        (
            "arm",
            vec!["model", "fd", "--robot", "paper6", "--q", "0,0,0,0,0,0"],
            "--tau",
            vec!["0,0,0,-inf,0,0", "0,0,0,1e300,0,0"],
        ),
        (
            "arm-plant",
            vec!["--domain", d],
            "--rate-hz",
            bad_f64.to_vec(),
        ),
        (
            "arm-plant",
            vec!["--domain", d],
            "--end-s",
            vec!["nan", "-1", "-inf"],
        ),
        (
            "arm-plant",
            vec!["--domain", d],
            "--q0|initial position",
            vec!["nan,0,0,0,0,0", "0,0,inf,0,0,0", "0,0,0,0,0,1e300"],
        ),
        (
            "arm-plant",
            vec!["--domain", d],
            "--spin-us",
            vec!["-1", "nan", "18446744073709551615", "1000000000"],
        ),
        (
            "arm-bridge",
            vec!["--domain", d, "--cabinet", cabinet],
            "--end-s",
            vec!["nan", "-1", "-inf"],
        ),
        (
            "arm-bridge",
            vec!["--domain", d, "--cabinet", cabinet],
            "--q0|initial position",
            vec!["nan,0,0,0,0,0", "0,0,-inf,0,0,0", "1e300,0,0,0,0,0"],
        ),
        (
            "arm-ecat-emu",
            vec![
                "--interface",
                "lo",
                "--cabinet",
                cabinet,
                "--scenario",
                cabinet,
                "--events",
                &out,
            ],
            "--fifo-priority",
            vec!["0", "100", "-1", "nan"],
        ),
        (
            "arm-recorder",
            vec!["--domain", d, "--out", &out],
            "--flush-ms",
            vec!["0", "-1", "nan", "18446744073709551615"],
        ),
        (
            "arm-recorder",
            vec!["--domain", d, "--out", &out],
            "--sync-ms",
            vec!["0", "-1", "nan", "18446744073709551615"],
        ),
    ];
    // The controller's numeric settings come as `--set KEY=VALUE` into its scenario.
    rows.push((
        "arm-controller",
        vec!["--domain", d],
        "mass_scale",
        vec![
            "nominal.mass_scale=nan",
            "nominal.mass_scale=-1",
            "nominal.mass_scale=1e300",
        ],
    ));
    for (binary, before, flag, values) in rows {
        for v in values {
            let mut args = before.clone();
            let (f, value);
            if flag.starts_with("--") {
                f = format!("{flag}={v}");
                args.push(&f);
            } else {
                value = v.to_string();
                args.extend(["--set", &value]);
            }
            refused_numeric(&w, binary, &args, flag);
        }
    }
    assert!(w.domain.nodes().is_empty(), "a process was started");
}
