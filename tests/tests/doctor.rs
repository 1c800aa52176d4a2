//! `arm doctor` against a running sim: each process's threads as `/proc` shows them — the
//! plant's and the controller's cycle threads with the profile's SCHED_FIFO priority (where
//! this machine grants it), every other thread (the supervisor's included) on the normal
//! scheduler — and the JSON shape of the whole report.

use arm_tests::*;
use std::time::Duration;

/// The thread checks of `arm doctor --domain D --json` while a realtime sim runs in D.
#[test]
fn doctor_reads_the_threads_of_a_running_sim_per_process() {
    let mut w = World::new("doctor");
    let mut cmd = w.arm();
    cmd.args([
        "launch",
        "sim",
        "--mode",
        "realtime",
        "--quiet",
        "--no-report",
    ])
    .args(w.launch_args())
    .stdout(std::process::Stdio::null())
    .stderr(std::process::Stdio::null());
    let sup = w.spawn(cmd).id() as i32;
    assert!(w
        .wait_for_node("planner", Duration::from_secs(60))
        .is_some());
    let out = w
        .arm()
        .args(["doctor", "--profile", "sim", "--jitter-s", "0", "--json"])
        .args(["--domain", w.domain.name()])
        .output()
        .expect("arm doctor");
    let json: serde_json::Value = serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("doctor's stdout is not JSON ({e}): {}", text(&out)));
    let rows = json.as_array().expect("a list of checks");
    for r in rows {
        for key in ["check", "status", "detail", "fix"] {
            assert!(r[key].is_string(), "{key} in {r}");
        }
    }
    let failed = rows.iter().any(|r| r["status"] == "fail");
    assert_eq!(
        out.status.code(),
        Some(if failed { 1 } else { 0 }),
        "{}",
        text(&out)
    );
    let find = |name: &str| {
        rows.iter()
            .find(|r| r["check"] == format!("threads of {name}"))
            .unwrap_or_else(|| panic!("no thread check of {name}: {json}"))
    };
    // Whether this machine grants SCHED_FIFO 80 (root, CAP_SYS_NICE or an rtprio limit).
    let granted = arm_runtime::realtime::probe(&arm_runtime::realtime::RtSettings {
        fifo_priority: Some(80),
        ..Default::default()
    })
    .is_empty();
    for name in ["plant", "controller"] {
        let c = find(name);
        if granted {
            assert_eq!(c["status"], "pass", "{c}");
            let d = c["detail"].as_str().unwrap();
            assert!(d.contains("SCHED_FIFO 80"), "{c}");
        } else {
            assert_eq!(c["status"], "warn", "{c}");
        }
    }
    // No thread of the supervisor, the planner or the recorder runs real-time.
    for name in ["arm-supervisor", "planner", "recorder"] {
        let c = find(name);
        assert_eq!(c["status"], "pass", "{c}");
        assert!(!c["detail"].as_str().unwrap().contains("SCHED_FIFO"), "{c}");
    }
    // The ordered stop, as Ctrl-C.
    signal(sup, libc::SIGINT);
    let _ = w.children_mut()[0].wait();
}
