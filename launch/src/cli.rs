//! The command line of `arm` (clap). Each subcommand's arguments live with its command.

use crate::command;
use clap::{Parser, Subcommand};

/// rbf-arm: plan, simulate, run and benchmark a robot arm with the adaptive RBF controller.
#[derive(Debug, Parser)]
#[command(name = "arm", version, about, propagate_version = true)]
pub struct Cli {
    /// The subcommand.
    #[command(subcommand)]
    pub command: Command,
}

/// Subcommands of `arm`.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Inspect a robot model: kinematics and dynamics at a joint state.
    #[command(subcommand)]
    Model(command::model::ModelCommand),
    /// Plan a task offline: segment table, CSV samples, plots.
    Plan(command::plan::PlanArgs),
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    #[test]
    fn the_command_line_definition_is_consistent() {
        Cli::command().debug_assert();
    }
}
