//! `rbf-no-robust`: the RBF law without its robust term, τ = Ŵᵀ H(x) + K_v r, with the same
//! network and adaptive law as [`super::rbf`].

use super::rbf::RbfLaw;
use super::{Law, LawEntry, LawSetup};
use arm_interfaces::ControlLaw;

/// The registration of `rbf-no-robust`.
pub const ENTRY: LawEntry = LawEntry {
    law: ControlLaw::RbfNoRobust,
    build,
};

fn build(setup: &LawSetup<'_>) -> Box<dyn Law> {
    Box::new(RbfLaw::new(setup, false))
}
