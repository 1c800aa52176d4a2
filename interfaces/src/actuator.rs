//! [`ActuatorLimits`]: the one description of what the drives of a path can do — torque limit,
//! torque slew per cycle, torque resolution (the drive's torque step) and command delay — that
//! the supervisor hands to the controller (which shapes its own τ within it) and to the plant
//! or bridge (whose limiters are the safety net).
//!
//! In a TOML file (a cabinet file, or a scenario's `[controller] actuator = { … }`) each
//! per-joint field is one number for every joint or a list of one value per joint:
//!
//! ```
//! use arm_interfaces::ActuatorLimits;
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let sut: ActuatorLimits = toml::from_str(
//!     "torque_limit_nm = [150.0, 180.0, 90.0]\nslew_nm_per_cycle = 20.0\n\
//!      resolution_nm = 0.05\ndelay_cycles = 1\n",
//! )?;
//! sut.validate()?;
//! assert_eq!(sut.n_joints, 3);
//! assert_eq!(sut.slew_nm_per_cycle[2], 20.0);
//! assert!(ActuatorLimits::default().is_unlimited());
//! # Ok(()) }
//! ```

use crate::MAX_JOINTS;
use serde::{Deserialize, Serialize};

/// The largest command delay a description may state, cycles.
pub const MAX_DELAY_CYCLES: u32 = 16;

/// What the drives of one path can do, per joint (entries past `n_joints` are unused).
///
/// The default is no limit at all (infinite torque and slew, continuous torque, no delay): a
/// path that has no description behaves as before one existed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "ActuatorLimitsFile", into = "ActuatorLimitsFile")]
pub struct ActuatorLimits {
    /// Number of joints described (1..=[`MAX_JOINTS`]); [`MAX_JOINTS`] when every field was
    /// given as one number for every joint.
    pub n_joints: usize,
    /// |τ| limit per joint, N·m (`f64::INFINITY`: none).
    pub torque_limit_nm: [f64; MAX_JOINTS],
    /// Largest change of the commanded torque from one cycle to the next, N·m per cycle
    /// (`f64::INFINITY`: none).
    pub slew_nm_per_cycle: [f64; MAX_JOINTS],
    /// The drive's torque step, N·m at the joint: the applied torque is a multiple of it
    /// (e.g. CiA 402 target torque, an integer per mille of the rated torque, times the
    /// gear ratio). 0: continuous.
    pub resolution_nm: [f64; MAX_JOINTS],
    /// Cycles between the state a command was computed from and the cycle the command takes
    /// effect (0..=[`MAX_DELAY_CYCLES`]).
    pub delay_cycles: u32,
}

impl Default for ActuatorLimits {
    fn default() -> Self {
        ActuatorLimits {
            n_joints: MAX_JOINTS,
            torque_limit_nm: [f64::INFINITY; MAX_JOINTS],
            slew_nm_per_cycle: [f64::INFINITY; MAX_JOINTS],
            resolution_nm: [0.0; MAX_JOINTS],
            delay_cycles: 0,
        }
    }
}

/// Why an [`ActuatorLimits`] was refused; names the field (`slew_nm_per_cycle[2]`).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("actuator.{field} = {value}: {reason}")]
pub struct ActuatorLimitsError {
    /// The field, with the joint index (0-based) for per-joint values.
    pub field: String,
    /// The offending value, as text.
    pub value: String,
    /// What is required.
    pub reason: &'static str,
}

impl ActuatorLimits {
    /// No limits on `n` joints (as [`Default`], with `n_joints = n`).
    pub fn unlimited(n: usize) -> Self {
        ActuatorLimits {
            n_joints: n,
            ..Default::default()
        }
    }

    /// True when nothing is limited: no torque limit, no slew limit, continuous torque, no
    /// delay, on every joint.
    pub fn is_unlimited(&self) -> bool {
        let n = self.n_joints.min(MAX_JOINTS);
        self.delay_cycles == 0
            && (0..n).all(|i| {
                self.torque_limit_nm[i] == f64::INFINITY
                    && self.slew_nm_per_cycle[i] == f64::INFINITY
                    && self.resolution_nm[i] == 0.0
            })
    }

    /// Checks every value: `n_joints` in 1..=MAX_JOINTS, torque limit and slew > 0 (∞
    /// allowed), resolution finite and ≥ 0, `delay_cycles` ≤ [`MAX_DELAY_CYCLES`].
    pub fn validate(&self) -> Result<(), ActuatorLimitsError> {
        let bad = |field: String, value: String, reason| ActuatorLimitsError {
            field,
            value,
            reason,
        };
        if self.n_joints == 0 || self.n_joints > MAX_JOINTS {
            return Err(bad(
                "n_joints".into(),
                self.n_joints.to_string(),
                "must be in 1..=7",
            ));
        }
        for i in 0..self.n_joints {
            let t = self.torque_limit_nm[i];
            if t.is_nan() || t <= 0.0 {
                return Err(bad(
                    format!("torque_limit_nm[{i}]"),
                    t.to_string(),
                    "must be > 0 (inf: no limit)",
                ));
            }
            let s = self.slew_nm_per_cycle[i];
            if s.is_nan() || s <= 0.0 {
                return Err(bad(
                    format!("slew_nm_per_cycle[{i}]"),
                    s.to_string(),
                    "must be > 0 (inf: no limit)",
                ));
            }
            let r = self.resolution_nm[i];
            if !(r.is_finite() && r >= 0.0) {
                return Err(bad(
                    format!("resolution_nm[{i}]"),
                    r.to_string(),
                    "must be a finite number >= 0 (0: continuous)",
                ));
            }
        }
        if self.delay_cycles > MAX_DELAY_CYCLES {
            return Err(bad(
                "delay_cycles".into(),
                self.delay_cycles.to_string(),
                "must be <= 16",
            ));
        }
        Ok(())
    }

    /// [`Self::validate`], and the description covers a robot of `n` joints (`n_joints` is
    /// `n`, or [`MAX_JOINTS`] for values given once for every joint).
    pub fn validate_for(&self, n: usize) -> Result<(), ActuatorLimitsError> {
        self.validate()?;
        if self.n_joints != n && self.n_joints != MAX_JOINTS {
            return Err(ActuatorLimitsError {
                field: "n_joints".into(),
                value: self.n_joints.to_string(),
                reason: "per-joint lists must have one value per robot joint",
            });
        }
        Ok(())
    }
}

/// One number for every joint, or one per joint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
enum PerJoint {
    All(f64),
    Each(Vec<f64>),
}

/// The file form of [`ActuatorLimits`] (every key optional).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct ActuatorLimitsFile {
    #[serde(default = "inf")]
    torque_limit_nm: PerJoint,
    #[serde(default = "inf")]
    slew_nm_per_cycle: PerJoint,
    #[serde(default = "zero")]
    resolution_nm: PerJoint,
    #[serde(default)]
    delay_cycles: u32,
}

fn inf() -> PerJoint {
    PerJoint::All(f64::INFINITY)
}

fn zero() -> PerJoint {
    PerJoint::All(0.0)
}

impl TryFrom<ActuatorLimitsFile> for ActuatorLimits {
    type Error = String;
    fn try_from(f: ActuatorLimitsFile) -> Result<Self, String> {
        let mut n = None;
        for (name, v) in [
            ("torque_limit_nm", &f.torque_limit_nm),
            ("slew_nm_per_cycle", &f.slew_nm_per_cycle),
            ("resolution_nm", &f.resolution_nm),
        ] {
            if let PerJoint::Each(list) = v {
                if list.is_empty() || list.len() > MAX_JOINTS {
                    return Err(format!("{name}: {} values, expected 1..=7", list.len()));
                }
                if n.is_some_and(|n| n != list.len()) {
                    return Err(format!(
                        "{name}: {} values, another list has {}",
                        list.len(),
                        n.unwrap_or(0)
                    ));
                }
                n = Some(list.len());
            }
        }
        // Entries past the lists keep the unlimited value.
        let fill = |v: &PerJoint, unused: f64| {
            let mut a = [unused; MAX_JOINTS];
            match v {
                PerJoint::All(x) => a.fill(*x),
                PerJoint::Each(list) => a[..list.len()].copy_from_slice(list),
            }
            a
        };
        Ok(ActuatorLimits {
            n_joints: n.unwrap_or(MAX_JOINTS),
            torque_limit_nm: fill(&f.torque_limit_nm, f64::INFINITY),
            slew_nm_per_cycle: fill(&f.slew_nm_per_cycle, f64::INFINITY),
            resolution_nm: fill(&f.resolution_nm, 0.0),
            delay_cycles: f.delay_cycles,
        })
    }
}

impl From<ActuatorLimits> for ActuatorLimitsFile {
    fn from(a: ActuatorLimits) -> Self {
        let n = a.n_joints.clamp(1, MAX_JOINTS);
        let one = |v: &[f64; MAX_JOINTS]| {
            if a.n_joints == MAX_JOINTS && v.iter().all(|x| x.to_bits() == v[0].to_bits()) {
                PerJoint::All(v[0])
            } else {
                PerJoint::Each(v[..n].to_vec())
            }
        };
        ActuatorLimitsFile {
            torque_limit_nm: one(&a.torque_limit_nm),
            slew_nm_per_cycle: one(&a.slew_nm_per_cycle),
            resolution_nm: one(&a.resolution_nm),
            delay_cycles: a.delay_cycles,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_empty_table_is_unlimited_and_round_trips_through_toml() {
        let sut: ActuatorLimits = toml::from_str("").unwrap();
        assert_eq!(sut, ActuatorLimits::default());
        assert!(sut.is_unlimited());
        let text = toml::to_string(&sut).unwrap();
        assert_eq!(toml::from_str::<ActuatorLimits>(&text).unwrap(), sut);
        let mut six = ActuatorLimits::unlimited(6);
        six.slew_nm_per_cycle[3] = 4.0;
        let text = toml::to_string(&six).unwrap();
        assert_eq!(toml::from_str::<ActuatorLimits>(&text).unwrap(), six);
    }

    #[test]
    fn lists_set_the_joint_count_and_must_agree() {
        let sut: ActuatorLimits =
            toml::from_str("torque_limit_nm = [1.0, 2.0]\nresolution_nm = [0.1, 0.2]").unwrap();
        assert_eq!(sut.n_joints, 2);
        assert_eq!(sut.resolution_nm[1], 0.2);
        assert_eq!(sut.slew_nm_per_cycle[0], f64::INFINITY);
        let err =
            toml::from_str::<ActuatorLimits>("torque_limit_nm = [1.0, 2.0]\nresolution_nm = [0.1]")
                .unwrap_err();
        assert!(err.to_string().contains("resolution_nm"), "{err}");
        assert!(toml::from_str::<ActuatorLimits>("slew = 1.0").is_err());
    }

    #[test]
    fn validate_names_the_bad_field_and_joint() {
        let mut sut = ActuatorLimits::unlimited(3);
        sut.slew_nm_per_cycle[2] = 0.0;
        let err = sut.validate().unwrap_err();
        assert_eq!(err.field, "slew_nm_per_cycle[2]");
        let mut sut = ActuatorLimits::unlimited(3);
        sut.resolution_nm[0] = -1.0;
        assert_eq!(sut.validate().unwrap_err().field, "resolution_nm[0]");
        let mut sut = ActuatorLimits::unlimited(3);
        sut.delay_cycles = 17;
        assert!(sut
            .validate()
            .unwrap_err()
            .to_string()
            .contains("delay_cycles = 17"));
        assert!(ActuatorLimits::unlimited(3).validate_for(6).is_err());
        ActuatorLimits::default().validate_for(6).unwrap();
    }
}
