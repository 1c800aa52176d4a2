//! Live tuning of a running [`Controller`]: `key=value` sets of `[controller]` keys and law
//! switches, validated here (the process shell only carries requests), applied whole or not
//! at all, and bumpless.
//!
//! - [`Controller::check_set`] / [`Controller::check_switch`] decide without changing
//!   anything: an unknown key, a value out of range or not finite (the same checks as
//!   `--set` and the scenario file, [`ControllerConfig::validate`]), a key that cannot change
//!   while running ([`LIVE_KEYS`] lists those that can), or a switch the controller cannot
//!   make safely now ([`SwitchRefusal`]) is refused with the reason.
//! - [`Controller::apply`] applies a checked change between two cycles.
//! - **Bumpless transfer** ([`Transfer`]): at the first command after a change, the torque the
//!   new law (or the new gains) asks for is offset so that it equals the torque sent last:
//!   τ = τ_new + δ with δ₀ = τ_sent,last − τ_new,first, so the first command of the new law is
//!   the last of the old. δ then decays as δ ← δ e^(−Δt/T), T = [`TRANSFER_TIME_CONSTANT_S`],
//!   so the command moves per cycle by the new law's own change plus |δ| Δt/T (1 % of δ per
//!   millisecond at 1 kHz), far below any slew limit; the actuator shaping (slew, torque step)
//!   still acts on what is sent, so the slew limit holds whatever the size of δ. The new law
//!   starts from its own state (Ŵ = 0, integral 0) and takes over as δ fades (docs/architecture.md
//!   says why this and not an initialised Ŵ).
//!
//! Nothing here runs per cycle except [`Transfer::apply`] (allocation-free); checking and
//! applying allocate (strings, a new law) and belong at a cycle boundary off the command path.

// Joint-indexed loops over several vectors read like the equations.
#![allow(clippy::needless_range_loop)]

use super::{gains, Controller};
use crate::config::{CentrePlacement, ControllerConfig, ControllerConfigError};
use crate::laws::{self, LawSetup};
use arm_interfaces::{ControlLaw, Trajectory, MAX_JOINTS};
use arm_model::JointVector;

/// Time constant T of the bumpless-transfer offset's decay, s.
pub const TRANSFER_TIME_CONSTANT_S: f64 = 0.1;

/// The `[controller]` keys that may change while the controller runs: gains and bounds every
/// law reads each cycle, and the network's width, leakage and weight bound. Everything else
/// (the nominal model, the actuator, the centres and their number, saturation, τ_e, the delay
/// compensation, timeouts) shapes what is built at start: set it with `--set` at launch.
pub const LIVE_KEYS: &[&str] = &[
    "lambda",
    "omega_v",
    "kv",
    "gain_scaling",
    "robust.epsilon_n",
    "robust.b_d",
    "robust.phi",
    "robust.boundary",
    "robust.limit_slope",
    "rbf.gamma",
    "rbf.adaptation",
    "rbf.leakage",
    "rbf.sigma",
    "rbf.weight_bound",
    "pid.ki_factor",
    "slew_hedge_rate",
];

/// One value that changed: `key: old -> new`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ParameterChange {
    /// The dotted key inside `[controller]` (`law` for a switch).
    pub key: String,
    /// The value before, as TOML.
    pub old: String,
    /// The value after, as TOML.
    pub new: String,
}

impl std::fmt::Display for ParameterChange {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {} -> {}", self.key, self.old, self.new)
    }
}

/// Why a switch cannot be made safely now.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum SwitchRefusal {
    /// The law asked for is the one running.
    #[error("the controller already runs {0}")]
    SameLaw(ControlLaw),
    /// No law of that name can be built.
    #[error("{0} is not a law this controller can run")]
    NotALaw(ControlLaw),
    /// The loop is not enabled: no torque flows, nothing to transfer from.
    #[error("the loop is not enabled (no torque is applied): switch once it runs")]
    NotEnabled,
    /// The loop holds or reports a fault.
    #[error("the loop holds or reports a fault: switch after the reset, once it runs again")]
    Holding,
    /// No command was sent yet: there is no torque to start the new law from.
    #[error("no command sent yet: there is no torque to start the new law from")]
    NoCommandYet,
    /// The law needs a trajectory (centres on the planned path) and none is held.
    #[error("{0} places its centres on the planned trajectory and no trajectory is held yet")]
    NeedsTrajectory(ControlLaw),
}

/// Why a live change was refused; nothing changed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum TuningError {
    /// The request named no key.
    #[error("nothing to set: give KEY=VALUE pairs")]
    Empty,
    /// A pair is not `key=value`.
    #[error("'{0}': expected KEY=VALUE")]
    Malformed(String),
    /// The key does not exist, or the value does not fit its type or range.
    #[error(transparent)]
    Config(#[from] ControllerConfigError),
    /// The key exists but shapes what is built at start.
    #[error(
        "controller.{0} cannot change while the controller runs (set it at launch with --set); live keys: {keys}",
        keys = LIVE_KEYS.join(", ")
    )]
    NotLive(String),
    /// `law` is switched, not set.
    #[error("the law is changed with `arm switch LAW`, not set")]
    LawIsSwitched,
    /// A switch cannot be made now.
    #[error("switch to {law} refused: {why}")]
    Switch {
        /// The law asked for.
        law: ControlLaw,
        /// Why not.
        why: SwitchRefusal,
    },
}

/// What the controller's surroundings say at the boundary where a switch would act.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LoopCondition {
    /// The newest state says the loop is enabled (torque applied).
    pub enabled: bool,
    /// The newest state says the loop holds or reports a fault.
    pub holding: bool,
}

/// A checked change, ready for [`Controller::apply`].
#[derive(Debug, Clone)]
pub struct CheckedChange {
    cfg: ControllerConfig,
    changes: Vec<ParameterChange>,
    switch: bool,
}

impl CheckedChange {
    /// What it changes, `key: old -> new` each.
    pub fn changes(&self) -> &[ParameterChange] {
        &self.changes
    }
}

/// The bumpless-transfer offset δ (see the module doc), per joint, N·m.
#[derive(Debug, Clone, Copy, Default)]
pub struct Transfer {
    /// Set by a change: the next command initialises δ.
    armed: bool,
    /// δ is non-zero somewhere.
    active: bool,
    delta: [f64; MAX_JOINTS],
}

impl Transfer {
    /// Arms the transfer: the next [`Self::apply`] starts δ from the last torque sent.
    pub fn arm(&mut self) {
        self.armed = true;
    }

    /// The offset now, N·m.
    pub fn offset(&self) -> &[f64; MAX_JOINTS] {
        &self.delta
    }

    /// Adds δ to the law's torque `tau` (N·m, before saturation). Armed, δ starts at
    /// `last_sent − tau`; after, it decays by e^(−dt/T) per call and stops below 1 µN·m.
    /// Allocation-free.
    #[inline]
    pub fn apply(&mut self, tau: &mut JointVector, last_sent: &JointVector, dt: f64, n: usize) {
        if self.armed {
            self.armed = false;
            self.active = true;
            for i in 0..n {
                self.delta[i] = last_sent[i] - tau[i];
            }
        } else if self.active {
            let k = (-dt / TRANSFER_TIME_CONSTANT_S).exp();
            let mut left = false;
            for i in 0..n {
                self.delta[i] *= k;
                if self.delta[i].abs() < 1e-6 {
                    self.delta[i] = 0.0;
                }
                left |= self.delta[i] != 0.0;
            }
            self.active = left;
        } else {
            return;
        }
        for i in 0..n {
            tau[i] += self.delta[i];
        }
    }
}

/// Splits `key=value` lines (blank lines ignored; key and value trimmed).
pub fn parse_pairs(text: &str) -> Result<Vec<(String, String)>, TuningError> {
    let mut pairs = Vec::new();
    for line in text.lines().map(str::trim).filter(|l| !l.is_empty()) {
        let (k, v) = line
            .split_once('=')
            .ok_or_else(|| TuningError::Malformed(line.to_string()))?;
        if k.trim().is_empty() {
            return Err(TuningError::Malformed(line.to_string()));
        }
        pairs.push((k.trim().to_string(), v.trim().to_string()));
    }
    if pairs.is_empty() {
        return Err(TuningError::Empty);
    }
    Ok(pairs)
}

/// The TOML text of `key` in `cfg` ("?" if it cannot be read back).
fn value_of(cfg: &ControllerConfig, key: &str) -> String {
    let Ok(mut v) = toml::Value::try_from(cfg) else {
        return "?".into();
    };
    for part in key.split('.') {
        match v.get(part) {
            Some(next) => v = next.clone(),
            None => return "?".into(),
        }
    }
    v.to_string()
}

impl Controller {
    /// Checks `key=value` pairs against the running configuration: every key known, live
    /// ([`LIVE_KEYS`]) and every value valid, or nothing. Changes nothing.
    pub fn check_set(&self, pairs: &[(String, String)]) -> Result<CheckedChange, TuningError> {
        if pairs.is_empty() {
            return Err(TuningError::Empty);
        }
        let mut cfg = self.cfg.clone();
        for (k, v) in pairs {
            if k == "law" {
                return Err(TuningError::LawIsSwitched);
            }
            // Unknown keys and wrong types first (the same words as `--set`).
            cfg.set(k, v)?;
            if !LIVE_KEYS.contains(&k.as_str()) {
                return Err(TuningError::NotLive(k.clone()));
            }
        }
        cfg.validate()?;
        let mut changes: Vec<ParameterChange> = Vec::new();
        for (k, _) in pairs {
            changes.retain(|c| &c.key != k);
            changes.push(ParameterChange {
                key: k.clone(),
                old: value_of(&self.cfg, k),
                new: value_of(&cfg, k),
            });
        }
        Ok(CheckedChange {
            cfg,
            changes,
            switch: false,
        })
    }

    /// Checks a switch to `law` now: a law this controller can build, not the one running,
    /// the loop enabled and not holding, a command already sent (the torque to start from),
    /// and a trajectory held if the law places its centres on it. Changes nothing.
    pub fn check_switch(
        &self,
        law: ControlLaw,
        condition: LoopCondition,
        trajectory: Option<&Trajectory>,
    ) -> Result<CheckedChange, TuningError> {
        let refuse = |why| TuningError::Switch { law, why };
        let current = self.law.id();
        if law == current {
            return Err(refuse(SwitchRefusal::SameLaw(law)));
        }
        if law == ControlLaw::None || !laws::REGISTRY.iter().any(|e| e.law == law) {
            return Err(refuse(SwitchRefusal::NotALaw(law)));
        }
        if !condition.enabled {
            return Err(refuse(SwitchRefusal::NotEnabled));
        }
        if condition.holding || self.fault {
            return Err(refuse(SwitchRefusal::Holding));
        }
        if !self.commanded {
            return Err(refuse(SwitchRefusal::NoCommandYet));
        }
        let rbf = matches!(law, ControlLaw::Rbf | ControlLaw::RbfNoRobust);
        if rbf && self.cfg.rbf.centres == CentrePlacement::Trajectory && trajectory.is_none() {
            return Err(refuse(SwitchRefusal::NeedsTrajectory(law)));
        }
        let mut cfg = self.cfg.clone();
        cfg.law = law;
        cfg.validate()?;
        Ok(CheckedChange {
            cfg,
            changes: vec![ParameterChange {
                key: "law".into(),
                old: current.name().into(),
                new: law.name().into(),
            }],
            switch: true,
        })
    }

    /// Applies a change checked against this controller, between two cycles: the new gains
    /// (or the new law, prepared for `trajectory`), keeping what the running law learned on a
    /// set, the actuator shaping, the delay predictor and the hedge. Arms the bumpless
    /// transfer once a command was sent. Allocates (not per cycle).
    pub fn apply(&mut self, change: CheckedChange, trajectory: Option<&Trajectory>) {
        let n = self.n;
        let needed = self.needs_inertia();
        self.cfg = change.cfg;
        if change.switch {
            let mut scale = vec![0.0; 5 * n];
            gains::default_scale_into(&mut scale, n, &self.cfg, trajectory);
            let setup = LawSetup {
                cfg: &self.cfg,
                n,
                scale: &scale,
                torque_limit: &self.tau_max,
            };
            if let Some(mut law) = laws::build(self.cfg.law, &setup) {
                if let Some(t) = trajectory {
                    law.prepare(t, &scale);
                }
                self.law = law;
            }
        } else {
            self.law.retune(&self.cfg);
        }
        // The gains every law reads, from the new configuration: M̂ again only if what needs
        // it changed (it is the same model along the same path otherwise).
        let m_hat = self.gains.m_hat;
        self.gains = gains::initial_gains(&self.cfg, n);
        if self.needs_inertia() == needed {
            gains::apply_inertia(&mut self.gains, &self.cfg, m_hat, n);
        } else {
            self.set_inertia_estimate(trajectory);
        }
        if let Some(h) = &mut self.hedge {
            let mut omega = [0.0; MAX_JOINTS];
            for i in 0..n {
                omega[i] = self.cfg.slew_hedge_rate * self.gains.lambda[i];
            }
            h.set_omega(&omega);
        }
        self.pending = false;
        if self.commanded {
            self.transfer.arm();
        }
    }

    /// The bumpless-transfer offset now (zero when no change is fading), N·m.
    pub fn transfer_offset(&self) -> &[f64; MAX_JOINTS] {
        self.transfer.offset()
    }

    /// The torque sent by the last command, N·m (zero before the first).
    pub fn last_sent(&self) -> &JointVector {
        &self.last_sent
    }
}

#[cfg(test)]
mod tests;
