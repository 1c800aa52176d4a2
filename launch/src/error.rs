//! [`CliError`]: every user-facing failure of `arm`, with its exit code (the table in
//! [`arm_runtime::exit`] and the README). I/O and iceoryx2 errors are kept as sources.

use arm_runtime::exit;
use std::path::{Path, PathBuf};

/// A failure of an `arm` command. Messages are lower-case and quote the bad value.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CliError {
    /// Bad input (argument, task, robot, scenario or cabinet file): nothing was started.
    #[error("{0}")]
    BadInput(String),
    /// A robot, task, scenario or cabinet file was refused: nothing was started.
    #[error(transparent)]
    File(#[from] arm_model::FileLoadError),
    /// The job ran and did not succeed (e.g. goal not reached, a check failed).
    #[error("{0}")]
    Failed(String),
    /// The goal was reached, but not healthily (a torque limit cycle): exit 4.
    #[error("{0}")]
    Unhealthy(String),
    /// A process of the system died or went silent.
    #[error("{0}")]
    PeerLost(String),
    /// A fault stopped the system safely.
    #[error("{0}")]
    Fault(String),
    /// IPC set-up failed (shared memory, another system running in the domain).
    #[error("{0}")]
    Ipc(String),
    /// An iceoryx2 node, service or port could not be created.
    #[error("{what}: {source}")]
    IpcSetup {
        /// What was being opened, e.g. `node 'arm-top'`.
        what: String,
        /// iceoryx2's (or the domain's) error.
        #[source]
        source: Box<dyn std::error::Error + Send + Sync + 'static>,
    },
    /// An output file or directory could not be written.
    #[error("cannot {action} '{}': {source}", path.display())]
    Output {
        /// What was being done: `write`, `create`, …
        action: &'static str,
        /// The file or directory.
        path: PathBuf,
        /// The OS's error.
        #[source]
        source: std::io::Error,
    },
    /// Some other output failure (a plot, stdout).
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
            CliError::BadInput(_) | CliError::File(_) => exit::BAD_INPUT,
            CliError::Failed(_) | CliError::Io(_) | CliError::Output { .. } => exit::FAILED,
            CliError::PeerLost(_) => exit::PEER_LOST,
            CliError::Fault(_) => exit::FAULT,
            CliError::Unhealthy(_) => exit::UNHEALTHY,
            CliError::Ipc(_) | CliError::IpcSetup { .. } => exit::IPC,
            CliError::Interrupted(_) => exit::INTERRUPTED,
        }
    }
}

impl CliError {
    /// `action` (`write`, `create`) on `path` failed with `source`.
    pub fn output(action: &'static str, path: &Path, source: std::io::Error) -> Self {
        CliError::Output {
            action,
            path: path.to_path_buf(),
            source,
        }
    }

    /// Opening `what` (a node, a service, a port) failed with iceoryx2's `source`.
    pub fn ipc(
        what: impl Into<String>,
        source: impl std::error::Error + Send + Sync + 'static,
    ) -> Self {
        CliError::IpcSetup {
            what: what.into(),
            source: Box::new(source),
        }
    }
}
