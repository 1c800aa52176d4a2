//! The loop core and drive line against the emulated cabinet with the real arm behind it: six emulated
//! CiA 402 drives in front of the paper6 rigid-body dynamics (`arm_plant::Plant`), in one
//! process, one bus cycle at a time (deterministic, no IPC). An in-test controller answers each
//! state with gravity compensation plus a PD on the start position, as a real controller would.

use arm_bridge::cabinet::Cabinet;
use arm_bridge::cia402::State;
use arm_bridge::drives::{loop_settings, BridgeCore, DriveLine};
use arm_bridge::emulated::{EmulatedBus, InjectedFault, PlantMechanics};
use arm_interfaces::{ControlLaw, FaultCode, JointCommand, OperatorCommand, StatusBits};
use arm_loop::{LoopCore, Phase};
use arm_model::{JointVector, Robot};

const Q0: [f64; 6] = [0.2, 0.4, -0.4, 0.1, 0.3, 0.0];

struct Rig {
    sut: BridgeCore<EmulatedBus>,
    robot: Robot,
    seq: u64,
}

impl Rig {
    fn new() -> Rig {
        Rig::with(|_| {})
    }

    /// The shipped emulated cabinet, edited by `edit`.
    fn with(edit: impl Fn(&mut Cabinet)) -> Rig {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../launch/cabinets/emulated.toml"
        );
        let mut cabinet = Cabinet::load(path).unwrap();
        edit(&mut cabinet);
        let robot = Robot::builtin("paper6").unwrap();
        let mut q0 = JointVector::zeros();
        q0.as_mut_slice()[..6].copy_from_slice(&Q0);
        let mech = PlantMechanics::new(&robot, &Default::default(), q0).unwrap();
        let bus = EmulatedBus::from_cabinet(&cabinet, Box::new(mech));
        let (line, _) = DriveLine::open(bus, &cabinet).unwrap();
        Rig {
            sut: LoopCore::new(line, loop_settings(&cabinet, Some(&robot))),
            robot,
            seq: 0,
        }
    }

    /// Gravity compensation + PD toward `Q0`, answering the latest state.
    fn command(&mut self) -> JointCommand {
        let s = *self.sut.state();
        let mut q = JointVector::zeros();
        q.as_mut_slice()[..6].copy_from_slice(&s.q[..6]);
        let g = arm_model::dynamics::gravity(&self.robot, &q);
        self.seq += 1;
        let mut c = JointCommand::zeroed(6, ControlLaw::PdGravity);
        c.seq = self.seq;
        c.state_seq = s.seq;
        for j in 0..6 {
            c.tau[j] = g[j] + 200.0 * (Q0[j] - s.q[j]) - 20.0 * s.qd[j];
        }
        c
    }

    fn cycle(&mut self, with_command: bool) {
        self.cycle_adding(with_command, 0.0);
    }

    /// One cycle whose command (if any) adds `extra` N·m on joint 6.
    fn cycle_adding(&mut self, with_command: bool, extra: f64) {
        if with_command {
            let mut c = self.command();
            c.tau[5] += extra;
            self.sut.offer(&c).unwrap();
        }
        self.sut.tick();
    }

    fn run(&mut self, cycles: usize, with_command: bool) {
        for _ in 0..cycles {
            self.cycle(with_command);
        }
    }

    fn enable(&mut self) {
        self.sut.operator(OperatorCommand::Enable as u32).unwrap();
        for _ in 0..1000 {
            self.cycle(true);
            if self.sut.phase() == Phase::Running {
                return;
            }
        }
        panic!("never enabled");
    }

    fn q(&self) -> [f64; 6] {
        let mut q = [0.0; 6];
        q.copy_from_slice(&self.sut.hardware().transport().mechanics().q().as_slice()[..6]);
        q
    }

    fn max_dev(&self, from: &[f64; 6]) -> f64 {
        let q = self.q();
        (0..6).map(|j| (q[j] - from[j]).abs()).fold(0.0, f64::max)
    }
}

/// While disabled the brakes hold the arm against gravity exactly; after enabling, the brake
/// delay and the torque ramp, the controller holds it (the arm never falls on the way).
#[test]
fn the_arm_is_held_by_its_brakes_while_disabled_and_by_the_controller_once_enabled() {
    let mut rig = Rig::new();
    rig.run(500, true);
    assert!(rig.max_dev(&Q0) < 1e-9, "brakes hold: {}", rig.max_dev(&Q0));
    rig.enable();
    rig.run(1000, true);
    let dev = rig.max_dev(&Q0);
    assert!(dev < 0.02, "tracking the start position: {dev} rad");
    assert!(rig.sut.state().status_bits().has(StatusBits::ENABLED));
}

/// The emulated drives' command delay (`transport.command_delay_cycles`): a torque step in the
/// command answering state S first shows in the state S + 1 + d (the exchange that samples
/// before it latches gives one cycle; 0 latches first; more wait in the drive's pipeline).
#[test]
fn a_command_acts_after_the_cabinets_command_delay_exactly() {
    for d in [0u32, 1, 3] {
        let run = |extra: f64| {
            let mut rig = Rig::with(|c| c.transport.command_delay_cycles = d);
            rig.enable();
            rig.run(200, true);
            let step_state = rig.sut.state().seq;
            rig.cycle_adding(true, extra);
            let mut qd6 = vec![(rig.sut.state().seq, rig.sut.state().qd[5])];
            for _ in 0..6 {
                rig.cycle(true);
                qd6.push((rig.sut.state().seq, rig.sut.state().qd[5]));
            }
            (step_state, qd6)
        };
        let (s, base) = run(0.0);
        let (_, stepped) = run(1.0);
        let first = base
            .iter()
            .zip(&stepped)
            .find(|(a, b)| a.1 != b.1)
            .map(|(a, _)| a.0);
        assert_eq!(
            first,
            Some(s + 1 + u64::from(d)),
            "delay {d}: {base:?} vs {stepped:?}"
        );
    }
}

/// A state is stamped with the emulated arm's own clock (it steps once per bus cycle), not
/// with when the bridge read it: a late cycle thread moves no stamp, so the trajectory is
/// sampled where the arm is. Through a boxed transport, as the bridge process holds it.
#[test]
fn states_are_stamped_on_the_arms_clock_however_late_the_cycle_runs() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../launch/cabinets/emulated.toml"
    );
    let cabinet = Cabinet::load(path).unwrap();
    let robot = Robot::builtin("paper6").unwrap();
    let mut q0 = JointVector::zeros();
    q0.as_mut_slice()[..6].copy_from_slice(&Q0);
    let mech = PlantMechanics::new(&robot, &Default::default(), q0).unwrap();
    let bus: Box<dyn arm_bridge::transport::Transport> =
        Box::new(EmulatedBus::from_cabinet(&cabinet, Box::new(mech)));
    let (line, _) = DriveLine::open(bus, &cabinet).unwrap();
    let mut core = LoopCore::new(line, loop_settings(&cabinet, Some(&robot)));
    let mut stamps = vec![];
    for k in 0..6u64 {
        std::thread::sleep(std::time::Duration::from_micros(1000 + 300 * k));
        stamps.push(core.tick().stamp_ns);
    }
    for w in stamps.windows(2) {
        assert_eq!(w[1] - w[0], 1_000_000, "{stamps:?}");
    }
    let now = arm_interfaces::clock::monotonic_ns();
    assert!(
        stamps[5] <= now,
        "on CLOCK_MONOTONIC's scale: {} > {now} ({} ns ahead)",
        stamps[5],
        stamps[5] - now
    );
}

/// When commands stop, the bridge reuses the last torque for 2 cycles, then holds position
/// with gravity compensation, then (past 20 ms) quick-stops, disables and latches; the drives end
/// in switch-on disabled with their brakes closed and the arm locked where it stopped.
#[test]
fn missing_commands_hold_the_arm_then_quick_stop_and_lock_it_with_the_brakes() {
    let mut rig = Rig::new();
    rig.enable();
    rig.run(500, true);
    let before = rig.q();
    rig.run(20, false);
    assert!(rig.sut.state().is_holding());
    assert!(
        rig.max_dev(&before) < 0.01,
        "held: {}",
        rig.max_dev(&before)
    );
    rig.run(1, false);
    assert_eq!(
        rig.sut.latched().map(|l| (l.code, l.joint)),
        Some((FaultCode::CommandTimeout, None))
    );
    rig.run(800, false);
    assert_eq!(rig.sut.phase(), Phase::Disabled);
    for k in 0..6 {
        assert_eq!(
            rig.sut.hardware().transport().drive(k).state(),
            State::SwitchOnDisabled,
            "axis {k}"
        );
        assert!(
            !rig.sut.hardware().transport().drive(k).brake_open(),
            "axis {k} brake"
        );
    }
    let locked = rig.q();
    rig.run(300, false);
    assert!(rig.max_dev(&locked) < 1e-9, "locked by the brakes");
    assert!(
        rig.max_dev(&before) < 0.05,
        "stopped near where it was: {}",
        rig.max_dev(&before)
    );
}

/// A drive fault on axis 3 stops every axis (quick stop, then disable) and latches
/// `DriveFault` with the axis named; the arm ends locked, and nothing enables until a reset.
#[test]
fn a_drive_fault_on_axis_3_stops_all_six_axes_and_latches() {
    let mut rig = Rig::new();
    rig.enable();
    rig.run(300, true);
    rig.sut
        .hardware_mut()
        .transport_mut()
        .inject(InjectedFault::DriveFault {
            axis: 3,
            error_code: 0x5400,
        });
    rig.run(3, true);
    assert_eq!(
        rig.sut.latched().map(|l| (l.code, l.joint)),
        Some((FaultCode::DriveFault, Some(3)))
    );
    let s = *rig.sut.state();
    assert_eq!(s.fault_axis, 3);
    assert!(s
        .status_bits()
        .has(StatusBits::FAULT | StatusBits::QUICK_STOPPED));
    rig.run(800, true);
    assert_eq!(rig.sut.phase(), Phase::Disabled);
    for k in 0..6 {
        assert!(
            !rig.sut.hardware().transport().drive(k).brake_open(),
            "axis {k} brake closed"
        );
    }
    assert_eq!(
        rig.sut.hardware().transport().drive(3).state(),
        State::Fault
    );
    assert!(rig.sut.operator(OperatorCommand::Enable as u32).is_err());
    assert!(rig.max_dev(&Q0) < 0.05, "the arm stopped near its position");
}
