//! One loop core, two machines: the rigid-body simulator (`SimulatedArm`) and six emulated CiA
//! 402 drives over a transport (`DriveLine<EmulatedBus>`), with the same paper6 arm behind both
//! and the same loop settings (the emulated cabinet's), driven through the same fault sequence —
//! start disabled, enable, a stale command, a NaN, missed cycles (reuse, hold, resume), a
//! timeout, a refused enable, a refused and an accepted reset, enable again. Every step's
//! reaction (the gate's verdict, the watchdog stage, the status bits, the fault code and the
//! latch) must be the same on both. Only the time the hardware takes to power up or down may
//! differ, so those steps run until the phase is reached.

use arm_bridge::cabinet::Cabinet;
use arm_bridge::drives::{loop_settings, DriveLine};
use arm_bridge::emulated::{EmulatedBus, PlantMechanics};
use arm_interfaces::{
    ControlLaw, FaultCode, JointCommand, JointState, OperatorCommand, StatusBits,
};
use arm_loop::{
    CommandRejectError, Hardware, LoopCore, LoopSettings, OperatorRequestError, Phase,
    WatchdogStage,
};
use arm_model::{JointVector, Robot};
use arm_plant::{Plant, PlantConfig, SimulatedArm};

const Q0: [f64; 6] = [0.2, 0.4, -0.4, 0.1, 0.3, 0.0];

/// What a step did, as far as the loop's contract goes.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Reaction {
    verdict: Option<Result<(), CommandRejectError>>,
    stage: WatchdogStage,
    phase: Phase,
    enabled: bool,
    holding: bool,
    stale: bool,
    fault_bit: bool,
    fault: Option<FaultCode>,
    latched: Option<FaultCode>,
    rejected: u64,
    stale_ticks: u64,
}

/// The command a step offers.
#[derive(Debug, Clone, Copy)]
enum Offer {
    /// None this cycle.
    Nothing,
    /// Gravity compensation plus a PD on `Q0`, answering the current state.
    Good,
    /// Zero torque, answering the current state.
    Zero,
    /// A good command answering a state 5 cycles old.
    Stale,
    /// A good command with a NaN on joint 3.
    NaN,
}

struct Driver<H: Hardware> {
    core: LoopCore<H>,
    robot: Robot,
    seq: u64,
}

impl<H: Hardware> Driver<H> {
    fn command(&mut self, offer: Offer) -> Option<JointCommand> {
        let s: JointState = *self.core.state();
        let mut q = JointVector::zeros();
        q.as_mut_slice()[..6].copy_from_slice(&s.q[..6]);
        let g = arm_model::dynamics::gravity(&self.robot, &q);
        let mut c = JointCommand::zeroed(6, ControlLaw::PdGravity);
        self.seq += 1;
        c.seq = self.seq;
        c.state_seq = s.seq;
        for j in 0..6 {
            c.tau[j] = g[j] + 100.0 * (Q0[j] - s.q[j]) - 10.0 * s.qd[j];
        }
        match offer {
            Offer::Nothing => return None,
            Offer::Good => {}
            Offer::Zero => c.tau = [0.0; 7],
            Offer::Stale => c.state_seq = s.seq.saturating_sub(5),
            Offer::NaN => c.tau[3] = f64::NAN,
        }
        Some(c)
    }

    fn step(&mut self, offer: Offer) -> Reaction {
        let verdict = self.command(offer).map(|c| self.core.offer(&c));
        let s = *self.core.tick();
        let bits = s.status_bits();
        Reaction {
            verdict,
            stage: self.core.stage(),
            phase: self.core.phase(),
            enabled: bits.has(StatusBits::ENABLED),
            holding: bits.has(StatusBits::HOLDING),
            stale: bits.has(StatusBits::COMMAND_STALE),
            fault_bit: bits.has(StatusBits::FAULT),
            fault: s.fault(),
            latched: self.core.latched().map(|l| l.code),
            rejected: s.commands_rejected,
            stale_ticks: s.stale_ticks,
        }
    }

    /// Steps with `offer` until the phase is `phase` (at most `max` cycles).
    fn until(&mut self, phase: Phase, offer: Offer, max: usize) {
        for _ in 0..max {
            if self.core.phase() == phase {
                return;
            }
            self.step(offer);
        }
        panic!("phase {phase:?} not reached, still {:?}", self.core.phase());
    }

    fn op(&mut self, cmd: OperatorCommand) -> Result<(), OperatorRequestError> {
        self.core.operator(cmd as u32)
    }
}

fn cabinet() -> Cabinet {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../launch/cabinets/emulated.toml"
    );
    Cabinet::load(path).unwrap()
}

fn q0() -> JointVector {
    let mut q = JointVector::zeros();
    q.as_mut_slice()[..6].copy_from_slice(&Q0);
    q
}

fn settings(robot: &Robot) -> LoopSettings {
    loop_settings(&cabinet(), Some(robot))
}

fn simulator() -> Driver<SimulatedArm> {
    let robot = Robot::builtin("paper6").unwrap();
    let plant = Plant::new(&robot, &PlantConfig::default(), q0()).unwrap();
    let s = settings(&robot);
    let hw = SimulatedArm::new(plant, s.period_ns);
    Driver {
        core: LoopCore::new(hw, s),
        robot,
        seq: 0,
    }
}

fn drives() -> Driver<DriveLine<EmulatedBus>> {
    let robot = Robot::builtin("paper6").unwrap();
    let cab = cabinet();
    let mech = PlantMechanics::new(&robot, &PlantConfig::default(), q0()).unwrap();
    let bus = EmulatedBus::from_cabinet(&cab, Box::new(mech));
    let (line, _) = DriveLine::open(bus, &cab).unwrap();
    Driver {
        core: LoopCore::new(line, settings(&robot)),
        robot,
        seq: 0,
    }
}

/// The fault sequence; returns every step's reaction, labelled.
fn sequence<H: Hardware>(d: &mut Driver<H>) -> Vec<(&'static str, Reaction)> {
    let mut log = Vec::new();
    let timeout = d.core.settings().watchdog.timeout_cycles as usize;
    let reuse = d.core.settings().watchdog.reuse_cycles as usize;
    // Disabled at start: commands alone change nothing.
    for _ in 0..5 {
        log.push(("disabled, commanded", d.step(Offer::Good)));
    }
    d.op(OperatorCommand::Enable).unwrap();
    d.until(Phase::Running, Offer::Good, 2000);
    for _ in 0..20 {
        log.push(("running", d.step(Offer::Good)));
    }
    log.push(("stale command", d.step(Offer::Stale)));
    log.push(("nan command", d.step(Offer::NaN)));
    log.push(("good again", d.step(Offer::Good)));
    for _ in 0..reuse {
        log.push(("missed: reuse", d.step(Offer::Nothing)));
    }
    for _ in 0..3 {
        log.push(("missed: hold", d.step(Offer::Nothing)));
    }
    for _ in 0..3 {
        log.push(("resumed", d.step(Offer::Good)));
    }
    for _ in 0..=timeout {
        log.push(("missed to the timeout", d.step(Offer::Nothing)));
    }
    d.until(Phase::Disabled, Offer::Good, 2000);
    log.push(("latched, disabled", d.step(Offer::Good)));
    assert_eq!(
        d.op(OperatorCommand::Enable),
        Err(OperatorRequestError::FaultLatched(
            FaultCode::CommandTimeout
        ))
    );
    assert_eq!(
        d.op(OperatorCommand::Reset),
        Err(OperatorRequestError::TorqueCommanded)
    );
    log.push(("zero torque", d.step(Offer::Zero)));
    d.op(OperatorCommand::Reset).unwrap();
    for _ in 0..8 {
        log.push(("reset, not enabled", d.step(Offer::Zero)));
    }
    d.op(OperatorCommand::Enable).unwrap();
    d.until(Phase::Running, Offer::Zero, 2000);
    log.push(("enabled again", d.step(Offer::Good)));
    log
}

#[test]
fn the_simulator_and_the_drives_react_the_same_to_the_same_fault_sequence() {
    let sim = sequence(&mut simulator());
    let bus = sequence(&mut drives());
    assert_eq!(sim.len(), bus.len());
    for (k, ((label, a), (_, b))) in sim.iter().zip(&bus).enumerate() {
        // Sequence numbers and the stale-tick count depend on how many cycles enabling took:
        // a stale command is compared by its age, the rest as it is.
        let strip = |r: &Reaction| Reaction {
            stale_ticks: 0,
            verdict: r.verdict.map(|v| {
                v.map_err(|e| match e {
                    CommandRejectError::Stale { state_seq, current } => CommandRejectError::Stale {
                        state_seq: 0,
                        current: current - state_seq,
                    },
                    e => e,
                })
            }),
            // Powering down takes the drives some cycles and the simulator none.
            phase: match r.phase {
                Phase::Stopping { .. } => Phase::Disabled,
                p => p,
            },
            ..*r
        };
        assert_eq!(strip(a), strip(b), "step {k} ({label})");
    }
    // And the sequence showed what it claims, on both.
    let find = |label: &str| sim.iter().find(|(l, _)| *l == label).unwrap().1;
    assert!(matches!(
        find("stale command").verdict,
        Some(Err(CommandRejectError::Stale { .. }))
    ));
    assert_eq!(
        find("nan command").verdict,
        Some(Err(CommandRejectError::NotFinite { joint: 3 }))
    );
    assert_eq!(find("missed: reuse").stage, WatchdogStage::Reuse);
    let hold = find("missed: hold");
    assert_eq!(hold.stage, WatchdogStage::Hold);
    assert_eq!(hold.fault, Some(FaultCode::CommandTimeout));
    assert!(hold.holding && hold.latched.is_none());
    assert_eq!(find("resumed").stage, WatchdogStage::Fresh);
    let latched = find("latched, disabled");
    assert_eq!(latched.latched, Some(FaultCode::CommandTimeout));
    assert!(latched.fault_bit && latched.holding && !latched.enabled);
    assert_eq!(
        find("reset, not enabled").fault,
        Some(FaultCode::NotEnabled)
    );
    assert!(find("enabled again").enabled);
    let first = sim[0].1;
    assert!(first.holding && !first.enabled && first.fault == Some(FaultCode::NotEnabled));
}
