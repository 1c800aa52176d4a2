//! [`PlantConfig`]: the `[plant]` table of a scenario file, with defaults and validation.
//! (Over 600 lines: a third is the validation of every key with its name and unit, a third the
//! tests.)
//!
//! Every key is spelled out with its unit. Unknown keys are refused (a typo must not silently
//! fall back to a default). [`PlantConfig::validate`] checks what can be checked without the
//! robot; [`PlantConfig::validate_for`] adds the checks that need its joint count.
//!
//! # Examples
//!
//! ```
//! use arm_plant::{Disturbance, PlantConfig};
//! let cfg: PlantConfig = toml::from_str(r#"
//!     substeps = 4
//!     mass_scale = 1.0
//!     payload = { mass_kg = 1.0, com_m = [0.0, 0.0, 0.05] }
//!     disturbance = [
//!         { kind = "sinusoid", amplitude_nm = 5.0, frequency_hz = 0.5, phase_rad = 1.0 },
//!         { kind = "none" },
//!     ]
//!     environment = { kind = "wrench", force_n = [0.0, 0.0, -10.0] }
//!     sensors = { encoder_resolution_rad = 1e-5, delay_one_cycle = true }
//!     initial = { offset_rad = 0.1 }
//! "#).unwrap();
//! cfg.validate().unwrap();
//! assert_eq!(cfg.hold_after, 3);
//! assert!(matches!(cfg.disturbance[1], Disturbance::None));
//! ```

use crate::JointVector;
use serde::{Deserialize, Serialize};

/// The `[plant]` table: how the simulated "true" robot differs from its description, what
/// disturbs it, what its sensors do, and the watchdog and start-up timing.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlantConfig {
    /// RK4 substeps per control period (1..=1000), default 2. In the paper scenario 2 substeps
    /// stay within 5 µrad of an 8-substep reference in the saturated approach and 5 nrad while
    /// tracking (`scenario/tests/paper.rs`); stiff contact (`spring_plane`) may want more.
    pub substeps: u32,
    /// RK4 substeps per control period where one step is as accurate as `substeps` (1..=
    /// `substeps`); default: `substeps` everywhere (a fixed step). Used while no commanded
    /// torque is saturated, no joint can reach a position limit within the period, and every
    /// joint with Coulomb friction keeps its direction and stays clear of the friction's
    /// smoothing band (|q̇| ≥ [`crate::plant::SMOOTH_BAND`] × `coulomb_smoothing`, at the start
    /// and as predicted for the end): there the friction's tanh is stiff and RK4 needs the
    /// finer step. In the paper scenario `smooth_substeps = 1` with `substeps = 2` integrates
    /// within the same bounds of the 8-substep reference.
    pub smooth_substeps: Option<u32>,
    /// An extra point mass at the flange (the true robot carries it, a nominal model may not).
    pub payload: Option<Payload>,
    /// Factor on every link mass of the true robot (> 0), default 1.
    pub mass_scale: f64,
    /// Factor on every link inertia tensor of the true robot (> 0), default 1.
    pub inertia_scale: f64,
    /// The disturbance d_s per joint: empty (none), or exactly one entry per joint.
    pub disturbance: Vec<Disturbance>,
    /// The environment torque τ_e model.
    pub environment: Environment,
    /// Sensor effects (quantization, noise, delay).
    pub sensors: SensorConfig,
    /// Watchdog: ticks without a valid command before the plant holds (latched), ≥ 1, default 3.
    pub hold_after: u32,
    /// The initial joint state.
    pub initial: InitialState,
    /// Lockstep: wall-clock grace for the first command, s (> 0), default 10.
    pub startup_timeout_s: f64,
    /// Lockstep: after the first command, wall-clock time without the answering command before
    /// the plant holds with `PeerLost`, s (> 0), default 1.
    pub peer_timeout_s: f64,
}

impl Default for PlantConfig {
    fn default() -> Self {
        PlantConfig {
            substeps: 2,
            smooth_substeps: None,
            payload: None,
            mass_scale: 1.0,
            inertia_scale: 1.0,
            disturbance: Vec::new(),
            environment: Environment::None,
            sensors: SensorConfig::default(),
            hold_after: 3,
            initial: InitialState::default(),
            startup_timeout_s: 10.0,
            peer_timeout_s: 1.0,
        }
    }
}

/// A point mass rigidly attached to the flange.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Payload {
    /// Mass, kg (≥ 0).
    pub mass_kg: f64,
    /// Its position in the flange (last link) frame, m.
    #[serde(default)]
    pub com_m: [f64; 3],
}

/// One joint's disturbance torque d_s,i (robot side: `M q̈ + … + d_s = τ + τ_e`, so a positive
/// d_s opposes a positive joint torque).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Disturbance {
    /// No disturbance.
    None,
    /// `d(t) = amplitude_nm · sin(2π · frequency_hz · t + phase_rad)`, N·m.
    Sinusoid {
        /// Amplitude, N·m.
        amplitude_nm: f64,
        /// Frequency, Hz (≥ 0).
        frequency_hz: f64,
        /// Phase at t = 0, rad.
        #[serde(default)]
        phase_rad: f64,
    },
    /// `d(t) = 0` for `t < at_s`, `magnitude_nm` from then on.
    Step {
        /// Switching time, s (≥ 0).
        at_s: f64,
        /// Value after the step, N·m.
        magnitude_nm: f64,
    },
    /// Seeded band-limited Gaussian noise: white noise through a first-order low-pass of
    /// cut-off `bandwidth_hz`, scaled to a stationary standard deviation `std_dev_nm`. It is
    /// drawn once per control period (held over the substeps):
    /// `d_{k+1} = a d_k + √(1 − a²) σ w_k`, `a = exp(−2π f_c Δt)`, `w_k ~ N(0, 1)`, `d_0 ~ N(0, σ²)`.
    Noise {
        /// Stationary standard deviation σ, N·m (≥ 0).
        std_dev_nm: f64,
        /// Cut-off frequency f_c, Hz (> 0).
        bandwidth_hz: f64,
        /// Seed of this joint's generator.
        #[serde(default)]
        seed: u64,
    },
}

impl Disturbance {
    /// The paper scenario's disturbance: `d_s,i(t) = A_i sin(π t + i)`, i = 1..6,
    /// A = (5, 5, 3, 1, 1, 0.5) N·m (frequency 0.5 Hz, phase i rad). For fewer joints the first
    /// `n` entries; a seventh joint gets none.
    pub fn paper(n_joints: usize) -> Vec<Disturbance> {
        const A: [f64; 6] = [5.0, 5.0, 3.0, 1.0, 1.0, 0.5];
        (0..n_joints)
            .map(|j| match A.get(j) {
                Some(&a) => Disturbance::Sinusoid {
                    amplitude_nm: a,
                    frequency_hz: 0.5,
                    phase_rad: (j + 1) as f64,
                },
                None => Disturbance::None,
            })
            .collect()
    }
}

/// The environment torque τ_e acting on the joints (reported in `JointState::tau_env`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Environment {
    /// No environment contact: τ_e = 0.
    #[default]
    None,
    /// A constant wrench w = [f; m] on the tool point, base-frame axes: τ_e = Jᵀ(q) w.
    Wrench {
        /// Force, N.
        #[serde(default)]
        force_n: [f64; 3],
        /// Moment, N·m.
        #[serde(default)]
        torque_nm: [f64; 3],
    },
    /// A spring-damper plane: the plane through `point_m` with normal `normal` (pointing into
    /// free space, normalised on use). With the tool point p, penetration
    /// δ = (point − p)·n̂; for δ > 0 the plane pushes with f = max(0, k δ − c ṗ·n̂) n̂ and
    /// τ_e = J_vᵀ(q) f; otherwise τ_e = 0.
    PlaneContact {
        /// A point of the plane, base frame, m.
        point_m: [f64; 3],
        /// The plane normal (into free space), base frame, any length > 0.
        normal: [f64; 3],
        /// Stiffness k, N/m (≥ 0).
        stiffness_n_per_m: f64,
        /// Damping c, N·s/m (≥ 0), only while penetrating.
        #[serde(default)]
        damping_n_s_per_m: f64,
    },
}

/// What the joint sensors do to the true state before it is published.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorConfig {
    /// Encoder quantization step of the position, rad (0 = ideal): q_m = step · round(q / step).
    pub encoder_resolution_rad: f64,
    /// Standard deviation of Gaussian position noise, rad (≥ 0).
    pub position_noise_rad: f64,
    /// Standard deviation of Gaussian velocity noise, rad/s (≥ 0).
    pub velocity_noise_rad_s: f64,
    /// Seed of the sensor noise generator.
    pub seed: u64,
    /// Publish the measurement of the previous tick (a one-cycle sensor delay).
    pub delay_one_cycle: bool,
}

impl Default for SensorConfig {
    fn default() -> Self {
        SensorConfig {
            encoder_resolution_rad: 0.0,
            position_noise_rad: 0.0,
            velocity_noise_rad_s: 0.0,
            seed: 0,
            delay_one_cycle: false,
        }
    }
}

/// The initial joint position: `base + offset`, at rest.
///
/// The base is, in order of precedence: the process's `--q0` argument (the supervisor passes the
/// task's first node there), `q_rad`, or all zeros. `offset_rad` is added to it, so
/// `initial = { offset_rad = 0.1 }` with `--q0 <first node>` starts 0.1 rad off the path. A
/// supervisor that resolves the offset itself must write the sum into `q_rad` and drop
/// `offset_rad`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct InitialState {
    /// Base joint positions, rad (one per joint).
    pub q_rad: Option<Vec<f64>>,
    /// Offset added to the base, rad: one value for every joint, or one per joint.
    pub offset_rad: Option<JointOffset>,
}

/// An offset for every joint alike, or per joint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum JointOffset {
    /// The same offset on every joint, rad.
    All(f64),
    /// One offset per joint, rad.
    PerJoint(Vec<f64>),
}

/// Why a plant configuration (or the initial state) was refused. Names the key and the value.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum PlantConfigError {
    /// A value is out of range or not finite.
    #[error("plant.{field} = {value}: {reason}")]
    Invalid {
        /// The key, e.g. `substeps` or `disturbance[2].bandwidth_hz`.
        field: String,
        /// The offending value as written.
        value: String,
        /// What is expected.
        reason: String,
    },
    /// A per-joint list has the wrong length.
    #[error("plant.{field} has {got} entries, the robot has {expected} joints")]
    WrongLength {
        /// The key.
        field: String,
        /// The robot's joint count.
        expected: usize,
        /// The list's length.
        got: usize,
    },
    /// The initial position needs a base (the task's first node) that was not given.
    #[error("plant.initial.offset_rad needs a base position: pass --q0 (the task's first node) or set plant.initial.q_rad")]
    MissingBase,
    /// The initial position is outside a joint's limits.
    #[error("initial position of joint {joint} = {q_rad} rad is outside its limits [{q_min}, {q_max}] rad")]
    InitialOutsideLimits {
        /// 1-based joint number.
        joint: usize,
        /// The position, rad.
        q_rad: f64,
        /// Lower limit, rad.
        q_min: f64,
        /// Upper limit, rad.
        q_max: f64,
    },
}

fn invalid(
    field: impl Into<String>,
    value: impl std::fmt::Display,
    reason: &str,
) -> PlantConfigError {
    PlantConfigError::Invalid {
        field: field.into(),
        value: value.to_string(),
        reason: reason.to_string(),
    }
}

fn finite(field: &str, v: f64) -> Result<(), PlantConfigError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(invalid(field, v, "expected a finite number"))
    }
}

fn non_negative(field: &str, v: f64) -> Result<(), PlantConfigError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(invalid(field, v, "expected a finite number ≥ 0"))
    }
}

fn positive(field: &str, v: f64) -> Result<(), PlantConfigError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(invalid(field, v, "expected a finite number > 0"))
    }
}

impl PlantConfig {
    /// Checks every value that does not depend on the robot.
    pub fn validate(&self) -> Result<(), PlantConfigError> {
        if !(1..=1000).contains(&self.substeps) {
            return Err(invalid("substeps", self.substeps, "expected 1..=1000"));
        }
        if let Some(smooth) = self.smooth_substeps {
            if !(1..=self.substeps).contains(&smooth) {
                return Err(invalid(
                    "smooth_substeps",
                    smooth,
                    &format!("expected 1..={} (substeps)", self.substeps),
                ));
            }
        }
        if let Some(p) = &self.payload {
            non_negative("payload.mass_kg", p.mass_kg)?;
            for (i, c) in p.com_m.iter().enumerate() {
                finite(&format!("payload.com_m[{i}]"), *c)?;
            }
        }
        positive("mass_scale", self.mass_scale)?;
        positive("inertia_scale", self.inertia_scale)?;
        for (j, d) in self.disturbance.iter().enumerate() {
            let f = |k: &str| format!("disturbance[{j}].{k}");
            match *d {
                Disturbance::None => {}
                Disturbance::Sinusoid {
                    amplitude_nm,
                    frequency_hz,
                    phase_rad,
                } => {
                    finite(&f("amplitude_nm"), amplitude_nm)?;
                    non_negative(&f("frequency_hz"), frequency_hz)?;
                    finite(&f("phase_rad"), phase_rad)?;
                }
                Disturbance::Step { at_s, magnitude_nm } => {
                    non_negative(&f("at_s"), at_s)?;
                    finite(&f("magnitude_nm"), magnitude_nm)?;
                }
                Disturbance::Noise {
                    std_dev_nm,
                    bandwidth_hz,
                    ..
                } => {
                    non_negative(&f("std_dev_nm"), std_dev_nm)?;
                    positive(&f("bandwidth_hz"), bandwidth_hz)?;
                }
            }
        }
        match self.environment {
            Environment::None => {}
            Environment::Wrench { force_n, torque_nm } => {
                for i in 0..3 {
                    finite(&format!("environment.force_n[{i}]"), force_n[i])?;
                    finite(&format!("environment.torque_nm[{i}]"), torque_nm[i])?;
                }
            }
            Environment::PlaneContact {
                point_m,
                normal,
                stiffness_n_per_m,
                damping_n_s_per_m,
            } => {
                for i in 0..3 {
                    finite(&format!("environment.point_m[{i}]"), point_m[i])?;
                    finite(&format!("environment.normal[{i}]"), normal[i])?;
                }
                let norm = normal.iter().map(|x| x * x).sum::<f64>().sqrt();
                if norm <= 1e-12 {
                    return Err(invalid(
                        "environment.normal",
                        format!("{normal:?}"),
                        "expected a non-zero vector",
                    ));
                }
                non_negative("environment.stiffness_n_per_m", stiffness_n_per_m)?;
                non_negative("environment.damping_n_s_per_m", damping_n_s_per_m)?;
            }
        }
        let s = &self.sensors;
        non_negative("sensors.encoder_resolution_rad", s.encoder_resolution_rad)?;
        non_negative("sensors.position_noise_rad", s.position_noise_rad)?;
        non_negative("sensors.velocity_noise_rad_s", s.velocity_noise_rad_s)?;
        // The loop core reuses a command for `hold_after − 1` ticks; its bound is the core's.
        let max = arm_loop::settings::MAX_WATCHDOG_CYCLES + 1;
        if self.hold_after == 0 || self.hold_after > max {
            return Err(invalid(
                "hold_after",
                self.hold_after,
                &format!("expected 1 to {max} ticks"),
            ));
        }
        if let Some(q) = &self.initial.q_rad {
            for (i, v) in q.iter().enumerate() {
                finite(&format!("initial.q_rad[{i}]"), *v)?;
            }
        }
        match &self.initial.offset_rad {
            None => {}
            Some(JointOffset::All(v)) => finite("initial.offset_rad", *v)?,
            Some(JointOffset::PerJoint(v)) => {
                for (i, x) in v.iter().enumerate() {
                    finite(&format!("initial.offset_rad[{i}]"), *x)?;
                }
            }
        }
        positive("startup_timeout_s", self.startup_timeout_s)?;
        positive("peer_timeout_s", self.peer_timeout_s)?;
        Ok(())
    }

    /// [`Self::validate`] plus the per-joint list lengths for a robot of `n_joints` joints.
    pub fn validate_for(&self, n_joints: usize) -> Result<(), PlantConfigError> {
        self.validate()?;
        let len = |field: &str, got: usize| {
            if got == n_joints {
                Ok(())
            } else {
                Err(PlantConfigError::WrongLength {
                    field: field.to_string(),
                    expected: n_joints,
                    got,
                })
            }
        };
        if !self.disturbance.is_empty() {
            len("disturbance", self.disturbance.len())?;
        }
        if let Some(q) = &self.initial.q_rad {
            len("initial.q_rad", q.len())?;
        }
        if let Some(JointOffset::PerJoint(v)) = &self.initial.offset_rad {
            len("initial.offset_rad", v.len())?;
        }
        Ok(())
    }
}

impl InitialState {
    /// The initial position for `n_joints` joints: `base + offset` (see the type's doc).
    /// `base` overrides `q_rad` (it is the process's `--q0`).
    pub fn resolve(
        &self,
        n_joints: usize,
        base: Option<&[f64]>,
    ) -> Result<JointVector, PlantConfigError> {
        let mut q = JointVector::zeros();
        let base = match (base, &self.q_rad) {
            (Some(b), _) => Some((b, "--q0")),
            (None, Some(b)) => Some((b.as_slice(), "initial.q_rad")),
            (None, None) => None,
        };
        match base {
            Some((b, field)) => {
                if b.len() != n_joints {
                    return Err(PlantConfigError::WrongLength {
                        field: field.to_string(),
                        expected: n_joints,
                        got: b.len(),
                    });
                }
                for (j, v) in b.iter().enumerate() {
                    finite(&format!("{field}[{j}]"), *v)?;
                    q[j] = *v;
                }
            }
            None if self.offset_rad.is_some() => return Err(PlantConfigError::MissingBase),
            None => {}
        }
        match &self.offset_rad {
            None => {}
            Some(JointOffset::All(v)) => {
                for j in 0..n_joints {
                    q[j] += v;
                }
            }
            Some(JointOffset::PerJoint(v)) => {
                if v.len() != n_joints {
                    return Err(PlantConfigError::WrongLength {
                        field: "initial.offset_rad".into(),
                        expected: n_joints,
                        got: v.len(),
                    });
                }
                for j in 0..n_joints {
                    q[j] += v[j];
                }
            }
        }
        Ok(q)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_the_documented_ones() {
        let sut = PlantConfig::default();
        assert_eq!(sut.substeps, 2);
        assert_eq!(sut.hold_after, 3);
        assert_eq!(sut.startup_timeout_s, 10.0);
        assert!(sut.validate().is_ok());
        let parsed: PlantConfig = toml::from_str("").unwrap();
        assert_eq!(parsed, sut);
    }

    #[test]
    fn unknown_keys_are_refused_at_every_level() {
        assert!(toml::from_str::<PlantConfig>("substep = 4").is_err());
        assert!(toml::from_str::<PlantConfig>("sensors = { seeed = 1 }").is_err());
        let err = toml::from_str::<PlantConfig>(
            "disturbance = [{ kind = \"sinusoid\", amplitude_nm = 1.0, frequency_hz = 1.0, phase = 0.0 }]",
        )
        .unwrap_err();
        assert!(err.to_string().contains("phase"), "{err}");
        assert!(toml::from_str::<PlantConfig>(
            "environment = { kind = \"wrench\", force = [0.0, 0.0, 1.0] }"
        )
        .is_err());
        assert!(toml::from_str::<PlantConfig>("disturbance = [{ kind = \"ramp\" }]").is_err());
    }

    #[test]
    fn validation_errors_name_the_field_and_value() {
        let mut sut = PlantConfig {
            substeps: 0,
            ..Default::default()
        };
        assert!(sut
            .validate()
            .unwrap_err()
            .to_string()
            .contains("substeps = 0"));
        sut.substeps = 4;
        sut.disturbance = vec![
            Disturbance::None,
            Disturbance::Noise {
                std_dev_nm: 1.0,
                bandwidth_hz: -2.0,
                seed: 0,
            },
        ];
        let msg = sut.validate().unwrap_err().to_string();
        assert!(msg.contains("disturbance[1].bandwidth_hz = -2"), "{msg}");
        sut.disturbance = Disturbance::paper(6);
        assert!(sut.validate().is_ok());
        let msg = sut.validate_for(3).unwrap_err().to_string();
        assert!(msg.contains("disturbance has 6 entries"), "{msg}");
        sut.environment = Environment::PlaneContact {
            point_m: [0.0; 3],
            normal: [0.0; 3],
            stiffness_n_per_m: 1e4,
            damping_n_s_per_m: 0.0,
        };
        assert!(sut
            .validate()
            .unwrap_err()
            .to_string()
            .contains("environment.normal"));
    }

    #[test]
    fn initial_state_is_base_plus_offset() {
        let sut = InitialState {
            q_rad: Some(vec![0.1, 0.2]),
            offset_rad: Some(JointOffset::All(0.5)),
        };
        let q = sut.resolve(2, None).unwrap();
        assert_eq!((q[0], q[1], q[2]), (0.6, 0.7, 0.0));
        let q = sut.resolve(2, Some(&[1.0, 1.0])).unwrap();
        assert_eq!((q[0], q[1]), (1.5, 1.5));
        let only_offset = InitialState {
            q_rad: None,
            offset_rad: Some(JointOffset::PerJoint(vec![0.1, 0.2])),
        };
        assert_eq!(
            only_offset.resolve(2, None),
            Err(PlantConfigError::MissingBase)
        );
        let q = only_offset.resolve(2, Some(&[0.0, 0.0])).unwrap();
        assert_eq!((q[0], q[1]), (0.1, 0.2));
        assert!(matches!(
            only_offset.resolve(3, Some(&[0.0, 0.0, 0.0])),
            Err(PlantConfigError::WrongLength { .. })
        ));
    }

    #[test]
    fn paper_disturbance_is_a_sin_pi_t_plus_i() {
        let d = Disturbance::paper(6);
        assert_eq!(
            d[3],
            Disturbance::Sinusoid {
                amplitude_nm: 1.0,
                frequency_hz: 0.5,
                phase_rad: 4.0
            }
        );
        assert_eq!(Disturbance::paper(7)[6], Disturbance::None);
    }

    #[test]
    fn a_hold_after_past_the_loop_cores_bound_is_refused_naming_the_field() {
        let cfg: PlantConfig = toml::from_str("hold_after = 5000").unwrap();
        let err = cfg.validate_for(6).unwrap_err().to_string();
        assert!(err.contains("hold_after") && err.contains("1001"), "{err}");
        let ok: PlantConfig = toml::from_str("hold_after = 1001").unwrap();
        assert!(ok.validate_for(6).is_ok());
    }
}
