//! Unit tests of [`super::Controller`] on `planar2`: each law's torque against hand-derived
//! values, saturation, anti-windup, the fault policy, centre placement.
#![allow(clippy::field_reassign_with_default)]

use super::gains::to_vector;
use super::*;
use crate::config::{AdaptationScaling, FaultPolicy, TauEnvSource};
use crate::config::{GainScaling, JointGains};

fn robot() -> Robot {
    Robot::builtin("planar2").unwrap()
}

fn hold(q: &[f64]) -> Setpoint {
    Setpoint::at_rest(q)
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

fn shaped(law: ControlLaw, slew: [f64; 2], res: [f64; 2]) -> ControllerConfig {
    let mut cfg = fixed(law);
    cfg.actuator = arm_interfaces::ActuatorLimits::unlimited(2);
    cfg.actuator.slew_nm_per_cycle[..2].copy_from_slice(&slew);
    cfg.actuator.resolution_nm[..2].copy_from_slice(&res);
    cfg
}

#[test]
fn pid_adds_ki_times_the_integral_of_r_with_ki_from_the_rule() {
    let mut cfg = fixed(ControlLaw::Pid);
    cfg.pid.ki_factor = 0.5;
    let mut sut = Controller::new(&cfg, &robot(), 1000.0).unwrap();
    let s = state(&[0.0, -0.001], &[0.0, 0.0]);
    // r_2 = Λ e = 0.02; K_i,2 = κ Λ K_v,2 = 0.5 · 20 · 5 = 50
    let first = sut.update(&s, &hold(&[0.0, 0.0])).unwrap();
    assert!((first.tau[1] - 5.0 * 0.02).abs() < 1e-12);
    let second = sut.update(&s, &hold(&[0.0, 0.0])).unwrap();
    assert!(
        (second.tau[1] - (5.0 * 0.02 + 50.0 * 0.02 * 1e-3)).abs() < 1e-12,
        "{}",
        second.tau[1]
    );
}

#[test]
fn a_saturated_pid_joint_stops_integrating_and_the_integral_is_clamped_without_anti_windup() {
    let mut cfg = fixed(ControlLaw::Pid);
    // joint 1 far off: K_v r = 10 · 20 = 200 N·m > 50 N·m, saturated.
    let s = state(&[-1.0, -0.001], &[0.0, 0.0]);
    let mut sut = Controller::new(&cfg, &robot(), 1000.0).unwrap();
    let mut outs = Vec::new();
    for _ in 0..50 {
        outs.push(sut.update(&s, &hold(&[0.0, 0.0])).unwrap());
    }
    assert!(outs.iter().all(|o| o.saturated[0]));
    assert_eq!(
        outs[0].tau_unsaturated[0], outs[49].tau_unsaturated[0],
        "joint 1 wound up"
    );
    assert!(
        outs[49].tau[1] > outs[0].tau[1],
        "joint 2 did not integrate"
    );
    cfg.saturation.anti_windup = false;
    let mut sut = Controller::new(&cfg, &robot(), 1000.0).unwrap();
    let mut last = None;
    for _ in 0..5000 {
        last = Some(sut.update(&s, &hold(&[0.0, 0.0])).unwrap());
    }
    // K_i z is clamped at the 50 N·m limit: 200 + 50 at most.
    let u = last.unwrap().tau_unsaturated[0];
    assert!((u - 250.0).abs() < 1e-9, "{u}");
}

#[test]
fn the_rbf_law_does_not_learn_on_a_joint_held_by_its_slew_limit() {
    let mut cfg = shaped(ControlLaw::Rbf, [0.01, f64::INFINITY], [0.0, 0.0]);
    cfg.rbf.adaptation = AdaptationScaling::Uniform;
    cfg.rbf.gamma = 100.0;
    let mut sut = Controller::new(&cfg, &robot(), 1000.0).unwrap();
    let s = state(&[-0.01, -0.001], &[0.0, 0.0]);
    for k in 0..10 {
        let out = sut.update(&s, &hold(&[0.0, 0.0])).unwrap();
        assert!(out.slewed[0] && !out.slewed[1]);
        assert!((out.tau[0] - 0.01 * (k + 1) as f64).abs() < 1e-12);
    }
    let net = sut.network().unwrap();
    assert!(
        net.weights(0).iter().all(|w| *w == 0.0),
        "slewed joint learned"
    );
    assert!(
        net.weights(1).iter().any(|w| *w != 0.0),
        "free joint did not learn"
    );
    assert_eq!(sut.limiter_counts().slew[..2], [10, 0]);
    assert_eq!(sut.limiter_counts().saturation[..2], [0, 0]);
}

#[test]
fn the_controller_sends_torques_on_the_drive_grid_that_average_to_the_law() {
    let res = 0.05;
    let mut sut = Controller::new(
        &shaped(ControlLaw::Pd, [f64::INFINITY; 2], [res; 2]),
        &robot(),
        1e3,
    )
    .unwrap();
    // PD: τ_1 = 10 · (−0.1 − 20 · 0.00123) = −1.246 N·m, every cycle.
    let s = state(&[0.00123, 0.0], &[0.1, 0.0]);
    let n = 400;
    let mut sum = 0.0;
    for _ in 0..n {
        let out = sut.update(&s, &hold(&[0.0, 0.0])).unwrap();
        assert!(((out.tau[0] / res) - (out.tau[0] / res).round()).abs() < 1e-9);
        sum += out.tau[0];
    }
    let want = 10.0 * (-0.1 - 20.0 * 0.00123);
    assert!((sum / n as f64 - want).abs() <= res / (2.0 * n as f64) + 1e-12);
}

#[test]
fn the_actuator_torque_limit_tightens_saturation() {
    let mut cfg = fixed(ControlLaw::Pd);
    cfg.actuator = arm_interfaces::ActuatorLimits::unlimited(2);
    cfg.actuator.torque_limit_nm[0] = 7.0;
    let sut = Controller::new(&cfg, &robot(), 1000.0).unwrap();
    assert_eq!(sut.torque_limits()[0], 7.0);
    assert_eq!(sut.torque_limits()[1], robot().joints[1].limits.tau_max);
    cfg.actuator = arm_interfaces::ActuatorLimits::unlimited(3);
    assert!(matches!(
        Controller::new(&cfg, &robot(), 1000.0),
        Err(ControllerCreateError::Actuator(_))
    ));
}

/// A one-joint arm turning about a vertical axis without friction: M q̈ = τ, a double
/// integrator.
fn rotor() -> Robot {
    Robot::from_toml_str(
        "name = \"rotor\"\nconvention = \"standard\"\ngravity = [0.0, 0.0, -9.81]\n\
         [[joint]]\nname = \"j\"\na = 0.5\nalpha_deg = 0.0\nd = 0.0\nq_min_deg = -170.0\n\
         q_max_deg = 170.0\nqd_max_rad_s = 3.0\nqdd_max_rad_s2 = 20.0\ntau_max = 50.0\n\
         mass = 2.0\ncom = [-0.25, 0.0, 0.0]\ninertia = { xx = 0.001, yy = 0.04, zz = 0.04 }\n\
         armature = 0.02\nviscous = 0.0\ncoulomb_pos = 0.0\ncoulomb_neg = 0.0\n",
        "test",
    )
    .unwrap()
}

#[test]
fn the_delay_predictor_integrates_the_sent_commands_exactly_on_a_double_integrator() {
    let robot = rotor();
    let m = arm_model::crba::mass_matrix(&robot, &JointVector::zeros())[(0, 0)];
    let mut sut = predictor::DelayPredictor::new(3, 0.0);
    let t = 1e-3;
    for tau in [1.0, 2.0, 3.0] {
        let mut v = JointVector::zeros();
        v[0] = tau;
        sut.push(&v);
    }
    let mut s = MeasuredState::at_rest(0.2, &robot);
    s.q[0] = 0.1;
    s.qd[0] = 0.5;
    let terms = Terms {
        gravity: true,
        friction: true,
    };
    let p = sut.predict(&s, &robot, terms, t, 1);
    // a_j = τ_j / M held over cycle j: q_3 = q_0 + 3 T q̇_0 + T² Σ_j a_j (3 − j − ½),
    // q̇_3 = q̇_0 + T Σ_j a_j.
    let a = [1.0 / m, 2.0 / m, 3.0 / m];
    let q = 0.1 + 3.0 * t * 0.5 + t * t * (a[0] * 2.5 + a[1] * 1.5 + a[2] * 0.5);
    let qd = 0.5 + t * (a[0] + a[1] + a[2]);
    assert!((p.q[0] - q).abs() < 1e-15, "{} vs {q}", p.q[0]);
    assert!((p.qd[0] - qd).abs() < 1e-13, "{} vs {qd}", p.qd[0]);
    assert!((p.t - 0.203).abs() < 1e-12);
    // The oldest command leaves the ring first.
    let mut v = JointVector::zeros();
    v[0] = 4.0;
    sut.push(&v);
    let p = sut.predict(&s, &robot, terms, t, 1);
    let qd = 0.5 + t * (2.0 + 3.0 + 4.0) / m;
    assert!((p.qd[0] - qd).abs() < 1e-13);
}

#[test]
fn with_a_delay_the_law_acts_on_the_predicted_state_and_asks_for_a_later_setpoint() {
    let robot = rotor();
    let mut cfg = ControllerConfig::default();
    cfg.law = ControlLaw::Pd;
    cfg.gain_scaling = GainScaling::Fixed;
    cfg.kv = JointGains::Scalar(2.0);
    cfg.lambda = JointGains::Scalar(10.0);
    cfg.tau_env.source = TauEnvSource::None;
    cfg.actuator.delay_cycles = 2;
    let mut sut = Controller::new(&cfg, &robot, 1000.0).unwrap();
    assert_eq!(sut.delay_cycles(), 2);
    assert!((sut.lookahead_s() - 2e-3).abs() < 1e-15);
    let mut s = MeasuredState::at_rest(0.0, &robot);
    s.qd[0] = 1.0;
    // Nothing sent yet: the prediction coasts, q = 2 T q̇ = 0.002 rad.
    let out = sut.update(&s, &hold(&[0.0])).unwrap();
    let r = -1.0 + 10.0 * -0.002;
    assert!((out.r[0] - r).abs() < 1e-12, "{}", out.r[0]);
    assert!((out.tau[0] - 2.0 * r).abs() < 1e-12);
    cfg.delay_cycles = crate::config::DelaySetting::Cycles(0);
    let sut = Controller::new(&cfg, &robot, 1000.0).unwrap();
    assert_eq!(sut.delay_cycles(), 0, "the controller's key wins");
}

#[test]
fn the_model_error_correction_learns_the_acceleration_the_nominal_model_misses() {
    // The truth is 25 % heavier than the nominal rotor: under τ = 1 N·m it accelerates at
    // 1/M_true, the model says 1/M. The bias must converge to 1/M_true − 1/M.
    let robot = rotor();
    let m = arm_model::crba::mass_matrix(&robot, &JointVector::zeros())[(0, 0)];
    let (a_nom, a_true) = (1.0 / m, 1.0 / (1.25 * m));
    let terms = Terms {
        gravity: true,
        friction: true,
    };
    let t = 1e-3;
    let mut sut = predictor::DelayPredictor::new(2, 0.1);
    let mut one = JointVector::zeros();
    one[0] = 1.0;
    let mut s = MeasuredState::at_rest(0.0, &robot);
    for k in 0..400 {
        s.t = k as f64 * t;
        sut.observe(&s, t, 1);
        sut.predict(&s, &robot, terms, t, 1);
        sut.push(&one);
        // The true arm under the torque acting this cycle (all ones once the ring is full).
        let a = if k >= 2 { a_true } else { 0.0 };
        s.q[0] += s.qd[0] * t + 0.5 * a * t * t;
        s.qd[0] += a * t;
    }
    let bias = sut.bias()[0];
    assert!(
        (bias - (a_true - a_nom)).abs() < 1e-6 * a_nom,
        "{bias} vs {}",
        a_true - a_nom
    );
}
