//! The watched drives without a network (no privileges): the bridge's emulated drives of the
//! veth cabinet, driven through their `Application` as the ESCs drive them, report each CiA 402
//! state, and when their outputs stop, each drive's torque zero with the brake engaged after
//! `drive_watchdog_cycles` of wall-clock time, with the connection-loss error.

use arm_bridge::cabinet::Cabinet;
use arm_bridge::emulated::RigidRotors;
use arm_bridge::transport::ethercat::{emulated_arm, emulated_subdevices};
use arm_ecat_emu::Application;
use arm_ecat_emu_process::events::Event;
use arm_ecat_emu_process::watch::{Observer, Watched};
use std::sync::{mpsc, Arc};
use std::time::{Duration, Instant};

fn veth_cabinet() -> Cabinet {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../../launch/cabinets/ethercat-veth.toml");
    Cabinet::load(&path).expect("the shipped veth cabinet")
}

#[test]
fn drives_whose_outputs_stop_take_their_torque_to_zero_and_engage_the_brake_after_the_watchdog() {
    let cabinet = veth_cabinet();
    let n = cabinet.n();
    let cycle_s = cabinet.cycle_time_s;
    let watchdog = f64::from(cabinet.watchdog.drive_watchdog_cycles);
    let rotors = RigidRotors::new(&vec![0.5; n], &vec![0.5; n], &vec![0.0; n]);
    let arm = emulated_arm(&cabinet, Box::new(rotors));
    let (tx, rx) = mpsc::channel();
    let observer = Arc::new(Observer::new(Arc::clone(&arm), n, cycle_s, tx));
    let mut drives: Vec<Watched> = emulated_subdevices(&arm, n)
        .into_iter()
        .enumerate()
        .map(|(k, (_, d))| Watched::new(k, d, Arc::clone(&observer)))
        .collect();
    for d in &mut drives {
        d.sdo_write(0x6060, 0, &[10]).expect("CST");
    }
    // The vendor default RxPDO: controlword, target torque. Enable, then hold the brake open.
    for cycle in 0..200 {
        let cw: u16 = match cycle {
            0..=9 => 0x00,
            10..=14 => 0x06,
            15..=19 => 0x07,
            _ => 0x0f,
        };
        for d in &mut drives {
            let [a, b] = cw.to_le_bytes();
            d.process_outputs(&[a, b, 0, 0]);
        }
    }
    let events: Vec<Event> = rx.try_iter().collect();
    let enabled = events
        .iter()
        .filter(|e| matches!(e, Event::Cia402 { state, .. } if state == "OperationEnabled"))
        .count();
    assert_eq!(enabled, n, "{events:?}");
    assert!(
        !events.iter().any(|e| matches!(e, Event::TorqueOff { .. })),
        "{events:?}"
    );
    // No more outputs: the line's own clock runs on (drive 0's tick, as the ESC polls it).
    let t0 = Instant::now();
    let mut last = t0;
    let mut off = Vec::new();
    while off.len() < n && t0.elapsed() < Duration::from_secs(2) {
        std::thread::sleep(Duration::from_micros(250));
        let now = Instant::now();
        for d in &mut drives {
            d.tick(now - last);
        }
        last = now;
        off.extend(
            rx.try_iter()
                .filter(|e| matches!(e, Event::TorqueOff { .. })),
        );
    }
    assert_eq!(off.len(), n, "every drive: {off:?}");
    for e in &off {
        let Event::TorqueOff {
            since_outputs_cycles,
            torque_actual_permille,
            brake_engaged,
            error_code,
            ..
        } = e
        else {
            unreachable!()
        };
        assert_eq!(*error_code, 0x8130, "{e:?}");
        assert_eq!(*torque_actual_permille, 0, "{e:?}");
        assert!(*brake_engaged, "{e:?}");
        assert!(
            *since_outputs_cycles >= watchdog - 1.0 && *since_outputs_cycles <= watchdog + 10.0,
            "{e:?}"
        );
    }
}
