//! `arm`: the rbf-arm command-line tool. Parsing lives in `cli`, each subcommand in `command/`.

use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    let _log = arm_runtime::logging::init();
    let cli = arm_launch::cli::Cli::parse();
    match arm_launch::command::run(cli) {
        Ok(()) => ExitCode::from(arm_runtime::exit::OK),
        Err(e) => {
            eprintln!("arm: error: {e}");
            ExitCode::from(e.exit_code())
        }
    }
}
