//! `pid`: PD on the filtered error plus integral action on it, τ = K_v r + K_i z with
//! ż = r (z = ∫r dt = e + Λ∫e, rad), the same Λ and K_v as every other law, and the rule
//! K_i,i = κ Λ_i K_v,i (`pid.ki_factor` = κ, default 0.5).
//!
//! Why this rule: per joint, with K_v = ω_v M the loop in r is M ṙ = −K_v r − K_i z + w, i.e.
//! s² + ω_v s + κΛω_v; for κΛ ≪ ω_v its slow pole sits at ≈ −κΛ, below the error filter's −Λ
//! (for κ < 1): the integral removes a constant disturbance w in about 1/(κΛ) (50 ms at the
//! defaults) and leaves the PD's bandwidth as it is. This is the baseline the RBF law must
//! beat: with a high adaptation rate the network acts much like this integral.
//!
//! Anti-windup, two layers: conditional integration (z_i does not move while a limiter —
//! saturation or slew — cut joint i's torque in the direction r_i would push it, the shared
//! rule of [`super::shared`]), and a clamp |K_i z_i| ≤ τ_max,i, so the integral alone never
//! asks for more than the drive gives.

use super::{Law, LawEntry, LawInput, LawSetup, LawTorque, LearnStep};
use arm_interfaces::{ControlLaw, MAX_JOINTS};
use arm_model::JointVector;

/// The `pid` law and its integral state.
#[derive(Debug, Clone)]
pub struct Pid {
    ki_factor: f64,
    /// |τ| limit per joint the integral torque is clamped to, N·m.
    torque_limit: JointVector,
    /// z = ∫ r dt per joint, rad.
    z: [f64; MAX_JOINTS],
}

/// The registration of `pid`.
pub const ENTRY: LawEntry = LawEntry {
    law: ControlLaw::Pid,
    build,
};

fn build(setup: &LawSetup<'_>) -> Box<dyn Law> {
    Box::new(Pid {
        ki_factor: setup.cfg.pid.ki_factor,
        torque_limit: *setup.torque_limit,
        z: [0.0; MAX_JOINTS],
    })
}

impl Pid {
    /// The integral state z = ∫ r dt per joint, rad.
    pub fn integral(&self) -> &[f64; MAX_JOINTS] {
        &self.z
    }
}

impl Law for Pid {
    fn id(&self) -> ControlLaw {
        ControlLaw::Pid
    }

    #[inline]
    fn torque(&mut self, input: &LawInput<'_>, out: &mut LawTorque) {
        let g = input.gains;
        for i in 0..input.n {
            let ki = self.ki_factor * g.lambda[i] * g.kv[i];
            out.tau[i] = g.kv[i] * input.track.r[i] + ki * self.z[i];
        }
    }

    #[inline]
    fn learn(&mut self, step: &LearnStep<'_>) {
        let g = step.gains;
        for i in 0..step.n {
            if step.hold[i] {
                continue;
            }
            let ki = self.ki_factor * g.lambda[i] * g.kv[i];
            let z = self.z[i] + step.track.r[i] * step.dt;
            let z_max = if ki > 0.0 {
                self.torque_limit[i] / ki
            } else {
                0.0
            };
            self.z[i] = z.clamp(-z_max, z_max);
        }
    }

    fn reset(&mut self) {
        self.z = [0.0; MAX_JOINTS];
    }

    fn retune(&mut self, cfg: &crate::ControllerConfig) {
        self.ki_factor = cfg.pid.ki_factor;
    }

    fn clone_box(&self) -> Box<dyn Law> {
        Box::new(self.clone())
    }
}
