//! The disturbance torque d_s per joint (sinusoid, step, seeded band-limited noise).
//!
//! The time-continuous models (sinusoid, step) are evaluated at every RK4 stage time; the noise
//! is a discrete first-order Gauss–Markov process advanced once per control period and held
//! over its substeps, so a run is reproducible bit for bit from its seeds.

use crate::config::Disturbance;
use crate::{JointVector, MAX_JOINTS};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// One standard normal sample (Box–Muller; allocation-free).
pub(crate) fn standard_normal(rng: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = 1.0 - rng.gen::<f64>(); // (0, 1]
    let u2: f64 = rng.gen::<f64>();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// The disturbance models of every joint with their noise state.
#[derive(Debug, Clone)]
pub struct DisturbanceSet {
    models: [Disturbance; MAX_JOINTS],
    rngs: [Option<ChaCha8Rng>; MAX_JOINTS],
    noise: JointVector,
}

impl DisturbanceSet {
    /// Builds the set from one model per joint (an empty list means none).
    pub fn new(models: &[Disturbance], n_joints: usize) -> Self {
        let mut set = DisturbanceSet {
            models: [Disturbance::None; MAX_JOINTS],
            rngs: Default::default(),
            noise: JointVector::zeros(),
        };
        for (j, m) in models.iter().enumerate().take(n_joints.min(MAX_JOINTS)) {
            set.models[j] = *m;
            if let Disturbance::Noise {
                std_dev_nm, seed, ..
            } = *m
            {
                // Each joint's stream is its own: the seed plus the joint index.
                let mut rng = ChaCha8Rng::seed_from_u64(seed.wrapping_add(j as u64));
                set.noise[j] = std_dev_nm * standard_normal(&mut rng);
                set.rngs[j] = Some(rng);
            }
        }
        set
    }

    /// True if no joint has a disturbance.
    pub fn is_none(&self) -> bool {
        self.models.iter().all(|m| matches!(m, Disturbance::None))
    }

    /// d_s(t), N·m (noise: the value held over the current control period).
    #[inline]
    pub fn at(&self, t: f64) -> JointVector {
        let mut d = JointVector::zeros();
        for (j, m) in self.models.iter().enumerate() {
            d[j] = match *m {
                Disturbance::None => 0.0,
                Disturbance::Sinusoid {
                    amplitude_nm,
                    frequency_hz,
                    phase_rad,
                } => amplitude_nm * (std::f64::consts::TAU * frequency_hz * t + phase_rad).sin(),
                Disturbance::Step { at_s, magnitude_nm } => {
                    if t >= at_s {
                        magnitude_nm
                    } else {
                        0.0
                    }
                }
                Disturbance::Noise { .. } => self.noise[j],
            };
        }
        d
    }

    /// Advances the noise processes by one control period `dt` (s).
    #[inline]
    pub fn advance(&mut self, dt: f64) {
        for j in 0..MAX_JOINTS {
            if let (
                Disturbance::Noise {
                    std_dev_nm,
                    bandwidth_hz,
                    ..
                },
                Some(rng),
            ) = (self.models[j], self.rngs[j].as_mut())
            {
                let a = (-std::f64::consts::TAU * bandwidth_hz * dt).exp();
                let w = standard_normal(rng);
                self.noise[j] = a * self.noise[j] + (1.0 - a * a).sqrt() * std_dev_nm * w;
            }
        }
    }
}
