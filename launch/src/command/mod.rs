//! One module per subcommand; [`run`] dispatches.

pub mod model;
pub mod plan;

use crate::cli::{Cli, Command};
use crate::CliError;

/// Runs the parsed command line.
pub fn run(cli: Cli) -> Result<(), CliError> {
    match cli.command {
        Command::Model(c) => model::run(c),
        Command::Plan(a) => plan::run(a),
    }
}
