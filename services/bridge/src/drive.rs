//! [`DriveModel`]: one emulated CiA 402 servo drive in cyclic synchronous torque mode.
//!
//! (Over 600 lines: the CiA 402 state machine, the object dictionary and the mechanics hand-off
//! of one drive; a quarter is its tests.)
//!
//! The drive side of the process image, for the emulated bus ([`crate::emulated`]) and the
//! EtherCAT SubDevice emulator (which puts its object dictionary on top of this model):
//!
//! - the CiA 402 state machine ([`crate::cia402::next_state`]) driven by the controlword of
//!   [`DriveModel::on_outputs`], with fault reset on the rising edge of bit 7;
//! - units: target torque in ‰ of the rated torque (0x6076), clamped by the drive's max torque
//!   (0x6072); position and velocity in encoder counts (the conversion of [`crate::units`]);
//! - a holding brake that opens `brake_release_s` after "operation enabled" and closes at once
//!   whenever the drive leaves the powered states;
//! - the quick stop function (0x605A: 1–3 = stop, then switch-on disabled; 5–7 = stop and stay
//!   in quick stop active), the fault reaction (0x605E) and the reaction on connection loss
//!   (0x6007: 0 = none, 1 = fault, 2 = disable voltage, 3 = quick stop) after
//!   `watchdog_cycles` cycles without outputs;
//! - fault injection: a drive fault with an error code (0x603F), an encoder glitch.
//!
//! The mechanics behind the drive are not here: each cycle the owner calls
//! [`DriveModel::tick`] with the joint's position, velocity and reflected inertia, and applies
//! the returned joint torque (motor torque through the gearbox, plus the brake) to its dynamics.
//!
//! SDO-like access: [`DriveModel::read_object`] / [`DriveModel::write_object`] for 0x6060, 0x6061,
//! 0x6072, 0x6076, 0x6007, 0x605A, 0x605E, 0x603F and the process-image objects.
//!
//! # Examples
//!
//! ```
//! use arm_bridge::drive::{DriveModel, DriveParams, ObjectValue};
//! use arm_bridge::transport::AxisOutputs;
//! use arm_bridge::units::AxisUnits;
//! let units = AxisUnits { rated_torque_nm: 1.0, gear_ratio: 100.0, counts_per_rev: 4096, direction: 1 };
//! let mut drive = DriveModel::new(DriveParams::new(units, 80.0));
//! drive.write_object(0x6060, 0, ObjectValue::I8(10)).unwrap();
//! for cw in [0x00, 0x00, 0x00, 0x06] {
//!     drive.on_outputs(&AxisOutputs { controlword: cw, mode_of_operation: 10, target_torque: 0 });
//!     let _tau_nm = drive.tick(0.001, 0.0, 0.0, 1.0); // joint at 0 rad, at rest, 1 kg·m²
//! }
//! assert_eq!(drive.inputs().statusword & 0x6F, 0x21); // ready to switch on
//! ```

use crate::cia402::{next_state, State};
use crate::transport::*;
use crate::units::AxisUnits;
use crate::velocity::VelocityEstimate;

/// An SDO abort code (CiA 301).
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("SDO abort 0x{0:08X}")]
pub struct SdoAbortCode(pub u32);

impl SdoAbortCode {
    /// The object does not exist in the object dictionary.
    pub const NO_OBJECT: SdoAbortCode = SdoAbortCode(0x0602_0000);
    /// The sub-index does not exist.
    pub const NO_SUBINDEX: SdoAbortCode = SdoAbortCode(0x0609_0011);
    /// Attempt to write a read-only object.
    pub const READ_ONLY: SdoAbortCode = SdoAbortCode(0x0601_0002);
    /// Value range of the parameter exceeded.
    pub const VALUE_RANGE: SdoAbortCode = SdoAbortCode(0x0609_0030);
    /// Data type does not match (length of the service parameter does not match).
    pub const TYPE_MISMATCH: SdoAbortCode = SdoAbortCode(0x0607_0010);
}

/// A value of an object, with its CiA data type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ObjectValue {
    /// INTEGER8.
    I8(i8),
    /// INTEGER16.
    I16(i16),
    /// UNSIGNED16.
    U16(u16),
    /// INTEGER32.
    I32(i32),
    /// UNSIGNED32.
    U32(u32),
}

impl ObjectValue {
    /// The value widened to i64.
    pub fn as_i64(self) -> i64 {
        match self {
            ObjectValue::I8(v) => v as i64,
            ObjectValue::I16(v) => v as i64,
            ObjectValue::U16(v) => v as i64,
            ObjectValue::I32(v) => v as i64,
            ObjectValue::U32(v) => v as i64,
        }
    }

    /// Size in bytes on the wire.
    pub fn size(self) -> usize {
        match self {
            ObjectValue::I8(_) => 1,
            ObjectValue::I16(_) | ObjectValue::U16(_) => 2,
            ObjectValue::I32(_) | ObjectValue::U32(_) => 4,
        }
    }

    /// Little-endian bytes (the first [`Self::size`] are meaningful).
    pub fn to_le_bytes(self) -> [u8; 4] {
        let mut b = [0u8; 4];
        match self {
            ObjectValue::I8(v) => b[0] = v as u8,
            ObjectValue::I16(v) => b[..2].copy_from_slice(&v.to_le_bytes()),
            ObjectValue::U16(v) => b[..2].copy_from_slice(&v.to_le_bytes()),
            ObjectValue::I32(v) => b.copy_from_slice(&v.to_le_bytes()),
            ObjectValue::U32(v) => b.copy_from_slice(&v.to_le_bytes()),
        }
        b
    }

    /// Reads a value of the same type as `like` from little-endian `bytes` (exact length).
    pub fn from_le_bytes(like: ObjectValue, bytes: &[u8]) -> Result<ObjectValue, SdoAbortCode> {
        if bytes.len() != like.size() {
            return Err(SdoAbortCode::TYPE_MISMATCH);
        }
        Ok(match like {
            ObjectValue::I8(_) => ObjectValue::I8(bytes[0] as i8),
            ObjectValue::I16(_) => ObjectValue::I16(i16::from_le_bytes([bytes[0], bytes[1]])),
            ObjectValue::U16(_) => ObjectValue::U16(u16::from_le_bytes([bytes[0], bytes[1]])),
            ObjectValue::I32(_) => {
                ObjectValue::I32(i32::from_le_bytes([bytes[0], bytes[1], bytes[2], bytes[3]]))
            }
            ObjectValue::U32(_) => {
                ObjectValue::U32(u32::from_le_bytes([bytes[0], bytes[1], bytes[2], bytes[3]]))
            }
        })
    }
}

/// Error code reported on connection loss (CiA 301: life guard / heartbeat error).
pub const ERROR_CONNECTION_LOSS: u16 = 0x8130;
/// Error code of an injected generic drive fault (CiA 402: 0x5400 power section).
pub const ERROR_POWER_SECTION: u16 = 0x5400;

/// The parameters of one emulated drive.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DriveParams {
    /// Units of the axis (rated torque, gear, encoder, direction).
    pub units: AxisUnits,
    /// Time the holding brake needs to open after operation enabled, s.
    pub brake_release_s: f64,
    /// Largest |joint torque| the brake holds, N·m.
    pub brake_holding_nm: f64,
    /// Cycles without outputs before the connection-loss reaction (0x6007).
    pub watchdog_cycles: u32,
    /// Cycles the drive stays in not ready to switch on after power-up.
    pub init_cycles: u32,
    /// Joint velocity under which a quick stop counts as stopped, rad/s.
    pub standstill_rad_s: f64,
    /// Longest quick stop before the drive counts it as completed regardless, s.
    pub quick_stop_max_s: f64,
    /// Cycles the reported velocity 0x606C is differentiated over (0 = the sensed velocity;
    /// see [`crate::velocity`]).
    pub velocity_window_cycles: u32,
    /// The largest max torque 0x6072 the drive takes, per mille of its rated torque: a larger
    /// write is clamped to it (its motor's peak).
    pub max_torque_ceiling_permille: u16,
}

impl DriveParams {
    /// Defaults for an axis with these units and a brake holding `brake_holding_nm` (joint side):
    /// brake opens in 0.05 s, watchdog 4 cycles, 2 init cycles, standstill 0.02 rad/s, quick
    /// stop at most 1 s.
    pub fn new(units: AxisUnits, brake_holding_nm: f64) -> Self {
        DriveParams {
            units,
            brake_release_s: 0.05,
            brake_holding_nm,
            watchdog_cycles: 4,
            init_cycles: 2,
            standstill_rad_s: 0.02,
            quick_stop_max_s: 1.0,
            velocity_window_cycles: 0,
            max_torque_ceiling_permille: u16::MAX,
        }
    }
}

/// One emulated CiA 402 drive; see the module doc.
#[derive(Debug, Clone)]
pub struct DriveModel {
    params: DriveParams,
    state: State,
    controlword: u16,
    prev_controlword: u16,
    target_torque: i16,
    mode_of_operation: i8,
    mode_display: i8,
    max_torque_permille: u16,
    abort_connection_option: i16,
    quick_stop_option: i16,
    fault_reaction_option: i16,
    error_code: u16,
    pending_fault: Option<u16>,
    // Timers, s / cycles.
    age_cycles: u32,
    cycles_without_outputs: u32,
    brake_open: bool,
    powered_s: f64,
    quick_stop_s: f64,
    standstill_cycles: u32,
    lock_q: f64,
    // Feedback.
    q: f64,
    qd: f64,
    torque_actual: i16,
    glitch_counts: i32,
    velocity: VelocityEstimate,
    dt: f64,
}

impl DriveModel {
    /// A drive at power-up (not ready to switch on), with CiA 402 default option codes:
    /// 0x605A = 2 (quick stop, then switch-on disabled), 0x605E = 0 (disable drive),
    /// 0x6007 = 1 (fault), mode 0 until 0x6060 is written, max torque 0x6072 from the rated
    /// torque at 3000 ‰.
    pub fn new(params: DriveParams) -> Self {
        DriveModel {
            params,
            state: State::NotReadyToSwitchOn,
            controlword: 0,
            prev_controlword: 0,
            target_torque: 0,
            mode_of_operation: 0,
            mode_display: 0,
            max_torque_permille: 3000,
            abort_connection_option: 1,
            quick_stop_option: 2,
            fault_reaction_option: 0,
            error_code: 0,
            pending_fault: None,
            age_cycles: 0,
            cycles_without_outputs: 0,
            brake_open: false,
            powered_s: 0.0,
            quick_stop_s: 0.0,
            standstill_cycles: 0,
            lock_q: 0.0,
            q: 0.0,
            qd: 0.0,
            torque_actual: 0,
            glitch_counts: 0,
            velocity: VelocityEstimate::new(params.velocity_window_cycles),
            dt: 0.0,
        }
    }

    /// The drive's parameters.
    pub fn params(&self) -> &DriveParams {
        &self.params
    }

    /// The CiA 402 state.
    pub fn state(&self) -> State {
        self.state
    }

    /// True while the holding brake is open.
    pub fn brake_open(&self) -> bool {
        self.brake_open
    }

    /// Latches this cycle's outputs (RxPDO): controlword, mode of operation, target torque.
    pub fn on_outputs(&mut self, out: &AxisOutputs) {
        self.prev_controlword = self.controlword;
        self.controlword = out.controlword;
        self.mode_of_operation = out.mode_of_operation;
        self.target_torque = out.target_torque;
        self.cycles_without_outputs = 0;
    }

    /// The inputs (TxPDO) as of the last [`Self::tick`]; an injected encoder glitch shows in
    /// the next read only.
    pub fn inputs(&self) -> AxisInputs {
        let u = &self.params.units;
        let mut sw = self.state.statusword() | 0x0200; // remote
        if self.state == State::OperationEnabled && self.mode_display == MODE_CST {
            sw |= 0x0400; // target reached (torque follows the target)
        }
        AxisInputs {
            statusword: sw,
            mode_display: self.mode_display,
            position_actual: u.rad_to_counts(self.q).wrapping_add(self.glitch_counts),
            velocity_actual: self
                .velocity
                .counts_per_s(u.rad_per_s_to_counts_per_s(self.qd), self.dt),
            torque_actual: self.torque_actual,
            error_code: self.error_code,
        }
    }

    /// Records the joint's position (rad) and velocity (rad/s) for the next [`Self::inputs`]
    /// (the encoder sample, taken when the frame passes).
    pub fn sense(&mut self, q: f64, qd: f64) {
        self.q = q;
        self.qd = qd;
        self.velocity.record(self.params.units.rad_to_counts(q));
    }

    /// Injects a drive fault with this error code (0x603F): the drive enters fault reaction
    /// active at its next tick.
    pub fn inject_fault(&mut self, error_code: u16) {
        self.pending_fault = Some(error_code);
    }

    /// Offsets the next position reading by `counts` (a one-sample encoder glitch).
    pub fn inject_encoder_glitch(&mut self, counts: i32) {
        self.glitch_counts = counts;
    }

    /// Reads an object (sub-index 0 only).
    pub fn read_object(&self, index: u16, sub: u8) -> Result<ObjectValue, SdoAbortCode> {
        if sub != 0 {
            return Err(if self.has_object(index) {
                SdoAbortCode::NO_SUBINDEX
            } else {
                SdoAbortCode::NO_OBJECT
            });
        }
        let i = self.inputs();
        Ok(match index {
            OBJ_CONTROLWORD => ObjectValue::U16(self.controlword),
            OBJ_STATUSWORD => ObjectValue::U16(i.statusword),
            OBJ_MODE_OF_OPERATION => ObjectValue::I8(self.mode_of_operation),
            OBJ_MODE_DISPLAY => ObjectValue::I8(self.mode_display),
            OBJ_POSITION_ACTUAL => ObjectValue::I32(i.position_actual),
            OBJ_VELOCITY_ACTUAL => ObjectValue::I32(i.velocity_actual),
            OBJ_TARGET_TORQUE => ObjectValue::I16(self.target_torque),
            OBJ_MAX_TORQUE => ObjectValue::U16(self.max_torque_permille),
            OBJ_RATED_TORQUE => {
                ObjectValue::U32((self.params.units.rated_torque_nm * 1000.0).round() as u32)
            }
            OBJ_TORQUE_ACTUAL => ObjectValue::I16(self.torque_actual),
            OBJ_ERROR_CODE => ObjectValue::U16(self.error_code),
            OBJ_ABORT_CONNECTION_OPTION => ObjectValue::I16(self.abort_connection_option),
            OBJ_QUICK_STOP_OPTION => ObjectValue::I16(self.quick_stop_option),
            OBJ_FAULT_REACTION_OPTION => ObjectValue::I16(self.fault_reaction_option),
            _ => return Err(SdoAbortCode::NO_OBJECT),
        })
    }

    fn has_object(&self, index: u16) -> bool {
        matches!(
            index,
            OBJ_CONTROLWORD
                | OBJ_STATUSWORD
                | OBJ_MODE_OF_OPERATION
                | OBJ_MODE_DISPLAY
                | OBJ_POSITION_ACTUAL
                | OBJ_VELOCITY_ACTUAL
                | OBJ_TARGET_TORQUE
                | OBJ_MAX_TORQUE
                | OBJ_RATED_TORQUE
                | OBJ_TORQUE_ACTUAL
                | OBJ_ERROR_CODE
                | OBJ_ABORT_CONNECTION_OPTION
                | OBJ_QUICK_STOP_OPTION
                | OBJ_FAULT_REACTION_OPTION
        )
    }

    /// Writes an object (sub-index 0 only). The value may be of any integer type that fits the
    /// object's range.
    pub fn write_object(
        &mut self,
        index: u16,
        sub: u8,
        value: ObjectValue,
    ) -> Result<(), SdoAbortCode> {
        if !self.has_object(index) {
            return Err(SdoAbortCode::NO_OBJECT);
        }
        if sub != 0 {
            return Err(SdoAbortCode::NO_SUBINDEX);
        }
        let v = value.as_i64();
        let range = |lo: i64, hi: i64| {
            if (lo..=hi).contains(&v) {
                Ok(())
            } else {
                Err(SdoAbortCode::VALUE_RANGE)
            }
        };
        match index {
            OBJ_CONTROLWORD => {
                range(0, u16::MAX as i64)?;
                self.prev_controlword = self.controlword;
                self.controlword = v as u16;
            }
            OBJ_MODE_OF_OPERATION => {
                range(i8::MIN as i64, i8::MAX as i64)?;
                self.mode_of_operation = v as i8;
            }
            OBJ_TARGET_TORQUE => {
                range(i16::MIN as i64, i16::MAX as i64)?;
                self.target_torque = v as i16;
            }
            OBJ_MAX_TORQUE => {
                range(0, u16::MAX as i64)?;
                self.max_torque_permille = (v as u16).min(self.params.max_torque_ceiling_permille);
            }
            OBJ_ABORT_CONNECTION_OPTION => {
                range(0, 3)?;
                self.abort_connection_option = v as i16;
            }
            OBJ_QUICK_STOP_OPTION => {
                range(0, 8)?;
                self.quick_stop_option = v as i16;
            }
            OBJ_FAULT_REACTION_OPTION => {
                range(0, 2)?;
                self.fault_reaction_option = v as i16;
            }
            _ => return Err(SdoAbortCode::READ_ONLY),
        }
        Ok(())
    }

    /// Torque that holds the joint at `lock_q`, saturated at `limit`: a critically damped,
    /// inertia-scaled lock that is stable for one torque per cycle of `dt`.
    fn lock_torque(&self, q: f64, qd: f64, inertia: f64, dt: f64, limit: f64) -> f64 {
        let t = -inertia * (0.5 * qd / dt + 0.1 * (q - self.lock_q) / (dt * dt));
        t.clamp(-limit, limit)
    }

    fn enter(&mut self, next: State, q: f64) {
        if next == self.state {
            return;
        }
        let was_powered = self.state.is_powered();
        self.state = next;
        if next == State::OperationEnabled && !was_powered {
            self.powered_s = 0.0;
        }
        if next == State::QuickStopActive {
            self.quick_stop_s = 0.0;
            self.standstill_cycles = 0;
            self.lock_q = q;
        }
        if !next.is_powered() {
            self.brake_open = false;
            if was_powered {
                self.lock_q = q;
            }
        }
    }

    /// Advances the drive by one cycle of `dt` s, with the joint at `q` rad, `qd` rad/s and a
    /// reflected inertia of `inertia` kg·m² (for the brake and the quick stop). Returns the joint
    /// torque (N·m) drive and brake apply during the coming cycle.
    pub fn tick(&mut self, dt: f64, q: f64, qd: f64, inertia: f64) -> f64 {
        self.q = q;
        self.qd = qd;
        self.dt = dt;
        self.age_cycles = self.age_cycles.saturating_add(1);
        self.cycles_without_outputs = self.cycles_without_outputs.saturating_add(1);
        // Connection loss (0x6007) while powered.
        if self.cycles_without_outputs > self.params.watchdog_cycles
            && self.state.is_powered()
            && self.pending_fault.is_none()
        {
            match self.abort_connection_option {
                1 => self.pending_fault = Some(ERROR_CONNECTION_LOSS),
                2 => self.enter(State::SwitchOnDisabled, q),
                3 if self.state == State::OperationEnabled => self.enter(State::QuickStopActive, q),
                _ => {}
            }
        }
        if self.age_cycles == 1 {
            self.lock_q = q; // the brake holds where the joint is at power-up
        }
        if let Some(code) = self.pending_fault.take() {
            // A fault: fault reaction active for this cycle (0x605E = 0: the power stage is
            // disabled at once, the brake engages), fault at the next.
            self.error_code = code;
            self.enter(State::FaultReactionActive, q);
        } else {
            // Automatic transitions due this cycle.
            let auto_done = match self.state {
                State::NotReadyToSwitchOn => self.age_cycles > self.params.init_cycles,
                State::FaultReactionActive => true,
                State::QuickStopActive => {
                    (1..=3).contains(&self.quick_stop_option)
                        && (self.standstill_cycles >= 5
                            || self.quick_stop_s >= self.params.quick_stop_max_s)
                }
                _ => false,
            };
            let was_fault = self.state == State::Fault;
            let next = next_state(
                self.state,
                self.controlword,
                self.prev_controlword,
                auto_done,
            );
            self.enter(next, q);
            if was_fault && next == State::SwitchOnDisabled {
                self.error_code = 0;
            }
        }
        // The edge is consumed: holding bit 7 high must not reset twice.
        self.prev_controlword = self.controlword;
        // Mode display follows the requested mode when it is supported (CST only, or 0).
        if self.mode_of_operation == MODE_CST || self.mode_of_operation == 0 {
            self.mode_display = self.mode_of_operation;
        }
        // Brake and torque.
        let u = self.params.units;
        let max_permille = self.max_torque_permille.min(i16::MAX as u16) as f64;
        let max_joint = (max_permille * u.nm_per_permille()).abs();
        let mut permille = 0.0;
        let mut brake = 0.0;
        match self.state {
            State::OperationEnabled => {
                self.powered_s += dt;
                if !self.brake_open && self.powered_s >= self.params.brake_release_s {
                    self.brake_open = true;
                }
                if self.mode_display == MODE_CST {
                    permille = (self.target_torque as f64).clamp(-max_permille, max_permille);
                }
                if !self.brake_open {
                    brake = self.lock_torque(q, qd, inertia, dt, self.params.brake_holding_nm);
                }
            }
            State::QuickStopActive => {
                self.quick_stop_s += dt;
                if qd.abs() < self.params.standstill_rad_s {
                    self.standstill_cycles += 1;
                } else {
                    self.standstill_cycles = 0;
                    self.lock_q = q; // decelerate first, then lock where it stopped
                }
                let tau = self.lock_torque(q, qd, inertia, dt, max_joint);
                permille = tau / u.nm_per_permille();
                if !self.brake_open {
                    brake = self.lock_torque(q, qd, inertia, dt, self.params.brake_holding_nm);
                    permille = 0.0;
                }
            }
            _ => {
                brake = self.lock_torque(q, qd, inertia, dt, self.params.brake_holding_nm);
            }
        }
        self.torque_actual = permille.round().clamp(i16::MIN as f64, i16::MAX as f64) as i16;
        u.permille_to_joint_torque(permille) + brake
    }

    /// Clears a one-sample encoder glitch once it has been read (the bus calls this after
    /// sampling the inputs).
    pub fn clear_glitch(&mut self) {
        self.glitch_counts = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn units() -> AxisUnits {
        AxisUnits {
            rated_torque_nm: 1.0,
            gear_ratio: 100.0,
            counts_per_rev: 4096,
            direction: 1,
        }
    }

    fn sut() -> DriveModel {
        let mut d = DriveModel::new(DriveParams::new(units(), 80.0));
        d.write_object(OBJ_MODE_OF_OPERATION, 0, ObjectValue::I8(MODE_CST))
            .unwrap();
        d
    }

    fn cycle(d: &mut DriveModel, cw: u16, torque: i16) -> f64 {
        d.on_outputs(&AxisOutputs {
            controlword: cw,
            mode_of_operation: MODE_CST,
            target_torque: torque,
        });
        d.tick(0.001, 0.0, 0.0, 1.0)
    }

    fn enable(d: &mut DriveModel) {
        for _ in 0..3 {
            cycle(d, 0x00, 0);
        }
        assert_eq!(d.state(), State::SwitchOnDisabled);
        cycle(d, 0x06, 0);
        cycle(d, 0x07, 0);
        cycle(d, 0x0F, 0);
        assert_eq!(d.state(), State::OperationEnabled);
    }

    #[test]
    fn drive_powers_up_into_switch_on_disabled() {
        let mut d = sut();
        assert_eq!(d.state(), State::NotReadyToSwitchOn);
        for _ in 0..3 {
            cycle(&mut d, 0, 0);
        }
        assert_eq!(
            State::from_statusword(d.inputs().statusword),
            Some(State::SwitchOnDisabled)
        );
    }

    #[test]
    fn the_brake_opens_only_after_its_release_time_and_torque_is_applied_in_cst() {
        let mut d = sut();
        enable(&mut d);
        assert!(!d.brake_open());
        for _ in 0..60 {
            cycle(&mut d, 0x0F, 0);
        }
        assert!(d.brake_open());
        // 500 ‰ of 1 N·m through gear 100 = 50 N·m at the joint.
        let tau = cycle(&mut d, 0x0F, 500);
        assert!((tau - 50.0).abs() < 1e-9, "{tau}");
        assert_eq!(d.inputs().torque_actual, 500);
    }

    #[test]
    fn the_drive_clamps_torque_at_its_max_torque_object() {
        let mut d = sut();
        d.write_object(OBJ_MAX_TORQUE, 0, ObjectValue::U16(300))
            .unwrap();
        enable(&mut d);
        for _ in 0..60 {
            cycle(&mut d, 0x0F, 0);
        }
        let tau = cycle(&mut d, 0x0F, 2000);
        assert!((tau - 30.0).abs() < 1e-9, "{tau}");
    }

    #[test]
    fn leaving_operation_enabled_engages_the_brake() {
        let mut d = sut();
        enable(&mut d);
        for _ in 0..60 {
            cycle(&mut d, 0x0F, 0);
        }
        cycle(&mut d, 0x00, 0);
        assert_eq!(d.state(), State::SwitchOnDisabled);
        assert!(!d.brake_open());
    }

    #[test]
    fn an_injected_fault_goes_through_fault_reaction_to_fault_and_resets_on_the_edge() {
        let mut d = sut();
        enable(&mut d);
        d.inject_fault(ERROR_POWER_SECTION);
        cycle(&mut d, 0x0F, 0);
        assert_eq!(d.state(), State::FaultReactionActive);
        assert_eq!(d.inputs().error_code, ERROR_POWER_SECTION);
        cycle(&mut d, 0x0F, 0);
        assert_eq!(d.state(), State::Fault);
        assert!(!d.brake_open());
        // Holding bit 7 high from the start of the fault is not an edge... (it was low above).
        cycle(&mut d, 0x80, 0);
        assert_eq!(d.state(), State::SwitchOnDisabled);
        assert_eq!(d.inputs().error_code, 0);
    }

    #[test]
    fn bit_7_held_high_does_not_reset_a_new_fault() {
        let mut d = sut();
        enable(&mut d);
        cycle(&mut d, 0x80, 0); // bit 7 rises outside fault: nothing
        d.inject_fault(ERROR_POWER_SECTION);
        cycle(&mut d, 0x80, 0);
        cycle(&mut d, 0x80, 0);
        cycle(&mut d, 0x80, 0);
        assert_eq!(d.state(), State::Fault, "no edge while bit 7 stays high");
        cycle(&mut d, 0x00, 0);
        cycle(&mut d, 0x80, 0);
        assert_eq!(d.state(), State::SwitchOnDisabled);
    }

    #[test]
    fn missing_outputs_trip_the_connection_loss_reaction() {
        let mut d = sut();
        enable(&mut d);
        for _ in 0..6 {
            d.tick(0.001, 0.0, 0.0, 1.0);
        }
        assert!(d.state().is_fault());
        assert_eq!(d.inputs().error_code, ERROR_CONNECTION_LOSS);
    }

    #[test]
    fn quick_stop_decelerates_then_goes_to_switch_on_disabled_with_option_2() {
        let mut d = sut();
        enable(&mut d);
        for _ in 0..60 {
            cycle(&mut d, 0x0F, 0);
        }
        // A rigid rotor of 1 kg·m² spinning at 2 rad/s.
        let (mut q, mut qd) = (0.0, 2.0);
        let mut stopped_at = None;
        for k in 0..2000 {
            d.on_outputs(&AxisOutputs {
                controlword: 0x02,
                mode_of_operation: MODE_CST,
                target_torque: 0,
            });
            let tau = d.tick(0.001, q, qd, 1.0);
            qd += tau * 0.001;
            q += qd * 0.001;
            if d.state() == State::SwitchOnDisabled {
                stopped_at = Some(k);
                break;
            }
            assert_eq!(d.state(), State::QuickStopActive);
        }
        assert!(stopped_at.is_some(), "quick stop never completed");
        assert!(qd.abs() < 0.05, "stopped: {qd}");
    }

    #[test]
    fn sdo_objects_read_back_what_was_written_and_refuse_bad_access() {
        let mut d = sut();
        d.write_object(OBJ_QUICK_STOP_OPTION, 0, ObjectValue::I16(6))
            .unwrap();
        d.write_object(OBJ_FAULT_REACTION_OPTION, 0, ObjectValue::I16(0))
            .unwrap();
        d.write_object(OBJ_ABORT_CONNECTION_OPTION, 0, ObjectValue::I16(3))
            .unwrap();
        assert_eq!(
            d.read_object(OBJ_QUICK_STOP_OPTION, 0),
            Ok(ObjectValue::I16(6))
        );
        assert_eq!(
            d.read_object(OBJ_ABORT_CONNECTION_OPTION, 0),
            Ok(ObjectValue::I16(3))
        );
        assert_eq!(
            d.read_object(OBJ_RATED_TORQUE, 0),
            Ok(ObjectValue::U32(1000))
        );
        assert_eq!(
            d.read_object(OBJ_MODE_OF_OPERATION, 0),
            Ok(ObjectValue::I8(10))
        );
        assert_eq!(
            d.write_object(OBJ_RATED_TORQUE, 0, ObjectValue::U32(5)),
            Err(SdoAbortCode::READ_ONLY)
        );
        assert_eq!(d.read_object(0x1234, 0), Err(SdoAbortCode::NO_OBJECT));
        assert_eq!(
            d.read_object(OBJ_MAX_TORQUE, 1),
            Err(SdoAbortCode::NO_SUBINDEX)
        );
        assert_eq!(
            d.write_object(OBJ_QUICK_STOP_OPTION, 0, ObjectValue::I16(99)),
            Err(SdoAbortCode::VALUE_RANGE)
        );
        let v = ObjectValue::I16(-3);
        assert_eq!(ObjectValue::from_le_bytes(v, &v.to_le_bytes()[..2]), Ok(v));
    }

    #[test]
    fn an_encoder_glitch_shows_in_one_sample() {
        let mut d = sut();
        cycle(&mut d, 0, 0);
        let before = d.inputs().position_actual;
        d.inject_encoder_glitch(5000);
        assert_eq!(d.inputs().position_actual, before + 5000);
        d.clear_glitch();
        assert_eq!(d.inputs().position_actual, before);
    }
}
