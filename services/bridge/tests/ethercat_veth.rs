//! The EtherCAT transport on a real wire: the bridge's `EthercatBus` on one end of a veth pair
//! (its own TX/RX thread on a raw socket), the SubDevice emulator with the cabinet's emulated
//! drives on the other. An answer that comes back after the cycle gave its frame up is dropped
//! and counted, and the line goes on; ethercrab's own `tx_rx_task` ended at such an answer and
//! the line stayed silent from then on.
//!
//! Needs root, or CAP_NET_ADMIN and CAP_NET_RAW: prints `SKIPPED veth test: <reason>` and passes
//! otherwise.

use arm_bridge::cabinet::Cabinet;
use arm_bridge::drives::bus_setup;
use arm_bridge::emulated::RigidRotors;
use arm_bridge::transport::ethercat::{emulated_arm, emulated_subdevices, EthercatBus};
use arm_bridge::transport::{AxisInputs, AxisOutputs, Transport, MODE_CST};
use arm_ecat_emu::runner::{self, RawSocketOpenError};
use arm_ecat_emu::EmulatedSegment;
use std::process::Command;
use std::sync::atomic::Ordering;
use std::time::Duration;

fn ip(args: &[&str]) -> Result<(), String> {
    let out = Command::new("ip")
        .args(args)
        .output()
        .map_err(|e| format!("`ip` not runnable: {e}"))?;
    if out.status.success() {
        Ok(())
    } else {
        Err(format!(
            "`ip {}`: {}",
            args.join(" "),
            String::from_utf8_lossy(&out.stderr).trim()
        ))
    }
}

/// A veth pair named after this process, deleted when dropped.
struct VethPair(String, String);

impl VethPair {
    fn create() -> Result<Self, String> {
        let base = format!("rbb{}", std::process::id() % 1_000_000);
        let pair = VethPair(format!("{base}m"), format!("{base}s"));
        let _ = ip(&["link", "del", &pair.0]);
        ip(&[
            "link", "add", &pair.0, "type", "veth", "peer", "name", &pair.1,
        ])?;
        ip(&["link", "set", &pair.0, "up"])?;
        ip(&["link", "set", &pair.1, "up"])?;
        Ok(pair)
    }
}

impl Drop for VethPair {
    fn drop(&mut self) {
        let _ = ip(&["link", "del", &self.0]);
    }
}

/// Exchanges `cycles` cycles of safe outputs, one a millisecond; returns the healthy ones.
fn exchange(bus: &mut EthercatBus, n: usize, cycles: usize) -> usize {
    let out = vec![
        AxisOutputs {
            controlword: 0,
            mode_of_operation: MODE_CST,
            target_torque: 0,
        };
        n
    ];
    let mut inputs = vec![AxisInputs::default(); n];
    (0..cycles)
        .filter(|_| {
            std::thread::sleep(Duration::from_millis(1));
            bus.exchange(&out, &mut inputs).working_counter_ok
        })
        .count()
}

#[test]
fn a_late_answer_on_a_veth_pair_is_dropped_and_the_line_goes_on() {
    let pair = match VethPair::create() {
        Ok(p) => p,
        Err(e) => {
            eprintln!("SKIPPED veth test: cannot create a veth pair (needs CAP_NET_ADMIN): {e}");
            return;
        }
    };
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../launch/cabinets/ethercat-veth.toml");
    let mut cabinet = Cabinet::load(&path).expect("the shipped veth cabinet");
    cabinet.transport.interface = Some(pair.0.clone());
    let n = cabinet.n();
    let rotors = RigidRotors::new(&vec![0.5; n], &vec![0.5; n], &vec![0.0; n]);
    let arm = emulated_arm(&cabinet, Box::new(rotors));
    let segment = EmulatedSegment::new(emulated_subdevices(&arm, n));
    let emulator = match runner::spawn_raw_socket(segment, &pair.1) {
        Ok(e) => e,
        Err(e @ RawSocketOpenError::NotPermitted { .. }) => {
            eprintln!("SKIPPED veth test: {e}");
            return;
        }
        Err(e) => panic!("emulator: {e}"),
    };
    let mut bus = EthercatBus::new(&cabinet, "ethercat-veth.toml").expect("cabinet");
    let info = bus
        .open(&bus_setup(&cabinet))
        .expect("the line in OP over veth");
    assert_eq!(info.n_axes, n);
    let before = exchange(&mut bus, n, 100);
    assert!(before >= 90, "{before} of 100 cycles healthy before");
    let refused = |bus: &EthercatBus| {
        bus.txrx_counters()
            .expect("on a NIC")
            .refused_frames
            .load(Ordering::Relaxed)
    };
    let refused_before = refused(&bus);
    // The emulator is held for 20 ms: the cyclic frame is given up after pdu_timeout_s (1 ms),
    // and its answer comes later.
    std::thread::scope(|s| {
        s.spawn(|| {
            emulator.with_segment(|_| std::thread::sleep(Duration::from_millis(20)));
        });
        std::thread::sleep(Duration::from_millis(2));
        exchange(&mut bus, n, 5);
    });
    let after = exchange(&mut bus, n, 200);
    eprintln!(
        "healthy cycles: {before} of 100 before, {after} of 200 after; late answers dropped: {}",
        refused(&bus) - refused_before
    );
    assert!(
        refused(&bus) > refused_before,
        "no late answer was seen (refused {} before, {} after)",
        refused_before,
        refused(&bus)
    );
    assert!(
        after >= 180,
        "{after} of 200 cycles healthy after the late answer"
    );
    bus.shutdown().expect("the line shuts down");
    emulator.stop();
    drop(pair);
}
