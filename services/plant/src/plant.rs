//! [`Plant`]: the rigid-body physics of the simulated "true" robot.
//!
//! Integrates `M(q) q̈ + C(q, q̇) q̇ + G(q) + F(q̇) + d_s(t) = τ + τ_e(q, q̇)` with the classic
//! fourth-order Runge–Kutta method, `substeps` steps per control period, the commanded torque
//! held constant over the period (zero-order hold) after saturation at the robot's torque
//! limits. The accelerations come from [`arm_model::dynamics::forward_dynamics`] with every term
//! (gravity, friction, armature).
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
use arm_model::dynamics::forward_dynamics;
use arm_model::rnea::Terms;
use arm_model::{Robot, Vec3};

/// The simulated robot: state, true parameters, disturbance, environment and sensors.
#[derive(Debug, Clone)]
pub struct Plant {
    robot: Robot,
    n: usize,
    substeps: u32,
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
            robot,
        };
        plant.tau_env = plant.env_torque(&plant.q, &plant.qd);
        plant.tau_dist = plant.disturbance.at(0.0);
        plant.at_limit = plant.on_a_limit();
        plant.sense(true);
        Ok(plant)
    }

    /// Advances one control period of `dt` seconds with the commanded torque `tau` (N·m),
    /// saturated at the torque limits and held over the `substeps` RK4 steps. While the brake
    /// is on, the joints stay locked and no torque is applied. Allocation-free.
    pub fn step(&mut self, tau: &JointVector, dt: f64) {
        let mut tau_sat = JointVector::zeros();
        for j in 0..self.n {
            tau_sat[j] = tau[j].clamp(-self.tau_max[j], self.tau_max[j]);
        }
        let t0 = self.t;
        if self.held {
            self.qd = JointVector::zeros();
            self.tau_applied = JointVector::zeros();
        } else {
            self.tau_applied = tau_sat;
            let q_prev = self.q;
            let h = dt / self.substeps as f64;
            for s in 0..self.substeps {
                let ts = t0 + s as f64 * h;
                self.rk4(ts, h, &tau_sat);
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

    /// One RK4 step of length `h` from time `t` with the torque `tau` held.
    #[inline]
    fn rk4(&mut self, t: f64, h: f64, tau: &JointVector) {
        let (q, v) = (self.q, self.qd);
        let k1v = v;
        let k1a = self.accel(t, &q, &v, tau);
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

    /// q̈ = M⁻¹ (τ + τ_e − d_s − C q̇ − G − F).
    #[inline]
    fn accel(&self, t: f64, q: &JointVector, qd: &JointVector, tau: &JointVector) -> JointVector {
        let mut net = *tau;
        if !self.environment.is_none() {
            net += self.environment.torque(&self.robot, q, qd);
        }
        if !self.disturbance.is_none() {
            net -= self.disturbance.at(t);
        }
        forward_dynamics(&self.robot, q, qd, &net, Terms::ALL)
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
        self.clamp_to_limits();
        self.tau_env = self.env_torque(&self.q, &self.qd);
        self.at_limit = self.on_a_limit();
        self.sense(true);
    }
}
