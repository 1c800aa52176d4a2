//! `computed-torque`: inverse dynamics of the nominal model,
//! τ = M̂(q)(q̈_d + Λė + K_v M̂_d⁻¹ r) + Ĉ(q, q̇)q̇ + Ĝ(q) + F̂(q̇) (one RNEA call), with M̂_d the
//! mean mass-matrix diagonal so that the closed-loop bandwidth ω_v is that of the other laws.

use super::{Law, LawEntry, LawInput, LawSetup, LawTorque};
use arm_interfaces::ControlLaw;
use arm_model::JointVector;

/// The `computed-torque` law (stateless).
#[derive(Debug, Clone, Default)]
pub struct ComputedTorque;

/// The registration of `computed-torque`.
pub const ENTRY: LawEntry = LawEntry {
    law: ControlLaw::ComputedTorque,
    build,
};

fn build(_: &LawSetup<'_>) -> Box<dyn Law> {
    Box::new(ComputedTorque)
}

impl Law for ComputedTorque {
    fn id(&self) -> ControlLaw {
        ControlLaw::ComputedTorque
    }

    fn needs_inertia(&self) -> bool {
        true
    }

    #[inline]
    fn torque(&mut self, input: &LawInput<'_>, out: &mut LawTorque) {
        let (g, t) = (input.gains, input.track);
        let mut a = JointVector::zeros();
        for i in 0..input.n {
            a[i] = input.sp.qdd[i] + g.lambda[i] * t.ed[i] + g.kv[i] / g.m_hat[i] * t.r[i];
        }
        out.tau = arm_model::rnea::rnea_with(
            input.nominal,
            &input.state.q,
            &input.state.qd,
            &a,
            input.terms,
        );
    }

    fn clone_box(&self) -> Box<dyn Law> {
        Box::new(self.clone())
    }
}
