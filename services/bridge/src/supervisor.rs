//! [`Supervisor`]: the bridge's pure core — command gate, watchdog stages, safety reactions,
//! the enabling sequence and the drive commands of every cycle, producing the `JointState`.
//!
//! One cycle, as the process runs it:
//! 1. [`Supervisor::operator`] for each operator request, [`Supervisor::offer_command`] for each
//!    new `JointCommand` (through the [`CommandGate`]);
//! 2. [`Supervisor::outputs`] fills the drives' process image for this cycle;
//! 3. the transport exchanges it ([`crate::transport::Transport::exchange`]);
//! 4. [`Supervisor::feedback`] decodes the inputs and bus health, runs the checks, and updates
//!    the [`JointState`] ([`Supervisor::state`]) to publish.
//!
//! Safety behaviour (thresholds from the cabinet's `[watchdog]`):
//! - **Command watchdog**: a cycle without a new valid command is *missed*. Up to
//!   `reuse_cycles` missed cycles reuse the last torque; then the bridge *holds* (position hold
//!   with gravity compensation; commands resume it); past `hold_s` without a command: quick stop
//!   then disable (brakes engage), latched as `CommandTimeout` until an operator reset.
//! - **Bus**: `bus_loss_cycles` consecutive lost cycles or a SubDevice out of OP → `BusLoss`,
//!   quick stop then disable, latched. Lost and late cycles are stale feedback, counted.
//! - **Drives**: a drive in fault (or reporting an error code) on axis k → every axis quick
//!   stops, latched `DriveFault` with `fault_axis = k`.
//! - **Over-speed** → quick stop, latched `OverSpeed`. **Feedback jump** (encoder glitch) →
//!   quick stop, latched `FeedbackFault` (the jump is not published).
//! - **Soft position limits**: outside the range only torque back toward it passes.
//! - **E-stop** (operator): quick stop, latched; releasing it restarts nothing (reset, then
//!   enable).
//! - **Reset** (operator): accepted only with zero torque commanded (no recent command, or the
//!   newest is all zero) once the drives are disabled; it clears the latch and resets faulted
//!   drives on the rising edge of bit 7. It never enables.
//! - **Stop** (SIGTERM): quick stop, then disable; [`Supervisor::is_stopped`] says when done.
//!
//! Nothing here allocates after [`Supervisor::new`].
//!
//! # Examples
//!
//! ```
//! use arm_bridge::cabinet::Cabinet;
//! use arm_bridge::supervisor::Supervisor;
//! use arm_bridge::transport::{AxisInputs, AxisOutputs, BusHealth};
//! # let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../launch/cabinets/emulated.toml")).unwrap();
//! let cabinet = Cabinet::from_toml(&text, "emulated.toml").unwrap();
//! let mut sup = Supervisor::new(&cabinet, None);
//! let mut out = [AxisOutputs::default(); 6];
//! sup.outputs(&mut out);
//! sup.feedback(&[AxisInputs::default(); 6], BusHealth::OK, 0);
//! assert!(sup.state().is_holding()); // starts disabled
//! ```

// Joint-indexed loops over several parallel fixed-size arrays read best with an index.
#![allow(clippy::needless_range_loop)]

use crate::cabinet::Cabinet;
use crate::cia402::{Command, State};
use crate::enable::{EnableSequence, EnableStatus};
use crate::gate::{slew_limit, CommandGate, CommandRejectError, GateCounters};
use crate::transport::*;
use crate::units::AxisUnits;
use arm_interfaces::{FaultCode, JointCommand, JointState, OperatorCommand, StatusBits};
use arm_model::{JointVector, Robot};

/// The bridge's phase.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// Drives not enabled, brakes engaged. The start state.
    Disabled,
    /// The enabling sequence runs.
    Enabling,
    /// Drives enabled, commands applied (or reused / held by the watchdog).
    Running,
    /// Quick stop commanded; waiting for the axes to stop.
    QuickStopping,
    /// Disable voltage commanded; waiting for every axis to leave the powered states.
    Disabling,
}

impl Phase {
    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            Phase::Disabled => "disabled",
            Phase::Enabling => "enabling",
            Phase::Running => "running",
            Phase::QuickStopping => "quick-stopping",
            Phase::Disabling => "disabling",
        }
    }
}

/// The watchdog stage while running.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WatchdogStage {
    /// A new valid command this cycle.
    Fresh,
    /// Missed cycles within `reuse_cycles`: the last torque is reused.
    Reuse,
    /// Past `reuse_cycles`, within `hold_s`: position hold.
    Hold,
    /// Past `hold_s`: latched timeout.
    TimedOut,
}

/// Why an operator request was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum OperatorRequestError {
    /// The command value is not an [`OperatorCommand`].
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
    /// Reset while the drives are still stopping.
    #[error("reset refused: the drives are still stopping")]
    StillStopping,
    /// A stop was requested (the process is exiting).
    #[error("refused: the bridge is stopping")]
    Stopping,
}

/// Bus and feedback counters (published in diagnostics).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct BusCounters {
    /// Cycles exchanged.
    pub cycles: u64,
    /// Cycles whose frame was lost.
    pub lost_cycles: u64,
    /// Cycles whose frame came back late.
    pub late_cycles: u64,
    /// Cycles with a wrong working counter.
    pub wkc_errors: u64,
    /// Cycles with a SubDevice out of OP.
    pub not_op_cycles: u64,
    /// Cycles whose feedback was not fresh (lost, late, wrong WKC).
    pub stale_feedback: u64,
    /// Feedback samples rejected as impossible jumps.
    pub feedback_jumps: u64,
    /// Cycles in which the slew limit acted.
    pub slew_limited: u64,
    /// Faults latched so far.
    pub faults: u64,
}

/// The bridge's core; see the module doc.
pub struct Supervisor {
    n: usize,
    dt: f64,
    units: [AxisUnits; MAX_AXES],
    tau_max: [f64; MAX_AXES],
    slew: [f64; MAX_AXES],
    v_max: [f64; MAX_AXES],
    q_min: [f64; MAX_AXES],
    q_max: [f64; MAX_AXES],
    reuse_cycles: u32,
    hold_cycles: u64,
    bus_loss_cycles: u32,
    quick_stop_cycles: u64,
    jump_factor: f64,
    hold_kp: f64,
    hold_kd: f64,
    robot: Option<Robot>,
    enable_cfg: (f64, f64, f64),
    // State.
    phase: Phase,
    phase_cycle: u64,
    cycle: u64,
    enable: EnableSequence,
    gate: CommandGate,
    latched: Option<(FaultCode, u32)>,
    info: FaultCode,
    estop: bool,
    stop_requested: bool,
    reset_pulse: u8,
    reset_grace_until: u64,
    target: [f64; MAX_AXES],
    target_zero: bool,
    have_target: bool,
    new_command: bool,
    last_accept_cycle: Option<u64>,
    missed: u64,
    stage: WatchdogStage,
    hold_q: [f64; MAX_AXES],
    applied: [f64; MAX_AXES],
    torque_scale: f64,
    // Feedback.
    axis_state: [State; MAX_AXES],
    mode_ok: bool,
    q: [f64; MAX_AXES],
    qd: [f64; MAX_AXES],
    have_feedback: bool,
    cycles_since_fresh: u64,
    bad_bus_run: u32,
    at_limit: bool,
    bus: BusCounters,
    state: JointState,
    simulated: bool,
}

/// The bus configuration a cabinet implies: CST, the drive-side torque clamp 0x6072 from
/// `torque_limit_nm`, quick stop on connection loss (0x6007 = 1, fault), quick stop option 2,
/// fault reaction 0 (disable at once, brake), the drive watchdog.
pub fn bus_setup(cabinet: &Cabinet) -> BusSetup {
    BusSetup {
        axes: cabinet
            .axes
            .iter()
            .map(|a| AxisSetup {
                mode_of_operation: MODE_CST,
                max_torque_permille: a.units().torque_limit_to_permille(a.torque_limit_nm),
                abort_connection_option: 1,
                quick_stop_option: 2,
                fault_reaction_option: 0,
            })
            .collect(),
        cycle_ns: cabinet.cycle_ns(),
        drive_watchdog_cycles: cabinet.watchdog.drive_watchdog_cycles,
    }
}

impl Supervisor {
    /// A disabled bridge for `cabinet`. `robot` (the arm's description, same joint count) gives
    /// the gravity compensation of the position hold; `None` holds without it.
    pub fn new(cabinet: &Cabinet, robot: Option<&Robot>) -> Self {
        let n = cabinet.n();
        let mut units = [AxisUnits {
            rated_torque_nm: 1.0,
            gear_ratio: 1.0,
            counts_per_rev: 1,
            direction: 1,
        }; MAX_AXES];
        let mut tau_max = [0.0; MAX_AXES];
        let mut slew = [0.0; MAX_AXES];
        let mut v_max = [0.0; MAX_AXES];
        let mut q_min = [0.0; MAX_AXES];
        let mut q_max = [0.0; MAX_AXES];
        for (j, a) in cabinet.axes.iter().enumerate() {
            units[j] = a.units();
            tau_max[j] = a.torque_limit_nm;
            slew[j] = a.torque_slew_nm_per_cycle;
            v_max[j] = a.velocity_limit_rad_s;
            q_min[j] = a.position_min_rad;
            q_max[j] = a.position_max_rad;
        }
        let dt = cabinet.cycle_time_s;
        let w = &cabinet.watchdog;
        let e = &cabinet.enable;
        let mut state = JointState::zeroed(n);
        state.status = StatusBits::HOLDING;
        state.fault_code = FaultCode::NotEnabled as u32;
        Supervisor {
            n,
            dt,
            units,
            tau_max,
            slew,
            v_max,
            q_min,
            q_max,
            reuse_cycles: w.reuse_cycles,
            hold_cycles: (w.hold_s / dt).round() as u64,
            bus_loss_cycles: w.bus_loss_cycles,
            quick_stop_cycles: (w.quick_stop_timeout_s / dt).round() as u64,
            jump_factor: w.max_feedback_step_factor,
            hold_kp: cabinet.hold.stiffness_nm_per_rad,
            hold_kd: cabinet.hold.damping_nm_s_per_rad,
            robot: if cabinet.hold.gravity_compensation {
                robot.cloned()
            } else {
                None
            },
            enable_cfg: (e.brake_release_s, e.torque_ramp_s, e.timeout_s),
            phase: Phase::Disabled,
            phase_cycle: 0,
            cycle: 0,
            enable: EnableSequence::new(e.brake_release_s, e.torque_ramp_s, e.timeout_s),
            gate: CommandGate::new(&tau_max[..n], w.command_max_age_cycles),
            latched: None,
            info: FaultCode::NotEnabled,
            estop: false,
            stop_requested: false,
            reset_pulse: 0,
            reset_grace_until: 0,
            target: [0.0; MAX_AXES],
            target_zero: true,
            have_target: false,
            new_command: false,
            last_accept_cycle: None,
            missed: 0,
            stage: WatchdogStage::Fresh,
            hold_q: [0.0; MAX_AXES],
            applied: [0.0; MAX_AXES],
            torque_scale: 0.0,
            axis_state: [State::NotReadyToSwitchOn; MAX_AXES],
            mode_ok: false,
            q: [0.0; MAX_AXES],
            qd: [0.0; MAX_AXES],
            have_feedback: false,
            cycles_since_fresh: 0,
            bad_bus_run: 0,
            at_limit: false,
            bus: BusCounters::default(),
            state,
            simulated: false,
        }
    }

    /// Marks the published states as coming from an emulated cabinet (`StatusBits::SIMULATED`).
    pub fn set_simulated(&mut self, simulated: bool) {
        self.simulated = simulated;
    }

    /// The phase.
    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// The watchdog stage of the last cycle.
    pub fn stage(&self) -> WatchdogStage {
        self.stage
    }

    /// The latched fault and axis (`u32::MAX` if none), if any.
    pub fn latched(&self) -> Option<(FaultCode, u32)> {
        self.latched
    }

    /// True while the software e-stop is engaged.
    pub fn estop(&self) -> bool {
        self.estop
    }

    /// The command-stream counters.
    pub fn gate_counters(&self) -> GateCounters {
        self.gate.counters
    }

    /// The bus and feedback counters.
    pub fn bus_counters(&self) -> BusCounters {
        self.bus
    }

    /// The decoded CiA 402 state of each axis (last fresh feedback).
    pub fn axis_states(&self) -> &[State] {
        &self.axis_state[..self.n]
    }

    /// The joint torque applied this cycle (after every limit), N·m.
    pub fn applied_torque(&self) -> &[f64] {
        &self.applied[..self.n]
    }

    /// The state to publish (updated by [`Self::feedback`]).
    pub fn state(&self) -> &JointState {
        &self.state
    }

    /// True once a stop was requested and every axis is disabled.
    pub fn is_stopped(&self) -> bool {
        self.stop_requested && self.phase == Phase::Disabled
    }

    /// Asks for the stop sequence (SIGTERM): quick stop, then disable.
    pub fn request_stop(&mut self) {
        if !self.stop_requested {
            self.stop_requested = true;
            self.begin_stop();
        }
    }

    fn go(&mut self, phase: Phase) {
        self.phase = phase;
        self.phase_cycle = self.cycle;
    }

    fn any_powered(&self) -> bool {
        self.axis_state[..self.n].iter().any(|s| s.is_powered())
    }

    fn begin_stop(&mut self) {
        match self.phase {
            Phase::Running | Phase::QuickStopping => {
                if self.phase != Phase::QuickStopping {
                    self.go(Phase::QuickStopping)
                }
            }
            Phase::Enabling => {
                if self.any_powered() {
                    self.go(Phase::QuickStopping)
                } else {
                    self.go(Phase::Disabling)
                }
            }
            Phase::Disabling | Phase::Disabled => {
                if self.any_powered() {
                    self.go(Phase::QuickStopping)
                }
            }
        }
    }

    fn latch(&mut self, code: FaultCode, axis: u32) {
        if self.latched.is_none() {
            self.latched = Some((code, axis));
            self.bus.faults += 1;
            tracing::warn!(fault = %code, axis, "bridge fault latched: quick stop, then disable");
        }
        self.begin_stop();
    }

    /// Handles an operator request (`OperatorRequest::command`).
    pub fn operator(&mut self, command: u32) -> Result<(), OperatorRequestError> {
        let cmd =
            OperatorCommand::from_u32(command).ok_or(OperatorRequestError::Unknown(command))?;
        match cmd {
            OperatorCommand::Enable => {
                if self.stop_requested {
                    return Err(OperatorRequestError::Stopping);
                }
                if self.estop {
                    return Err(OperatorRequestError::EStopEngaged);
                }
                if let Some((code, _)) = self.latched {
                    return Err(OperatorRequestError::FaultLatched(code));
                }
                if self.phase != Phase::Disabled {
                    return Err(OperatorRequestError::NotDisabled(self.phase.name()));
                }
                let (b, r, t) = self.enable_cfg;
                self.enable = EnableSequence::new(b, r, t);
                self.applied = [0.0; MAX_AXES];
                self.missed = 0;
                self.go(Phase::Enabling);
                Ok(())
            }
            OperatorCommand::Disable => {
                self.begin_stop();
                if self.phase == Phase::Enabling || self.phase == Phase::Running {
                    self.go(Phase::Disabling);
                }
                Ok(())
            }
            OperatorCommand::Reset => {
                if self.estop {
                    return Err(OperatorRequestError::EStopEngaged);
                }
                if self.phase != Phase::Disabled {
                    return Err(OperatorRequestError::StillStopping);
                }
                let recent = self.last_accept_cycle.is_some_and(|c| self.cycle - c <= 2);
                if recent && !self.target_zero {
                    return Err(OperatorRequestError::TorqueCommanded);
                }
                self.latched = None;
                self.info = FaultCode::NotEnabled;
                self.reset_pulse = 1;
                // Faulted drives need the pulse (2 cycles) and a cycle to report.
                self.reset_grace_until = self.cycle + 6;
                Ok(())
            }
            OperatorCommand::EStopEngage => {
                self.estop = true;
                self.latch(FaultCode::EStop, u32::MAX);
                Ok(())
            }
            OperatorCommand::EStopRelease => {
                self.estop = false;
                Ok(())
            }
        }
    }

    /// Offers a received command to the gate; an accepted one becomes the target torque.
    pub fn offer_command(&mut self, cmd: &JointCommand) -> Result<(), CommandRejectError> {
        self.gate.check(cmd, self.state.seq)?;
        let n = self.n;
        self.target[..n].copy_from_slice(&cmd.tau[..n]);
        self.target_zero = cmd.tau[..n].iter().all(|t| *t == 0.0);
        self.have_target = true;
        self.new_command = true;
        self.last_accept_cycle = Some(self.cycle);
        Ok(())
    }

    /// The hold torque: gravity compensation (if a robot is known) plus a PD around the position
    /// where the hold began.
    fn hold_torque(&self, out: &mut [f64; MAX_AXES]) {
        let mut g = JointVector::zeros();
        if let Some(robot) = &self.robot {
            let mut q = JointVector::zeros();
            q.as_mut_slice()[..self.n].copy_from_slice(&self.q[..self.n]);
            g = arm_model::dynamics::gravity(robot, &q);
        }
        for j in 0..self.n {
            out[j] = g[j] + self.hold_kp * (self.hold_q[j] - self.q[j]) - self.hold_kd * self.qd[j];
        }
    }

    /// Fills this cycle's outputs (one per axis).
    pub fn outputs(&mut self, out: &mut [AxisOutputs]) {
        self.cycle += 1;
        let n = self.n;
        let new = std::mem::replace(&mut self.new_command, false);
        let mut cw = Command::DisableVoltage.controlword();
        let mut tau = [0.0; MAX_AXES];
        self.torque_scale = 0.0;
        match self.phase {
            Phase::Disabled => {
                // Fault reset: bit 7 high for one cycle after at least one cycle low.
                if self.reset_pulse == 1 {
                    self.reset_pulse = 2;
                } else if self.reset_pulse == 2 {
                    cw = Command::FaultReset.controlword();
                    self.reset_pulse = 0;
                }
            }
            Phase::Enabling => {
                let a = self.enable.step(
                    &self.axis_state[..n],
                    self.mode_ok,
                    self.cycle as f64 * self.dt,
                );
                cw = a.controlword;
                match a.status {
                    EnableStatus::InProgress => self.torque_scale = a.torque_scale,
                    EnableStatus::Enabled => {
                        self.torque_scale = 1.0;
                        self.go(Phase::Running);
                    }
                    EnableStatus::DriveFault(k) => {
                        self.latch(FaultCode::DriveFault, k as u32);
                        self.go(Phase::Disabling);
                    }
                    EnableStatus::TimedOut => {
                        tracing::warn!("enable sequence timed out: back to disabled");
                        self.info = FaultCode::NotEnabled;
                        self.go(Phase::Disabling);
                    }
                }
                if matches!(self.phase, Phase::Enabling | Phase::Running) && self.torque_scale > 0.0
                {
                    self.watchdog_torque(new, &mut tau);
                    if self.stage == WatchdogStage::TimedOut {
                        self.latch(FaultCode::CommandTimeout, u32::MAX);
                        tau = [0.0; MAX_AXES];
                    }
                }
            }
            Phase::Running => {
                cw = Command::EnableOperation.controlword();
                self.torque_scale = 1.0;
                self.watchdog_torque(new, &mut tau);
                if self.stage == WatchdogStage::TimedOut {
                    self.latch(FaultCode::CommandTimeout, u32::MAX);
                    cw = Command::QuickStop.controlword();
                    tau = [0.0; MAX_AXES];
                }
            }
            Phase::QuickStopping => {
                cw = Command::QuickStop.controlword();
                let settled = self.axis_state[..n].iter().enumerate().all(|(j, s)| {
                    !s.is_powered() || (*s == State::QuickStopActive && self.qd[j].abs() < 0.01)
                });
                let timeout = self.cycle - self.phase_cycle > self.quick_stop_cycles;
                if settled || timeout {
                    self.go(Phase::Disabling);
                    cw = Command::DisableVoltage.controlword();
                }
            }
            Phase::Disabling => {
                // Done when every axis left the powered states, or after the quick-stop time
                // regardless (on a lost bus the drives' own watchdogs disable them).
                let timeout = self.cycle - self.phase_cycle > self.quick_stop_cycles;
                if (!self.any_powered() && self.cycle > self.phase_cycle + 1) || timeout {
                    self.go(Phase::Disabled);
                }
            }
        }
        if !matches!(self.phase, Phase::Enabling | Phase::Running) {
            tau = [0.0; MAX_AXES];
        }
        // Soft position limits: outside the range only torque back toward it.
        for j in 0..n {
            if self.q[j] < self.q_min[j] && tau[j] < 0.0 {
                tau[j] = 0.0;
            }
            if self.q[j] > self.q_max[j] && tau[j] > 0.0 {
                tau[j] = 0.0;
            }
            tau[j] = tau[j].clamp(-self.tau_max[j], self.tau_max[j]);
        }
        if self.torque_scale == 0.0 {
            self.applied = [0.0; MAX_AXES];
        } else if slew_limit(&mut self.applied[..n], &tau[..n], &self.slew[..n]) {
            self.bus.slew_limited += 1;
        }
        for j in 0..n {
            // Finite by construction (gate + clamps); a failure is a numerical fault, never 0.
            let t = match self.units[j].torque_to_permille(self.applied[j]) {
                Ok(t) => t,
                Err(_) => {
                    self.latch(FaultCode::NumericalFault, j as u32);
                    0
                }
            };
            out[j] = AxisOutputs {
                controlword: cw,
                mode_of_operation: MODE_CST,
                target_torque: t,
            };
        }
    }

    /// The torque of the watchdog stage (target, reused, or hold), scaled by the ramp.
    fn watchdog_torque(&mut self, new: bool, tau: &mut [f64; MAX_AXES]) {
        if new {
            self.missed = 0;
        } else {
            self.missed += 1;
        }
        let was_hold = self.stage == WatchdogStage::Hold;
        self.stage = if self.missed == 0 && self.have_target {
            WatchdogStage::Fresh
        } else if self.missed <= self.reuse_cycles as u64 && self.have_target {
            WatchdogStage::Reuse
        } else if self.missed <= self.hold_cycles {
            WatchdogStage::Hold
        } else {
            WatchdogStage::TimedOut
        };
        if self.stage != WatchdogStage::Fresh {
            self.state.stale_ticks += 1;
        }
        match self.stage {
            WatchdogStage::Fresh | WatchdogStage::Reuse => {
                tau[..self.n].copy_from_slice(&self.target[..self.n]);
            }
            WatchdogStage::Hold => {
                if !was_hold {
                    self.hold_q = self.q;
                }
                self.hold_torque(tau);
            }
            WatchdogStage::TimedOut => {}
        }
        for t in tau[..self.n].iter_mut() {
            *t *= self.torque_scale;
        }
    }

    /// Takes this cycle's inputs and bus health; runs the checks and updates the state to
    /// publish, stamped `stamp_ns` (`CLOCK_MONOTONIC` on hardware).
    pub fn feedback(&mut self, inputs: &[AxisInputs], health: BusHealth, stamp_ns: u64) {
        let n = self.n;
        self.bus.cycles += 1;
        if health.lost_cycle {
            self.bus.lost_cycles += 1;
        }
        if health.late {
            self.bus.late_cycles += 1;
        }
        if !health.working_counter_ok {
            self.bus.wkc_errors += 1;
        }
        if !health.all_op {
            self.bus.not_op_cycles += 1;
        }
        let fresh = health.inputs_fresh();
        let bad = health.lost_cycle || !health.working_counter_ok;
        self.bad_bus_run = if bad { self.bad_bus_run + 1 } else { 0 };
        self.cycles_since_fresh += 1;
        if !fresh {
            self.bus.stale_feedback += 1;
        }
        if !health.all_op || self.bad_bus_run >= self.bus_loss_cycles {
            self.latch(FaultCode::BusLoss, u32::MAX);
        }
        if fresh {
            let mut tau = [0.0; MAX_AXES];
            let mut q = [0.0; MAX_AXES];
            let mut qd = [0.0; MAX_AXES];
            let mut jump = None;
            for j in 0..n {
                let i = &inputs[j];
                let u = &self.units[j];
                q[j] = u.counts_to_rad(i.position_actual);
                qd[j] = u.counts_per_s_to_rad_per_s(i.velocity_actual);
                tau[j] = u.permille_to_torque(i.torque_actual);
                let bound = self.jump_factor
                    * self.v_max[j]
                    * self.dt
                    * self.cycles_since_fresh.max(1) as f64;
                if self.have_feedback && (q[j] - self.q[j]).abs() > bound && jump.is_none() {
                    jump = Some(j);
                }
            }
            if let Some(j) = jump {
                self.bus.feedback_jumps += 1;
                self.latch(FaultCode::FeedbackFault, j as u32);
            } else {
                self.q = q;
                self.qd = qd;
                self.state.tau_measured[..n].copy_from_slice(&tau[..n]);
                self.have_feedback = true;
                self.cycles_since_fresh = 0;
            }
            let mut mode_ok = true;
            for j in 0..n {
                let i = &inputs[j];
                let s = State::from_statusword(i.statusword).unwrap_or(State::NotReadyToSwitchOn);
                self.axis_state[j] = s;
                mode_ok &= i.mode_display == MODE_CST;
                if s.is_fault() && self.latched.is_none() && self.cycle > self.reset_grace_until {
                    tracing::warn!(
                        axis = j,
                        state = s.name(),
                        error_code = i.error_code,
                        "drive reports a fault (0x603F)"
                    );
                    self.latch(FaultCode::DriveFault, j as u32);
                }
            }
            self.mode_ok = mode_ok;
            for j in 0..n {
                if self.qd[j].abs() > self.v_max[j] && self.latched.is_none() {
                    self.latch(FaultCode::OverSpeed, j as u32);
                }
            }
        }
        self.at_limit = (0..n).any(|j| self.q[j] < self.q_min[j] || self.q[j] > self.q_max[j]);
        self.publish_fields(stamp_ns);
    }

    fn publish_fields(&mut self, stamp_ns: u64) {
        let n = self.n;
        let s = &mut self.state;
        if self.bus.cycles > 1 {
            s.seq += 1;
        }
        s.stamp_ns = stamp_ns;
        s.q[..n].copy_from_slice(&self.q[..n]);
        s.qd[..n].copy_from_slice(&self.qd[..n]);
        let g = self.gate.counters;
        s.last_command_seq = self.gate.last_seq().unwrap_or(u64::MAX);
        s.commands_rejected = g.rejected;
        s.sequence_gaps = g.sequence_gaps;
        let mut bits = StatusBits(0);
        let running = self.phase == Phase::Running
            || (self.phase == Phase::Enabling && self.torque_scale > 0.0);
        let holding_stage = running && self.stage == WatchdogStage::Hold;
        bits.set(StatusBits::ENABLED, running);
        bits.set(StatusBits::HOLDING, !running || holding_stage);
        bits.set(
            StatusBits::QUICK_STOPPED,
            self.phase == Phase::QuickStopping
                || self
                    .latched
                    .is_some_and(|(c, _)| c != FaultCode::StopRequested),
        );
        bits.set(StatusBits::FAULT, self.latched.is_some());
        bits.set(StatusBits::ESTOP, self.estop);
        bits.set(
            StatusBits::COMMAND_STALE,
            running && self.stage != WatchdogStage::Fresh,
        );
        bits.set(StatusBits::AT_LIMIT, self.at_limit);
        bits.set(StatusBits::SIMULATED, self.simulated);
        s.status = bits.0;
        let (code, axis) = if let Some((c, a)) = self.latched {
            (c, a)
        } else if self.stop_requested {
            (FaultCode::StopRequested, u32::MAX)
        } else if holding_stage {
            (FaultCode::CommandTimeout, u32::MAX)
        } else if running {
            (FaultCode::None, u32::MAX)
        } else {
            (self.info, u32::MAX)
        };
        s.fault_code = code as u32;
        s.fault_axis = axis;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cabinet::tests::TWO_AXES;
    use crate::emulated::{EmulatedBus, InjectedFault, RigidRotors};
    use arm_interfaces::ControlLaw;

    /// The supervisor in a closed loop with two emulated drives on rigid rotors.
    struct Rig {
        sut: Supervisor,
        bus: EmulatedBus,
        out: [AxisOutputs; 2],
        inp: [AxisInputs; 2],
        cmd_seq: u64,
    }

    impl Rig {
        fn new() -> Rig {
            Rig::with(TWO_AXES)
        }

        fn with(text: &str) -> Rig {
            let cabinet = Cabinet::from_toml(text, "test").unwrap();
            let rotors = RigidRotors::new(&[1.0, 0.5], &[1.0, 1.0], &[0.0, 0.0]);
            let mut bus = EmulatedBus::from_cabinet(&cabinet, Box::new(rotors));
            bus.open(&bus_setup(&cabinet)).unwrap();
            let mut rig = Rig {
                sut: Supervisor::new(&cabinet, None),
                bus,
                out: [AxisOutputs::default(); 2],
                inp: [AxisInputs::default(); 2],
                cmd_seq: 0,
            };
            rig.cycle(None); // first state
            rig
        }

        /// One cycle; `tau` = a command answering the latest state, or none this cycle.
        fn cycle(&mut self, tau: Option<[f64; 2]>) -> Option<Result<(), CommandRejectError>> {
            let r = tau.map(|t| {
                self.cmd_seq += 1;
                let mut c = JointCommand::zeroed(2, ControlLaw::Pd);
                c.seq = self.cmd_seq;
                c.state_seq = self.sut.state().seq;
                c.tau[..2].copy_from_slice(&t);
                self.sut.offer_command(&c)
            });
            self.sut.outputs(&mut self.out);
            let h = self.bus.exchange(&self.out, &mut self.inp);
            self.sut.feedback(&self.inp, h, self.bus.time_s() as u64);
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
    }

    #[test]
    fn the_bridge_starts_disabled_and_holding() {
        let mut rig = Rig::new();
        rig.run(50, Some([1.0, 1.0]));
        assert_eq!(rig.sut.phase(), Phase::Disabled);
        assert!(rig.bits().has(StatusBits::HOLDING));
        assert!(!rig.bits().has(StatusBits::ENABLED));
        assert_eq!(rig.sut.state().fault(), Some(FaultCode::NotEnabled));
        assert!(rig.out.iter().all(|o| o.target_torque == 0));
        assert!(!rig.bus.drive(0).brake_open());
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
                    .sut
                    .axis_states()
                    .iter()
                    .all(|s| *s == State::OperationEnabled)
            {
                first_oe = Some(k);
            }
            if first_torque.is_none() && rig.out.iter().any(|o| o.target_torque != 0) {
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
        assert!(rig.bus.drive(1).brake_open());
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
        assert!(rig.sut.latched().is_none(), "hold is not latched");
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
        assert!(rig.sut.latched().is_none());
        rig.cycle(None);
        assert_eq!(
            rig.sut.latched(),
            Some((FaultCode::CommandTimeout, u32::MAX))
        );
        assert!(rig
            .out
            .iter()
            .all(|o| o.controlword == 0x02 && o.target_torque == 0));
        rig.run(600, Some([0.0, 0.0]));
        assert_eq!(rig.sut.phase(), Phase::Disabled);
        assert!(rig
            .sut
            .axis_states()
            .iter()
            .all(|s| *s == State::SwitchOnDisabled));
        assert!(!rig.bus.drive(0).brake_open() && !rig.bus.drive(1).brake_open());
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
        assert!(rig.sut.latched().is_none());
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
        assert!(rig.out[1].target_torque.abs() < 1000);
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
        assert!(rig.out.iter().all(|o| o.controlword == 0x02));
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
        assert_eq!(rig.sut.latched(), Some((FaultCode::EStop, u32::MAX)));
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
        rig.bus.inject(InjectedFault::DriveFault {
            axis: 1,
            error_code: 0x5400,
        });
        rig.run(3, Some([2.0, 1.0]));
        assert_eq!(rig.sut.latched(), Some((FaultCode::DriveFault, 1)));
        assert_eq!(rig.sut.state().fault_axis, 1);
        assert!(rig.out.iter().all(|o| o.target_torque == 0));
        rig.run(600, Some([0.0, 0.0]));
        assert_eq!(rig.sut.phase(), Phase::Disabled);
        assert_eq!(rig.bus.drive(0).state(), State::SwitchOnDisabled);
        assert_eq!(rig.bus.drive(1).state(), State::Fault);
        // The reset clears the latch and the drive's fault on the rising edge of bit 7.
        rig.sut.operator(OperatorCommand::Reset as u32).unwrap();
        rig.run(5, Some([0.0, 0.0]));
        assert_eq!(rig.bus.drive(1).state(), State::SwitchOnDisabled);
        rig.enable();
    }

    #[test]
    fn two_lost_cycles_are_stale_feedback_and_three_are_a_bus_loss() {
        let mut rig = Rig::new();
        rig.enable();
        rig.run(5, Some([0.0, 0.0]));
        rig.bus.inject(InjectedFault::Drop { cycles: 2 });
        rig.run(5, Some([0.0, 0.0]));
        assert!(rig.sut.latched().is_none());
        assert_eq!(rig.sut.bus_counters().lost_cycles, 2);
        assert_eq!(rig.sut.bus_counters().stale_feedback, 2);
        rig.bus.inject(InjectedFault::Drop { cycles: 3 });
        rig.run(3, Some([0.0, 0.0]));
        assert_eq!(rig.sut.latched(), Some((FaultCode::BusLoss, u32::MAX)));
    }

    #[test]
    fn a_bus_loss_latches_and_the_drives_protect_themselves() {
        let mut rig = Rig::new();
        rig.enable();
        rig.run(5, Some([1.0, 1.0]));
        rig.bus.inject(InjectedFault::BusLoss);
        rig.run(20, Some([1.0, 1.0]));
        assert_eq!(rig.sut.latched(), Some((FaultCode::BusLoss, u32::MAX)));
        // The drives' own watchdogs took them out of operation, brakes closed.
        assert!(rig.bus.drive(0).state().is_fault());
        assert!(!rig.bus.drive(0).brake_open());
    }

    #[test]
    fn late_cycles_are_counted_as_stale_feedback_without_a_fault() {
        let mut rig = Rig::new();
        rig.enable();
        rig.bus.inject(InjectedFault::Late { cycles: 3 });
        rig.run(5, Some([0.0, 0.0]));
        assert_eq!(rig.sut.bus_counters().late_cycles, 3);
        assert!(rig.sut.latched().is_none());
    }

    #[test]
    fn an_encoder_glitch_is_rejected_and_latches_a_feedback_fault() {
        let mut rig = Rig::new();
        rig.enable();
        rig.run(5, Some([0.0, 0.0]));
        let q_before = rig.sut.state().q[0];
        rig.bus.inject(InjectedFault::EncoderGlitch {
            axis: 0,
            counts: 200_000,
        });
        rig.run(2, Some([0.0, 0.0]));
        assert_eq!(rig.sut.latched(), Some((FaultCode::FeedbackFault, 0)));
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
            if rig.sut.latched().is_some() {
                break;
            }
        }
        assert_eq!(rig.sut.latched(), Some((FaultCode::OverSpeed, 1)));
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
        let mut sut = Supervisor::new(&cabinet, None);
        let stuck = AxisInputs {
            statusword: 0x0240,
            mode_display: MODE_CST,
            ..Default::default()
        };
        let mut out = [AxisOutputs::default(); 2];
        sut.operator(OperatorCommand::Enable as u32).unwrap();
        let mut k = 0u64;
        while sut.phase() == Phase::Enabling {
            k += 1;
            sut.outputs(&mut out);
            sut.feedback(&[stuck; 2], BusHealth::OK, k);
            assert!(k < 5000, "never timed out");
            if sut.phase() == Phase::Enabling {
                assert!(out.iter().all(|o| o.target_torque == 0));
            }
        }
        assert!(
            k >= 500,
            "timed out after {k} cycles, before enable.timeout_s"
        );
        for _ in 0..5 {
            sut.outputs(&mut out);
            sut.feedback(&[stuck; 2], BusHealth::OK, k);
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
        assert!(rig.out.iter().all(|o| o.controlword == 0x02));
        for _ in 0..700 {
            rig.cycle(None);
            if rig.sut.is_stopped() {
                break;
            }
        }
        assert!(rig.sut.is_stopped());
        assert!(rig.sut.axis_states().iter().all(|s| !s.is_powered()));
        assert_eq!(rig.sut.state().fault(), Some(FaultCode::StopRequested));
    }
}
