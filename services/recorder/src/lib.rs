//! # arm-recorder: records every channel of an rbf-arm system into one MCAP file
//!
//! - [`service`]: the process: subscribes to every channel of `arm_interfaces::services::ALL`
//!   (lossless buffers for joint state and command), writes each message in CDR with its
//!   publish stamp as log time (format: the `arm-recording` crate), flushes a complete chunk at
//!   least every 100 ms and syncs the file to disk at least every `--sync-ms` (1 s), counts lost
//!   samples, and finishes the file on SIGINT/SIGTERM.
//! - [`loss`]: [`loss::SeqTracker`], lost-sample counting from sequence numbers.
//!
//! The recorder never touches the control loop: every channel has safe overflow, so a slow,
//! stopped or dead recorder only loses its own samples. A write error (disk full, file
//! removed) stops the recorder with a clear message and a non-zero exit code; the file keeps
//! every chunk flushed before.
//!
//! # Examples
//!
//! ```no_run
//! use arm_recorder::service::{run, Args};
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let args = Args { domain: "demo".into(), out: "run.mcap".into(), flush_ms: 50, sync_ms: 1000 };
//! let stop = arm_runtime::StopFlag::new();
//! let summary = run(&args, &stop)?; // returns once `stop` is set
//! println!("{summary}");
//! # Ok(()) }
//! ```
#![warn(missing_docs)]

pub mod loss;
pub mod service;
