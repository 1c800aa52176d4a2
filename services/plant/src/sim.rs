//! [`SimulatedArm`]: the rigid-body [`Plant`] as the [`Hardware`] that closes the loop, and
//! [`PlantCore`], the loop core around it.
//!
//! The simulator's machine is simple: power on releases the brake and applies the torque from
//! the same cycle (no enabling sequence), power off (or a quick stop) engages the brake at once.
//! Its only fault of its own is numerical divergence (`NumericalFault`). Every other reaction —
//! the command gate, the watchdog, the latch and reset, operator requests — is the shared
//! [`arm_loop::LoopCore`]'s, the same as on the cabinet.
//!
//! # Examples
//!
//! ```no_run
//! use arm_interfaces::{ControlLaw, JointCommand, OperatorCommand};
//! use arm_model::{JointVector, Robot};
//! use arm_plant::{plant_core, Plant, PlantConfig};
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let robot = Robot::builtin("paper6")?;
//! let cfg = PlantConfig::default();
//! let plant = Plant::new(&robot, &cfg, JointVector::zeros())?;
//! let mut core = plant_core(plant, &cfg, 1000.0, true);
//! core.operator(OperatorCommand::Enable as u32)?;
//! for k in 0..100u64 {
//!     let state = *core.state(); // publish this
//!     let mut cmd = JointCommand::zeroed(state.n(), ControlLaw::None);
//!     cmd.seq = k;
//!     cmd.state_seq = state.seq;
//!     core.offer(&cmd)?; // the controller's answer
//!     core.tick();
//! }
//! # Ok(()) }
//! ```

use crate::config::PlantConfig;
use crate::{JointVector, Plant};
use arm_interfaces::{FaultCode, MAX_JOINTS};
use arm_loop::PowerRequest;
use arm_loop::{Actuation, Feedback, Hardware, HardwareFault, LoopCore, LoopSettings, Power};

/// The simulator as loop hardware; see the module doc.
#[derive(Debug, Clone)]
pub struct SimulatedArm {
    plant: Plant,
    period_ns: u64,
    steps: u64,
    divergence_reported: bool,
}

impl SimulatedArm {
    /// `plant` stepped every `period_ns`, brake engaged.
    pub fn new(mut plant: Plant, period_ns: u64) -> Self {
        plant.set_held(true);
        SimulatedArm {
            plant,
            period_ns,
            steps: 0,
            divergence_reported: false,
        }
    }

    /// The simulated plant.
    pub fn plant(&self) -> &Plant {
        &self.plant
    }
}

impl Hardware for SimulatedArm {
    fn n(&self) -> usize {
        self.plant.n()
    }

    fn simulated(&self) -> bool {
        true
    }

    fn write(&mut self, act: &Actuation) {
        let on = act.request == PowerRequest::Enable;
        self.plant.set_held(!on);
        let mut tau = JointVector::zeros();
        if on {
            let n = self.plant.n().min(MAX_JOINTS);
            tau.as_mut_slice()[..n].copy_from_slice(&act.tau[..n]);
        }
        self.plant.step(&tau, self.period_ns as f64 * 1e-9);
        self.steps += 1;
    }

    fn prepare(&mut self) {
        self.plant.prepare();
    }

    fn read(&mut self, fb: &mut Feedback) {
        let m = self.plant.measure();
        for j in 0..MAX_JOINTS {
            fb.q[j] = m.q[j];
            fb.qd[j] = m.qd[j];
            fb.tau_measured[j] = m.tau[j];
            fb.tau_env[j] = m.tau_env[j];
        }
        fb.fresh = true;
        fb.stamp_ns = self.steps * self.period_ns;
        fb.power = if self.plant.is_held() {
            Power::Disabled
        } else {
            Power::Enabled
        };
        fb.at_limit = self.plant.at_limit();
        if self.plant.diverged() && !self.divergence_reported {
            self.divergence_reported = true;
            fb.fault = Some(HardwareFault {
                code: FaultCode::NumericalFault,
                joint: None,
            });
        }
    }
}

/// The loop core around the simulator.
pub type PlantCore = LoopCore<SimulatedArm>;

/// The loop settings of a plant without a cabinet: its true robot's torque limits, no slew,
/// speed or position limits, at `rate_hz`. In lockstep `hold_after` is the command timeout
/// (commands reused until then, no hold stage); in real time commands are reused for
/// `hold_after − 1` cycles, then the arm is held until [`REALTIME_TIMEOUT_S`] latches.
pub fn loop_settings(
    plant: &Plant,
    cfg: &PlantConfig,
    rate_hz: f64,
    lockstep: bool,
) -> LoopSettings {
    let period_ns = (1e9 / rate_hz).round().max(1.0) as u64;
    let n = plant.n();
    let mut s = LoopSettings::simple(period_ns, &plant.tau_max().as_slice()[..n], cfg.hold_after);
    s.lockstep = lockstep;
    if !lockstep {
        // In real time a late controller is not a dead one: on a busy machine with a
        // non-real-time kernel a SCHED_FIFO answer can come several milliseconds late. As on a
        // cabinet, the last command is reused for `hold_after − 1` cycles, then the arm is held
        // where it is (gravity compensated, status holding, `command-timeout` shown: commands
        // resume control), and only REALTIME_TIMEOUT_S without a command latches.
        let timeout =
            ((REALTIME_TIMEOUT_S * rate_hz).round() as u64).max(s.watchdog.timeout_cycles);
        s.watchdog.timeout_cycles = timeout;
        s.hold = arm_loop::HoldSettings {
            stiffness_nm_per_rad: HOLD_STIFFNESS_NM_PER_RAD,
            damping_nm_s_per_rad: HOLD_DAMPING_NM_S_PER_RAD,
            gravity: Some(plant.true_robot().clone()),
        };
    }
    // The simulated arm waits with its loop: missed cycles age nothing, but a realtime plant
    // that did not run for STALL_S (stopped, say) is no longer keeping time with its peers.
    let stall = (STALL_S * rate_hz).ceil() as u64;
    s.watchdog.stall_cycles = stall.max(s.watchdog.timeout_cycles).max(1);
    s
}

/// In real time, the time without a command after which the loop latches `command-timeout`, s
/// (before it, the last command is reused, then the arm held): the shipped cabinets' `hold_s`.
pub const REALTIME_TIMEOUT_S: f64 = 0.02;

/// The realtime hold's stiffness (N·m/rad) and damping (N·m·s/rad): the shipped cabinets'.
pub const HOLD_STIFFNESS_NM_PER_RAD: f64 = 300.0;
/// See [`HOLD_STIFFNESS_NM_PER_RAD`].
pub const HOLD_DAMPING_NM_S_PER_RAD: f64 = 30.0;

/// A realtime plant that did not run for this long while powered latches `loop-stalled`, s:
/// far above the few-millisecond stalls of a loaded machine (which the simulated arm, frozen
/// with its loop, does not feel), far below a stopped process.
pub const STALL_S: f64 = 0.1;

/// A disabled loop core around `plant` with [`loop_settings`].
pub fn plant_core(plant: Plant, cfg: &PlantConfig, rate_hz: f64, lockstep: bool) -> PlantCore {
    let settings = loop_settings(&plant, cfg, rate_hz, lockstep);
    let period_ns = settings.period_ns;
    LoopCore::new(SimulatedArm::new(plant, period_ns), settings)
}
