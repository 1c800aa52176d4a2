//! Reading a recording back lives in the `arm-recording` crate ([`arm_recording::reader`]);
//! re-exported here so that `arm_analysis::mcap_read::read_run` keeps working. It reads the CDR
//! recordings and the older JSON ones, also a file cut short by a crash.
//!
//! # Examples
//!
//! ```no_run
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let run = arm_analysis::mcap_read::read_run(std::path::Path::new("run/recording.mcap"))?;
//! println!("{} states, complete: {}", run.states.len(), run.complete);
//! # Ok(()) }
//! ```

pub use arm_recording::reader::{read_bytes, read_run, Run, RunReadError, Stamped};
