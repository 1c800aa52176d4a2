//! [`ControllerConfig`]: the `[controller]` table of a scenario file, with defaults, validation
//! and `key=value` overrides from the command line.
//!
//! Every field has a default, so an empty `[controller]` table (or none) is the documented
//! default controller: the paper's `rbf` law with Λ = 40 s⁻¹, K_v,i = 500 s⁻¹ · M̂_ii, centres on
//! the planned trajectory, a boundary layer φ = 0.05 rad/s and per-joint adaptation gains.
//!
//! # Examples
//!
//! ```
//! use arm_controller::ControllerConfig;
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let mut cfg: ControllerConfig = toml::from_str("law = \"pd\"\nlambda = 20.0\n")?;
//! cfg.set("robust.phi", "0.1")?;
//! cfg.validate()?;
//! assert_eq!(cfg.law, arm_interfaces::ControlLaw::Pd);
//! # Ok(()) }
//! ```

use arm_interfaces::{ActuatorLimits, ControlLaw};
use serde::{Deserialize, Serialize};

mod extensions;
pub use extensions::{ActuatorWord, DelaySetting, PidConfig};

/// A gain given once for every joint or per joint (`lambda = 40.0` or `lambda = [40, 40, 30]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum JointGains {
    /// The same value on every joint.
    Scalar(f64),
    /// One value per joint (base to tip); a shorter list repeats its last value.
    PerJoint(Vec<f64>),
}

impl JointGains {
    /// The value for joint `i` (0-based).
    pub fn get(&self, i: usize) -> f64 {
        match self {
            JointGains::Scalar(v) => *v,
            JointGains::PerJoint(v) => v.get(i).or(v.last()).copied().unwrap_or(f64::NAN),
        }
    }

    fn check(&self, field: &str, positive: bool) -> Result<(), ControllerConfigError> {
        let values: &[f64] = match self {
            JointGains::Scalar(v) => std::slice::from_ref(v),
            JointGains::PerJoint(v) => v,
        };
        if values.is_empty() {
            return Err(ControllerConfigError::invalid(
                field,
                "[]",
                "needs at least one value",
            ));
        }
        for v in values {
            check_value(field, *v, positive)?;
        }
        Ok(())
    }
}

/// How the derivative gain K_v is chosen per joint.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum GainScaling {
    /// K_v,i = `omega_v` · M̂_ii, with M̂_ii the mean diagonal of the nominal mass matrix along
    /// the planned path (at the first measured position before a trajectory is known).
    Inertia,
    /// K_v,i = `kv` (N·m·s/rad), as given.
    Fixed,
}

/// The shape of the boundary layer that replaces sgn(r) in the robust term.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum BoundaryLayer {
    /// sat(r/φ): linear inside |r| < φ, ±1 outside.
    Sat,
    /// tanh(r/φ).
    Tanh,
}

/// Where the RBF centres are placed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CentrePlacement {
    /// On the planned trajectory: the scaled [0, 0, q_d, q̇_d, q̈_d] every `centre_spacing_s`
    /// (placed again whenever a new trajectory is taken; Ŵ restarts at zero then). Falls back
    /// to `grid` until a trajectory is known.
    Trajectory,
    /// `grid_nodes` centres evenly spread on the diagonal of [−1, 1]^(5n) in scaled units.
    Grid,
}

/// How the adaptation gain is spread over the joints.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum AdaptationScaling {
    /// Column i of Ŵ adapts with `gamma` · M̂_ii (an extension of the paper: the light wrist
    /// joints no longer cap the rate of the heavy base joints).
    Inertia,
    /// The paper's form: one scalar F = `gamma` for every joint.
    Uniform,
}

/// What happens to Ŵ while the plant holds or reports a fault.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FaultPolicy {
    /// Ŵ is frozen while the fault lasts; adaptation resumes when it clears.
    Freeze,
    /// Ŵ keeps adapting as if nothing happened.
    Keep,
    /// Ŵ is reset to zero when the fault begins and stays zero until it clears.
    Reset,
}

/// Which environment torque τ_e the law subtracts (eq. 26).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TauEnvSource {
    /// The measured τ_e of each JointState (eq. 26 as printed).
    Measured,
    /// The RBF estimate Ŵ_eᵀ H_e(x_e) (eqs. 8–11 in their implementable form), trained online
    /// on the measured τ_e.
    Estimator,
    /// τ_e is ignored.
    None,
}

/// The robust term v = −(ε_n + b_d) · sat(r/φ) (eq. 28 with the boundary layer).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RobustConfig {
    /// Bound ε_n of the network's approximation error, N·m.
    pub epsilon_n: JointGains,
    /// Bound b_d of the disturbance, N·m.
    pub b_d: JointGains,
    /// Boundary-layer width φ, rad/s (0 gives the paper's sgn).
    pub phi: f64,
    /// Shape of the boundary layer.
    pub boundary: BoundaryLayer,
    /// With φ > 0, widen joint i's layer to at least 2 (ε_n + b_d)_i / K_v,i, so that inside it
    /// the robust term is never steeper than K_v / 2 (a steeper layer adds as much loop gain as
    /// K_v itself and, at 1 kHz, makes a light joint chatter). φ = 0 is the paper's sgn
    /// regardless.
    pub limit_slope: bool,
}

impl Default for RobustConfig {
    fn default() -> Self {
        RobustConfig {
            epsilon_n: JointGains::Scalar(0.5),
            b_d: JointGains::Scalar(1.0),
            phi: 0.05,
            boundary: BoundaryLayer::Sat,
            limit_slope: true,
        }
    }
}

/// Expected range of each network input, used to scale it before the Gaussian. 0 means
/// "automatic": the largest |value| along the planned trajectory (floors: 0.5 rad, 0.5 rad/s,
/// 1 rad/s²).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct InputScale {
    /// Scale of the error e, rad.
    pub e: f64,
    /// Scale of the error rate ė, rad/s.
    pub ed: f64,
    /// Scale of q_d, rad (0: automatic).
    pub q: f64,
    /// Scale of q̇_d, rad/s (0: automatic).
    pub qd: f64,
    /// Scale of q̈_d, rad/s² (0: automatic).
    pub qdd: f64,
}

impl Default for InputScale {
    fn default() -> Self {
        InputScale {
            e: 0.05,
            ed: 0.5,
            q: 0.0,
            qd: 0.0,
            qdd: 0.0,
        }
    }
}

/// The RBF network and its adaptive law (eq. 27).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RbfConfig {
    /// Where the centres go.
    pub centres: CentrePlacement,
    /// Time between two centres on the trajectory, s.
    pub centre_spacing_s: f64,
    /// Number of centres of the generic grid.
    pub grid_nodes: usize,
    /// Upper bound on the number of nodes (the trajectory placement spreads its centres wider
    /// if it would need more), also the preallocated capacity.
    pub max_nodes: usize,
    /// Gaussian width σ in scaled units.
    pub sigma: f64,
    /// Input scaling.
    pub scale: InputScale,
    /// Adaptation gain F (a scalar times the identity), N·m per (rad/s)·s; with
    /// `adaptation = "inertia"` it is multiplied by M̂_ii (kg·m²) per joint.
    pub gamma: f64,
    /// How `gamma` is spread over the joints.
    pub adaptation: AdaptationScaling,
    /// Leakage K of eq. 27 (−K F ‖r‖ Ŵ), integrated exactly as a decay, s/rad.
    pub leakage: f64,
    /// Bound on the Frobenius norm ‖Ŵ‖, N·m (Ŵ is scaled back onto it).
    pub weight_bound: f64,
    /// What happens to Ŵ on a fault.
    pub on_fault: FaultPolicy,
}

impl Default for RbfConfig {
    fn default() -> Self {
        RbfConfig {
            centres: CentrePlacement::Trajectory,
            centre_spacing_s: 0.5,
            grid_nodes: 7,
            max_nodes: 64,
            sigma: 1.5,
            scale: InputScale::default(),
            gamma: 20000.0,
            adaptation: AdaptationScaling::Inertia,
            leakage: 0.01,
            weight_bound: 2000.0,
            on_fault: FaultPolicy::Freeze,
        }
    }
}

/// The nominal model the controller holds: the scenario's robot scaled, without its payload.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NominalConfig {
    /// Factor on every link mass (the paper scenario uses 0.8).
    pub mass_scale: f64,
    /// Factor on every link inertia tensor (the paper scenario uses 0.8).
    pub inertia_scale: f64,
    /// Include the robot's friction model in the nominal model (computed torque).
    pub friction: bool,
}

impl Default for NominalConfig {
    fn default() -> Self {
        NominalConfig {
            mass_scale: 1.0,
            inertia_scale: 1.0,
            friction: true,
        }
    }
}

/// Torque saturation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SaturationConfig {
    /// Per-joint |τ| limits, N·m; empty: the robot's `tau_max`.
    pub torque_limits: Vec<f64>,
    /// Stop the adaptation of a joint whose torque is saturated in the direction it would push.
    pub anti_windup: bool,
}

impl Default for SaturationConfig {
    fn default() -> Self {
        SaturationConfig {
            torque_limits: Vec::new(),
            anti_windup: true,
        }
    }
}

/// The environment torque τ_e and its optional estimator (eqs. 8–11).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TauEnvConfig {
    /// Which τ_e the law subtracts.
    pub source: TauEnvSource,
    /// Estimator nodes (a grid on x_e = [q, q̇, q̈_d] scaled).
    pub nodes: usize,
    /// Estimator Gaussian width, scaled units.
    pub sigma: f64,
    /// Estimator learning rate K_e F_e, 1/s.
    pub gain: f64,
}

impl Default for TauEnvConfig {
    fn default() -> Self {
        TauEnvConfig {
            source: TauEnvSource::Measured,
            nodes: 9,
            sigma: 1.0,
            gain: 50.0,
        }
    }
}

/// The `[controller]` table of a scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerConfig {
    /// The control law (`rbf`, `rbf-no-robust`, `computed-torque`, `pd-gravity`, `pd`, `pid`).
    #[serde(with = "law_name")]
    pub law: ControlLaw,
    /// Λ of r = ė + Λe, s⁻¹ (positive, per joint or one value).
    pub lambda: JointGains,
    /// How K_v is chosen.
    pub gain_scaling: GainScaling,
    /// ω_v of K_v,i = ω_v · M̂_ii, s⁻¹ (with `gain_scaling = "inertia"`).
    pub omega_v: f64,
    /// K_v, N·m·s/rad (with `gain_scaling = "fixed"`).
    pub kv: JointGains,
    /// The robust term.
    pub robust: RobustConfig,
    /// The RBF network.
    pub rbf: RbfConfig,
    /// The nominal model.
    pub nominal: NominalConfig,
    /// Torque saturation.
    pub saturation: SaturationConfig,
    /// Environment torque.
    pub tau_env: TauEnvConfig,
    /// The process stops commanding when no state arrived for this long (wall clock), ms.
    pub stale_after_ms: f64,
    /// The `pid` law.
    pub pid: PidConfig,
    /// What the drives can do (torque limit, slew per cycle, torque step, delay): the
    /// controller shapes its τ within it. The supervisor may hand the path's description
    /// here; the default limits nothing. Torque limits combine with `saturation` (the
    /// smaller applies).
    pub actuator: ActuatorLimits,
    /// Cycles of command delay to compensate by prediction: `"actuator"` (default: the
    /// actuator description's `delay_cycles`, 0 = off) or a number.
    pub delay_cycles: DelaySetting,
    /// Gain g of the delay predictor's model-error correction (0 = off, at most 1): the
    /// acceleration bias integrates g × the velocity innovation per cycle (time constant T/g).
    pub delay_correction: f64,
    /// Hedge the law's setpoint by what the actuator's slew limit withheld (on paths with a
    /// slew limit; see `controller::hedge`). `false` only to measure what it does.
    pub slew_hedge: bool,
    /// The hedge's return rate as a multiple of Λ (ω_i = rate · Λ_i; 0 < rate ≤ 10). 0.7 was
    /// measured best on the emulated cabinet's simulator: faster returns re-excite the
    /// saturation, slower ones lengthen the approach (docs/architecture.md).
    pub slew_hedge_rate: f64,
}

impl Default for ControllerConfig {
    fn default() -> Self {
        ControllerConfig {
            law: ControlLaw::Rbf,
            lambda: JointGains::Scalar(40.0),
            gain_scaling: GainScaling::Inertia,
            omega_v: 500.0,
            kv: JointGains::Scalar(100.0),
            robust: RobustConfig::default(),
            rbf: RbfConfig::default(),
            nominal: NominalConfig::default(),
            saturation: SaturationConfig::default(),
            tau_env: TauEnvConfig::default(),
            stale_after_ms: 50.0,
            pid: PidConfig::default(),
            actuator: ActuatorLimits::default(),
            delay_cycles: DelaySetting::Actuator(ActuatorWord::Actuator),
            delay_correction: 0.1,
            slew_hedge: true,
            slew_hedge_rate: 0.7,
        }
    }
}

/// Why a controller configuration was refused. Every variant names the field.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ControllerConfigError {
    /// A value is out of its range.
    #[error("controller.{field} = {value}: {reason}")]
    Invalid {
        /// Dotted field name inside `[controller]`.
        field: String,
        /// The offending value, as written.
        value: String,
        /// What is required.
        reason: String,
    },
    /// The TOML does not parse or has an unknown key.
    #[error("[controller]: {0}")]
    Syntax(String),
    /// A `--set key=value` override does not apply.
    #[error("--set {key}={value}: {reason}")]
    Override {
        /// The dotted key.
        key: String,
        /// The value.
        value: String,
        /// Why it does not apply.
        reason: String,
    },
}

impl ControllerConfigError {
    fn invalid(field: &str, value: impl ToString, reason: &str) -> Self {
        ControllerConfigError::Invalid {
            field: field.to_string(),
            value: value.to_string(),
            reason: reason.to_string(),
        }
    }
}

/// Largest magnitude of any `[controller]` number: past it a value is a typo (no gain, bound
/// or limit of an arm comes near).
const MAX_VALUE: f64 = 1e12;

fn check_value(field: &str, v: f64, positive: bool) -> Result<(), ControllerConfigError> {
    if !v.is_finite() {
        return Err(ControllerConfigError::invalid(
            field,
            v,
            "must be a finite number",
        ));
    }
    if v.abs() > MAX_VALUE {
        return Err(ControllerConfigError::invalid(
            field,
            v,
            "is absurdly large: must be at most 1e12",
        ));
    }
    if positive && v <= 0.0 {
        return Err(ControllerConfigError::invalid(field, v, "must be > 0"));
    }
    if !positive && v < 0.0 {
        return Err(ControllerConfigError::invalid(field, v, "must be >= 0"));
    }
    Ok(())
}

impl ControllerConfig {
    /// Parses a `[controller]` table given as TOML text.
    pub fn from_toml_str(text: &str) -> Result<Self, ControllerConfigError> {
        toml::from_str(text).map_err(|e| ControllerConfigError::Syntax(e.to_string()))
    }

    /// Checks every value; the error names the field and quotes the value.
    pub fn validate(&self) -> Result<(), ControllerConfigError> {
        if self.law == ControlLaw::None {
            return Err(ControllerConfigError::invalid(
                "law",
                "none",
                "choose rbf, rbf-no-robust, computed-torque, pd-gravity, pd or pid",
            ));
        }
        self.lambda.check("lambda", true)?;
        check_value("omega_v", self.omega_v, true)?;
        self.kv.check("kv", true)?;
        self.robust.epsilon_n.check("robust.epsilon_n", false)?;
        self.robust.b_d.check("robust.b_d", false)?;
        check_value("robust.phi", self.robust.phi, false)?;
        let r = &self.rbf;
        check_value("rbf.centre_spacing_s", r.centre_spacing_s, true)?;
        if r.grid_nodes == 0 {
            return Err(ControllerConfigError::invalid(
                "rbf.grid_nodes",
                0,
                "must be >= 1",
            ));
        }
        if r.max_nodes < r.grid_nodes.max(2) || r.max_nodes > 4096 {
            return Err(ControllerConfigError::invalid(
                "rbf.max_nodes",
                r.max_nodes,
                "must be in max(2, grid_nodes)..=4096",
            ));
        }
        check_value("rbf.sigma", r.sigma, true)?;
        check_value("rbf.scale.e", r.scale.e, true)?;
        check_value("rbf.scale.ed", r.scale.ed, true)?;
        check_value("rbf.scale.q", r.scale.q, false)?;
        check_value("rbf.scale.qd", r.scale.qd, false)?;
        check_value("rbf.scale.qdd", r.scale.qdd, false)?;
        check_value("rbf.gamma", r.gamma, false)?;
        check_value("rbf.leakage", r.leakage, false)?;
        check_value("rbf.weight_bound", r.weight_bound, true)?;
        check_value("nominal.mass_scale", self.nominal.mass_scale, true)?;
        check_value("nominal.inertia_scale", self.nominal.inertia_scale, true)?;
        for (i, t) in self.saturation.torque_limits.iter().enumerate() {
            check_value(&format!("saturation.torque_limits[{i}]"), *t, true)?;
        }
        if self.tau_env.nodes == 0 {
            return Err(ControllerConfigError::invalid(
                "tau_env.nodes",
                0,
                "must be >= 1",
            ));
        }
        check_value("tau_env.sigma", self.tau_env.sigma, true)?;
        check_value("tau_env.gain", self.tau_env.gain, false)?;
        check_value("stale_after_ms", self.stale_after_ms, true)?;
        check_value("pid.ki_factor", self.pid.ki_factor, false)?;
        self.actuator.validate().map_err(|e| {
            ControllerConfigError::invalid(&format!("actuator.{}", e.field), e.value, e.reason)
        })?;
        check_value("delay_correction", self.delay_correction, false)?;
        check_value("slew_hedge_rate", self.slew_hedge_rate, true)?;
        if self.slew_hedge_rate > 10.0 {
            return Err(ControllerConfigError::invalid(
                "slew_hedge_rate",
                self.slew_hedge_rate,
                "must be in (0, 10]",
            ));
        }
        if self.delay_correction > 1.0 {
            return Err(ControllerConfigError::invalid(
                "delay_correction",
                self.delay_correction,
                "must be <= 1",
            ));
        }
        let d = self.delay_cycles.cycles(&self.actuator);
        if d > arm_interfaces::actuator::MAX_DELAY_CYCLES {
            return Err(ControllerConfigError::invalid(
                "delay_cycles",
                d,
                "must be <= 16",
            ));
        }
        Ok(())
    }

    /// Applies one `key=value` override (dotted key inside `[controller]`, value as TOML, a bare
    /// word taken as a string): `robust.phi=0.1`, `law=pd`, `lambda=[40,40,30]`.
    pub fn set(&mut self, key: &str, value: &str) -> Result<(), ControllerConfigError> {
        let err = |reason: String| ControllerConfigError::Override {
            key: key.to_string(),
            value: value.to_string(),
            reason,
        };
        let parsed: toml::Value = toml::from_str::<toml::Table>(&format!("v = {value}"))
            .ok()
            .and_then(|mut t| t.remove("v"))
            .unwrap_or_else(|| toml::Value::String(value.to_string()));
        let mut root = toml::Value::try_from(&*self).map_err(|e| err(e.to_string()))?;
        let mut slot = &mut root;
        let parts: Vec<&str> = key.split('.').collect();
        for (k, part) in parts.iter().enumerate() {
            let table = slot
                .as_table_mut()
                .ok_or_else(|| err(format!("'{}' is not a table", parts[..k].join("."))))?;
            if !table.contains_key(*part) {
                return Err(err(format!("unknown key '{part}'")));
            }
            slot = table.get_mut(*part).expect("checked above");
        }
        // An integer where a float is expected deserialises fine; the reverse is refused.
        *slot = parsed;
        *self = root
            .try_into()
            .map_err(|e: toml::de::Error| err(e.message().to_string()))?;
        Ok(())
    }
}

/// serde for [`ControlLaw`] by its CLI name.
mod law_name {
    use arm_interfaces::ControlLaw;
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(law: &ControlLaw, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(law.name())
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<ControlLaw, D::Error> {
        let name = String::deserialize(d)?;
        name.parse().map_err(serde::de::Error::custom)
    }
}

#[cfg(test)]
mod tests;
