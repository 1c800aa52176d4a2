//! # arm-plant: the dynamics simulator that stands in for the real arm and cabinet
//!
//! Two pure layers (no IPC), and a thin process shell:
//! - [`Plant`] ([`plant`]): the physics of the "true" robot — a description plus a payload and
//!   parameter scaling ([`PlantConfig`]) — integrated with RK4, with disturbances
//!   ([`Disturbance`]), environment torque ([`Environment`]), sensor effects ([`SensorConfig`]),
//!   torque saturation, hard joint stops and a brake.
//! - [`SimulatedArm`] ([`sim`]): the plant as the [`arm_loop::Hardware`] that closes the loop,
//!   and [`PlantCore`], the shared loop core around it — the same command gate, watchdog, latch,
//!   reset and operator requests as the cabinet bridge — producing the
//!   [`arm_interfaces::JointState`] of every tick. The process and the in-process scenario runner
//!   both drive it.
//! - [`service`]: the `arm-plant` process: its setup, then the shared clock-master shell
//!   ([`arm_loop::shell`]).
//!
//! # Examples
//!
//! ```no_run
//! use arm_model::{JointVector, Robot};
//! use arm_plant::{Disturbance, Plant, PlantConfig};
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let robot = Robot::builtin("paper6")?;
//! let cfg = PlantConfig { disturbance: Disturbance::paper(6), ..Default::default() };
//! let mut plant = Plant::new(&robot, &cfg, JointVector::zeros())?;
//! for _ in 0..1000 {
//!     plant.step(&JointVector::zeros(), 1e-3);
//! }
//! println!("after 1 s: q = {:?}", plant.measure().q);
//! # Ok(()) }
//! ```
#![warn(missing_docs)]

pub mod config;
pub mod disturbance;
pub mod environment;
pub mod plant;
pub mod sensors;
pub mod service;
pub mod sim;

pub use arm_loop::{CommandRejectError, OperatorRequestError};
pub use config::{
    Disturbance, Environment, InitialState, JointOffset, Payload, PlantConfig, PlantConfigError,
    SensorConfig,
};
pub use plant::{true_robot, Plant};
pub use sensors::Measurement;
pub use sim::{loop_settings, plant_core, PlantCore, SimulatedArm};

pub use arm_model::{JointVector, MAX_JOINTS};
