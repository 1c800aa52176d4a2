//! The drive line under the shared loop core, in a closed loop with two emulated drives on
//! rigid rotors: start disabled, enable, the watchdog stages, latches, reset, e-stop, drive and
//! bus faults, soft limits, stop.
//! (Over 600 lines: one rig and every reaction of the line, each a short test.)

use super::*;
use crate::cabinet::tests::TWO_AXES;
use crate::emulated::{EmulatedBus, InjectedFault, RigidRotors};
use arm_interfaces::{ControlLaw, JointCommand, OperatorCommand, StatusBits};
use arm_loop::{CommandRejectError, OperatorRequestError, Phase, WatchdogStage};

/// The loop core and drive line in a closed loop with two emulated drives on rigid rotors.
struct Rig {
    sut: BridgeCore<EmulatedBus>,
    cmd_seq: u64,
}

impl Rig {
    fn new() -> Rig {
        Rig::with(TWO_AXES)
    }

    fn with(text: &str) -> Rig {
        let cabinet = Cabinet::from_toml(text, "test").unwrap();
        let rotors = RigidRotors::new(&[1.0, 0.5], &[1.0, 1.0], &[0.0, 0.0]);
        let bus = EmulatedBus::from_cabinet(&cabinet, Box::new(rotors));
        let (line, _) = DriveLine::open(bus, &cabinet).unwrap();
        Rig {
            sut: LoopCore::new(line, loop_settings(&cabinet, None)),
            cmd_seq: 0,
        }
    }

    /// One cycle; `tau` = a command answering the latest state, or none this cycle.
    fn cycle(&mut self, tau: Option<[f64; 2]>) -> Option<Result<(), CommandRejectError>> {
        let r = tau.map(|t| {
            self.cmd_seq += 1;
            let mut c = JointCommand::zeroed(2, ControlLaw::Pd);
            c.seq = self.cmd_seq;
            c.state_seq = self.sut.state().seq;
            c.tau[..2].copy_from_slice(&t);
            self.sut.offer(&c)
        });
        self.sut.tick();
        r
    }

    fn run(&mut self, cycles: usize, tau: Option<[f64; 2]>) {
        for _ in 0..cycles {
            self.cycle(tau);
        }
    }

    fn enable(&mut self) {
        self.sut.operator(OperatorCommand::Enable as u32).unwrap();
        for _ in 0..400 {
            self.cycle(Some([0.0, 0.0]));
            if self.sut.phase() == Phase::Running {
                return;
            }
        }
        panic!("never enabled: {:?}", self.sut.phase());
    }

    fn bits(&self) -> StatusBits {
        self.sut.state().status_bits()
    }

    fn bus(&self) -> &EmulatedBus {
        self.sut.hardware().transport()
    }

    fn inject(&mut self, fault: InjectedFault) {
        self.sut.hardware_mut().transport_mut().inject(fault);
    }

    fn out(&self) -> &[AxisOutputs] {
        self.sut.hardware().outputs()
    }

    fn axis_states(&self) -> &[State] {
        self.sut.hardware().axis_states()
    }

    /// The latched fault as (code, 0-based joint).
    fn latched(&self) -> Option<(FaultCode, Option<usize>)> {
        self.sut.latched().map(|l| (l.code, l.joint))
    }
}

#[test]
fn the_bridge_starts_disabled_and_holding() {
    let mut rig = Rig::new();
    rig.run(50, Some([1.0, 1.0]));
    assert_eq!(rig.sut.phase(), Phase::Disabled);
    assert!(rig.bits().has(StatusBits::HOLDING));
    assert!(!rig.bits().has(StatusBits::ENABLED));
    assert_eq!(rig.sut.state().fault(), Some(FaultCode::NotEnabled));
    assert!(rig.out().iter().all(|o| o.target_torque == 0));
    assert!(!rig.bus().drive(0).brake_open());
}

#[test]
fn enable_brings_every_drive_to_operation_enabled_with_zero_torque_until_the_brake_delay() {
    let mut rig = Rig::new();
    rig.sut.operator(OperatorCommand::Enable as u32).unwrap();
    let mut first_oe = None;
    let mut first_torque = None;
    for k in 0..400 {
        rig.cycle(Some([20.0, -10.0]));
        if first_oe.is_none()
            && rig
                .axis_states()
                .iter()
                .all(|s| *s == State::OperationEnabled)
        {
            first_oe = Some(k);
        }
        if first_torque.is_none() && rig.out().iter().any(|o| o.target_torque != 0) {
            first_torque = Some(k);
        }
        if rig.sut.phase() == Phase::Running {
            break;
        }
    }
    assert_eq!(rig.sut.phase(), Phase::Running);
    let (oe, tq) = (first_oe.unwrap(), first_torque.unwrap());
    // brake_release_s = 0.01 at 1 ms cycles: at least 10 cycles of zero torque.
    assert!(tq >= oe + 10, "torque at cycle {tq}, enabled at {oe}");
    assert!(rig.bits().has(StatusBits::ENABLED));
    assert!(rig.bus().drive(1).brake_open());
    // Fully ramped in: the target torque is applied.
    rig.run(5, Some([20.0, -10.0]));
    assert!((rig.sut.applied_torque()[0] - 20.0).abs() < 1e-9);
}

#[test]
fn up_to_two_missed_cycles_reuse_the_last_torque() {
    let mut rig = Rig::new();
    rig.enable();
    rig.run(20, Some([5.0, 2.0]));
    rig.cycle(None);
    assert_eq!(rig.sut.stage(), WatchdogStage::Reuse);
    rig.cycle(None);
    assert_eq!(rig.sut.stage(), WatchdogStage::Reuse);
    assert_eq!(rig.sut.applied_torque(), &[5.0, 2.0]);
    assert!(rig.bits().has(StatusBits::COMMAND_STALE));
    assert!(!rig.bits().has(StatusBits::HOLDING));
    // The third missed cycle holds.
    rig.cycle(None);
    assert_eq!(rig.sut.stage(), WatchdogStage::Hold);
    assert!(rig.bits().has(StatusBits::HOLDING));
    assert_eq!(rig.sut.state().fault(), Some(FaultCode::CommandTimeout));
    assert!(rig.latched().is_none(), "hold is not latched");
    assert_eq!(rig.sut.state().stale_ticks, 3);
}

#[test]
fn commands_resuming_within_the_hold_time_resume_control() {
    let mut rig = Rig::new();
    rig.enable();
    rig.run(10, None);
    assert_eq!(rig.sut.stage(), WatchdogStage::Hold);
    rig.run(3, Some([1.0, 1.0]));
    assert_eq!(rig.sut.stage(), WatchdogStage::Fresh);
    assert!(!rig.bits().has(StatusBits::HOLDING));
}

#[test]
fn past_the_hold_time_the_bridge_quick_stops_disables_and_latches() {
    let mut rig = Rig::new();
    rig.enable();
    // hold_s = 0.020 at 1 ms: cycle 20 still holds, cycle 21 times out.
    rig.run(20, None);
    assert_eq!(rig.sut.stage(), WatchdogStage::Hold);
    assert!(rig.latched().is_none());
    rig.cycle(None);
    assert_eq!(rig.latched(), Some((FaultCode::CommandTimeout, None)));
    assert!(rig
        .out()
        .iter()
        .all(|o| o.controlword == 0x02 && o.target_torque == 0));
    rig.run(600, Some([0.0, 0.0]));
    assert_eq!(rig.sut.phase(), Phase::Disabled);
    assert!(rig
        .axis_states()
        .iter()
        .all(|s| *s == State::SwitchOnDisabled));
    assert!(!rig.bus().drive(0).brake_open() && !rig.bus().drive(1).brake_open());
    assert!(rig.bits().has(StatusBits::FAULT | StatusBits::HOLDING));
    // Latched: enable is refused until a reset.
    assert_eq!(
        rig.sut.operator(OperatorCommand::Enable as u32),
        Err(OperatorRequestError::FaultLatched(
            FaultCode::CommandTimeout
        ))
    );
    rig.sut.operator(OperatorCommand::Reset as u32).unwrap();
    rig.run(3, None);
    assert!(rig.latched().is_none());
    rig.enable();
}

#[test]
fn reset_is_refused_while_torque_is_commanded() {
    let mut rig = Rig::new();
    rig.enable();
    rig.run(25, None);
    rig.run(600, Some([3.0, 0.0]));
    assert_eq!(rig.sut.phase(), Phase::Disabled);
    assert_eq!(
        rig.sut.operator(OperatorCommand::Reset as u32),
        Err(OperatorRequestError::TorqueCommanded)
    );
    rig.run(2, Some([0.0, 0.0]));
    assert_eq!(rig.sut.operator(OperatorCommand::Reset as u32), Ok(()));
}

#[test]
fn nan_and_over_limit_commands_are_rejected_and_never_reach_the_drives() {
    let mut rig = Rig::new();
    rig.enable();
    rig.run(10, Some([4.0, 1.0]));
    let r = rig.cycle(Some([f64::NAN, 1.0]));
    assert_eq!(r, Some(Err(CommandRejectError::NotFinite { joint: 0 })));
    assert_eq!(
        rig.sut.applied_torque(),
        &[4.0, 1.0],
        "the last good torque is reused"
    );
    let r = rig.cycle(Some([4.0, 31.0]));
    assert!(matches!(
        r,
        Some(Err(CommandRejectError::OverLimit { joint: 1, .. }))
    ));
    assert_eq!(rig.sut.state().commands_rejected, 2);
    assert!(rig.out()[1].target_torque.abs() < 1000);
}

#[test]
fn the_slew_limit_bounds_the_torque_step_per_cycle() {
    let mut rig = Rig::new();
    rig.enable();
    rig.run(5, Some([0.0, 0.0]));
    rig.cycle(Some([50.0, 0.0]));
    assert_eq!(rig.sut.applied_torque()[0], 10.0);
    rig.cycle(Some([50.0, 0.0]));
    assert_eq!(rig.sut.applied_torque()[0], 20.0);
}

#[test]
fn sequence_gaps_are_counted_and_published() {
    let mut rig = Rig::new();
    rig.enable();
    rig.run(3, Some([0.0, 0.0]));
    rig.cmd_seq += 4; // four commands lost on the way
    rig.run(3, Some([0.0, 0.0]));
    rig.cmd_seq += 1;
    rig.cycle(Some([0.0, 0.0]));
    assert_eq!(rig.sut.state().sequence_gaps, 5);
}

#[test]
fn estop_quick_stops_latches_and_release_restarts_nothing() {
    let mut rig = Rig::new();
    rig.enable();
    rig.run(10, Some([2.0, 1.0]));
    rig.sut
        .operator(OperatorCommand::EStopEngage as u32)
        .unwrap();
    rig.cycle(Some([2.0, 1.0]));
    assert!(rig.out().iter().all(|o| o.controlword == 0x02));
    assert!(rig.bits().has(StatusBits::ESTOP | StatusBits::FAULT));
    rig.run(600, Some([0.0, 0.0]));
    assert_eq!(rig.sut.phase(), Phase::Disabled);
    assert_eq!(
        rig.sut.operator(OperatorCommand::Reset as u32),
        Err(OperatorRequestError::EStopEngaged)
    );
    rig.sut
        .operator(OperatorCommand::EStopRelease as u32)
        .unwrap();
    rig.run(50, Some([0.0, 0.0]));
    assert_eq!(rig.sut.phase(), Phase::Disabled, "release restarts nothing");
    assert_eq!(rig.latched(), Some((FaultCode::EStop, None)));
    assert!(!rig.bits().has(StatusBits::ESTOP));
    rig.sut.operator(OperatorCommand::Reset as u32).unwrap();
    rig.run(3, Some([0.0, 0.0]));
    assert_eq!(rig.sut.phase(), Phase::Disabled, "reset does not enable");
    rig.enable();
}

#[test]
fn a_drive_fault_on_one_axis_stops_every_axis_and_latches() {
    let mut rig = Rig::new();
    rig.enable();
    rig.run(10, Some([2.0, 1.0]));
    rig.inject(InjectedFault::DriveFault {
        axis: 1,
        error_code: 0x5400,
    });
    rig.run(3, Some([2.0, 1.0]));
    assert_eq!(rig.latched(), Some((FaultCode::DriveFault, Some(1))));
    assert_eq!(rig.sut.state().fault_axis, 1);
    assert!(rig.out().iter().all(|o| o.target_torque == 0));
    rig.run(600, Some([0.0, 0.0]));
    assert_eq!(rig.sut.phase(), Phase::Disabled);
    assert_eq!(rig.bus().drive(0).state(), State::SwitchOnDisabled);
    assert_eq!(rig.bus().drive(1).state(), State::Fault);
    // The reset clears the latch and the drive's fault on the rising edge of bit 7.
    rig.sut.operator(OperatorCommand::Reset as u32).unwrap();
    rig.run(5, Some([0.0, 0.0]));
    assert_eq!(rig.bus().drive(1).state(), State::SwitchOnDisabled);
    rig.enable();
}

#[test]
fn two_lost_cycles_are_stale_feedback_and_three_are_a_bus_loss() {
    let mut rig = Rig::new();
    rig.enable();
    rig.run(5, Some([0.0, 0.0]));
    rig.inject(InjectedFault::Drop { cycles: 2 });
    rig.run(5, Some([0.0, 0.0]));
    assert!(rig.latched().is_none());
    assert_eq!(rig.sut.hardware().bus_counters().lost_cycles, 2);
    assert_eq!(rig.sut.counters().stale_feedback, 2);
    rig.inject(InjectedFault::Drop { cycles: 3 });
    rig.run(3, Some([0.0, 0.0]));
    assert_eq!(rig.latched(), Some((FaultCode::BusLoss, None)));
}

#[test]
fn a_bus_loss_latches_and_the_drives_protect_themselves() {
    let mut rig = Rig::new();
    rig.enable();
    rig.run(5, Some([1.0, 1.0]));
    rig.inject(InjectedFault::BusLoss);
    rig.run(20, Some([1.0, 1.0]));
    assert_eq!(rig.latched(), Some((FaultCode::BusLoss, None)));
    // The drives' own watchdogs took them out of operation, brakes closed.
    assert!(rig.bus().drive(0).state().is_fault());
    assert!(!rig.bus().drive(0).brake_open());
}

#[test]
fn late_cycles_are_counted_as_stale_feedback_without_a_fault() {
    let mut rig = Rig::new();
    rig.enable();
    rig.inject(InjectedFault::Late { cycles: 3 });
    rig.run(5, Some([0.0, 0.0]));
    assert_eq!(rig.sut.hardware().bus_counters().late_cycles, 3);
    assert!(rig.latched().is_none());
}

#[test]
fn an_encoder_glitch_is_rejected_and_latches_a_feedback_fault() {
    let mut rig = Rig::new();
    rig.enable();
    rig.run(5, Some([0.0, 0.0]));
    let q_before = rig.sut.state().q[0];
    rig.inject(InjectedFault::EncoderGlitch {
        axis: 0,
        counts: 200_000,
    });
    rig.run(2, Some([0.0, 0.0]));
    assert_eq!(rig.latched(), Some((FaultCode::FeedbackFault, Some(0))));
    assert!(
        (rig.sut.state().q[0] - q_before).abs() < 0.01,
        "the jump is not published"
    );
}

#[test]
fn over_speed_quick_stops_and_latches() {
    let mut rig = Rig::new();
    rig.enable();
    // 30 N·m on a 0.5 kg·m² rotor reaches 4 rad/s in well under a second.
    for _ in 0..2000 {
        rig.cycle(Some([0.0, 29.0]));
        if rig.latched().is_some() {
            break;
        }
    }
    assert_eq!(rig.latched(), Some((FaultCode::OverSpeed, Some(1))));
    rig.run(600, Some([0.0, 0.0]));
    assert_eq!(rig.sut.phase(), Phase::Disabled);
}

#[test]
fn outside_a_soft_limit_only_torque_back_toward_the_range_passes() {
    let text = TWO_AXES.replace("position_max_rad = 2.5", "position_max_rad = 0.01");
    let mut rig = Rig::with(&text);
    rig.enable();
    for _ in 0..2000 {
        rig.cycle(Some([2.0, 0.0]));
        if rig.sut.state().q[0] > 0.01 {
            break;
        }
    }
    rig.cycle(Some([2.0, 0.0]));
    assert!(rig.bits().has(StatusBits::AT_LIMIT));
    assert_eq!(rig.sut.applied_torque()[0], 0.0, "outward torque blocked");
    rig.cycle(Some([-2.0, 0.0]));
    assert_eq!(rig.sut.applied_torque()[0], -2.0, "inward torque passes");
}

#[test]
fn an_enable_that_times_out_goes_back_to_disabled_without_latching() {
    // Drives that stay in switch-on disabled whatever they are told (no bus: synthetic
    // inputs), so the sequence never passes "shutdown"; enable.timeout_s = 0.5 s.
    let cabinet = Cabinet::from_toml(TWO_AXES, "test").unwrap();
    let (line, _) = DriveLine::open(Stuck, &cabinet).unwrap();
    let mut sut = LoopCore::new(line, loop_settings(&cabinet, None));
    sut.operator(OperatorCommand::Enable as u32).unwrap();
    let mut k = 0u64;
    while sut.phase() == Phase::Enabling {
        k += 1;
        sut.tick();
        assert!(k < 5000, "never timed out");
        if sut.phase() == Phase::Enabling {
            assert!(sut
                .hardware()
                .outputs()
                .iter()
                .all(|o| o.target_torque == 0));
        }
    }
    assert!(
        k >= 500,
        "timed out after {k} cycles, before enable.timeout_s"
    );
    for _ in 0..5 {
        sut.tick();
    }
    assert_eq!(sut.phase(), Phase::Disabled);
    assert_eq!(sut.latched(), None);
    assert_eq!(sut.state().fault(), Some(FaultCode::NotEnabled));
    assert!(
        sut.operator(OperatorCommand::Enable as u32).is_ok(),
        "may try again"
    );
}

#[test]
fn a_stop_request_quick_stops_then_disables_every_axis() {
    let mut rig = Rig::new();
    rig.enable();
    rig.run(10, Some([1.0, 1.0]));
    rig.sut.request_stop();
    rig.cycle(Some([1.0, 1.0]));
    assert!(rig.out().iter().all(|o| o.controlword == 0x02));
    for _ in 0..700 {
        rig.cycle(None);
        if rig.sut.is_stopped() {
            break;
        }
    }
    assert!(rig.sut.is_stopped());
    assert!(rig.axis_states().iter().all(|s| !s.is_powered()));
    assert_eq!(rig.sut.state().fault(), Some(FaultCode::StopRequested));
}

/// Drives that stay in switch-on disabled whatever they are told.
struct Stuck;

impl Transport for Stuck {
    fn open(&mut self, setup: &BusSetup) -> Result<BusInfo, TransportOpenError> {
        // Read back as TWO_AXES says: rated torques 1.0 and 0.5 N·m.
        let axes = setup
            .axes
            .iter()
            .zip([1000, 500])
            .map(|(s, rated_torque_mnm)| AxisReadback {
                rated_torque_mnm,
                max_torque_permille: s.max_torque_permille,
                mode_of_operation: s.mode_of_operation,
            })
            .collect();
        Ok(BusInfo {
            n_axes: setup.axes.len(),
            axes,
            drive_watchdog_ns: 0,
        })
    }

    fn exchange(&mut self, _: &[AxisOutputs], inputs: &mut [AxisInputs]) -> BusHealth {
        for i in inputs.iter_mut() {
            *i = AxisInputs {
                statusword: 0x0240,
                mode_display: MODE_CST,
                ..Default::default()
            };
        }
        BusHealth::OK
    }

    fn period_ns(&self) -> u64 {
        1_000_000
    }

    fn shutdown(&mut self) -> Result<(), TransportShutdownError> {
        Ok(())
    }
}

fn open_error(text: &str) -> TransportOpenError {
    let cabinet = Cabinet::from_toml(text, "test").unwrap();
    let rotors = RigidRotors::new(&[1.0, 0.5], &[1.0, 1.0], &[0.0, 0.0]);
    let bus = EmulatedBus::from_cabinet(&cabinet, Box::new(rotors));
    match DriveLine::open(bus, &cabinet) {
        Ok(_) => panic!("a drive that does not match the cabinet file was opened"),
        Err(e) => e,
    }
}

/// The emulated drive of axis 1 has a rated torque (0x6076) of 0.6 N·m, the cabinet file says
/// 0.5: the line never opens, and the error names the axis, the object, both values.
#[test]
fn a_drive_whose_rated_torque_differs_from_the_cabinet_file_is_refused_naming_both_values() {
    let text = TWO_AXES.replace(
        "rated_torque_nm = 0.5",
        "rated_torque_nm = 0.5\nemulated_rated_torque_nm = 0.6",
    );
    let e = open_error(&text);
    assert_eq!(
        e,
        TransportOpenError::Mismatch {
            axis: 1,
            name: "j2".into(),
            index: OBJ_RATED_TORQUE,
            object: "rated torque",
            expected: 500,
            read: 600,
            unit: "mN·m",
        }
    );
    let msg = e.to_string();
    for part in [
        "axis 1 (j2)",
        "0x6076",
        "500 mN·m",
        "600 mN·m",
        "refuses to enable",
    ] {
        assert!(msg.contains(part), "{part:?} missing from: {msg}");
    }
}

/// The emulated drive of axis 0 clamps its max torque (0x6072) at 500 ‰; the cabinet's limit
/// of 80 N·m is 800 ‰ of 1 N·m × 100: the read-back differs and the line never opens.
#[test]
fn a_drive_that_clamps_its_max_torque_below_the_cabinet_limit_is_refused() {
    let text = TWO_AXES.replacen(
        "rated_torque_nm = 1.0",
        "rated_torque_nm = 1.0\nemulated_max_torque_permille = 500",
        1,
    );
    match open_error(&text) {
        TransportOpenError::Mismatch {
            axis,
            index,
            expected,
            read,
            ..
        } => assert_eq!((axis, index, expected, read), (0, OBJ_MAX_TORQUE, 800, 500)),
        other => panic!("expected a 0x6072 mismatch, got {other}"),
    }
}

#[test]
fn a_drive_that_matches_the_cabinet_file_opens() {
    let text = TWO_AXES.replace(
        "rated_torque_nm = 0.5",
        "rated_torque_nm = 0.5\nemulated_rated_torque_nm = 0.5\nemulated_max_torque_permille = 3000",
    );
    let cabinet = Cabinet::from_toml(&text, "test").unwrap();
    let rotors = RigidRotors::new(&[1.0, 0.5], &[1.0, 1.0], &[0.0, 0.0]);
    let bus = EmulatedBus::from_cabinet(&cabinet, Box::new(rotors));
    assert!(DriveLine::open(bus, &cabinet).is_ok());
}

/// Past the hard margin beyond a soft limit the bridge latches `PositionLimit` on the joint
/// and stops every axis (within the margin only outward torque is cut).
#[test]
fn past_the_hard_margin_the_bridge_latches_a_position_limit_fault() {
    let text = TWO_AXES
        .replace("position_max_rad = 2.5", "position_max_rad = 0.01")
        .replacen(
            "[[axis]]",
            "[watchdog]\nposition_hard_margin_rad = 0.02\n[[axis]]",
            1,
        );
    let mut rig = Rig::with(&text);
    rig.enable();
    for _ in 0..5000 {
        rig.cycle(Some([3.0, 0.0]));
        if rig.latched().is_some() {
            break;
        }
    }
    assert_eq!(rig.latched(), Some((FaultCode::PositionLimit, Some(0))));
    assert!(rig.sut.state().q[0] > 0.03);
    rig.run(5, Some([3.0, 0.0]));
    assert!(rig.out().iter().all(|o| o.target_torque == 0));
}
