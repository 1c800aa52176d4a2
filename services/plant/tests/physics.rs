//! The physics of [`Plant`]: energy, agreement with the model's forward dynamics, saturation,
//! hard stops, the brake, and every disturbance, environment and sensor model against its
//! formula.

use arm_model::dynamics::forward_dynamics;
use arm_model::rnea::Terms;
use arm_model::{crba, jacobian, kinematics, JointVector, Robot, Vec3};
use arm_plant::{Disturbance, Environment, Payload, Plant, PlantConfig, SensorConfig};
use nalgebra::Point3;

const DT: f64 = 1e-3;

fn paper6() -> Robot {
    Robot::builtin("paper6").expect("built-in robot")
}

fn jv(v: &[f64]) -> JointVector {
    let mut out = JointVector::zeros();
    out.as_mut_slice()[..v.len()].copy_from_slice(v);
    out
}

fn frictionless(mut robot: Robot) -> Robot {
    for j in &mut robot.joints {
        j.viscous = 0.0;
        j.coulomb_pos = 0.0;
        j.coulomb_neg = 0.0;
    }
    robot
}

/// Kinetic (with armature) plus potential energy, J.
fn energy(robot: &Robot, q: &JointVector, qd: &JointVector) -> f64 {
    let m = crba::mass_matrix(robot, q);
    let kinetic = 0.5 * (qd.transpose() * m * qd)[0];
    let frames = kinematics::fk_frames(robot, q);
    let potential: f64 = robot
        .joints
        .iter()
        .enumerate()
        .map(|(i, j)| {
            let com = frames.base_from_link[i] * Point3::from(j.inertial.com);
            -j.inertial.mass * robot.gravity.dot(&com.coords)
        })
        .sum();
    kinetic + potential
}

const Q_MID: [f64; 6] = [0.3, 0.6, -1.2, 0.4, 0.5, -0.2];

#[test]
fn free_motion_without_friction_conserves_energy() {
    let robot = frictionless(paper6());
    let mut sut = Plant::new(&robot, &PlantConfig::default(), jv(&Q_MID)).unwrap();
    sut.set_state(&jv(&Q_MID), &jv(&[0.5, -0.4, 0.6, 1.0, -0.8, 1.2]));
    let e0 = energy(&robot, sut.q(), sut.qd());
    let mut worst = 0.0f64;
    for _ in 0..500 {
        sut.step(&JointVector::zeros(), DT);
        assert!(
            !sut.at_limit(),
            "the test motion must stay clear of the stops"
        );
        worst = worst.max((energy(&robot, sut.q(), sut.qd()) - e0).abs());
    }
    assert!(
        worst < 1e-6 * e0.abs().max(1.0),
        "energy drift {worst} J of {e0} J"
    );
}

#[test]
fn friction_never_adds_energy() {
    let robot = paper6();
    let mut sut = Plant::new(&robot, &PlantConfig::default(), jv(&Q_MID)).unwrap();
    sut.set_state(&jv(&Q_MID), &jv(&[0.5, -0.4, 0.6, 1.0, -0.8, 1.2]));
    let mut previous = energy(&robot, sut.q(), sut.qd());
    let e0 = previous;
    for _ in 0..300 {
        sut.step(&JointVector::zeros(), DT);
        let e = energy(&robot, sut.q(), sut.qd());
        assert!(e <= previous + 1e-9, "energy rose from {previous} to {e} J");
        previous = e;
    }
    assert!(previous < e0, "friction must dissipate");
}

#[test]
fn gravity_fall_matches_the_models_forward_dynamics() {
    let robot = paper6();
    let q0 = jv(&[0.0, 0.2, -0.3, 0.0, 0.4, 0.0]);
    let mut sut = Plant::new(&robot, &PlantConfig::default(), q0).unwrap();
    // Reference: the model's forward dynamics integrated with a much finer explicit method.
    let (mut q, mut qd) = (q0, JointVector::zeros());
    let h = 1e-6;
    let steps = 50;
    for _ in 0..steps {
        sut.step(&JointVector::zeros(), DT);
    }
    for _ in 0..(steps as f64 * DT / h).round() as usize {
        // Midpoint (RK2) with a 1 µs step: error far below the tolerance.
        let a1 = forward_dynamics(&robot, &q, &qd, &JointVector::zeros(), Terms::ALL);
        let qm = q + qd * (0.5 * h);
        let vm = qd + a1 * (0.5 * h);
        let a2 = forward_dynamics(&robot, &qm, &vm, &JointVector::zeros(), Terms::ALL);
        q += vm * h;
        qd += a2 * h;
    }
    let moved = (q - q0).norm();
    assert!(moved > 1e-3, "the arm must actually fall ({moved} rad)");
    assert!((sut.q() - q).norm() < 1e-7, "q {:?} vs {:?}", sut.q(), q);
    assert!(
        (sut.qd() - qd).norm() < 1e-6,
        "qd {:?} vs {:?}",
        sut.qd(),
        qd
    );
    assert!((sut.time_s() - steps as f64 * DT).abs() < 1e-12);
}

#[test]
fn commanded_torque_is_saturated_at_the_robots_limits() {
    let robot = paper6();
    let mut sut = Plant::new(&robot, &PlantConfig::default(), jv(&Q_MID)).unwrap();
    sut.step(&jv(&[1e6, -1e6, 1e6, -1e6, 1e6, -1e6]), DT);
    for (j, joint) in robot.joints.iter().enumerate() {
        let expected = if j % 2 == 0 { 1.0 } else { -1.0 } * joint.limits.tau_max;
        assert_eq!(sut.tau_applied()[j], expected);
    }
}

#[test]
fn joint_limits_are_hard_stops_without_tunnelling() {
    let robot = paper6();
    let (lo, hi) = robot.position_limits();
    let mut q = jv(&Q_MID);
    q[0] = hi[0] - 0.01;
    let mut sut = Plant::new(&robot, &PlantConfig::default(), q).unwrap();
    let mut v = JointVector::zeros();
    v[0] = 50.0; // far faster than one step can absorb
    sut.set_state(&q, &v);
    let mut tau = JointVector::zeros();
    tau[0] = robot.joints[0].limits.tau_max; // keep pushing into the stop
    for k in 0..200 {
        // Ever larger steps must not tunnel either.
        sut.step(&tau, if k < 100 { DT } else { 0.05 });
        assert!(sut.q()[0] <= hi[0] && sut.q()[0] >= lo[0]);
    }
    assert_eq!(sut.q()[0], hi[0], "pinned on the upper stop");
    assert_eq!(sut.qd()[0], 0.0);
    assert!(sut.at_limit());
    // Pulling away releases it.
    tau[0] = -robot.joints[0].limits.tau_max;
    sut.step(&tau, DT);
    assert!(sut.q()[0] < hi[0]);
}

#[test]
fn the_brake_locks_the_joints() {
    let robot = paper6();
    let mut sut = Plant::new(&robot, &PlantConfig::default(), jv(&Q_MID)).unwrap();
    sut.step(&JointVector::zeros(), DT);
    let q = *sut.q();
    sut.set_held(true);
    for _ in 0..50 {
        sut.step(&jv(&[50.0, 50.0, 50.0, 5.0, 5.0, 5.0]), DT);
    }
    assert_eq!(*sut.q(), q);
    assert_eq!(*sut.qd(), JointVector::zeros());
    assert_eq!(*sut.tau_applied(), JointVector::zeros());
}

#[test]
fn payload_and_scaling_change_the_true_robot() {
    let robot = paper6();
    let cfg = PlantConfig {
        payload: Some(Payload {
            mass_kg: 1.0,
            com_m: [0.0, 0.0, 0.1],
        }),
        mass_scale: 1.25,
        ..Default::default()
    };
    let sut = Plant::new(&robot, &cfg, jv(&Q_MID)).unwrap();
    let truth = sut.true_robot();
    let last = robot.n() - 1;
    let expected = robot.joints[last].inertial.mass * 1.25 + 1.0;
    assert!((truth.joints[last].inertial.mass - expected).abs() < 1e-12);
    assert!((truth.joints[1].inertial.mass - 17.4 * 1.25).abs() < 1e-12);
}

#[test]
fn initial_position_outside_the_limits_is_refused_naming_the_joint() {
    let robot = paper6();
    let err = Plant::new(&robot, &PlantConfig::default(), jv(&[0.0, -2.0])).unwrap_err();
    assert!(err.to_string().contains("joint 2"), "{err}");
}

#[test]
fn a_step_disturbance_acts_as_a_negative_joint_torque() {
    // Robot side: M q̈ + … + d_s = τ, so d_s = D is the same as commanding τ = −D.
    let robot = paper6();
    let d = [4.0, -3.0, 2.0, 0.5, -0.5, 0.25];
    let cfg = PlantConfig {
        disturbance: d
            .iter()
            .map(|&m| Disturbance::Step {
                at_s: 0.0,
                magnitude_nm: m,
            })
            .collect(),
        ..Default::default()
    };
    let mut sut = Plant::new(&robot, &cfg, jv(&Q_MID)).unwrap();
    let mut reference = Plant::new(&robot, &PlantConfig::default(), jv(&Q_MID)).unwrap();
    let minus_d = -jv(&d);
    for _ in 0..100 {
        sut.step(&JointVector::zeros(), DT);
        reference.step(&minus_d, DT);
    }
    assert!((sut.q() - reference.q()).norm() < 1e-12);
    assert_eq!(*sut.tau_disturbance(), jv(&d));
}

#[test]
fn a_step_disturbance_switches_at_its_time() {
    let robot = paper6();
    let cfg = PlantConfig {
        disturbance: vec![
            Disturbance::Step {
                at_s: 0.0105,
                magnitude_nm: 7.0,
            },
            Disturbance::None,
            Disturbance::None,
            Disturbance::None,
            Disturbance::None,
            Disturbance::None,
        ],
        ..Default::default()
    };
    let mut sut = Plant::new(&robot, &cfg, jv(&Q_MID)).unwrap();
    sut.set_held(true);
    for k in 1..=20 {
        sut.step(&JointVector::zeros(), DT);
        let expected = if k as f64 * DT >= 0.0105 { 7.0 } else { 0.0 };
        assert_eq!(sut.tau_disturbance()[0], expected, "tick {k}");
    }
}

#[test]
fn the_paper_sinusoids_follow_a_sin_pi_t_plus_i() {
    let robot = paper6();
    let cfg = PlantConfig {
        disturbance: Disturbance::paper(6),
        ..Default::default()
    };
    let mut sut = Plant::new(&robot, &cfg, jv(&Q_MID)).unwrap();
    sut.set_held(true);
    let amplitude = [5.0, 5.0, 3.0, 1.0, 1.0, 0.5];
    for _ in 0..737 {
        sut.step(&JointVector::zeros(), DT);
    }
    let t = sut.time_s();
    for (i, a) in amplitude.iter().enumerate() {
        let expected = a * (std::f64::consts::PI * t + (i + 1) as f64).sin();
        assert!((sut.tau_disturbance()[i] - expected).abs() < 1e-12);
    }
}

fn noise_series(seed: u64, sigma: f64, fc: f64, n: usize) -> Vec<f64> {
    let robot = paper6();
    let mut models = vec![Disturbance::None; 6];
    models[2] = Disturbance::Noise {
        std_dev_nm: sigma,
        bandwidth_hz: fc,
        seed,
    };
    let cfg = PlantConfig {
        disturbance: models,
        ..Default::default()
    };
    let mut sut = Plant::new(&robot, &cfg, jv(&Q_MID)).unwrap();
    sut.set_held(true);
    (0..n)
        .map(|_| {
            sut.step(&JointVector::zeros(), DT);
            sut.tau_disturbance()[2]
        })
        .collect()
}

#[test]
fn band_limited_noise_has_its_configured_deviation_and_correlation() {
    let (sigma, fc) = (2.0, 20.0);
    let x = noise_series(7, sigma, fc, 40_000);
    let mean = x.iter().sum::<f64>() / x.len() as f64;
    let var = x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / x.len() as f64;
    let lag1 = x
        .windows(2)
        .map(|w| (w[0] - mean) * (w[1] - mean))
        .sum::<f64>()
        / ((x.len() - 1) as f64 * var);
    let a = (-std::f64::consts::TAU * fc * DT).exp();
    assert!(
        (var.sqrt() - sigma).abs() < 0.05 * sigma,
        "std {}",
        var.sqrt()
    );
    assert!((lag1 - a).abs() < 0.03, "lag-1 correlation {lag1} vs {a}");
    assert!(mean.abs() < 0.1 * sigma);
}

#[test]
fn noise_is_reproducible_from_its_seed() {
    assert_eq!(
        noise_series(3, 1.0, 5.0, 200),
        noise_series(3, 1.0, 5.0, 200)
    );
    assert_ne!(
        noise_series(3, 1.0, 5.0, 200),
        noise_series(4, 1.0, 5.0, 200)
    );
}

/// Tool point velocity by central differences of the forward kinematics (no Jacobian).
fn tool_velocity(robot: &Robot, q: &JointVector, qd: &JointVector) -> (Vec3, Vec3) {
    let h = 1e-6;
    let a = kinematics::fk(robot, &(q - qd * h));
    let b = kinematics::fk(robot, &(q + qd * h));
    let v = (b.translation.vector - a.translation.vector) / (2.0 * h);
    let dr = b.rotation * a.rotation.inverse();
    let w = dr.scaled_axis() / (2.0 * h);
    (v, w)
}

#[test]
fn a_constant_wrench_maps_through_the_jacobian_transpose() {
    // Power balance: τ_eᵀ q̇ = f·v + m·ω for every q̇, with v, ω from the kinematics alone.
    let robot = paper6();
    let (f, m) = ([3.0, -2.0, -10.0], [0.5, 0.2, -0.1]);
    let cfg = PlantConfig {
        environment: Environment::Wrench {
            force_n: f,
            torque_nm: m,
        },
        ..Default::default()
    };
    let sut = Plant::new(&robot, &cfg, jv(&Q_MID)).unwrap();
    let tau_e = *sut.tau_env();
    for qd in [
        jv(&[1.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
        jv(&[0.0, 0.0, 0.0, 0.0, 1.0, 0.0]),
        jv(&[0.3, -0.5, 0.7, 0.2, -0.4, 0.9]),
    ] {
        let (v, w) = tool_velocity(&robot, sut.q(), &qd);
        let power = Vec3::from(f).dot(&v) + Vec3::from(m).dot(&w);
        assert!(
            (tau_e.dot(&qd) - power).abs() < 1e-6,
            "{} vs {power}",
            tau_e.dot(&qd)
        );
    }
}

#[test]
fn a_contact_plane_pushes_with_its_stiffness_only_when_penetrated() {
    let robot = paper6();
    let q = jv(&Q_MID);
    let p = kinematics::fk(&robot, &q).translation.vector;
    let k = 2e4;
    let plane = |depth: f64| Environment::PlaneContact {
        point_m: [p.x, p.y, p.z + depth],
        normal: [0.0, 0.0, 2.0], // not unit on purpose
        stiffness_n_per_m: k,
        damping_n_s_per_m: 0.0,
    };
    let touching = PlantConfig {
        environment: plane(0.003),
        ..Default::default()
    };
    let sut = Plant::new(&robot, &touching, q).unwrap();
    // Expected force: k · 3 mm upwards, checked by power balance against the kinematics.
    let qd = jv(&[0.3, -0.5, 0.7, 0.2, -0.4, 0.9]);
    let (v, _) = tool_velocity(&robot, &q, &qd);
    let power = k * 0.003 * v.z;
    assert!((sut.tau_env().dot(&qd) - power).abs() < 1e-5);
    let jv_t = jacobian::jacobian(&robot, &q)
        .fixed_rows::<3>(0)
        .transpose()
        * Vec3::new(0.0, 0.0, k * 0.003);
    assert!((sut.tau_env() - jv_t).norm() < 1e-9);
    let free = PlantConfig {
        environment: plane(-0.003),
        ..Default::default()
    };
    let sut = Plant::new(&robot, &free, q).unwrap();
    assert_eq!(*sut.tau_env(), JointVector::zeros());
}

#[test]
fn contact_damping_only_resists_approach() {
    let robot = paper6();
    let q = jv(&Q_MID);
    let p = kinematics::fk(&robot, &q).translation.vector;
    let cfg = PlantConfig {
        environment: Environment::PlaneContact {
            point_m: [p.x, p.y, p.z + 0.001],
            normal: [0.0, 0.0, 1.0],
            stiffness_n_per_m: 1e4,
            damping_n_s_per_m: 500.0,
        },
        ..Default::default()
    };
    let mut sut = Plant::new(&robot, &cfg, q).unwrap();
    let j = jacobian::jacobian(&robot, &q);
    // A joint velocity moving the tool down (into the plane) at ~0.1 m/s.
    let mut qd = JointVector::zeros();
    qd[1] = 0.1 / j[(2, 1)].abs().max(1e-3) * -j[(2, 1)].signum();
    sut.set_state(&q, &qd);
    let vz = (j * qd)[2];
    assert!(vz < 0.0);
    let f = 1e4 * 0.001 - 500.0 * vz;
    let expected = j.fixed_rows::<3>(0).transpose() * Vec3::new(0.0, 0.0, f);
    assert!((sut.tau_env() - expected).norm() < 1e-9);
}

#[test]
fn encoder_quantization_rounds_to_the_resolution() {
    let robot = paper6();
    let res = 1e-3;
    let cfg = PlantConfig {
        sensors: SensorConfig {
            encoder_resolution_rad: res,
            ..Default::default()
        },
        ..Default::default()
    };
    let mut sut = Plant::new(&robot, &cfg, jv(&[0.12345, 0.6, -1.2, 0.4, 0.5, -0.2])).unwrap();
    for _ in 0..20 {
        sut.step(&JointVector::zeros(), DT);
        for j in 0..6 {
            let m = sut.measure().q[j];
            assert!((m / res - (m / res).round()).abs() < 1e-9);
            assert!((m - sut.q()[j]).abs() <= 0.5 * res + 1e-12);
        }
    }
}

#[test]
fn sensor_noise_is_seeded_with_its_deviation() {
    let robot = paper6();
    let run = |seed: u64| {
        let cfg = PlantConfig {
            sensors: SensorConfig {
                position_noise_rad: 1e-3,
                velocity_noise_rad_s: 1e-2,
                seed,
                ..Default::default()
            },
            ..Default::default()
        };
        let mut sut = Plant::new(&robot, &cfg, jv(&Q_MID)).unwrap();
        sut.set_held(true);
        (0..5000)
            .map(|_| {
                sut.step(&JointVector::zeros(), DT);
                (
                    sut.measure().q[0] - sut.q()[0],
                    sut.measure().qd[0] - sut.qd()[0],
                )
            })
            .collect::<Vec<_>>()
    };
    let a = run(1);
    assert_eq!(a, run(1));
    assert_ne!(a, run(2));
    let std = |v: Vec<f64>| (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt();
    let sq = std(a.iter().map(|x| x.0).collect());
    let sv = std(a.iter().map(|x| x.1).collect());
    assert!((sq - 1e-3).abs() < 1e-4, "position noise {sq}");
    assert!((sv - 1e-2).abs() < 1e-3, "velocity noise {sv}");
}

#[test]
fn one_cycle_sensor_delay_reports_the_previous_tick() {
    let robot = paper6();
    let cfg = PlantConfig {
        sensors: SensorConfig {
            delay_one_cycle: true,
            ..Default::default()
        },
        ..Default::default()
    };
    let mut sut = Plant::new(&robot, &cfg, jv(&Q_MID)).unwrap();
    assert_eq!(sut.measure().q, *sut.q());
    let mut previous = (*sut.q(), *sut.qd());
    for _ in 0..10 {
        sut.step(&JointVector::zeros(), DT);
        assert_eq!((sut.measure().q, sut.measure().qd), previous);
        assert_ne!(sut.measure().q, *sut.q());
        previous = (*sut.q(), *sut.qd());
    }
}
