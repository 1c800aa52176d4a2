//! End-to-end tests: the real `ethercrab` 0.7.1 MainDevice against emulated SubDevices,
//! attached in-process through `PduTx`/`PduRx` (and over a veth pair where CAP_NET_RAW is
//! present).

use arm_ecat_emu::executor::block_on;
use arm_ecat_emu::{al_code, runner, AlState, EmulatedSegment, EscConfig, SimpleAxis};
use ethercrab::std::ethercat_now;
use ethercrab::{
    MainDevice, MainDeviceConfig, PduStorage, RegisterAddress, SubDeviceState, Timeouts,
};
use std::future::Future;
use std::time::{Duration, Instant};

const MAX_FRAMES: usize = 16;
const MAX_PDU_DATA: usize = PduStorage::element_size(1100);
const MAX_SUBDEVICES: usize = 8;
const PDI_LEN: usize = 256;

type Storage = PduStorage<MAX_FRAMES, MAX_PDU_DATA>;

fn segment(n: u32) -> EmulatedSegment<SimpleAxis> {
    EmulatedSegment::new((0..n).map(|i| {
        let config = EscConfig {
            serial: 100 + i,
            ..EscConfig::default()
        };
        (config, SimpleAxis::new(100 + i))
    }))
}

fn maindevice_with(
    seg: EmulatedSegment<SimpleAxis>,
) -> (MainDevice<'static>, runner::EmulatorHandle<SimpleAxis>) {
    let storage: &'static Storage = Box::leak(Box::new(Storage::new()));
    let (tx, rx, pdu_loop) = storage.try_split().expect("fresh storage splits");
    let emulator = runner::spawn_in_process(seg, tx, rx).expect("emulator thread");
    let maindevice = MainDevice::new(
        pdu_loop,
        Timeouts {
            wait_loop_delay: Duration::from_micros(200),
            // What is tested is the exchange, not its timing: a shared VM stalls a thread for
            // tens of ms at times (ethercrab's defaults: 30 ms a PDU, 10 ms an EEPROM read,
            // 100 ms a mailbox echo).
            pdu: EXCHANGE_TIMEOUT,
            eeprom: EXCHANGE_TIMEOUT,
            mailbox_echo: EXCHANGE_TIMEOUT,
            ..Timeouts::default()
        },
        MainDeviceConfig {
            dc_static_sync_iterations: 100,
            ..MainDeviceConfig::default()
        },
    );
    (maindevice, emulator)
}

/// Time a PDU, an EEPROM read or a mailbox echo may take in these tests.
const EXCHANGE_TIMEOUT: Duration = Duration::from_secs(2);

/// Polls `cond` on the emulator until it holds or `timeout` passes.
fn wait_until(
    emulator: &runner::EmulatorHandle<SimpleAxis>,
    timeout: Duration,
    cond: impl Fn(&mut EmulatedSegment<SimpleAxis>) -> bool,
) -> bool {
    let deadline = Instant::now() + timeout;
    loop {
        if emulator.with_segment(&cond) {
            return true;
        }
        if Instant::now() > deadline {
            return false;
        }
        std::thread::park_timeout(Duration::from_millis(1));
    }
}

#[test]
fn ethercrab_discovers_every_emulated_subdevice_and_reads_its_eeprom() {
    let (md, emulator) = maindevice_with(segment(4));
    let md: &'static MainDevice<'static> = Box::leak(Box::new(md));
    let group = block_on(md.init_single_group::<MAX_SUBDEVICES, PDI_LEN>(ethercat_now))
        .expect("init reaches PRE-OP");
    assert_eq!(group.len(), 4);
    for (i, sd) in group.iter(md).enumerate() {
        assert_eq!(sd.name(), "ARM-EMU");
        let id = sd.identity();
        assert_eq!(id.vendor_id, EscConfig::default().vendor_id);
        assert_eq!(id.product_id, EscConfig::default().product_code);
        assert_eq!(id.serial, 100 + i as u32);
        assert_eq!(sd.configured_address(), 0x1000 + i as u16);
        assert!(sd.dc_support().any(), "the emulated ESC advertises DC");
    }
    emulator.with_segment(|s| {
        for esc in s.escs() {
            assert_eq!(esc.al_state(), AlState::PreOp);
        }
    });
}

#[test]
fn sdo_reads_and_writes_reach_the_application_in_pre_op() {
    let (md, _emulator) = maindevice_with(segment(2));
    let md: &'static MainDevice<'static> = Box::leak(Box::new(md));
    let group =
        block_on(md.init_single_group::<MAX_SUBDEVICES, PDI_LEN>(ethercat_now)).expect("init");
    block_on(async {
        let sd = group.subdevice(md, 1).expect("second SubDevice");
        assert_eq!(sd.sdo_read::<u32>(0x1018, 4).await.expect("serial"), 101);
        assert_eq!(sd.sdo_read::<u32>(0x8000, 1).await.expect("limit"), 100_000);
        sd.sdo_write(0x8000, 1, 250u32).await.expect("write limit");
        assert_eq!(sd.sdo_read::<u32>(0x8000, 1).await.expect("limit"), 250);
        // A string longer than 4 bytes comes back in a normal (non-expedited) upload.
        let name = sd
            .sdo_read::<[u8; 10]>(0x1008, 0)
            .await
            .expect("device name");
        assert_eq!(&name, b"SimpleAxis");
        let missing = sd.sdo_read::<u32>(0x5555, 0).await;
        assert!(
            matches!(missing, Err(ethercrab::error::Error::Mailbox(_))),
            "a missing object is an SDO abort, got {missing:?}"
        );
    });
}

/// The image layout ethercrab computes comes from the mapping written by SDO: with the
/// counter removed from 0x1A00 the inputs shrink to 6 bytes; OP is then reached and the working
/// counter is 3 per SubDevice (LRW: +1 read, +2 write) on every one of thousands of cycles.
#[test]
fn pdos_mapped_by_sdo_in_pre_op_are_exchanged_in_op_with_the_right_working_counter() {
    const N: u16 = 3;
    let (md, emulator) = maindevice_with(segment(u32::from(N)));
    let md: &'static MainDevice<'static> = Box::leak(Box::new(md));
    let group = block_on(async {
        let group = md
            .init_single_group::<MAX_SUBDEVICES, PDI_LEN>(ethercat_now)
            .await
            .expect("init");
        for sd in group.iter(md) {
            sd.sdo_write(0x1c13, 0, 0u8).await.expect("clear assign");
            sd.sdo_write(0x1a01, 0, 0u8).await.expect("clear 0x1A01");
            sd.sdo_write(0x1a01, 1, 0x6000_0110u32)
                .await
                .expect("status");
            sd.sdo_write(0x1a01, 2, 0x6000_0220u32)
                .await
                .expect("position");
            sd.sdo_write(0x1a01, 0, 2u8).await.expect("2 entries");
            sd.sdo_write_array(0x1c13, [0x1a01u16])
                .await
                .expect("assign 0x1A01");
            assert_eq!(
                sd.sdo_read::<u16>(0x1c13, 1).await.expect("read back"),
                0x1a01
            );
        }
        group.into_op(md).await.expect("OP")
    });
    for sd in group.iter(md) {
        assert_eq!(sd.inputs_raw().len(), 6, "status u16 + position i32");
        assert_eq!(sd.outputs_raw().len(), 6, "control u16 + velocity i32");
    }
    let velocity = 50_000i32;
    for sd in group.iter(md) {
        let mut o = sd.outputs_raw_mut();
        o[0..2].copy_from_slice(&1u16.to_le_bytes());
        o[2..6].copy_from_slice(&velocity.to_le_bytes());
    }
    let start = Instant::now();
    let cycles = 3000;
    let mut wrong_wkc = 0;
    for _ in 0..cycles {
        let r = block_on(group.tx_rx(md)).expect("cycle");
        if r.working_counter != 3 * N {
            wrong_wkc += 1;
        }
        assert!(r.all_op(), "every SubDevice stays in OP");
    }
    let elapsed = start.elapsed();
    assert_eq!(wrong_wkc, 0, "every cycle has working counter 3 N");
    // Inputs come from the integrated model: status bit 0 set, position advancing.
    let positions: Vec<i32> = group
        .iter(md)
        .map(|sd| {
            let i = sd.inputs_raw();
            assert_eq!(u16::from_le_bytes([i[0], i[1]]) & 1, 1, "axis enabled");
            i32::from_le_bytes([i[2], i[3], i[4], i[5]])
        })
        .collect();
    emulator.with_segment(|s| {
        for (esc, &p) in s.escs().iter().zip(&positions) {
            assert!(esc.stats().outputs_received >= cycles);
            let model = esc.app().position();
            assert!(p > 0, "position integrated from the velocity set-point");
            assert!((model - f64::from(p)).abs() <= f64::from(velocity) * 0.05 + 1.0);
        }
    });
    eprintln!(
        "{cycles} cycles with {N} SubDevices in {:.3} s ({:.1} µs per cycle)",
        elapsed.as_secs_f64(),
        elapsed.as_secs_f64() * 1e6 / cycles as f64
    );
}

/// With the SM watchdog set to 2 ms and read back, stopping the cycle takes every SubDevice
/// out of OP into SAFE-OP with the error flag and AL status code 0x001B, as ethercrab reads it.
#[test]
fn stopped_frames_let_the_emulated_watchdog_take_the_subdevices_out_of_op() {
    let (md, emulator) = maindevice_with(segment(2));
    let md: &'static MainDevice<'static> = Box::leak(Box::new(md));
    let group = block_on(async {
        let group = md
            .init_single_group::<MAX_SUBDEVICES, PDI_LEN>(ethercat_now)
            .await
            .expect("init");
        for sd in group.iter(md) {
            // 100 µs units with the default divider: 20 -> 2 ms.
            sd.register_write(RegisterAddress::SyncManagerWatchdog, 20u16)
                .await
                .expect("set watchdog");
            let back: u16 = sd
                .register_read(RegisterAddress::SyncManagerWatchdog)
                .await
                .expect("read back");
            assert_eq!(back, 20);
        }
        group.into_op(md).await.expect("OP")
    });
    for _ in 0..50 {
        let r = block_on(group.tx_rx(md)).expect("cycle");
        assert!(r.all_op());
    }
    emulator.with_segment(|s| {
        assert_eq!(s.esc(0).watchdog_time(), Duration::from_millis(2));
    });
    // No more frames.
    let tripped = wait_until(&emulator, Duration::from_secs(5), |s| {
        s.escs().iter().all(|e| e.al_state() == AlState::SafeOp)
    });
    assert!(tripped, "the watchdog took every SubDevice out of OP");
    emulator.with_segment(|s| {
        for esc in s.escs() {
            assert!(esc.al_error());
            assert_eq!(esc.al_status_code(), al_code::SM_WATCHDOG);
            assert!(esc.app().watchdog_tripped());
            assert!(!esc.app().enabled(), "the axis is disabled on leaving OP");
        }
    });
    // The MainDevice sees it in the next cycle's state checks and in AL status.
    let r = block_on(group.tx_rx(md)).expect("cycle");
    assert!(r
        .subdevice_states
        .iter()
        .all(|s| *s == SubDeviceState::SafeOp));
    let sd = group.subdevice(md, 0).expect("first");
    let status = block_on(sd.status());
    assert!(
        matches!(status, Err(ethercrab::error::Error::SubDevice(code)) if code == ethercrab::AlStatusCode::SyncManagerWatchdog),
        "got {status:?}"
    );
}

/// Over a veth pair with a raw socket on each end: ethercrab's own Linux TX/RX task on one end,
/// the emulator on the other. Needs CAP_NET_RAW and CAP_NET_ADMIN (to create the pair); skipped
/// with a message otherwise.
#[test]
fn veth_raw_socket_attachment_is_discovered_by_ethercrab() {
    let (a, b) = ("ecemu0", "ecemu1");
    let _ = std::process::Command::new("ip")
        .args(["link", "del", a])
        .output();
    let created = std::process::Command::new("ip")
        .args(["link", "add", a, "type", "veth", "peer", "name", b])
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false);
    if !created {
        eprintln!("SKIPPED veth test: could not create a veth pair (needs CAP_NET_ADMIN and `ip`)");
        return;
    }
    struct Cleanup(&'static str);
    impl Drop for Cleanup {
        fn drop(&mut self) {
            let _ = std::process::Command::new("ip")
                .args(["link", "del", self.0])
                .output();
        }
    }
    let _cleanup = Cleanup(a);
    for i in [a, b] {
        let _ = std::process::Command::new("ip")
            .args(["link", "set", i, "up"])
            .output();
    }
    let emulator = match runner::spawn_raw_socket(segment(2), b) {
        Ok(e) => e,
        Err(e @ runner::RawSocketOpenError::NotPermitted { .. }) => {
            eprintln!("SKIPPED veth test: {e}");
            return;
        }
        Err(e) => panic!("raw socket: {e}"),
    };
    let storage: &'static Storage = Box::leak(Box::new(Storage::new()));
    let (tx, rx, pdu_loop) = storage.try_split().expect("split");
    let task = match ethercrab::std::tx_rx_task(a, tx, rx) {
        Ok(t) => t,
        Err(e) => {
            eprintln!("SKIPPED veth test: ethercrab cannot open {a}: {e}");
            return;
        }
    };
    std::thread::spawn(move || block_on(task));
    let md: &'static MainDevice<'static> = Box::leak(Box::new(MainDevice::new(
        pdu_loop,
        Timeouts {
            wait_loop_delay: Duration::from_micros(200),
            // What is tested is the exchange, not its timing: a shared VM stalls a thread for
            // tens of ms at times (ethercrab's defaults: 30 ms a PDU, 10 ms an EEPROM read,
            // 100 ms a mailbox echo).
            pdu: EXCHANGE_TIMEOUT,
            eeprom: EXCHANGE_TIMEOUT,
            mailbox_echo: EXCHANGE_TIMEOUT,
            ..Timeouts::default()
        },
        MainDeviceConfig {
            dc_static_sync_iterations: 10,
            ..MainDeviceConfig::default()
        },
    )));
    let group = block_on(md.init_single_group::<MAX_SUBDEVICES, PDI_LEN>(ethercat_now))
        .expect("init over veth");
    assert_eq!(group.len(), 2);
    let group = block_on(group.into_op(md)).expect("OP over veth");
    for _ in 0..200 {
        let r = block_on(group.tx_rx(md)).expect("cycle over veth");
        assert_eq!(r.working_counter, 6);
    }
    emulator.with_segment(|s| assert!(s.frames_processed() > 200));
}

/// Polls `f` on this thread, answering its frames here through `serve_now` while the
/// emulator's own thread keeps polling the segment: the way the bridge's cycle thread runs.
fn serve_here<F: std::future::Future>(
    emulator: &runner::EmulatorHandle<SimpleAxis>,
    waker: &std::task::Waker,
    f: F,
) -> F::Output {
    let mut cx = std::task::Context::from_waker(waker);
    let mut f = std::pin::pin!(f);
    loop {
        if let std::task::Poll::Ready(v) = f.as_mut().poll(&mut cx) {
            return v;
        }
        if !emulator.serve_now() {
            std::thread::park_timeout(Duration::from_micros(50));
        }
    }
}

struct Unpark(std::thread::Thread);
impl std::task::Wake for Unpark {
    fn wake(self: std::sync::Arc<Self>) {
        self.0.unpark();
    }
}

/// Every frame reads the inputs as refreshed after the frame before it, also when frames are
/// answered on the MainDevice's thread and the emulator's thread polls in between: the
/// "outputs received" counter each SubDevice reports goes up by exactly one per cycle. (A
/// race between the two threads once let a frame read inputs one cycle stale: the bridge then
/// stamped an old position with a new time, a 0.66 mrad tracking spike.)
#[test]
fn every_frame_reads_the_inputs_refreshed_after_the_frame_before_it() {
    const N: u16 = 2;
    let (md, emulator) = maindevice_with(segment(u32::from(N)));
    let md: &'static MainDevice<'static> = Box::leak(Box::new(md));
    let group = block_on(async {
        let group = md
            .init_single_group::<MAX_SUBDEVICES, PDI_LEN>(ethercat_now)
            .await
            .expect("init");
        group.into_op(md).await.expect("OP")
    });
    let waker = std::task::Waker::from(std::sync::Arc::new(Unpark(std::thread::current())));
    let received = |sd: &ethercrab::SubDeviceRef<'_, _>| {
        let i = sd.inputs_raw();
        u32::from_le_bytes([i[6], i[7], i[8], i[9]])
    };
    let mut last: Vec<Option<u32>> = vec![None; usize::from(N)];
    let (mut stale, mut cycles) = (0, 0);
    let start = Instant::now();
    // Enough cycles that the emulator's thread polls in the middle of many of them.
    while cycles < 20_000 {
        let r = serve_here(&emulator, &waker, group.tx_rx(md)).expect("cycle");
        assert_eq!(r.working_counter, 3 * N, "cycle {cycles}");
        for (k, sd) in group.iter(md).enumerate() {
            let now = received(&sd);
            if let Some(before) = last[k] {
                if now != before.wrapping_add(1) {
                    stale += 1;
                    eprintln!("cycle {cycles}, SubDevice {k}: counter {before} then {now}");
                }
            }
            last[k] = Some(now);
        }
        cycles += 1;
    }
    assert_eq!(stale, 0, "frames that read stale inputs in {cycles} cycles");
    eprintln!("{cycles} cycles in {:.2} s", start.elapsed().as_secs_f64());
}

/// While a thread claims the frames, the emulator's thread leaves them to it (it would
/// otherwise answer within its 250 µs poll); dropping the claim hands them back.
#[test]
fn claimed_frames_are_answered_only_by_the_claiming_thread() {
    let (md, emulator) = maindevice_with(segment(2));
    let md: &'static MainDevice<'static> = Box::leak(Box::new(md));
    let group = block_on(async {
        let group = md
            .init_single_group::<MAX_SUBDEVICES, PDI_LEN>(ethercat_now)
            .await
            .expect("init");
        group.into_op(md).await.expect("OP")
    });
    let waker = std::task::Waker::from(std::sync::Arc::new(Unpark(std::thread::current())));
    let mut cx = std::task::Context::from_waker(&waker);
    for _ in 0..20 {
        let claim = emulator.claim();
        let mut cycle = std::pin::pin!(group.tx_rx(md));
        assert!(cycle.as_mut().poll(&mut cx).is_pending(), "frame queued");
        std::thread::sleep(Duration::from_millis(5));
        assert!(
            cycle.as_mut().poll(&mut cx).is_pending(),
            "the emulator's thread answered a claimed frame"
        );
        assert!(emulator.serve_now(), "the claiming thread answers it");
        let r = match cycle.as_mut().poll(&mut cx) {
            std::task::Poll::Ready(r) => r.expect("cycle"),
            std::task::Poll::Pending => panic!("answered, yet pending"),
        };
        assert_eq!(r.working_counter, 6);
        drop(claim);
        // Unclaimed, the emulator's thread answers on its own.
        let r = block_on(group.tx_rx(md)).expect("cycle");
        assert_eq!(r.working_counter, 6);
    }
}
