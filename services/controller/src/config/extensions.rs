//! The `[controller]` keys of the `pid` law and of the delay compensation ([`PidConfig`],
//! [`DelaySetting`]); re-exported by [`super`].

use arm_interfaces::ActuatorLimits;
use serde::{Deserialize, Serialize};

/// The `pid` law's integral gain rule.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PidConfig {
    /// κ of the rule K_i,i = κ Λ_i K_v,i (N·m/rad): the integral's pole sits near −κΛ, below
    /// the error filter's −Λ for κ < 1, so it removes a constant disturbance with time
    /// constant about 1/(κΛ) (50 ms at κ = 0.5, Λ = 40 s⁻¹) without changing the PD's
    /// bandwidth ω_v (valid while κΛ ≪ ω_v). 0 gives PD.
    pub ki_factor: f64,
}

impl Default for PidConfig {
    fn default() -> Self {
        PidConfig { ki_factor: 0.5 }
    }
}

/// How many cycles of command delay the controller compensates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum DelaySetting {
    /// `delay_cycles = "actuator"`: the `actuator.delay_cycles` of the path (0 unless a
    /// description says otherwise).
    Actuator(ActuatorWord),
    /// `delay_cycles = 2`: this many cycles, whatever the actuator description says.
    Cycles(u32),
}

/// The word `"actuator"` of [`DelaySetting::Actuator`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ActuatorWord {
    /// `"actuator"`.
    Actuator,
}

impl DelaySetting {
    /// The delay, cycles, for the actuator description `actuator`.
    pub fn cycles(&self, actuator: &ActuatorLimits) -> u32 {
        match self {
            DelaySetting::Actuator(_) => actuator.delay_cycles,
            DelaySetting::Cycles(d) => *d,
        }
    }
}
