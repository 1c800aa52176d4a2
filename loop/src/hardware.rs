//! [`Hardware`]: what closes the loop — the seam between the loop core and a simulator or a line
//! of drives.
//!
//! The model is ros2_control's `SystemInterface`: one loop ([`crate::LoopCore`]) drives either
//! implementation through the same two calls per cycle, [`Hardware::write`] (this cycle's power
//! request and joint torque) and then [`Hardware::read`] (the feedback it produced). Everything
//! that is the same on every machine — the command gate, the watchdog and its escalation, the
//! latch, reset, e-stop and stop, the torque and position limits, the over-speed and feedback
//! checks, the counters and the published `JointState` — lives in the core. An implementation
//! owns only what is particular to its machine: how power is switched (a CiA 402 enable sequence
//! with brake delay and torque ramp, or a simulated brake), how torque reaches the joints (drive
//! units over a bus, or rigid-body integration), and its own faults (bus loss, drive faults,
//! numerical divergence).
//!
//! Implementations: `arm_plant::SimulatedArm` (rigid-body dynamics) and
//! `arm_bridge::drives::DriveLine` (CiA 402 drives over an `arm_bridge::transport::Transport`).
//! Both must be allocation-free in `write` and `read`.

use arm_interfaces::{FaultCode, MAX_JOINTS};

/// The power stage the core asks for this cycle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PowerRequest {
    /// Power off (brakes engaged); a powered machine switches off without a quick stop.
    Disable,
    /// Power on and apply the torque (run the enabling sequence first if needed).
    Enable,
    /// Stop now (a CiA 402 quick stop, then power off); from any state.
    QuickStop,
}

/// What the core writes to the hardware once per cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Actuation {
    /// The power stage asked for.
    pub request: PowerRequest,
    /// Joint torque, N·m, after every limit of the core. Applied only while powered; the
    /// implementation may scale it during its enabling ramp.
    pub tau: [f64; MAX_JOINTS],
    /// Clear latched device faults (set on one cycle, after an operator reset).
    pub fault_reset: bool,
}

impl Actuation {
    /// Power off, zero torque.
    pub const OFF: Actuation = Actuation {
        request: PowerRequest::Disable,
        tau: [0.0; MAX_JOINTS],
        fault_reset: false,
    };
}

/// The power state the hardware reports.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Power {
    /// Off, brakes engaged.
    Disabled,
    /// Enabling; torque is applied scaled by `torque_scale` in [0, 1] (0 while brakes open).
    Enabling {
        /// The fraction of the commanded torque the hardware applies now.
        torque_scale: f64,
    },
    /// On; torque is applied as commanded.
    Enabled,
    /// Stopping (quick stop or power-down in progress).
    Stopping,
}

impl Power {
    /// True if torque reaches the joints now.
    pub fn applies_torque(self) -> bool {
        match self {
            Power::Enabled => true,
            Power::Enabling { torque_scale } => torque_scale > 0.0,
            _ => false,
        }
    }
}

/// A fault the hardware detected on its own side.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct HardwareFault {
    /// What (e.g. `DriveFault`, `BusLoss`, `NumericalFault`).
    pub code: FaultCode,
    /// The 0-based joint (axis) concerned, if one.
    pub joint: Option<usize>,
}

/// What the hardware reports once per cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Feedback {
    /// True if `q`, `qd` and `tau_measured` are a new sample this cycle (a lost or late bus
    /// cycle leaves the last values and sets this false).
    pub fresh: bool,
    /// Joint positions, rad.
    pub q: [f64; MAX_JOINTS],
    /// Joint velocities, rad/s.
    pub qd: [f64; MAX_JOINTS],
    /// Joint torque as measured, N·m.
    pub tau_measured: [f64; MAX_JOINTS],
    /// Environment (contact) torque, N·m, where the hardware knows it (the simulator), else 0.
    pub tau_env: [f64; MAX_JOINTS],
    /// The time of this sample, ns: simulated time in the simulator, `CLOCK_MONOTONIC` on a bus.
    pub stamp_ns: u64,
    /// The power state.
    pub power: Power,
    /// True while a joint is against a limit the hardware itself enforces (a hard stop).
    pub at_limit: bool,
    /// A fault detected this cycle, if any (the core latches it).
    pub fault: Option<HardwareFault>,
    /// True on the cycle an enabling sequence gave up (the core goes back to disabled).
    pub enable_timed_out: bool,
}

impl Default for Feedback {
    fn default() -> Self {
        Feedback {
            fresh: false,
            q: [0.0; MAX_JOINTS],
            qd: [0.0; MAX_JOINTS],
            tau_measured: [0.0; MAX_JOINTS],
            tau_env: [0.0; MAX_JOINTS],
            stamp_ns: 0,
            power: Power::Disabled,
            at_limit: false,
            fault: None,
            enable_timed_out: false,
        }
    }
}

/// A named counter of an implementation, for diagnostics.
pub type Counter = (&'static str, u64);

/// What closes the loop; see the module doc.
pub trait Hardware {
    /// Joint count (1 ..= `MAX_JOINTS`).
    fn n(&self) -> usize;
    /// True if this is a simulation or an emulation (sets `StatusBits::SIMULATED`).
    fn simulated(&self) -> bool;
    /// Applies this cycle's actuation and advances one cycle (integrates one period, or
    /// exchanges one bus frame). Never allocates, blocks beyond the cycle, or logs.
    fn write(&mut self, act: &Actuation);
    /// The feedback of the cycle just written.
    fn read(&mut self, fb: &mut Feedback);
    /// Does the part of the next [`Hardware::write`] that does not depend on the actuation;
    /// the shell calls it right after it published the state, while the peer computes the
    /// answer (the simulator factors its dynamics at the new state). It must not change what
    /// the next `write` does. Default: nothing.
    fn prepare(&mut self) {}
    /// Implementation-specific counters for diagnostics (four slots of the report).
    fn counters(&self) -> [Option<Counter>; 4] {
        [None; 4]
    }
}
