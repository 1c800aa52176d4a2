//! [`Controller`]: every control law behind one interface — measured state and setpoint in,
//! saturated joint torque out.
//!
//! With e = q_d − q, ė = q̇_d − q̇, r = ė + Λe (eq. 17–18) and τ̂_e the environment torque
//! (measured, estimated or none, see [`crate::config::TauEnvSource`]), each cycle is:
//!
//! 1. check the inputs; with a command delay d > 0 (`delay_cycles`), predict the state d
//!    cycles ahead ([`predictor`]) and act on it; compute e, ė, r
//!    ([`crate::laws::shared::Tracking`]) and τ̂_e;
//! 2. the law's torque ([`crate::laws::Law::torque`]; one file per law under
//!    [`crate::laws`], see the table there), minus τ̂_e;
//! 3. saturation at the torque limits (the smaller of `saturation` and `actuator`), then the
//!    actuator shaping of [`crate::laws::shaping`] (slew per cycle, the drive's torque step
//!    with error feedback), and the anti-windup hold decided from what is sent
//!    ([`crate::laws::shared`]);
//! 4. after the command is sent, [`Controller::learn`]: the law's adaptation step (eq. 27 for
//!    the RBF laws; joints held by anti-windup do not learn) and the τ_e estimator.
//!
//! K_v is per joint: K_v,i = ω_v M̂_ii by default (M̂ the mean nominal mass-matrix diagonal
//! along the path, [`gains`]).
//!
//! [`Controller::update`] does not allocate, lock or log.
//!
//! # Examples
//!
//! ```no_run
//! use arm_controller::{Controller, ControllerConfig, MeasuredState};
//! use arm_interfaces::Trajectory;
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let robot = arm_model::Robot::builtin("paper6")?;
//! let mut sut = Controller::new(&ControllerConfig::default(), &robot, 1000.0)?;
//! // In the process this is the planner's, taken from the trajectory channel.
//! let trajectory = Trajectory::empty(robot.n());
//! sut.prepare(&trajectory);
//! let state = MeasuredState::at_rest(0.0, &robot);
//! let out = sut.update(&state, &trajectory.sample_at(0.0))?;
//! println!("τ = {:?}", out.tau);
//! # Ok(()) }
//! ```

// Joint-indexed loops over several vectors read like the equations.
#![allow(clippy::needless_range_loop)]

pub mod gains;
pub mod hedge;
pub mod predictor;
pub mod tuning;
mod types;

pub use gains::nominal_model;
pub use types::{ControlOutput, ControlUpdateError, ControllerCreateError, MeasuredState};

use crate::config::{ControllerConfig, FaultPolicy, GainScaling, TauEnvSource};
use crate::estimator::TauEnvEstimator;
use crate::laws::shaping::{ActuatorShaper, LimiterCounts};
use crate::laws::{self, shared, Gains, Law, LawInput, LawSetup, LawTorque, LearnStep, Tracking};
use crate::network::RbfNetwork;
use arm_interfaces::{ControlLaw, Setpoint, Trajectory, MAX_JOINTS};
use arm_model::rnea::Terms;
use arm_model::{JointVector, Robot};
use hedge::SlewHedge;
use predictor::DelayPredictor;

/// A configured control law with its state (the law's own, the estimator, last time).
#[derive(Debug, Clone)]
pub struct Controller {
    cfg: ControllerConfig,
    law: Box<dyn Law>,
    nominal: Robot,
    terms: Terms,
    n: usize,
    nominal_dt: f64,
    gains: Gains,
    tau_max: JointVector,
    shaper: ActuatorShaper,
    predictor: Option<DelayPredictor>,
    /// With a slew limit: the law's setpoint hedged by what the slew withheld ([`hedge`]).
    hedge: Option<SlewHedge>,
    estimator: Option<TauEnvEstimator>,
    last_t: Option<f64>,
    fault: bool,
    prepared_id: Option<u64>,
    /// What the adaptation step of the last [`Controller::command`] needs (written in place:
    /// no large copy per cycle), valid while `pending`, until [`Controller::learn`] applies it.
    step: PendingLearning,
    pending: bool,
    /// The torque of the last command, N·m, and whether one was sent (live tuning starts a
    /// new law from it).
    last_sent: JointVector,
    commanded: bool,
    /// The bumpless-transfer offset after a live change ([`tuning`]).
    transfer: tuning::Transfer,
}

/// The inputs of one adaptation step (the law's and the τ_e estimator's), kept from
/// [`Controller::command`] for [`Controller::learn`].
#[derive(Debug, Clone, Copy)]
struct PendingLearning {
    track: Tracking,
    hold: [bool; MAX_JOINTS],
    dt: f64,
    tau_env: JointVector,
}

impl Controller {
    /// Builds the law of `cfg` for the true robot `robot`: the nominal model is `robot` scaled
    /// by `[controller.nominal]` (no payload). `rate_hz` is the control rate (the adaptation
    /// step when state stamps do not give one).
    pub fn new(
        cfg: &ControllerConfig,
        robot: &Robot,
        rate_hz: f64,
    ) -> Result<Self, ControllerCreateError> {
        let nominal = nominal_model(robot, cfg.nominal.mass_scale, cfg.nominal.inertia_scale);
        Self::with_nominal(cfg, nominal, rate_hz)
    }

    /// Builds the law of `cfg` with `nominal` as the controller's model, used as given.
    pub fn with_nominal(
        cfg: &ControllerConfig,
        nominal: Robot,
        rate_hz: f64,
    ) -> Result<Self, ControllerCreateError> {
        cfg.validate()?;
        let n = nominal.n();
        if n == 0 || n > MAX_JOINTS {
            return Err(ControllerCreateError::JointCount {
                robot: nominal.name.clone(),
                n,
            });
        }
        if !(rate_hz.is_finite() && rate_hz > 0.0) {
            return Err(ControllerCreateError::Rate(rate_hz));
        }
        let limits = &cfg.saturation.torque_limits;
        if !limits.is_empty() && limits.len() != n {
            return Err(ControllerCreateError::TorqueLimits {
                robot: nominal.name.clone(),
                given: limits.len(),
                n,
            });
        }
        let mut tau_max = JointVector::zeros();
        for i in 0..n {
            tau_max[i] = if limits.is_empty() {
                nominal.joints[i].limits.tau_max
            } else {
                limits[i]
            };
            if tau_max[i].is_nan() || tau_max[i] <= 0.0 {
                tau_max[i] = f64::INFINITY;
            }
            tau_max[i] = tau_max[i].min(cfg.actuator.torque_limit_nm[i]);
        }
        cfg.actuator
            .validate_for(n)
            .map_err(ControllerCreateError::Actuator)?;
        let delay = cfg.delay_cycles.cycles(&cfg.actuator) as usize;
        let scale = gains::default_scale(n, cfg, None);
        let setup = LawSetup {
            cfg,
            n,
            scale: &scale,
            torque_limit: &tau_max,
        };
        let law = laws::build(cfg.law, &setup).ok_or(ControllerCreateError::Law(cfg.law))?;
        let estimator = (cfg.tau_env.source == TauEnvSource::Estimator)
            .then(|| TauEnvEstimator::new(n, &cfg.tau_env));
        let terms = Terms {
            gravity: true,
            friction: cfg.nominal.friction,
        };
        let mut sut = Controller {
            cfg: cfg.clone(),
            law,
            nominal,
            terms,
            n,
            nominal_dt: 1.0 / rate_hz,
            gains: gains::initial_gains(cfg, n),
            tau_max,
            shaper: ActuatorShaper::new(&cfg.actuator, n),
            predictor: (delay > 0).then(|| DelayPredictor::new(delay, cfg.delay_correction)),
            hedge: None,
            estimator,
            last_t: None,
            fault: false,
            prepared_id: None,
            step: PendingLearning {
                track: Tracking::default(),
                hold: [false; MAX_JOINTS],
                dt: 0.0,
                tau_env: JointVector::zeros(),
            },
            pending: false,
            last_sent: JointVector::zeros(),
            commanded: false,
            transfer: tuning::Transfer::default(),
        };
        sut.set_inertia_estimate(None);
        let slewed = (0..n).any(|i| cfg.actuator.slew_nm_per_cycle[i].is_finite());
        if slewed && cfg.slew_hedge {
            let mut omega = [0.0; MAX_JOINTS];
            for i in 0..n {
                omega[i] = cfg.slew_hedge_rate * sut.gains.lambda[i];
            }
            sut.hedge = Some(SlewHedge::new(n, &omega));
        }
        Ok(sut)
    }

    fn needs_inertia(&self) -> bool {
        self.cfg.gain_scaling == GainScaling::Inertia
            || self.cfg.rbf.adaptation == crate::config::AdaptationScaling::Inertia
            || self.law.needs_inertia()
    }

    /// Sets M̂ (along `trajectory`, or at q = 0 without one) and the gains that follow.
    fn set_inertia_estimate(&mut self, trajectory: Option<&Trajectory>) {
        let m_hat =
            gains::inertia_estimate(&self.nominal, self.n, trajectory, self.needs_inertia());
        gains::apply_inertia(&mut self.gains, &self.cfg, m_hat, self.n);
    }

    /// Prepares the law for `trajectory` (start-up work, allocation-free but not cheap: call
    /// it when a new trajectory is taken, not every cycle): M̂ along the path, the per-joint
    /// gains, automatic input scales, and — with `rbf.centres = "trajectory"` — the centres on
    /// the planned path (Ŵ restarts at zero). Calling it again with the same `id` does nothing.
    pub fn prepare(&mut self, trajectory: &Trajectory) {
        if self.prepared_id == Some(trajectory.id) && trajectory.id != 0 {
            return;
        }
        self.prepared_id = Some(trajectory.id);
        self.pending = false;
        let n = self.n.min(trajectory.n());
        if n != self.n {
            return;
        }
        self.set_inertia_estimate(Some(trajectory));
        let mut scale = [0.0; 5 * MAX_JOINTS];
        gains::default_scale_into(&mut scale[..5 * n], n, &self.cfg, Some(trajectory));
        if let Some(est) = &mut self.estimator {
            est.set_scale(&scale[..5 * n]);
        }
        self.law.prepare(trajectory, &scale[..5 * n]);
        if let Some(h) = &mut self.hedge {
            h.reset();
        }
    }

    /// The law.
    pub fn law(&self) -> ControlLaw {
        self.law.id()
    }

    /// Number of joints.
    pub fn n(&self) -> usize {
        self.n
    }

    /// The configuration it was built from.
    pub fn config(&self) -> &ControllerConfig {
        &self.cfg
    }

    /// The nominal model.
    pub fn nominal(&self) -> &Robot {
        &self.nominal
    }

    /// K_v per joint, N·m·s/rad.
    pub fn kv(&self) -> &JointVector {
        &self.gains.kv
    }

    /// Λ per joint, s⁻¹.
    pub fn lambda(&self) -> &JointVector {
        &self.gains.lambda
    }

    /// The boundary-layer width per joint, rad/s (0: the paper's sgn).
    pub fn boundary_width(&self) -> &JointVector {
        &self.gains.phi
    }

    /// Every per-joint gain the laws read.
    pub fn gains(&self) -> &Gains {
        &self.gains
    }

    /// The torque limits, N·m.
    pub fn torque_limits(&self) -> &JointVector {
        &self.tau_max
    }

    /// How often the controller's own saturation and slew limit changed the torque, per joint.
    pub fn limiter_counts(&self) -> &LimiterCounts {
        self.shaper.counts()
    }

    /// The command delay the controller compensates, cycles (0: none).
    pub fn delay_cycles(&self) -> usize {
        self.predictor.as_ref().map_or(0, DelayPredictor::cycles)
    }

    /// How far ahead of the state's time the setpoint passed to [`Self::command`] must be
    /// sampled, s: d cycles of the control period with delay compensation, else 0.
    pub fn lookahead_s(&self) -> f64 {
        self.delay_cycles() as f64 * self.nominal_dt
    }

    /// The stamp at which to sample the trajectory for a state stamped `state_stamp_ns`:
    /// `state_stamp_ns` + [`Self::lookahead_s`], ns.
    pub fn setpoint_stamp_ns(&self, state_stamp_ns: u64) -> u64 {
        state_stamp_ns + (self.lookahead_s() * 1e9).round() as u64
    }

    /// The law's RBF network (centres, Ŵ), for the RBF laws.
    pub fn network(&self) -> Option<&RbfNetwork> {
        self.law.network()
    }

    /// Tells the law the plant holds or reports a fault (`true`) or runs again (`false`);
    /// applies `rbf.on_fault` to what the law learned.
    pub fn set_fault(&mut self, active: bool) {
        if active && !self.fault && self.cfg.rbf.on_fault == FaultPolicy::Reset {
            self.law.reset();
        }
        self.fault = active;
    }

    /// What the law learned and the estimator forgotten (a fresh start of the same law). The
    /// actuator shaper and the delay ring are kept: they follow the drive, which still holds
    /// the last torque sent.
    pub fn reset(&mut self) {
        self.law.reset();
        if let Some(e) = &mut self.estimator {
            e.reset();
        }
        self.last_t = None;
        self.pending = false;
    }

    /// Work for the next cycle that depends on its setpoint alone, done ahead: `sp` is the
    /// setpoint the next [`Self::command`] will most likely get (the trajectory at the next
    /// state's time plus [`Self::lookahead_s`]). Call it after [`Self::learn`]. The next
    /// command's result is the same bit for bit whether or not it came, and whatever `sp`
    /// was; a right guess only makes it faster (the RBF laws: the Gaussians' setpoint part).
    /// Allocation-free.
    pub fn prepare_next(&mut self, sp: &Setpoint) {
        // The hedge changes in `command` only: what it gives now is what it will give.
        let sp = self.hedged(sp);
        self.law.prepare_setpoint(&sp, self.n);
    }

    /// The setpoint the law acts on: `sp` moved by the hedge, if there is one.
    fn hedged(&self, sp: &Setpoint) -> Setpoint {
        self.hedge.as_ref().map_or(*sp, |h| h.hedged(sp))
    }

    /// One control cycle: [`Self::command`] then [`Self::learn`]. Allocation-free.
    pub fn update(
        &mut self,
        state: &MeasuredState,
        sp: &Setpoint,
    ) -> Result<ControlOutput, ControlUpdateError> {
        let out = self.command(state, sp)?;
        self.learn();
        Ok(out)
    }

    /// The command half of a cycle: τ for the measured `state` and the setpoint `sp` sampled
    /// at the state's time plus [`Self::lookahead_s`], saturated and shaped for the actuator
    /// (with delay compensation the law acts on the state predicted d cycles ahead). The adaptation step it implies waits for
    /// [`Self::learn`], so that a process can send τ first: learning is off the loop's
    /// critical path and the result is bit for bit that of [`Self::update`]. A second
    /// `command` without `learn` drops the first one's step. Allocation-free.
    pub fn command(
        &mut self,
        state: &MeasuredState,
        sp: &Setpoint,
    ) -> Result<ControlOutput, ControlUpdateError> {
        self.pending = false;
        let n = self.n;
        check_inputs(state, sp, n)?;
        let dt = match self.last_t {
            Some(t0) if state.t > t0 && state.t - t0 <= 10.0 * self.nominal_dt => state.t - t0,
            _ => self.nominal_dt,
        };
        self.last_t = Some(state.t);

        let predicted;
        let acting = match &mut self.predictor {
            Some(p) => {
                p.observe(state, self.nominal_dt, n);
                predicted = p.predict(state, &self.nominal, self.terms, self.nominal_dt, n);
                check_inputs(&predicted, sp, n).map_err(|e| match e {
                    ControlUpdateError::NonFiniteInput { joint } => {
                        ControlUpdateError::NonFiniteOutput { joint }
                    }
                    other => other,
                })?;
                &predicted
            }
            None => state,
        };
        let sp = &self.hedged(sp);
        let tau_env = self.environment_torque(acting, sp);
        self.step.track = Tracking::new(acting, sp, &self.gains.lambda, n);
        let track = &self.step.track;
        let mut law_out = LawTorque {
            tau: JointVector::zeros(),
            network: JointVector::zeros(),
        };
        let input = LawInput {
            n,
            state: acting,
            sp,
            track,
            gains: &self.gains,
            nominal: &self.nominal,
            terms: self.terms,
        };
        self.law.torque(&input, &mut law_out);
        let mut tau = law_out.tau;
        for i in 0..n {
            tau[i] -= tau_env[i];
        }
        for i in n..MAX_JOINTS {
            tau[i] = 0.0;
        }
        for i in 0..n {
            if !tau[i].is_finite() {
                return Err(ControlUpdateError::NonFiniteOutput { joint: i });
            }
        }
        // After a live change: start from the last torque sent (bumpless, see `tuning`).
        self.transfer.apply(&mut tau, &self.last_sent, dt, n);
        let mut sent = tau;
        let saturated = shared::saturate(&mut sent, &self.tau_max, n);
        let mut limited = saturated;
        let mut limited_tau = sent;
        let slewed = self.shaper.shape(&mut sent, &self.tau_max, &saturated);
        if slewed.iter().any(|s| *s) {
            // Slewed joints are judged on what is sent; the others on the saturated torque
            // (the torque step alone is not a limit).
            limited_tau = sent;
            for i in 0..n {
                limited[i] |= slewed[i];
            }
        }
        if let Some(p) = &mut self.predictor {
            p.push(&sent);
        }
        if let Some(h) = &mut self.hedge {
            // Only what the slew withheld: saturation is the law's own (its anti-windup), and
            // the drive step's rounding averages out (error feedback).
            let mut wanted = sent;
            let mut saturated_tau = tau;
            shared::saturate(&mut saturated_tau, &self.tau_max, n);
            for i in 0..n {
                if slewed[i] {
                    wanted[i] = saturated_tau[i];
                }
            }
            h.update(&self.nominal, &acting.q, &wanted, &sent, dt);
        }
        self.last_sent = sent;
        self.commanded = true;
        let out = ControlOutput {
            tau: sent,
            tau_unsaturated: tau,
            saturated,
            slewed,
            r: track.r,
            network: law_out.network,
        };

        // Anti-windup is decided after the limiters, from what is applied.
        let hold = if self.cfg.saturation.anti_windup {
            shared::anti_windup_hold(&limited, &track.r, &tau, &limited_tau, n)
        } else {
            [false; MAX_JOINTS]
        };
        self.step.hold = hold;
        self.step.dt = dt;
        self.step.tau_env = state.tau_env;
        self.pending = true;
        Ok(out)
    }

    /// The environment torque the law compensates (measured, estimated or none).
    fn environment_torque(&mut self, state: &MeasuredState, sp: &Setpoint) -> JointVector {
        let mut tau_env = JointVector::zeros();
        match self.cfg.tau_env.source {
            TauEnvSource::Measured => tau_env = state.tau_env,
            TauEnvSource::None => {}
            TauEnvSource::Estimator => {
                if let Some(est) = &mut self.estimator {
                    est.evaluate(&state.q, &state.qd, sp);
                    for i in 0..self.n {
                        tau_env[i] = est.output(i);
                    }
                }
            }
        }
        tau_env
    }

    /// The adaptation half of a cycle (the law's step, e.g. eq. 27, and the τ_e estimator)
    /// with what the last [`Self::command`] saw; nothing if there is none. Allocation-free.
    pub fn learn(&mut self) {
        if !std::mem::take(&mut self.pending) {
            return;
        }
        let p = &self.step;
        let adapting = !self.fault || self.cfg.rbf.on_fault == FaultPolicy::Keep;
        if !adapting {
            return;
        }
        self.law.learn(&LearnStep {
            n: self.n,
            track: &p.track,
            hold: &p.hold,
            dt: p.dt,
            gains: &self.gains,
        });
        if let Some(est) = &mut self.estimator {
            est.adapt(&p.tau_env, p.dt);
        }
    }
}

/// Refuses a NaN or an infinity in the state or the setpoint, naming the first joint.
fn check_inputs(state: &MeasuredState, sp: &Setpoint, n: usize) -> Result<(), ControlUpdateError> {
    for i in 0..n {
        if !(state.q[i].is_finite()
            && state.qd[i].is_finite()
            && state.tau_env[i].is_finite()
            && sp.q[i].is_finite()
            && sp.qd[i].is_finite()
            && sp.qdd[i].is_finite())
        {
            return Err(ControlUpdateError::NonFiniteInput { joint: i });
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests;
