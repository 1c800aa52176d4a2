//! Messages for the tests: proptest strategies for every recorded type, and the values the
//! JSON-format fixture holds.
#![allow(dead_code)]

use arm_interfaces::*;
use proptest::prelude::*;

/// Any finite float, subnormal and huge ones included (NaN != NaN would fail equality, and
/// JSON has no infinities; `roundtrip.rs` checks those bit for bit).
pub fn float() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => -1e6..1e6f64,
        1 => prop::num::f64::ANY.prop_filter("finite", |x| x.is_finite()),
    ]
}

/// `n` floats in a zeroed array of `N` (what a decoder gives back for the rest).
pub fn array<const N: usize>(n: usize, v: &[f64]) -> [f64; N] {
    let mut a = [0.0; N];
    a[..n].copy_from_slice(&v[..n]);
    a
}

prop_compose! {
    pub fn joint_state()(n in 0..=MAX_JOINTS, v in prop::collection::vec(float(), 4 * MAX_JOINTS),
        u in prop::array::uniform12(any::<u64>()), w in prop::array::uniform4(any::<u32>()))
        -> JointState {
        let mut s = JointState::zeroed(n);
        (s.seq, s.stamp_ns, s.publish_mono_ns, s.last_command_seq) = (u[0], u[1], u[2], u[3]);
        (s.commands_rejected, s.sequence_gaps, s.stale_ticks, s.loop_latency_ns) = (u[4], u[5], u[6], u[7]);
        (s.status, s.fault_code, s.fault_axis) = (w[0], w[1], w[2]);
        s.q = array(n, &v[..MAX_JOINTS]);
        s.qd = array(n, &v[MAX_JOINTS..]);
        s.tau_measured = array(n, &v[2 * MAX_JOINTS..]);
        s.tau_env = array(n, &v[3 * MAX_JOINTS..]);
        s
    }
}

prop_compose! {
    pub fn joint_command()(n in 0..=MAX_JOINTS, v in prop::collection::vec(float(), MAX_JOINTS),
        u in prop::array::uniform6(any::<u64>()), law in prop_oneof![0..8u32, any::<u32>()])
        -> JointCommand {
        let mut c = JointCommand::zeroed(n, ControlLaw::Pd);
        (c.seq, c.publish_mono_ns, c.state_seq) = (u[0], u[1], u[2]);
        (c.state_stamp_ns, c.state_publish_mono_ns, c.compute_ns) = (u[3], u[4], u[5]);
        c.law = law;
        c.tau = array(n, &v);
        c
    }
}

prop_compose! {
    pub fn trajectory()(n in 0..=MAX_JOINTS, segments in 0..=4usize,
        v in prop::collection::vec(float(), 4 * (1 + MAX_JOINTS * QUINTIC_COEFFS)),
        id in any::<u64>(), start in any::<u64>()) -> Trajectory {
        let mut t = Trajectory::empty(n);
        (t.id, t.start_ns, t.n_segments) = (id, start, segments as u32);
        let mut v = v.into_iter();
        for k in 0..segments {
            t.durations[k] = v.next().unwrap();
            for j in 0..n {
                for c in 0..QUINTIC_COEFFS {
                    t.coeffs[k][j][c] = v.next().unwrap();
                }
            }
        }
        t
    }
}

prop_compose! {
    pub fn planner_status()(n in 0..=MAX_JOINTS, v in prop::collection::vec(float(), MAX_JOINTS + 5),
        u in prop::array::uniform3(any::<u64>()), w in prop::array::uniform3(any::<u32>()),
        phase in prop_oneof![0..7u32, any::<u32>()]) -> PlannerStatus {
        let mut p = PlannerStatus::new(n);
        (p.seq, p.stamp_ns, p.trajectory_id) = (u[0], u[1], u[2]);
        (p.phase, p.segment, p.n_segments) = (phase, w[0], w[1]);
        p.joint_error = array(n, &v);
        (p.progress, p.max_joint_error, p.ee_error_m) = (v[MAX_JOINTS], v[MAX_JOINTS + 1], v[MAX_JOINTS + 2]);
        (p.ee_max_error_m, p.ee_tolerance_m) = (v[MAX_JOINTS + 3], v[MAX_JOINTS + 4]);
        p
    }
}

prop_compose! {
    pub fn diagnostics()(name in "[a-z0-9_-]{0,40}", counters in prop::collection::vec(("[a-z]{1,20}", any::<u64>()), 0..=12),
        u in prop::array::uniform5(any::<u64>()), w in prop::array::uniform3(any::<u32>()),
        v in prop::collection::vec(float(), 9)) -> Diagnostics {
        let mut d = Diagnostics::new(ProcessRole::Plant, &name);
        (d.seq, d.publish_mono_ns, d.cycles, d.overruns, d.faults) = (u[0], u[1], u[2], u[3], u[4]);
        (d.pid, d.role, d.last_fault) = (w[0], w[1], w[2]);
        (d.period_mean_s, d.period_p99_s, d.period_max_s) = (v[0], v[1], v[2]);
        (d.exec_mean_s, d.exec_p99_s, d.exec_max_s) = (v[3], v[4], v[5]);
        (d.latency_p50_s, d.latency_p99_s, d.latency_max_s) = (v[6], v[7], v[8]);
        for (i, (n, x)) in counters.iter().enumerate() {
            d.set_counter(i, n, *x);
        }
        d
    }
}

prop_compose! {
    pub fn operator_request()(seq in any::<u64>(), t in any::<u64>(), command in any::<u32>()) -> OperatorRequest {
        OperatorRequest { seq, publish_mono_ns: t, command, reserved: 0, mac: 0 }
    }
}

// The values of tests/fixtures/json-v1.mcap, written by the JSON-format writer (analysis
// record.rs before arm-recording) in this order: the trajectory (receive time 42), states and
// commands 0..3 interleaved, the planner status (43), the diagnostics (44), the operator
// request (45), then a metadata record `rbf-arm.recorder` {domain: fixture}.

pub fn fixture_state(seq: u64) -> JointState {
    let mut s = JointState::zeroed(3);
    s.seq = seq;
    s.stamp_ns = seq * 1_000_000;
    s.publish_mono_ns = 5_000 + seq;
    s.q[..3].copy_from_slice(&[0.1, -0.2, 0.3 + seq as f64]);
    s.qd[2] = -1.5;
    s.tau_measured[0] = 12.0;
    s.tau_env[1] = 0.5;
    s.last_command_seq = seq.wrapping_sub(1);
    s.loop_latency_ns = 900 + seq;
    s
}

pub fn fixture_command(seq: u64) -> JointCommand {
    let mut c = JointCommand::zeroed(2, ControlLaw::Rbf);
    c.seq = seq;
    c.publish_mono_ns = 5_500 + seq;
    c.state_seq = seq;
    c.tau[1] = -3.25 + seq as f64 / 3.0;
    c.compute_ns = 1234;
    c
}

pub fn fixture_trajectory() -> Trajectory {
    let mut t = Trajectory::empty(2);
    t.id = 4;
    t.start_ns = 20_000_000;
    t.n_segments = 2;
    t.durations[..2].copy_from_slice(&[1.0, 0.5]);
    t.coeffs[0][0] = [1.0, 2.0, 0.0, 0.1, 0.0, 0.0];
    t.coeffs[1][1] = [3.0, 0.0, 0.0, 0.0, 0.0, -0.5];
    t
}

pub fn fixture_status() -> PlannerStatus {
    let mut p = PlannerStatus::new(2);
    p.seq = 3;
    p.phase = PlannerPhase::Reached as u32;
    p.joint_error[1] = 0.01;
    p
}

pub fn fixture_diagnostics() -> Diagnostics {
    let mut d = Diagnostics::new(ProcessRole::Plant, "plant");
    d.pid = 4242;
    d.seq = 1;
    d.set_counter(0, "rejected", 3);
    d.exec_p99_s = 1e-5;
    d
}

pub fn fixture_operator() -> OperatorRequest {
    OperatorRequest {
        seq: 2,
        publish_mono_ns: 77_000,
        command: OperatorCommand::Reset as u32,
        reserved: 0,
        mac: 0,
    }
}
