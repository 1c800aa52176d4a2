//! The transport seam: how the bridge exchanges the CiA 402 process image with its drives.
//!
//! A [`Transport`] is a line of CiA 402 servo drives in cyclic synchronous torque mode (CST,
//! `0x6060 = 10`), seen as one process image per axis:
//!
//! | direction | field | object | type | unit |
//! |---|---|---|---|---|
//! | out ([`AxisOutputs`]) | `controlword` | 0x6040 | u16 | bits |
//! | out | `mode_of_operation` | 0x6060 | i8 | 10 = CST |
//! | out | `target_torque` | 0x6071 | i16 | per mille of the rated torque (0x6076), motor side |
//! | in ([`AxisInputs`]) | `statusword` | 0x6041 | u16 | bits |
//! | in | `mode_display` | 0x6061 | i8 | 10 = CST |
//! | in | `position_actual` | 0x6064 | i32 | encoder counts, motor side |
//! | in | `velocity_actual` | 0x606C | i32 | encoder counts/s, motor side |
//! | in | `torque_actual` | 0x6077 | i16 | per mille of the rated torque |
//! | in | `error_code` | 0x603F | u16 | CiA 402 / vendor error code |
//!
//! The image is in **drive units**; only [`crate::units`] converts to and from SI.
//!
//! # Life cycle
//!
//! 1. Construct the implementation (its own constructor: [`crate::emulated::EmulatedBus::new`],
//!    or the EtherCAT MainDevice in `transport::ethercat` with the interface name).
//! 2. [`Transport::open`] brings the bus up to operational: on EtherCAT INIT → PRE-OP (SDO:
//!    PDO mapping, `0x6060 = 10`, `0x6072` max torque, `0x6007`/`0x605A`/`0x605E` reactions,
//!    sync manager watchdog) → SAFE-OP → OP, and reads back what the drives report
//!    ([`BusInfo`]: rated torque, watchdog).
//! 3. [`Transport::exchange`] once per cycle (every [`Transport::period`]): write the outputs,
//!    read the inputs, return the cycle's [`BusHealth`]. It never allocates, locks or logs.
//!    Outputs must keep coming every cycle once in OP, or the drives' watchdogs trip.
//! 4. [`Transport::shutdown`] leaves OP (SAFE-OP, then INIT) after the bridge has disabled the
//!    drives.
//!
//! The trait is object-safe: the bridge holds a `Box<dyn Transport>` chosen from the cabinet
//! file's `transport.kind`.
//!
//! # Examples
//!
//! ```no_run
//! use arm_bridge::transport::{AxisInputs, AxisOutputs, BusSetup, Transport};
//! # fn run(bus: &mut dyn Transport, setup: &BusSetup) -> Result<(), Box<dyn std::error::Error>> {
//! let info = bus.open(setup)?;
//! let n = info.n_axes;
//! let outputs = [AxisOutputs::default(); arm_bridge::transport::MAX_AXES];
//! let mut inputs = [AxisInputs::default(); arm_bridge::transport::MAX_AXES];
//! let health = bus.exchange(&outputs[..n], &mut inputs[..n]);
//! assert!(health.is_ok());
//! bus.shutdown()?;
//! # Ok(()) }
//! ```

pub mod ethercat;

/// Most axes a bridge drives (equal to `arm_interfaces::MAX_JOINTS`).
pub const MAX_AXES: usize = arm_interfaces::MAX_JOINTS;

/// Mode of operation: cyclic synchronous torque (0x6060 = 10).
pub const MODE_CST: i8 = 10;
/// Mode of operation: cyclic synchronous velocity (0x6060 = 9).
pub const MODE_CSV: i8 = 9;
/// Mode of operation: cyclic synchronous position (0x6060 = 8).
pub const MODE_CSP: i8 = 8;

/// Object index: controlword (u16).
pub const OBJ_CONTROLWORD: u16 = 0x6040;
/// Object index: statusword (u16).
pub const OBJ_STATUSWORD: u16 = 0x6041;
/// Object index: abort connection option code, the reaction on connection loss (i16).
pub const OBJ_ABORT_CONNECTION_OPTION: u16 = 0x6007;
/// Object index: quick stop option code (i16).
pub const OBJ_QUICK_STOP_OPTION: u16 = 0x605A;
/// Object index: fault reaction option code (i16).
pub const OBJ_FAULT_REACTION_OPTION: u16 = 0x605E;
/// Object index: mode of operation (i8).
pub const OBJ_MODE_OF_OPERATION: u16 = 0x6060;
/// Object index: mode of operation display (i8).
pub const OBJ_MODE_DISPLAY: u16 = 0x6061;
/// Object index: position actual value (i32, counts).
pub const OBJ_POSITION_ACTUAL: u16 = 0x6064;
/// Object index: velocity actual value (i32, counts/s).
pub const OBJ_VELOCITY_ACTUAL: u16 = 0x606C;
/// Object index: target torque (i16, per mille of rated torque).
pub const OBJ_TARGET_TORQUE: u16 = 0x6071;
/// Object index: max torque (u16, per mille of rated torque), the drive-side clamp.
pub const OBJ_MAX_TORQUE: u16 = 0x6072;
/// Object index: motor rated torque (u32, mN·m).
pub const OBJ_RATED_TORQUE: u16 = 0x6076;
/// Object index: torque actual value (i16, per mille of rated torque).
pub const OBJ_TORQUE_ACTUAL: u16 = 0x6077;
/// Object index: error code (u16).
pub const OBJ_ERROR_CODE: u16 = 0x603F;

/// What the bridge writes to one drive every cycle (RxPDO), in drive units.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[repr(C)]
pub struct AxisOutputs {
    /// Controlword (0x6040): see [`crate::cia402::Command`].
    pub controlword: u16,
    /// Mode of operation (0x6060): [`MODE_CST`].
    pub mode_of_operation: i8,
    /// Target torque (0x6071), per mille of the rated torque (0x6076), motor side.
    pub target_torque: i16,
}

/// What one drive reports every cycle (TxPDO), in drive units.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[repr(C)]
pub struct AxisInputs {
    /// Statusword (0x6041): see [`crate::cia402::State::from_statusword`].
    pub statusword: u16,
    /// Mode of operation display (0x6061).
    pub mode_display: i8,
    /// Position actual value (0x6064), encoder counts, motor side.
    pub position_actual: i32,
    /// Velocity actual value (0x606C), encoder counts/s, motor side.
    pub velocity_actual: i32,
    /// Torque actual value (0x6077), per mille of the rated torque.
    pub torque_actual: i16,
    /// Error code (0x603F), 0 if none.
    pub error_code: u16,
}

/// The health of the bus in one cycle, as [`Transport::exchange`] saw it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BusHealth {
    /// The working counter matched the expected value (every SubDevice took part); on the
    /// emulated bus: every drive answered.
    pub working_counter_ok: bool,
    /// Every SubDevice is in OP.
    pub all_op: bool,
    /// No answer came back this cycle: the inputs were NOT updated (they hold the previous
    /// cycle's values) and the outputs may not have arrived.
    pub lost_cycle: bool,
    /// The answer came back after the cycle deadline: the inputs are valid but a period old.
    pub late: bool,
}

impl BusHealth {
    /// A healthy cycle.
    pub const OK: BusHealth = BusHealth {
        working_counter_ok: true,
        all_op: true,
        lost_cycle: false,
        late: false,
    };

    /// True if the cycle was fully healthy (fresh inputs from every drive in OP).
    pub fn is_ok(&self) -> bool {
        self.working_counter_ok && self.all_op && !self.lost_cycle && !self.late
    }

    /// True if the inputs of this cycle are fresh (neither lost nor late, working counter ok).
    pub fn inputs_fresh(&self) -> bool {
        self.working_counter_ok && !self.lost_cycle && !self.late
    }
}

/// What the bridge asks each drive to be configured with in PRE-OP (SDO), per axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct AxisSetup {
    /// Mode of operation to write to 0x6060 ([`MODE_CST`]).
    pub mode_of_operation: i8,
    /// Drive-side torque clamp to write to 0x6072, per mille of the rated torque.
    pub max_torque_permille: u16,
    /// Reaction on connection loss, 0x6007 (2 = quick stop, 3 = disable voltage, …).
    pub abort_connection_option: i16,
    /// Quick stop option code, 0x605A (2 = quick stop then switch-on disabled).
    pub quick_stop_option: i16,
    /// Fault reaction option code, 0x605E (0 = disable drive, brake engages).
    pub fault_reaction_option: i16,
}

/// The bus configuration [`Transport::open`] applies.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BusSetup {
    /// One entry per axis, in bus order.
    pub axes: Vec<AxisSetup>,
    /// Bus cycle time, ns (DC SYNC0 period on EtherCAT).
    pub cycle_ns: u64,
    /// Drive-side communication watchdog, in cycles (SyncManager watchdog on EtherCAT).
    pub drive_watchdog_cycles: u32,
}

/// What one drive reported while the bus came up (SDO read-back).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct AxisReadback {
    /// Motor rated torque (0x6076), mN·m.
    pub rated_torque_mnm: u32,
    /// Max torque as read back from 0x6072, per mille.
    pub max_torque_permille: u16,
    /// Mode of operation as read back from 0x6060.
    pub mode_of_operation: i8,
}

/// What [`Transport::open`] found.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BusInfo {
    /// Number of drives on the bus (must equal the cabinet's axes).
    pub n_axes: usize,
    /// Per-drive read-back, in bus order.
    pub axes: Vec<AxisReadback>,
    /// Drive-side watchdog as read back, ns.
    pub drive_watchdog_ns: u64,
}

/// Why [`Transport::open`] failed.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum TransportOpenError {
    /// The network interface could not be opened (missing, or no CAP_NET_RAW).
    #[error("cannot open network interface '{interface}': {reason}")]
    Interface {
        /// The interface name.
        interface: String,
        /// The OS's reason.
        reason: String,
    },
    /// A different number of drives answered than the cabinet describes.
    #[error("expected {expected} drives on the bus, found {found}")]
    AxisCount {
        /// Axes in the cabinet file.
        expected: usize,
        /// Drives found.
        found: usize,
    },
    /// An SDO write or read-back failed on a drive.
    #[error("axis {axis}: object 0x{index:04X}:{sub}: {reason}")]
    Sdo {
        /// 0-based axis.
        axis: usize,
        /// Object index.
        index: u16,
        /// Sub-index.
        sub: u8,
        /// What went wrong.
        reason: String,
    },
    /// A drive reads back a value other than the cabinet file's (its rated torque 0x6076, its
    /// max torque 0x6072, its mode 0x6060): the torque scale or the drive-side clamp would be
    /// wrong by that factor, so the bridge refuses to enable and brings the bus down.
    #[error(
        "axis {axis} ({name}): {object} 0x{index:04X} reads {read} {unit} from the drive, the \
         cabinet file expects {expected} {unit}; the bridge refuses to enable: correct the \
         cabinet file (or the drive's parameters) so that they agree"
    )]
    Mismatch {
        /// 0-based axis.
        axis: usize,
        /// The axis's name in the cabinet file.
        name: String,
        /// Object index.
        index: u16,
        /// The object's name (`rated torque`, …).
        object: &'static str,
        /// The value the cabinet file implies, in `unit`.
        expected: i64,
        /// The value the drive reported, in `unit`.
        read: i64,
        /// The unit (`mN·m`, `‰ of the rated torque`, …).
        unit: &'static str,
    },
    /// The bus did not reach the requested state.
    #[error("bus did not reach {state}: {reason}")]
    State {
        /// The state asked for (`PRE-OP`, `SAFE-OP`, `OP`).
        state: &'static str,
        /// What was seen instead.
        reason: String,
    },
    /// Anything else the transport reports.
    #[error("{0}")]
    Other(String),
}

/// Why [`Transport::shutdown`] failed (the bus is then left as it is; the drives' own watchdogs
/// disable them).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("bus shutdown failed: {reason}")]
pub struct TransportShutdownError {
    /// What went wrong.
    pub reason: String,
}

/// A line of CiA 402 drives, exchanged once per cycle. Object-safe; see the module doc.
pub trait Transport: Send {
    /// Brings the bus to OP with `setup` applied, and reads back what the drives report.
    /// Errors name the axis and object.
    fn open(&mut self, setup: &BusSetup) -> Result<BusInfo, TransportOpenError>;

    /// One bus cycle: sends `outputs` (one per axis, bus order) and fills `inputs` (same
    /// length). If the cycle is lost, `inputs` keeps its previous values and the health says
    /// so. Must not allocate, lock or log.
    fn exchange(&mut self, outputs: &[AxisOutputs], inputs: &mut [AxisInputs]) -> BusHealth;

    /// The bus cycle time, ns.
    fn period_ns(&self) -> u64;

    /// When the inputs of the last exchange were sampled, ns on `CLOCK_MONOTONIC`, if this
    /// transport knows it better than the time they were read. A state is stamped with it: the
    /// controller and the planner sample the trajectory at the stamp, so a stamp that moves with
    /// the cycle thread's wake-up jitter (and not with the arm) reads as tracking error —
    /// 0.4 ms of jitter at 1 rad/s is 0.4 mrad. Emulated drives step their arm once per bus
    /// cycle, so their sample time is the open time plus their cycles. `None`: the read time.
    fn sample_time_ns(&self) -> Option<u64> {
        None
    }

    /// The bus cycle time as a `Duration`.
    fn period(&self) -> std::time::Duration {
        std::time::Duration::from_nanos(self.period_ns())
    }

    /// Leaves OP (SAFE-OP, then INIT). Call after the drives are disabled.
    fn shutdown(&mut self) -> Result<(), TransportShutdownError>;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bus_health_ok_only_when_every_flag_is_good() {
        assert!(BusHealth::OK.is_ok());
        let lost = BusHealth {
            lost_cycle: true,
            ..BusHealth::OK
        };
        assert!(!lost.is_ok());
        assert!(!lost.inputs_fresh());
        let not_op = BusHealth {
            all_op: false,
            ..BusHealth::OK
        };
        assert!(!not_op.is_ok());
        assert!(not_op.inputs_fresh());
    }

    #[test]
    fn transport_is_object_safe() {
        fn _takes(_: &mut dyn Transport) {}
    }
}
