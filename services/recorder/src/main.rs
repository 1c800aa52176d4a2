//! `arm-recorder`: records every channel of a domain into one MCAP file. All logic lives in the
//! library ([`arm_recorder::service`]); this parses the command line, sets up logging and
//! signals, and runs.

use arm_recorder::service::{self, Args};
use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    let args = Args::parse();
    // Off the loop's CPU budget: the lossless buffers hold what a busy core delays.
    let lowered = arm_runtime::realtime::lower_to_background("recorder");
    let _log = arm_runtime::logging::init();
    arm_runtime::realtime::log_background(&lowered);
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
