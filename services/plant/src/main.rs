//! `arm-plant`: the dynamics simulator process. All logic lives in the library
//! ([`arm_plant::service`]); this parses the command line, sets up logging and signals, and runs.

use arm_plant::service::{self, Args, PlantSetup};
use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    let args = Args::parse();
    arm_runtime::process::service_main("arm-plant", |stop| {
        PlantSetup::load(&args).and_then(|setup| service::run(&setup, stop))
    })
}
