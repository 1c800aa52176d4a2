//! `arm-controller`: the control-law process. All logic is in the library
//! ([`arm_controller::service::run`]); this file parses the command line and wires signals.

use arm_controller::service::{run, ServiceArgs};
use arm_interfaces::ControlLaw;
use clap::Parser;
use std::path::PathBuf;
use std::process::ExitCode;

/// The rbf-arm controller: answers every joint state with a joint torque command.
#[derive(Debug, Parser)]
#[command(name = "arm-controller", version)]
struct Args {
    /// Domain of the running system.
    #[arg(long, default_value = arm_interfaces::domain::DEFAULT_DOMAIN)]
    domain: String,
    /// Scenario file (reads `robot`, `rate_hz` and `[controller]`).
    #[arg(long, value_name = "FILE")]
    scenario: Option<PathBuf>,
    /// Robot (built-in name or file) when no scenario is given.
    #[arg(long, default_value = arm_runtime::scenario_file::DEFAULT_ROBOT)]
    robot: String,
    /// Control law: rbf, rbf-no-robust, computed-torque, pd-gravity, pd, pid.
    #[arg(long)]
    law: Option<ControlLaw>,
    /// Override a `[controller]` key, e.g. `--set robust.phi=0.1` (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE", value_parser = parse_kv)]
    set: Vec<(String, String)>,
    /// How to wait for the next state: event (block at once), adaptive (in lockstep, poll
    /// for 50 µs after each command, then block), spin (poll only; isolated cores only).
    #[arg(long, default_value = "adaptive")]
    wait: arm_interfaces::LoopWait,
}

fn parse_kv(s: &str) -> Result<(String, String), String> {
    s.split_once('=')
        .map(|(k, v)| (k.trim().to_string(), v.trim().to_string()))
        .ok_or_else(|| format!("'{s}': expected KEY=VALUE"))
}

fn main() -> ExitCode {
    let a = Args::parse();
    let _log = arm_runtime::logging::init();
    let stop = match arm_runtime::StopFlag::install() {
        Ok(s) => s,
        Err(e) => {
            eprintln!("arm-controller: cannot install the signal handler: {e}");
            return ExitCode::from(arm_runtime::exit::ENVIRONMENT);
        }
    };
    let args = ServiceArgs {
        domain: a.domain,
        scenario: a.scenario,
        robot: a.robot,
        law: a.law,
        set: a.set,
        wait: a.wait,
    };
    match run(&args, &stop) {
        Ok(_) => ExitCode::from(arm_runtime::exit::OK),
        Err(e) => {
            eprintln!("arm-controller: {e}");
            ExitCode::from(e.exit_code())
        }
    }
}
