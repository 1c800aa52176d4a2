//! The loop core on a toy machine (unit-inertia rotors): the safety net's limits, its checks on
//! the feedback, and the settings' bounds. The same reactions on the real implementations are
//! tested in the plant and bridge crates (`services/bridge/tests/loop_core.rs`).

use arm_interfaces::{ControlLaw, FaultCode, JointCommand, OperatorCommand, MAX_JOINTS};
use arm_loop::{
    Actuation, Feedback, Hardware, LoopCore, LoopSettings, Phase, Power, PowerRequest,
    WatchdogStage,
};

/// Two frictionless unit-inertia rotors; `glitch` adds a one-off position jump to joint 1,
/// `stale` cycles read no new sample (a lost or late bus frame).
struct Rotors {
    q: [f64; 2],
    qd: [f64; 2],
    tau: [f64; 2],
    on: bool,
    steps: u64,
    glitch: Option<f64>,
    stale: u32,
}

impl Hardware for Rotors {
    fn n(&self) -> usize {
        2
    }
    fn simulated(&self) -> bool {
        true
    }
    fn write(&mut self, act: &Actuation) {
        self.on = act.request == PowerRequest::Enable;
        for j in 0..2 {
            self.tau[j] = if self.on { act.tau[j] } else { 0.0 };
            self.qd[j] += self.tau[j] * 1e-3;
            self.q[j] += self.qd[j] * 1e-3;
        }
        self.steps += 1;
    }
    fn read(&mut self, fb: &mut Feedback) {
        // A transport stamps the read it could not make with the time it tried.
        fb.stamp_ns = self.steps * 1_000_000;
        if self.stale > 0 {
            self.stale -= 1;
            fb.fresh = false;
            return;
        }
        fb.fresh = true;
        fb.q[..2].copy_from_slice(&self.q);
        fb.qd[..2].copy_from_slice(&self.qd);
        fb.tau_measured[..2].copy_from_slice(&self.tau);
        if let Some(dq) = self.glitch.take() {
            fb.q[1] += dq;
        }
        fb.power = if self.on {
            Power::Enabled
        } else {
            Power::Disabled
        };
    }
}

fn rotors() -> Rotors {
    Rotors {
        q: [0.0; 2],
        qd: [0.0; 2],
        tau: [0.0; 2],
        on: false,
        steps: 0,
        glitch: None,
        stale: 0,
    }
}

fn settings() -> LoopSettings {
    LoopSettings::simple(1_000_000, &[50.0, 50.0], 3)
}

/// An enabled core; `edit` adjusts the settings first.
fn enabled(edit: impl FnOnce(&mut LoopSettings)) -> (LoopCore<Rotors>, u64) {
    let mut s = settings();
    edit(&mut s);
    let mut core = LoopCore::new(rotors(), s);
    core.operator(OperatorCommand::Enable as u32).unwrap();
    let mut seq = 0;
    for _ in 0..3 {
        send(&mut core, &mut seq, [0.0, 0.0]);
        core.tick();
    }
    assert_eq!(core.phase(), Phase::Running);
    (core, seq)
}

fn send(core: &mut LoopCore<Rotors>, seq: &mut u64, tau: [f64; 2]) {
    *seq += 1;
    let mut c = JointCommand::zeroed(2, ControlLaw::None);
    c.seq = *seq;
    c.state_seq = core.state().seq;
    c.tau[..2].copy_from_slice(&tau);
    core.offer(&c).unwrap();
}

#[test]
fn the_slew_limit_moves_the_applied_torque_one_step_per_cycle_and_counts_it() {
    let (mut core, mut seq) = enabled(|s| s.limits.slew_nm_per_cycle = [4.0; MAX_JOINTS]);
    for k in 1..=3 {
        send(&mut core, &mut seq, [10.0, -1.0]);
        let state = *core.tick();
        let want = (4.0 * k as f64).min(10.0);
        assert_eq!(core.applied_torque(), &[want, -1.0], "cycle {k}");
        // Only joint 1 was limited, and only while it was.
        assert_eq!(state.limited, if k < 3 { 0b01 } else { 0 }, "cycle {k}");
    }
    assert_eq!(
        core.counters().slew_limited,
        2,
        "the third cycle reached the target"
    );
    assert_eq!(core.counters().slewed[..2], [2, 0]);
    assert_eq!(core.counters().clamped[..2], [0, 0]);
}

#[test]
fn outside_a_soft_limit_outward_torque_is_cut_at_once_and_inward_passes() {
    let (mut core, mut seq) = enabled(|s| s.limits.position_max_rad[0] = 0.001);
    while core.state().q[0] <= 0.001 {
        send(&mut core, &mut seq, [20.0, 0.0]);
        core.tick();
    }
    send(&mut core, &mut seq, [20.0, 0.0]);
    core.tick();
    assert_eq!(core.applied_torque()[0], 0.0, "outward torque cut");
    assert!(core.counters().position_limited >= 1);
    assert_eq!(
        core.state().limited,
        0b01,
        "the cut is limiter activity on joint 1"
    );
    assert!(core.counters().clamped[0] >= 1);
    send(&mut core, &mut seq, [-5.0, 0.0]);
    core.tick();
    assert_eq!(core.applied_torque()[0], -5.0, "inward torque passes");
    assert!(core.latched().is_none(), "a soft limit is not a fault");
}

#[test]
fn over_speed_latches_on_the_joint_and_stops() {
    let (mut core, mut seq) = enabled(|s| s.limits.velocity_max_rad_s = [0.05; MAX_JOINTS]);
    for _ in 0..200 {
        send(&mut core, &mut seq, [0.0, 30.0]);
        core.tick();
        if core.latched().is_some() {
            break;
        }
    }
    let l = core.latched().expect("latched");
    assert_eq!((l.code, l.joint), (FaultCode::OverSpeed, Some(1)));
    core.tick();
    assert_eq!(core.phase(), Phase::Disabled);
    assert_eq!(core.state().fault_axis, 1);
}

#[test]
fn an_impossible_position_jump_is_not_published_and_latches_a_feedback_fault() {
    let (mut core, mut seq) = enabled(|s| {
        s.limits.velocity_max_rad_s = [2.0; MAX_JOINTS];
        s.limits.feedback_jump_factor = 2.0;
    });
    let q_before = core.state().q[1];
    core.hardware_mut().glitch = Some(0.5);
    send(&mut core, &mut seq, [0.0, 0.0]);
    core.tick();
    let l = core.latched().expect("latched");
    assert_eq!((l.code, l.joint), (FaultCode::FeedbackFault, Some(1)));
    assert!(
        (core.state().q[1] - q_before).abs() < 1e-3,
        "the jump is not published"
    );
}

#[test]
fn without_a_hold_stage_the_third_missed_cycle_times_out() {
    let (mut core, mut seq) = enabled(|_| {});
    send(&mut core, &mut seq, [1.0, 1.0]);
    core.tick();
    for _ in 0..2 {
        core.tick();
        assert_eq!(core.stage(), WatchdogStage::Reuse);
        assert_eq!(core.applied_torque(), &[1.0, 1.0]);
    }
    core.tick();
    assert_eq!(core.stage(), WatchdogStage::TimedOut);
    assert_eq!(
        core.latched().map(|l| l.code),
        Some(FaultCode::CommandTimeout)
    );
}

#[test]
fn settings_out_of_bounds_are_refused_with_the_field_named() {
    type Edit = fn(&mut LoopSettings);
    let cases: [(Edit, &str); 4] = [
        (
            |s| s.limits.tau_max_nm[1] = f64::NAN,
            "joint 2 torque limit",
        ),
        (
            |s| s.limits.slew_nm_per_cycle[0] = 0.0,
            "joint 1 torque slew",
        ),
        (|s| s.watchdog.reuse_cycles = 5000, "reuse_cycles"),
        (|s| s.period_ns = 0, "period"),
    ];
    for (edit, field) in cases {
        let mut s = settings();
        edit(&mut s);
        let e = s.validate(2).unwrap_err();
        assert_eq!(e.field, field, "{e}");
    }
    assert!(settings().validate(2).is_ok());
}

/// A torque accepted before a stop is gone after a re-enable: without a new command the
/// re-enabled loop holds (the PD around where it is), it does not apply the old target.
#[test]
fn after_a_stop_a_re_enable_never_applies_a_torque_accepted_before_it() {
    let (mut core, mut seq) = enabled(|_| {});
    send(&mut core, &mut seq, [10.0, -10.0]);
    core.tick();
    assert_eq!(core.applied_torque(), &[10.0, -10.0]);
    core.operator(OperatorCommand::Disable as u32).unwrap();
    while core.phase() != Phase::Disabled {
        core.tick();
    }
    core.operator(OperatorCommand::Enable as u32).unwrap();
    for _ in 0..3 {
        core.tick();
        let applied = core.applied_torque();
        assert!(
            applied.iter().all(|t| t.abs() < 1.0),
            "old target applied: {applied:?}"
        );
    }
}

/// Past a soft position limit, outward torque is cut at once, even under a slew limit that
/// would otherwise let it decay one step per cycle; inward torque still moves at the slew rate.
#[test]
fn outward_torque_past_a_soft_limit_is_cut_at_once_not_slewed_down() {
    let (mut core, mut seq) = enabled(|s| {
        s.limits.position_max_rad[0] = 0.0005;
        s.limits.slew_nm_per_cycle = [2.0; MAX_JOINTS];
    });
    let mut before = 0.0;
    while core.state().q[0] <= 0.0005 {
        send(&mut core, &mut seq, [20.0, 0.0]);
        core.tick();
        before = core.applied_torque()[0];
    }
    assert!(before > 2.0, "the torque had ramped up: {before}");
    send(&mut core, &mut seq, [20.0, 0.0]);
    let state = *core.tick();
    assert_eq!(core.applied_torque()[0], 0.0, "cut at once");
    assert_eq!(state.limited & 1, 1);
    send(&mut core, &mut seq, [-20.0, 0.0]);
    core.tick();
    assert_eq!(core.applied_torque()[0], -2.0, "inward, one slew step");
}

/// Past a soft position limit by more than the hard margin (here the joint coasts on: outward
/// torque is cut, but nothing brakes it), the loop latches `PositionLimit` on that joint and
/// stops; within the margin it only cuts the torque.
#[test]
fn past_the_hard_margin_beyond_a_soft_limit_the_loop_latches_a_position_limit_fault() {
    let (mut core, mut seq) = enabled(|s| {
        s.limits.position_max_rad[0] = 0.001;
        s.limits.position_margin_rad = 0.01;
    });
    let mut within_margin_seen = false;
    for _ in 0..10_000 {
        send(&mut core, &mut seq, [20.0, 0.0]);
        core.tick();
        let q = core.state().q[0];
        if q > 0.001 && q <= 0.011 {
            within_margin_seen = true;
            assert!(core.latched().is_none(), "within the margin at {q} rad");
        }
        if core.latched().is_some() {
            break;
        }
    }
    assert!(within_margin_seen, "the joint crossed the soft limit first");
    let l = core.latched().expect("latched past the margin");
    assert_eq!((l.code, l.joint), (FaultCode::PositionLimit, Some(0)));
    assert!(core.state().q[0] > 0.011);
    assert_eq!(core.state().fault(), Some(FaultCode::PositionLimit));
    assert_eq!(core.state().fault_axis, 0);
    assert!(matches!(core.phase(), Phase::Stopping { quick: true }));
    assert!(
        core.operator(OperatorCommand::Enable as u32).is_err(),
        "enable refused while latched"
    );
}

#[test]
fn a_hard_margin_that_is_not_positive_is_refused() {
    for m in [0.0, -1.0, f64::NAN] {
        let mut s = settings();
        s.limits.position_margin_rad = m;
        assert_eq!(s.validate(2).unwrap_err().field, "position_margin_rad");
    }
}

/// A cycle without a new sample publishes the last one with the time it was taken: the same
/// positions under a new stamp read as an arm that stood still for a cycle, and a controller
/// answers that phantom error with a torque step (on the EtherCAT line, a cycle thread that ran
/// late set its axes ringing at the slew limit for ten cycles).
#[test]
fn a_cycle_without_a_new_sample_publishes_the_last_one_with_its_own_time() {
    let (mut core, mut seq) = enabled(|_| {});
    for _ in 0..5 {
        send(&mut core, &mut seq, [1.0, -1.0]);
        core.tick();
    }
    let before = *core.state();
    core.hardware_mut().stale = 2;
    for k in 1..=2 {
        send(&mut core, &mut seq, [1.0, -1.0]);
        let s = *core.tick();
        assert_eq!(s.seq, before.seq + k, "a state every cycle");
        assert_eq!((s.q, s.qd), (before.q, before.qd), "no new sample");
        assert_eq!(
            s.stamp_ns, before.stamp_ns,
            "the sample's own time, cycle {k}"
        );
    }
    send(&mut core, &mut seq, [1.0, -1.0]);
    let s = *core.tick();
    assert_eq!(
        s.stamp_ns,
        before.stamp_ns + 3_000_000,
        "the next sample, three cycles on"
    );
    assert!(s.q[0] > before.q[0], "the arm moved meanwhile");
    assert_eq!(core.counters().stale_feedback, 2);
}
