//! Tests of the EtherCAT transport: ethercrab 0.7.1 against six emulated CiA 402 drives on the
//! in-repo SubDevice emulator (in-process), the loop core and drive line on top.

use super::*;
use crate::cabinet::Cabinet;
use crate::cia402::State;
use crate::drives::{bus_setup, loop_settings, BridgeCore, DriveLine};
use crate::emulated::RigidRotors;
use arm_interfaces::{ControlLaw, FaultCode, JointCommand, OperatorCommand};
use arm_loop::{LoopCore, Phase};

const CABINET: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../launch/cabinets/ethercat-emulated.toml"
);

fn cabinet() -> Cabinet {
    Cabinet::load(CABINET).expect("the shipped EtherCAT cabinet is valid")
}

fn rotors(n: usize) -> Box<RigidRotors> {
    Box::new(RigidRotors::new(
        &vec![0.5; n],
        &vec![0.5; n],
        &vec![0.0; n],
    ))
}

/// Drive-side watchdog of the tests, cycles: 100 ms at 1 ms, so that a test thread preempted
/// on a loaded machine does not trip it (the watchdog test waits for it to trip).
const TEST_WATCHDOG_CYCLES: u32 = 100;

/// Lost cycles in a row that make a bus loss in the tests of the drive line (a real line's 3;
/// the shipped emulated cabinet allows more for its loaded host).
const TEST_BUS_LOSS_CYCLES: u32 = 3;

fn open_bus() -> (Cabinet, EthercatBus, BusInfo) {
    let mut cab = cabinet();
    cab.watchdog.drive_watchdog_cycles = TEST_WATCHDOG_CYCLES;
    let mut bus = EthercatBus::emulated(&cab, CABINET, rotors(cab.n())).expect("config");
    let info = bus.open(&bus_setup(&cab)).expect("open reaches OP");
    (cab, bus, info)
}

/// Cycles the CiA 402 enable sequence by hand (shutdown, switch on, enable operation) until
/// every drive reports operation enabled.
fn enable_by_hand(bus: &mut EthercatBus, n: usize) -> [AxisInputs; MAX_AXES] {
    let mut out = [AxisOutputs {
        controlword: 0,
        mode_of_operation: MODE_CST,
        target_torque: 0,
    }; MAX_AXES];
    let mut inp = [AxisInputs::default(); MAX_AXES];
    // Generous: on a loaded machine the emulator thread may take many cycles per transition.
    for _ in 0..5000 {
        let h = bus.exchange(&out[..n], &mut inp[..n]);
        assert!(
            h.working_counter_ok && h.all_op,
            "healthy while enabling: {h:?}"
        );
        let states: Vec<_> = inp[..n]
            .iter()
            .map(|i| State::from_statusword(i.statusword))
            .collect();
        if states.iter().all(|s| *s == Some(State::OperationEnabled)) {
            return inp;
        }
        for (o, s) in out[..n].iter_mut().zip(&states) {
            o.controlword = match s {
                Some(State::SwitchOnDisabled) => 0x06,
                Some(State::ReadyToSwitchOn) => 0x07,
                Some(State::SwitchedOn) | Some(State::OperationEnabled) => 0x0f,
                _ => 0x00,
            };
        }
    }
    panic!("drives never reached operation enabled: {inp:?}");
}

#[test]
fn six_emulated_drives_are_discovered_mapped_and_brought_to_op_in_cst() {
    let (cab, bus, info) = open_bus();
    assert_eq!(info.n_axes, 6);
    assert_eq!(bus.expected_working_counter(), Some(18), "3 per SubDevice");
    for (k, a) in info.axes.iter().enumerate() {
        assert_eq!(a.mode_of_operation, MODE_CST, "axis {k} read back CST");
        let rated = (cab.axes[k].rated_torque_nm * 1000.0).round() as u32;
        assert_eq!(a.rated_torque_mnm, rated, "axis {k} rated torque 0x6076");
        let want = cab.axes[k]
            .units()
            .torque_limit_to_permille(cab.axes[k].torque_limit_nm);
        assert_eq!(a.max_torque_permille, want, "axis {k} 0x6072");
    }
    // 100 cycles of 1 ms, read back from register 0x0420 in 100 µs units.
    assert_eq!(
        info.drive_watchdog_ns,
        u64::from(TEST_WATCHDOG_CYCLES) * 1_000_000
    );
    for (state, error, code) in bus.emulated_al_states() {
        assert_eq!((state, error, code), (arm_ecat_emu::AlState::Op, false, 0));
    }
    // The emulated drives hold the cabinet's reactions and the cycle mapping.
    let arm = bus.emulated_arm().expect("emulated").lock().expect("arm");
    for k in 0..6 {
        let d = arm.drive(k);
        let r = |i| d.read_object(i, 0).expect("object").as_i64();
        assert_eq!(r(OBJ_ABORT_CONNECTION_OPTION), 1);
        assert_eq!(r(OBJ_QUICK_STOP_OPTION), 2);
        assert_eq!(r(OBJ_FAULT_REACTION_OPTION), 0);
    }
}

/// Torque goes out and position comes back through the PDOs the bridge mapped, for thousands
/// of cycles, each with working counter 18.
#[test]
fn torque_and_position_are_exchanged_for_thousands_of_cycles_with_the_right_working_counter() {
    let (_cab, mut bus, _info) = open_bus();
    let n = 6;
    let mut inp = enable_by_hand(&mut bus, n);
    assert!(inp[..n].iter().all(|i| i.mode_display == MODE_CST));
    let start: Vec<i32> = inp[..n].iter().map(|i| i.position_actual).collect();
    let out = [AxisOutputs {
        controlword: 0x0f,
        mode_of_operation: MODE_CST,
        target_torque: 100,
    }; MAX_AXES];
    let cycles = 3000;
    let mut bad = 0;
    let t0 = Instant::now();
    for _ in 0..cycles {
        let h = bus.exchange(&out[..n], &mut inp[..n]);
        if !(h.working_counter_ok && h.all_op && !h.lost_cycle) || bus.last_working_counter() != 18
        {
            if bad == 0 {
                eprintln!(
                    "first bad cycle: {h:?}, wkc {}, ESCs {:?}",
                    bus.last_working_counter(),
                    bus.emulated_al_states()
                );
            }
            bad += 1;
        }
    }
    let elapsed = t0.elapsed();
    assert_eq!(
        bad, 0,
        "every cycle had working counter 18 and all SubDevices in OP"
    );
    for k in 0..n {
        assert_eq!(
            inp[k].torque_actual, 100,
            "axis {k} applies the commanded torque: {:?}",
            inp[k]
        );
        assert_ne!(
            inp[k].position_actual, start[k],
            "axis {k} moved under torque"
        );
        assert_eq!(
            State::from_statusword(inp[k].statusword),
            Some(State::OperationEnabled)
        );
    }
    eprintln!(
        "{cycles} EtherCAT cycles with 6 emulated drives in {:.3} s ({:.1} µs per cycle)",
        elapsed.as_secs_f64(),
        elapsed.as_secs_f64() * 1e6 / f64::from(cycles)
    );
}

/// The drive line under the loop core, enabled and running on zero torque commands.
struct Rig {
    sup: BridgeCore<EthercatBus>,
    seq: u64,
    n: usize,
}

impl Rig {
    fn enabled() -> Rig {
        let mut cab = cabinet();
        cab.watchdog.drive_watchdog_cycles = TEST_WATCHDOG_CYCLES;
        cab.watchdog.bus_loss_cycles = TEST_BUS_LOSS_CYCLES;
        let bus = EthercatBus::emulated(&cab, CABINET, rotors(cab.n())).expect("config");
        let (line, _) = DriveLine::open(bus, &cab).expect("open reaches OP");
        let n = cab.n();
        let mut rig = Rig {
            sup: LoopCore::new(line, loop_settings(&cab, None)),
            seq: 0,
            n,
        };
        rig.sup
            .operator(OperatorCommand::Enable as u32)
            .expect("enable");
        for _ in 0..2000 {
            rig.cycle(true);
            if rig.sup.phase() == Phase::Running {
                return rig;
            }
        }
        panic!("bridge never ran: {:?}", rig.sup.phase());
    }

    fn cycle(&mut self, command: bool) -> BusHealth {
        if command {
            self.seq += 1;
            let mut c = JointCommand::zeroed(self.n, ControlLaw::Pd);
            c.seq = self.seq;
            c.state_seq = self.sup.state().seq;
            let _ = self.sup.offer(&c);
        }
        self.sup.tick();
        self.sup.hardware().last_health()
    }

    fn bus(&mut self) -> &mut EthercatBus {
        self.sup.hardware_mut().transport_mut()
    }

    fn out(&self) -> &[AxisOutputs] {
        self.sup.hardware().outputs()
    }

    fn inp(&self) -> &[AxisInputs] {
        self.sup.hardware().inputs()
    }

    fn latched(&self) -> Option<(FaultCode, Option<usize>)> {
        self.sup.latched().map(|l| (l.code, l.joint))
    }

    fn all_quick_stopping_or_disabled(&self) -> bool {
        self.out()
            .iter()
            .all(|o| o.controlword & 0x04 == 0 || o.controlword & 0x0f == 0x00)
    }
}

/// Frames stop (the cable is cut): the emulated SubDevices' SM watchdog takes them out of OP
/// (SAFE-OP + error, AL status 0x001B), and the bridge sees lost cycles, quick-stops every axis
/// and latches a bus loss.
#[test]
fn stopped_frames_take_the_drives_out_of_op_and_the_bridge_quick_stops_and_latches() {
    let mut rig = Rig::enabled();
    rig.bus().set_emulated_link(false);
    let mut lost = 0;
    for _ in 0..5 {
        if rig.cycle(true).lost_cycle {
            lost += 1;
        }
    }
    assert_eq!(lost, 5, "no answer while the cable is cut");
    assert_eq!(rig.latched().map(|(c, _)| c), Some(FaultCode::BusLoss));
    assert_ne!(rig.sup.phase(), Phase::Running);
    assert!(
        rig.all_quick_stopping_or_disabled(),
        "outputs {:?}",
        rig.out()
    );
    // The drive side: every SubDevice left OP on its own watchdog.
    let deadline = Instant::now() + Duration::from_secs(5);
    while rig
        .bus()
        .emulated_al_states()
        .iter()
        .any(|s| s.0 == arm_ecat_emu::AlState::Op)
    {
        assert!(Instant::now() < deadline, "SubDevices stayed in OP");
        thread::park_timeout(Duration::from_millis(1));
    }
    for (state, error, code) in rig.bus().emulated_al_states() {
        assert_eq!(state, arm_ecat_emu::AlState::SafeOp);
        assert!(error);
        assert_eq!(code, arm_ecat_emu::al_code::SM_WATCHDOG);
    }
    // Frames flow again: the line is out of OP, the latch stays.
    rig.bus().set_emulated_link(true);
    let h = rig.cycle(true);
    assert!(!h.all_op);
    assert_eq!(rig.latched().map(|(c, _)| c), Some(FaultCode::BusLoss));
}

/// A drive fault on axis 3 (0-based): every axis quick-stops and the bridge latches
/// `DriveFault` on axis 3.
#[test]
fn a_fault_on_axis_3_quick_stops_every_axis_and_latches() {
    let mut rig = Rig::enabled();
    rig.bus()
        .emulated_arm()
        .expect("emulated")
        .lock()
        .expect("arm")
        .drive_mut(3)
        .inject_fault(crate::drive::ERROR_POWER_SECTION);
    for _ in 0..10 {
        rig.cycle(true);
    }
    assert_eq!(rig.latched(), Some((FaultCode::DriveFault, Some(3))));
    assert!(
        rig.all_quick_stopping_or_disabled(),
        "outputs {:?}",
        rig.out()
    );
    assert_eq!(rig.inp()[3].error_code, crate::drive::ERROR_POWER_SECTION);
    // The bus itself stays healthy.
    let h = rig.cycle(true);
    assert!(h.working_counter_ok && h.all_op);
}

fn with_options(options: &str) -> String {
    let text = std::fs::read_to_string(CABINET).expect("cabinet");
    let start = text.find("[transport.options]").expect("options table");
    let end = text[start..].find("\n[").map_or(text.len(), |e| start + e);
    format!(
        "{}[transport.options]\n{options}\n{}",
        &text[..start],
        &text[end..]
    )
}

fn config_error(options: &str) -> EthercatConfigError {
    let cab = Cabinet::from_toml(&with_options(options), "bad.toml").expect("cabinet syntax");
    EthercatConfig::from_cabinet(&cab, "bad.toml").expect_err("refused")
}

#[test]
fn a_pdo_layout_without_target_torque_is_refused_naming_the_field() {
    let e = config_error("rxpdo = [ { index = 0x6040, bits = 16 }, { index = 0x6060, bits = 8 } ]");
    assert_eq!(e.field, "transport.options.rxpdo");
    assert!(e.reason.contains("0x6071"), "{e}");
}

#[test]
fn a_pdo_entry_of_the_wrong_size_is_refused_naming_the_entry() {
    let e = config_error(
        "txpdo = [ { index = 0x6041, bits = 16 }, { index = 0x6061, bits = 8 }, \
         { index = 0x6064, bits = 16 }, { index = 0x606C, bits = 32 }, \
         { index = 0x6077, bits = 16 }, { index = 0x603F, bits = 16 } ]",
    );
    assert_eq!(e.field, "transport.options.txpdo[2].bits");
    assert!(e.reason.contains("32 bits, got 16"), "{e}");
}

#[test]
fn an_object_outside_the_process_image_is_refused() {
    let e = config_error(
        "rxpdo = [ { index = 0x6040, bits = 16 }, { index = 0x6060, bits = 8 }, \
         { index = 0x6071, bits = 16 }, { index = 0x607A, bits = 32 } ]",
    );
    assert_eq!(e.field, "transport.options.rxpdo[3].index");
}

#[test]
fn an_unknown_option_is_refused() {
    let e = config_error("pdo_timeout = 0.01");
    assert_eq!(e.field, "transport.options");
    assert!(e.reason.contains("pdo_timeout"), "{e}");
}

#[test]
fn a_reordered_layout_with_padding_is_accepted_and_sets_the_offsets() {
    let cab = Cabinet::from_toml(
        &with_options(
            "rxpdo = [ { index = 0x6071, bits = 16 }, { index = 0, bits = 8 }, \
             { index = 0x6060, bits = 8 }, { index = 0x6040, bits = 16 } ]",
        ),
        "t.toml",
    )
    .expect("cabinet");
    let c = EthercatConfig::from_cabinet(&cab, "t.toml").expect("valid");
    assert_eq!(
        (
            c.rx.target_torque,
            c.rx.mode_of_operation,
            c.rx.controlword,
            c.rx.len
        ),
        (0, 3, 4, 6)
    );
}

#[test]
fn without_cap_net_raw_the_error_says_how_to_grant_it() {
    let e = interface_error("enp3s0", &std::io::Error::from_raw_os_error(1));
    let text = e.to_string();
    assert!(text.contains("enp3s0"), "{text}");
    assert!(
        text.contains("setcap cap_net_raw,cap_net_admin+ep"),
        "{text}"
    );
    assert!(text.contains("AmbientCapabilities"), "{text}");
}

#[test]
fn a_missing_network_interface_is_an_interface_error() {
    let text = cabinet_text_for_nic("rbf-no-such-nic0");
    let cab = Cabinet::from_toml(&text, "nic.toml").expect("cabinet");
    let mut bus = EthercatBus::new(&cab, "nic.toml").expect("config");
    let e = bus.open(&bus_setup(&cab)).expect_err("no such NIC");
    assert!(
        matches!(&e, TransportOpenError::Interface { interface, .. } if interface == "rbf-no-such-nic0"),
        "{e}"
    );
}

fn cabinet_text_for_nic(nic: &str) -> String {
    let text = with_options("");
    let start = text.find("interface = ").expect("interface key");
    let end = start + text[start..].find('\n').expect("line end");
    format!("{}interface = \"{nic}\"{}", &text[..start], &text[end..])
}

#[test]
fn from_cabinet_builds_the_emulated_line_when_the_options_ask_for_it() {
    let cab = cabinet();
    let bus = EthercatBus::from_cabinet(&cab, CABINET, || Ok(rotors(6) as Box<dyn Mechanics>))
        .expect("emulated bus");
    assert_eq!(bus.config().emulator, Some(EmulatorAttachment::InProcess));
    assert_eq!(bus.period_ns(), 1_000_000);
    let text = with_options("rxpdo = [ { index = 0x6040, bits = 16 } ]");
    let bad = Cabinet::from_toml(&text, "bad.toml").expect("syntax");
    let e = EthercatBus::from_cabinet(&bad, "bad.toml", || Ok(rotors(6) as Box<dyn Mechanics>))
        .err()
        .expect("refused");
    assert!(e.to_string().contains("transport.options.rxpdo"), "{e}");
}

/// Without distributed clocks the line runs SM2-synchronous (plain LRW, no FRMW), with the
/// default PDO layout, and shuts down through SAFE-OP and PRE-OP to INIT.
#[test]
fn without_distributed_clocks_the_line_cycles_sm_synchronous_and_shuts_down() {
    let text = with_options("emulator = \"in-process\"\ndistributed_clocks = false");
    let mut cab = Cabinet::from_toml(&text, "nodc.toml").expect("cabinet");
    cab.watchdog.drive_watchdog_cycles = TEST_WATCHDOG_CYCLES;
    let mut bus = EthercatBus::emulated(&cab, "nodc.toml", rotors(6)).expect("config");
    bus.open(&bus_setup(&cab)).expect("open");
    let out = [AxisOutputs {
        controlword: 0,
        mode_of_operation: MODE_CST,
        target_torque: 0,
    }; MAX_AXES];
    let mut inp = [AxisInputs::default(); MAX_AXES];
    for _ in 0..200 {
        let h = bus.exchange(&out[..6], &mut inp[..6]);
        assert!(h.working_counter_ok && h.all_op, "{h:?}");
    }
    assert_eq!(bus.last_working_counter(), 18);
    assert!(inp[..6].iter().all(|i| i.mode_display == MODE_CST));
    let drive_cycles = bus
        .emulated_arm()
        .expect("emulated")
        .lock()
        .expect("arm")
        .cycles();
    assert!(
        drive_cycles >= 200,
        "the drives ran one cycle per frame ({drive_cycles})"
    );
    bus.shutdown().expect("SAFE-OP, PRE-OP, INIT");
    let h = bus.exchange(&out[..6], &mut inp[..6]);
    assert!(h.lost_cycle, "no exchange after shutdown");
}

/// A cable pulled between drives 3 and 4: frames still come back, but with working counter 12
/// instead of 18. Each such cycle is lost (inputs kept), and after `bus_loss_cycles` of them
/// the bridge quick-stops every axis and latches a bus loss.
#[test]
fn a_wrong_working_counter_is_a_lost_cycle_and_three_in_a_row_latch_a_bus_loss() {
    let mut rig = Rig::enabled();
    let before = rig.inp().to_vec();
    rig.bus().break_emulated_line_after(Some(4));
    let h = rig.cycle(true);
    assert!(!h.working_counter_ok && h.lost_cycle, "{h:?}");
    assert_eq!(rig.bus().last_working_counter(), 12);
    assert_eq!(rig.inp()[5], before[5], "inputs of a lost cycle are kept");
    assert_eq!(rig.latched(), None, "one lost cycle is not yet a bus loss");
    rig.cycle(true);
    rig.cycle(true);
    assert_eq!(rig.latched().map(|(c, _)| c), Some(FaultCode::BusLoss));
    // The next cycle's outputs carry the reaction.
    rig.cycle(true);
    assert!(
        rig.all_quick_stopping_or_disabled(),
        "outputs {:?}",
        rig.out()
    );
}

/// The emulator swallows frames (an injected loss): each lost frame times out within
/// `pdu_timeout_s` (≤ the cycle) and is a lost cycle with the inputs kept, SubDevices still
/// counted in OP; `bus_loss_cycles - 1` of them in a row are not a bus loss, `bus_loss_cycles`
/// are.
#[test]
fn lost_frames_are_lost_cycles_and_only_bus_loss_cycles_in_a_row_latch_a_bus_loss() {
    let mut rig = Rig::enabled();
    let limit = TEST_BUS_LOSS_CYCLES;
    let before = rig.inp().to_vec();
    rig.bus().drop_emulated_frames(limit - 1);
    for k in 0..limit - 1 {
        let t0 = Instant::now();
        let h = rig.cycle(true);
        let waited = t0.elapsed();
        assert!(h.lost_cycle && h.all_op, "frame {k}: {h:?}");
        assert_eq!(rig.inp(), &before[..], "inputs of a lost cycle are kept");
        // The cycle gave up after pdu_timeout_s (1 ms), not ethercrab's start-up timeout.
        assert!(waited < Duration::from_millis(50), "waited {waited:?}");
    }
    assert_eq!(
        rig.latched(),
        None,
        "{} lost frames are no bus loss",
        limit - 1
    );
    // Frames come back: the line runs on.
    for _ in 0..20 {
        assert!(rig.cycle(true).is_ok() || rig.bus().last_working_counter() == 18);
    }
    assert_eq!(rig.latched(), None);
    assert_eq!(rig.sup.phase(), Phase::Running);
    rig.bus().drop_emulated_frames(limit);
    for _ in 0..limit {
        rig.cycle(true);
    }
    assert_eq!(rig.latched().map(|(c, _)| c), Some(FaultCode::BusLoss));
}

#[test]
fn a_pdu_timeout_longer_than_the_cycle_is_refused_naming_the_field() {
    let e = config_error("emulator = \"in-process\"\npdu_timeout_s = 0.1");
    assert_eq!(e.field, "transport.options.pdu_timeout_s");
    assert!(
        e.reason.contains("0.001") && e.reason.contains("0.1"),
        "{e}"
    );
    let ok = Cabinet::from_toml(&with_options("emulator = \"in-process\""), "t").unwrap();
    let c = EthercatConfig::from_cabinet(&ok, "t").unwrap();
    assert_eq!(c.pdu_timeout_s, 0.001, "default: the cycle time");
}

fn mismatch_of(edit: impl Fn(&mut String)) -> TransportOpenError {
    let mut text = std::fs::read_to_string(CABINET).expect("cabinet");
    edit(&mut text);
    let cab = Cabinet::from_toml(&text, "mismatch.toml").expect("cabinet");
    let bus = EthercatBus::emulated(&cab, CABINET, rotors(cab.n())).expect("config");
    match DriveLine::open(bus, &cab) {
        Ok(_) => panic!("a mismatching drive was opened"),
        Err(e) => e,
    }
}

/// Over CoE SDO: the emulated drive of j3 has a rated torque (0x6076) of 1.0 N·m, the cabinet
/// file says 0.8323; the bridge reads it back and refuses, naming axis, object and values.
#[test]
fn a_rated_torque_read_back_over_sdo_that_differs_from_the_cabinet_is_refused() {
    let e = mismatch_of(|t| {
        *t = t.replace(
            "rated_torque_nm = 0.8323",
            "rated_torque_nm = 0.8323\nemulated_rated_torque_nm = 1.0",
        )
    });
    match &e {
        TransportOpenError::Mismatch {
            axis,
            index,
            expected,
            read,
            ..
        } => assert_eq!(
            (*axis, *index, *expected, *read),
            (2, OBJ_RATED_TORQUE, 832, 1000)
        ),
        other => panic!("expected a 0x6076 mismatch, got {other}"),
    }
    assert!(e.to_string().contains("axis 2 (j3)"), "{e}");
}

/// Over CoE SDO: the emulated drive of j6 clamps 0x6072 at 1000 ‰, below the 2000 ‰ the
/// cabinet's 21.3 N·m ask for: the read-back differs and the bridge refuses.
#[test]
fn a_max_torque_read_back_over_sdo_below_the_cabinet_limit_is_refused() {
    let e = mismatch_of(|t| {
        *t = t.replace(
            "rated_torque_nm = 0.1389",
            "rated_torque_nm = 0.1389\nemulated_max_torque_permille = 1000",
        )
    });
    match e {
        TransportOpenError::Mismatch {
            axis, index, read, ..
        } => assert_eq!((axis, index, read), (5, OBJ_MAX_TORQUE, 1000)),
        other => panic!("expected a 0x6072 mismatch, got {other}"),
    }
}

/// On the in-process emulator a state is stamped with the emulated arm's clock (one period per
/// answered frame), however late the cycle thread runs; a lost frame's stale inputs keep the
/// stamp of their sample.
#[test]
fn states_are_stamped_on_the_emulated_arms_clock_and_a_lost_frame_keeps_its_stamp() {
    let mut rig = Rig::enabled();
    let mut stamps = vec![];
    for k in 0..5u64 {
        std::thread::sleep(Duration::from_micros(1000 + 300 * k));
        let h = rig.cycle(true);
        assert!(h.working_counter_ok, "cycle {k}: {h:?}");
        stamps.push(rig.sup.state().stamp_ns);
    }
    for w in stamps.windows(2) {
        assert_eq!(w[1] - w[0], 1_000_000, "{stamps:?}");
    }
    rig.bus().drop_emulated_frames(1);
    let h = rig.cycle(true);
    assert!(h.lost_cycle, "{h:?}");
    assert_eq!(
        rig.sup.state().stamp_ns,
        stamps[4],
        "the stale sample's stamp"
    );
    let h = rig.cycle(true);
    assert!(h.working_counter_ok, "{h:?}");
    // The lost frame's outputs never arrived, so the arm did not step on it.
    assert_eq!(rig.sup.state().stamp_ns, stamps[4] + 1_000_000);
}
