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
//! - [`gate`]: the command gate (finite, newer, fresh, within limits) and the slew limit.
//! - [`drive`]: [`drive::DriveModel`], an emulated CiA 402 drive.
//! - [`emulated`]: [`emulated::EmulatedBus`], emulated drives with rigid-body dynamics behind
//!   them and fault injection, behind the same transport trait.
//! - [`supervisor`]: [`supervisor::Supervisor`], the pure core: gate, watchdog, safety
//!   reactions, enabling, the drive commands and the `JointState` of every cycle.
//! - [`service`]: the `arm-bridge` process (ports, bus-cycle clock, signals, diagnostics).
#![warn(missing_docs)]

pub mod cabinet;
pub mod cia402;
pub mod drive;
pub mod emulated;
pub mod enable;
pub mod gate;
pub mod service;
pub mod supervisor;
pub mod transport;
pub mod units;
