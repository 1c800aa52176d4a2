//! # arm-loop: the loop core under the simulator and the cabinet bridge
//!
//! The plant (rigid-body simulator) and the bridge (CiA 402 drives over EtherCAT) are the two
//! clock masters of rbf-arm. They share their safety behaviour by construction: one
//! [`LoopCore`] owns the command gate, the watchdog and its escalation (reuse → hold → latched
//! timeout), the limits, the latch, reset, e-stop and stop, operator requests, the counters and
//! the tick; and one [`shell`] runs it as a process with the realtime or lockstep clock, the
//! iceoryx2 ports and diagnostics. What closes the loop is a [`Hardware`] — ros2_control's
//! `SystemInterface`: `write` this cycle's power request and torque, `read` the feedback.
//!
//! | piece | module | who provides it |
//! |---|---|---|
//! | command checks, counters | [`gate`] | this crate |
//! | watchdog, limits, latch, reset, operator requests, `JointState` | [`mod@core`] | this crate |
//! | clock, ports, diagnostics, signals | [`shell`] | this crate |
//! | power switching, torque to the joints, device faults | [`Hardware`] | `arm_plant::SimulatedArm`, `arm_bridge::drives::DriveLine` |
//!
//! # Examples
//!
//! A toy hardware (a unit-inertia rotor per joint) closed by the core:
//!
//! ```
//! use arm_interfaces::{ControlLaw, JointCommand, OperatorCommand, MAX_JOINTS};
//! use arm_loop::{Actuation, Feedback, Hardware, LoopCore, LoopSettings, Power, PowerRequest};
//!
//! struct Rotor { q: f64, qd: f64, on: bool, t: u64 }
//! impl Hardware for Rotor {
//!     fn n(&self) -> usize { 1 }
//!     fn simulated(&self) -> bool { true }
//!     fn write(&mut self, act: &Actuation) {
//!         self.on = act.request == PowerRequest::Enable;
//!         let tau = if self.on { act.tau[0] } else { 0.0 };
//!         self.qd += tau * 1e-3;
//!         self.q += self.qd * 1e-3;
//!         self.t += 1_000_000;
//!     }
//!     fn read(&mut self, fb: &mut Feedback) {
//!         fb.fresh = true;
//!         fb.q[0] = self.q;
//!         fb.qd[0] = self.qd;
//!         fb.stamp_ns = self.t;
//!         fb.power = if self.on { Power::Enabled } else { Power::Disabled };
//!     }
//! }
//!
//! let mut core = LoopCore::new(Rotor { q: 0.0, qd: 0.0, on: false, t: 0 },
//!                              LoopSettings::simple(1_000_000, &[10.0], 3));
//! assert!(core.state().is_holding()); // starts disabled
//! core.operator(OperatorCommand::Enable as u32).unwrap();
//! for k in 0..100u64 {
//!     let mut cmd = JointCommand::zeroed(1, ControlLaw::None);
//!     cmd.seq = k;
//!     cmd.state_seq = core.state().seq;
//!     cmd.tau[0] = 1.0;
//!     core.offer(&cmd).unwrap();
//!     core.tick();
//! }
//! assert!(core.state().qd[0] > 0.09);
//! ```
#![warn(missing_docs)]

pub mod core;
pub mod gate;
pub mod hardware;
pub mod settings;
pub mod shell;

pub use crate::core::{
    Latch, LoopCore, LoopCounters, OperatorRequestError, Phase, WatchdogStage,
    FOREIGN_COMMANDS_LATCH,
};
pub use gate::{CommandGate, CommandRejectError, GateCounters};
pub use hardware::{Actuation, Counter, Feedback, Hardware, HardwareFault, Power, PowerRequest};
pub use settings::{HoldSettings, JointLimits, LoopSettings, LoopSettingsError, WatchdogSettings};
