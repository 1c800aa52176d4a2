//! End to end on a real wire: the SubDevice emulator as its own process (`arm-ecat-emu`) on one
//! end of a veth pair, the bridge's ethercrab MainDevice on the other through an AF_PACKET raw
//! socket, run as `arm launch hardware --cabinet <ethercat-veth.toml on this test's pair>`.
//!
//! 1. The paper scenario reaches over the raw socket.
//! 2. `kill -9` of the bridge mid-run: from the drives' side, every drive's SyncManager watchdog
//!    takes its ESC out of OP (AL status 0x001B) and the drive's connection-loss reaction puts
//!    its torque to zero and its brake on, within `drive_watchdog_cycles` cycles of the last
//!    frame that reached it, plus [`SCHEDULING_TOLERANCE_CYCLES`].
//!
//! Needs root, or CAP_NET_ADMIN (the pair) and CAP_NET_RAW (both sockets): without them the
//! test prints `SKIPPED veth test: <reason>` and passes. Each test makes its own pair (names
//! from its pid), deleted at the end even on failure.

use arm_tests::*;
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// Scheduling allowance on top of `drive_watchdog_cycles`, in bus cycles: the emulator notices
/// the silence in its poll (every 0.25 ms, ppoll) and shares a loaded 2-core host, whose
/// kernel does not preempt kernel code (PREEMPT_NONE), with the run. Measured: 50.9 cycles for
/// a 50-cycle watchdog.
const SCHEDULING_TOLERANCE_CYCLES: f64 = 10.0;
/// CiA 402 error code of a connection loss (0x603F after the 0x6007 reaction "fault").
const ERROR_CONNECTION_LOSS: u64 = 0x8130;
/// AL status code: SyncManager watchdog.
const AL_SM_WATCHDOG: u64 = 0x001B;
/// The emulator's SCHED_FIFO priority: above the bridge's cycle thread (90) and its TX/RX
/// thread (91), as drives answer in hardware whatever the host does.
const EMULATOR_FIFO_PRIORITY: &str = "95";

/// A veth pair, deleted when dropped (deleting one end deletes both).
struct VethPair {
    /// The MainDevice's end (the bridge's `transport.interface`).
    main: String,
    /// The SubDevices' end (`arm-ecat-emu --interface`).
    sub: String,
}

impl VethPair {
    /// Creates and raises a pair named after this process and `tag`; `Err` says why not.
    fn create(tag: char) -> Result<VethPair, String> {
        let base = format!("rbv{}{tag}", std::process::id() % 1_000_000);
        let pair = VethPair {
            main: format!("{base}m"),
            sub: format!("{base}s"),
        };
        let _ = ip(&["link", "del", &pair.main]);
        ip(&[
            "link", "add", &pair.main, "type", "veth", "peer", "name", &pair.sub,
        ])?;
        for i in [&pair.main, &pair.sub] {
            ip(&["link", "set", i, "up"])?;
        }
        Ok(pair)
    }
}

impl Drop for VethPair {
    fn drop(&mut self) {
        let _ = ip(&["link", "del", &self.main]);
    }
}

fn ip(args: &[&str]) -> Result<(), String> {
    let out = Command::new("ip")
        .args(args)
        .output()
        .map_err(|e| format!("`ip` not runnable: {e}"))?;
    if out.status.success() {
        Ok(())
    } else {
        Err(format!("`ip {}`: {}", args.join(" "), text(&out).trim()))
    }
}

/// The shipped veth cabinet with `transport.interface` set to `interface`, written into `w`.
fn cabinet_on(w: &World, interface: &str) -> PathBuf {
    let shipped =
        std::fs::read_to_string(workspace_root().join("launch/cabinets/ethercat-veth.toml"))
            .expect("shipped cabinet");
    let line = "interface = \"armecat0\"";
    assert!(shipped.contains(line), "the cabinet's interface line");
    let path = w.dir.path().join("ethercat-veth.toml");
    std::fs::write(
        &path,
        shipped.replacen(line, &format!("interface = \"{interface}\""), 1),
    )
    .unwrap();
    path
}

fn paper() -> PathBuf {
    workspace_root().join("launch/scenarios/paper.toml")
}

/// The event log, as JSON values (a half-written last line is skipped).
fn read_events(path: &Path) -> Vec<Value> {
    std::fs::read_to_string(path)
        .unwrap_or_default()
        .lines()
        .filter_map(|l| serde_json::from_str(l).ok())
        .collect()
}

fn of_kind<'a>(ev: &'a [Value], kind: &str) -> Vec<&'a Value> {
    ev.iter().filter(|e| e["event"] == kind).collect()
}

fn u(v: &Value, field: &str) -> u64 {
    v[field]
        .as_u64()
        .unwrap_or_else(|| panic!("{field} in {v}"))
}

fn f(v: &Value, field: &str) -> f64 {
    v[field]
        .as_f64()
        .unwrap_or_else(|| panic!("{field} in {v}"))
}

/// A running `arm-ecat-emu` and its files.
struct Emulator {
    child: Child,
    events: PathBuf,
    log: PathBuf,
}

enum Started {
    Running(Emulator),
    /// It could not open its raw socket for lack of privileges.
    NotPermitted(String),
}

/// Starts the emulator on `interface` for `cabinet` and waits until it listens.
fn start_emulator(w: &World, name: &str, interface: &str, cabinet: &Path) -> Started {
    let events = w.dir.path().join(format!("{name}-events.jsonl"));
    let log = w.dir.path().join(format!("{name}.log"));
    let child = Command::new(bin("arm-ecat-emu"))
        .args(["--interface", interface, "--cabinet"])
        .arg(cabinet)
        .arg("--scenario")
        .arg(paper())
        .arg("--events")
        .arg(&events)
        .args(["--fifo-priority", EMULATOR_FIFO_PRIORITY])
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(&log).unwrap())
        .spawn()
        .expect("spawn arm-ecat-emu");
    let mut emu = Emulator { child, events, log };
    let t0 = Instant::now();
    loop {
        if !of_kind(&read_events(&emu.events), "listening").is_empty() {
            return Started::Running(emu);
        }
        if let Some(status) = emu.child.try_wait().unwrap() {
            let msg = std::fs::read_to_string(&emu.log).unwrap_or_default();
            if msg.contains("CAP_NET_RAW") {
                return Started::NotPermitted(msg);
            }
            panic!("arm-ecat-emu ended ({status}) before listening:\n{msg}");
        }
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "arm-ecat-emu does not listen"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

impl Emulator {
    /// SIGTERM, then its exit: a clean stop (0) with a final `stopped` event; the whole log.
    fn stop(mut self) -> Vec<Value> {
        signal(self.child.id() as i32, libc::SIGTERM);
        let status = self.child.wait().unwrap();
        let log = std::fs::read_to_string(&self.log).unwrap_or_default();
        assert!(status.success(), "arm-ecat-emu on SIGTERM: {status}\n{log}");
        let ev = read_events(&self.events);
        assert_eq!(of_kind(&ev, "stopped").len(), 1, "no stopped event:\n{log}");
        ev
    }
}

impl Drop for Emulator {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn launch_hardware(w: &World, cabinet: &Path, extra: &[&str]) -> Command {
    let mut c = w.arm();
    c.args(["launch", "hardware", "--quiet", "--cabinet"])
        .arg(cabinet)
        .arg("--scenario")
        .arg(paper())
        .args(extra)
        .args(w.launch_args());
    c
}

/// The paper scenario reaches through the emulator process over the raw socket; then a
/// second run's bridge is killed (-9) mid-run, and the drives' side shows every drive's
/// SyncManager watchdog taking it out of OP and its torque to zero with the brake on within
/// `drive_watchdog_cycles` (+ the scheduling tolerance) of the last frame.
#[test]
fn over_a_veth_pair_the_paper_scenario_reaches_and_the_drives_stop_themselves_when_the_bridge_is_killed(
) {
    let pair = match VethPair::create('a') {
        Ok(p) => p,
        Err(e) => {
            eprintln!(
                "SKIPPED veth test: cannot create a veth pair (needs root or CAP_NET_ADMIN): {e}"
            );
            return;
        }
    };
    let mut w = World::new("veth");
    let cabinet = cabinet_on(&w, &pair.main);

    // 1. The paper scenario over the wire.
    let emu = match start_emulator(&w, "emu-run1", &pair.sub, &cabinet) {
        Started::Running(e) => e,
        Started::NotPermitted(msg) => {
            eprintln!("SKIPPED veth test: arm-ecat-emu cannot open its raw socket: {msg}");
            return;
        }
    };
    let out = launch_hardware(&w, &cabinet, &[]).output().unwrap();
    let msg = text(&out);
    if msg.contains("need CAP_NET_RAW") {
        eprintln!("SKIPPED veth test: the bridge cannot open its raw socket: {msg}");
        return;
    }
    let run = w.run_dirs().pop().expect("a run directory");
    let metrics: Value = serde_json::from_str(
        &std::fs::read_to_string(run.join("metrics.json"))
            .unwrap_or_else(|e| panic!("metrics.json ({e}):\n{msg}")),
    )
    .unwrap();
    assert_eq!(metrics["reached"], Value::Bool(true), "{metrics}\n{msg}");
    assert!(
        matches!(out.status.code(), Some(0) | Some(4)),
        "reached but exit {:?}:\n{msg}",
        out.status.code()
    );
    eprintln!(
        "veth run 1: reached, exit {:?}, approach {} s, steady-state max error {} rad",
        out.status.code(),
        metrics["approach_time_s"],
        metrics["steady_state_max_error_rad"]
    );
    let ev = emu.stop();
    let stopped = of_kind(&ev, "stopped")[0];
    assert!(
        u(stopped, "frames") > 5000,
        "frames reached the emulator: {stopped}"
    );
    // The bridge's own stop disabled the drives: no connection loss, no watchdog.
    for e in of_kind(&ev, "torque_off") {
        assert_eq!(
            u(e, "error_code"),
            0,
            "a drive lost the connection in run 1: {e}"
        );
    }
    assert!(
        stopped["watchdog_expiries"]
            .as_array()
            .unwrap()
            .iter()
            .all(|x| x == 0),
        "{stopped}"
    );

    // 2. kill -9 of the bridge mid-run.
    let emu = match start_emulator(&w, "emu-run2", &pair.sub, &cabinet) {
        Started::Running(e) => e,
        Started::NotPermitted(msg) => panic!("the emulator started once, then not: {msg}"),
    };
    let mut cmd = launch_hardware(&w, &cabinet, &["--no-report"]);
    cmd.stdout(Stdio::piped()).stderr(Stdio::piped());
    w.spawn(cmd);
    let bridge = w
        .wait_for_node("bridge", Duration::from_secs(120))
        .expect("the bridge's node");
    // Wait until every drive applies torque (operation enabled), then a while longer.
    let t0 = Instant::now();
    loop {
        let ev = read_events(&emu.events);
        let enabled = of_kind(&ev, "cia402")
            .iter()
            .filter(|e| e["state"] == "OperationEnabled")
            .count();
        if enabled >= 6 {
            break;
        }
        let launch = w.children_mut().last_mut().unwrap();
        if launch.try_wait().unwrap().is_some() {
            panic!(
                "run 2 ended before the drives were enabled:\n{}",
                text(&wait_output(launch))
            );
        }
        assert!(
            t0.elapsed() < Duration::from_secs(120),
            "the drives were never enabled"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let delay = 500 + arm_interfaces::clock::monotonic_ns() % 2000;
    eprintln!("killing the bridge (pid {bridge}) {delay} ms after every drive was enabled");
    std::thread::sleep(Duration::from_millis(delay));
    let t_kill = arm_interfaces::clock::monotonic_ns();
    signal(bridge, libc::SIGKILL);
    let out = wait_output(w.children_mut().last_mut().unwrap());
    let msg = text(&out);
    assert_eq!(out.status.code(), Some(3), "{msg}");
    assert!(msg.contains("'bridge'") && msg.contains("SIGKILL"), "{msg}");
    // The drives react by themselves; give them (generously) the time to, then stop.
    let t0 = Instant::now();
    while of_kind(&read_events(&emu.events), "torque_off").len() < 6
        && t0.elapsed() < Duration::from_secs(10)
    {
        std::thread::sleep(Duration::from_millis(20));
    }
    let ev = emu.stop();
    let listening = of_kind(&ev, "listening")[0];
    let wd_cycles = u(listening, "drive_watchdog_cycles") as f64;
    let cycle_s = f(listening, "cycle_s");
    let ms = |ns: u64| ns as f64 * 1e-6;
    for k in 0..6u64 {
        let off: Vec<&Value> = of_kind(&ev, "torque_off")
            .into_iter()
            .filter(|e| u(e, "drive") == k && u(e, "mono_ns") > t_kill)
            .collect();
        assert_eq!(
            off.len(),
            1,
            "drive {k}: torque off after the kill: {off:?}"
        );
        let e = off[0];
        assert_eq!(u(e, "error_code"), ERROR_CONNECTION_LOSS, "drive {k}: {e}");
        assert_eq!(e["brake_engaged"], Value::Bool(true), "drive {k}: {e}");
        assert_eq!(e["torque_actual_permille"], 0, "drive {k}: {e}");
        let last = u(e, "last_outputs_mono_ns");
        assert!(
            last <= t_kill + 5_000_000,
            "drive {k}: outputs {} ms after the kill: {e}",
            ms(last - t_kill)
        );
        let cycles = (u(e, "mono_ns") - last) as f64 * 1e-9 / cycle_s;
        eprintln!(
            "drive {k}: torque 0, brake on {cycles:.2} cycles after its last frame \
             (drive_watchdog_cycles {wd_cycles}), {:.2} ms after the kill",
            ms(u(e, "mono_ns") - t_kill)
        );
        assert!(
            cycles >= wd_cycles - 1.0 && cycles <= wd_cycles + SCHEDULING_TOLERANCE_CYCLES,
            "drive {k}: torque off {cycles:.2} cycles after the last frame, expected \
             {wd_cycles} (+ at most {SCHEDULING_TOLERANCE_CYCLES}): {e}"
        );
        // The ESC's SyncManager watchdog took it out of OP at the same time.
        let wd: Vec<&Value> = of_kind(&ev, "al_state")
            .into_iter()
            .filter(|a| {
                u(a, "drive") == k
                    && a["from"] == "OP"
                    && a["to"] == "SAFE-OP"
                    && a["error"] == true
                    && u(a, "mono_ns") > t_kill
            })
            .collect();
        assert_eq!(wd.len(), 1, "drive {k}: SM watchdog OP -> SAFE-OP: {wd:?}");
        let wd_after = (u(wd[0], "mono_ns") - last) as f64 * 1e-9 / cycle_s;
        assert!(
            wd_after <= wd_cycles + SCHEDULING_TOLERANCE_CYCLES,
            "drive {k}: SM watchdog {wd_after:.2} cycles after the last frame"
        );
    }
    let stopped = of_kind(&ev, "stopped")[0];
    for (k, code) in stopped["al_status_codes"]
        .as_array()
        .unwrap()
        .iter()
        .enumerate()
    {
        assert_eq!(code.as_u64(), Some(AL_SM_WATCHDOG), "drive {k}: {stopped}");
    }
    drop(pair);
}
