//! `arm report RUN_DIR`: metrics and figures of a finished run, from its recording.
//!
//! Stages: find the robot (`--robot`, else the `robot` of `RUN_DIR/scenario.toml`, the true
//! robot, for the end-effector position) → [`arm_analysis::report::report_run`] (reads
//! `RUN_DIR/recording.mcap`, writes `RUN_DIR/metrics.json` and the PNG figures) → print the
//! metrics table.

use crate::CliError;
use arm_analysis::report::{self, ReportError};
use arm_model::Robot;
use arm_runtime::scenario_file::{RobotSpec, ScenarioFile};
use std::path::{Path, PathBuf};

/// Arguments of `arm report`.
#[derive(Debug, Clone, clap::Args)]
pub struct ReportArgs {
    /// The run directory (holds `recording.mcap` and `scenario.toml`).
    pub run_dir: PathBuf,
    /// The robot (built-in name or robot TOML), instead of the scenario's.
    #[arg(long)]
    pub robot: Option<String>,
}

/// The robot of a run: `robot` if given, else the scenario's in `run_dir/scenario.toml`.
pub fn run_robot(run_dir: &Path, robot: Option<&str>) -> Result<Robot, CliError> {
    let spec = match robot {
        Some(r) => RobotSpec::from_arg(r),
        None => {
            let path = run_dir.join("scenario.toml");
            ScenarioFile::load(&path)
                .map_err(|e| {
                    CliError::BadInput(format!(
                        "{e} (give the robot with --robot if the run has no scenario)"
                    ))
                })?
                .robot
        }
    };
    Ok(spec.load()?)
}

/// Maps a report failure to the CLI's error kinds.
pub fn report_error(e: ReportError) -> CliError {
    match e {
        ReportError::Write { .. } | ReportError::Plot(_) => CliError::Io(e.to_string()),
        _ => CliError::BadInput(e.to_string()),
    }
}

/// Runs `arm report`.
pub fn run(args: ReportArgs) -> Result<(), CliError> {
    if !args.run_dir.is_dir() {
        return Err(CliError::BadInput(format!(
            "run directory '{}' not found",
            args.run_dir.display()
        )));
    }
    let robot = run_robot(&args.run_dir, args.robot.as_deref())?;
    let m = report::report_run(&args.run_dir, &robot).map_err(report_error)?;
    print!("{}", report::format_metrics(&m));
    eprintln!(
        "wrote {} and figures (joint_angles, tracking_error, end_effector, planned, torque .png) in {}",
        report::METRICS,
        args.run_dir.display()
    );
    Ok(())
}
