//! `arm-bridge`: the hardware bridge process. All logic lives in the library
//! ([`arm_bridge::service`]); this parses the command line, sets up logging and signals, and runs.

use arm_bridge::service::{self, Args, BridgeSetup};
use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    let args = Args::parse();
    arm_runtime::logging::init();
    let stop = match arm_runtime::StopFlag::install() {
        Ok(s) => s,
        Err(e) => {
            eprintln!("arm-bridge: cannot install the SIGINT/SIGTERM handler: {e}");
            return ExitCode::from(arm_runtime::exit::IPC);
        }
    };
    let result = BridgeSetup::load(&args).and_then(|setup| service::run(&setup, stop));
    match result {
        Ok(()) => ExitCode::from(arm_runtime::exit::OK),
        Err(e) => {
            eprintln!("arm-bridge: {e}");
            ExitCode::from(e.process_exit_code())
        }
    }
}
