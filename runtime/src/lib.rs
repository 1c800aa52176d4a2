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
//! - [`scenario_file`]: the scenario file parsed once ([`ScenarioFile`]), every default written
//!   once; [`FileLoadError`] (defined in `arm-model`) for any input file.
#![warn(missing_docs)]

pub mod logging;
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

/// Exit codes shared by every rbf-arm binary.
pub mod exit {
    /// Success (or a clean stop on SIGINT/SIGTERM for services).
    pub const OK: u8 = 0;
    /// The job ran but did not succeed (e.g. goal not reached).
    pub const FAILED: u8 = 1;
    /// Bad input: command line, task, robot, scenario or cabinet file. Nothing moved.
    pub const BAD_INPUT: u8 = 2;
    /// A peer died or went silent; the process stopped safely.
    pub const PEER_LOST: u8 = 3;
    /// A fault (drive, bus, numerical) stopped the process safely.
    pub const FAULT: u8 = 4;
    /// IPC set-up failed (shared memory, another system in the domain).
    pub const IPC: u8 = 5;
    /// Interrupted by SIGINT (supervisor), as shells expect 128 + 2.
    pub const INTERRUPTED: u8 = 130;
}
