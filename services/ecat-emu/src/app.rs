//! The application seam of an emulated SubDevice: what sits behind the ESC's mailbox and
//! process-data sync managers (an object dictionary and a device model).
//!
//! # Examples
//!
//! ```
//! use arm_ecat_emu::{AbortCode, AlState, Application};
//! use std::time::Duration;
//!
//! /// A device with one read-only object and no process data.
//! struct Thermometer;
//!
//! impl Application for Thermometer {
//!     fn sdo_read(&mut self, index: u16, sub: u8) -> Result<Vec<u8>, AbortCode> {
//!         match (index, sub) {
//!             (0x6000, 1) => Ok(2150i16.to_le_bytes().to_vec()),
//!             _ => Err(AbortCode::OBJECT_DOES_NOT_EXIST),
//!         }
//!     }
//!     fn sdo_write(&mut self, _index: u16, _sub: u8, _data: &[u8]) -> Result<(), AbortCode> {
//!         Err(AbortCode::READ_ONLY)
//!     }
//!     fn process_outputs(&mut self, _rx: &[u8]) {}
//!     fn process_inputs(&mut self, _tx: &mut [u8]) {}
//!     fn tick(&mut self, _dt: Duration) {}
//! }
//! # let _ = AlState::Init;
//! ```

use std::time::Duration;

/// A CoE SDO abort code (CiA 301 / ETG.1000.6), sent back to the MainDevice in an abort
/// transfer.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct AbortCode(pub u32);

impl AbortCode {
    /// 0x05040001: client/server command specifier not valid or unknown.
    pub const UNKNOWN_COMMAND: Self = Self(0x0504_0001);
    /// 0x06010000: unsupported access to an object.
    pub const UNSUPPORTED_ACCESS: Self = Self(0x0601_0000);
    /// 0x06010001: attempt to read a write-only object.
    pub const WRITE_ONLY: Self = Self(0x0601_0001);
    /// 0x06010002: attempt to write a read-only object.
    pub const READ_ONLY: Self = Self(0x0601_0002);
    /// 0x06020000: the object does not exist in the object dictionary.
    pub const OBJECT_DOES_NOT_EXIST: Self = Self(0x0602_0000);
    /// 0x06040041: the object cannot be mapped to a PDO.
    pub const NOT_MAPPABLE: Self = Self(0x0604_0041);
    /// 0x06040042: the number and length of the mapped objects exceed the PDO length.
    pub const PDO_TOO_LONG: Self = Self(0x0604_0042);
    /// 0x06070010: data type does not match, length of service parameter does not match.
    pub const LENGTH_MISMATCH: Self = Self(0x0607_0010);
    /// 0x06090011: the sub-index does not exist.
    pub const SUB_INDEX_DOES_NOT_EXIST: Self = Self(0x0609_0011);
    /// 0x06090030: value range of parameter exceeded (only for write access).
    pub const VALUE_RANGE: Self = Self(0x0609_0030);
    /// 0x08000000: general error.
    pub const GENERAL: Self = Self(0x0800_0000);
    /// 0x08000022: data cannot be transferred because of the present device state.
    pub const DEVICE_STATE: Self = Self(0x0800_0022);
}

impl std::fmt::Display for AbortCode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "SDO abort {:#010x}", self.0)
    }
}

/// EtherCAT application-layer state of a SubDevice (AL status register 0x0130, low nibble).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum AlState {
    /// INIT (1): no mailbox, no process data.
    Init = 1,
    /// PRE-OP (2): mailbox (SDO) communication.
    PreOp = 2,
    /// BOOT (3): firmware update; not supported by the emulator.
    Bootstrap = 3,
    /// SAFE-OP (4): inputs are valid, outputs are held in their safe state.
    SafeOp = 4,
    /// OP (8): inputs and outputs are exchanged.
    Op = 8,
}

impl AlState {
    /// Decodes the low nibble of an AL control/status register; `None` for an unknown state.
    pub fn from_nibble(v: u8) -> Option<Self> {
        match v & 0x0f {
            1 => Some(Self::Init),
            2 => Some(Self::PreOp),
            3 => Some(Self::Bootstrap),
            4 => Some(Self::SafeOp),
            8 => Some(Self::Op),
            _ => None,
        }
    }
}

/// AL status codes (register 0x0134) the emulator reports.
pub mod al_code {
    /// 0x0000: no error.
    pub const NO_ERROR: u16 = 0x0000;
    /// 0x0011: invalid requested state change.
    pub const INVALID_STATE_CHANGE: u16 = 0x0011;
    /// 0x0012: unknown requested state.
    pub const UNKNOWN_STATE: u16 = 0x0012;
    /// 0x0013: bootstrap not supported.
    pub const BOOTSTRAP_NOT_SUPPORTED: u16 = 0x0013;
    /// 0x0016: invalid mailbox configuration (PRE-OP).
    pub const INVALID_MAILBOX_CONFIG: u16 = 0x0016;
    /// 0x001B: sync manager watchdog expired.
    pub const SM_WATCHDOG: u16 = 0x001B;
    /// 0x001D: invalid output configuration (SM2 length does not match the RxPDO mapping).
    pub const INVALID_OUTPUT_CONFIG: u16 = 0x001D;
    /// 0x001E: invalid input configuration (SM3 length does not match the TxPDO mapping).
    pub const INVALID_INPUT_CONFIG: u16 = 0x001E;
}

/// The device behind one emulated ESC: its object dictionary (reached by expedited CoE SDO in
/// PRE-OP, SAFE-OP and OP) and its process-data image.
///
/// The emulator calls the methods from its own thread; none is called concurrently.
pub trait Application {
    /// Reads object `index:sub`; the returned bytes are little-endian, as on the wire.
    fn sdo_read(&mut self, index: u16, sub: u8) -> Result<Vec<u8>, AbortCode>;

    /// Writes object `index:sub` with little-endian `data` (1–4 bytes for an expedited
    /// download).
    fn sdo_write(&mut self, index: u16, sub: u8, data: &[u8]) -> Result<(), AbortCode>;

    /// Consumes the outputs the MainDevice wrote into the SM2 buffer (the RxPDO image). Called
    /// in OP each time the buffer has been written completely.
    fn process_outputs(&mut self, rx: &[u8]);

    /// Fills the SM3 buffer (the TxPDO image) that the MainDevice reads next. Called in SAFE-OP
    /// and OP after every [`Application::tick`].
    fn process_inputs(&mut self, tx: &mut [u8]);

    /// Advances the device model by `dt` of wall-clock time.
    fn tick(&mut self, dt: Duration);

    /// The process-data sizes in bytes `(outputs = SM2, inputs = SM3)` that the current PDO
    /// mapping implies, checked against the sync-manager lengths at PRE-OP → SAFE-OP
    /// (a mismatch refuses the transition with AL status code 0x001D or 0x001E). `None`
    /// accepts any length.
    fn process_data_sizes(&self) -> Option<(usize, usize)> {
        None
    }

    /// Told about every AL state change, including the SM watchdog dropping OP to SAFE-OP
    /// (`error` is then true): the place for the drive-side reaction.
    fn al_state_changed(&mut self, _state: AlState, _error: bool) {}
}

impl<A: Application + ?Sized> Application for Box<A> {
    fn sdo_read(&mut self, index: u16, sub: u8) -> Result<Vec<u8>, AbortCode> {
        (**self).sdo_read(index, sub)
    }
    fn sdo_write(&mut self, index: u16, sub: u8, data: &[u8]) -> Result<(), AbortCode> {
        (**self).sdo_write(index, sub, data)
    }
    fn process_outputs(&mut self, rx: &[u8]) {
        (**self).process_outputs(rx)
    }
    fn process_inputs(&mut self, tx: &mut [u8]) {
        (**self).process_inputs(tx)
    }
    fn tick(&mut self, dt: Duration) {
        (**self).tick(dt)
    }
    fn process_data_sizes(&self) -> Option<(usize, usize)> {
        (**self).process_data_sizes()
    }
    fn al_state_changed(&mut self, state: AlState, error: bool) {
        (**self).al_state_changed(state, error)
    }
}
