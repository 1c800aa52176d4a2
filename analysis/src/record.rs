//! The recording format and its writer live in the `arm-recording` crate (so that the recorder
//! links no plotting); re-exported here so that `arm_analysis::record::RunWriter` keeps working.
//! See [`arm_recording::format`] and [`arm_recording::messages`].

pub use arm_recording::format::{LIBRARY, PROFILE};
pub use arm_recording::{CdrFields, DecodeError, Recordable, RunWriteError, RunWriter};
