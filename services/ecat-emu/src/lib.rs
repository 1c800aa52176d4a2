//! # arm-ecat-emu: an EtherCAT SubDevice emulator for testing the real MainDevice code
//!
//! No EtherCAT SubDevice emulator exists as a package, so this crate emulates enough of an
//! EtherCAT SubDevice controller (ESC) for `ethercrab` 0.7.1 to discover, configure and cycle a
//! line of devices end to end:
//!
//! - frame processing with the datagram commands and working-counter rules of a real ring
//!   ([`segment`]);
//! - per ESC ([`esc`]): station address, AL control/status with INIT → PRE-OP → SAFE-OP → OP and
//!   error indication, the SII EEPROM interface over a generated image ([`sii`]) declaring CoE,
//!   mailbox and process-data sync managers and the vendor/product ids, sync managers, FMMUs,
//!   expedited CoE SDO ([`coe`]), the process-data (SM) watchdog, DC registers;
//! - behind each ESC an [`Application`] (object dictionary and device model), with the PDO
//!   mapping objects available as a helper ([`pdo::PdoMap`]) and a shipped test device
//!   ([`SimpleAxis`]);
//! - attachment in-process to `ethercrab`'s `PduTx`/`PduRx` (no privileges) or to a network
//!   interface on a raw socket ([`runner`], [`raw_socket`]).
//!
//! # Examples
//!
//! ```no_run
//! use arm_ecat_emu::{executor::block_on, runner, EmulatedSegment, EscConfig, SimpleAxis};
//! use ethercrab::{MainDevice, MainDeviceConfig, PduStorage, Timeouts};
//! static STORAGE: PduStorage<16, { PduStorage::element_size(1100) }> = PduStorage::new();
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let (tx, rx, pdu_loop) = STORAGE.try_split().expect("split once");
//! let segment = EmulatedSegment::new((0..2).map(|i| (EscConfig::default(), SimpleAxis::new(i))));
//! let _emulator = runner::spawn_in_process(segment, tx, rx)?;
//! let maindevice = MainDevice::new(pdu_loop, Timeouts::default(), MainDeviceConfig::default());
//! let group = block_on(maindevice.init_single_group::<4, 64>(|| 0))?;
//! assert_eq!(group.len(), 2);
//! # Ok(()) }
//! ```
#![warn(missing_docs)]

pub mod app;
pub mod coe;
pub mod esc;
pub mod executor;
pub mod pdo;
pub mod raw_socket;
pub mod runner;
pub mod segment;
pub mod sii;
pub mod simple_axis;

pub use app::{al_code, AbortCode, AlState, Application};
pub use esc::{Esc, EscConfig, EscStats};
pub use segment::{EmulatedSegment, FrameProcessError};
pub use simple_axis::SimpleAxis;
