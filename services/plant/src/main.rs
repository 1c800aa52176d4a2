//! `arm-plant`: the dynamics simulator process. All logic lives in the library
//! ([`arm_plant::service`]); this parses the command line, sets up logging and signals, and runs.

use arm_plant::service::{self, Args, PlantSetup};
use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    let args = Args::parse();
    arm_runtime::logging::init();
    let stop = match arm_runtime::StopFlag::install() {
        Ok(s) => s,
        Err(e) => {
            eprintln!("arm-plant: cannot install the SIGINT/SIGTERM handler: {e}");
            return ExitCode::from(arm_runtime::exit::IPC);
        }
    };
    let result = PlantSetup::load(&args).and_then(|setup| service::run(&setup, stop));
    match result {
        Ok(()) => ExitCode::from(arm_runtime::exit::OK),
        Err(e) => {
            eprintln!("arm-plant: {e}");
            ExitCode::from(e.process_exit_code())
        }
    }
}
