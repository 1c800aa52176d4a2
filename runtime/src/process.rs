//! [`service_main`]: the `main` of every service binary, written once — logging, the
//! SIGINT/SIGTERM flag, the run, and its error as one line on stderr with the exit code of the
//! table in [`crate::exit`].

use crate::StopFlag;
use std::fmt::Display;
use std::process::ExitCode;

/// An error that knows its process exit code ([`crate::exit`]).
pub trait ProcessError: Display {
    /// The exit code this error ends the process with.
    fn process_exit_code(&self) -> u8;
}

/// Sets up logging and the stop flag, runs `body`, and turns its result into the exit code
/// (`name` prefixes the error line).
pub fn service_main<E: ProcessError>(
    name: &str,
    body: impl FnOnce(StopFlag) -> Result<(), E>,
) -> ExitCode {
    let _log = crate::logging::init();
    let stop = match StopFlag::install() {
        Ok(s) => s,
        Err(e) => {
            eprintln!("{name}: cannot install the SIGINT/SIGTERM handler: {e}");
            return ExitCode::from(crate::exit::IPC);
        }
    };
    let result = body(stop);
    // Every queued log line first, then the error line, in that order.
    drop(_log);
    match result {
        Ok(()) => ExitCode::from(crate::exit::OK),
        Err(e) => {
            eprintln!("{name}: {e}");
            ExitCode::from(e.process_exit_code())
        }
    }
}
