//! Unit tests of live tuning on `planar2`: what is refused changes nothing, what is applied is
//! visible, and a switch is bumpless (the first command of the new law is the last of the old).
#![allow(clippy::field_reassign_with_default)]

use super::*;
use crate::config::{GainScaling, JointGains};
use crate::controller::MeasuredState;
use arm_interfaces::Setpoint;
use arm_model::Robot;

fn robot() -> Robot {
    Robot::builtin("planar2").unwrap()
}

fn cfg(law: ControlLaw) -> ControllerConfig {
    let mut cfg = ControllerConfig::default();
    cfg.law = law;
    cfg.gain_scaling = GainScaling::Fixed;
    cfg.kv = JointGains::PerJoint(vec![10.0, 5.0]);
    cfg.lambda = JointGains::Scalar(20.0);
    cfg.rbf.centres = CentrePlacement::Grid;
    cfg
}

fn pairs(text: &str) -> Vec<(String, String)> {
    parse_pairs(text).unwrap()
}

const RUNNING: LoopCondition = LoopCondition {
    enabled: true,
    holding: false,
};

/// A state off the setpoint at time step k (1 kHz), moving slowly.
fn state(k: usize) -> MeasuredState {
    let mut s = MeasuredState::at_rest(k as f64 * 1e-3, &robot());
    s.q[0] = 0.05 + 0.01 * (k as f64 * 1e-3).sin();
    s.q[1] = -0.03;
    s.qd[0] = 0.01;
    s
}

fn run(c: &mut Controller, from: usize, cycles: usize) -> Vec<JointVector> {
    let sp = Setpoint::at_rest(&[0.0, 0.0]);
    (from..from + cycles)
        .map(|k| c.update(&state(k), &sp).unwrap().tau)
        .collect()
}

#[test]
fn unknown_keys_bad_values_and_start_up_keys_are_refused_and_nothing_changes() {
    let mut c = Controller::new(&cfg(ControlLaw::Rbf), &robot(), 1000.0).unwrap();
    run(&mut c, 0, 50);
    let (before_cfg, before_gains) = (c.config().clone(), c.gains().clone());
    let before_w = c.network().unwrap().weight_norm();
    let cases = [
        ("nonsense=1", "unknown key 'nonsense'"),
        ("robust.nope=1", "unknown key 'nope'"),
        ("lambda=-5", "must be > 0"),
        ("lambda=nan", "finite"),
        ("rbf.gamma=inf", "finite"),
        ("omega_v=1e13", "at most 1e12"),
        ("lambda=30\nrbf.sigma=0", "must be > 0"),
        (
            "nominal.mass_scale=0.9",
            "cannot change while the controller runs",
        ),
        (
            "rbf.max_nodes=10",
            "cannot change while the controller runs",
        ),
        ("law=pd", "arm switch"),
        ("lambda=\"fast\"", "lambda"),
    ];
    for (text, why) in cases {
        let err = c.check_set(&pairs(text)).unwrap_err().to_string();
        assert!(err.contains(why), "{text}: {err}");
    }
    assert!(matches!(parse_pairs("  \n"), Err(TuningError::Empty)));
    assert!(matches!(
        parse_pairs("lambda"),
        Err(TuningError::Malformed(_))
    ));
    assert_eq!(c.config(), &before_cfg);
    assert_eq!(c.gains(), &before_gains);
    assert_eq!(c.network().unwrap().weight_norm(), before_w);
}

#[test]
fn a_set_is_applied_whole_names_old_and_new_and_keeps_what_the_law_learned() {
    let mut c = Controller::new(&cfg(ControlLaw::Rbf), &robot(), 1000.0).unwrap();
    run(&mut c, 0, 200);
    let w = c.network().unwrap().weight_norm();
    assert!(w > 0.0);
    let change = c
        .check_set(&pairs("lambda=30\nkv=[12.0, 6.0]\nrbf.sigma=2.0"))
        .unwrap();
    let text: Vec<String> = change.changes().iter().map(|c| c.to_string()).collect();
    assert_eq!(
        text,
        [
            "lambda: 20.0 -> 30.0",
            "kv: [10.0, 5.0] -> [12.0, 6.0]",
            "rbf.sigma: 1.5 -> 2.0"
        ]
    );
    c.apply(change, None);
    assert_eq!(c.lambda()[0], 30.0);
    assert_eq!(c.kv()[1], 6.0);
    assert_eq!(c.network().unwrap().sigma(), 2.0);
    assert_eq!(c.network().unwrap().weight_norm(), w, "Ŵ kept across a set");
    assert_eq!(c.law(), ControlLaw::Rbf);
}

#[test]
fn a_switch_is_refused_when_it_cannot_be_made_safely_and_nothing_changes() {
    let mut c = Controller::new(&cfg(ControlLaw::Pd), &robot(), 1000.0).unwrap();
    let why = |c: &Controller, law, cond, t: Option<&Trajectory>| match c.check_switch(law, cond, t)
    {
        Err(TuningError::Switch { why, .. }) => why,
        other => panic!("{other:?}"),
    };
    assert_eq!(
        why(&c, ControlLaw::Rbf, RUNNING, None),
        SwitchRefusal::NoCommandYet
    );
    run(&mut c, 0, 10);
    assert_eq!(
        why(&c, ControlLaw::Pd, RUNNING, None),
        SwitchRefusal::SameLaw(ControlLaw::Pd)
    );
    assert_eq!(
        why(&c, ControlLaw::None, RUNNING, None),
        SwitchRefusal::NotALaw(ControlLaw::None)
    );
    let off = LoopCondition {
        enabled: false,
        holding: false,
    };
    assert_eq!(
        why(&c, ControlLaw::Rbf, off, None),
        SwitchRefusal::NotEnabled
    );
    let holding = LoopCondition {
        enabled: true,
        holding: true,
    };
    assert_eq!(
        why(&c, ControlLaw::Rbf, holding, None),
        SwitchRefusal::Holding
    );
    // Centres on the trajectory need one.
    let mut on_path = cfg(ControlLaw::Pd);
    on_path.rbf.centres = CentrePlacement::Trajectory;
    let mut p = Controller::new(&on_path, &robot(), 1000.0).unwrap();
    run(&mut p, 0, 10);
    assert_eq!(
        why(&p, ControlLaw::Rbf, RUNNING, None),
        SwitchRefusal::NeedsTrajectory(ControlLaw::Rbf)
    );
    assert_eq!(c.law(), ControlLaw::Pd);
    assert_eq!(c.config().law, ControlLaw::Pd);
    assert!(c.check_switch(ControlLaw::Rbf, RUNNING, None).is_ok());
}

/// Runs pd for 300 cycles, switches to `to`, runs 300 more: (torques before, after).
fn switch_run(
    to: ControlLaw,
    actuator: Option<f64>,
) -> (Controller, Vec<JointVector>, Vec<JointVector>) {
    let mut config = cfg(ControlLaw::Pd);
    if let Some(slew) = actuator {
        config.actuator.slew_nm_per_cycle = [slew; MAX_JOINTS];
    }
    let mut c = Controller::new(&config, &robot(), 1000.0).unwrap();
    let before = run(&mut c, 0, 300);
    let change = c.check_switch(to, RUNNING, None).unwrap();
    c.apply(change, None);
    assert_eq!(c.law(), to);
    let after = run(&mut c, 300, 300);
    (c, before, after)
}

fn max_step(a: &JointVector, b: &JointVector) -> f64 {
    (0..2).map(|i| (a[i] - b[i]).abs()).fold(0.0, f64::max)
}

#[test]
fn a_switch_is_bumpless_the_first_command_of_the_new_law_is_the_last_of_the_old() {
    for to in [
        ControlLaw::Rbf,
        ControlLaw::Pid,
        ControlLaw::PdGravity,
        ControlLaw::ComputedTorque,
    ] {
        let (c, before, after) = switch_run(to, None);
        let last = before.last().unwrap();
        let step = max_step(last, &after[0]);
        assert!(step < 1e-9, "{to}: step {step} N·m at the switch");
        // Then a memoryless law moves smoothly: no cycle-to-cycle change above 0.5 N·m (an
        // adaptive one learns on this open-loop state as fast as its gains let it).
        let memoryless = matches!(to, ControlLaw::PdGravity | ControlLaw::ComputedTorque);
        for w in after.windows(2).filter(|_| memoryless) {
            assert!(
                max_step(&w[0], &w[1]) < 0.5,
                "{to}: {:?} -> {:?}",
                w[0],
                w[1]
            );
        }
        // The offset fades: after 0.3 s (3 T) at most e^-3 of it is left.
        let left = c.transfer_offset()[..2]
            .iter()
            .fold(0.0f64, |m, d| m.max(d.abs()));
        let first = (0..2)
            .map(|i| (last[i] - fresh_first(to)[i]).abs())
            .fold(0.0, f64::max);
        assert!(
            left <= first * (-2.9f64).exp() + 1e-9,
            "{to}: {left} of {first} left"
        );
    }
}

/// The first torque a fresh controller of `law` would send at the switch's state.
fn fresh_first(law: ControlLaw) -> JointVector {
    let mut fresh = Controller::new(&cfg(law), &robot(), 1000.0).unwrap();
    fresh
        .update(&state(300), &Setpoint::at_rest(&[0.0, 0.0]))
        .unwrap()
        .tau
}

#[test]
fn without_the_transfer_the_switch_would_step_so_the_bumpless_test_can_fail() {
    let (_, before, _) = switch_run(ControlLaw::PdGravity, None);
    // pd-gravity adds Ĝ(q): tens of N·m on planar2's shoulder.
    assert!(max_step(before.last().unwrap(), &fresh_first(ControlLaw::PdGravity)) > 1.0);
}

#[test]
fn with_a_slew_limit_the_switch_stays_within_it_and_the_limiter_never_has_to_act() {
    let slew = 0.5;
    let mut config = cfg(ControlLaw::Pd);
    config.actuator.slew_nm_per_cycle = [slew; MAX_JOINTS];
    let mut c = Controller::new(&config, &robot(), 1000.0).unwrap();
    run(&mut c, 0, 300);
    let slewed_before = c.limiter_counts().slew;
    let last = *c.last_sent();
    let change = c
        .check_switch(ControlLaw::PdGravity, RUNNING, None)
        .unwrap();
    c.apply(change, None);
    let sp = Setpoint::at_rest(&[0.0, 0.0]);
    let first = c.command(&state(300), &sp).unwrap();
    assert!(max_step(&last, &first.tau) <= slew);
    assert_eq!(first.slewed[..2], [false, false]);
    c.learn();
    let mut prev = first.tau;
    for k in 301..600 {
        let out = c.update(&state(k), &sp).unwrap();
        assert!(max_step(&prev, &out.tau) <= slew + 1e-12);
        prev = out.tau;
    }
    assert_eq!(
        c.limiter_counts().slew,
        slewed_before,
        "the transfer, not the limiter"
    );
}

#[test]
fn a_transfer_starts_from_the_last_torque_and_decays_with_its_time_constant() {
    let mut t = Transfer::default();
    let mut tau = JointVector::zeros();
    let last = JointVector::from_element(0.0);
    t.apply(&mut tau, &last, 1e-3, 2);
    assert_eq!(tau, JointVector::zeros(), "unarmed: untouched");
    t.arm();
    let mut tau = JointVector::from_element(3.0);
    let last = JointVector::from_element(1.0);
    t.apply(&mut tau, &last, 1e-3, 2);
    assert_eq!(tau[0], 1.0);
    let mut tau = JointVector::from_element(3.0);
    t.apply(&mut tau, &last, TRANSFER_TIME_CONSTANT_S, 2);
    assert!((tau[0] - (3.0 - 2.0 * (-1.0f64).exp())).abs() < 1e-12);
}
