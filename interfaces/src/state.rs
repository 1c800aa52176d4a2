//! [`JointState`]: what the plant or bridge measured, once per tick. The clock of the system.

use crate::{JointArray, MAX_JOINTS};
use iceoryx2::prelude::ZeroCopySend;

/// Status bits of a [`JointState`] (`JointState::status`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct StatusBits(pub u32);

impl StatusBits {
    /// Drives powered and commands applied.
    pub const ENABLED: u32 = 1 << 0;
    /// Brakes engaged / joints locked; commands are not applied. See `fault_code` for why.
    pub const HOLDING: u32 = 1 << 1;
    /// A quick stop was executed (hardware) or requested.
    pub const QUICK_STOPPED: u32 = 1 << 2;
    /// A fault is latched; `fault_code` names it. Cleared only by an operator reset.
    pub const FAULT: u32 = 1 << 3;
    /// The software e-stop is engaged.
    pub const ESTOP: u32 = 1 << 4;
    /// No valid command arrived for at least one tick (the last torque is being reused or held).
    pub const COMMAND_STALE: u32 = 1 << 5;
    /// A joint is at a position limit (hard stop in the simulator, soft limit on hardware).
    pub const AT_LIMIT: u32 = 1 << 6;
    /// The state comes from a simulator (not a real arm).
    pub const SIMULATED: u32 = 1 << 7;
    /// The publisher runs in lockstep (it waits for the command that answers each state).
    pub const LOCKSTEP: u32 = 1 << 8;

    /// True if every bit of `mask` is set.
    pub fn has(self, mask: u32) -> bool {
        self.0 & mask == mask
    }

    /// Sets or clears the bits of `mask`.
    pub fn set(&mut self, mask: u32, on: bool) {
        if on {
            self.0 |= mask
        } else {
            self.0 &= !mask
        }
    }

    /// A short human-readable list of the set bits, e.g. `"enabled|stale"`.
    pub fn describe(self) -> String {
        const NAMES: [(u32, &str); 9] = [
            (StatusBits::ENABLED, "enabled"),
            (StatusBits::HOLDING, "holding"),
            (StatusBits::QUICK_STOPPED, "quick-stopped"),
            (StatusBits::FAULT, "fault"),
            (StatusBits::ESTOP, "e-stop"),
            (StatusBits::COMMAND_STALE, "stale"),
            (StatusBits::AT_LIMIT, "at-limit"),
            (StatusBits::SIMULATED, "sim"),
            (StatusBits::LOCKSTEP, "lockstep"),
        ];
        let names: Vec<&str> = NAMES
            .iter()
            .filter(|(b, _)| self.has(*b))
            .map(|(_, n)| *n)
            .collect();
        if names.is_empty() {
            "-".into()
        } else {
            names.join("|")
        }
    }
}

/// Why the plant or bridge holds or faulted (`JointState::fault_code`). `None` while running.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum FaultCode {
    /// Nothing to report.
    None = 0,
    /// Not yet enabled: waiting for the first valid command or the operator's enable.
    NotEnabled = 1,
    /// No valid command within the watchdog timeout (`hold_after` ticks).
    CommandTimeout = 2,
    /// Stopped on request (SIGINT/SIGTERM or an operator stop).
    StopRequested = 3,
    /// The software e-stop was engaged.
    EStop = 4,
    /// A drive reported a fault (hardware, or its emulation).
    DriveFault = 5,
    /// The fieldbus was lost (working counter wrong for too long, frames stopped).
    BusLoss = 6,
    /// A joint exceeded its velocity limit.
    OverSpeed = 7,
    /// The simulation diverged (non-finite state).
    NumericalFault = 8,
    /// The lockstep peer vanished (no command within the wall-clock timeout).
    PeerLost = 9,
    /// The feedback jumped impossibly (encoder glitch) or went stale.
    FeedbackFault = 10,
    /// A joint went past its soft position limit by more than the hard margin.
    PositionLimit = 11,
    /// The clock master itself was frozen (stopped, or starved of the CPU) for longer than its
    /// command watchdog's timeout: the commands it holds are that old in wall-clock time, and a
    /// real arm went on moving (or its drives' own watchdog tripped) meanwhile. Realtime only.
    LoopStalled = 12,
    /// Commands not signed with the launch's key arrived: another process tried to command
    /// the arm.
    ForeignCommands = 20,
}

impl FaultCode {
    /// Decodes the wire value; unknown values are reported as `None` = not representable.
    pub fn from_u32(v: u32) -> Option<Self> {
        use FaultCode::*;
        Some(match v {
            0 => None,
            1 => NotEnabled,
            2 => CommandTimeout,
            3 => StopRequested,
            4 => EStop,
            5 => DriveFault,
            6 => BusLoss,
            7 => OverSpeed,
            8 => NumericalFault,
            9 => PeerLost,
            10 => FeedbackFault,
            11 => PositionLimit,
            12 => LoopStalled,
            20 => ForeignCommands,
            _ => return Option::None,
        })
    }

    /// Lower-case name for logs and tables.
    pub fn name(self) -> &'static str {
        use FaultCode::*;
        match self {
            None => "none",
            NotEnabled => "not-enabled",
            CommandTimeout => "command-timeout",
            StopRequested => "stop-requested",
            EStop => "e-stop",
            DriveFault => "drive-fault",
            BusLoss => "bus-loss",
            OverSpeed => "over-speed",
            NumericalFault => "numerical-fault",
            PeerLost => "peer-lost",
            FeedbackFault => "feedback-fault",
            PositionLimit => "position-limit",
            LoopStalled => "loop-stalled",
            ForeignCommands => "foreign-commands",
        }
    }
}

impl std::fmt::Display for FaultCode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The measured joint state, published every tick by the plant (simulator) or the bridge
/// (real cabinet). Its `stamp_ns` is the system's time base.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("rbf_arm::JointState/v4")]
#[repr(C)]
pub struct JointState {
    /// Tick number, starting at 0, +1 per tick (gaps mean lost ticks).
    pub seq: u64,
    /// Time of the measurement in the plant's time base, ns: simulated time in the simulator
    /// (0 at start), `CLOCK_MONOTONIC` on hardware.
    pub stamp_ns: u64,
    /// `CLOCK_MONOTONIC` when the message was published, ns (for latency measurement).
    pub publish_mono_ns: u64,
    /// Number of meaningful joints (1..=`MAX_JOINTS`).
    pub n_joints: u32,
    /// [`StatusBits`].
    pub status: u32,
    /// [`FaultCode`] as `u32`: why the arm holds or faulted.
    pub fault_code: u32,
    /// Index of the faulty axis for drive faults (0-based), `u32::MAX` if none.
    pub fault_axis: u32,
    /// Bit j set: the loop's safety net (soft position limit, torque clamp or slew limit)
    /// changed joint j's torque in the cycle that produced this state. In normal operation the
    /// controller fits its torque to the actuator and this stays 0.
    pub limited: u32,
    /// Joint positions, rad.
    pub q: JointArray,
    /// Joint velocities, rad/s.
    pub qd: JointArray,
    /// Measured (applied) joint torque, N·m.
    pub tau_measured: JointArray,
    /// Measured environment torque τ_e acting on the joints, N·m (eq. 6: `… = τ + τ_e`).
    pub tau_env: JointArray,
    /// `seq` of the last command that was accepted, `u64::MAX` if none yet.
    pub last_command_seq: u64,
    /// Commands rejected so far (non-finite, over the limit, old, stale, wrong size).
    pub commands_rejected: u64,
    /// Gaps seen in the command sequence numbers so far (commands lost between accepted ones).
    pub sequence_gaps: u64,
    /// Ticks that reused or held a command because none valid was fresh.
    pub stale_ticks: u64,
    /// Loop round trip of the newest accepted command as the loop closer saw it: its receipt
    /// minus the `publish_mono_ns` of the state it answered (`CLOCK_MONOTONIC`), ns; 0 if none
    /// yet or not measured. In lockstep this is the whole loop, timed where it closes.
    pub loop_latency_ns: u64,
    /// Until this `CLOCK_MONOTONIC` time the loop closer busy-polls for the command answering
    /// this state, ns ([`crate::wait`]): an answer sent before it needs no event. 0: it blocks
    /// on the event at once (realtime, holding); transport only, not recorded.
    pub spin_until_mono_ns: u64,
}

impl JointState {
    /// An all-zero state for `n` joints.
    pub fn zeroed(n_joints: usize) -> Self {
        assert!(n_joints <= MAX_JOINTS);
        JointState {
            seq: 0,
            stamp_ns: 0,
            publish_mono_ns: 0,
            n_joints: n_joints as u32,
            status: 0,
            fault_code: 0,
            fault_axis: u32::MAX,
            limited: 0,
            q: [0.0; MAX_JOINTS],
            qd: [0.0; MAX_JOINTS],
            tau_measured: [0.0; MAX_JOINTS],
            tau_env: [0.0; MAX_JOINTS],
            last_command_seq: u64::MAX,
            commands_rejected: 0,
            sequence_gaps: 0,
            stale_ticks: 0,
            loop_latency_ns: 0,
            spin_until_mono_ns: 0,
        }
    }

    /// The number of joints as `usize`, clamped to the capacity.
    pub fn n(&self) -> usize {
        (self.n_joints as usize).min(MAX_JOINTS)
    }

    /// `stamp_ns` in seconds.
    pub fn time_s(&self) -> f64 {
        crate::clock::ns_to_s(self.stamp_ns)
    }

    /// The status bits.
    pub fn status_bits(&self) -> StatusBits {
        StatusBits(self.status)
    }

    /// The fault code, if it is a known one.
    pub fn fault(&self) -> Option<FaultCode> {
        FaultCode::from_u32(self.fault_code)
    }

    /// True while the arm holds (brakes on, commands not applied).
    pub fn is_holding(&self) -> bool {
        self.status_bits().has(StatusBits::HOLDING)
    }
}
