//! One module per subcommand; [`run`] dispatches.

pub mod bench;
pub mod compare;
pub mod doctor;
pub mod launch;
pub mod model;
pub mod plan;
pub mod report;
pub mod set;
pub mod switch;
pub mod top;

use crate::cli::{Cli, Command};
use crate::CliError;

/// Runs the parsed command line.
pub fn run(cli: Cli) -> Result<(), CliError> {
    match cli.command {
        Command::Launch(a) => launch::run(*a),
        Command::Model(c) => model::run(c),
        Command::Plan(a) => plan::run(a),
        Command::Bench(c) => bench::run(c),
        Command::BenchPeer(a) => bench::run_peer(a),
        Command::Top(a) => top::run(a),
        Command::Report(a) => report::run(a),
        Command::Compare(a) => compare::run(*a),
        Command::Doctor(a) => doctor::run(*a),
        Command::Set(a) => set::run(a),
        Command::Switch(a) => switch::run(a),
    }
}
