//! `arm plan`: plan a task offline (owned by the planner work).

use crate::CliError;

/// Arguments of `arm plan`.
#[derive(Debug, clap::Args)]
pub struct PlanArgs {
    /// Task file (TOML).
    #[arg(long)]
    pub task: std::path::PathBuf,
}

/// Runs `arm plan`.
pub fn run(args: PlanArgs) -> Result<(), CliError> {
    Err(CliError::Failed(format!(
        "arm plan {}: not written yet",
        args.task.display()
    )))
}
