//! The recording format: every wire message as JSON in an MCAP file, one channel per iceoryx2
//! service, with a JSON Schema per message type so Foxglove and the `mcap` CLI decode it.
//!
//! - Topic = the iceoryx2 service name (`rbf-arm/joint_state`, …), message encoding `json`,
//!   schema encoding `jsonschema`, schema name `rbf_arm.JointState` etc.
//! - A message's JSON has the wire struct's fields, with joint arrays cut to `n_joints` (and a
//!   trajectory's arrays to `n_segments`), fixed-size names as strings and counters as
//!   `{name, value}` objects.
//! - Log time and publish time: the message's `publish_mono_ns` (`CLOCK_MONOTONIC`, ns) where it
//!   has one (state, command, diagnostics, operator); the recorder's receive time otherwise
//!   (trajectory, planner status). The plant's own time base stays in the JSON (`stamp_ns`).
//! - Crash safety: [`RunWriter`] buffers one chunk in memory and writes it whole on
//!   [`RunWriter::flush_chunk`] (the recorder calls it at least every 100 ms), so the file on
//!   disk always ends with complete chunks, or with a partly written last one after a crash.
//!   [`crate::mcap_read::read_run`] reads such a file up to its last complete chunk.
//!
//! # Examples
//!
//! ```no_run
//! use arm_analysis::record::RunWriter;
//! use arm_interfaces::JointState;
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let mut w = RunWriter::create(std::path::Path::new("/tmp/run.mcap"))?;
//! w.write(&JointState::zeroed(6), arm_interfaces::clock::monotonic_ns())?;
//! w.flush_chunk()?;
//! w.finish()?;
//! # Ok(()) }
//! ```

use arm_interfaces::text::to_fixed;
use arm_interfaces::trajectory::SegmentCoeffs;
use arm_interfaces::{
    services, Counter, Diagnostics, JointCommand, JointState, OperatorRequest, PlannerStatus,
    Trajectory, MAX_JOINTS, MAX_SEGMENTS, QUINTIC_COEFFS,
};
use serde::{de::DeserializeOwned, Deserialize, Serialize};
use serde_json::{json, Value};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// The MCAP profile written in the header (empty: no ROS profile).
pub const PROFILE: &str = "";
/// The library name written in the header.
pub const LIBRARY: &str = "rbf-arm arm-recorder";

/// A wire message that can be recorded: its topic, schema and JSON form.
pub trait Recordable: Sized {
    /// The MCAP topic (the iceoryx2 service name).
    const TOPIC: &'static str;
    /// The schema name.
    const SCHEMA_NAME: &'static str;
    /// The serde type of the JSON form.
    type Json: Serialize + DeserializeOwned;
    /// The JSON Schema of [`Recordable::to_json`]'s output.
    fn schema() -> Value;
    /// The message's JSON form.
    fn to_record(&self) -> Self::Json;
    /// The message back from its JSON form.
    fn from_record(j: Self::Json) -> Result<Self, serde_json::Error>;
    /// The message as a JSON value.
    fn to_json(&self) -> Value {
        serde_json::to_value(self.to_record()).expect("record structs always serialise")
    }
    /// The message back from a JSON value.
    fn from_json(v: &Value) -> Result<Self, serde_json::Error> {
        Self::from_record(Self::Json::deserialize(v)?)
    }
    /// Appends the message's JSON text to `out`.
    fn encode(&self, out: &mut Vec<u8>) -> Result<(), serde_json::Error> {
        serde_json::to_writer(out, &self.to_record())
    }
    /// The message back from its JSON text.
    fn decode(bytes: &[u8]) -> Result<Self, serde_json::Error> {
        Self::from_record(serde_json::from_slice(bytes)?)
    }
    /// The message's publish stamp (`CLOCK_MONOTONIC`, ns), if it carries one.
    fn publish_stamp_ns(&self) -> Option<u64>;
    /// The sequence number the recorder uses to detect lost samples, and the key of its sender
    /// (messages of one sender are numbered +1 each); `None` if the topic has several senders
    /// that cannot be told apart.
    fn sequence(&self) -> Option<(u64, u64)>;
}

fn joints(a: &[f64; MAX_JOINTS], n: usize) -> Vec<f64> {
    a[..n.min(MAX_JOINTS)].to_vec()
}

fn array(v: &[f64]) -> [f64; MAX_JOINTS] {
    let mut a = [0.0; MAX_JOINTS];
    for (d, s) in a.iter_mut().zip(v) {
        *d = *s;
    }
    a
}

/// A JSON Schema object with the given properties (`(name, schema)` pairs), all required.
fn object(title: &str, props: &[(&str, Value)]) -> Value {
    let mut p = serde_json::Map::new();
    for (k, v) in props {
        p.insert((*k).to_string(), v.clone());
    }
    json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": title,
        "type": "object",
        "properties": Value::Object(p),
        "required": props.iter().map(|(k, _)| *k).collect::<Vec<_>>(),
    })
}

fn int(desc: &str) -> Value {
    json!({"type": "integer", "description": desc})
}
fn num(desc: &str) -> Value {
    json!({"type": "number", "description": desc})
}
fn nums(desc: &str) -> Value {
    json!({"type": "array", "items": {"type": "number"}, "description": desc})
}
fn text(desc: &str) -> Value {
    json!({"type": "string", "description": desc})
}

/// JSON form of [`JointState`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[doc(hidden)]
pub struct StateJson {
    seq: u64,
    stamp_ns: u64,
    publish_mono_ns: u64,
    n_joints: u32,
    status: u32,
    fault_code: u32,
    fault_axis: u32,
    q: Vec<f64>,
    qd: Vec<f64>,
    tau_measured: Vec<f64>,
    tau_env: Vec<f64>,
    last_command_seq: u64,
    commands_rejected: u64,
    sequence_gaps: u64,
    stale_ticks: u64,
    /// Absent in recordings made before the field existed.
    #[serde(default)]
    loop_latency_ns: u64,
}

impl Recordable for JointState {
    type Json = StateJson;
    const TOPIC: &'static str = services::JOINT_STATE;
    const SCHEMA_NAME: &'static str = "rbf_arm.JointState";
    fn schema() -> Value {
        object(
            Self::SCHEMA_NAME,
            &[
                ("seq", int("tick number")),
                ("stamp_ns", int("plant time, ns")),
                ("publish_mono_ns", int("CLOCK_MONOTONIC at publish, ns")),
                ("n_joints", int("number of joints")),
                ("status", int("status bits")),
                ("fault_code", int("fault code")),
                ("fault_axis", int("faulty axis, 0-based")),
                ("q", nums("joint positions, rad")),
                ("qd", nums("joint velocities, rad/s")),
                ("tau_measured", nums("applied joint torque, N·m")),
                ("tau_env", nums("environment torque, N·m")),
                ("last_command_seq", int("last accepted command seq")),
                ("commands_rejected", int("commands rejected so far")),
                ("sequence_gaps", int("command sequence gaps so far")),
                ("stale_ticks", int("ticks without a fresh command")),
                (
                    "loop_latency_ns",
                    int("state publish to command receipt, ns"),
                ),
            ],
        )
    }
    fn to_record(&self) -> Self::Json {
        let n = self.n();
        StateJson {
            seq: self.seq,
            stamp_ns: self.stamp_ns,
            publish_mono_ns: self.publish_mono_ns,
            n_joints: self.n_joints,
            status: self.status,
            fault_code: self.fault_code,
            fault_axis: self.fault_axis,
            q: joints(&self.q, n),
            qd: joints(&self.qd, n),
            tau_measured: joints(&self.tau_measured, n),
            tau_env: joints(&self.tau_env, n),
            last_command_seq: self.last_command_seq,
            commands_rejected: self.commands_rejected,
            sequence_gaps: self.sequence_gaps,
            stale_ticks: self.stale_ticks,
            loop_latency_ns: self.loop_latency_ns,
        }
    }
    fn from_record(j: Self::Json) -> Result<Self, serde_json::Error> {
        Ok(JointState {
            seq: j.seq,
            stamp_ns: j.stamp_ns,
            publish_mono_ns: j.publish_mono_ns,
            n_joints: j.n_joints.min(MAX_JOINTS as u32),
            status: j.status,
            fault_code: j.fault_code,
            fault_axis: j.fault_axis,
            q: array(&j.q),
            qd: array(&j.qd),
            tau_measured: array(&j.tau_measured),
            tau_env: array(&j.tau_env),
            last_command_seq: j.last_command_seq,
            commands_rejected: j.commands_rejected,
            sequence_gaps: j.sequence_gaps,
            stale_ticks: j.stale_ticks,
            loop_latency_ns: j.loop_latency_ns,
        })
    }
    fn publish_stamp_ns(&self) -> Option<u64> {
        Some(self.publish_mono_ns)
    }
    fn sequence(&self) -> Option<(u64, u64)> {
        Some((0, self.seq))
    }
}

/// JSON form of [`JointCommand`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[doc(hidden)]
pub struct CommandJson {
    seq: u64,
    publish_mono_ns: u64,
    state_seq: u64,
    state_stamp_ns: u64,
    state_publish_mono_ns: u64,
    compute_ns: u64,
    n_joints: u32,
    law: u32,
    law_name: String,
    tau: Vec<f64>,
}

impl Recordable for JointCommand {
    type Json = CommandJson;
    const TOPIC: &'static str = services::JOINT_COMMAND;
    const SCHEMA_NAME: &'static str = "rbf_arm.JointCommand";
    fn schema() -> Value {
        object(
            Self::SCHEMA_NAME,
            &[
                ("seq", int("command number")),
                ("publish_mono_ns", int("CLOCK_MONOTONIC at publish, ns")),
                ("state_seq", int("seq of the answered state")),
                (
                    "state_stamp_ns",
                    int("plant time of the answered state, ns"),
                ),
                (
                    "state_publish_mono_ns",
                    int("publish time of the answered state, ns"),
                ),
                ("compute_ns", int("controller compute time, ns")),
                ("n_joints", int("number of joints")),
                ("law", int("control law code")),
                ("law_name", text("control law name")),
                ("tau", nums("commanded joint torque, N·m")),
            ],
        )
    }
    fn to_record(&self) -> Self::Json {
        CommandJson {
            seq: self.seq,
            publish_mono_ns: self.publish_mono_ns,
            state_seq: self.state_seq,
            state_stamp_ns: self.state_stamp_ns,
            state_publish_mono_ns: self.state_publish_mono_ns,
            compute_ns: self.compute_ns,
            n_joints: self.n_joints,
            law: self.law,
            law_name: arm_interfaces::ControlLaw::from_u32(self.law)
                .map(|l| l.name().to_string())
                .unwrap_or_else(|| format!("unknown-{}", self.law)),
            tau: joints(&self.tau, self.n()),
        }
    }
    fn from_record(j: Self::Json) -> Result<Self, serde_json::Error> {
        Ok(JointCommand {
            seq: j.seq,
            publish_mono_ns: j.publish_mono_ns,
            state_seq: j.state_seq,
            state_stamp_ns: j.state_stamp_ns,
            state_publish_mono_ns: j.state_publish_mono_ns,
            compute_ns: j.compute_ns,
            n_joints: j.n_joints.min(MAX_JOINTS as u32),
            law: j.law,
            tau: array(&j.tau),
        })
    }
    fn publish_stamp_ns(&self) -> Option<u64> {
        Some(self.publish_mono_ns)
    }
    fn sequence(&self) -> Option<(u64, u64)> {
        Some((0, self.seq))
    }
}

/// JSON form of [`Trajectory`]: `coeffs[segment][joint][k]` multiplies `τᵏ`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[doc(hidden)]
pub struct TrajectoryJson {
    id: u64,
    start_ns: u64,
    n_joints: u32,
    n_segments: u32,
    durations: Vec<f64>,
    coeffs: Vec<Vec<[f64; QUINTIC_COEFFS]>>,
}

impl Recordable for Trajectory {
    type Json = TrajectoryJson;
    const TOPIC: &'static str = services::TRAJECTORY;
    const SCHEMA_NAME: &'static str = "rbf_arm.Trajectory";
    fn schema() -> Value {
        object(
            Self::SCHEMA_NAME,
            &[
                ("id", int("trajectory id")),
                ("start_ns", int("start of segment 0, plant time, ns")),
                ("n_joints", int("number of joints")),
                ("n_segments", int("number of segments")),
                ("durations", nums("segment durations, s")),
                (
                    "coeffs",
                    json!({
                        "type": "array",
                        "description": "per segment, per joint, quintic coefficients a0..a5 (rad/s^k)",
                        "items": {"type": "array", "items": {"type": "array", "items": {"type": "number"}}}
                    }),
                ),
            ],
        )
    }
    fn to_record(&self) -> Self::Json {
        let (ns, n) = (self.segments(), self.n());
        TrajectoryJson {
            id: self.id,
            start_ns: self.start_ns,
            n_joints: self.n_joints,
            n_segments: self.n_segments,
            durations: self.durations[..ns].to_vec(),
            coeffs: self.coeffs[..ns].iter().map(|s| s[..n].to_vec()).collect(),
        }
    }
    fn from_record(j: Self::Json) -> Result<Self, serde_json::Error> {
        let mut t = Trajectory::empty((j.n_joints as usize).min(MAX_JOINTS));
        t.id = j.id;
        t.start_ns = j.start_ns;
        t.n_segments = j.n_segments.min(MAX_SEGMENTS as u32);
        for (d, s) in t.durations.iter_mut().zip(&j.durations) {
            *d = *s;
        }
        for (seg, src) in t.coeffs.iter_mut().zip(&j.coeffs) {
            let seg: &mut SegmentCoeffs = seg;
            for (joint, c) in seg.iter_mut().zip(src) {
                *joint = *c;
            }
        }
        Ok(t)
    }
    fn publish_stamp_ns(&self) -> Option<u64> {
        None
    }
    fn sequence(&self) -> Option<(u64, u64)> {
        // Plans are numbered +1 each, but the planner may legitimately skip ids; gaps here
        // are not lost samples.
        None
    }
}

/// JSON form of [`PlannerStatus`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[doc(hidden)]
pub struct StatusJson {
    seq: u64,
    stamp_ns: u64,
    trajectory_id: u64,
    phase: u32,
    phase_name: String,
    n_joints: u32,
    segment: u32,
    n_segments: u32,
    progress: f64,
    joint_error: Vec<f64>,
    max_joint_error: f64,
    ee_error_m: f64,
    ee_max_error_m: f64,
    ee_tolerance_m: f64,
}

impl Recordable for PlannerStatus {
    type Json = StatusJson;
    const TOPIC: &'static str = services::PLANNER_STATUS;
    const SCHEMA_NAME: &'static str = "rbf_arm.PlannerStatus";
    fn schema() -> Value {
        object(
            Self::SCHEMA_NAME,
            &[
                ("seq", int("report number")),
                ("stamp_ns", int("plant time of the state, ns")),
                ("trajectory_id", int("trajectory being tracked")),
                ("phase", int("planner phase code")),
                ("phase_name", text("planner phase")),
                ("n_joints", int("number of joints")),
                ("segment", int("active segment")),
                ("n_segments", int("number of segments")),
                ("progress", num("fraction elapsed, 0..1")),
                ("joint_error", nums("joint error q_d - q, rad")),
                ("max_joint_error", num("largest joint error so far, rad")),
                ("ee_error_m", num("end-effector position error, m")),
                (
                    "ee_max_error_m",
                    num("largest end-effector error so far, m"),
                ),
                ("ee_tolerance_m", num("verdict tolerance, m")),
            ],
        )
    }
    fn to_record(&self) -> Self::Json {
        StatusJson {
            seq: self.seq,
            stamp_ns: self.stamp_ns,
            trajectory_id: self.trajectory_id,
            phase: self.phase,
            phase_name: self.phase().map(|p| p.name()).unwrap_or("unknown").into(),
            n_joints: self.n_joints,
            segment: self.segment,
            n_segments: self.n_segments,
            progress: self.progress,
            joint_error: joints(&self.joint_error, self.n_joints as usize),
            max_joint_error: self.max_joint_error,
            ee_error_m: self.ee_error_m,
            ee_max_error_m: self.ee_max_error_m,
            ee_tolerance_m: self.ee_tolerance_m,
        }
    }
    fn from_record(j: Self::Json) -> Result<Self, serde_json::Error> {
        let mut s = PlannerStatus::new((j.n_joints as usize).min(MAX_JOINTS));
        s.seq = j.seq;
        s.stamp_ns = j.stamp_ns;
        s.trajectory_id = j.trajectory_id;
        s.phase = j.phase;
        s.segment = j.segment;
        s.n_segments = j.n_segments;
        s.progress = j.progress;
        s.joint_error = array(&j.joint_error);
        s.max_joint_error = j.max_joint_error;
        s.ee_error_m = j.ee_error_m;
        s.ee_max_error_m = j.ee_max_error_m;
        s.ee_tolerance_m = j.ee_tolerance_m;
        Ok(s)
    }
    fn publish_stamp_ns(&self) -> Option<u64> {
        None
    }
    fn sequence(&self) -> Option<(u64, u64)> {
        Some((0, self.seq))
    }
}

/// JSON form of a [`Counter`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[doc(hidden)]
pub struct CounterJson {
    name: String,
    value: u64,
}

/// JSON form of [`Diagnostics`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[doc(hidden)]
pub struct DiagnosticsJson {
    seq: u64,
    publish_mono_ns: u64,
    pid: u32,
    role: u32,
    name: String,
    cycles: u64,
    overruns: u64,
    faults: u64,
    last_fault: u32,
    period_mean_s: f64,
    period_p99_s: f64,
    period_max_s: f64,
    exec_mean_s: f64,
    exec_p99_s: f64,
    exec_max_s: f64,
    latency_p50_s: f64,
    latency_p99_s: f64,
    latency_max_s: f64,
    counters: Vec<CounterJson>,
}

impl Recordable for Diagnostics {
    type Json = DiagnosticsJson;
    const TOPIC: &'static str = services::DIAGNOSTICS;
    const SCHEMA_NAME: &'static str = "rbf_arm.Diagnostics";
    fn schema() -> Value {
        object(
            Self::SCHEMA_NAME,
            &[
                ("seq", int("report number of this process")),
                ("publish_mono_ns", int("CLOCK_MONOTONIC at publish, ns")),
                ("pid", int("process id")),
                ("role", int("process role code")),
                ("name", text("process name")),
                ("cycles", int("cycles since start")),
                ("overruns", int("cycles over their deadline")),
                ("faults", int("faults since start")),
                ("last_fault", int("last fault code")),
                ("period_mean_s", num("cycle period mean, s")),
                ("period_p99_s", num("cycle period p99, s")),
                ("period_max_s", num("cycle period max, s")),
                ("exec_mean_s", num("compute time mean, s")),
                ("exec_p99_s", num("compute time p99, s")),
                ("exec_max_s", num("compute time max, s")),
                ("latency_p50_s", num("loop latency p50, s")),
                ("latency_p99_s", num("loop latency p99, s")),
                ("latency_max_s", num("loop latency max, s")),
                (
                    "counters",
                    json!({"type": "array", "items": {"type": "object", "properties": {
                        "name": {"type": "string"}, "value": {"type": "integer"}}}}),
                ),
            ],
        )
    }
    fn to_record(&self) -> Self::Json {
        DiagnosticsJson {
            seq: self.seq,
            publish_mono_ns: self.publish_mono_ns,
            pid: self.pid,
            role: self.role,
            name: self.name().to_string(),
            cycles: self.cycles,
            overruns: self.overruns,
            faults: self.faults,
            last_fault: self.last_fault,
            period_mean_s: self.period_mean_s,
            period_p99_s: self.period_p99_s,
            period_max_s: self.period_max_s,
            exec_mean_s: self.exec_mean_s,
            exec_p99_s: self.exec_p99_s,
            exec_max_s: self.exec_max_s,
            latency_p50_s: self.latency_p50_s,
            latency_p99_s: self.latency_p99_s,
            latency_max_s: self.latency_max_s,
            counters: self
                .counters()
                .map(|c| CounterJson {
                    name: c.name().to_string(),
                    value: c.value,
                })
                .collect(),
        }
    }
    fn from_record(j: Self::Json) -> Result<Self, serde_json::Error> {
        let mut d = Diagnostics::new(arm_interfaces::ProcessRole::Supervisor, &j.name);
        d.seq = j.seq;
        d.publish_mono_ns = j.publish_mono_ns;
        d.pid = j.pid;
        d.role = j.role;
        d.name = to_fixed(&j.name);
        d.cycles = j.cycles;
        d.overruns = j.overruns;
        d.faults = j.faults;
        d.last_fault = j.last_fault;
        d.period_mean_s = j.period_mean_s;
        d.period_p99_s = j.period_p99_s;
        d.period_max_s = j.period_max_s;
        d.exec_mean_s = j.exec_mean_s;
        d.exec_p99_s = j.exec_p99_s;
        d.exec_max_s = j.exec_max_s;
        d.latency_p50_s = j.latency_p50_s;
        d.latency_p99_s = j.latency_p99_s;
        d.latency_max_s = j.latency_max_s;
        for (slot, c) in d.counters.iter_mut().zip(&j.counters) {
            *slot = Counter::new(&c.name, c.value);
        }
        Ok(d)
    }
    fn publish_stamp_ns(&self) -> Option<u64> {
        Some(self.publish_mono_ns)
    }
    fn sequence(&self) -> Option<(u64, u64)> {
        Some((self.pid as u64, self.seq))
    }
}

/// JSON form of [`OperatorRequest`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[doc(hidden)]
pub struct OperatorJson {
    seq: u64,
    publish_mono_ns: u64,
    command: u32,
}

impl Recordable for OperatorRequest {
    type Json = OperatorJson;
    const TOPIC: &'static str = services::OPERATOR;
    const SCHEMA_NAME: &'static str = "rbf_arm.OperatorRequest";
    fn schema() -> Value {
        object(
            Self::SCHEMA_NAME,
            &[
                ("seq", int("request number of its sender")),
                ("publish_mono_ns", int("CLOCK_MONOTONIC at send, ns")),
                ("command", int("operator command code")),
            ],
        )
    }
    fn to_record(&self) -> Self::Json {
        OperatorJson {
            seq: self.seq,
            publish_mono_ns: self.publish_mono_ns,
            command: self.command,
        }
    }
    fn from_record(j: Self::Json) -> Result<Self, serde_json::Error> {
        Ok(OperatorRequest {
            seq: j.seq,
            publish_mono_ns: j.publish_mono_ns,
            command: j.command,
            reserved: 0,
        })
    }
    fn publish_stamp_ns(&self) -> Option<u64> {
        Some(self.publish_mono_ns)
    }
    fn sequence(&self) -> Option<(u64, u64)> {
        // Several senders (arm, panels) share the channel and cannot be told apart.
        None
    }
}

/// Why a recording could not be created or written.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RunWriteError {
    /// The file could not be created (missing directory, no permission).
    #[error("cannot create recording '{path}': {reason}")]
    Create {
        /// The path.
        path: PathBuf,
        /// The OS's reason.
        reason: String,
    },
    /// Writing failed (disk full, I/O error); the file holds what was flushed before.
    #[error("cannot write recording '{path}': {reason}")]
    Write {
        /// The path.
        path: PathBuf,
        /// The reason (e.g. "No space left on device").
        reason: String,
    },
    /// A message's topic has no channel (not one of `services::ALL`).
    #[error("topic '{0}' is not recorded")]
    UnknownTopic(String),
}

/// Writes one run's MCAP file (see the module doc). Chunks are kept in memory until
/// [`RunWriter::flush_chunk`]; [`RunWriter::finish`] writes the summary and footer.
pub struct RunWriter {
    writer: Option<mcap::Writer<BufWriter<File>>>,
    path: PathBuf,
    channels: BTreeMap<&'static str, u16>,
    counts: BTreeMap<&'static str, u64>,
    buf: Vec<u8>,
    unflushed: usize,
}

impl std::fmt::Debug for RunWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RunWriter")
            .field("path", &self.path)
            .field("counts", &self.counts)
            .finish()
    }
}

impl RunWriter {
    /// Creates (truncates) the file at `path` and writes the header, schemas and channels of
    /// every topic of `services::ALL`, flushed to the OS at once.
    pub fn create(path: &Path) -> Result<Self, RunWriteError> {
        let file = File::create(path).map_err(|e| RunWriteError::Create {
            path: path.to_path_buf(),
            reason: e.to_string(),
        })?;
        let w = mcap::WriteOptions::new()
            .profile(PROFILE)
            .library(LIBRARY)
            .compression(None)
            .chunk_size(None)
            .use_chunks(true)
            .disable_seeking(true)
            .create(BufWriter::with_capacity(1 << 20, file))
            .map_err(|e| RunWriteError::Write {
                path: path.to_path_buf(),
                reason: e.to_string(),
            })?;
        let mut sut = RunWriter {
            writer: Some(w),
            path: path.to_path_buf(),
            channels: BTreeMap::new(),
            counts: BTreeMap::new(),
            buf: Vec::with_capacity(4096),
            unflushed: 0,
        };
        sut.add::<JointState>()?;
        sut.add::<JointCommand>()?;
        sut.add::<Trajectory>()?;
        sut.add::<PlannerStatus>()?;
        sut.add::<Diagnostics>()?;
        sut.add::<OperatorRequest>()?;
        debug_assert!(services::ALL.iter().all(|t| sut.channels.contains_key(t)));
        sut.flush_chunk()?;
        Ok(sut)
    }

    /// The file's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Messages written so far, per topic.
    pub fn counts(&self) -> &BTreeMap<&'static str, u64> {
        &self.counts
    }

    /// Messages written since the last [`RunWriter::flush_chunk`].
    pub fn unflushed(&self) -> usize {
        self.unflushed
    }

    /// The mcap writer, or the error of an earlier failure.
    fn writer(&mut self) -> Result<&mut mcap::Writer<BufWriter<File>>, RunWriteError> {
        match self.writer.as_mut() {
            Some(w) => Ok(w),
            None => Err(RunWriteError::Write {
                path: self.path.clone(),
                reason: "an earlier write failed; the file holds what was flushed before".into(),
            }),
        }
    }

    /// Turns a failure into an error and abandons the mcap writer: after an I/O error the mcap
    /// crate's writer may be left without its stream, and finishing it (also on drop) would
    /// panic. The file keeps every chunk flushed before the failure.
    fn fail(&mut self, e: &dyn std::error::Error) -> RunWriteError {
        if let Some(w) = self.writer.take() {
            std::mem::forget(w);
        }
        let mut reason = e.to_string();
        let mut source = e.source();
        while let Some(s) = source {
            reason.push_str(": ");
            reason.push_str(&s.to_string());
            source = s.source();
        }
        RunWriteError::Write {
            path: self.path.clone(),
            reason,
        }
    }

    /// Registers `T`'s schema and channel.
    fn add<T: Recordable>(&mut self) -> Result<(), RunWriteError> {
        let schema = serde_json::to_vec(&T::schema()).expect("schemas serialise");
        let w = self.writer()?;
        let r = w
            .add_schema(T::SCHEMA_NAME, "jsonschema", &schema)
            .and_then(|sid| w.add_channel(sid, T::TOPIC, "json", &BTreeMap::new()));
        match r {
            Ok(cid) => {
                self.channels.insert(T::TOPIC, cid);
                Ok(())
            }
            Err(e) => Err(self.fail(&e)),
        }
    }

    /// Appends `msg` to the current chunk. Log and publish time: the message's publish stamp,
    /// or `receive_ns` (`CLOCK_MONOTONIC`, ns) if it has none.
    pub fn write<T: Recordable>(&mut self, msg: &T, receive_ns: u64) -> Result<(), RunWriteError> {
        let Some(&channel_id) = self.channels.get(T::TOPIC) else {
            return Err(RunWriteError::UnknownTopic(T::TOPIC.into()));
        };
        self.buf.clear();
        if let Err(e) = msg.encode(&mut self.buf) {
            return Err(self.fail(&e));
        }
        let time = msg.publish_stamp_ns().unwrap_or(receive_ns);
        let count = *self.counts.get(T::TOPIC).unwrap_or(&0);
        let header = mcap::records::MessageHeader {
            channel_id,
            sequence: count as u32,
            log_time: time,
            publish_time: time,
        };
        let mut buf = std::mem::take(&mut self.buf);
        let r = self.writer()?.write_to_known_channel(&header, &buf);
        buf.clear();
        self.buf = buf;
        if let Err(e) = r {
            return Err(self.fail(&e));
        }
        self.counts.insert(T::TOPIC, count + 1);
        self.unflushed += 1;
        Ok(())
    }

    /// Writes a metadata record (`name` and key/value pairs) into the current position of the
    /// file (the recorder's end-of-run counts, for example).
    pub fn write_metadata(
        &mut self,
        name: &str,
        metadata: BTreeMap<String, String>,
    ) -> Result<(), RunWriteError> {
        let record = mcap::records::Metadata {
            name: name.to_string(),
            metadata,
        };
        if let Err(e) = self.writer()?.write_metadata(&record) {
            return Err(self.fail(&e));
        }
        Ok(())
    }

    /// Closes the current chunk, writes it and flushes the file to the OS, so that it survives
    /// a crash of this process.
    pub fn flush_chunk(&mut self) -> Result<(), RunWriteError> {
        if let Err(e) = self.writer()?.flush() {
            return Err(self.fail(&e));
        }
        self.unflushed = 0;
        Ok(())
    }

    /// Writes the last chunk, the summary and the footer, and syncs the file to disk.
    pub fn finish(mut self) -> Result<(), RunWriteError> {
        if let Err(e) = self.writer()?.finish() {
            return Err(self.fail(&e));
        }
        let w = self.writer.take().expect("checked above");
        let file = match w.into_inner().into_inner() {
            Ok(f) => f,
            Err(e) => return Err(self.fail(&e.into_error())),
        };
        file.sync_all().map_err(|e| self.fail(&e))
    }
}

impl Drop for RunWriter {
    fn drop(&mut self) {
        if let Some(mut w) = self.writer.take() {
            // Best effort: a failure here leaves the file readable up to its last chunk.
            if w.finish().is_err() {
                std::mem::forget(w);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state(seq: u64) -> JointState {
        let mut s = JointState::zeroed(3);
        s.seq = seq;
        s.stamp_ns = seq * 1_000_000;
        s.publish_mono_ns = 5_000 + seq;
        s.q[..3].copy_from_slice(&[0.1, -0.2, 0.3 + seq as f64]);
        s.qd[2] = -1.5;
        s.tau_measured[0] = 12.0;
        s.tau_env[1] = 0.5;
        s.last_command_seq = seq.wrapping_sub(1);
        s
    }

    fn trajectory() -> Trajectory {
        let mut t = Trajectory::empty(2);
        t.id = 4;
        t.start_ns = 20_000_000;
        t.n_segments = 2;
        t.durations[..2].copy_from_slice(&[1.0, 0.5]);
        t.coeffs[0][0] = [1.0, 2.0, 0.0, 0.1, 0.0, 0.0];
        t.coeffs[1][1] = [3.0, 0.0, 0.0, 0.0, 0.0, -0.5];
        t
    }

    #[test]
    fn every_message_type_survives_its_json_form() {
        let s = state(7);
        assert_eq!(JointState::from_json(&s.to_json()).unwrap(), s);
        let mut c = JointCommand::zeroed(2, arm_interfaces::ControlLaw::Rbf);
        c.seq = 9;
        c.tau[1] = -3.25;
        c.compute_ns = 1234;
        assert_eq!(JointCommand::from_json(&c.to_json()).unwrap(), c);
        assert_eq!(c.to_json()["law_name"], "rbf");
        let t = trajectory();
        assert_eq!(Trajectory::from_json(&t.to_json()).unwrap(), t);
        let mut p = PlannerStatus::new(2);
        p.phase = arm_interfaces::PlannerPhase::Reached as u32;
        p.joint_error[1] = 0.01;
        assert_eq!(PlannerStatus::from_json(&p.to_json()).unwrap(), p);
        assert_eq!(p.to_json()["phase_name"], "reached");
        let mut d = Diagnostics::new(arm_interfaces::ProcessRole::Plant, "plant");
        d.set_counter(0, "rejected", 3);
        d.exec_p99_s = 1e-5;
        assert_eq!(Diagnostics::from_json(&d.to_json()).unwrap(), d);
        let o = OperatorRequest::new(2, arm_interfaces::OperatorCommand::Reset);
        assert_eq!(OperatorRequest::from_json(&o.to_json()).unwrap(), o);
    }

    #[test]
    fn json_forms_match_the_schema_property_lists() {
        fn check<T: Recordable>(msg: &T) {
            let schema = T::schema();
            let props = schema["properties"].as_object().unwrap();
            let json = msg.to_json();
            let fields = json.as_object().unwrap();
            let mut a: Vec<_> = props.keys().collect();
            let mut b: Vec<_> = fields.keys().collect();
            a.sort();
            b.sort();
            assert_eq!(a, b, "{}", T::SCHEMA_NAME);
        }
        check(&state(1));
        check(&JointCommand::zeroed(2, arm_interfaces::ControlLaw::Pd));
        check(&trajectory());
        check(&PlannerStatus::new(2));
        check(&Diagnostics::new(arm_interfaces::ProcessRole::Plant, "p"));
        check(&OperatorRequest::new(
            1,
            arm_interfaces::OperatorCommand::Enable,
        ));
    }

    #[test]
    fn joint_arrays_are_cut_to_the_joint_count() {
        let v = state(0).to_json();
        assert_eq!(v["q"].as_array().unwrap().len(), 3);
        let t = trajectory().to_json();
        assert_eq!(t["coeffs"].as_array().unwrap().len(), 2);
        assert_eq!(t["coeffs"][0].as_array().unwrap().len(), 2);
    }

    #[test]
    fn creating_a_recording_in_a_missing_directory_names_the_path() {
        let err = RunWriter::create(Path::new("/nonexistent-dir/run.mcap")).unwrap_err();
        assert!(matches!(err, RunWriteError::Create { .. }));
        assert!(
            err.to_string().contains("/nonexistent-dir/run.mcap"),
            "{err}"
        );
    }

    #[test]
    fn a_full_disk_is_reported_as_a_write_error() {
        // /dev/full accepts the open and fails every write with ENOSPC.
        if !Path::new("/dev/full").exists() {
            return;
        }
        let err = match RunWriter::create(Path::new("/dev/full")) {
            Err(e) => e,
            Ok(mut w) => {
                w.write(&state(0), 0).unwrap();
                w.flush_chunk().unwrap_err()
            }
        };
        assert!(matches!(err, RunWriteError::Write { .. }), "{err}");
        assert!(err.to_string().contains("No space left"), "{err}");
    }
}
