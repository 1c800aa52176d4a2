//! `arm model …`: inspect a robot (owned by the model work).

use crate::CliError;

/// `arm model` subcommands.
#[derive(Debug, clap::Subcommand)]
pub enum ModelCommand {
    /// Print the robot description.
    Show {
        /// Built-in name or robot TOML file.
        #[arg(long)]
        robot: String,
    },
}

/// Runs an `arm model` subcommand.
pub fn run(cmd: ModelCommand) -> Result<(), CliError> {
    match cmd {
        ModelCommand::Show { robot } => Err(CliError::Failed(format!(
            "arm model show {robot}: not written yet"
        ))),
    }
}
