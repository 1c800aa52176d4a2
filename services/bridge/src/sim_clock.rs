//! [`SimulatedClock`]: a drive line on simulated time, for lockstep runs of an emulated cabinet
//! (`arm launch sim --cabinet …`: the simulator that predicts the cabinet).
//!
//! It wraps the [`Hardware`] the realtime bridge runs (a [`crate::drives::DriveLine`] over an
//! [`crate::emulated::EmulatedBus`]) and changes two things, nothing else:
//!
//! - **Stamps** are simulated time, as the plant's: the state after the k-th tick of the loop is
//!   stamped `k · period` (the first state 0), instead of `CLOCK_MONOTONIC`.
//! - **The drives' power-up before torque** — the CiA 402 transitions and the brake release,
//!   cycles in which no torque reaches the joints — runs inside the tick that answers the
//!   enable: the bus exchanges those cycles (the drives step through their states, the brakes
//!   hold the arm, the arm's own time and its disturbances advance), and the loop's next state
//!   is the first in which the drives apply torque. The torque ramp that follows is published
//!   cycle by cycle, as on the cabinet.
//!
//! Why the second: on the cabinet a trajectory starts at the first state that applies torque
//! (the planner waits for it in realtime), after the brake release. In lockstep the planner
//! plans on state 0 and the controller answers nothing before it holds a plan, so the cycles
//! before torque cannot be answered one by one without a plan that has already started. Hidden
//! in one tick, they cost the loop nothing it could act on (no torque reaches the joints), and
//! the trajectory starts where it does on the cabinet: at the onset of torque.
//!
//! Nothing here allocates; the hidden cycles are bounded by `max_hidden_cycles` (the drive
//! line's own enable timeout ends them sooner).

use arm_loop::{Actuation, Counter, Feedback, Hardware, Power, PowerRequest};

/// A [`Hardware`] on simulated time; see the module doc.
pub struct SimulatedClock<H> {
    inner: H,
    period_ns: u64,
    ticks: u64,
    max_hidden_cycles: u64,
    hidden_cycles: u64,
    pending: Option<Feedback>,
    last: Feedback,
}

impl<H: Hardware> SimulatedClock<H> {
    /// `inner` ticked every `period_ns` of simulated time; at most `max_hidden_cycles` cycles
    /// before torque run inside one tick (see the module doc).
    pub fn new(inner: H, period_ns: u64, max_hidden_cycles: u64) -> Self {
        SimulatedClock {
            inner,
            period_ns,
            ticks: 0,
            max_hidden_cycles,
            hidden_cycles: 0,
            pending: None,
            last: Feedback::default(),
        }
    }

    /// The wrapped hardware.
    pub fn inner(&self) -> &H {
        &self.inner
    }

    /// The wrapped hardware, mutably (shutdown, fault injection in tests).
    pub fn inner_mut(&mut self) -> &mut H {
        &mut self.inner
    }

    /// Cycles exchanged inside enabling ticks so far (the power-up before torque).
    pub fn hidden_cycles(&self) -> u64 {
        self.hidden_cycles
    }
}

/// `fb` ready for the next read: the last values kept (a stale cycle leaves them), this cycle's
/// events cleared (as the loop core hands it over).
fn next_read(fb: &Feedback) -> Feedback {
    Feedback {
        fault: None,
        enable_timed_out: false,
        ..*fb
    }
}

/// True while powering up and not yet applying torque.
fn before_torque(power: Power) -> bool {
    matches!(power, Power::Enabling { torque_scale } if torque_scale <= 0.0)
}

impl<H: Hardware> Hardware for SimulatedClock<H> {
    fn n(&self) -> usize {
        self.inner.n()
    }

    fn simulated(&self) -> bool {
        true
    }

    fn write(&mut self, act: &Actuation) {
        self.ticks += 1;
        self.pending = None;
        self.inner.write(act);
        if act.request != PowerRequest::Enable {
            return;
        }
        // The reset pulse is the core's business once; repeated cycles only carry the request.
        let again = Actuation {
            fault_reset: false,
            ..*act
        };
        let mut fb = next_read(&self.last);
        self.inner.read(&mut fb);
        let mut fault = fb.fault;
        let mut timed_out = fb.enable_timed_out;
        let mut left = self.max_hidden_cycles;
        while before_torque(fb.power) && fault.is_none() && !timed_out && left > 0 {
            self.inner.write(&again);
            fb = next_read(&fb);
            self.inner.read(&mut fb);
            fault = fault.or(fb.fault);
            timed_out |= fb.enable_timed_out;
            self.hidden_cycles += 1;
            left -= 1;
        }
        fb.fault = fault;
        fb.enable_timed_out = timed_out;
        self.pending = Some(fb);
    }

    fn prepare(&mut self) {
        self.inner.prepare();
    }

    fn read(&mut self, fb: &mut Feedback) {
        match self.pending.take() {
            Some(p) => *fb = p,
            None => self.inner.read(fb),
        }
        fb.stamp_ns = self.ticks * self.period_ns;
        self.last = *fb;
    }

    fn counters(&self) -> [Option<Counter>; 4] {
        self.inner.counters()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cabinet::Cabinet;
    use crate::drives::{loop_settings, DriveLine};
    use crate::emulated::{EmulatedBus, RigidRotors};
    use arm_interfaces::{JointCommand, OperatorCommand, StatusBits};
    use arm_loop::LoopCore;

    type Line = SimulatedClock<DriveLine<EmulatedBus>>;

    fn cabinet() -> Cabinet {
        let text = std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../launch/cabinets/emulated.toml"
        ))
        .unwrap();
        Cabinet::from_toml(&text, "emulated.toml").unwrap()
    }

    fn sut() -> LoopCore<Line> {
        let c = cabinet();
        let rotors = RigidRotors::new(&[1.0; 6], &[0.5; 6], &[0.0; 6]);
        let bus = EmulatedBus::from_cabinet(&c, Box::new(rotors));
        let (line, _) = DriveLine::open(bus, &c).unwrap();
        let mut settings = loop_settings(&c, None);
        settings.lockstep = true;
        LoopCore::new(SimulatedClock::new(line, c.cycle_ns(), 10_000), settings)
    }

    /// Answers the current state with `tau` on every joint and ticks once.
    fn answer_and_tick(core: &mut LoopCore<Line>, seq: u64, tau: f64) {
        let s = *core.state();
        let mut cmd = JointCommand::zeroed(6, arm_interfaces::ControlLaw::Pd);
        cmd.seq = seq + 1;
        cmd.state_seq = s.seq;
        cmd.state_stamp_ns = s.stamp_ns;
        cmd.tau[..6].fill(tau);
        core.offer(&cmd).unwrap();
        core.tick();
    }

    #[test]
    fn stamps_are_simulated_time_from_zero_and_the_state_after_the_enable_applies_torque() {
        let mut core = sut();
        assert_eq!(core.state().stamp_ns, 0);
        core.operator(OperatorCommand::Enable as u32).unwrap();
        answer_and_tick(&mut core, 0, 1.0);
        let s = *core.state();
        assert_eq!(s.stamp_ns, 1_000_000, "one tick of simulated time");
        assert!(
            s.status_bits().has(StatusBits::ENABLED),
            "the first state after the enable applies torque: {:?}",
            s.status_bits()
        );
        // The CiA 402 transitions and the 0.1 s brake release ran inside that tick.
        let hidden = core.hardware().hidden_cycles();
        assert!((100..=110).contains(&hidden), "{hidden} hidden cycles");
        for k in 1..60 {
            answer_and_tick(&mut core, k, 1.0);
            assert_eq!(core.state().stamp_ns, (k + 1) * 1_000_000);
        }
        assert_eq!(
            core.hardware().hidden_cycles(),
            hidden,
            "only at the enable"
        );
    }

    #[test]
    fn a_lost_frame_keeps_the_last_sample_on_simulated_time() {
        let mut core = sut();
        core.operator(OperatorCommand::Enable as u32).unwrap();
        for k in 0..20 {
            answer_and_tick(&mut core, k, 2.0);
        }
        let before = *core.state();
        assert!(before.q[0] != 0.0, "the rotor moved");
        let bus = core.hardware_mut().inner_mut().transport_mut();
        bus.inject(crate::emulated::InjectedFault::Drop { cycles: 1 });
        answer_and_tick(&mut core, 20, 2.0);
        let s = *core.state();
        assert_eq!(s.q, before.q, "a stale cycle keeps the last sample");
        assert_eq!(s.stamp_ns, before.stamp_ns, "and the time it was taken");
        assert_eq!(s.seq, before.seq + 1);
        assert!(
            s.status_bits().has(StatusBits::ENABLED),
            "one lost frame is no fault"
        );
    }

    #[test]
    fn two_lines_given_the_same_commands_publish_the_same_states() {
        let run = || {
            let mut core = sut();
            core.operator(OperatorCommand::Enable as u32).unwrap();
            let mut states = Vec::new();
            for k in 0..300 {
                answer_and_tick(&mut core, k, 0.5 * (k as f64 * 0.01).sin());
                states.push(*core.state());
            }
            states
        };
        let (a, b) = (run(), run());
        for (x, y) in a.iter().zip(&b) {
            let strip = |s: &arm_interfaces::JointState| arm_interfaces::JointState {
                publish_mono_ns: 0,
                ..*s
            };
            assert_eq!(strip(x), strip(y));
        }
    }
}
