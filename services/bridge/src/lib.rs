//! # arm-bridge: the hardware bridge to a cabinet of CiA 402 drives
//!
//! The bridge replaces the plant on the real arm: the same `JointState`/`JointCommand`
//! contract, but behind it a line of CiA 402 servo drives in cyclic synchronous torque mode.
//!
//! - [`transport`]: the [`transport::Transport`] trait carrying the CiA 402 process image per
//!   axis, with bus health per cycle.
#![warn(missing_docs)]

pub mod transport;
