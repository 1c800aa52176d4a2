//! `arm-bridge`: the hardware bridge process. All logic lives in the library
//! ([`arm_bridge::service`]); this parses the command line, sets up logging and signals, and runs.

use arm_bridge::service::{self, Args, BridgeSetup};
use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    let args = Args::parse();
    arm_runtime::process::service_main("arm-bridge", |stop| {
        BridgeSetup::load(&args).and_then(|setup| service::run(&setup, stop))
    })
}
