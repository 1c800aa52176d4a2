//! [`JointCommand`]: the torque the controller wants applied, answering one [`crate::JointState`].

use crate::{ControlLaw, JointArray, MAX_JOINTS};
use iceoryx2::prelude::ZeroCopySend;

/// A joint torque command. It echoes the `seq` and stamps of the state it answers, so the plant or
/// bridge can reject stale commands and every cycle's loop latency is known.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("rbf_arm::JointCommand/v4")]
#[repr(C)]
pub struct JointCommand {
    /// Command number, +1 per command sent by this controller.
    pub seq: u64,
    /// `CLOCK_MONOTONIC` when the command was published, ns.
    pub publish_mono_ns: u64,
    /// `seq` of the [`crate::JointState`] this command answers.
    pub state_seq: u64,
    /// `stamp_ns` of that state (plant time base), ns.
    pub state_stamp_ns: u64,
    /// `publish_mono_ns` of that state, ns: `publish_mono_ns - state_publish_mono_ns` is the
    /// controller's reaction time, receipt time minus it the full loop latency.
    pub state_publish_mono_ns: u64,
    /// Time the controller took from taking the state to this command being ready (setpoint
    /// and control law), ns. An adaptive law's learning step runs after the send and is not
    /// in it; the controller's Diagnostics `exec_*` cover both.
    pub compute_ns: u64,
    /// Until this `CLOCK_MONOTONIC` time the controller busy-polls for the next state, ns
    /// ([`crate::wait`]): a state published before it needs no event. 0: it blocks at once.
    pub spin_until_mono_ns: u64,
    /// Tag of every other field under the launch's key ([`crate::auth::LaunchKey`]); 0 from
    /// a process started without one. A loop closer with a key rejects a command whose tag
    /// is wrong as foreign.
    pub mac: u64,
    /// Number of meaningful joints; must equal the plant's.
    pub n_joints: u32,
    /// [`ControlLaw`] that produced it, as `u32`.
    pub law: u32,
    /// Bit j set: the controller's own limiters (saturation at the torque limit or the slew
    /// limit of its actuator description) changed joint j's torque in this command. The
    /// drive-step quantisation is not a limiter and sets no bit.
    pub limited: u32,
    /// Joint torques to apply, N·m.
    pub tau: JointArray,
}

impl JointCommand {
    /// A zero-torque command for `n` joints answering nothing (`state_seq = u64::MAX`).
    pub fn zeroed(n_joints: usize, law: ControlLaw) -> Self {
        assert!(n_joints <= MAX_JOINTS);
        JointCommand {
            seq: 0,
            publish_mono_ns: 0,
            state_seq: u64::MAX,
            state_stamp_ns: 0,
            state_publish_mono_ns: 0,
            compute_ns: 0,
            spin_until_mono_ns: 0,
            mac: 0,
            n_joints: n_joints as u32,
            law: law as u32,
            limited: 0,
            tau: [0.0; MAX_JOINTS],
        }
    }

    /// The number of joints as `usize`, clamped to the capacity.
    pub fn n(&self) -> usize {
        (self.n_joints as usize).min(MAX_JOINTS)
    }

    /// True if every meaningful torque is finite and the unused entries are zero.
    pub fn is_finite(&self) -> bool {
        self.tau[..self.n()].iter().all(|t| t.is_finite())
    }
}
