//! [`Plant`]: the rigid-body physics of the simulated "true" robot.
//!
//! Integrates `M(q) q̈ + C(q, q̇) q̇ + G(q) + F(q̇) + d_s(t) = τ + τ_e(q, q̇)` with the classic
//! fourth-order Runge–Kutta method, `substeps` steps per control period (or `smooth_substeps`
//! where the motion allows it, see [`crate::PlantConfig::smooth_substeps`]), the commanded
//! torque held constant over the period (zero-order hold) after saturation at the robot's
//! torque limits. The accelerations come from [`arm_model::dynamics::FactoredDynamics`] with
//! every term (gravity, friction, armature).
//!
//! The first RK4 stage of a period is at the period's start state, which the torque does not
//! change: [`Plant::prepare`] computes everything of it but the torque (M factored, the bias,
//! the environment and the disturbance), so a loop can do that while it waits for the command.
//!
//! Joint position limits are hard stops: after every substep a joint past a limit is put back
//! on it and its velocity into the stop is zeroed, so no step, however large, tunnels through.
//! The brake ([`Plant::set_held`]) locks the joints: q fixed, q̇ = 0, no torque applied.
//!
//! # Examples
//!
//! ```no_run
//! use arm_model::{JointVector, Robot};
//! use arm_plant::{Plant, PlantConfig};
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let robot = Robot::builtin("paper6")?;
//! let mut plant = Plant::new(&robot, &PlantConfig::default(), JointVector::zeros())?;
//! plant.step(&JointVector::zeros(), 1e-3); // one 1 ms control period, falling under gravity
//! println!("t = {} s, q2 = {} rad", plant.time_s(), plant.q()[1]);
//! # Ok(()) }
//! ```

use crate::config::{PlantConfig, PlantConfigError};
use crate::disturbance::DisturbanceSet;
use crate::environment::EnvironmentModel;
use crate::sensors::{Measurement, SensorModel};
use crate::JointVector;
use arm_model::dynamics::{forward_dynamics, FactoredDynamics};
use arm_model::rnea::Terms;
use arm_model::{Robot, Vec3};

/// Where `smooth_substeps` apply: every joint with Coulomb friction at |q̇| ≥ this many times
/// the robot's `coulomb_smoothing`, the same direction at both ends of the period. Measured
/// in the paper scenario against the 8-substep reference, with `smooth_substeps = 1` and
/// `substeps = 2`: at 1 (73 % of the periods in one step) the run tracks within 4.4 nrad of
/// the reference, as 2 substeps everywhere do (4.3 nrad); at 0.5 (79 %) 17 nrad, at 0 (only a
/// change of direction, 96 %) 97 nrad. The approach is the same (4.4 µrad) at every band: its
/// saturated periods take `substeps`.
pub const SMOOTH_BAND: f64 = 1.0;

/// The τ-independent part of a period's first RK4 stage, at the state it was computed for.
#[derive(Debug, Clone, Copy)]
struct FirstStage {
    dynamics: FactoredDynamics,
    /// τ_e − d_s at the period's start, N·m.
    external: JointVector,
}

/// The simulated robot: state, true parameters, disturbance, environment and sensors.
#[derive(Debug, Clone)]
pub struct Plant {
    robot: Robot,
    n: usize,
    substeps: u32,
    smooth_substeps: u32,
    tau_max: JointVector,
    q_min: JointVector,
    q_max: JointVector,
    disturbance: DisturbanceSet,
    environment: EnvironmentModel,
    sensors: SensorModel,
    t: f64,
    q: JointVector,
    qd: JointVector,
    tau_applied: JointVector,
    tau_env: JointVector,
    tau_dist: JointVector,
    held: bool,
    at_limit: bool,
    diverged: bool,
    /// [`Plant::prepare`]'s work for the current state, until the state changes.
    first_stage: Option<FirstStage>,
    /// Control periods integrated with `smooth_substeps` (the rest with `substeps`).
    smooth_periods: u64,
}

/// The true robot: `description` scaled (`Robot::scaled(mass_scale, inertia_scale)`: link
/// masses and inertias), then the payload added (`Robot::with_payload`: a point mass in the
/// flange frame merged into the last link).
pub fn true_robot(description: &Robot, cfg: &PlantConfig) -> Robot {
    let mut robot = description.clone();
    if cfg.mass_scale != 1.0 || cfg.inertia_scale != 1.0 {
        robot = robot.scaled(cfg.mass_scale, cfg.inertia_scale);
    }
    if let Some(p) = &cfg.payload {
        robot = robot.with_payload(p.mass_kg, Vec3::from(p.com_m));
    }
    robot
}

impl Plant {
    /// A plant for the true robot built from `description` and `cfg`, at rest at `q0` (rad).
    /// Fails if the configuration is invalid for this robot or `q0` is outside the joint limits.
    pub fn new(
        description: &Robot,
        cfg: &PlantConfig,
        q0: JointVector,
    ) -> Result<Plant, PlantConfigError> {
        let n = description.n();
        cfg.validate_for(n)?;
        let robot = true_robot(description, cfg);
        let mut tau_max = JointVector::zeros();
        let mut q_min = JointVector::zeros();
        let mut q_max = JointVector::zeros();
        let mut q = JointVector::zeros();
        for (j, joint) in robot.joints.iter().enumerate() {
            let l = &joint.limits;
            tau_max[j] = l.tau_max;
            q_min[j] = l.q_min;
            q_max[j] = l.q_max;
            let v = q0[j];
            if !v.is_finite() || v < l.q_min || v > l.q_max {
                return Err(PlantConfigError::InitialOutsideLimits {
                    joint: j + 1,
                    q_rad: v,
                    q_min: l.q_min,
                    q_max: l.q_max,
                });
            }
            q[j] = v;
        }
        let mut plant = Plant {
            n,
            substeps: cfg.substeps,
            smooth_substeps: cfg.smooth_substeps.unwrap_or(cfg.substeps),
            tau_max,
            q_min,
            q_max,
            disturbance: DisturbanceSet::new(&cfg.disturbance, n),
            environment: EnvironmentModel::new(&cfg.environment),
            sensors: SensorModel::new(&cfg.sensors, n),
            t: 0.0,
            q,
            qd: JointVector::zeros(),
            tau_applied: JointVector::zeros(),
            tau_env: JointVector::zeros(),
            tau_dist: JointVector::zeros(),
            held: false,
            at_limit: false,
            diverged: false,
            first_stage: None,
            smooth_periods: 0,
            robot,
        };
        plant.tau_env = plant.env_torque(&plant.q, &plant.qd);
        plant.tau_dist = plant.disturbance.at(0.0);
        plant.at_limit = plant.on_a_limit();
        plant.sense(true);
        Ok(plant)
    }

    /// Advances one control period of `dt` seconds with the commanded torque `tau` (N·m),
    /// saturated at the torque limits and held over the period's RK4 steps (`substeps`, or
    /// `smooth_substeps` where they are as accurate). While the brake is on, the joints stay
    /// locked and no torque is applied. Allocation-free.
    pub fn step(&mut self, tau: &JointVector, dt: f64) {
        let mut tau_sat = JointVector::zeros();
        let mut saturated = false;
        for j in 0..self.n {
            tau_sat[j] = tau[j].clamp(-self.tau_max[j], self.tau_max[j]);
            saturated |= tau_sat[j] != tau[j];
        }
        let t0 = self.t;
        if self.held {
            self.qd = JointVector::zeros();
            self.tau_applied = JointVector::zeros();
        } else {
            self.tau_applied = tau_sat;
            let q_prev = self.q;
            let first = self
                .first_stage
                .take()
                .unwrap_or_else(|| self.first_stage_at(t0));
            let mut k1a = first.dynamics.accel(&(tau_sat + first.external));
            let substeps = if !saturated && self.smooth(&k1a, dt) {
                self.smooth_periods += 1;
                self.smooth_substeps
            } else {
                self.substeps
            };
            let h = dt / substeps as f64;
            for s in 0..substeps {
                let ts = t0 + s as f64 * h;
                if s > 0 {
                    k1a = self.accel(ts, &self.q, &self.qd, &tau_sat);
                }
                self.rk4(ts, h, &k1a, &tau_sat);
                self.clamp_to_limits();
            }
            let finite = (0..self.n).all(|j| self.q[j].is_finite() && self.qd[j].is_finite());
            if !finite {
                // Keep the last good state, lock the joints and report the divergence.
                self.q = q_prev;
                self.qd = JointVector::zeros();
                self.diverged = true;
                self.held = true;
            }
        }
        self.t = t0 + dt;
        self.disturbance.advance(dt);
        self.tau_dist = self.disturbance.at(self.t);
        self.tau_env = self.env_torque(&self.q, &self.qd);
        self.at_limit = self.on_a_limit();
        self.sense(false);
    }

    /// Does the torque-independent part of the next [`Plant::step`] now (M factored and the
    /// bias at the current state, the environment and the disturbance), so that the step
    /// itself is shorter: for a loop to call while it waits for the command. The step's
    /// result is the same bit for bit. Nothing to do while the brake is on.
    pub fn prepare(&mut self) {
        if !self.held && self.first_stage.is_none() {
            self.first_stage = Some(self.first_stage_at(self.t));
        }
    }

    fn first_stage_at(&self, t: f64) -> FirstStage {
        FirstStage {
            dynamics: FactoredDynamics::new(&self.robot, &self.q, &self.qd, Terms::ALL),
            external: self.external(t, &self.q, &self.qd),
        }
    }

    /// True if `smooth_substeps` integrate the coming period as well as `substeps` would,
    /// given the first stage's acceleration `a0` (rad/s²) and the period `dt` (s): no joint
    /// with Coulomb friction in or across the band around q̇ = 0 (at the start and as
    /// predicted for the end, q̇ + a0·dt), and none able to reach a position limit.
    fn smooth(&self, a0: &JointVector, dt: f64) -> bool {
        if self.smooth_substeps == self.substeps {
            return false;
        }
        let band = SMOOTH_BAND * self.robot.coulomb_smoothing;
        self.robot.joints.iter().enumerate().all(|(j, joint)| {
            let (v0, v1) = (self.qd[j], self.qd[j] + a0[j] * dt);
            let frictionless = joint.coulomb_pos == 0.0 && joint.coulomb_neg == 0.0;
            let clear = frictionless || (v0 * v1 > 0.0 && v0.abs().min(v1.abs()) >= band);
            // The furthest the joint can get within the period, either way.
            let reach = v0.abs().max(v1.abs()) * dt + 0.5 * a0[j].abs() * dt * dt;
            clear && self.q[j] - reach > self.q_min[j] && self.q[j] + reach < self.q_max[j]
        })
    }

    /// Control periods integrated with `smooth_substeps` so far (the others with `substeps`).
    pub fn smooth_periods(&self) -> u64 {
        self.smooth_periods
    }

    /// One RK4 step of length `h` from time `t` with the torque `tau` held, `k1a` the
    /// acceleration at its start.
    #[inline]
    fn rk4(&mut self, t: f64, h: f64, k1a: &JointVector, tau: &JointVector) {
        let (q, v) = (self.q, self.qd);
        let k1v = v;
        let q2 = q + k1v * (0.5 * h);
        let v2 = v + k1a * (0.5 * h);
        let k2a = self.accel(t + 0.5 * h, &q2, &v2, tau);
        let q3 = q + v2 * (0.5 * h);
        let v3 = v + k2a * (0.5 * h);
        let k3a = self.accel(t + 0.5 * h, &q3, &v3, tau);
        let q4 = q + v3 * h;
        let v4 = v + k3a * h;
        let k4a = self.accel(t + h, &q4, &v4, tau);
        self.q = q + (k1v + v2 * 2.0 + v3 * 2.0 + v4) * (h / 6.0);
        self.qd = v + (k1a + k2a * 2.0 + k3a * 2.0 + k4a) * (h / 6.0);
    }

    /// τ_e(q, q̇) − d_s(t), N·m: what acts on the joints besides the command.
    #[inline]
    fn external(&self, t: f64, q: &JointVector, qd: &JointVector) -> JointVector {
        let mut net = JointVector::zeros();
        if !self.environment.is_none() {
            net += self.environment.torque(&self.robot, q, qd);
        }
        if !self.disturbance.is_none() {
            net -= self.disturbance.at(t);
        }
        net
    }

    /// q̈ = M⁻¹ (τ + τ_e − d_s − C q̇ − G − F).
    #[inline]
    fn accel(&self, t: f64, q: &JointVector, qd: &JointVector, tau: &JointVector) -> JointVector {
        forward_dynamics(
            &self.robot,
            q,
            qd,
            &(tau + self.external(t, q, qd)),
            Terms::ALL,
        )
    }

    fn env_torque(&self, q: &JointVector, qd: &JointVector) -> JointVector {
        self.environment.torque(&self.robot, q, qd)
    }

    fn clamp_to_limits(&mut self) {
        for j in 0..self.n {
            if self.q[j] <= self.q_min[j] {
                self.q[j] = self.q_min[j];
                if self.qd[j] < 0.0 {
                    self.qd[j] = 0.0;
                }
            } else if self.q[j] >= self.q_max[j] {
                self.q[j] = self.q_max[j];
                if self.qd[j] > 0.0 {
                    self.qd[j] = 0.0;
                }
            }
        }
    }

    fn on_a_limit(&self) -> bool {
        (0..self.n).any(|j| self.q[j] <= self.q_min[j] || self.q[j] >= self.q_max[j])
    }

    fn sense(&mut self, first: bool) {
        let truth = Measurement {
            q: self.q,
            qd: self.qd,
            tau: self.tau_applied,
            tau_env: self.tau_env,
        };
        self.sensors.sample(&truth, first);
    }

    /// Engages (`true`) or releases the brake. Engaging stops the joints at once.
    pub fn set_held(&mut self, held: bool) {
        if held != self.held {
            self.first_stage = None;
        }
        if held {
            self.qd = JointVector::zeros();
            self.tau_applied = JointVector::zeros();
        }
        self.held = held;
    }

    /// True while the brake locks the joints.
    pub fn is_held(&self) -> bool {
        self.held
    }

    /// True once a step produced a non-finite state (the plant then holds the last good one).
    pub fn diverged(&self) -> bool {
        self.diverged
    }

    /// True if a joint sits on a position limit (hard stop).
    pub fn at_limit(&self) -> bool {
        self.at_limit
    }

    /// Simulated time, s (0 at start, +dt per step).
    pub fn time_s(&self) -> f64 {
        self.t
    }

    /// True joint positions, rad.
    pub fn q(&self) -> &JointVector {
        &self.q
    }

    /// True joint velocities, rad/s.
    pub fn qd(&self) -> &JointVector {
        &self.qd
    }

    /// Torque applied during the last step (after saturation; zero while held), N·m.
    pub fn tau_applied(&self) -> &JointVector {
        &self.tau_applied
    }

    /// Environment torque τ_e at the current state, N·m.
    pub fn tau_env(&self) -> &JointVector {
        &self.tau_env
    }

    /// Disturbance d_s at the current time, N·m (robot side: it opposes τ).
    pub fn tau_disturbance(&self) -> &JointVector {
        &self.tau_dist
    }

    /// What the sensors report for the current tick (quantization, noise, delay applied).
    pub fn measure(&self) -> &Measurement {
        self.sensors.output()
    }

    /// The true robot (description, scaling and payload) the plant integrates.
    pub fn true_robot(&self) -> &Robot {
        &self.robot
    }

    /// Number of joints.
    pub fn n(&self) -> usize {
        self.n
    }

    /// The torque limits, N·m.
    pub fn tau_max(&self) -> &JointVector {
        &self.tau_max
    }

    /// Sets the true state (test set-ups; q is clamped to the limits, the brake is unchanged).
    pub fn set_state(&mut self, q: &JointVector, qd: &JointVector) {
        self.q = *q;
        self.qd = *qd;
        self.first_stage = None;
        self.clamp_to_limits();
        self.tau_env = self.env_torque(&self.q, &self.qd);
        self.at_limit = self.on_a_limit();
        self.sense(true);
    }
}
