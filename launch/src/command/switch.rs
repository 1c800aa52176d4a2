//! `arm switch LAW`: switch the running controller to another law, bumplessly (its first
//! command is the last of the old law; docs/architecture.md, *Live tuning*). Refused, with the
//! reason and nothing changed, when it cannot be made safely now: the same law, the loop not
//! enabled or holding, no command sent yet, a law that needs a trajectory before one is held.
//! The path and exit codes are those of `arm set` ([`super::set`]).

use super::set::{request, TuneTarget};
use crate::CliError;
use arm_interfaces::{ControlLaw, TuningKind};

/// Arguments of `arm switch`.
#[derive(Debug, Clone, clap::Args)]
pub struct SwitchArgs {
    /// The law: rbf, rbf-no-robust, computed-torque, pd-gravity, pd, pid.
    pub law: ControlLaw,
    /// Where and when.
    #[command(flatten)]
    pub target: TuneTarget,
}

/// Runs `arm switch`.
pub fn run(args: SwitchArgs) -> Result<(), CliError> {
    request(TuningKind::Switch, args.law.name(), &args.target)
}
