//! `arm-recorder`: records every channel of a domain into one MCAP file. All logic lives in the
//! library ([`arm_recorder::service`]); this parses the command line, sets up logging and
//! signals, and runs.

use arm_recorder::service::{self, Args};
use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    let args = Args::parse();
    // Not lowered like the planner: a lockstep plant waits for the recorder (flow control),
    // so on a busy machine a lowered recorder would set the whole loop's pace.
    let _log = arm_runtime::logging::init();
    let stop = match arm_runtime::StopFlag::install() {
        Ok(s) => s,
        Err(e) => {
            eprintln!("arm-recorder: cannot install the SIGINT/SIGTERM handler: {e}");
            return ExitCode::from(arm_runtime::exit::IPC);
        }
    };
    match service::run(&args, &stop) {
        Ok(summary) => {
            tracing::info!("{summary}");
            ExitCode::from(arm_runtime::exit::OK)
        }
        Err(e) => {
            eprintln!("arm-recorder: {e}");
            ExitCode::from(e.process_exit_code())
        }
    }
}
