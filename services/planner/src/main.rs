//! `arm-planner`: plans the task, publishes the trajectory and reports the verdict.
//! All logic lives in the library; see `arm_planner::service` for the stages and exit codes.

use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    // It watches the loop, it is not in it: the loop's processes run first on a busy core.
    let lowered = arm_runtime::realtime::lower_to_background("planner");
    let _log = arm_runtime::logging::init();
    arm_runtime::realtime::log_background(&lowered);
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
