//! `pd-gravity`: τ = K_v r + Ĝ(q), PD plus the nominal model's gravity torque at the state.

use super::{Law, LawEntry, LawInput, LawSetup, LawTorque};
use arm_interfaces::ControlLaw;

/// The `pd-gravity` law (stateless).
#[derive(Debug, Clone, Default)]
pub struct PdGravity;

/// The registration of `pd-gravity`.
pub const ENTRY: LawEntry = LawEntry {
    law: ControlLaw::PdGravity,
    build,
};

fn build(_: &LawSetup<'_>) -> Box<dyn Law> {
    Box::new(PdGravity)
}

impl Law for PdGravity {
    fn id(&self) -> ControlLaw {
        ControlLaw::PdGravity
    }

    #[inline]
    fn torque(&mut self, input: &LawInput<'_>, out: &mut LawTorque) {
        let g = arm_model::dynamics::gravity(input.nominal, &input.state.q);
        for i in 0..input.n {
            out.tau[i] = input.gains.kv[i] * input.track.r[i] + g[i];
        }
    }

    fn clone_box(&self) -> Box<dyn Law> {
        Box::new(self.clone())
    }
}
