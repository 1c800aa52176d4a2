//! `pd`: τ = K_v r, proportional-derivative on the filtered error r = ė + Λe.

use super::{Law, LawEntry, LawInput, LawSetup, LawTorque};
use arm_interfaces::ControlLaw;

/// The `pd` law (stateless).
#[derive(Debug, Clone, Default)]
pub struct Pd;

/// The registration of `pd`.
pub const ENTRY: LawEntry = LawEntry {
    law: ControlLaw::Pd,
    build,
};

fn build(_: &LawSetup<'_>) -> Box<dyn Law> {
    Box::new(Pd)
}

impl Law for Pd {
    fn id(&self) -> ControlLaw {
        ControlLaw::Pd
    }

    #[inline]
    fn torque(&mut self, input: &LawInput<'_>, out: &mut LawTorque) {
        for i in 0..input.n {
            out.tau[i] = input.gains.kv[i] * input.track.r[i];
        }
    }

    fn clone_box(&self) -> Box<dyn Law> {
        Box::new(self.clone())
    }
}
