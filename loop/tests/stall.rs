//! A frozen clock master: the loop core told that whole cycles passed without a tick
//! ([`LoopCore::missed_cycles`], what the realtime shell does after SIGSTOP or a CPU stall).
//! A gap as long as the watchdog's timeout while powered latches `loop-stalled`; a shorter one
//! counts toward the watchdog's stages; commands answering states from before the gap are as
//! old as the wall clock says.

use arm_interfaces::{ControlLaw, FaultCode, JointCommand, OperatorCommand};
use arm_loop::{
    Actuation, CommandRejectError, Feedback, Hardware, LoopCore, LoopSettings,
    OperatorRequestError, Phase, Power, PowerRequest, WatchdogSettings, WatchdogStage,
};

/// One frictionless unit-inertia rotor at 1 kHz; it records the last power request.
struct Rotor {
    q: f64,
    qd: f64,
    on: bool,
    last: PowerRequest,
    steps: u64,
}

impl Hardware for Rotor {
    fn n(&self) -> usize {
        1
    }
    fn simulated(&self) -> bool {
        true
    }
    fn write(&mut self, act: &Actuation) {
        self.last = act.request;
        self.on = act.request == PowerRequest::Enable;
        let tau = if self.on { act.tau[0] } else { 0.0 };
        self.qd += tau * 1e-3;
        self.q += self.qd * 1e-3;
        self.steps += 1;
    }
    fn read(&mut self, fb: &mut Feedback) {
        fb.fresh = true;
        fb.q[0] = self.q;
        fb.qd[0] = self.qd;
        fb.stamp_ns = self.steps * 1_000_000;
        fb.power = if self.on {
            Power::Enabled
        } else {
            Power::Disabled
        };
    }
}

/// The emulated cabinet's watchdog: age 2, reuse 2, hold until 20 cycles.
const TIMEOUT: u64 = 20;

fn settings() -> LoopSettings {
    let mut s = LoopSettings::simple(1_000_000, &[50.0], 3);
    s.watchdog = WatchdogSettings {
        command_max_age_cycles: 2,
        reuse_cycles: 2,
        timeout_cycles: TIMEOUT,
        stall_cycles: TIMEOUT,
    };
    s
}

struct Run {
    core: LoopCore<Rotor>,
    seq: u64,
}

impl Run {
    /// Enabled and running on fresh commands, a cabinet's settings.
    fn running() -> Self {
        Run::running_with(settings())
    }

    /// Enabled and running on fresh commands.
    fn running_with(settings: LoopSettings) -> Self {
        let hw = Rotor {
            q: 0.0,
            qd: 0.0,
            on: false,
            last: PowerRequest::Disable,
            steps: 0,
        };
        let mut core = LoopCore::new(hw, settings);
        core.operator(OperatorCommand::Enable as u32).unwrap();
        let mut run = Run { core, seq: 0 };
        for _ in 0..3 {
            run.send().unwrap();
            run.core.tick();
        }
        assert_eq!(run.core.phase(), Phase::Running);
        assert_eq!(run.core.stage(), WatchdogStage::Fresh);
        run
    }

    /// A command answering `state_seq`.
    fn answer(&mut self, state_seq: u64) -> Result<(), CommandRejectError> {
        self.seq += 1;
        let mut c = JointCommand::zeroed(1, ControlLaw::None);
        c.seq = self.seq;
        c.state_seq = state_seq;
        c.tau[0] = 1.0;
        self.core.offer(&c)
    }

    /// A command answering the current state.
    fn send(&mut self) -> Result<(), CommandRejectError> {
        self.answer(self.core.state().seq)
    }
}

#[test]
fn a_gap_as_long_as_the_watchdogs_timeout_latches_loop_stalled_until_a_reset() {
    let mut run = Run::running();
    let before = run.core.state().seq;
    // Frozen for 1 s (SIGSTOP): the shell finds 999 whole periods missed.
    assert!(run.core.missed_cycles(999), "a first latch is reported");
    assert_eq!(
        run.core.latched().map(|l| l.code),
        Some(FaultCode::LoopStalled)
    );
    assert_eq!(run.core.counters().missed_cycles, 999);
    // The command the controller sent meanwhile answers the last state before the freeze:
    // whatever the gate says of it, the latched loop applies no torque of its.
    let _ = run.answer(before);
    // Quick stop, then disabled; published as a fault with the reason.
    run.core.tick();
    assert_eq!(run.core.hardware().last, PowerRequest::QuickStop);
    assert_eq!(run.core.applied_torque(), &[0.0]);
    for _ in 0..3 {
        run.core.tick();
    }
    assert_eq!(run.core.phase(), Phase::Disabled);
    let s = run.core.state();
    assert_eq!(s.fault(), Some(FaultCode::LoopStalled));
    assert!(s.is_holding());
    // Latched: enable is refused until a reset, and the reset does not enable.
    assert_eq!(
        run.core.operator(OperatorCommand::Enable as u32),
        Err(OperatorRequestError::FaultLatched(FaultCode::LoopStalled))
    );
    for _ in 0..3 {
        run.core.tick();
    }
    run.core.operator(OperatorCommand::Reset as u32).unwrap();
    run.core.tick();
    assert_eq!(run.core.latched(), None);
    assert_eq!(run.core.phase(), Phase::Disabled);
    run.core.operator(OperatorCommand::Enable as u32).unwrap();
}

#[test]
fn on_a_cabinet_the_threshold_is_the_watchdogs_timeout_in_cycles() {
    let mut run = Run::running();
    assert!(!run.core.missed_cycles(TIMEOUT - 1));
    assert_eq!(run.core.latched(), None);
    let mut run = Run::running();
    assert!(run.core.missed_cycles(TIMEOUT));
    assert_eq!(
        run.core.latched().map(|l| l.code),
        Some(FaultCode::LoopStalled)
    );
}

#[test]
fn a_gap_while_disabled_latches_nothing() {
    let mut run = Run::running();
    run.core.operator(OperatorCommand::Disable as u32).unwrap();
    for _ in 0..3 {
        run.core.tick();
    }
    assert_eq!(run.core.phase(), Phase::Disabled);
    assert!(!run.core.missed_cycles(10_000));
    assert_eq!(run.core.latched(), None);
    run.core.operator(OperatorCommand::Enable as u32).unwrap();
}

#[test]
fn a_short_gap_ages_nothing_but_a_long_one_latches() {
    let mut s = settings();
    s.watchdog.stall_cycles = 100;
    let mut run = Run::running_with(s.clone());
    let before = run.core.state().seq;
    assert!(!run.core.missed_cycles(50));
    assert_eq!(run.core.counters().missed_cycles, 50);
    // The simulated arm did not move meanwhile: the answer to the last state is fresh.
    assert_eq!(run.answer(before), Ok(()));
    run.core.tick();
    assert_eq!(run.core.stage(), WatchdogStage::Fresh);
    assert_eq!(run.core.latched(), None);
    let mut run = Run::running_with(s);
    assert!(run.core.missed_cycles(100));
    assert_eq!(
        run.core.latched().map(|l| l.code),
        Some(FaultCode::LoopStalled)
    );
}

#[test]
fn a_stall_bound_of_zero_is_refused_naming_the_field() {
    let mut s = settings();
    s.watchdog.stall_cycles = 0;
    let e = s.validate(1).unwrap_err();
    assert!(e.to_string().contains("stall"), "{e}");
}
