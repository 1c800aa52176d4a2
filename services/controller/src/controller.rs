//! [`Controller`]: every control law behind one interface — measured state and setpoint in,
//! saturated joint torque out.
//!
//! With e = q_d − q, ė = q̇_d − q̇, r = ė + Λe (eq. 17–18) and τ̂_e the environment torque
//! (measured, estimated or none, see [`crate::config::TauEnvSource`]), the laws are:
//!
//! | law | τ |
//! |---|---|
//! | `pd` | K_v r − τ̂_e |
//! | `pd-gravity` | K_v r + Ĝ(q) − τ̂_e |
//! | `computed-torque` | M̂(q)(q̈_d + Λė + K_v M̂_d⁻¹ r) + Ĉ(q, q̇)q̇ + Ĝ(q) + F̂(q̇) − τ̂_e |
//! | `rbf` | Ŵᵀ H(x) + K_v r − v − τ̂_e, v = −(ε_n + b_d) sat(r/φ) (eq. 26, 28) |
//! | `rbf-no-robust` | Ŵᵀ H(x) + K_v r − τ̂_e |
//!
//! (hats: the nominal model; M̂_d its mean mass-matrix diagonal, so computed torque has the
//! same closed-loop bandwidth ω_v as the other laws.) K_v is per joint: K_v,i = ω_v M̂_ii by
//! default. Every law's output is saturated at the torque limits. The RBF laws then run one
//! step of eq. 27 with the network input x = [e, ė, q_d, q̇_d, q̈_d]; a joint whose torque is
//! saturated in the direction of its error does not learn (anti-windup).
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

use crate::config::{
    AdaptationScaling, BoundaryLayer, CentrePlacement, ControllerConfig, ControllerConfigError,
    FaultPolicy, GainScaling, TauEnvSource,
};
use crate::estimator::TauEnvEstimator;
use crate::network::RbfNetwork;
use arm_interfaces::{ControlLaw, JointState, Setpoint, Trajectory, MAX_JOINTS};
use arm_model::rnea::Terms;
use arm_model::{JointVector, Robot};

/// The measured state a law needs, in SI units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeasuredState {
    /// Time of the measurement, s (the plant's time base).
    pub t: f64,
    /// Joint positions, rad.
    pub q: JointVector,
    /// Joint velocities, rad/s.
    pub qd: JointVector,
    /// Measured environment torque τ_e, N·m.
    pub tau_env: JointVector,
}

impl MeasuredState {
    /// The robot at q = 0, at rest, at time `t`.
    pub fn at_rest(t: f64, robot: &Robot) -> Self {
        let _ = robot;
        MeasuredState {
            t,
            q: JointVector::zeros(),
            qd: JointVector::zeros(),
            tau_env: JointVector::zeros(),
        }
    }

    /// From a wire [`JointState`] (entries past `n_joints` zeroed).
    pub fn from_joint_state(s: &JointState) -> Self {
        let n = s.n();
        let mut out = MeasuredState {
            t: s.time_s(),
            q: JointVector::zeros(),
            qd: JointVector::zeros(),
            tau_env: JointVector::zeros(),
        };
        for i in 0..n {
            out.q[i] = s.q[i];
            out.qd[i] = s.qd[i];
            out.tau_env[i] = s.tau_env[i];
        }
        out
    }
}

/// One cycle's result.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlOutput {
    /// The torque to apply, saturated at the limits, N·m.
    pub tau: JointVector,
    /// The law's torque before saturation, N·m.
    pub tau_unsaturated: JointVector,
    /// Joints whose torque was saturated.
    pub saturated: [bool; MAX_JOINTS],
    /// The filtered error r = ė + Λe, rad/s.
    pub r: JointVector,
    /// The network's output Ŵᵀ H (zero for the other laws), N·m.
    pub network: JointVector,
}

/// Why a controller could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ControllerCreateError {
    /// The configuration is invalid.
    #[error(transparent)]
    Config(#[from] ControllerConfigError),
    /// The robot has no joints or more than the capacity.
    #[error("robot '{robot}' has {n} joints (expected 1..={MAX_JOINTS})")]
    JointCount {
        /// Robot name.
        robot: String,
        /// Its joint count.
        n: usize,
    },
    /// `saturation.torque_limits` does not match the robot.
    #[error(
        "controller.saturation.torque_limits has {given} values, robot '{robot}' has {n} joints"
    )]
    TorqueLimits {
        /// Robot name.
        robot: String,
        /// Values given.
        given: usize,
        /// Joints.
        n: usize,
    },
    /// The rate is not a positive finite number.
    #[error("control rate {0} Hz: must be a finite number > 0")]
    Rate(f64),
}

/// Why one cycle produced no command.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum ControlUpdateError {
    /// The measured state or the setpoint holds a NaN or an infinity.
    #[error("non-finite input on joint {joint}")]
    NonFiniteInput {
        /// Joint index, 0-based.
        joint: usize,
    },
    /// The law's torque is not finite (nothing must be sent).
    #[error("non-finite torque on joint {joint}")]
    NonFiniteOutput {
        /// Joint index, 0-based.
        joint: usize,
    },
}

/// A configured control law with its state (RBF weights, estimator, last time).
#[derive(Debug, Clone)]
pub struct Controller {
    cfg: ControllerConfig,
    law: ControlLaw,
    nominal: Robot,
    terms: Terms,
    n: usize,
    nominal_dt: f64,
    lambda: JointVector,
    omega_v: f64,
    kv: JointVector,
    /// Mean mass-matrix diagonal of the nominal model (along the path once prepared), kg·m².
    m_hat: JointVector,
    gamma: [f64; MAX_JOINTS],
    robust_gain: JointVector,
    /// Boundary-layer width per joint, rad/s (0: sgn).
    phi: JointVector,
    tau_max: JointVector,
    net: RbfNetwork,
    x: Vec<f64>,
    centre_buf: Vec<f64>,
    estimator: Option<TauEnvEstimator>,
    last_t: Option<f64>,
    fault: bool,
    prepared_id: Option<u64>,
    /// What the adaptation step of the last [`Controller::command`] needs, until
    /// [`Controller::learn`] applies it.
    pending: Option<PendingLearning>,
}

/// The inputs of one adaptation step (eq. 27 and the τ_e estimator), kept from
/// [`Controller::command`] for [`Controller::learn`].
#[derive(Debug, Clone, Copy)]
struct PendingLearning {
    r: JointVector,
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
        let mut lambda = JointVector::zeros();
        let mut robust_gain = JointVector::zeros();
        for i in 0..n {
            tau_max[i] = if limits.is_empty() {
                nominal.joints[i].limits.tau_max
            } else {
                limits[i]
            };
            if tau_max[i].is_nan() || tau_max[i] <= 0.0 {
                tau_max[i] = f64::INFINITY;
            }
            lambda[i] = cfg.lambda.get(i);
            robust_gain[i] = cfg.robust.epsilon_n.get(i) + cfg.robust.b_d.get(i);
        }
        let d = 5 * n;
        let rbf = &cfg.rbf;
        let scale = default_scale(n, cfg, None);
        let mut net = RbfNetwork::new(d, n, rbf.max_nodes, rbf.sigma, &scale);
        net.set_weight_bound(rbf.weight_bound);
        net.set_grid(rbf.grid_nodes);
        let estimator = (cfg.tau_env.source == TauEnvSource::Estimator)
            .then(|| TauEnvEstimator::new(n, &cfg.tau_env));
        let terms = Terms {
            gravity: true,
            friction: cfg.nominal.friction,
        };
        let mut sut = Controller {
            cfg: cfg.clone(),
            law: cfg.law,
            nominal,
            terms,
            n,
            nominal_dt: 1.0 / rate_hz,
            lambda,
            omega_v: cfg.omega_v,
            kv: JointVector::zeros(),
            m_hat: JointVector::zeros(),
            gamma: [0.0; MAX_JOINTS],
            robust_gain,
            phi: JointVector::zeros(),
            tau_max,
            net,
            x: vec![0.0; d],
            centre_buf: vec![0.0; d * rbf.max_nodes],
            estimator,
            last_t: None,
            fault: false,
            prepared_id: None,
            pending: None,
        };
        sut.set_inertia_estimate(None);
        Ok(sut)
    }

    fn needs_inertia(&self) -> bool {
        self.cfg.gain_scaling == GainScaling::Inertia
            || self.cfg.rbf.adaptation == AdaptationScaling::Inertia
            || self.law == ControlLaw::ComputedTorque
    }

    /// Sets M̂ (the mean nominal mass-matrix diagonal along `trajectory`, or at q = 0 without
    /// one) and the per-joint gains that follow from it.
    fn set_inertia_estimate(&mut self, trajectory: Option<&Trajectory>) {
        let n = self.n;
        let mut m_hat = JointVector::zeros();
        if self.needs_inertia() {
            match trajectory {
                Some(t) => {
                    let samples = 200usize;
                    let total = t.duration_s();
                    for k in 0..=samples {
                        let sp = t.sample_at(total * k as f64 / samples as f64);
                        let q = to_vector(&sp.q, n);
                        let m = arm_model::crba::mass_matrix(&self.nominal, &q);
                        for i in 0..n {
                            m_hat[i] += m[(i, i)] / (samples + 1) as f64;
                        }
                    }
                }
                None => {
                    let m = arm_model::crba::mass_matrix(&self.nominal, &JointVector::zeros());
                    for i in 0..n {
                        m_hat[i] = m[(i, i)];
                    }
                }
            }
        } else {
            for i in 0..n {
                m_hat[i] = 1.0;
            }
        }
        self.m_hat = m_hat;
        for i in 0..n {
            self.kv[i] = match self.cfg.gain_scaling {
                GainScaling::Inertia => self.omega_v * m_hat[i],
                GainScaling::Fixed => self.cfg.kv.get(i),
            };
            self.gamma[i] = match self.cfg.rbf.adaptation {
                AdaptationScaling::Inertia => self.cfg.rbf.gamma * m_hat[i],
                AdaptationScaling::Uniform => self.cfg.rbf.gamma,
            };
            let phi = self.cfg.robust.phi;
            self.phi[i] = if phi > 0.0 && self.cfg.robust.limit_slope {
                phi.max(2.0 * self.robust_gain[i] / self.kv[i])
            } else {
                phi
            };
        }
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
        self.pending = None;
        let n = self.n.min(trajectory.n());
        if n != self.n {
            return;
        }
        self.set_inertia_estimate(Some(trajectory));
        let mut scale = [0.0; 5 * MAX_JOINTS];
        default_scale_into(&mut scale[..5 * n], n, &self.cfg, Some(trajectory));
        self.net.set_scale(&scale[..5 * n]);
        if let Some(est) = &mut self.estimator {
            est.set_scale(&scale[..5 * n]);
        }
        match self.cfg.rbf.centres {
            CentrePlacement::Grid => self.net.set_grid(self.cfg.rbf.grid_nodes),
            CentrePlacement::Trajectory => {
                let total = trajectory.duration_s();
                let max = self.net.max_nodes();
                let mut count = (total / self.cfg.rbf.centre_spacing_s).floor() as usize + 1;
                count = count.clamp(2, max);
                let step = total / (count - 1) as f64;
                let d = 5 * n;
                for j in 0..count {
                    let sp = trajectory.sample_at(step * j as f64);
                    let c = &mut self.centre_buf[j * d..(j + 1) * d];
                    c[..2 * n].fill(0.0);
                    c[2 * n..3 * n].copy_from_slice(&sp.q[..n]);
                    c[3 * n..4 * n].copy_from_slice(&sp.qd[..n]);
                    c[4 * n..5 * n].copy_from_slice(&sp.qdd[..n]);
                }
                self.net
                    .set_centres(self.centre_buf[..count * d].chunks_exact(d));
            }
        }
    }

    /// The law.
    pub fn law(&self) -> ControlLaw {
        self.law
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
        &self.kv
    }

    /// Λ per joint, s⁻¹.
    pub fn lambda(&self) -> &JointVector {
        &self.lambda
    }

    /// The boundary-layer width per joint, rad/s (0: the paper's sgn).
    pub fn boundary_width(&self) -> &JointVector {
        &self.phi
    }

    /// The torque limits, N·m.
    pub fn torque_limits(&self) -> &JointVector {
        &self.tau_max
    }

    /// The RBF network (centres, Ŵ).
    pub fn network(&self) -> &RbfNetwork {
        &self.net
    }

    /// Tells the law the plant holds or reports a fault (`true`) or runs again (`false`);
    /// applies `rbf.on_fault` to Ŵ.
    pub fn set_fault(&mut self, active: bool) {
        if active && !self.fault && self.cfg.rbf.on_fault == FaultPolicy::Reset {
            self.net.reset_weights();
        }
        self.fault = active;
    }

    /// Ŵ = 0 and the estimator forgotten (a fresh start of the same law).
    pub fn reset(&mut self) {
        self.net.reset_weights();
        if let Some(e) = &mut self.estimator {
            e.reset();
        }
        self.last_t = None;
        self.pending = None;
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
    /// at the state's time, saturated. The adaptation step it implies waits for
    /// [`Self::learn`], so that a process can send τ first: learning is off the loop's
    /// critical path and the result is bit for bit that of [`Self::update`]. A second
    /// `command` without `learn` drops the first one's step. Allocation-free.
    pub fn command(
        &mut self,
        state: &MeasuredState,
        sp: &Setpoint,
    ) -> Result<ControlOutput, ControlUpdateError> {
        self.pending = None;
        let n = self.n;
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
        let dt = match self.last_t {
            Some(t0) if state.t > t0 && state.t - t0 <= 10.0 * self.nominal_dt => state.t - t0,
            _ => self.nominal_dt,
        };
        self.last_t = Some(state.t);

        let mut e = JointVector::zeros();
        let mut ed = JointVector::zeros();
        let mut r = JointVector::zeros();
        for i in 0..n {
            e[i] = sp.q[i] - state.q[i];
            ed[i] = sp.qd[i] - state.qd[i];
            r[i] = ed[i] + self.lambda[i] * e[i];
        }

        // Environment torque the law compensates.
        let mut tau_env = JointVector::zeros();
        match self.cfg.tau_env.source {
            TauEnvSource::Measured => tau_env = state.tau_env,
            TauEnvSource::None => {}
            TauEnvSource::Estimator => {
                if let Some(est) = &mut self.estimator {
                    est.evaluate(&state.q, &state.qd, sp);
                    for i in 0..n {
                        tau_env[i] = est.output(i);
                    }
                }
            }
        }

        let mut network = JointVector::zeros();
        let mut tau = JointVector::zeros();
        match self.law {
            ControlLaw::None | ControlLaw::Pd => {
                for i in 0..n {
                    tau[i] = self.kv[i] * r[i];
                }
            }
            ControlLaw::PdGravity => {
                let g = arm_model::dynamics::gravity(&self.nominal, &state.q);
                for i in 0..n {
                    tau[i] = self.kv[i] * r[i] + g[i];
                }
            }
            ControlLaw::ComputedTorque => {
                let mut a = JointVector::zeros();
                for i in 0..n {
                    a[i] = sp.qdd[i] + self.lambda[i] * ed[i] + self.kv[i] / self.m_hat[i] * r[i];
                }
                tau =
                    arm_model::rnea::rnea_with(&self.nominal, &state.q, &state.qd, &a, self.terms);
            }
            ControlLaw::Rbf | ControlLaw::RbfNoRobust => {
                for i in 0..n {
                    self.x[i] = e[i];
                    self.x[n + i] = ed[i];
                    self.x[2 * n + i] = sp.q[i];
                    self.x[3 * n + i] = sp.qd[i];
                    self.x[4 * n + i] = sp.qdd[i];
                }
                self.net.evaluate(&self.x);
                let robust = self.law == ControlLaw::Rbf;
                for i in 0..n {
                    network[i] = self.net.output(i);
                    tau[i] = network[i] + self.kv[i] * r[i];
                    if robust {
                        tau[i] += self.robust_gain[i] * self.boundary(r[i], self.phi[i]);
                    }
                }
            }
        }
        for i in 0..n {
            tau[i] -= tau_env[i];
        }
        for i in n..MAX_JOINTS {
            tau[i] = 0.0;
        }

        let mut out = ControlOutput {
            tau,
            tau_unsaturated: tau,
            saturated: [false; MAX_JOINTS],
            r,
            network,
        };
        for i in 0..n {
            if !tau[i].is_finite() {
                return Err(ControlUpdateError::NonFiniteOutput { joint: i });
            }
            let lim = self.tau_max[i];
            if tau[i].abs() > lim {
                out.tau[i] = lim.copysign(tau[i]);
                out.saturated[i] = true;
            }
        }

        // Anti-windup is decided after saturation, from what is applied.
        let mut hold = [false; MAX_JOINTS];
        if self.cfg.saturation.anti_windup {
            for i in 0..n {
                hold[i] = out.saturated[i] && r[i] * tau[i] > 0.0;
            }
        }
        self.pending = Some(PendingLearning {
            r,
            hold,
            dt,
            tau_env: state.tau_env,
        });
        Ok(out)
    }

    /// The adaptation half of a cycle (eq. 27 for the RBF laws, and the τ_e estimator) with
    /// what the last [`Self::command`] saw; nothing if there is none. Allocation-free.
    pub fn learn(&mut self) {
        let Some(p) = self.pending.take() else {
            return;
        };
        let n = self.n;
        let adapting = !self.fault || self.cfg.rbf.on_fault == FaultPolicy::Keep;
        if !adapting {
            return;
        }
        if matches!(self.law, ControlLaw::Rbf | ControlLaw::RbfNoRobust) {
            self.net.adapt(
                &self.gamma[..n],
                &p.r.as_slice()[..n],
                self.cfg.rbf.leakage,
                p.dt,
                &p.hold[..n],
            );
        }
        if let Some(est) = &mut self.estimator {
            est.adapt(&p.tau_env, p.dt);
        }
    }

    /// The boundary layer s(r) replacing sgn(r) (φ = 0: sgn).
    #[inline]
    fn boundary(&self, r: f64, phi: f64) -> f64 {
        if phi <= 0.0 {
            if r > 0.0 {
                1.0
            } else if r < 0.0 {
                -1.0
            } else {
                0.0
            }
        } else {
            match self.cfg.robust.boundary {
                BoundaryLayer::Sat => (r / phi).clamp(-1.0, 1.0),
                BoundaryLayer::Tanh => (r / phi).tanh(),
            }
        }
    }
}

/// The nominal model: `robot` with link masses × `mass_scale` and inertia tensors ×
/// `inertia_scale` (geometry, friction, armature and limits unchanged).
pub fn nominal_model(robot: &Robot, mass_scale: f64, inertia_scale: f64) -> Robot {
    robot.scaled(mass_scale, inertia_scale)
}

fn to_vector(a: &[f64; MAX_JOINTS], n: usize) -> JointVector {
    let mut v = JointVector::zeros();
    for i in 0..n {
        v[i] = a[i];
    }
    v
}

/// Input scales (length 5n) from the configuration and, for the automatic ones, the trajectory.
fn default_scale(n: usize, cfg: &ControllerConfig, trajectory: Option<&Trajectory>) -> Vec<f64> {
    let mut s = vec![0.0; 5 * n];
    default_scale_into(&mut s, n, cfg, trajectory);
    s
}

fn default_scale_into(
    s: &mut [f64],
    n: usize,
    cfg: &ControllerConfig,
    trajectory: Option<&Trajectory>,
) {
    let sc = &cfg.rbf.scale;
    let mut peak = [[0.0f64; MAX_JOINTS]; 3];
    if let Some(t) = trajectory {
        let samples = 400usize;
        let total = t.duration_s();
        for k in 0..=samples {
            let sp = t.sample_at(total * k as f64 / samples as f64);
            for i in 0..n {
                peak[0][i] = peak[0][i].max(sp.q[i].abs());
                peak[1][i] = peak[1][i].max(sp.qd[i].abs());
                peak[2][i] = peak[2][i].max(sp.qdd[i].abs());
            }
        }
    }
    let pick = |given: f64, peak: f64, floor: f64| {
        if given > 0.0 {
            given
        } else {
            peak.max(floor)
        }
    };
    for i in 0..n {
        s[i] = sc.e;
        s[n + i] = sc.ed;
        s[2 * n + i] = pick(sc.q, peak[0][i], 0.5);
        s[3 * n + i] = pick(sc.qd, peak[1][i], 0.5);
        s[4 * n + i] = pick(sc.qdd, peak[2][i], 1.0);
    }
}

#[cfg(test)]
#[allow(clippy::field_reassign_with_default)]
mod tests {
    use super::*;
    use crate::config::{GainScaling, JointGains};

    fn robot() -> Robot {
        Robot::builtin("planar2").unwrap()
    }

    fn hold(q: &[f64]) -> Setpoint {
        let mut sp = Trajectory::empty(q.len()).sample_at(0.0);
        sp.q[..q.len()].copy_from_slice(q);
        sp
    }

    fn fixed(law: ControlLaw) -> ControllerConfig {
        let mut cfg = ControllerConfig::default();
        cfg.law = law;
        cfg.gain_scaling = GainScaling::Fixed;
        cfg.kv = JointGains::PerJoint(vec![10.0, 5.0]);
        cfg.lambda = JointGains::Scalar(20.0);
        cfg
    }

    fn state(q: &[f64], qd: &[f64]) -> MeasuredState {
        let mut s = MeasuredState::at_rest(0.0, &robot());
        s.q.as_mut_slice()[..q.len()].copy_from_slice(q);
        s.qd.as_mut_slice()[..qd.len()].copy_from_slice(qd);
        s
    }

    #[test]
    fn command_then_learn_is_update_bit_for_bit_and_learning_waits_for_learn() {
        let cfg = fixed(ControlLaw::Rbf);
        let mut whole = Controller::new(&cfg, &robot(), 1000.0).unwrap();
        let mut split = Controller::new(&cfg, &robot(), 1000.0).unwrap();
        for k in 0..200 {
            let mut s = state(&[0.02 * (k as f64 * 0.1).sin(), -0.01], &[0.1, 0.0]);
            s.t = k as f64 * 1e-3;
            let sp = hold(&[0.0, 0.0]);
            let a = whole.update(&s, &sp).unwrap();
            let before = split.network().weight_norm();
            let b = split.command(&s, &sp).unwrap();
            assert_eq!(
                split.network().weight_norm(),
                before,
                "learned before learn()"
            );
            split.learn();
            assert_eq!(a.tau, b.tau, "cycle {k}");
        }
        assert!(whole.network().weight_norm() > 0.0);
        assert_eq!(whole.network().weights(0), split.network().weights(0));
        assert_eq!(whole.network().weights(1), split.network().weights(1));
    }

    #[test]
    fn pd_is_kv_times_the_filtered_error_minus_the_environment_torque() {
        let mut sut = Controller::new(&fixed(ControlLaw::Pd), &robot(), 1000.0).unwrap();
        let mut s = state(&[0.0, 0.01], &[0.1, 0.0]);
        s.tau_env[0] = 0.5;
        let out = sut.update(&s, &hold(&[0.0, 0.0])).unwrap();
        // r = ė + Λe: joint 1: −0.1; joint 2: 20 · (−0.01) = −0.2
        assert!((out.r[0] + 0.1).abs() < 1e-12 && (out.r[1] + 0.2).abs() < 1e-12);
        assert!((out.tau[0] - (10.0 * -0.1 - 0.5)).abs() < 1e-12);
        assert!((out.tau[1] - 5.0 * -0.2).abs() < 1e-12);
        assert_eq!(out.tau[2], 0.0);
    }

    #[test]
    fn torque_is_saturated_at_the_robot_limits_and_flagged() {
        let mut sut = Controller::new(&fixed(ControlLaw::Pd), &robot(), 1000.0).unwrap();
        let out = sut
            .update(&state(&[-1.0, 0.0], &[0.0, 0.0]), &hold(&[0.0, 0.0]))
            .unwrap();
        let limit = robot().joints[0].limits.tau_max;
        assert_eq!(out.tau[0], limit);
        assert!(out.saturated[0] && !out.saturated[1]);
        assert!(out.tau_unsaturated[0] > limit);
    }

    #[test]
    fn non_finite_input_gives_no_torque() {
        let mut sut = Controller::new(&fixed(ControlLaw::Rbf), &robot(), 1000.0).unwrap();
        let err = sut
            .update(&state(&[f64::NAN, 0.0], &[0.0, 0.0]), &hold(&[0.0, 0.0]))
            .unwrap_err();
        assert_eq!(err, ControlUpdateError::NonFiniteInput { joint: 0 });
    }

    #[test]
    fn the_boundary_layer_is_linear_inside_and_sgn_when_phi_is_zero() {
        let mut cfg = fixed(ControlLaw::Rbf);
        cfg.robust.limit_slope = false;
        cfg.rbf.gamma = 0.0;
        let mut sut = Controller::new(&cfg, &robot(), 1000.0).unwrap();
        // r_2 = Λ e = 20 · 0.001 = 0.02 < φ = 0.05: robust term 1.5 · 0.4
        let out = sut
            .update(&state(&[0.0, -0.001], &[0.0, 0.0]), &hold(&[0.0, 0.0]))
            .unwrap();
        assert!(
            (out.tau[1] - (5.0 * 0.02 + 1.5 * 0.4)).abs() < 1e-9,
            "{}",
            out.tau[1]
        );
        cfg.robust.phi = 0.0;
        let mut sut = Controller::new(&cfg, &robot(), 1000.0).unwrap();
        let out = sut
            .update(&state(&[0.0, -0.001], &[0.0, 0.0]), &hold(&[0.0, 0.0]))
            .unwrap();
        assert!(
            (out.tau[1] - (5.0 * 0.02 + 1.5)).abs() < 1e-9,
            "{}",
            out.tau[1]
        );
    }

    #[test]
    fn a_saturated_joint_does_not_learn_in_the_direction_it_is_stuck() {
        let mut cfg = fixed(ControlLaw::Rbf);
        cfg.rbf.adaptation = AdaptationScaling::Uniform;
        cfg.rbf.gamma = 100.0;
        let mut sut = Controller::new(&cfg, &robot(), 1000.0).unwrap();
        // joint 1 far off (saturated), joint 2 slightly off (not saturated)
        let s = state(&[-1.0, -0.001], &[0.0, 0.0]);
        for _ in 0..10 {
            sut.update(&s, &hold(&[0.0, 0.0])).unwrap();
        }
        let net = sut.network();
        assert!(
            net.weights(0).iter().all(|w| *w == 0.0),
            "saturated joint learned"
        );
        assert!(
            net.weights(1).iter().any(|w| *w != 0.0),
            "free joint did not learn"
        );
        cfg.saturation.anti_windup = false;
        let mut sut = Controller::new(&cfg, &robot(), 1000.0).unwrap();
        sut.update(&s, &hold(&[0.0, 0.0])).unwrap();
        assert!(sut.network().weights(0).iter().any(|w| *w != 0.0));
    }

    #[test]
    fn on_fault_the_weights_freeze_keep_adapting_or_reset_as_configured() {
        let s = state(&[0.0, -0.001], &[0.0, 0.0]);
        let sp = hold(&[0.0, 0.0]);
        let mut norms = Vec::new();
        for policy in [FaultPolicy::Freeze, FaultPolicy::Keep, FaultPolicy::Reset] {
            let mut cfg = fixed(ControlLaw::Rbf);
            cfg.rbf.on_fault = policy;
            let mut sut = Controller::new(&cfg, &robot(), 1000.0).unwrap();
            for _ in 0..5 {
                sut.update(&s, &sp).unwrap();
            }
            let before = sut.network().weight_norm();
            assert!(before > 0.0);
            sut.set_fault(true);
            for _ in 0..5 {
                sut.update(&s, &sp).unwrap();
            }
            norms.push((before, sut.network().weight_norm()));
        }
        assert_eq!(norms[0].0, norms[0].1, "freeze changed Ŵ");
        assert!(norms[1].1 > norms[1].0, "keep stopped adapting");
        assert_eq!(norms[2].1, 0.0, "reset kept Ŵ");
    }

    #[test]
    fn computed_torque_with_the_exact_model_on_the_path_is_inverse_dynamics() {
        let mut cfg = ControllerConfig::default();
        cfg.law = ControlLaw::ComputedTorque;
        cfg.saturation.torque_limits = vec![1e6, 1e6];
        let r = robot();
        let mut sut = Controller::new(&cfg, &r, 1000.0).unwrap();
        let mut sp = hold(&[0.3, -0.2]);
        sp.qd[0] = 0.5;
        sp.qdd[1] = 2.0;
        let s = state(&[0.3, -0.2], &[0.5, 0.0]);
        let out = sut.update(&s, &sp).unwrap();
        let expected = arm_model::rnea::rnea(&r, &s.q, &s.qd, &to_vector(&sp.qdd, 2));
        assert!(
            (out.tau - expected).norm() < 1e-9,
            "{} vs {}",
            out.tau,
            expected
        );
    }

    #[test]
    fn prepare_places_the_centres_on_the_trajectory_every_spacing() {
        let mut t = Trajectory::empty(2);
        t.id = 7;
        t.n_segments = 2;
        t.durations[0] = 1.0;
        t.durations[1] = 1.0;
        let mut sut = Controller::new(&ControllerConfig::default(), &robot(), 1000.0).unwrap();
        assert_eq!(sut.network().nodes(), 7, "generic grid before a trajectory");
        sut.prepare(&t);
        assert_eq!(sut.network().nodes(), 5, "2 s every 0.5 s");
    }
}
