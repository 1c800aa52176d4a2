//! The enabling sequence, all axes in lock-step.
//!
//! Every axis gets the same controlword each cycle, and the sequence moves on only when EVERY
//! axis has reached the step's state:
//!
//! 1. wait for switch-on disabled (disable voltage 0x00; a drive in fault aborts the sequence —
//!    it is reset only on an operator request);
//! 2. shutdown (0x06) → ready to switch on;
//! 3. switch on (0x07) → switched on;
//! 4. enable operation (0x0F) with target torque 0 → operation enabled, mode display = CST;
//! 5. wait the brake-release delay with torque 0;
//! 6. ramp the torque in linearly over the ramp time;
//! 7. enabled.
//!
//! If the whole sequence takes longer than the timeout, it fails and the bridge goes back to
//! disabled.
//!
//! # Examples
//!
//! ```
//! use arm_bridge::enable::{EnableSequence, EnableStatus};
//! use arm_bridge::cia402::State;
//! let mut seq = EnableSequence::new(0.1, 0.05, 2.0);
//! let step = seq.step(&[State::SwitchOnDisabled; 2], true, 0.0);
//! assert_eq!(step.controlword, 0x06); // shutdown next
//! assert_eq!(step.status, EnableStatus::InProgress);
//! ```

use crate::cia402::{Command, State};

/// Where the sequence is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EnableStep {
    /// Waiting for every axis in switch-on disabled.
    WaitSwitchOnDisabled,
    /// Shutdown sent; waiting for ready to switch on.
    Shutdown,
    /// Switch on sent; waiting for switched on.
    SwitchOn,
    /// Enable operation sent with torque 0; waiting for operation enabled (and CST displayed).
    EnableOperation,
    /// All axes enabled; torque held at 0 while the brakes open.
    BrakeRelease,
    /// Torque ramping in.
    Ramp,
    /// Done.
    Enabled,
}

/// The outcome of one step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EnableStatus {
    /// Still going.
    InProgress,
    /// Every axis enabled, torque fully ramped in.
    Enabled,
    /// An axis is in fault (0-based index): the sequence stops.
    DriveFault(usize),
    /// The timeout passed; go back to disabled.
    TimedOut,
}

/// What to send this cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EnableAction {
    /// The controlword for every axis.
    pub controlword: u16,
    /// Scale of the commanded torque, 0..=1 (0 until the brakes are open).
    pub torque_scale: f64,
    /// The outcome.
    pub status: EnableStatus,
}

/// The lock-step enabling sequence; see the module doc.
#[derive(Debug, Clone)]
pub struct EnableSequence {
    step: EnableStep,
    brake_release_s: f64,
    ramp_s: f64,
    timeout_s: f64,
    start_s: Option<f64>,
    step_start_s: f64,
}

impl EnableSequence {
    /// A sequence with these times, s.
    pub fn new(brake_release_s: f64, ramp_s: f64, timeout_s: f64) -> Self {
        EnableSequence {
            step: EnableStep::WaitSwitchOnDisabled,
            brake_release_s,
            ramp_s,
            timeout_s,
            start_s: None,
            step_start_s: 0.0,
        }
    }

    /// The current step.
    pub fn current(&self) -> EnableStep {
        self.step
    }

    fn go(&mut self, step: EnableStep, t: f64) {
        self.step = step;
        self.step_start_s = t;
    }

    /// One cycle at time `t_s` (s, any monotonic origin) with the axes' decoded `states` and
    /// whether every axis displays CST (`mode_ok`).
    pub fn step(&mut self, states: &[State], mode_ok: bool, t_s: f64) -> EnableAction {
        let start = *self.start_s.get_or_insert(t_s);
        let all = |s: State| states.iter().all(|x| *x == s);
        if let Some(k) = states.iter().position(|s| s.is_fault()) {
            return EnableAction {
                controlword: Command::DisableVoltage.controlword(),
                torque_scale: 0.0,
                status: EnableStatus::DriveFault(k),
            };
        }
        if self.step != EnableStep::Enabled && t_s - start > self.timeout_s {
            return EnableAction {
                controlword: Command::DisableVoltage.controlword(),
                torque_scale: 0.0,
                status: EnableStatus::TimedOut,
            };
        }
        // Advance as far as the feedback allows this cycle.
        if self.step == EnableStep::WaitSwitchOnDisabled && all(State::SwitchOnDisabled) {
            self.go(EnableStep::Shutdown, t_s);
        }
        if self.step == EnableStep::Shutdown && all(State::ReadyToSwitchOn) {
            self.go(EnableStep::SwitchOn, t_s);
        }
        if self.step == EnableStep::SwitchOn && all(State::SwitchedOn) {
            self.go(EnableStep::EnableOperation, t_s);
        }
        if self.step == EnableStep::EnableOperation && all(State::OperationEnabled) && mode_ok {
            self.go(EnableStep::BrakeRelease, t_s);
        }
        if self.step == EnableStep::BrakeRelease && t_s - self.step_start_s >= self.brake_release_s
        {
            self.go(EnableStep::Ramp, t_s);
        }
        let mut scale = 0.0;
        if self.step == EnableStep::Ramp {
            let r = if self.ramp_s > 0.0 {
                (t_s - self.step_start_s) / self.ramp_s
            } else {
                1.0
            };
            if r >= 1.0 {
                self.go(EnableStep::Enabled, t_s);
            } else {
                scale = r.max(0.0);
            }
        }
        let powered_steps = matches!(
            self.step,
            EnableStep::BrakeRelease | EnableStep::Ramp | EnableStep::Enabled
        );
        if powered_steps && !all(State::OperationEnabled) {
            // An axis dropped out while the brakes opened: treat it as a fault of that axis.
            let k = states
                .iter()
                .position(|s| *s != State::OperationEnabled)
                .unwrap_or(0);
            return EnableAction {
                controlword: Command::DisableVoltage.controlword(),
                torque_scale: 0.0,
                status: EnableStatus::DriveFault(k),
            };
        }
        let (cw, status) = match self.step {
            EnableStep::WaitSwitchOnDisabled => (Command::DisableVoltage, EnableStatus::InProgress),
            EnableStep::Shutdown => (Command::Shutdown, EnableStatus::InProgress),
            EnableStep::SwitchOn => (Command::SwitchOn, EnableStatus::InProgress),
            EnableStep::EnableOperation | EnableStep::BrakeRelease | EnableStep::Ramp => {
                (Command::EnableOperation, EnableStatus::InProgress)
            }
            EnableStep::Enabled => {
                scale = 1.0;
                (Command::EnableOperation, EnableStatus::Enabled)
            }
        };
        EnableAction {
            controlword: cw.controlword(),
            torque_scale: scale,
            status,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cia402::next_state;

    /// Runs the sequence against two ideal drives driven by the CiA 402 table, 1 ms per cycle.
    /// Returns (time each step was first reached, torque scale per cycle).
    fn run(sut: &mut EnableSequence, cycles: usize) -> (Vec<(EnableStep, f64)>, Vec<f64>) {
        let mut states = [State::SwitchOnDisabled; 2];
        let mut prev_cw = 0;
        let mut seen = vec![];
        let mut scales = vec![];
        for k in 0..cycles {
            let t = k as f64 * 0.001;
            let a = sut.step(&states, true, t);
            if seen.last().map(|(s, _)| *s) != Some(sut.current()) {
                seen.push((sut.current(), t));
            }
            scales.push(a.torque_scale);
            for s in states.iter_mut() {
                *s = next_state(*s, a.controlword, prev_cw, false);
            }
            prev_cw = a.controlword;
        }
        (seen, scales)
    }

    #[test]
    fn enabling_walks_every_axis_through_the_cia402_states_in_lock_step() {
        let mut sut = EnableSequence::new(0.1, 0.05, 2.0);
        let (seen, _) = run(&mut sut, 300);
        let steps: Vec<EnableStep> = seen.iter().map(|(s, _)| *s).collect();
        assert_eq!(
            steps,
            vec![
                EnableStep::Shutdown,
                EnableStep::SwitchOn,
                EnableStep::EnableOperation,
                EnableStep::BrakeRelease,
                EnableStep::Ramp,
                EnableStep::Enabled
            ]
        );
    }

    #[test]
    fn torque_stays_zero_through_the_brake_release_delay_then_ramps_in() {
        let mut sut = EnableSequence::new(0.1, 0.05, 2.0);
        let (seen, scales) = run(&mut sut, 300);
        let t_brake = seen
            .iter()
            .find(|(s, _)| *s == EnableStep::BrakeRelease)
            .unwrap()
            .1;
        let k_brake = (t_brake / 0.001).round() as usize;
        // Zero torque up to and through the whole delay.
        for (k, s) in scales.iter().enumerate().take(k_brake + 100) {
            assert_eq!(*s, 0.0, "cycle {k}");
        }
        // Then a monotone ramp to 1 within the ramp time (+1 cycle).
        let ramp = &scales[k_brake + 100..k_brake + 152];
        assert!(ramp.windows(2).all(|w| w[1] >= w[0]));
        assert!(
            ramp[25] > 0.3 && ramp[25] < 0.7,
            "half-way ≈ 0.5: {}",
            ramp[25]
        );
        assert_eq!(*scales.last().unwrap(), 1.0);
    }

    #[test]
    fn a_sequence_that_cannot_progress_times_out_back_to_disabled() {
        let mut sut = EnableSequence::new(0.1, 0.05, 0.5);
        let mut last = None;
        for k in 0..600 {
            // The drives stay in ready to switch on and never answer disable voltage.
            let a = sut.step(
                &[State::ReadyToSwitchOn, State::ReadyToSwitchOn],
                true,
                k as f64 * 0.001,
            );
            last = Some(a);
            if a.status != EnableStatus::InProgress {
                break;
            }
        }
        let a = last.unwrap();
        assert_eq!(a.status, EnableStatus::TimedOut);
        assert_eq!(a.controlword, 0x00);
    }

    #[test]
    fn a_faulted_axis_stops_the_sequence_and_names_the_axis() {
        let mut sut = EnableSequence::new(0.1, 0.05, 2.0);
        let a = sut.step(&[State::SwitchOnDisabled, State::Fault], true, 0.0);
        assert_eq!(a.status, EnableStatus::DriveFault(1));
        assert_eq!(a.torque_scale, 0.0);
    }

    #[test]
    fn enable_waits_for_cst_in_the_mode_display() {
        let mut sut = EnableSequence::new(0.0, 0.0, 2.0);
        let oe = [State::OperationEnabled; 2];
        sut.step(&[State::SwitchOnDisabled; 2], true, 0.0);
        sut.step(&[State::ReadyToSwitchOn; 2], true, 0.001);
        sut.step(&[State::SwitchedOn; 2], true, 0.002);
        let a = sut.step(&oe, false, 0.003);
        assert_eq!(sut.current(), EnableStep::EnableOperation);
        assert_eq!(a.torque_scale, 0.0);
        let a = sut.step(&oe, true, 0.004);
        assert_eq!(a.status, EnableStatus::Enabled);
    }
}
