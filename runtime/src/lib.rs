//! # arm-runtime: the imperative shell every rbf-arm process shares
//!
//! The pieces each binary needs around its pure library core, written once:
//! - [`stop`]: SIGINT/SIGTERM turned into a flag that the loop checks every cycle (iceoryx2's
//!   own signal handling is disabled everywhere, see `arm_interfaces::Domain`).
//! - [`logging`]: `tracing` to stderr, filtered by `RUST_LOG`.
//! - [`stats`]: allocation-free cycle statistics (mean, p99, max) for [`arm_interfaces::Diagnostics`].
//! - [`report`]: publishes a process's [`arm_interfaces::Diagnostics`] once a second.
//! - [`realtime`]: SCHED_FIFO priority, CPU affinity and `mlockall`, with one clear warning when
//!   the process may not have them.
//! - [`exit`]: the one exit-code table of every binary; [`process`]: the `main` of every
//!   service binary.
//! - [`scenario_file`]: the scenario file parsed once ([`ScenarioFile`]), every default written
//!   once; [`FileLoadError`] (defined in `arm-model`) for any input file.
#![warn(missing_docs)]

pub mod exit;
pub mod log_queue;
pub mod logging;
pub mod process;
pub mod realtime;
pub mod report;
pub mod scenario_file;
pub mod stats;
pub mod stop;

pub use arm_model::{FileKind, FileLoadCause, FileLoadError};
pub use report::DiagnosticsReporter;
pub use scenario_file::{Mode, RobotSpec, ScenarioFile};
pub use stats::CycleStats;
pub use stop::StopFlag;
