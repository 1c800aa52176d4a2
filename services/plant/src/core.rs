//! [`PlantCore`]: the cabinet-like state machine around a [`Plant`], with no IPC in it.
//!
//! It behaves like a real control cabinet:
//! - **Watchdog.** A command is valid only if it has the plant's joint count, finite torques
//!   within the torque limits, a `seq` newer than the last accepted one, and answers a recent
//!   state (`current − hold_after < state_seq ≤ current`). Everything else is rejected and counted;
//!   gaps in the command sequence numbers are counted too.
//! - **Enable.** Until the first valid command the plant holds with `NotEnabled`.
//! - **Timeout.** After `hold_after` ticks without a valid command the brake engages with
//!   `CommandTimeout` and stays engaged (latched) until an operator `Reset`, accepted only while
//!   the commanded torque is zero (or nothing is commanded). After a reset the plant waits for a
//!   valid command again (`NotEnabled`).
//! - **Zero-order hold.** Between valid commands the newest valid torque is applied.
//! - **Stop.** [`PlantCore::request_stop`] holds with `StopRequested`; the lockstep shell calls
//!   [`PlantCore::peer_lost`] when the controller stays silent in wall-clock time.
//!
//! One [`PlantCore::tick`] advances the simulation by one control period and produces the next
//! [`JointState`] (`seq` + 1, `stamp_ns` in simulated time). Allocation-free after `new`.
//!
//! # Examples
//!
//! ```no_run
//! use arm_interfaces::{ControlLaw, JointCommand};
//! use arm_model::{JointVector, Robot};
//! use arm_plant::{CoreSettings, Plant, PlantConfig, PlantCore};
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let robot = Robot::builtin("paper6")?;
//! let cfg = PlantConfig::default();
//! let plant = Plant::new(&robot, &cfg, JointVector::zeros())?;
//! let mut core = PlantCore::new(plant, CoreSettings::from_config(&cfg, 1000.0, true));
//! for k in 0..100u64 {
//!     let state = *core.state(); // publish this
//!     let mut cmd = JointCommand::zeroed(state.n(), ControlLaw::None);
//!     cmd.seq = k;
//!     cmd.state_seq = state.seq;
//!     core.offer(&cmd)?; // the controller's answer
//!     core.tick();
//! }
//! # Ok(()) }
//! ```

use crate::config::PlantConfig;
use crate::{JointVector, Plant};
use arm_interfaces::{
    FaultCode, JointCommand, JointState, OperatorCommand, OperatorRequest, StatusBits, MAX_JOINTS,
};

/// The timing and watchdog settings of a [`PlantCore`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CoreSettings {
    /// Control period, ns (the stamp of state k is `k · period_ns`).
    pub period_ns: u64,
    /// Ticks without a valid command before the plant holds (latched), ≥ 1.
    pub hold_after: u32,
    /// Set the LOCKSTEP status bit.
    pub lockstep: bool,
}

impl CoreSettings {
    /// Settings from a plant configuration and the scenario's rate (Hz) and mode.
    pub fn from_config(cfg: &PlantConfig, rate_hz: f64, lockstep: bool) -> Self {
        CoreSettings {
            period_ns: (1e9 / rate_hz).round().max(1.0) as u64,
            hold_after: cfg.hold_after.max(1),
            lockstep,
        }
    }
}

/// Why a command was rejected by the watchdog.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum CommandRejectError {
    /// `n_joints` differs from the plant's.
    #[error("command {seq} has {got} joints, the plant has {expected}")]
    WrongJointCount {
        /// The command's seq.
        seq: u64,
        /// The plant's joint count.
        expected: usize,
        /// The command's `n_joints`.
        got: u32,
    },
    /// A torque is NaN or infinite.
    #[error("command {seq}: torque of joint {joint} is not finite")]
    NonFinite {
        /// The command's seq.
        seq: u64,
        /// 1-based joint number.
        joint: usize,
    },
    /// A torque exceeds the joint's limit.
    #[error(
        "command {seq}: torque of joint {joint} = {tau_nm} N·m exceeds the limit {limit_nm} N·m"
    )]
    OverLimit {
        /// The command's seq.
        seq: u64,
        /// 1-based joint number.
        joint: usize,
        /// The commanded torque, N·m.
        tau_nm: f64,
        /// The limit, N·m.
        limit_nm: f64,
    },
    /// `seq` is not newer than the last accepted command's.
    #[error("command {seq} is not newer than the last accepted command {last}")]
    NotNewer {
        /// The command's seq.
        seq: u64,
        /// The last accepted seq.
        last: u64,
    },
    /// It answers a state too old (`hold_after` ticks or more) or one not yet published.
    #[error("command {seq} answers state {state_seq}, the current state is {current}")]
    Stale {
        /// The command's seq.
        seq: u64,
        /// The state it answers.
        state_seq: u64,
        /// The current state's seq.
        current: u64,
    },
}

/// Why an operator request was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum OperatorRequestError {
    /// Unknown command value.
    #[error("unknown operator command {0}")]
    Unknown(u32),
    /// Reset refused: the newest command since the hold has a non-zero torque.
    #[error("reset refused: the commanded torque is not zero")]
    TorqueNotZero,
    /// Reset refused: the e-stop is still engaged.
    #[error("reset refused: the e-stop is engaged")]
    EStopEngaged,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    /// Commands applied.
    Running,
    /// Brake on, waiting for the first valid command (not latched).
    WaitingForCommand,
    /// Brake on, latched until a reset.
    Latched(FaultCode),
}

/// The cabinet state machine around a [`Plant`]; see the module doc.
#[derive(Debug, Clone)]
pub struct PlantCore {
    plant: Plant,
    settings: CoreSettings,
    n: usize,
    phase: Phase,
    state: JointState,
    /// Torque applied while running (the newest valid command's).
    zoh_tau: JointVector,
    /// The newest valid command not yet used by a tick.
    pending: Option<JointCommand>,
    last_accepted_seq: Option<u64>,
    last_seen_seq: Option<u64>,
    ticks_without_command: u32,
    estop: bool,
    /// Since the latch: None = nothing commanded, Some(zero?) of the newest valid command.
    zero_since_latch: Option<bool>,
    rejected: u64,
    gaps: u64,
    stale_ticks: u64,
    accepted: u64,
    stale_now: bool,
}

impl PlantCore {
    /// Wraps `plant`; the first state (seq 0, stamp 0) is ready at once, holding `NotEnabled`.
    pub fn new(mut plant: Plant, settings: CoreSettings) -> Self {
        plant.set_held(true);
        let n = plant.n();
        let mut core = PlantCore {
            plant,
            settings,
            n,
            phase: Phase::WaitingForCommand,
            state: JointState::zeroed(n),
            zoh_tau: JointVector::zeros(),
            pending: None,
            last_accepted_seq: None,
            last_seen_seq: None,
            ticks_without_command: 0,
            estop: false,
            zero_since_latch: None,
            rejected: 0,
            gaps: 0,
            stale_ticks: 0,
            accepted: 0,
            stale_now: false,
        };
        core.fill_state();
        core
    }

    /// The current state (to publish; `publish_mono_ns` is left to the publisher).
    pub fn state(&self) -> &JointState {
        &self.state
    }

    /// The simulated plant.
    pub fn plant(&self) -> &Plant {
        &self.plant
    }

    /// The settings.
    pub fn settings(&self) -> &CoreSettings {
        &self.settings
    }

    /// Offers a received command to the watchdog. A valid one becomes the newest command (used
    /// by the next tick); an invalid one is counted and returned as the error.
    pub fn offer(&mut self, cmd: &JointCommand) -> Result<(), CommandRejectError> {
        if let Some(last) = self.last_seen_seq {
            if cmd.seq > last + 1 {
                self.gaps += cmd.seq - last - 1;
            }
        }
        if self.last_seen_seq.is_none_or(|l| cmd.seq > l) {
            self.last_seen_seq = Some(cmd.seq);
        }
        let verdict = self.check(cmd);
        match verdict {
            Ok(()) => {
                self.last_accepted_seq = Some(cmd.seq);
                self.accepted += 1;
                if matches!(self.phase, Phase::Latched(_)) {
                    let zero = cmd.tau[..self.n].iter().all(|t| *t == 0.0);
                    self.zero_since_latch = Some(zero);
                }
                self.pending = Some(*cmd);
                self.state.last_command_seq = cmd.seq;
            }
            Err(_) => {
                self.rejected += 1;
                self.state.commands_rejected = self.rejected;
            }
        }
        self.state.sequence_gaps = self.gaps;
        verdict
    }

    fn check(&self, cmd: &JointCommand) -> Result<(), CommandRejectError> {
        let seq = cmd.seq;
        if cmd.n_joints as usize != self.n {
            return Err(CommandRejectError::WrongJointCount {
                seq,
                expected: self.n,
                got: cmd.n_joints,
            });
        }
        for j in 0..self.n {
            let t = cmd.tau[j];
            if !t.is_finite() {
                return Err(CommandRejectError::NonFinite { seq, joint: j + 1 });
            }
            let limit = self.plant.tau_max()[j];
            if t.abs() > limit {
                return Err(CommandRejectError::OverLimit {
                    seq,
                    joint: j + 1,
                    tau_nm: t,
                    limit_nm: limit,
                });
            }
        }
        if let Some(last) = self.last_accepted_seq {
            if seq <= last {
                return Err(CommandRejectError::NotNewer { seq, last });
            }
        }
        let current = self.state.seq;
        let recent = cmd.state_seq <= current
            && current - cmd.state_seq < u64::from(self.settings.hold_after);
        if !recent {
            return Err(CommandRejectError::Stale {
                seq,
                state_seq: cmd.state_seq,
                current,
            });
        }
        Ok(())
    }

    /// True if a valid command answering the current state (`state_seq == seq`) is waiting:
    /// the lockstep shell ticks then.
    pub fn answered(&self) -> bool {
        self.pending.is_some_and(|c| c.state_seq == self.state.seq)
    }

    /// True before the first valid command (and after a reset, until the next one).
    pub fn waiting_for_command(&self) -> bool {
        self.phase == Phase::WaitingForCommand
    }

    /// The latched hold reason, if latched.
    pub fn latched(&self) -> Option<FaultCode> {
        match self.phase {
            Phase::Latched(f) => Some(f),
            _ => None,
        }
    }

    /// True while the brake is on (waiting or latched).
    pub fn is_holding(&self) -> bool {
        self.phase != Phase::Running
    }

    /// Advances one control period and returns the new state (seq + 1).
    pub fn tick(&mut self) -> &JointState {
        let fresh = self.pending.take();
        self.stale_now = false;
        match self.phase {
            Phase::Running => match fresh {
                Some(cmd) => {
                    self.ticks_without_command = 0;
                    self.set_zoh(&cmd);
                }
                None => {
                    self.ticks_without_command += 1;
                    self.stale_ticks += 1;
                    self.stale_now = true;
                    if self.ticks_without_command >= self.settings.hold_after {
                        self.latch(FaultCode::CommandTimeout);
                    }
                }
            },
            Phase::WaitingForCommand => {
                if let Some(cmd) = fresh {
                    self.phase = Phase::Running;
                    self.ticks_without_command = 0;
                    self.plant.set_held(false);
                    self.set_zoh(&cmd);
                }
            }
            Phase::Latched(_) => {}
        }
        let tau = if self.phase == Phase::Running {
            self.zoh_tau
        } else {
            JointVector::zeros()
        };
        self.plant.step(&tau, self.settings.period_ns as f64 * 1e-9);
        if self.plant.diverged() && self.latched() != Some(FaultCode::NumericalFault) {
            self.latch(FaultCode::NumericalFault);
        }
        self.state.seq += 1;
        self.fill_state();
        &self.state
    }

    fn set_zoh(&mut self, cmd: &JointCommand) {
        let mut tau = JointVector::zeros();
        for j in 0..self.n.min(MAX_JOINTS) {
            tau[j] = cmd.tau[j];
        }
        self.zoh_tau = tau;
    }

    fn latch(&mut self, reason: FaultCode) {
        if matches!(self.phase, Phase::Latched(_)) && reason != FaultCode::EStop {
            return; // the first reason stays
        }
        self.phase = Phase::Latched(reason);
        self.zero_since_latch = None;
        self.zoh_tau = JointVector::zeros();
        self.plant.set_held(true);
        self.fill_status();
    }

    /// Holds with `StopRequested` (SIGINT/SIGTERM or an operator stop), latched.
    pub fn request_stop(&mut self) {
        self.latch(FaultCode::StopRequested);
    }

    /// Holds with `PeerLost` (the lockstep controller stayed silent in wall-clock time), latched.
    pub fn peer_lost(&mut self) {
        self.latch(FaultCode::PeerLost);
    }

    /// Applies an operator request (enable, disable, reset, e-stop).
    pub fn operator(&mut self, req: &OperatorRequest) -> Result<(), OperatorRequestError> {
        let cmd = OperatorCommand::from_u32(req.command)
            .ok_or(OperatorRequestError::Unknown(req.command))?;
        match cmd {
            // The simulator enables on the first valid command; an explicit enable lifts a disable.
            OperatorCommand::Enable => {
                if self.phase == Phase::Latched(FaultCode::NotEnabled) {
                    self.unlatch();
                }
            }
            OperatorCommand::Disable => self.latch(FaultCode::NotEnabled),
            OperatorCommand::EStopEngage => {
                self.estop = true;
                self.latch(FaultCode::EStop);
            }
            OperatorCommand::EStopRelease => self.estop = false,
            OperatorCommand::Reset => {
                if self.estop {
                    return Err(OperatorRequestError::EStopEngaged);
                }
                if matches!(self.phase, Phase::Latched(_)) {
                    if self.zero_since_latch == Some(false) {
                        return Err(OperatorRequestError::TorqueNotZero);
                    }
                    self.unlatch();
                }
            }
        }
        self.fill_status();
        Ok(())
    }

    fn unlatch(&mut self) {
        self.phase = Phase::WaitingForCommand;
        self.pending = None;
        self.ticks_without_command = 0;
        self.zoh_tau = JointVector::zeros();
        self.plant.set_held(true);
    }

    fn fill_state(&mut self) {
        let m = self.plant.measure();
        let s = &mut self.state;
        s.stamp_ns = s.seq * self.settings.period_ns;
        for j in 0..MAX_JOINTS {
            s.q[j] = m.q[j];
            s.qd[j] = m.qd[j];
            s.tau_measured[j] = m.tau[j];
            s.tau_env[j] = m.tau_env[j];
        }
        s.commands_rejected = self.rejected;
        s.sequence_gaps = self.gaps;
        s.stale_ticks = self.stale_ticks;
        self.fill_status();
    }

    fn fill_status(&mut self) {
        let mut bits = StatusBits(StatusBits::SIMULATED);
        bits.set(StatusBits::LOCKSTEP, self.settings.lockstep);
        let fault = match self.phase {
            Phase::Running => {
                bits.set(StatusBits::ENABLED, true);
                FaultCode::None
            }
            Phase::WaitingForCommand => {
                bits.set(StatusBits::HOLDING, true);
                FaultCode::NotEnabled
            }
            Phase::Latched(f) => {
                bits.set(StatusBits::HOLDING, true);
                match f {
                    FaultCode::StopRequested | FaultCode::EStop => {
                        bits.set(StatusBits::QUICK_STOPPED, true)
                    }
                    FaultCode::NotEnabled => {}
                    _ => bits.set(StatusBits::FAULT, true),
                }
                f
            }
        };
        bits.set(StatusBits::ESTOP, self.estop);
        bits.set(StatusBits::COMMAND_STALE, self.stale_now);
        bits.set(StatusBits::AT_LIMIT, self.plant.at_limit());
        self.state.status = bits.0;
        self.state.fault_code = fault as u32;
    }

    /// Commands accepted so far.
    pub fn accepted(&self) -> u64 {
        self.accepted
    }

    /// Commands rejected so far.
    pub fn rejected(&self) -> u64 {
        self.rejected
    }

    /// Commands lost between received ones so far (gaps in `seq`).
    pub fn gaps(&self) -> u64 {
        self.gaps
    }

    /// Ticks without a fresh valid command while running, so far.
    pub fn stale_ticks(&self) -> u64 {
        self.stale_ticks
    }
}
