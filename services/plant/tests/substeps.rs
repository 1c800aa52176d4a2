//! The integrator's step choice: `smooth_substeps` where one RK4 step is as good as
//! `substeps`, `substeps` in the friction band, at a torque limit and near a position limit,
//! and [`Plant::prepare`] changing nothing but when the work is done.

use arm_model::{JointVector, Robot};
use arm_plant::plant::SMOOTH_BAND;
use arm_plant::{Disturbance, Plant, PlantConfig};

const DT: f64 = 1e-3;
const Q_MID: [f64; 6] = [0.3, 0.6, -1.2, 0.4, 0.5, -0.2];
const FAST: [f64; 6] = [0.5, -0.4, 0.6, 1.0, -0.8, 1.2];

fn jv(v: &[f64]) -> JointVector {
    let mut out = JointVector::zeros();
    out.as_mut_slice()[..v.len()].copy_from_slice(v);
    out
}

fn paper6() -> Robot {
    Robot::builtin("paper6").expect("built-in robot")
}

/// A plant at `q`, `qd` with `substeps`, `smooth_substeps`, and the paper's disturbance on
/// joint 1 (so that the prepared first stage has a disturbance term to get right).
fn plant(substeps: u32, smooth: Option<u32>, q: &[f64], qd: &[f64]) -> Plant {
    let mut cfg = PlantConfig {
        substeps,
        smooth_substeps: smooth,
        ..PlantConfig::default()
    };
    cfg.disturbance = (0..6)
        .map(|i| Disturbance::Sinusoid {
            amplitude_nm: 5.0,
            frequency_hz: 0.5,
            phase_rad: i as f64,
        })
        .collect();
    let mut p = Plant::new(&paper6(), &cfg, jv(q)).expect("plant");
    p.set_held(false);
    p.set_state(&jv(q), &jv(qd));
    p
}

/// Steps `sut` and the fixed-step plants with 1 and `substeps` substeps from the same state
/// with `tau`; returns whether `sut` matched the 1-substep or the fine one (bit for bit).
fn which(sut: &mut Plant, q: &[f64], qd: &[f64], tau: &JointVector) -> (bool, bool) {
    let mut one = plant(1, None, q, qd);
    let mut fine = plant(2, None, q, qd);
    for p in [&mut *sut, &mut one, &mut fine] {
        p.step(tau, DT);
    }
    (
        sut.q() == one.q() && sut.qd() == one.qd(),
        sut.q() == fine.q() && sut.qd() == fine.qd(),
    )
}

fn gravity_hold(q: &[f64]) -> JointVector {
    arm_model::dynamics::gravity(&paper6(), &jv(q))
}

#[test]
fn smooth_motion_takes_one_step_and_the_friction_band_takes_the_substeps() {
    let tau = gravity_hold(&Q_MID);
    let mut sut = plant(2, Some(1), &Q_MID, &FAST);
    assert_eq!(
        which(&mut sut, &Q_MID, &FAST, &tau),
        (true, false),
        "all joints fast"
    );
    assert_eq!(sut.smooth_periods(), 1);

    // one joint inside the band, then one about to change direction
    let eps = paper6().coulomb_smoothing;
    for v5 in [0.5 * SMOOTH_BAND * eps, 0.0, -0.5 * SMOOTH_BAND * eps] {
        let mut qd = FAST;
        qd[4] = v5;
        let mut sut = plant(2, Some(1), &Q_MID, &qd);
        assert_eq!(
            which(&mut sut, &Q_MID, &qd, &tau),
            (false, true),
            "q̇5 = {v5}"
        );
        assert_eq!(sut.smooth_periods(), 0);
    }
    // just outside the band, but decelerated through it within the period
    let mut qd = FAST;
    qd[4] = 2.0 * SMOOTH_BAND * eps;
    let mut tau_brake = tau;
    tau_brake[4] -= 15.0;
    let mut sut = plant(2, Some(1), &Q_MID, &qd);
    assert_eq!(which(&mut sut, &Q_MID, &qd, &tau_brake), (false, true));
}

#[test]
fn a_saturated_torque_or_a_near_position_limit_takes_the_substeps() {
    let mut tau = gravity_hold(&Q_MID);
    tau[1] = 1e4; // far past joint 2's limit
    let mut sut = plant(2, Some(1), &Q_MID, &FAST);
    assert_eq!(
        which(&mut sut, &Q_MID, &FAST, &tau),
        (false, true),
        "saturated"
    );

    let robot = paper6();
    let mut q = Q_MID;
    q[3] = robot.joints[3].limits.q_max - 0.5 * FAST[3] * DT; // reached within the period
    let tau = gravity_hold(&q);
    let mut sut = plant(2, Some(1), &q, &FAST);
    assert_eq!(
        which(&mut sut, &q, &FAST, &tau),
        (false, true),
        "near a limit"
    );
}

#[test]
fn without_smooth_substeps_every_period_takes_the_substeps() {
    let tau = gravity_hold(&Q_MID);
    let mut sut = plant(2, None, &Q_MID, &FAST);
    assert_eq!(which(&mut sut, &Q_MID, &FAST, &tau), (false, true));
    assert_eq!(sut.smooth_periods(), 0);
}

#[test]
fn a_prepared_step_is_the_same_step_bit_for_bit() {
    for smooth in [None, Some(1)] {
        let tau = gravity_hold(&Q_MID) + jv(&[3.0, -2.0, 1.0, 0.5, -0.5, 0.2]);
        let mut sut = plant(2, smooth, &Q_MID, &FAST);
        let mut reference = sut.clone();
        for k in 0..200 {
            sut.prepare();
            sut.prepare(); // twice is once
            sut.step(&tau, DT);
            reference.step(&tau, DT);
            assert_eq!(sut.q(), reference.q(), "period {k}, {smooth:?}");
            assert_eq!(sut.qd(), reference.qd(), "period {k}, {smooth:?}");
        }
        // a state set after the preparation is the state integrated
        sut.prepare();
        sut.set_state(&jv(&Q_MID), &jv(&FAST));
        reference.set_state(&jv(&Q_MID), &jv(&FAST));
        sut.step(&tau, DT);
        reference.step(&tau, DT);
        assert_eq!(sut.q(), reference.q());
        // and the brake engaged after it holds the joints
        sut.prepare();
        sut.set_held(true);
        let q = *sut.q();
        sut.step(&tau, DT);
        assert_eq!(sut.q(), &q);
    }
}

#[test]
fn smooth_substeps_past_substeps_are_refused_naming_the_key() {
    let cfg = PlantConfig {
        substeps: 2,
        smooth_substeps: Some(3),
        ..PlantConfig::default()
    };
    let e = cfg.validate().unwrap_err().to_string();
    assert!(e.contains("smooth_substeps") && e.contains("1..=2"), "{e}");
    let cfg = PlantConfig {
        smooth_substeps: Some(0),
        ..PlantConfig::default()
    };
    assert!(cfg.validate().is_err());
}
