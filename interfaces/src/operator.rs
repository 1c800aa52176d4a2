//! [`OperatorRequest`]: explicit requests to the plant or bridge (enable, reset, e-stop).
//!
//! Nothing moves and nothing recovers from a latched fault without one of these: a fault
//! latches, and only an operator reset (with zero torque commanded) clears it.

use iceoryx2::prelude::ZeroCopySend;

/// What the operator asks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum OperatorCommand {
    /// Enable the drives (the bridge starts disabled; the simulator enables at once).
    Enable = 1,
    /// Disable the drives (brakes engage).
    Disable = 2,
    /// Clear a latched hold or fault; accepted only while the commanded torque is zero.
    Reset = 3,
    /// Engage the software e-stop: quick stop, latched.
    EStopEngage = 4,
    /// Release the software e-stop; restarts nothing by itself (a reset and enable follow).
    EStopRelease = 5,
}

impl OperatorCommand {
    /// Decodes the wire value.
    pub fn from_u32(v: u32) -> Option<Self> {
        use OperatorCommand::*;
        Some(match v {
            1 => Enable,
            2 => Disable,
            3 => Reset,
            4 => EStopEngage,
            5 => EStopRelease,
            _ => return None,
        })
    }
}

/// One operator request.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
#[type_name("rbf_arm::OperatorRequest/v2")]
#[repr(C)]
pub struct OperatorRequest {
    /// Request number, +1 per request from this sender.
    pub seq: u64,
    /// `CLOCK_MONOTONIC` when sent, ns.
    pub publish_mono_ns: u64,
    /// [`OperatorCommand`] as `u32`.
    pub command: u32,
    /// Reserved, 0.
    pub reserved: u32,
    /// Tag of every other field under the launch's key ([`crate::auth::LaunchKey`]); 0 from
    /// a sender without one. Enable, reset and e-stop release are obeyed only with the right
    /// tag; disable and e-stop engage from anyone (stopping is always allowed).
    pub mac: u64,
}

impl OperatorRequest {
    /// A request stamped now.
    pub fn new(seq: u64, command: OperatorCommand) -> Self {
        OperatorRequest {
            seq,
            publish_mono_ns: crate::clock::monotonic_ns(),
            command: command as u32,
            reserved: 0,
            mac: 0,
        }
    }
}
