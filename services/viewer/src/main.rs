//! `arm-viewer`: serves a domain's channels and the arm's 3-D scene to Foxglove over WebSocket.
//! All logic lives in the library ([`arm_viewer::service`]); this parses the command line, sets
//! up logging and signals, and runs.

use arm_viewer::config::{Args, Settings};
use arm_viewer::service;
use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    let args = Args::parse();
    // Never take a core from the loop: every thread made from here on (the log's, the
    // WebSocket server's) inherits this.
    let lowered = arm_runtime::realtime::lower_to_background("viewer");
    let _log = arm_runtime::logging::init();
    arm_runtime::realtime::log_background(&lowered);
    let settings = match Settings::from_args(&args) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("arm-viewer: {e}");
            return ExitCode::from(arm_runtime::exit::BAD_INPUT);
        }
    };
    if let (Some(recording), Some(out)) = (&args.export, &args.out) {
        let robot = settings.robot.clone();
        return match arm_viewer::export::export(recording, robot, out, settings.scene_hz) {
            Ok(summary) => {
                println!("{}: {summary}", out.display());
                ExitCode::from(arm_runtime::exit::OK)
            }
            Err(e) => {
                eprintln!("arm-viewer: {e}");
                ExitCode::from(e.process_exit_code())
            }
        };
    }
    let stop = match arm_runtime::StopFlag::install() {
        Ok(s) => s,
        Err(e) => {
            eprintln!("arm-viewer: cannot install the SIGINT/SIGTERM handler: {e}");
            return ExitCode::from(arm_runtime::exit::ENVIRONMENT);
        }
    };
    match service::run(&settings, &stop) {
        Ok(summary) => {
            tracing::info!("{summary}");
            ExitCode::from(arm_runtime::exit::OK)
        }
        Err(e) => {
            eprintln!("arm-viewer: {e}");
            ExitCode::from(e.process_exit_code())
        }
    }
}
