//! The controller's inputs, outputs and errors: [`MeasuredState`], [`ControlOutput`],
//! [`ControllerCreateError`], [`ControlUpdateError`].

use crate::config::ControllerConfigError;
use arm_interfaces::{JointState, MAX_JOINTS};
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
    /// The torque to send: saturated at the limits and shaped for the actuator (slew, torque
    /// step), N·m.
    pub tau: JointVector,
    /// The law's torque before saturation, N·m.
    pub tau_unsaturated: JointVector,
    /// Joints whose torque was saturated.
    pub saturated: [bool; MAX_JOINTS],
    /// Joints whose torque the slew limit changed (`actuator.slew_nm_per_cycle`).
    pub slewed: [bool; MAX_JOINTS],
    /// The filtered error r = ė + Λe, rad/s.
    pub r: JointVector,
    /// The network's output Ŵᵀ H (zero for the other laws), N·m.
    pub network: JointVector,
}

impl ControlOutput {
    /// The joints of the first `n` that saturation or the slew limit changed, as bits
    /// (bit j: joint j), for [`arm_interfaces::JointCommand::limited`].
    pub fn limited_joints(&self, n: usize) -> u32 {
        (0..n.min(MAX_JOINTS))
            .filter(|&j| self.saturated[j] || self.slewed[j])
            .fold(0, |bits, j| bits | 1 << j)
    }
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
    /// No file under `laws/` implements the law (not in [`crate::laws::REGISTRY`]).
    #[error("control law '{0}' is not implemented by this controller")]
    Law(arm_interfaces::ControlLaw),
    /// `actuator` is invalid or does not match the robot.
    #[error(transparent)]
    Actuator(arm_interfaces::ActuatorLimitsError),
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
