//! [`PlantCore`] in-process: start disabled, enable, the watchdog, latched hold, reset, stop,
//! zero-order hold, stamps, and bit-identical lockstep runs with a deterministic controller.
//! (The same fault sequence on the plant and on the cabinet's drives: tests/tests/loop_core.rs.)

use arm_interfaces::{
    ControlLaw, FaultCode, JointCommand, JointState, OperatorCommand, OperatorRequest, StatusBits,
};
use arm_model::{dynamics, JointVector, Robot};
use arm_plant::{plant_core, CommandRejectError, Disturbance, OperatorRequestError};
use arm_plant::{Plant, PlantConfig, PlantCore, SensorConfig};

const Q0: [f64; 6] = [0.3, 0.6, -1.2, 0.4, 0.5, -0.2];

fn q0() -> JointVector {
    let mut q = JointVector::zeros();
    q.as_mut_slice()[..6].copy_from_slice(&Q0);
    q
}

fn core_with(cfg: &PlantConfig, lockstep: bool) -> PlantCore {
    let robot = Robot::builtin("paper6").unwrap();
    let plant = Plant::new(&robot, cfg, q0()).unwrap();
    let mut core = plant_core(plant, cfg, 1000.0, lockstep);
    core.operator(OperatorCommand::Enable as u32).unwrap();
    core
}

/// An enabled lockstep plant core.
fn sut() -> PlantCore {
    core_with(&PlantConfig::default(), true)
}

/// A command with torque `tau` answering `state`.
fn answer(state: &JointState, seq: u64, tau: &[f64]) -> JointCommand {
    let mut c = JointCommand::zeroed(state.n(), ControlLaw::None);
    c.seq = seq;
    c.state_seq = state.seq;
    c.state_stamp_ns = state.stamp_ns;
    c.tau[..tau.len()].copy_from_slice(tau);
    c
}

/// Answers and ticks `n` times with zero torque; returns the next command seq.
fn run_zero(sut: &mut PlantCore, n: u64, mut seq: u64) -> u64 {
    for _ in 0..n {
        let s = *sut.state();
        sut.offer(&answer(&s, seq, &[0.0; 6])).unwrap();
        sut.tick();
        seq += 1;
    }
    seq
}

fn op(command: OperatorCommand) -> u32 {
    OperatorRequest::new(1, command).command
}

#[test]
fn the_plant_starts_disabled_and_only_an_enable_request_releases_the_brake() {
    let robot = Robot::builtin("paper6").unwrap();
    let cfg = PlantConfig::default();
    let mut sut = plant_core(Plant::new(&robot, &cfg, q0()).unwrap(), &cfg, 1000.0, true);
    let s0 = *sut.state();
    assert_eq!((s0.seq, s0.stamp_ns), (0, 0));
    assert!(s0.is_holding());
    assert_eq!(s0.fault(), Some(FaultCode::NotEnabled));
    let bits = s0.status_bits();
    assert!(bits.has(StatusBits::SIMULATED | StatusBits::LOCKSTEP));
    assert!(!bits.has(StatusBits::FAULT));
    for _ in 0..20 {
        sut.tick();
    }
    // Gravity pulls, but the brake holds and nothing latches.
    assert_eq!(sut.state().q, s0.q);
    assert_eq!(sut.state().fault(), Some(FaultCode::NotEnabled));
    assert_eq!(sut.latched(), None);
    // Valid commands alone do not enable.
    let s = *sut.state();
    sut.offer(&answer(&s, 0, &[0.0; 6])).unwrap();
    assert!(sut.tick().is_holding());
    assert_eq!(sut.state().q, s0.q);
    // An enable request does, with the next command applied at once.
    sut.operator(op(OperatorCommand::Enable)).unwrap();
    let s = *sut.state();
    sut.offer(&answer(&s, 1, &[0.0; 6])).unwrap();
    let s = *sut.tick();
    assert!(!s.is_holding());
    assert!(s.status_bits().has(StatusBits::ENABLED));
    assert_ne!(s.q, s0.q, "enabled: the arm moves under gravity");
}

#[test]
fn stamps_are_seq_times_the_period() {
    let mut sut = sut();
    run_zero(&mut sut, 25, 0);
    let s = sut.state();
    assert_eq!(s.seq, 25);
    assert_eq!(s.stamp_ns, 25_000_000);
    assert_eq!(s.last_command_seq, 24);
    assert!((sut.hardware().plant().time_s() - 0.025).abs() < 1e-12);
}

#[test]
fn when_commands_stop_the_plant_holds_after_hold_after_ticks_and_stays_latched() {
    let mut sut = sut();
    let mut seq = run_zero(&mut sut, 10, 0);
    for k in 1..=2 {
        let s = *sut.tick();
        assert!(!s.is_holding(), "tick {k}: still applying the last command");
        assert!(s.status_bits().has(StatusBits::COMMAND_STALE));
        assert_eq!(s.stale_ticks, k);
    }
    let s = *sut.tick();
    assert!(
        s.is_holding(),
        "holding on the third tick without a command"
    );
    assert_eq!(s.fault(), Some(FaultCode::CommandTimeout));
    assert!(s.status_bits().has(StatusBits::FAULT));
    assert_eq!(
        sut.latched().map(|l| l.code),
        Some(FaultCode::CommandTimeout)
    );
    // Valid commands again: still latched, the joints do not move.
    let q_held = s.q;
    for _ in 0..5 {
        let s = *sut.state();
        sut.offer(&answer(&s, seq, &[10.0; 6])).unwrap();
        seq += 1;
        let s = *sut.tick();
        assert!(s.is_holding());
        assert_eq!(s.q, q_held);
        assert_eq!(s.fault(), Some(FaultCode::CommandTimeout));
    }
    // Reset is refused while torque is commanded, accepted once it is zero.
    assert_eq!(
        sut.operator(op(OperatorCommand::Reset)),
        Err(OperatorRequestError::TorqueCommanded)
    );
    let s = *sut.state();
    sut.offer(&answer(&s, seq, &[0.0; 6])).unwrap();
    seq += 1;
    sut.tick();
    sut.operator(op(OperatorCommand::Reset)).unwrap();
    assert_eq!(sut.latched(), None);
    assert_eq!(sut.state().fault(), Some(FaultCode::NotEnabled));
    // A reset never enables: a valid command alone leaves the brake on.
    let s = *sut.state();
    sut.offer(&answer(&s, seq, &[0.0; 6])).unwrap();
    seq += 1;
    assert!(sut.tick().is_holding());
    // An enable request runs the arm again.
    sut.operator(op(OperatorCommand::Enable)).unwrap();
    let s = *sut.state();
    sut.offer(&answer(&s, seq, &[0.0; 6])).unwrap();
    assert!(!sut.tick().is_holding());
}

#[test]
fn a_hold_after_of_one_holds_on_the_first_silent_tick() {
    let cfg = PlantConfig {
        hold_after: 1,
        ..Default::default()
    };
    let mut sut = core_with(&cfg, false);
    run_zero(&mut sut, 3, 0);
    assert!(sut.tick().is_holding());
}

#[test]
fn invalid_commands_are_rejected_and_counted() {
    let mut sut = sut();
    let mut seq = run_zero(&mut sut, 5, 0);
    let s = *sut.state();
    let limit = Robot::builtin("paper6").unwrap().joints[1].limits.tau_max;

    let mut nan = answer(&s, seq, &[0.0; 6]);
    nan.tau[3] = f64::NAN;
    assert_eq!(
        sut.offer(&nan),
        Err(CommandRejectError::NotFinite { joint: 3 })
    );
    seq += 1;
    let mut over = answer(&s, seq, &[0.0; 6]);
    over.tau[1] = limit + 0.1;
    assert!(matches!(
        sut.offer(&over),
        Err(CommandRejectError::OverLimit { joint: 1, .. })
    ));
    seq += 1;
    let mut wrong = answer(&s, seq, &[0.0; 6]);
    wrong.n_joints = 5;
    assert!(matches!(
        sut.offer(&wrong),
        Err(CommandRejectError::WrongJointCount {
            expected: 6,
            got: 5,
        })
    ));
    seq += 1;
    let mut stale = answer(&s, seq, &[0.0; 6]);
    stale.state_seq = s.seq - 3; // hold_after = 3: k-3 is too old
    assert!(matches!(
        sut.offer(&stale),
        Err(CommandRejectError::Stale { .. })
    ));
    seq += 1;
    let mut future = answer(&s, seq, &[0.0; 6]);
    future.state_seq = s.seq + 1;
    assert!(matches!(
        sut.offer(&future),
        Err(CommandRejectError::Stale { .. })
    ));
    let old = answer(&s, 2, &[0.0; 6]); // older than the last accepted (4)
    assert_eq!(
        sut.offer(&old),
        Err(CommandRejectError::Old { seq: 2, last: 4 })
    );
    assert_eq!(sut.gate_counters().rejected, 6);
    assert_eq!(sut.state().commands_rejected, 6);
    // Nothing rejected was applied: the torque stays the last valid one (zero).
    let s = *sut.tick();
    assert_eq!(s.tau_measured, [0.0; 7]);
    assert_eq!(s.commands_rejected, 6);
    // A command answering k-2 is still recent.
    seq += 1;
    let s = *sut.state();
    let mut recent = answer(&s, seq, &[1.0; 6]);
    recent.state_seq = s.seq - 2;
    sut.offer(&recent).unwrap();
}

#[test]
fn gaps_in_the_command_sequence_are_counted() {
    let mut sut = sut();
    run_zero(&mut sut, 3, 0); // seq 0, 1, 2
    let s = *sut.state();
    sut.offer(&answer(&s, 6, &[0.0; 6])).unwrap(); // 3, 4, 5 lost
    sut.tick();
    let s = *sut.state();
    sut.offer(&answer(&s, 7, &[0.0; 6])).unwrap();
    assert_eq!(sut.gate_counters().sequence_gaps, 3);
    assert_eq!(sut.tick().sequence_gaps, 3);
}

#[test]
fn the_newest_valid_command_is_held_between_ticks() {
    let mut sut = core_with(&PlantConfig::default(), false);
    run_zero(&mut sut, 2, 0);
    let s = *sut.state();
    sut.offer(&answer(&s, 10, &[1.0; 6])).unwrap();
    sut.offer(&answer(&s, 11, &[2.0; 6])).unwrap();
    let s = *sut.tick();
    assert_eq!(s.tau_measured[..6], [2.0; 6]);
    let s = *sut.tick(); // no new command: zero-order hold
    assert_eq!(s.tau_measured[..6], [2.0; 6]);
    assert!(s.status_bits().has(StatusBits::COMMAND_STALE));
    assert!(!s.status_bits().has(StatusBits::LOCKSTEP));
}

#[test]
fn a_stop_request_holds_with_stop_requested() {
    let mut sut = sut();
    run_zero(&mut sut, 5, 0);
    sut.request_stop();
    assert!(
        sut.state().is_holding(),
        "the current state already says so"
    );
    let s = *sut.tick();
    assert!(s.is_holding());
    assert_eq!(s.fault(), Some(FaultCode::StopRequested));
    assert!(s.status_bits().has(StatusBits::QUICK_STOPPED));
    assert!(!s.status_bits().has(StatusBits::FAULT));
}

#[test]
fn the_estop_latches_and_a_reset_needs_its_release() {
    let mut sut = sut();
    run_zero(&mut sut, 5, 0);
    sut.operator(op(OperatorCommand::EStopEngage)).unwrap();
    let s = *sut.tick();
    assert_eq!(s.fault(), Some(FaultCode::EStop));
    assert!(s.status_bits().has(StatusBits::ESTOP | StatusBits::HOLDING));
    assert_eq!(
        sut.operator(op(OperatorCommand::Reset)),
        Err(OperatorRequestError::EStopEngaged)
    );
    sut.operator(op(OperatorCommand::EStopRelease)).unwrap();
    assert!(sut.tick().is_holding(), "release alone restarts nothing");
    sut.operator(op(OperatorCommand::Reset)).unwrap();
    assert_eq!(sut.state().fault(), Some(FaultCode::NotEnabled));
}

#[test]
fn peer_lost_latches_with_its_reason() {
    let mut sut = sut();
    run_zero(&mut sut, 2, 0);
    sut.peer_lost();
    let s = *sut.tick();
    assert_eq!(s.fault(), Some(FaultCode::PeerLost));
    assert!(s.status_bits().has(StatusBits::FAULT | StatusBits::HOLDING));
}

/// A deterministic PD + gravity controller on the nominal model, answering each state.
fn closed_loop(cfg: &PlantConfig, ticks: u64) -> Vec<JointState> {
    let mut sut = core_with(cfg, true);
    let nominal = Robot::builtin("paper6").unwrap().scaled(0.8, 0.8);
    let target = {
        let mut q = q0();
        q[0] += 0.5;
        q[2] -= 0.3;
        q
    };
    let mut out = Vec::with_capacity(ticks as usize + 1);
    out.push(*sut.state());
    for k in 0..ticks {
        let s = *sut.state();
        let q = JointVector::from_row_slice(&s.q);
        let qd = JointVector::from_row_slice(&s.qd);
        let g = dynamics::gravity(&nominal, &q);
        let tau = (target - q) * 200.0 - qd * 30.0 + g;
        let mut t = [0.0; 6];
        for j in 0..6 {
            let lim = sut.hardware().plant().tau_max()[j];
            t[j] = tau[j].clamp(-lim, lim);
        }
        sut.offer(&answer(&s, k, &t)).unwrap();
        out.push(*sut.tick());
    }
    out
}

#[test]
fn lockstep_runs_with_a_deterministic_controller_are_bit_identical() {
    let cfg = PlantConfig {
        disturbance: {
            let mut d = Disturbance::paper(6);
            d[5] = Disturbance::Noise {
                std_dev_nm: 0.3,
                bandwidth_hz: 30.0,
                seed: 11,
            };
            d
        },
        sensors: SensorConfig {
            encoder_resolution_rad: 1e-5,
            position_noise_rad: 1e-5,
            velocity_noise_rad_s: 1e-4,
            seed: 5,
            delay_one_cycle: true,
        },
        ..Default::default()
    };
    let a = closed_loop(&cfg, 600);
    let b = closed_loop(&cfg, 600);
    assert_eq!(a.len(), 601);
    for (x, y) in a.iter().zip(&b) {
        // Compare the bit patterns, so that even a NaN or -0.0 difference would show.
        let bits = |s: &JointState| {
            s.q.iter()
                .chain(&s.qd)
                .chain(&s.tau_measured)
                .chain(&s.tau_env)
                .map(|v| v.to_bits())
                .collect::<Vec<_>>()
        };
        assert_eq!(bits(x), bits(y), "state {}", x.seq);
        assert_eq!(x, y);
    }
    // And the loop really ran: the arm moved towards the target.
    let last = a.last().unwrap();
    // (PD leaves a Coulomb-friction offset of ~25 N·m / 200 N·m/rad on joint 1.)
    assert!(last.q[0] - Q0[0] > 0.3, "q1 = {}", last.q[0]);
    assert!(!last.is_holding());
}
