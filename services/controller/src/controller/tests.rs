//! Unit tests of [`super::Controller`] on `planar2`: each law's torque against hand-derived
//! values, saturation, anti-windup, the fault policy, centre placement.
#![allow(clippy::field_reassign_with_default)]

use super::gains::to_vector;
use super::*;
use crate::config::{AdaptationScaling, FaultPolicy};
use crate::config::{GainScaling, JointGains};

fn robot() -> Robot {
    Robot::builtin("planar2").unwrap()
}

fn hold(q: &[f64]) -> Setpoint {
    let mut sp = Trajectory::empty(q.len()).sample_at(0.0);
    sp.q[..q.len()].copy_from_slice(q);
    sp
}

fn fixed(law: ControlLaw) -> ControllerConfig {
    let mut cfg = ControllerConfig::default();
    cfg.law = law;
    cfg.gain_scaling = GainScaling::Fixed;
    cfg.kv = JointGains::PerJoint(vec![10.0, 5.0]);
    cfg.lambda = JointGains::Scalar(20.0);
    cfg
}

fn state(q: &[f64], qd: &[f64]) -> MeasuredState {
    let mut s = MeasuredState::at_rest(0.0, &robot());
    s.q.as_mut_slice()[..q.len()].copy_from_slice(q);
    s.qd.as_mut_slice()[..qd.len()].copy_from_slice(qd);
    s
}

#[test]
fn command_then_learn_is_update_bit_for_bit_and_learning_waits_for_learn() {
    let cfg = fixed(ControlLaw::Rbf);
    let mut whole = Controller::new(&cfg, &robot(), 1000.0).unwrap();
    let mut split = Controller::new(&cfg, &robot(), 1000.0).unwrap();
    for k in 0..200 {
        let mut s = state(&[0.02 * (k as f64 * 0.1).sin(), -0.01], &[0.1, 0.0]);
        s.t = k as f64 * 1e-3;
        let sp = hold(&[0.0, 0.0]);
        let a = whole.update(&s, &sp).unwrap();
        let before = split.network().unwrap().weight_norm();
        let b = split.command(&s, &sp).unwrap();
        assert_eq!(
            split.network().unwrap().weight_norm(),
            before,
            "learned before learn()"
        );
        split.learn();
        assert_eq!(a.tau, b.tau, "cycle {k}");
    }
    assert!(whole.network().unwrap().weight_norm() > 0.0);
    assert_eq!(
        whole.network().unwrap().weights(0),
        split.network().unwrap().weights(0)
    );
    assert_eq!(
        whole.network().unwrap().weights(1),
        split.network().unwrap().weights(1)
    );
}

#[test]
fn pd_is_kv_times_the_filtered_error_minus_the_environment_torque() {
    let mut sut = Controller::new(&fixed(ControlLaw::Pd), &robot(), 1000.0).unwrap();
    let mut s = state(&[0.0, 0.01], &[0.1, 0.0]);
    s.tau_env[0] = 0.5;
    let out = sut.update(&s, &hold(&[0.0, 0.0])).unwrap();
    // r = ė + Λe: joint 1: −0.1; joint 2: 20 · (−0.01) = −0.2
    assert!((out.r[0] + 0.1).abs() < 1e-12 && (out.r[1] + 0.2).abs() < 1e-12);
    assert!((out.tau[0] - (10.0 * -0.1 - 0.5)).abs() < 1e-12);
    assert!((out.tau[1] - 5.0 * -0.2).abs() < 1e-12);
    assert_eq!(out.tau[2], 0.0);
}

#[test]
fn torque_is_saturated_at_the_robot_limits_and_flagged() {
    let mut sut = Controller::new(&fixed(ControlLaw::Pd), &robot(), 1000.0).unwrap();
    let out = sut
        .update(&state(&[-1.0, 0.0], &[0.0, 0.0]), &hold(&[0.0, 0.0]))
        .unwrap();
    let limit = robot().joints[0].limits.tau_max;
    assert_eq!(out.tau[0], limit);
    assert!(out.saturated[0] && !out.saturated[1]);
    assert!(out.tau_unsaturated[0] > limit);
}

#[test]
fn non_finite_input_gives_no_torque() {
    let mut sut = Controller::new(&fixed(ControlLaw::Rbf), &robot(), 1000.0).unwrap();
    let err = sut
        .update(&state(&[f64::NAN, 0.0], &[0.0, 0.0]), &hold(&[0.0, 0.0]))
        .unwrap_err();
    assert_eq!(err, ControlUpdateError::NonFiniteInput { joint: 0 });
}

#[test]
fn the_boundary_layer_is_linear_inside_and_sgn_when_phi_is_zero() {
    let mut cfg = fixed(ControlLaw::Rbf);
    cfg.robust.limit_slope = false;
    cfg.rbf.gamma = 0.0;
    let mut sut = Controller::new(&cfg, &robot(), 1000.0).unwrap();
    // r_2 = Λ e = 20 · 0.001 = 0.02 < φ = 0.05: robust term 1.5 · 0.4
    let out = sut
        .update(&state(&[0.0, -0.001], &[0.0, 0.0]), &hold(&[0.0, 0.0]))
        .unwrap();
    assert!(
        (out.tau[1] - (5.0 * 0.02 + 1.5 * 0.4)).abs() < 1e-9,
        "{}",
        out.tau[1]
    );
    cfg.robust.phi = 0.0;
    let mut sut = Controller::new(&cfg, &robot(), 1000.0).unwrap();
    let out = sut
        .update(&state(&[0.0, -0.001], &[0.0, 0.0]), &hold(&[0.0, 0.0]))
        .unwrap();
    assert!(
        (out.tau[1] - (5.0 * 0.02 + 1.5)).abs() < 1e-9,
        "{}",
        out.tau[1]
    );
}

#[test]
fn a_saturated_joint_does_not_learn_in_the_direction_it_is_stuck() {
    let mut cfg = fixed(ControlLaw::Rbf);
    cfg.rbf.adaptation = AdaptationScaling::Uniform;
    cfg.rbf.gamma = 100.0;
    let mut sut = Controller::new(&cfg, &robot(), 1000.0).unwrap();
    // joint 1 far off (saturated), joint 2 slightly off (not saturated)
    let s = state(&[-1.0, -0.001], &[0.0, 0.0]);
    for _ in 0..10 {
        sut.update(&s, &hold(&[0.0, 0.0])).unwrap();
    }
    let net = sut.network().unwrap();
    assert!(
        net.weights(0).iter().all(|w| *w == 0.0),
        "saturated joint learned"
    );
    assert!(
        net.weights(1).iter().any(|w| *w != 0.0),
        "free joint did not learn"
    );
    cfg.saturation.anti_windup = false;
    let mut sut = Controller::new(&cfg, &robot(), 1000.0).unwrap();
    sut.update(&s, &hold(&[0.0, 0.0])).unwrap();
    assert!(sut.network().unwrap().weights(0).iter().any(|w| *w != 0.0));
}

#[test]
fn on_fault_the_weights_freeze_keep_adapting_or_reset_as_configured() {
    let s = state(&[0.0, -0.001], &[0.0, 0.0]);
    let sp = hold(&[0.0, 0.0]);
    let mut norms = Vec::new();
    for policy in [FaultPolicy::Freeze, FaultPolicy::Keep, FaultPolicy::Reset] {
        let mut cfg = fixed(ControlLaw::Rbf);
        cfg.rbf.on_fault = policy;
        let mut sut = Controller::new(&cfg, &robot(), 1000.0).unwrap();
        for _ in 0..5 {
            sut.update(&s, &sp).unwrap();
        }
        let before = sut.network().unwrap().weight_norm();
        assert!(before > 0.0);
        sut.set_fault(true);
        for _ in 0..5 {
            sut.update(&s, &sp).unwrap();
        }
        norms.push((before, sut.network().unwrap().weight_norm()));
    }
    assert_eq!(norms[0].0, norms[0].1, "freeze changed Ŵ");
    assert!(norms[1].1 > norms[1].0, "keep stopped adapting");
    assert_eq!(norms[2].1, 0.0, "reset kept Ŵ");
}

#[test]
fn computed_torque_with_the_exact_model_on_the_path_is_inverse_dynamics() {
    let mut cfg = ControllerConfig::default();
    cfg.law = ControlLaw::ComputedTorque;
    cfg.saturation.torque_limits = vec![1e6, 1e6];
    let r = robot();
    let mut sut = Controller::new(&cfg, &r, 1000.0).unwrap();
    let mut sp = hold(&[0.3, -0.2]);
    sp.qd[0] = 0.5;
    sp.qdd[1] = 2.0;
    let s = state(&[0.3, -0.2], &[0.5, 0.0]);
    let out = sut.update(&s, &sp).unwrap();
    let expected = arm_model::rnea::rnea(&r, &s.q, &s.qd, &to_vector(&sp.qdd, 2));
    assert!(
        (out.tau - expected).norm() < 1e-9,
        "{} vs {}",
        out.tau,
        expected
    );
}

#[test]
fn prepare_places_the_centres_on_the_trajectory_every_spacing() {
    let mut t = Trajectory::empty(2);
    t.id = 7;
    t.n_segments = 2;
    t.durations[0] = 1.0;
    t.durations[1] = 1.0;
    let mut sut = Controller::new(&ControllerConfig::default(), &robot(), 1000.0).unwrap();
    assert_eq!(
        sut.network().unwrap().nodes(),
        7,
        "generic grid before a trajectory"
    );
    sut.prepare(&t);
    assert_eq!(sut.network().unwrap().nodes(), 5, "2 s every 0.5 s");
}
