//! # arm-bridge: the hardware bridge to a cabinet of CiA 402 drives
//!
//! The bridge replaces the plant on the real arm: the same `JointState`/`JointCommand`
//! contract, but behind it a line of CiA 402 servo drives in cyclic synchronous torque mode.
//!
//! - [`transport`]: the [`transport::Transport`] trait carrying the CiA 402 process image per
//!   axis, with bus health per cycle.
//! - [`cia402`]: statusword decoding, controlword commands, the drive-side transition table.
//! - [`enable`]: the enabling sequence, all axes in lock-step.
//! - [`cabinet`]: the cabinet description (TOML) and its validation.
//! - [`units`]: the one conversion between SI and drive units.
//! - [`drive`]: [`drive::DriveModel`], an emulated CiA 402 drive ([`velocity`]: the velocity it
//!   reports, differentiated from its encoder).
//! - [`emulated`]: [`emulated::EmulatedBus`], emulated drives with rigid-body dynamics behind
//!   them and fault injection, behind the same transport trait.
//! - [`drives`]: [`drives::DriveLine`], the drives over a transport as the
//!   [`arm_loop::Hardware`] that closes the loop: power sequences, units, bus and drive faults.
//!   The gate, watchdog, limits, latch, reset and the `JointState` are the shared
//!   [`arm_loop::LoopCore`]'s, the same as the simulator's.
//! - [`sim_clock`]: [`sim_clock::SimulatedClock`], a drive line on simulated time (lockstep
//!   runs of an emulated cabinet: the simulator that predicts the cabinet).
//! - [`service`]: the `arm-bridge` process (setup, then the shared clock-master shell).
#![warn(missing_docs)]

pub mod cabinet;
pub mod cia402;
pub mod drive;
pub mod drives;
pub mod emulated;
pub mod enable;
pub mod service;
pub mod sim_clock;
pub mod transport;
pub mod units;
pub mod velocity;
