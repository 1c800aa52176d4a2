//! [`LoopCore`]: the state machine every clock master runs — gate, watchdog, limits, latch,
//! reset, operator requests and the published [`JointState`] — around a [`Hardware`].
//!
//! One cycle ([`LoopCore::tick`]):
//! 1. the shell has offered every received command ([`LoopCore::offer`]) and operator request
//!    ([`LoopCore::operator`]);
//! 2. the watchdog picks this cycle's torque: the newest accepted command (*fresh*), the last one
//!    again for up to `reuse_cycles` missed cycles (*reuse*), then a position hold with gravity
//!    compensation (*hold*, not latched: commands resume control), and past `timeout_cycles` a
//!    latched `CommandTimeout` (*timed out*);
//! 3. the limits: |τ| is clamped, the applied torque moves by at most the slew limit per
//!    cycle, and outside a soft position limit no torque pushes further out (cut at once);
//!    further out than the hard margin (`position_margin_rad`) while powered, the loop latches
//!    `PositionLimit` on that joint;
//! 4. [`Hardware::write`] then [`Hardware::read`];
//! 5. the checks on the feedback (impossible position jumps, over-speed, the hardware's own
//!    faults) and the power transitions; then the state to publish ([`LoopCore::state`]).
//!
//! Life cycle: the loop starts **disabled** and enables only on an operator `Enable` (the
//! supervisor sends it); the watchdog arms once the hardware applies torque. A fault latches
//! with its reason and joint, stops the hardware (quick stop, then power off) and refuses enable
//! until a `Reset`, which is accepted only once disabled and with no torque commanded, and which
//! never enables. The e-stop latches too; releasing it restarts nothing. A stop request
//! ([`LoopCore::request_stop`], SIGTERM) runs the same stop; [`LoopCore::is_stopped`] says when
//! it is done.
//!
//! Time is counted in cycles. A realtime shell that finds its own tick late by whole periods
//! says so ([`LoopCore::missed_cycles`]): on wall-clock hardware (a cabinet) the watchdog and
//! the gate's freshness count them, and a gap of `stall_cycles` (a cabinet's watchdog timeout,
//! a simulator's 0.1 s) while powered latches [`FaultCode::LoopStalled`].
//!
//! Nothing here allocates after [`LoopCore::new`].

// Joint-indexed loops over several parallel fixed-size arrays read best with an index.
#![allow(clippy::needless_range_loop)]

mod operator;
mod watchdog;

use crate::gate::{CommandGate, CommandRejectError, GateCounters};
use crate::hardware::{Actuation, Feedback, Hardware, Power, PowerRequest};
use crate::settings::LoopSettings;
use arm_interfaces::{FaultCode, JointCommand, JointState, LaunchKey, StatusBits, MAX_JOINTS};

/// The loop's phase.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// Powered off, brakes engaged. The start state.
    Disabled,
    /// The hardware runs its enabling sequence.
    Enabling,
    /// Powered, commands applied (or reused / held by the watchdog).
    Running,
    /// Stopping: a quick stop (`quick = true`) or a plain power-down, until the hardware reports
    /// disabled.
    Stopping {
        /// Quick stop (a fault, the e-stop, a stop request) rather than an operator disable.
        quick: bool,
    },
}

impl Phase {
    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            Phase::Disabled => "disabled",
            Phase::Enabling => "enabling",
            Phase::Running => "running",
            Phase::Stopping { quick: true } => "quick-stopping",
            Phase::Stopping { quick: false } => "disabling",
        }
    }

    /// A number for diagnostics counters (0 disabled … 4 disabling).
    pub fn index(self) -> u64 {
        match self {
            Phase::Disabled => 0,
            Phase::Enabling => 1,
            Phase::Running => 2,
            Phase::Stopping { quick: true } => 3,
            Phase::Stopping { quick: false } => 4,
        }
    }
}

/// The watchdog stage of the last cycle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WatchdogStage {
    /// A new valid command this cycle (or the watchdog is not armed).
    Fresh,
    /// Missed cycles within `reuse_cycles`: the last torque is reused.
    Reuse,
    /// Past `reuse_cycles`, within `timeout_cycles`: position hold.
    Hold,
    /// Past `timeout_cycles`: latched timeout.
    TimedOut,
}

/// A latched fault: why, and on which joint (0-based) if one.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Latch {
    /// The reason.
    pub code: FaultCode,
    /// The 0-based joint, if the fault is a joint's.
    pub joint: Option<usize>,
}

/// Why an operator request was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum OperatorRequestError {
    /// The request's value is not an [`OperatorCommand`].
    #[error("unknown operator command {0}")]
    Unknown(u32),
    /// Enable while a fault is latched.
    #[error("cannot enable: fault '{0}' is latched (reset first)")]
    FaultLatched(FaultCode),
    /// Enable or reset while the e-stop is engaged.
    #[error("the e-stop is engaged (release it, reset, then enable)")]
    EStopEngaged,
    /// Enable while not disabled.
    #[error("cannot enable while {0}")]
    NotDisabled(&'static str),
    /// Reset while torque is commanded.
    #[error("reset refused: the commanded torque is not zero")]
    TorqueCommanded,
    /// Reset while the hardware is still stopping.
    #[error("reset refused: still stopping")]
    StillStopping,
    /// A stop was requested (the process is exiting).
    #[error("refused: the loop is stopping")]
    Stopping,
    /// Enable, reset or e-stop release not signed with the launch's key: not from the
    /// supervisor. Disable and e-stop engage are obeyed from anyone.
    #[error("foreign operator request refused: only the launch's supervisor may enable, reset or release")]
    Foreign,
}

/// Foreign commands (not signed with the launch's key) that latch
/// [`FaultCode::ForeignCommands`]: the launched controller never sends one, so a few are a
/// stream from another process, not noise.
pub const FOREIGN_COMMANDS_LATCH: u64 = 3;

/// The core's own counters (the gate's are in [`GateCounters`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct LoopCounters {
    /// Cycles run.
    pub cycles: u64,
    /// Faults latched.
    pub faults: u64,
    /// Cycles whose feedback was not a fresh sample.
    pub stale_feedback: u64,
    /// Feedback samples rejected as impossible jumps.
    pub feedback_jumps: u64,
    /// Cycles in which the slew limit changed the torque.
    pub slew_limited: u64,
    /// Cycles in which a soft position limit cut the torque.
    pub position_limited: u64,
    /// Enable, reset or release requests refused as foreign (not signed by the supervisor).
    pub foreign_requests: u64,
    /// Clock cycles the loop missed (a realtime clock master frozen or starved of the CPU:
    /// [`LoopCore::missed_cycles`]).
    pub missed_cycles: u64,
    /// Per joint: cycles in which a soft position limit or the clamp changed its torque.
    pub clamped: [u64; MAX_JOINTS],
    /// Per joint: cycles in which the slew limit changed its torque.
    pub slewed: [u64; MAX_JOINTS],
}

/// The loop core; see the module doc.
pub struct LoopCore<H> {
    hw: H,
    settings: LoopSettings,
    n: usize,
    phase: Phase,
    cycle: u64,
    gate: CommandGate,
    latched: Option<Latch>,
    info: FaultCode,
    estop: bool,
    stop_requested: bool,
    fault_reset: bool,
    ever_enabled: bool,
    // The newest accepted command.
    target: [f64; MAX_JOINTS],
    target_zero: bool,
    have_target: bool,
    new_command: bool,
    answers: u64,
    last_accept_cycle: Option<u64>,
    // The watchdog.
    missed: u64,
    stage: WatchdogStage,
    hold_q: [f64; MAX_JOINTS],
    applied: [f64; MAX_JOINTS],
    // Feedback.
    fb: Feedback,
    q: [f64; MAX_JOINTS],
    qd: [f64; MAX_JOINTS],
    /// When `q` and `qd` were sampled, ns: a stale cycle publishes them with their own time.
    sample_stamp_ns: u64,
    have_feedback: bool,
    cycles_since_fresh: u64,
    at_limit: bool,
    counters: LoopCounters,
    state: JointState,
}

impl<H: Hardware> LoopCore<H> {
    /// A disabled loop around `hw`; state 0 is the hardware's current feedback.
    ///
    /// # Panics
    /// If the settings are out of bounds ([`LoopSettings::validate`] first, to get an error).
    pub fn new(mut hw: H, settings: LoopSettings) -> Self {
        let n = hw.n();
        if let Err(e) = settings.validate(n) {
            panic!("invalid loop settings: {e}");
        }
        let mut fb = Feedback::default();
        hw.read(&mut fb);
        let gate = CommandGate::new(
            &settings.limits.tau_max_nm[..n],
            settings.watchdog.command_max_age_cycles,
        );
        let mut core = LoopCore {
            hw,
            settings,
            n,
            phase: Phase::Disabled,
            cycle: 0,
            gate,
            latched: None,
            info: FaultCode::NotEnabled,
            estop: false,
            stop_requested: false,
            fault_reset: false,
            ever_enabled: false,
            target: [0.0; MAX_JOINTS],
            target_zero: true,
            have_target: false,
            new_command: false,
            answers: u64::MAX,
            last_accept_cycle: None,
            missed: 0,
            stage: WatchdogStage::Fresh,
            hold_q: [0.0; MAX_JOINTS],
            applied: [0.0; MAX_JOINTS],
            fb,
            q: fb.q,
            qd: fb.qd,
            sample_stamp_ns: fb.stamp_ns,
            have_feedback: fb.fresh,
            cycles_since_fresh: 0,
            at_limit: false,
            counters: LoopCounters::default(),
            state: JointState::zeroed(n),
        };
        core.state.tau_measured = fb.tau_measured;
        core.state.tau_env = fb.tau_env;
        core.at_limit = core.outside_soft_limits() || fb.at_limit;
        core.publish_fields();
        core
    }

    /// The state to publish (`publish_mono_ns` and `loop_latency_ns` are the shell's).
    pub fn state(&self) -> &JointState {
        &self.state
    }

    /// The hardware.
    pub fn hardware(&self) -> &H {
        &self.hw
    }

    /// The hardware, mutably (fault injection in tests, shutdown in the shell).
    pub fn hardware_mut(&mut self) -> &mut H {
        &mut self.hw
    }

    /// The settings.
    pub fn settings(&self) -> &LoopSettings {
        &self.settings
    }

    /// The phase.
    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// The watchdog stage of the last cycle.
    pub fn stage(&self) -> WatchdogStage {
        self.stage
    }

    /// The latched fault, if any.
    pub fn latched(&self) -> Option<Latch> {
        self.latched
    }

    /// True while the e-stop is engaged.
    pub fn estop(&self) -> bool {
        self.estop
    }

    /// True once the loop was enabled at least once.
    pub fn ever_enabled(&self) -> bool {
        self.ever_enabled
    }

    /// True while powered toward the joints: enabling or running.
    pub fn is_active(&self) -> bool {
        matches!(self.phase, Phase::Enabling | Phase::Running)
    }

    /// The command-stream counters.
    pub fn gate_counters(&self) -> GateCounters {
        self.gate.counters
    }

    /// The core's counters.
    pub fn counters(&self) -> LoopCounters {
        self.counters
    }

    /// The joint torque applied by the last cycle (after every limit), N·m.
    pub fn applied_torque(&self) -> &[f64] {
        &self.applied[..self.n]
    }

    /// The last feedback the hardware gave.
    pub fn feedback(&self) -> &Feedback {
        &self.fb
    }

    /// True if a new accepted command answers the current state (`state_seq == seq`): the
    /// lockstep shell ticks then.
    pub fn answered(&self) -> bool {
        self.new_command && self.answers == self.state.seq
    }

    /// True once a stop was requested and the hardware is disabled.
    pub fn is_stopped(&self) -> bool {
        self.stop_requested && self.phase == Phase::Disabled
    }

    /// The core accepts commands and enable/reset/release requests only when signed with
    /// `key` (the launch's); `None` (a process started by hand) checks no tag.
    pub fn with_key(mut self, key: Option<LaunchKey>) -> Self {
        self.gate = self.gate.with_key(key);
        self
    }

    /// Offers a received command to the gate; an accepted one becomes the target torque.
    /// [`FOREIGN_COMMANDS_LATCH`] foreign commands latch [`FaultCode::ForeignCommands`].
    pub fn offer(&mut self, cmd: &JointCommand) -> Result<(), CommandRejectError> {
        let r = self.gate.check(cmd, self.state.seq);
        if matches!(r, Err(CommandRejectError::Foreign { .. }))
            && self.gate.counters.foreign >= FOREIGN_COMMANDS_LATCH
            && self.latched.is_none()
        {
            self.latch(FaultCode::ForeignCommands, None);
            self.publish_status();
        }
        if r.is_ok() {
            let n = self.n;
            self.target[..n].copy_from_slice(&cmd.tau[..n]);
            self.target_zero = cmd.tau[..n].iter().all(|t| *t == 0.0);
            self.have_target = true;
            self.new_command = true;
            self.answers = cmd.state_seq;
            self.last_accept_cycle = Some(self.cycle);
            self.state.last_command_seq = cmd.seq;
        }
        self.state.commands_rejected = self.gate.counters.rejected;
        self.state.sequence_gaps = self.gate.counters.sequence_gaps;
        r
    }

    /// Runs one cycle (see the module doc) and returns the new state (`seq` + 1).
    pub fn tick(&mut self) -> &JointState {
        self.cycle += 1;
        self.counters.cycles += 1;
        let new = std::mem::replace(&mut self.new_command, false);
        let mut tau = [0.0; MAX_JOINTS];
        let request = match self.phase {
            Phase::Disabled => PowerRequest::Disable,
            Phase::Enabling | Phase::Running => {
                let armed = self.phase == Phase::Running || self.fb.power.applies_torque();
                self.watchdog_torque(new, armed, &mut tau);
                if self.stage == WatchdogStage::TimedOut {
                    self.latch(FaultCode::CommandTimeout, None);
                    tau = [0.0; MAX_JOINTS];
                    PowerRequest::QuickStop
                } else {
                    PowerRequest::Enable
                }
            }
            Phase::Stopping { quick: true } => PowerRequest::QuickStop,
            Phase::Stopping { quick: false } => PowerRequest::Disable,
        };
        self.state.limited = 0;
        if request == PowerRequest::Enable {
            self.state.limited = self.limit(&mut tau);
        } else {
            self.applied = [0.0; MAX_JOINTS];
        }
        let act = Actuation {
            request,
            tau: self.applied,
            fault_reset: std::mem::take(&mut self.fault_reset),
        };
        self.hw.write(&act);
        let mut fb = self.fb;
        fb.fault = None;
        fb.enable_timed_out = false;
        self.hw.read(&mut fb);
        self.fb = fb;
        self.check_feedback();
        self.check_position_margin();
        self.power_transitions();
        self.at_limit = self.outside_soft_limits() || self.fb.at_limit;
        self.state.seq += 1;
        self.publish_fields();
        &self.state
    }

    /// The realtime shell's word that `cycles` whole periods passed without a tick (the process
    /// was stopped, or starved of the CPU): call it before offering the next cycle's commands.
    ///
    /// While powered, a gap of `stall_cycles` or more (the cabinet's watchdog timeout: the
    /// commands it holds are older than that, and a real arm went on moving meanwhile)
    /// latches [`FaultCode::LoopStalled`] — quick stop, then disable, until a reset — and
    /// returns true on the first latch. A shorter gap ages nothing: a simulator's arm waited
    /// with its loop, and a cabinet's drives held the last torque meanwhile, the newest command
    /// being the best there is (counting such gaps put a position hold after every late wake on
    /// a loaded host). Lockstep has no wall-clock meaning: its shell never calls this.
    pub fn missed_cycles(&mut self, cycles: u64) -> bool {
        if cycles == 0 {
            return false;
        }
        self.counters.missed_cycles += cycles;
        let w = self.settings.watchdog;
        if self.is_active() && cycles >= w.stall_cycles {
            let first = self.latched.is_none();
            self.latch(FaultCode::LoopStalled, None);
            self.publish_status();
            return first;
        }
        false
    }

    /// The hardware's faults, impossible jumps and over-speed; the new sample if it is sound.
    fn check_feedback(&mut self) {
        let fb = self.fb;
        if let Some(f) = fb.fault {
            self.latch(f.code, f.joint);
        }
        self.cycles_since_fresh += 1;
        if !fb.fresh {
            self.counters.stale_feedback += 1;
            return;
        }
        let l = &self.settings.limits;
        let dt = self.settings.period_ns as f64 * 1e-9;
        let jump = (0..self.n).find(|&j| {
            let bound = l.feedback_jump_factor
                * l.velocity_max_rad_s[j]
                * dt
                * self.cycles_since_fresh.max(1) as f64;
            self.have_feedback && (fb.q[j] - self.q[j]).abs() > bound
        });
        if let Some(j) = jump {
            self.counters.feedback_jumps += 1;
            self.latch(FaultCode::FeedbackFault, Some(j));
            return;
        }
        self.q = fb.q;
        self.qd = fb.qd;
        self.sample_stamp_ns = fb.stamp_ns;
        self.state.tau_measured = fb.tau_measured;
        self.state.tau_env = fb.tau_env;
        self.have_feedback = true;
        self.cycles_since_fresh = 0;
        if self.latched.is_none() {
            if let Some(j) =
                (0..self.n).find(|&j| self.qd[j].abs() > self.settings.limits.velocity_max_rad_s[j])
            {
                self.latch(FaultCode::OverSpeed, Some(j));
            }
        }
    }

    /// Past a soft position limit by more than the hard margin while powered toward the
    /// joints: latched `PositionLimit` on the first such joint (cutting outward torque was not
    /// enough, or the arm was pushed there).
    fn check_position_margin(&mut self) {
        if self.latched.is_some() || !self.is_active() {
            return;
        }
        let l = &self.settings.limits;
        let m = l.position_margin_rad;
        if let Some(j) = (0..self.n).find(|&j| {
            self.q[j] < l.position_min_rad[j] - m || self.q[j] > l.position_max_rad[j] + m
        }) {
            self.latch(FaultCode::PositionLimit, Some(j));
        }
    }

    fn power_transitions(&mut self) {
        let power = self.fb.power;
        if self.fb.enable_timed_out && self.phase == Phase::Enabling {
            self.info = FaultCode::NotEnabled;
            self.phase = Phase::Stopping { quick: false };
        }
        match self.phase {
            Phase::Enabling if power == Power::Enabled => self.phase = Phase::Running,
            Phase::Stopping { .. } if power == Power::Disabled => self.phase = Phase::Disabled,
            _ => {}
        }
    }

    fn running(&self) -> bool {
        self.phase == Phase::Running
            || (self.phase == Phase::Enabling && self.fb.power.applies_torque())
    }

    fn publish_fields(&mut self) {
        let n = self.n;
        let s = &mut self.state;
        // The state is one measurement: a stale cycle's state carries the last sample with the
        // time it was taken (a new stamp on old positions reads as the arm standing still, and
        // the controller answers that phantom error with a torque step).
        s.stamp_ns = self.sample_stamp_ns;
        s.q[..n].copy_from_slice(&self.q[..n]);
        s.qd[..n].copy_from_slice(&self.qd[..n]);
        s.commands_rejected = self.gate.counters.rejected;
        s.sequence_gaps = self.gate.counters.sequence_gaps;
        self.publish_status();
    }

    fn publish_status(&mut self) {
        let running = self.running();
        let holding_stage = running && self.stage == WatchdogStage::Hold;
        let mut bits = StatusBits(0);
        bits.set(StatusBits::ENABLED, running);
        bits.set(StatusBits::HOLDING, !running || holding_stage);
        bits.set(
            StatusBits::QUICK_STOPPED,
            self.phase == (Phase::Stopping { quick: true })
                || self.latched.is_some()
                || self.stop_requested,
        );
        bits.set(StatusBits::FAULT, self.latched.is_some());
        bits.set(StatusBits::ESTOP, self.estop);
        bits.set(
            StatusBits::COMMAND_STALE,
            running && self.stage != WatchdogStage::Fresh,
        );
        bits.set(StatusBits::AT_LIMIT, self.at_limit);
        bits.set(StatusBits::SIMULATED, self.hw.simulated());
        bits.set(StatusBits::LOCKSTEP, self.settings.lockstep);
        let (code, joint) = if let Some(l) = self.latched {
            (l.code, l.joint)
        } else if self.stop_requested {
            (FaultCode::StopRequested, None)
        } else if holding_stage {
            (FaultCode::CommandTimeout, None)
        } else if running {
            (FaultCode::None, None)
        } else {
            (self.info, None)
        };
        let s = &mut self.state;
        s.status = bits.0;
        s.fault_code = code as u32;
        s.fault_axis = joint.map_or(u32::MAX, |j| j as u32);
    }
}
