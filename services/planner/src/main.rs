//! `arm-planner`: plans the task, publishes the trajectory and reports the verdict.
//! All logic lives in the library; see `arm_planner::service` for the stages and exit codes.

use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    let _log = arm_runtime::logging::init();
    let args = arm_planner::service::Args::parse();
    let stop = match arm_runtime::StopFlag::install() {
        Ok(s) => s,
        Err(e) => {
            tracing::error!("cannot install the SIGINT/SIGTERM handler: {e}");
            return ExitCode::from(arm_runtime::exit::ENVIRONMENT);
        }
    };
    ExitCode::from(arm_planner::service::run(&args, &stop))
}
