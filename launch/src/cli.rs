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
    /// Run a scenario as separate processes: `sim` (the dynamics plant) or `hardware` (the
    /// cabinet bridge) closes the loop. Ends with a summary, metrics and plots.
    Launch(Box<command::launch::LaunchArgs>),
    /// Inspect a robot model: kinematics and dynamics at a joint state.
    #[command(subcommand)]
    Model(command::model::ModelCommand),
    /// Plan a task offline: segment table, CSV samples, plots.
    Plan(command::plan::PlanArgs),
    /// Benchmark the latency between processes (transport baselines, the real loop, the stack).
    #[command(subcommand)]
    Bench(command::bench::BenchCommand),
    /// (internal) The echoing peer of a benchmark ping-pong.
    #[command(hide = true)]
    BenchPeer(command::bench::BenchPeerArgs),
    /// Live diagnostics of every process of a running system.
    Top(command::top::TopArgs),
    /// Metrics and figures of a finished run, from its recording.
    Report(command::report::ReportArgs),
    /// Run several control laws on the same scenario and compare them (the paper's Table 1).
    Compare(Box<command::compare::CompareArgs>),
    /// Check the machine before a first run on a cabinet PC (kernel, CPUs, limits, shared
    /// memory, timers, the NIC, a running system's threads, the systemd unit).
    Doctor(Box<command::doctor::DoctorArgs>),
    /// Change `[controller]` keys of the running controller (`arm set lambda=30`): answers
    /// with what was applied (old -> new) or why not.
    Set(command::set::SetArgs),
    /// Switch the running controller to another law, bumplessly (`arm switch rbf`).
    Switch(command::switch::SwitchArgs),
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
