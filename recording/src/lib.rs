//! # arm-recording: the recording format of rbf-arm, its writer and its reader
//!
//! A recording is one MCAP file per run: one channel per iceoryx2 service (topic =
//! `rbf-arm/joint_state`, …), each message in ROS 2 CDR (little-endian, message encoding `cdr`)
//! with a `ros2msg` schema (`rbf_arm/msg/JointState`, …), so Foxglove and the `mcap` tools
//! decode it without any plug-in.
//!
//! - [`messages`]: the ONE field list of each recorded message; [`record_message!`] derives
//!   from it the schema text, the encoder, the decoder and the decoder of the old JSON form.
//! - [`format`]: the traits ([`Recordable`], [`CdrFields`]), the field kinds, the encodings'
//!   names. [`cdr`]: the byte layout.
//! - [`writer`]: [`RunWriter`], which the recorder uses. [`reader`]: [`read_run`], which the
//!   analysis uses, also for a file cut short by a crash or written in the old JSON format.
//!
//! # Examples
//!
//! ```no_run
//! use arm_recording::{read_run, RunWriter};
//! use arm_interfaces::JointState;
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let path = std::path::Path::new("/tmp/run.mcap");
//! let mut w = RunWriter::create(path)?;
//! w.write(&JointState::zeroed(6), arm_interfaces::clock::monotonic_ns())?;
//! w.flush_chunk()?;
//! w.finish()?;
//! assert_eq!(read_run(path)?.states.len(), 1);
//! # Ok(()) }
//! ```
#![warn(missing_docs)]

pub mod cdr;
pub mod format;
mod macros;
pub mod messages;
pub mod reader;
pub mod writer;

pub use cdr::DecodeError;
pub use format::{CdrFields, Recordable};
pub use reader::{read_bytes, read_run, Run, RunReadError, Stamped};
pub use writer::{RunWriteError, RunWriter};
