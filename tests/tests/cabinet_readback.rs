//! End to end: `arm launch hardware --cabinet FILE` with a cabinet file that does not match its
//! drives (the drives' rated torque 0x6076 or max torque 0x6072, read back at configuration)
//! never enables: the bridge refuses, naming the axis, the object, the expected and the read
//! value, on the emulated transport and over EtherCAT (CoE SDO to the SubDevice emulator).

use arm_tests::{text, workspace_root, World};
use std::process::Output;

/// The shipped cabinet `file` with `extra` added after the `rated_torque_nm` line of axis
/// `axis` (0-based, file order).
fn cabinet_with(file: &str, axis: usize, extra: &str) -> String {
    let shipped = std::fs::read_to_string(workspace_root().join("launch/cabinets").join(file))
        .expect("shipped cabinet");
    let mut seen = 0;
    let mut out = Vec::new();
    for line in shipped.lines() {
        out.push(line.to_string());
        if line.starts_with("rated_torque_nm = ") {
            if seen == axis {
                out.push(extra.to_string());
            }
            seen += 1;
        }
    }
    assert_eq!(seen, 6, "six axes in {file}");
    out.join("\n")
}

fn launch_hardware(w: &World, name: &str, cabinet: &str) -> Output {
    let path = w.dir.path().join(format!("{name}.toml"));
    std::fs::write(&path, cabinet).unwrap();
    w.arm()
        .args(["launch", "hardware", "--quiet", "--no-report", "--cabinet"])
        .arg(&path)
        .args(w.launch_args())
        .output()
        .unwrap()
}

fn assert_refused(out: &Output, parts: &[&str]) {
    let msg = text(out);
    assert!(!out.status.success(), "a mismatching cabinet ran:\n{msg}");
    for p in parts {
        assert!(msg.contains(p), "{p:?} missing from:\n{msg}");
    }
    assert!(
        !msg.contains("enabled, torque applied") && !msg.contains("goal reached"),
        "{msg}"
    );
}

#[test]
fn a_rated_torque_that_differs_from_the_emulated_drive_refuses_to_enable() {
    let w = World::new("scale-emu");
    // j2: the cabinet says 0.8644 N·m, the drive has 1.0 N·m.
    let cab = cabinet_with("emulated.toml", 1, "emulated_rated_torque_nm = 1.0");
    let out = launch_hardware(&w, "scale-emu", &cab);
    assert_refused(
        &out,
        &[
            "axis 1 (j2)",
            "0x6076",
            "reads 1000 mN·m",
            "expects 864 mN·m",
            "refuses to enable",
        ],
    );
}

#[test]
fn a_rated_torque_read_back_over_ethercat_that_differs_refuses_to_enable() {
    let w = World::new("scale-ecat");
    // j4: the cabinet says 0.1591 N·m, the drive behind the SubDevice emulator has 0.2 N·m.
    let cab = cabinet_with(
        "ethercat-emulated.toml",
        3,
        "emulated_rated_torque_nm = 0.2",
    );
    let out = launch_hardware(&w, "scale-ecat", &cab);
    assert_refused(
        &out,
        &[
            "axis 3 (j4)",
            "0x6076",
            "reads 200 mN·m",
            "expects 159 mN·m",
        ],
    );
}

#[test]
fn a_max_torque_clamped_by_the_drive_over_ethercat_refuses_to_enable() {
    let w = World::new("clamp-ecat");
    // j1: 97.6 N·m is 2000 ‰ of 0.7794 N·m × 62.6111; the drive takes at most 1500 ‰.
    let cab = cabinet_with(
        "ethercat-emulated.toml",
        0,
        "emulated_max_torque_permille = 1500",
    );
    let out = launch_hardware(&w, "clamp-ecat", &cab);
    assert_refused(&out, &["axis 0 (j1)", "0x6072", "reads 1500 ‰"]);
}
