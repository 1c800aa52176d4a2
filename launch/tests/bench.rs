//! End-to-end tests of `arm bench latency` and `arm top`, running the real `arm` binary.

use arm_interfaces::{Diagnostics, Domain, ProcessRole};
use arm_launch::bench::stats::read_json;
use arm_runtime::DiagnosticsReporter;
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::Duration;

const ARM: &str = env!("CARGO_BIN_EXE_arm");

fn scratch(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("arm-bench-test-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A short run completes and leaves a `latency.json` with every baseline row (measured, or
/// skipped with a reason) and a PNG. No timing is asserted: only that the run produced them.
#[test]
fn a_short_bench_run_writes_its_json_and_png() {
    let out = scratch("short");
    let status = Command::new(ARM)
        .args([
            "bench",
            "latency",
            "--samples",
            "200",
            "--law",
            "rbf",
            "--rate",
            "1000",
            "--out",
        ])
        .arg(&out)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .unwrap();
    assert!(status.success(), "arm bench latency failed: {status}");
    let rows = read_json(&out.join("latency.json")).unwrap();
    for path in [
        "iox/event",
        "iox/spin",
        "iox/adaptive",
        "uds",
        "udp",
        "loop/lockstep/rbf",
        "stack/lockstep",
    ] {
        let row = rows
            .iter()
            .find(|r| r.path == path)
            .unwrap_or_else(|| panic!("no row {path}"));
        assert!(
            row.samples == 200 || row.skipped.is_some() || path.starts_with("stack"),
            "{path}: neither measured nor skipped: {row:?}"
        );
        // The real processes' paths may be skipped only for a binary that was not built;
        // a loop that never ran is a failure (a plant that is never enabled, say).
        if path.starts_with("loop") || path.starts_with("stack") {
            if let Some(why) = &row.skipped {
                assert!(why.contains("not found"), "{path} skipped: {why}");
            }
        }
    }
    let iox = rows.iter().find(|r| r.path == "iox/event").unwrap();
    assert_eq!(
        iox.samples, 200,
        "the iceoryx2 baseline must always run: {iox:?}"
    );
    assert!(iox.p50_us > 0.0 && iox.p50_us <= iox.p99_us && iox.p99_us <= iox.max_us);
    let png = std::fs::metadata(out.join("latency.png")).unwrap();
    assert!(png.len() > 1000, "latency.png is {} bytes", png.len());
    let _ = std::fs::remove_dir_all(&out);
}

/// `arm top --once` on a domain where this test publishes a fake process's diagnostics shows
/// that process as a live row with its figures.
#[test]
fn arm_top_once_shows_the_row_of_a_fake_publisher() {
    let domain = Domain::unique("top-test");
    let node = domain.node("fake-plant").unwrap();
    let mut report = Diagnostics::new(ProcessRole::Plant, "fake-plant");
    report.cycles = 7777;
    report.set_counter(0, "rejected", 5);
    let mut sut = DiagnosticsReporter::new(&node, report, 1_000_000_000).unwrap();
    let mut child = Command::new(ARM)
        .args(["top", "--once", "--domain", domain.name()])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let status = loop {
        sut.publish();
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    let mut text = String::new();
    use std::io::Read;
    child
        .stdout
        .take()
        .unwrap()
        .read_to_string(&mut text)
        .unwrap();
    drop(sut);
    drop(node);
    domain.remove_leftovers();
    assert!(status.success(), "arm top failed: {status}\n{text}");
    let row = text
        .lines()
        .find(|l| l.starts_with("fake-plant"))
        .unwrap_or_else(|| panic!("no row for fake-plant in:\n{text}"));
    assert!(row.contains("plant") && row.contains("7777"), "{row}");
    assert!(row.contains(" ok ") && row.contains("rejected=5"), "{row}");
}
