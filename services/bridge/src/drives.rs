//! [`DriveLine`]: a line of CiA 402 drives over a [`Transport`] as the [`Hardware`] that closes
//! the loop, [`BridgeCore`] (the shared loop core around it) and the settings a cabinet implies.
//!
//! What is particular to drives lives here; everything else (gate, watchdog, limits, latch,
//! reset, operator requests, the state) is [`arm_loop::LoopCore`]'s, the same as the
//! simulator's:
//! - **Power.** `Enable` runs the [`EnableSequence`] (every axis through the CiA 402 states in
//!   lock-step, brake release delay, torque ramp, timeout); `QuickStop` commands a quick stop
//!   until every axis is stopped (or the quick-stop timeout), then disable voltage; `Disable`
//!   disables voltage; the line reports `Disabled` once no axis is powered.
//! - **Fault reset.** A rising edge of controlword bit 7 after at least one cycle low; drive faults
//!   are not reported for the few cycles the drives need to clear and report.
//! - **Units.** Joint torque to per mille of the rated torque and encoder counts to rad, through
//!   [`crate::units`] only; a torque that cannot be encoded is a `NumericalFault`, never 0.
//! - **Bus.** Lost and late cycles are stale feedback; `bus_loss_cycles` consecutive lost cycles
//!   or a SubDevice out of OP is a `BusLoss`; a drive in fault is a `DriveFault` on its axis.
//!
//! Nothing here allocates after [`DriveLine::open`].

// Joint-indexed loops over several parallel fixed-size arrays read best with an index.
#![allow(clippy::needless_range_loop)]

use crate::cabinet::Cabinet;
use crate::cia402::{Command, State};
use crate::enable::{EnableSequence, EnableStatus};
use crate::transport::*;
use crate::units::AxisUnits;
use arm_interfaces::clock::monotonic_ns;
use arm_interfaces::FaultCode;
use arm_loop::{
    Actuation, Counter, Feedback, Hardware, HardwareFault, HoldSettings, JointLimits, LoopCore,
    LoopSettings, Power, PowerRequest, WatchdogSettings,
};
use arm_model::Robot;

/// The loop core around a drive line.
pub type BridgeCore<T> = LoopCore<DriveLine<T>>;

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

/// Checks what the drives read back while the bus came up against the cabinet file: each
/// axis's rated torque 0x6076 (mN·m, the cabinet's `rated_torque_nm` to the mN·m), its max
/// torque 0x6072 (‰, as written from `torque_limit_nm`) and its mode 0x6060 (CST). The first
/// difference is the error, naming the axis, the object, the expected and the read value.
pub fn verify_readback(
    cabinet: &Cabinet,
    setup: &BusSetup,
    info: &BusInfo,
) -> Result<(), TransportOpenError> {
    if info.axes.len() != cabinet.n() {
        return Err(TransportOpenError::AxisCount {
            expected: cabinet.n(),
            found: info.axes.len(),
        });
    }
    for (k, ((a, s), r)) in cabinet
        .axes
        .iter()
        .zip(&setup.axes)
        .zip(&info.axes)
        .enumerate()
    {
        let mismatch = |index, object, expected: i64, read: i64, unit| {
            (expected != read).then(|| TransportOpenError::Mismatch {
                axis: k,
                name: a.name.clone(),
                index,
                object,
                expected,
                read,
                unit,
            })
        };
        let rated_mnm = (a.rated_torque_nm * 1000.0).round() as i64;
        let checks = [
            mismatch(
                OBJ_RATED_TORQUE,
                "rated torque",
                rated_mnm,
                i64::from(r.rated_torque_mnm),
                "mN·m",
            ),
            mismatch(
                OBJ_MAX_TORQUE,
                "max torque",
                i64::from(s.max_torque_permille),
                i64::from(r.max_torque_permille),
                "‰ of the rated torque",
            ),
            mismatch(
                OBJ_MODE_OF_OPERATION,
                "mode of operation",
                i64::from(s.mode_of_operation),
                i64::from(r.mode_of_operation),
                "(10 = CST)",
            ),
        ];
        if let Some(e) = checks.into_iter().flatten().next() {
            return Err(e);
        }
    }
    Ok(())
}

/// The loop settings a cabinet implies: its axes' torque, slew, speed and position limits, its
/// `[watchdog]` and `[hold]` (with gravity compensation from `robot` if asked for).
pub fn loop_settings(cabinet: &Cabinet, robot: Option<&Robot>) -> LoopSettings {
    let mut limits = JointLimits::torque_only(&[]);
    for (j, a) in cabinet.axes.iter().enumerate() {
        limits.tau_max_nm[j] = a.torque_limit_nm;
        limits.slew_nm_per_cycle[j] = a.torque_slew_nm_per_cycle;
        limits.velocity_max_rad_s[j] = a.velocity_limit_rad_s;
        limits.position_min_rad[j] = a.position_min_rad;
        limits.position_max_rad[j] = a.position_max_rad;
    }
    let w = &cabinet.watchdog;
    limits.feedback_jump_factor = w.max_feedback_step_factor;
    limits.position_margin_rad = w.position_hard_margin_rad;
    let dt = cabinet.cycle_time_s;
    let timeout = ((w.hold_s / dt).round() as u64).max(u64::from(w.reuse_cycles));
    LoopSettings {
        period_ns: cabinet.cycle_ns(),
        lockstep: false,
        watchdog: WatchdogSettings {
            command_max_age_cycles: w.command_max_age_cycles,
            reuse_cycles: w.reuse_cycles,
            timeout_cycles: timeout,
            // A bridge that did not run for the watchdog's timeout latches `loop-stalled`: the
            // commands it holds are that old and the arm moved on. A shorter gap ages nothing:
            // the drives held the last torque meanwhile (the reuse stage's own choice), and the
            // newest command is the best there is. Counting such gaps into the watchdog and the
            // gate's freshness put a position hold (and its torque step) after every late wake
            // of the cycle thread: on this VM, while the host ran slow, emulated.toml tracked to
            // 1.9-2.0 mrad with 1-2 % limiter activity that way, 0.083 mrad without.
            stall_cycles: timeout.max(1),
        },
        limits,
        hold: HoldSettings {
            stiffness_nm_per_rad: cabinet.hold.stiffness_nm_per_rad,
            damping_nm_s_per_rad: cabinet.hold.damping_nm_s_per_rad,
            gravity: if cabinet.hold.gravity_compensation {
                robot.cloned()
            } else {
                None
            },
        },
    }
}

/// The line's own power state machine.
#[derive(Debug, Clone, Copy, PartialEq)]
enum LineState {
    Off,
    Enabling,
    On,
    QuickStopping,
    Disabling,
}

/// The fault-reset pulse on controlword bit 7: low for one cycle, then high for one.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum ResetPulse {
    Idle,
    Low,
    High,
}

/// Bus counters (published in diagnostics).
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
}

/// The enabling sequence's timing, s.
#[derive(Debug, Clone, Copy, PartialEq)]
struct EnableTiming {
    brake_release_s: f64,
    torque_ramp_s: f64,
    timeout_s: f64,
}

/// A line of CiA 402 drives as loop hardware; see the module doc.
pub struct DriveLine<T> {
    bus: T,
    n: usize,
    dt: f64,
    units: [AxisUnits; MAX_AXES],
    timing: EnableTiming,
    quick_stop_cycles: u64,
    bus_loss_cycles: u32,
    simulated: bool,
    line: LineState,
    enable: EnableSequence,
    cycle: u64,
    line_cycle: u64,
    reset_pulse: ResetPulse,
    reset_grace_until: u64,
    torque_scale: f64,
    out: [AxisOutputs; MAX_AXES],
    inp: [AxisInputs; MAX_AXES],
    health: BusHealth,
    axis_state: [State; MAX_AXES],
    mode_ok: bool,
    qd: [f64; MAX_AXES],
    bad_bus_run: u32,
    pending_fault: Option<HardwareFault>,
    enable_timed_out: bool,
    counters: BusCounters,
}

impl<T: Transport> DriveLine<T> {
    /// Brings `bus` to OP with the cabinet's [`bus_setup`], and exchanges one cycle with every
    /// axis disabled so that the first state holds real positions. Returns the line and what
    /// the drives reported while the bus came up.
    ///
    /// What the drives read back must agree with the cabinet file ([`verify_readback`]: rated
    /// torque 0x6076, max torque 0x6072, mode 0x6060); if not, the bus is shut down and the
    /// error names the axis, the object, the expected and the read value — the line never
    /// enables.
    pub fn open(mut bus: T, cabinet: &Cabinet) -> Result<(Self, BusInfo), TransportOpenError> {
        let setup = bus_setup(cabinet);
        let info = bus.open(&setup)?;
        if let Err(e) = verify_readback(cabinet, &setup, &info) {
            if let Err(s) = bus.shutdown() {
                tracing::warn!("{s}");
            }
            return Err(e);
        }
        let n = cabinet.n();
        let mut units = [AxisUnits {
            rated_torque_nm: 1.0,
            gear_ratio: 1.0,
            counts_per_rev: 1,
            direction: 1,
        }; MAX_AXES];
        for (j, a) in cabinet.axes.iter().enumerate() {
            units[j] = a.units();
        }
        let e = &cabinet.enable;
        let timing = EnableTiming {
            brake_release_s: e.brake_release_s,
            torque_ramp_s: e.torque_ramp_s,
            timeout_s: e.timeout_s,
        };
        let dt = cabinet.cycle_time_s;
        let mut line = DriveLine {
            bus,
            n,
            dt,
            units,
            timing,
            quick_stop_cycles: (cabinet.watchdog.quick_stop_timeout_s / dt).round() as u64,
            bus_loss_cycles: cabinet.watchdog.bus_loss_cycles,
            simulated: cabinet.transport.kind != crate::cabinet::TransportKind::Ethercat,
            line: LineState::Off,
            enable: EnableSequence::new(
                timing.brake_release_s,
                timing.torque_ramp_s,
                timing.timeout_s,
            ),
            cycle: 0,
            line_cycle: 0,
            reset_pulse: ResetPulse::Idle,
            reset_grace_until: 0,
            torque_scale: 0.0,
            out: [AxisOutputs::default(); MAX_AXES],
            inp: [AxisInputs::default(); MAX_AXES],
            health: BusHealth::OK,
            axis_state: [State::NotReadyToSwitchOn; MAX_AXES],
            mode_ok: false,
            qd: [0.0; MAX_AXES],
            bad_bus_run: 0,
            pending_fault: None,
            enable_timed_out: false,
            counters: BusCounters::default(),
        };
        line.write(&Actuation::OFF);
        Ok((line, info))
    }

    /// Marks the line as emulated or real (`StatusBits::SIMULATED`); by default every transport
    /// but EtherCAT counts as emulated.
    pub fn set_simulated(&mut self, simulated: bool) {
        self.simulated = simulated;
    }

    /// The transport.
    pub fn transport(&self) -> &T {
        &self.bus
    }

    /// The transport, mutably (fault injection in tests; shutdown).
    pub fn transport_mut(&mut self) -> &mut T {
        &mut self.bus
    }

    /// The outputs of the last cycle, one per axis.
    pub fn outputs(&self) -> &[AxisOutputs] {
        &self.out[..self.n]
    }

    /// The inputs of the last cycle, one per axis.
    pub fn inputs(&self) -> &[AxisInputs] {
        &self.inp[..self.n]
    }

    /// The bus health of the last cycle.
    pub fn last_health(&self) -> BusHealth {
        self.health
    }

    /// The decoded CiA 402 state of each axis (last fresh feedback).
    pub fn axis_states(&self) -> &[State] {
        &self.axis_state[..self.n]
    }

    /// The bus counters.
    pub fn bus_counters(&self) -> BusCounters {
        self.counters
    }

    fn any_powered(&self) -> bool {
        self.axis_state[..self.n].iter().any(|s| s.is_powered())
    }

    fn go(&mut self, line: LineState) {
        self.line = line;
        self.line_cycle = self.cycle;
    }

    /// The line's transitions for this cycle's request.
    fn follow(&mut self, request: PowerRequest) {
        use LineState::*;
        match (request, self.line) {
            (PowerRequest::Enable, Off) => {
                let t = self.timing;
                self.enable = EnableSequence::new(t.brake_release_s, t.torque_ramp_s, t.timeout_s);
                self.go(Enabling);
            }
            (PowerRequest::QuickStop, Enabling | On) => {
                if self.any_powered() {
                    self.go(QuickStopping)
                } else {
                    self.go(Disabling)
                }
            }
            (PowerRequest::QuickStop, Off) if self.any_powered() => self.go(QuickStopping),
            (PowerRequest::Disable, Enabling | On) => self.go(Disabling),
            (PowerRequest::Disable, Off) if self.any_powered() => self.go(Disabling),
            _ => {}
        }
    }

    /// This cycle's controlword, advancing the line's sequences.
    fn controlword(&mut self) -> u16 {
        let n = self.n;
        self.torque_scale = 0.0;
        match self.line {
            LineState::Off => {
                // Fault reset: bit 7 high for one cycle after at least one cycle low.
                if self.reset_pulse == ResetPulse::Low {
                    self.reset_pulse = ResetPulse::High;
                } else if self.reset_pulse == ResetPulse::High {
                    self.reset_pulse = ResetPulse::Idle;
                    return Command::FaultReset.controlword();
                }
                Command::DisableVoltage.controlword()
            }
            LineState::Enabling => {
                let a = self.enable.step(
                    &self.axis_state[..n],
                    self.mode_ok,
                    self.cycle as f64 * self.dt,
                );
                match a.status {
                    EnableStatus::InProgress => self.torque_scale = a.torque_scale,
                    EnableStatus::Enabled => {
                        self.torque_scale = 1.0;
                        self.go(LineState::On);
                    }
                    EnableStatus::DriveFault(k) => {
                        self.pending_fault = Some(HardwareFault {
                            code: FaultCode::DriveFault,
                            joint: Some(k),
                        });
                        self.go(LineState::Disabling);
                    }
                    EnableStatus::TimedOut => {
                        self.enable_timed_out = true;
                        self.go(LineState::Disabling);
                    }
                }
                a.controlword
            }
            LineState::On => {
                self.torque_scale = 1.0;
                Command::EnableOperation.controlword()
            }
            LineState::QuickStopping => {
                let settled = self.axis_state[..n].iter().enumerate().all(|(j, s)| {
                    !s.is_powered() || (*s == State::QuickStopActive && self.qd[j].abs() < 0.01)
                });
                if settled || self.cycle - self.line_cycle > self.quick_stop_cycles {
                    self.go(LineState::Disabling);
                    Command::DisableVoltage.controlword()
                } else {
                    Command::QuickStop.controlword()
                }
            }
            LineState::Disabling => {
                // Done when every axis left the powered states, or after the quick-stop time
                // regardless (on a lost bus the drives' own watchdogs disable them).
                let timeout = self.cycle - self.line_cycle > self.quick_stop_cycles;
                if (!self.any_powered() && self.cycle > self.line_cycle + 1) || timeout {
                    self.go(LineState::Off);
                }
                Command::DisableVoltage.controlword()
            }
        }
    }

    fn decode(&mut self, fb: &mut Feedback) {
        let n = self.n;
        let h = self.health;
        let c = &mut self.counters;
        c.cycles += 1;
        c.lost_cycles += u64::from(h.lost_cycle);
        c.late_cycles += u64::from(h.late);
        c.wkc_errors += u64::from(!h.working_counter_ok);
        c.not_op_cycles += u64::from(!h.all_op);
        let bad = h.lost_cycle || !h.working_counter_ok;
        self.bad_bus_run = if bad { self.bad_bus_run + 1 } else { 0 };
        if !h.all_op || self.bad_bus_run >= self.bus_loss_cycles {
            fb.fault = Some(HardwareFault {
                code: FaultCode::BusLoss,
                joint: None,
            });
        }
        fb.fresh = h.inputs_fresh();
        if !fb.fresh {
            return;
        }
        let mut mode_ok = true;
        for j in 0..n {
            let i = &self.inp[j];
            let u = &self.units[j];
            fb.q[j] = u.counts_to_rad(i.position_actual);
            fb.qd[j] = u.counts_per_s_to_rad_per_s(i.velocity_actual);
            fb.tau_measured[j] = u.permille_to_torque(i.torque_actual);
            self.qd[j] = fb.qd[j];
            let s = State::from_statusword(i.statusword).unwrap_or(State::NotReadyToSwitchOn);
            self.axis_state[j] = s;
            mode_ok &= i.mode_display == MODE_CST;
            if s.is_fault() && fb.fault.is_none() && self.cycle > self.reset_grace_until {
                fb.fault = Some(HardwareFault {
                    code: FaultCode::DriveFault,
                    joint: Some(j),
                });
            }
        }
        self.mode_ok = mode_ok;
    }
}

impl<T: Transport> Hardware for DriveLine<T> {
    fn n(&self) -> usize {
        self.n
    }

    fn simulated(&self) -> bool {
        self.simulated
    }

    fn write(&mut self, act: &Actuation) {
        self.cycle += 1;
        if act.fault_reset {
            self.reset_pulse = ResetPulse::Low;
            // Faulted drives need the pulse (2 cycles) and a cycle to report.
            self.reset_grace_until = self.cycle + 6;
        }
        self.follow(act.request);
        let cw = self.controlword();
        let apply = act.request == PowerRequest::Enable
            && matches!(self.line, LineState::Enabling | LineState::On);
        for j in 0..self.n {
            let tau = if apply {
                act.tau[j] * self.torque_scale
            } else {
                0.0
            };
            // Finite by construction (gate + clamps); a failure is a numerical fault, never 0.
            let t = match self.units[j].torque_to_permille(tau) {
                Ok(t) => t,
                Err(_) => {
                    self.pending_fault = Some(HardwareFault {
                        code: FaultCode::NumericalFault,
                        joint: Some(j),
                    });
                    0
                }
            };
            self.out[j] = AxisOutputs {
                controlword: cw,
                mode_of_operation: MODE_CST,
                target_torque: t,
            };
        }
        let n = self.n;
        self.health = self.bus.exchange(&self.out[..n], &mut self.inp[..n]);
    }

    fn read(&mut self, fb: &mut Feedback) {
        self.decode(fb);
        if let Some(f) = self.pending_fault.take() {
            fb.fault = Some(f);
        }
        fb.enable_timed_out = std::mem::take(&mut self.enable_timed_out);
        // The sample's time on the bus's clock where the transport knows it (see
        // `Transport::sample_time_ns`), else when it was read.
        fb.stamp_ns = self.bus.sample_time_ns().unwrap_or_else(monotonic_ns);
        fb.at_limit = false;
        fb.power = match self.line {
            LineState::Off => Power::Disabled,
            LineState::Enabling => Power::Enabling {
                torque_scale: self.torque_scale,
            },
            LineState::On => Power::Enabled,
            LineState::QuickStopping | LineState::Disabling => Power::Stopping,
        };
    }

    fn counters(&self) -> [Option<Counter>; 4] {
        let c = &self.counters;
        [
            Some(("lost_cycles", c.lost_cycles)),
            Some(("late_cycles", c.late_cycles)),
            Some(("wkc_errors", c.wkc_errors)),
            Some(("not_op", c.not_op_cycles)),
        ]
    }
}

impl<T: Transport + ?Sized> Transport for Box<T> {
    fn open(&mut self, setup: &BusSetup) -> Result<BusInfo, TransportOpenError> {
        (**self).open(setup)
    }

    fn exchange(&mut self, outputs: &[AxisOutputs], inputs: &mut [AxisInputs]) -> BusHealth {
        (**self).exchange(outputs, inputs)
    }

    fn period_ns(&self) -> u64 {
        (**self).period_ns()
    }

    fn sample_time_ns(&self) -> Option<u64> {
        (**self).sample_time_ns()
    }

    fn shutdown(&mut self) -> Result<(), TransportShutdownError> {
        (**self).shutdown()
    }
}

#[cfg(test)]
mod tests;
