//! # arm-interfaces: the wire contract of rbf-arm
//!
//! Every process of rbf-arm (planner, controller, plant, bridge, recorder, the `arm` supervisor)
//! talks to the others only through the types of this crate, sent over zero-copy shared-memory
//! iceoryx2 channels:
//!
//! | service | message | writer | readers |
//! |---|---|---|---|
//! | [`services::JOINT_STATE`] | [`JointState`] | plant or bridge (the clock master) | controller, planner, recorder, `arm` |
//! | [`services::JOINT_COMMAND`] | [`JointCommand`] | controller | plant or bridge, recorder |
//! | [`services::TRAJECTORY`] | [`Trajectory`] | planner | controller, recorder |
//! | [`services::PLANNER_STATUS`] | [`PlannerStatus`] | planner | `arm`, recorder, a lockstep plant (flow control) |
//! | [`services::DIAGNOSTICS`] | [`Diagnostics`] | every process | `arm top`, recorder |
//! | [`services::OPERATOR`] | [`OperatorRequest`] | `arm`, an operator panel | plant or bridge |
//! | [`services::RECORDER_PROGRESS`] | [`RecorderProgress`] | recorder | a lockstep plant (flow control) |
//! | [`services::PARAMETER_EVENT`] | [`ParameterEvent`] | controller | recorder, viewer |
//! | [`services::TUNING`], [`services::CONTROLLER_TUNING`] | [`TuningRequest`] → [`TuningResponse`] | `arm set` → supervisor → controller | — |
//!
//! Messages are plain `#[repr(C)]` structs with a fixed capacity of [`MAX_JOINTS`] joints and an
//! `n_joints` field, in SI units only (rad, rad/s, rad/s², N·m, s, ns). Each carries an explicit
//! iceoryx2 type name with a version suffix, and a test pins its size and alignment, so two
//! binaries that disagree on the layout refuse to connect instead of misreading each other.
//!
//! A [`Domain`] names one running system: it sets the iceoryx2 prefix and a root path on tmpfs,
//! so that several systems (and every test) run side by side without seeing each other.
//!
//! # Examples
//!
//! ```no_run
//! use arm_interfaces::{Domain, JointState, services};
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let domain = Domain::new("demo")?;
//! let node = domain.node("example")?;
//! let state = services::joint_state(&node)?;
//! let subscriber = state.subscriber_builder().buffer_size(1).create()?;
//! while let Some(sample) = subscriber.receive()? {
//!     let s: &JointState = sample.payload();
//!     println!("t = {} s, q1 = {} rad", s.time_s(), s.q[0]);
//! }
//! # Ok(()) }
//! ```
#![warn(missing_docs)]

pub mod actuator;
pub mod auth;
pub mod clock;
pub mod command;
pub mod diagnostics;
pub mod domain;
pub mod law;
pub mod operator;
pub mod progress;
pub mod services;
pub mod state;
pub mod status;
pub mod text;
pub mod trajectory;
pub mod tuning;
pub mod wait;

pub use actuator::{ActuatorLimits, ActuatorLimitsError};
pub use auth::{LaunchKey, LaunchKeyError};
pub use command::JointCommand;
pub use diagnostics::{Counter, Diagnostics, ProcessRole};
pub use domain::{Domain, DomainError};
pub use law::ControlLaw;
pub use operator::{OperatorCommand, OperatorRequest};
pub use progress::RecorderProgress;
pub use state::{FaultCode, JointState, StatusBits};
pub use status::{PlannerPhase, PlannerStatus};
pub use trajectory::{Setpoint, Trajectory, TrajectoryError};
pub use tuning::{ParameterEvent, TuningKind, TuningOutcome, TuningRequest, TuningResponse};
pub use wait::LoopWait;

/// Capacity of every joint array on the wire. Robots have 1 to `MAX_JOINTS` joints; the
/// `n_joints` field of each message says how many entries are meaningful.
pub const MAX_JOINTS: usize = 7;

/// Capacity of a [`Trajectory`] in segments (a task of `MAX_SEGMENTS + 1` nodes at most).
pub const MAX_SEGMENTS: usize = 64;

/// Number of coefficients of one quintic polynomial, `a0..a5`.
pub const QUINTIC_COEFFS: usize = 6;

/// A joint-space vector as it travels on the wire: `MAX_JOINTS` entries, the first `n_joints`
/// meaningful, the rest zero.
pub type JointArray = [f64; MAX_JOINTS];
