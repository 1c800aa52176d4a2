//! The cabinet description: the drives, their units and limits, the bus and the safety
//! thresholds, loaded from TOML (`launch/cabinets/*.toml`).
//!
//! (Over 600 lines: a fifth is the validation of every field with its name, a sixth the tests.)
//!
//! ```toml
//! name = "emulated"
//! cycle_time_s = 0.001
//!
//! [transport]
//! kind = "emulated"            # or "ethercat"
//! # interface = "enp3s0"       # ethercat: the NIC of the MainDevice
//! # expected_subdevices = 6    # ethercat: SubDevices that must answer
//! # [transport.options]        # ethercat: transport-specific table, parsed by that transport
//!
//! [watchdog]
//! reuse_cycles = 2             # missed command cycles that reuse the last torque
//! hold_s = 0.020               # then hold position until this long without a command
//! command_max_age_cycles = 2   # a command older than this many states is stale
//! bus_loss_cycles = 3          # consecutive bad bus cycles = bus loss
//! drive_watchdog_cycles = 4    # the drives' own communication watchdog
//! quick_stop_timeout_s = 0.5   # longest quick stop before disabling regardless
//! max_feedback_step_factor = 4.0  # |Δq| per cycle above factor × velocity limit × cycle = glitch
//! position_hard_margin_rad = 0.1  # this far past a soft position limit = latched fault
//!
//! [enable]
//! brake_release_s = 0.1        # wait after "operation enabled" before any torque
//! torque_ramp_s = 0.02         # every command scaled 0 → 1 over this (keep it short)
//! timeout_s = 2.0              # the whole sequence, else back to disabled
//!
//! [hold]
//! stiffness_nm_per_rad = 300.0 # position hold while commands are missing
//! damping_nm_s_per_rad = 30.0
//! gravity_compensation = true
//!
//! [[axis]]
//! name = "j1"
//! rated_torque_nm = 1.6        # motor rated torque (0x6076), motor side
//! gear_ratio = 100.0           # motor turns per joint turn
//! encoder_counts_per_rev = 131072
//! direction = 1                # ±1
//! torque_limit_nm = 97.6       # joint side, |τ| ≤ this (and 0x6072 in the drive)
//! torque_slew_nm_per_cycle = 5.0
//! velocity_limit_rad_s = 3.0   # over-speed → quick stop
//! position_min_rad = -2.7      # soft limits: outside, only torque back toward the range;
//!                              # past them by position_hard_margin_rad: latched fault
//! position_max_rad = 2.7
//! # velocity_window_cycles = 2 # emulated drive: 0x606C from the encoder over 2 cycles (0: ideal)
//! # emulated_rated_torque_nm = 2.0   # emulated drive: its own 0x6076 (a mismatching drive)
//! # emulated_max_torque_permille = 1000  # emulated drive: its ceiling on 0x6072
//! ```
//!
//! Every table denies unknown keys, and [`Cabinet::validate`] names the field and value of the
//! first bad entry (`axis[2].gear_ratio`).
//!
//! # Examples
//!
//! ```no_run
//! use arm_bridge::cabinet::Cabinet;
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let cabinet = Cabinet::load("launch/cabinets/emulated.toml")?;
//! println!("{} axes at {} s", cabinet.axes.len(), cabinet.cycle_time_s);
//! # Ok(()) }
//! ```

use crate::units::AxisUnits;
use arm_model::{FileKind, FileLoadError};
use serde::Deserialize;
use std::path::Path;

/// The longest quick stop a cabinet may ask for before the drives are disabled regardless, s
/// (the supervisor's Ctrl-C grace is twice it).
pub const MAX_QUICK_STOP_TIMEOUT_S: f64 = 10.0;

/// The largest `max_feedback_step_factor`: a bound past 100 × the speed limit per cycle no
/// longer tells a glitch from motion.
pub const MAX_FEEDBACK_STEP_FACTOR: f64 = 100.0;

/// The smallest `position_hard_margin_rad`, rad (a few encoder counts of a geared axis).
pub const MIN_POSITION_MARGIN_RAD: f64 = 0.001;

/// The largest `position_hard_margin_rad`, rad (≈ 29°: further is no hard limit).
pub const MAX_POSITION_MARGIN_RAD: f64 = 0.5;

/// The longest brake release, torque ramp or whole enabling sequence, s.
pub const MAX_ENABLE_S: f64 = 60.0;

/// Why a cabinet description was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum CabinetLoadError {
    /// Malformed TOML, an unknown key, a missing field or a wrong type.
    #[error("{origin}: {reason}")]
    Syntax {
        /// File path (or `<string>`).
        origin: String,
        /// The parser's message (names the key and line).
        reason: String,
    },
    /// A value is impossible or inconsistent.
    #[error("{origin}: field '{field}': {reason}")]
    Invalid {
        /// File path (or `<string>`).
        origin: String,
        /// The field, e.g. `axis[2].gear_ratio` (0-based axis index).
        field: String,
        /// What is wrong, quoting the value.
        reason: String,
    },
}

/// Which transport the cabinet uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TransportKind {
    /// In-process emulated CiA 402 drives with the plant's rigid-body dynamics behind them.
    Emulated,
    /// A real EtherCAT line (or the in-repo SubDevice emulator).
    Ethercat,
}

/// A fault the emulated bus injects at a given time (emulated transport only).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FaultInjection {
    /// Bus time when it happens, s since the bus opened.
    pub at_s: f64,
    /// `drop` (lost cycles), `late` (late cycles), `drive-fault`, `encoder-glitch`, `bus-loss`.
    pub kind: String,
    /// Axis (0-based) for `drive-fault` and `encoder-glitch`.
    #[serde(default)]
    pub axis: usize,
    /// Number of cycles for `drop` and `late` (default 1).
    #[serde(default = "one")]
    pub cycles: u32,
    /// Size of an `encoder-glitch` jump, counts (default 100000).
    #[serde(default = "glitch_counts")]
    pub counts: i32,
}

fn one() -> u32 {
    1
}
fn glitch_counts() -> i32 {
    100_000
}

/// The `[transport]` table.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TransportConfig {
    /// `emulated` or `ethercat`.
    pub kind: TransportKind,
    /// EtherCAT: the network interface of the MainDevice (e.g. `enp3s0`).
    #[serde(default)]
    pub interface: Option<String>,
    /// EtherCAT: the number of SubDevices that must answer.
    #[serde(default)]
    pub expected_subdevices: Option<usize>,
    /// Transport-specific settings (EtherCAT PDO layout, …), parsed and validated by the
    /// transport itself.
    #[serde(default)]
    pub options: toml::Table,
    /// Emulated: faults to inject (`[[transport.fault]]`).
    #[serde(default, rename = "fault")]
    pub faults: Vec<FaultInjection>,
    /// Emulated: cycles from the exchange whose inputs a command answers to the one whose
    /// outputs apply it (0..=[`MAX_EMULATED_DELAY_CYCLES`], default 1, as an EtherCAT frame
    /// samples its inputs before it latches its outputs). 0 is the best case of an in-cycle
    /// exchange (the answer applied before the next sample); 2 or more model a drive's own
    /// command filter.
    #[serde(default = "one")]
    pub command_delay_cycles: u32,
}

/// The longest command delay an emulated transport models, cycles.
pub const MAX_EMULATED_DELAY_CYCLES: u32 = 8;

/// The `[watchdog]` table: command and bus watchdog thresholds.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WatchdogConfig {
    /// Consecutive cycles without a new valid command that reuse the last torque (default 2).
    pub reuse_cycles: u32,
    /// Time without a valid command after which the hold ends in a quick stop, latched, s
    /// (default 0.020).
    pub hold_s: f64,
    /// A command answering a state more than this many cycles old is stale (default 2).
    pub command_max_age_cycles: u32,
    /// Consecutive bad bus cycles (lost, wrong working counter) that make a bus loss (default 3).
    pub bus_loss_cycles: u32,
    /// The drives' communication watchdog, cycles (default 4).
    pub drive_watchdog_cycles: u32,
    /// Longest quick stop before the drives are disabled regardless, s (default 0.5).
    pub quick_stop_timeout_s: f64,
    /// A position step per cycle above `factor × velocity_limit × cycle_time` is an impossible
    /// feedback jump (encoder glitch) → quick stop, latched (default 4, within 1..=100).
    pub max_feedback_step_factor: f64,
    /// Hard margin past the soft position limits, rad: a joint further out than this while the
    /// drives are powered latches a `position-limit` fault on it (default 0.1, within
    /// 0.001..=0.5). Within the margin only outward torque is cut.
    pub position_hard_margin_rad: f64,
}

impl Default for WatchdogConfig {
    fn default() -> Self {
        WatchdogConfig {
            reuse_cycles: 2,
            hold_s: 0.020,
            command_max_age_cycles: 2,
            bus_loss_cycles: 3,
            drive_watchdog_cycles: 4,
            quick_stop_timeout_s: 0.5,
            max_feedback_step_factor: 4.0,
            position_hard_margin_rad: 0.1,
        }
    }
}

/// The `[enable]` table: the enabling sequence.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EnableConfig {
    /// Wait after all drives report "operation enabled" before any torque, s (default 0.1).
    pub brake_release_s: f64,
    /// Every command scaled in linearly from 0 to 1 over this after the brake release, s
    /// (default 0.02). The controller does not know the ramp, and the slew limit already bounds
    /// how fast torque rises, so a long ramp only delays the approach: on the paper scenario
    /// 0.05 s made joint 6's torque RMS 1.18× the simulator's, 0.02 s 1.09×.
    pub torque_ramp_s: f64,
    /// The whole sequence must finish within this, else back to disabled, s (default 2).
    pub timeout_s: f64,
}

impl Default for EnableConfig {
    fn default() -> Self {
        EnableConfig {
            brake_release_s: 0.1,
            torque_ramp_s: 0.02,
            timeout_s: 2.0,
        }
    }
}

/// The `[hold]` table: how the bridge holds position while commands are missing.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HoldConfig {
    /// Position stiffness, N·m/rad (default 300).
    pub stiffness_nm_per_rad: f64,
    /// Velocity damping, N·m·s/rad (default 30).
    pub damping_nm_s_per_rad: f64,
    /// Add the model's gravity torque at the measured position (default true).
    pub gravity_compensation: bool,
}

impl Default for HoldConfig {
    fn default() -> Self {
        HoldConfig {
            stiffness_nm_per_rad: 300.0,
            damping_nm_s_per_rad: 30.0,
            gravity_compensation: true,
        }
    }
}

/// One `[[axis]]`: a drive, its motor and gearbox, and the joint's limits.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AxisConfig {
    /// Name (e.g. `j1`).
    pub name: String,
    /// Motor rated torque (0x6076), N·m, motor side.
    pub rated_torque_nm: f64,
    /// Motor turns per joint turn (> 0).
    pub gear_ratio: f64,
    /// Encoder counts per motor revolution.
    pub encoder_counts_per_rev: u32,
    /// Mounting direction, +1 or −1.
    pub direction: i8,
    /// Largest |joint torque| accepted, N·m; also the drive-side clamp 0x6072.
    pub torque_limit_nm: f64,
    /// Largest change of the applied joint torque per cycle, N·m.
    pub torque_slew_nm_per_cycle: f64,
    /// Over-speed threshold, rad/s (joint side).
    pub velocity_limit_rad_s: f64,
    /// Soft lower position limit, rad.
    pub position_min_rad: f64,
    /// Soft upper position limit, rad.
    pub position_max_rad: f64,
    /// The emulated drive differentiates its encoder over this many cycles for the velocity it
    /// reports (0x606C); 0 (default) reports the sensed velocity. At most 64.
    #[serde(default)]
    pub velocity_window_cycles: u32,
    /// Emulated drive only: the rated torque (0x6076) the emulated drive really has, N·m, motor
    /// side — it reports it and scales its torque by it (default: `rated_torque_nm`). A value
    /// that differs from `rated_torque_nm` is a cabinet file that does not match its drive: the
    /// bridge reads 0x6076 back and refuses to enable.
    #[serde(default)]
    pub emulated_rated_torque_nm: Option<f64>,
    /// Emulated drive only: the largest max torque (0x6072) the emulated drive accepts, per
    /// mille; a larger write is clamped to it, as drives clamp to their motor's peak (default:
    /// no ceiling). Below the cabinet's limit the 0x6072 read-back differs and the bridge
    /// refuses to enable.
    #[serde(default)]
    pub emulated_max_torque_permille: Option<u16>,
}

impl AxisConfig {
    /// The unit conversion of the emulated drive of this axis: the cabinet's, with
    /// `emulated_rated_torque_nm` as its rated torque when given.
    pub fn emulated_units(&self) -> AxisUnits {
        AxisUnits {
            rated_torque_nm: self
                .emulated_rated_torque_nm
                .unwrap_or(self.rated_torque_nm),
            ..self.units()
        }
    }

    /// The axis's unit conversion.
    pub fn units(&self) -> AxisUnits {
        AxisUnits {
            rated_torque_nm: self.rated_torque_nm,
            gear_ratio: self.gear_ratio,
            counts_per_rev: self.encoder_counts_per_rev,
            direction: self.direction,
        }
    }
}

/// A whole cabinet description.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Cabinet {
    /// Name (for logs and diagnostics).
    pub name: String,
    /// Bus cycle time, s (default 0.001).
    #[serde(default = "default_cycle")]
    pub cycle_time_s: f64,
    /// The bus.
    pub transport: TransportConfig,
    /// Command and bus watchdog thresholds.
    #[serde(default)]
    pub watchdog: WatchdogConfig,
    /// The enabling sequence.
    #[serde(default)]
    pub enable: EnableConfig,
    /// Position hold while commands are missing.
    #[serde(default)]
    pub hold: HoldConfig,
    /// The axes, base to tip, in bus order (`[[axis]]`).
    #[serde(rename = "axis")]
    pub axes: Vec<AxisConfig>,
}

fn default_cycle() -> f64 {
    0.001
}

impl Cabinet {
    /// Reads, parses and validates a cabinet file; the error is the one file-load error of
    /// every input file (the I/O error, or this module's [`CabinetLoadError`], as its source).
    pub fn load(path: impl AsRef<Path>) -> Result<Cabinet, FileLoadError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path)
            .map_err(|e| FileLoadError::read(FileKind::Cabinet, path, e))?;
        Cabinet::from_toml(&text, &path.display().to_string())
            .map_err(|e| FileLoadError::invalid(FileKind::Cabinet, path, e))
    }

    /// Parses and validates a cabinet description; `origin` names it in errors.
    pub fn from_toml(text: &str, origin: &str) -> Result<Cabinet, CabinetLoadError> {
        let cabinet: Cabinet = toml::from_str(text).map_err(|e| CabinetLoadError::Syntax {
            origin: origin.to_string(),
            reason: e.to_string(),
        })?;
        cabinet.validate(origin)?;
        Ok(cabinet)
    }

    /// The actuator description of this cabinet's path, the one the controller shapes its
    /// torque within (the bridge's own limits are then only the safety net): each axis's torque
    /// limit and slew per cycle, its torque step at the joint (the drive's 1 ‰ of the rated
    /// torque, times the gear ratio), and the command delay (one cycle on a real bus: a command
    /// computed from the state of exchange k goes out in exchange k + 1; an emulated
    /// transport's `command_delay_cycles`).
    pub fn actuator_limits(&self) -> arm_interfaces::actuator::ActuatorLimits {
        let mut a = arm_interfaces::actuator::ActuatorLimits::unlimited(self.n());
        for (j, axis) in self.axes.iter().enumerate() {
            a.torque_limit_nm[j] = axis.torque_limit_nm;
            a.slew_nm_per_cycle[j] = axis.torque_slew_nm_per_cycle;
            a.resolution_nm[j] = axis.rated_torque_nm * axis.gear_ratio / 1000.0;
        }
        a.delay_cycles = self.transport.command_delay_cycles;
        a
    }

    /// The cycle time, ns.
    pub fn cycle_ns(&self) -> u64 {
        arm_interfaces::clock::s_to_ns(self.cycle_time_s)
    }

    /// Number of axes.
    pub fn n(&self) -> usize {
        self.axes.len()
    }

    /// Checks every value; the error names the first bad field and quotes its value.
    pub fn validate(&self, origin: &str) -> Result<(), CabinetLoadError> {
        let bad = |field: String, reason: String| CabinetLoadError::Invalid {
            origin: origin.to_string(),
            field,
            reason,
        };
        let positive = |field: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(bad(
                    field.into(),
                    format!("must be a finite number > 0, got {v}"),
                ))
            }
        };
        let non_negative = |field: &str, v: f64| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(bad(
                    field.into(),
                    format!("must be a finite number ≥ 0, got {v}"),
                ))
            }
        };
        if self.name.trim().is_empty() {
            return Err(bad("name".into(), "must not be empty".into()));
        }
        positive("cycle_time_s", self.cycle_time_s)?;
        if !(0.000_1..=0.1).contains(&self.cycle_time_s) {
            return Err(bad(
                "cycle_time_s".into(),
                format!("must be within 0.0001..=0.1 s, got {}", self.cycle_time_s),
            ));
        }
        let n = self.axes.len();
        if n == 0 || n > crate::transport::MAX_AXES {
            return Err(bad(
                "axis".into(),
                format!(
                    "needs 1 to {} [[axis]] entries, got {n}",
                    crate::transport::MAX_AXES
                ),
            ));
        }
        let t = &self.transport;
        match t.kind {
            TransportKind::Ethercat => {
                match &t.interface {
                    Some(i) if !i.trim().is_empty() => {}
                    _ => {
                        return Err(bad(
                            "transport.interface".into(),
                            "required for kind = \"ethercat\" (the MainDevice's network interface)"
                                .into(),
                        ))
                    }
                }
                match t.expected_subdevices {
                    Some(k) if k == n => {}
                    Some(k) => {
                        return Err(bad(
                            "transport.expected_subdevices".into(),
                            format!("{k} does not match the {n} [[axis]] entries"),
                        ))
                    }
                    None => {
                        return Err(bad(
                            "transport.expected_subdevices".into(),
                            "required for kind = \"ethercat\"".into(),
                        ))
                    }
                }
                if !t.faults.is_empty() {
                    return Err(bad(
                        "transport.fault".into(),
                        "fault injection exists only for kind = \"emulated\"".into(),
                    ));
                }
                if t.command_delay_cycles != 1 {
                    return Err(bad(
                        "transport.command_delay_cycles".into(),
                        format!(
                            "{} given, but a real bus's delay is what it is (one cycle); only kind = \"emulated\" models another",
                            t.command_delay_cycles
                        ),
                    ));
                }
            }
            TransportKind::Emulated => {
                if let Some(i) = &t.interface {
                    return Err(bad(
                        "transport.interface".into(),
                        format!("'{i}' given, but kind = \"emulated\" has no interface"),
                    ));
                }
                if let Some(k) = t.expected_subdevices {
                    if k != n {
                        return Err(bad(
                            "transport.expected_subdevices".into(),
                            format!("{k} does not match the {n} [[axis]] entries"),
                        ));
                    }
                }
                if t.command_delay_cycles > MAX_EMULATED_DELAY_CYCLES {
                    return Err(bad(
                        "transport.command_delay_cycles".into(),
                        format!(
                            "{} is more than {MAX_EMULATED_DELAY_CYCLES}",
                            t.command_delay_cycles
                        ),
                    ));
                }
            }
        }
        const KINDS: [&str; 5] = ["drop", "late", "drive-fault", "encoder-glitch", "bus-loss"];
        for (i, f) in t.faults.iter().enumerate() {
            non_negative(&format!("transport.fault[{i}].at_s"), f.at_s)?;
            if !KINDS.contains(&f.kind.as_str()) {
                return Err(bad(
                    format!("transport.fault[{i}].kind"),
                    format!(
                        "unknown fault '{}', expected one of {}",
                        f.kind,
                        KINDS.join(", ")
                    ),
                ));
            }
            if f.axis >= n {
                return Err(bad(
                    format!("transport.fault[{i}].axis"),
                    format!("axis {} does not exist (0..{n})", f.axis),
                ));
            }
        }
        let w = &self.watchdog;
        positive("watchdog.hold_s", w.hold_s)?;
        positive("watchdog.quick_stop_timeout_s", w.quick_stop_timeout_s)?;
        positive(
            "watchdog.max_feedback_step_factor",
            w.max_feedback_step_factor,
        )?;
        if w.bus_loss_cycles == 0 {
            return Err(bad(
                "watchdog.bus_loss_cycles".into(),
                "must be ≥ 1, got 0".into(),
            ));
        }
        if w.drive_watchdog_cycles == 0 {
            return Err(bad(
                "watchdog.drive_watchdog_cycles".into(),
                "must be ≥ 1, got 0".into(),
            ));
        }
        // Upper bounds: a watchdog that waits seconds is no watchdog (and the loop core's
        // counters are bounded by MAX_WATCHDOG_CYCLES).
        let max_cycles = arm_loop::settings::MAX_WATCHDOG_CYCLES;
        for (field, v) in [
            ("watchdog.reuse_cycles", w.reuse_cycles),
            ("watchdog.command_max_age_cycles", w.command_max_age_cycles),
            ("watchdog.bus_loss_cycles", w.bus_loss_cycles),
            ("watchdog.drive_watchdog_cycles", w.drive_watchdog_cycles),
        ] {
            if v > max_cycles {
                return Err(bad(
                    field.into(),
                    format!("must be ≤ {max_cycles} cycles, got {v}"),
                ));
            }
        }
        let max_hold_s = f64::from(max_cycles) * self.cycle_time_s;
        if w.hold_s > max_hold_s {
            return Err(bad(
                "watchdog.hold_s".into(),
                format!(
                    "must be ≤ {max_cycles} cycles = {max_hold_s} s, got {} s",
                    w.hold_s
                ),
            ));
        }
        if !(1.0..=MAX_FEEDBACK_STEP_FACTOR).contains(&w.max_feedback_step_factor) {
            return Err(bad(
                "watchdog.max_feedback_step_factor".into(),
                format!(
                    "must be within 1..={MAX_FEEDBACK_STEP_FACTOR}, got {}",
                    w.max_feedback_step_factor
                ),
            ));
        }
        if !(MIN_POSITION_MARGIN_RAD..=MAX_POSITION_MARGIN_RAD)
            .contains(&w.position_hard_margin_rad)
        {
            return Err(bad(
                "watchdog.position_hard_margin_rad".into(),
                format!(
                    "must be within {MIN_POSITION_MARGIN_RAD}..={MAX_POSITION_MARGIN_RAD} rad, got {}",
                    w.position_hard_margin_rad
                ),
            ));
        }
        if w.quick_stop_timeout_s > MAX_QUICK_STOP_TIMEOUT_S {
            return Err(bad(
                "watchdog.quick_stop_timeout_s".into(),
                format!(
                    "must be ≤ {MAX_QUICK_STOP_TIMEOUT_S} s, got {} s",
                    w.quick_stop_timeout_s
                ),
            ));
        }
        let reuse_s = w.reuse_cycles as f64 * self.cycle_time_s;
        if w.hold_s < reuse_s {
            return Err(bad(
                "watchdog.hold_s".into(),
                format!(
                    "{} s is shorter than reuse_cycles × cycle_time_s = {reuse_s} s",
                    w.hold_s
                ),
            ));
        }
        let e = &self.enable;
        non_negative("enable.brake_release_s", e.brake_release_s)?;
        non_negative("enable.torque_ramp_s", e.torque_ramp_s)?;
        positive("enable.timeout_s", e.timeout_s)?;
        for (field, v) in [
            ("enable.brake_release_s", e.brake_release_s),
            ("enable.torque_ramp_s", e.torque_ramp_s),
            ("enable.timeout_s", e.timeout_s),
        ] {
            if v > MAX_ENABLE_S {
                return Err(bad(
                    field.into(),
                    format!("must be ≤ {MAX_ENABLE_S} s, got {v} s"),
                ));
            }
        }
        if e.timeout_s <= e.brake_release_s + e.torque_ramp_s {
            return Err(bad(
                "enable.timeout_s".into(),
                format!(
                    "{} s leaves no time after brake_release_s + torque_ramp_s = {} s",
                    e.timeout_s,
                    e.brake_release_s + e.torque_ramp_s
                ),
            ));
        }
        non_negative("hold.stiffness_nm_per_rad", self.hold.stiffness_nm_per_rad)?;
        non_negative("hold.damping_nm_s_per_rad", self.hold.damping_nm_s_per_rad)?;
        for (i, a) in self.axes.iter().enumerate() {
            let f = |name: &str| format!("axis[{i}].{name}");
            if a.name.trim().is_empty() {
                return Err(bad(f("name"), "must not be empty".into()));
            }
            positive(&f("rated_torque_nm"), a.rated_torque_nm)?;
            positive(&f("gear_ratio"), a.gear_ratio)?;
            if a.encoder_counts_per_rev == 0 {
                return Err(bad(
                    f("encoder_counts_per_rev"),
                    "must be > 0, got 0".into(),
                ));
            }
            if a.direction != 1 && a.direction != -1 {
                return Err(bad(
                    f("direction"),
                    format!("must be 1 or -1, got {}", a.direction),
                ));
            }
            positive(&f("torque_limit_nm"), a.torque_limit_nm)?;
            positive(&f("torque_slew_nm_per_cycle"), a.torque_slew_nm_per_cycle)?;
            positive(&f("velocity_limit_rad_s"), a.velocity_limit_rad_s)?;
            if a.velocity_window_cycles > crate::velocity::MAX_VELOCITY_WINDOW {
                return Err(bad(
                    f("velocity_window_cycles"),
                    format!("must be at most 64, got {}", a.velocity_window_cycles),
                ));
            }
            if let Some(r) = a.emulated_rated_torque_nm {
                positive(&f("emulated_rated_torque_nm"), r)?;
            }
            let u = a.units();
            let max_permille = u.torque_limit_to_permille(a.torque_limit_nm);
            if max_permille > i16::MAX as u16 {
                return Err(bad(
                    f("torque_limit_nm"),
                    format!(
                        "{} N·m is {max_permille} ‰ of the rated torque, past the drive's i16 range",
                        a.torque_limit_nm
                    ),
                ));
            }
            if !(a.position_min_rad.is_finite()
                && a.position_max_rad.is_finite()
                && a.position_min_rad < a.position_max_rad)
            {
                return Err(bad(
                    f("position_min_rad"),
                    format!(
                        "soft limits must be finite with min < max, got {} .. {}",
                        a.position_min_rad, a.position_max_rad
                    ),
                ));
            }
            // The encoder must represent the whole range in i32 counts.
            let span = a.position_min_rad.abs().max(a.position_max_rad.abs()) * 2.0;
            if (span * u.counts_per_rad().abs()) >= i32::MAX as f64 {
                return Err(bad(
                    f("encoder_counts_per_rev"),
                    format!(
                        "{} counts/rev × gear {} overflow i32 over the position range",
                        a.encoder_counts_per_rev, a.gear_ratio
                    ),
                ));
            }
            if let Some(j) = self.axes[..i].iter().position(|b| b.name == a.name) {
                return Err(bad(
                    f("name"),
                    format!("'{}' is already the name of axis[{j}]", a.name),
                ));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A valid two-axis cabinet used by the tests of this crate.
    pub(crate) const TWO_AXES: &str = r#"
name = "test"
cycle_time_s = 0.001
[transport]
kind = "emulated"
[enable]
brake_release_s = 0.01
torque_ramp_s = 0.005
timeout_s = 0.5
[[axis]]
name = "j1"
rated_torque_nm = 1.0
gear_ratio = 100.0
encoder_counts_per_rev = 131072
direction = 1
torque_limit_nm = 80.0
torque_slew_nm_per_cycle = 10.0
velocity_limit_rad_s = 3.0
position_min_rad = -2.5
position_max_rad = 2.5
[[axis]]
name = "j2"
rated_torque_nm = 0.5
gear_ratio = 80.0
encoder_counts_per_rev = 131072
direction = -1
torque_limit_nm = 30.0
torque_slew_nm_per_cycle = 5.0
velocity_limit_rad_s = 4.0
position_min_rad = -2.0
position_max_rad = 2.0
"#;

    #[test]
    fn a_valid_cabinet_loads_with_defaults() {
        let sut = Cabinet::from_toml(TWO_AXES, "t").unwrap();
        assert_eq!(sut.n(), 2);
        assert_eq!(sut.watchdog.reuse_cycles, 2);
        assert_eq!(sut.cycle_ns(), 1_000_000);
        assert_eq!(sut.axes[1].direction, -1);
    }

    #[test]
    fn the_shipped_emulated_cabinet_is_valid() {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../launch/cabinets/emulated.toml"
        );
        let sut = Cabinet::load(path).unwrap();
        assert_eq!(sut.transport.kind, TransportKind::Emulated);
        assert_eq!(sut.n(), 6);
    }

    fn err_field(text: &str) -> String {
        match Cabinet::from_toml(text, "t") {
            Err(CabinetLoadError::Invalid { field, .. }) => field,
            other => panic!("expected an invalid field, got {other:?}"),
        }
    }

    #[test]
    fn a_bad_gear_ratio_is_refused_with_the_field_named() {
        let text = TWO_AXES.replace("gear_ratio = 80.0", "gear_ratio = -80.0");
        assert_eq!(err_field(&text), "axis[1].gear_ratio");
        let msg = Cabinet::from_toml(&text, "cab.toml")
            .unwrap_err()
            .to_string();
        assert!(msg.contains("cab.toml") && msg.contains("-80"), "{msg}");
    }

    #[test]
    fn watchdog_parameters_past_their_bounds_are_refused_with_the_field_named() {
        let with = |block: &str| TWO_AXES.replacen("[[axis]]", &format!("{block}\n[[axis]]"), 1);
        for (block, field) in [
            ("[watchdog]\nreuse_cycles = 5000", "watchdog.reuse_cycles"),
            (
                "[watchdog]\nbus_loss_cycles = 100000",
                "watchdog.bus_loss_cycles",
            ),
            ("[watchdog]\nhold_s = 5.0", "watchdog.hold_s"),
            (
                "[watchdog]\nquick_stop_timeout_s = 3600.0",
                "watchdog.quick_stop_timeout_s",
            ),
            (
                "[watchdog]\ncommand_max_age_cycles = 1001",
                "watchdog.command_max_age_cycles",
            ),
            (
                "[watchdog]\ndrive_watchdog_cycles = 1001",
                "watchdog.drive_watchdog_cycles",
            ),
            (
                "[watchdog]\nmax_feedback_step_factor = 1000.0",
                "watchdog.max_feedback_step_factor",
            ),
            (
                "[watchdog]\nmax_feedback_step_factor = 0.5",
                "watchdog.max_feedback_step_factor",
            ),
            (
                "[watchdog]\nposition_hard_margin_rad = 2.0",
                "watchdog.position_hard_margin_rad",
            ),
            (
                "[watchdog]\nposition_hard_margin_rad = 0.0",
                "watchdog.position_hard_margin_rad",
            ),
            (
                "[watchdog]\nposition_hard_margin_rad = nan",
                "watchdog.position_hard_margin_rad",
            ),
        ] {
            assert_eq!(err_field(&with(block)), field, "{block}");
        }
        assert!(Cabinet::from_toml(&with("[watchdog]\nhold_s = 0.5"), "t").is_ok());
    }

    #[test]
    fn enabling_times_past_their_bounds_are_refused_with_the_field_named() {
        for (from, to, field) in [
            ("timeout_s = 0.5", "timeout_s = 1e6", "enable.timeout_s"),
            (
                "brake_release_s = 0.01",
                "brake_release_s = 100.0",
                "enable.brake_release_s",
            ),
        ] {
            assert_eq!(err_field(&TWO_AXES.replace(from, to)), field, "{to}");
        }
    }

    #[test]
    fn an_emulated_rated_torque_must_be_positive() {
        let text = TWO_AXES.replace(
            "rated_torque_nm = 0.5",
            "rated_torque_nm = 0.5\nemulated_rated_torque_nm = -1.0",
        );
        assert_eq!(err_field(&text), "axis[1].emulated_rated_torque_nm");
    }

    #[test]
    fn a_bad_direction_is_refused_with_the_field_named() {
        let text = TWO_AXES.replace("direction = -1", "direction = 0");
        assert_eq!(err_field(&text), "axis[1].direction");
    }

    #[test]
    fn inverted_soft_limits_are_refused() {
        let text = TWO_AXES.replace("position_min_rad = -2.5", "position_min_rad = 2.6");
        assert_eq!(err_field(&text), "axis[0].position_min_rad");
    }

    #[test]
    fn an_unknown_key_is_refused_by_name() {
        let text = TWO_AXES.replace("[enable]", "[enable]\nbrake_relase_s = 0.1");
        let msg = Cabinet::from_toml(&text, "t").unwrap_err().to_string();
        assert!(msg.contains("brake_relase_s"), "{msg}");
    }

    #[test]
    fn a_command_delay_past_its_bound_or_on_a_real_bus_is_refused_with_the_field_named() {
        let delay = |d: u32| format!("kind = \"emulated\"\ncommand_delay_cycles = {d}");
        let ok = TWO_AXES.replace("kind = \"emulated\"", &delay(3));
        let sut = Cabinet::from_toml(&ok, "t").unwrap();
        assert_eq!(
            sut.actuator_limits().delay_cycles,
            3,
            "the controller compensates it"
        );
        let text = TWO_AXES.replace("kind = \"emulated\"", &delay(MAX_EMULATED_DELAY_CYCLES + 1));
        assert_eq!(err_field(&text), "transport.command_delay_cycles");
        let text = TWO_AXES.replace(
            "kind = \"emulated\"",
            "kind = \"ethercat\"\ninterface = \"eth0\"\nexpected_subdevices = 2\ncommand_delay_cycles = 0",
        );
        assert_eq!(err_field(&text), "transport.command_delay_cycles");
    }

    #[test]
    fn ethercat_without_interface_is_refused() {
        let text = TWO_AXES.replace("kind = \"emulated\"", "kind = \"ethercat\"");
        assert_eq!(err_field(&text), "transport.interface");
        let text = TWO_AXES.replace(
            "kind = \"emulated\"",
            "kind = \"ethercat\"\ninterface = \"eth0\"\nexpected_subdevices = 3",
        );
        assert_eq!(err_field(&text), "transport.expected_subdevices");
    }

    #[test]
    fn an_unknown_fault_kind_is_refused() {
        let text = TWO_AXES.replace(
            "kind = \"emulated\"",
            "kind = \"emulated\"\n[[transport.fault]]\nat_s = 1.0\nkind = \"gremlins\"",
        );
        assert_eq!(err_field(&text), "transport.fault[0].kind");
    }

    #[test]
    fn a_torque_limit_past_the_drive_range_is_refused() {
        let text = TWO_AXES.replace("torque_limit_nm = 30.0", "torque_limit_nm = 3000.0");
        assert_eq!(err_field(&text), "axis[1].torque_limit_nm");
    }
}
