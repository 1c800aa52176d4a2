//! [`Diagnostics`]: what every process reports about itself once a second.

use crate::text::{from_fixed, to_fixed};
use crate::MAX_JOINTS;
use iceoryx2::prelude::ZeroCopySend;

/// Which kind of process sent a [`Diagnostics`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum ProcessRole {
    /// The planner.
    Planner = 1,
    /// The controller.
    Controller = 2,
    /// The dynamics simulator.
    Plant = 3,
    /// The hardware bridge.
    Bridge = 4,
    /// The recorder.
    Recorder = 5,
    /// The `arm` supervisor or a tool.
    Supervisor = 6,
    /// A benchmark peer.
    Bench = 7,
}

impl ProcessRole {
    /// Decodes the wire value.
    pub fn from_u32(v: u32) -> Option<Self> {
        use ProcessRole::*;
        Some(match v {
            1 => Planner,
            2 => Controller,
            3 => Plant,
            4 => Bridge,
            5 => Recorder,
            6 => Supervisor,
            7 => Bench,
            _ => return None,
        })
    }

    /// Lower-case name.
    pub fn name(self) -> &'static str {
        use ProcessRole::*;
        match self {
            Planner => "planner",
            Controller => "controller",
            Plant => "plant",
            Bridge => "bridge",
            Recorder => "recorder",
            Supervisor => "supervisor",
            Bench => "bench",
        }
    }
}

/// A named counter in a [`Diagnostics`] report (e.g. `rejected`, `gaps`, `wkc_errors`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
#[type_name("rbf_arm::Counter/v1")]
#[repr(C)]
pub struct Counter {
    /// NUL-padded name.
    pub name: [u8; 16],
    /// Value.
    pub value: u64,
}

impl Counter {
    /// An unused slot.
    pub const EMPTY: Counter = Counter {
        name: [0; 16],
        value: 0,
    };

    /// A named counter.
    pub fn new(name: &str, value: u64) -> Self {
        Counter {
            name: to_fixed(name),
            value,
        }
    }

    /// The name as text.
    pub fn name(&self) -> &str {
        from_fixed(&self.name)
    }
}

/// Number of counter slots in a [`Diagnostics`] (a loop closer fills 8 of its own, 4 of its
/// hardware and two per joint).
pub const MAX_COUNTERS: usize = 32;

/// Names of per-joint counters, `{kind}_j{N}` (N from 1), static so that reporting allocates
/// nothing. `arm top` shows each kind as one list.
pub mod joint_counters {
    use crate::MAX_JOINTS;
    /// Cycles in which the controller's saturation at the torque limit changed joint N.
    pub const SATURATED: [&str; MAX_JOINTS] = [
        "sat_j1", "sat_j2", "sat_j3", "sat_j4", "sat_j5", "sat_j6", "sat_j7",
    ];
    /// Cycles in which a slew limit (the controller's, or the loop's) changed joint N.
    pub const SLEWED: [&str; MAX_JOINTS] = [
        "slew_j1", "slew_j2", "slew_j3", "slew_j4", "slew_j5", "slew_j6", "slew_j7",
    ];
    /// Cycles in which the loop's clamp or a soft position limit changed joint N.
    pub const CLAMPED: [&str; MAX_JOINTS] = [
        "clamp_j1", "clamp_j2", "clamp_j3", "clamp_j4", "clamp_j5", "clamp_j6", "clamp_j7",
    ];
}

/// A process's periodic self-report. Times are in seconds (f64) except stamps.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("rbf_arm::Diagnostics/v2")]
#[repr(C)]
pub struct Diagnostics {
    /// Report number, +1 per report of this process.
    pub seq: u64,
    /// `CLOCK_MONOTONIC` when sent, ns.
    pub publish_mono_ns: u64,
    /// Process id.
    pub pid: u32,
    /// [`ProcessRole`] as `u32`.
    pub role: u32,
    /// NUL-padded process name (as the supervisor calls it).
    pub name: [u8; 32],
    /// Cycles run since start.
    pub cycles: u64,
    /// Cycles over their deadline since start.
    pub overruns: u64,
    /// Faults since start.
    pub faults: u64,
    /// The last [`crate::FaultCode`] (or process-specific code), 0 if none.
    pub last_fault: u32,
    /// Reserved, 0.
    pub reserved: u32,
    /// Cycle period over the last report interval: mean, p99, max, s.
    pub period_mean_s: f64,
    /// See `period_mean_s`.
    pub period_p99_s: f64,
    /// See `period_mean_s`.
    pub period_max_s: f64,
    /// Compute (execution) time per cycle over the last interval: mean, p99, max, s.
    pub exec_mean_s: f64,
    /// See `exec_mean_s`.
    pub exec_p99_s: f64,
    /// See `exec_mean_s`.
    pub exec_max_s: f64,
    /// Loop latency (state publish → command receipt) over the last interval: p50, p99, max, s
    /// (0 where the process does not measure it).
    pub latency_p50_s: f64,
    /// See `latency_p50_s`.
    pub latency_p99_s: f64,
    /// See `latency_p50_s`.
    pub latency_max_s: f64,
    /// Process-specific counters.
    pub counters: [Counter; MAX_COUNTERS],
}

impl Diagnostics {
    /// A blank report for a process.
    pub fn new(role: ProcessRole, name: &str) -> Self {
        Diagnostics {
            seq: 0,
            publish_mono_ns: 0,
            pid: std::process::id(),
            role: role as u32,
            name: to_fixed(name),
            cycles: 0,
            overruns: 0,
            faults: 0,
            last_fault: 0,
            reserved: 0,
            period_mean_s: 0.0,
            period_p99_s: 0.0,
            period_max_s: 0.0,
            exec_mean_s: 0.0,
            exec_p99_s: 0.0,
            exec_max_s: 0.0,
            latency_p50_s: 0.0,
            latency_p99_s: 0.0,
            latency_max_s: 0.0,
            counters: [Counter::EMPTY; MAX_COUNTERS],
        }
    }

    /// The process name as text.
    pub fn name(&self) -> &str {
        from_fixed(&self.name)
    }

    /// Sets counter slot `i` (ignored past the capacity).
    pub fn set_counter(&mut self, i: usize, name: &str, value: u64) {
        if let Some(c) = self.counters.get_mut(i) {
            *c = Counter::new(name, value);
        }
    }

    /// Sets slots `first … first + values.len() − 1` to `names[j] = values[j]` (one per
    /// joint, see [`joint_counters`]).
    pub fn set_joint_counters(&mut self, first: usize, names: &[&str; MAX_JOINTS], values: &[u64]) {
        for (j, (name, value)) in names.iter().zip(values).enumerate() {
            self.set_counter(first + j, name, *value);
        }
    }

    /// The named counters in use.
    pub fn counters(&self) -> impl Iterator<Item = &Counter> {
        self.counters.iter().filter(|c| c.name[0] != 0)
    }
}
