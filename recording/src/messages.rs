//! The recorded messages: ONE field list each, in wire order. Adding a message (or a field) is
//! an edit here only: its schema, CDR encoding, decoding and old-JSON decoding follow. A new
//! message also needs its topic in `arm_interfaces::services::ALL`, a line in
//! [`crate::writer::RunWriter::create`] and a `Vec` in [`crate::reader::Run`].
//!
//! Log time: the message's `publish_mono_ns` (`CLOCK_MONOTONIC`, ns) where it has one (state,
//! command, diagnostics, operator), the recorder's receive time otherwise (trajectory, planner
//! status). Joint arrays are cut to `n_joints`, a trajectory's to `n_segments`.

use arm_interfaces::{
    services, ControlLaw, Counter, Diagnostics, JointCommand, JointState, OperatorRequest,
    ParameterEvent, PlannerStatus, ProcessRole, Trajectory, TuningKind, TuningOutcome, MAX_JOINTS,
    MAX_SEGMENTS,
};
use std::borrow::Cow;

crate::record_message! {
    JointState as "rbf_arm/msg/JointState" on services::JOINT_STATE,
    new JointState::zeroed(0),
    log_time |m| Some(m.publish_mono_ns), sequence |m| Some((0, m.seq));
    {
        /// tick number
        seq: u64,
        /// plant time, ns
        stamp_ns: u64,
        /// CLOCK_MONOTONIC at publish, ns
        publish_mono_ns: u64,
        /// number of joints
        n_joints: count(MAX_JOINTS),
        /// status bits
        status: u32,
        /// fault code
        fault_code: u32,
        /// faulty axis, 0-based
        fault_axis: u32,
        /// joint positions, rad
        q: cut(n_joints),
        /// joint velocities, rad/s
        qd: cut(n_joints),
        /// applied joint torque, N·m
        tau_measured: cut(n_joints),
        /// environment torque, N·m
        tau_env: cut(n_joints),
        /// last accepted command seq
        last_command_seq: u64,
        /// commands rejected so far
        commands_rejected: u64,
        /// command sequence gaps so far
        sequence_gaps: u64,
        /// ticks without a fresh command
        stale_ticks: u64,
        /// state publish to command receipt, ns
        loop_latency_ns: u64(optional),
        /// joints whose torque the loop's safety net changed (bit j)
        limited: u32(appended),
    }
}

/// The name of control law code `law` (`unknown-N` for a code this build does not know).
fn law_name(law: u32) -> Cow<'static, str> {
    match ControlLaw::from_u32(law) {
        Some(l) => Cow::Borrowed(l.name()),
        None => Cow::Owned(format!("unknown-{law}")),
    }
}

crate::record_message! {
    JointCommand as "rbf_arm/msg/JointCommand" on services::JOINT_COMMAND,
    new JointCommand::zeroed(0, ControlLaw::Pd),
    log_time |m| Some(m.publish_mono_ns), sequence |m| Some((0, m.seq));
    {
        /// command number
        seq: u64,
        /// CLOCK_MONOTONIC at publish, ns
        publish_mono_ns: u64,
        /// seq of the answered state
        state_seq: u64,
        /// plant time of the answered state, ns
        state_stamp_ns: u64,
        /// publish time of the answered state, ns
        state_publish_mono_ns: u64,
        /// controller compute time, ns
        compute_ns: u64,
        /// number of joints
        n_joints: count(MAX_JOINTS),
        /// control law code
        law: u32,
        /// control law name
        law_name: derived(|m| law_name(m.law)),
        /// commanded joint torque, N·m
        tau: cut(n_joints),
        /// joints whose torque the controller's limiters changed (bit j)
        limited: u32(appended),
    }
}

crate::record_message! {
    // Plans are numbered +1 each, but the planner may skip ids: gaps are not lost samples.
    Trajectory as "rbf_arm/msg/Trajectory" on services::TRAJECTORY,
    new Trajectory::empty(0),
    log_time |_m| None, sequence |_m| None;
    {
        /// trajectory id
        id: u64,
        /// start of segment 0, plant time, ns
        start_ns: u64,
        /// number of joints
        n_joints: count(MAX_JOINTS),
        /// number of segments
        n_segments: count(MAX_SEGMENTS),
        /// segment durations, s
        durations: cut(n_segments),
        /// quintic coefficients a0..a5 (rad/s^k), flattened [segment][joint][k]
        coeffs: quintics(n_segments, n_joints),
    }
}

crate::record_message! {
    PlannerStatus as "rbf_arm/msg/PlannerStatus" on services::PLANNER_STATUS,
    new PlannerStatus::new(0),
    log_time |_m| None, sequence |m| Some((0, m.seq));
    {
        /// report number
        seq: u64,
        /// plant time of the state, ns
        stamp_ns: u64,
        /// trajectory being tracked
        trajectory_id: u64,
        /// planner phase code
        phase: u32,
        /// planner phase
        phase_name: derived(|m| m.phase().map(|p| p.name()).unwrap_or("unknown")),
        /// number of joints
        n_joints: count(MAX_JOINTS),
        /// active segment
        segment: u32,
        /// number of segments
        n_segments: u32,
        /// fraction elapsed, 0..1
        progress: f64,
        /// joint error q_d - q, rad
        joint_error: cut(n_joints),
        /// largest joint error so far, rad
        max_joint_error: f64,
        /// end-effector position error, m
        ee_error_m: f64,
        /// largest end-effector error so far, m
        ee_max_error_m: f64,
        /// verdict tolerance, m
        ee_tolerance_m: f64,
    }
}

crate::record_struct! {
    Counter as "rbf_arm/Counter", new Counter::EMPTY;
    {
        /// counter name
        name: text,
        /// counter value
        value: u64,
    }
}

crate::record_message! {
    Diagnostics as "rbf_arm/msg/Diagnostics" on services::DIAGNOSTICS,
    new Diagnostics::new(ProcessRole::Supervisor, ""),
    log_time |m| Some(m.publish_mono_ns), sequence |m| Some((m.pid as u64, m.seq));
    {
        /// report number of this process
        seq: u64,
        /// CLOCK_MONOTONIC at publish, ns
        publish_mono_ns: u64,
        /// process id
        pid: u32,
        /// process role code
        role: u32,
        /// process name
        name: text,
        /// cycles since start
        cycles: u64,
        /// cycles over their deadline
        overruns: u64,
        /// faults since start
        faults: u64,
        /// last fault code
        last_fault: u32,
        /// cycle period mean, s
        period_mean_s: f64,
        /// cycle period p99, s
        period_p99_s: f64,
        /// cycle period max, s
        period_max_s: f64,
        /// compute time mean, s
        exec_mean_s: f64,
        /// compute time p99, s
        exec_p99_s: f64,
        /// compute time max, s
        exec_max_s: f64,
        /// loop latency p50, s
        latency_p50_s: f64,
        /// loop latency p99, s
        latency_p99_s: f64,
        /// loop latency max, s
        latency_max_s: f64,
        /// the named counters in use
        counters: nested(Counter, |m| m.counters()),
    }
}

crate::record_message! {
    // Several senders (arm, panels) share the channel and cannot be told apart.
    OperatorRequest as "rbf_arm/msg/OperatorRequest" on services::OPERATOR,
    new OperatorRequest { seq: 0, publish_mono_ns: 0, command: 0, reserved: 0, mac: 0 },
    log_time |m| Some(m.publish_mono_ns), sequence |_m| None;
    {
        /// request number of its sender
        seq: u64,
        /// CLOCK_MONOTONIC at send, ns
        publish_mono_ns: u64,
        /// operator command code
        command: u32,
    }
}

crate::record_message! {
    // One per live-tuning request the controller decided (`arm set`, `arm switch`).
    ParameterEvent as "rbf_arm/msg/ParameterEvent" on services::PARAMETER_EVENT,
    new ParameterEvent::empty(),
    log_time |m| Some(m.publish_mono_ns), sequence |m| Some((0, m.seq));
    {
        /// event number
        seq: u64,
        /// CLOCK_MONOTONIC at publish, ns
        publish_mono_ns: u64,
        /// plant time of the cycle boundary it was decided at, ns
        stamp_ns: u64,
        /// seq of the state of that cycle (the change acts from the next command)
        state_seq: u64,
        /// seq of the request
        request_seq: u64,
        /// request kind code (1 set, 2 switch)
        kind: u32,
        /// request kind
        kind_name: derived(|m| TuningKind::from_u32(m.kind).map(|k| k.name()).unwrap_or("unknown")),
        /// outcome code (1 applied, 2 refused)
        outcome: u32,
        /// outcome
        outcome_name: derived(|m| TuningOutcome::from_u32(m.outcome).map(|o| o.name()).unwrap_or("unknown")),
        /// control law code before
        law_before: u32,
        /// control law code after
        law_after: u32,
        /// control law after
        law_name: derived(|m| law_name(m.law_after)),
        /// the request: key=value lines, or the law
        request: text,
        /// what was applied (key: old -> new per line) or why not
        result: text,
    }
}
