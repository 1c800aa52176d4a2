//! [`ControlLaw`]: the names of the control laws, shared by the controller, the CLI and the logs.

use std::str::FromStr;

/// A control law, as named on the command line and recorded in every [`crate::JointCommand`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u32)]
pub enum ControlLaw {
    /// No law: the command holds or is a test echo.
    None = 0,
    /// Proportional-derivative on the filtered error `r = ė + Λe`: `τ = K_v r`.
    Pd = 1,
    /// PD plus the nominal model's gravity torque.
    PdGravity = 2,
    /// Computed torque (inverse dynamics) with the nominal model.
    ComputedTorque = 3,
    /// The paper's adaptive robust RBF law (eqs. 17–29).
    Rbf = 4,
    /// The RBF law without its robust term `v`.
    RbfNoRobust = 5,
    /// PD plus integral action on `r` with anti-windup (the baseline the RBF law must beat).
    Pid = 6,
}

impl ControlLaw {
    /// Every law a user can choose, in the order of comparison tables.
    pub const ALL: [ControlLaw; 6] = [
        ControlLaw::Rbf,
        ControlLaw::RbfNoRobust,
        ControlLaw::ComputedTorque,
        ControlLaw::PdGravity,
        ControlLaw::Pd,
        ControlLaw::Pid,
    ];

    /// The CLI name (`rbf`, `pd`, `pd-gravity`, `computed-torque`, `rbf-no-robust`, `pid`).
    pub fn name(self) -> &'static str {
        match self {
            ControlLaw::None => "none",
            ControlLaw::Pd => "pd",
            ControlLaw::PdGravity => "pd-gravity",
            ControlLaw::ComputedTorque => "computed-torque",
            ControlLaw::Rbf => "rbf",
            ControlLaw::RbfNoRobust => "rbf-no-robust",
            ControlLaw::Pid => "pid",
        }
    }

    /// Decodes the wire value.
    pub fn from_u32(v: u32) -> Option<Self> {
        Some(match v {
            0 => ControlLaw::None,
            1 => ControlLaw::Pd,
            2 => ControlLaw::PdGravity,
            3 => ControlLaw::ComputedTorque,
            4 => ControlLaw::Rbf,
            5 => ControlLaw::RbfNoRobust,
            6 => ControlLaw::Pid,
            _ => return None,
        })
    }
}

impl std::fmt::Display for ControlLaw {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The error of parsing an unknown law name.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown control law '{0}' (expected one of: rbf, rbf-no-robust, computed-torque, pd-gravity, pd, pid)")]
pub struct ControlLawParseError(pub String);

impl FromStr for ControlLaw {
    type Err = ControlLawParseError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        ControlLaw::ALL
            .into_iter()
            .find(|l| l.name() == s)
            .ok_or_else(|| ControlLawParseError(s.to_string()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_law_parses_from_its_name_and_survives_the_wire() {
        for law in ControlLaw::ALL {
            assert_eq!(law.name().parse::<ControlLaw>().unwrap(), law);
            assert_eq!(ControlLaw::from_u32(law as u32), Some(law));
        }
        let err = "pi".parse::<ControlLaw>().unwrap_err();
        assert!(err.to_string().contains("'pi'"));
    }
}
