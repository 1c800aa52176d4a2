//! The sensor model: encoder quantization, seeded Gaussian noise, an optional one-cycle delay.

use crate::config::SensorConfig;
use crate::disturbance::standard_normal;
use crate::JointVector;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// What the sensors report for one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measurement {
    /// Measured joint positions, rad.
    pub q: JointVector,
    /// Measured joint velocities, rad/s.
    pub qd: JointVector,
    /// Measured (applied) joint torque, N·m.
    pub tau: JointVector,
    /// Measured environment torque τ_e, N·m.
    pub tau_env: JointVector,
}

impl Measurement {
    /// All zeros.
    pub fn zeros() -> Self {
        Measurement {
            q: JointVector::zeros(),
            qd: JointVector::zeros(),
            tau: JointVector::zeros(),
            tau_env: JointVector::zeros(),
        }
    }
}

/// Turns the true state into a measurement, one call per tick.
#[derive(Debug, Clone)]
pub struct SensorModel {
    cfg: SensorConfig,
    n: usize,
    rng: ChaCha8Rng,
    current: Measurement,
    previous: Measurement,
}

impl SensorModel {
    /// A sensor model for `n` joints.
    pub fn new(cfg: &SensorConfig, n_joints: usize) -> Self {
        SensorModel {
            cfg: *cfg,
            n: n_joints,
            rng: ChaCha8Rng::seed_from_u64(cfg.seed),
            current: Measurement::zeros(),
            previous: Measurement::zeros(),
        }
    }

    /// Samples the true values of this tick. The first call fills the delay line too.
    pub fn sample(&mut self, truth: &Measurement, first: bool) {
        let mut m = *truth;
        let res = self.cfg.encoder_resolution_rad;
        for j in 0..self.n {
            if self.cfg.position_noise_rad > 0.0 {
                m.q[j] += self.cfg.position_noise_rad * standard_normal(&mut self.rng);
            }
            if res > 0.0 {
                m.q[j] = res * (m.q[j] / res).round();
            }
            if self.cfg.velocity_noise_rad_s > 0.0 {
                m.qd[j] += self.cfg.velocity_noise_rad_s * standard_normal(&mut self.rng);
            }
        }
        self.previous = if first { m } else { self.current };
        self.current = m;
    }

    /// The measurement to publish: this tick's, or the previous tick's with the delay on.
    pub fn output(&self) -> &Measurement {
        if self.cfg.delay_one_cycle {
            &self.previous
        } else {
            &self.current
        }
    }
}
