//! [`CliError`]: every user-facing failure of `arm`, with its exit code.

use arm_runtime::exit;

/// A failure of an `arm` command. Messages are lower-case and quote the bad value.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CliError {
    /// Bad input (argument, task, robot, scenario or cabinet file): nothing was started.
    #[error("{0}")]
    BadInput(String),
    /// The job ran and did not succeed (e.g. goal not reached, a check failed).
    #[error("{0}")]
    Failed(String),
    /// A process of the system died or went silent.
    #[error("{0}")]
    PeerLost(String),
    /// A fault stopped the system safely.
    #[error("{0}")]
    Fault(String),
    /// IPC set-up failed (shared memory, another system running in the domain).
    #[error("{0}")]
    Ipc(String),
    /// An output file could not be written.
    #[error("{0}")]
    Io(String),
    /// Interrupted by SIGINT/SIGTERM; everything was stopped in order.
    #[error("interrupted: {0}")]
    Interrupted(String),
}

impl CliError {
    /// The process exit code for this failure (see `arm_runtime::exit`).
    pub fn exit_code(&self) -> u8 {
        match self {
            CliError::BadInput(_) => exit::BAD_INPUT,
            CliError::Failed(_) | CliError::Io(_) => exit::FAILED,
            CliError::PeerLost(_) => exit::PEER_LOST,
            CliError::Fault(_) => exit::FAULT,
            CliError::Ipc(_) => exit::IPC,
            CliError::Interrupted(_) => exit::INTERRUPTED,
        }
    }
}
