//! One plant step (RK4, default 2 substeps per 1 ms period) for `paper6` (criterion), plain and
//! with the paper's disturbance plus a contact plane (which adds FK and a Jacobian per stage).
//!
//! ```sh
//! cargo bench -p arm-plant --bench step -- --warm-up-time 1 --measurement-time 3
//! ```
//!
//! One step is 8 forward-dynamics evaluations (2 substeps × 4 RK4 stages), each a mass
//! matrix, a bias RNEA and a 6×6 Cholesky solve, so it should cost about 8× the model's
//! `forward_dynamics` (see `cargo bench -p arm-model`). `smooth` is a period outside the
//! friction band with `smooth_substeps = 1` (4 evaluations), and `smooth_prepared` the same
//! period's step after [`Plant::prepare`] (3 evaluations and the first stage's solve): what a
//! lockstep loop waits for once it has the command.

use arm_model::{JointVector, Robot};
use arm_plant::{Disturbance, Environment, Plant, PlantConfig};
use criterion::{black_box, criterion_group, criterion_main, Criterion};

fn q0() -> JointVector {
    let mut q = JointVector::zeros();
    q.as_mut_slice()[..6].copy_from_slice(&[0.3, 0.6, -1.2, 0.4, 0.5, -0.2]);
    q
}

fn bench(c: &mut Criterion) {
    let robot = Robot::builtin("paper6").expect("built-in robot");
    let tau = {
        let mut t = JointVector::zeros();
        t.as_mut_slice()[..6].copy_from_slice(&[5.0, 40.0, 10.0, 1.0, 1.0, 0.5]);
        t
    };
    for (name, cfg) in [
        ("paper6/step", PlantConfig::default()),
        (
            "paper6/step_4_substeps",
            PlantConfig {
                substeps: 4,
                ..Default::default()
            },
        ),
        (
            "paper6/step_disturbance_contact",
            PlantConfig {
                disturbance: Disturbance::paper(6),
                environment: Environment::PlaneContact {
                    point_m: [0.0, 0.0, -5.0],
                    normal: [0.0, 0.0, 1.0],
                    stiffness_n_per_m: 1e4,
                    damping_n_s_per_m: 10.0,
                },
                ..Default::default()
            },
        ),
    ] {
        let mut plant = Plant::new(&robot, &cfg, q0()).expect("valid plant");
        let mut k = 0u32;
        c.bench_function(name, |b| {
            b.iter(|| {
                // Keep the arm near q0 so every iteration integrates a comparable state.
                k += 1;
                if k % 50 == 0 {
                    plant.set_state(&q0(), &JointVector::zeros());
                }
                plant.step(black_box(&tau), black_box(1e-3));
                black_box(plant.q()[0])
            })
        });
    }
}

/// A period outside the friction band (every joint moving), with one RK4 step.
fn bench_smooth(c: &mut Criterion) {
    let robot = Robot::builtin("paper6").expect("built-in robot");
    let cfg = PlantConfig {
        substeps: 2,
        smooth_substeps: Some(1),
        ..Default::default()
    };
    let mut qd = JointVector::zeros();
    qd.as_mut_slice()[..6].copy_from_slice(&[0.5, -0.4, 0.6, 1.0, -0.8, 1.2]);
    let tau = arm_model::dynamics::gravity(&robot, &q0());
    let mut plant = Plant::new(&robot, &cfg, q0()).expect("valid plant");
    plant.set_held(false);
    c.bench_function("paper6/step_smooth", |b| {
        b.iter(|| {
            plant.set_state(&q0(), &qd);
            plant.step(black_box(&tau), black_box(1e-3));
            black_box(plant.q()[0])
        })
    });
    c.bench_function("paper6/step_smooth_prepared", |b| {
        b.iter_custom(|iters| {
            let mut spent = std::time::Duration::ZERO;
            for _ in 0..iters {
                plant.set_state(&q0(), &qd);
                plant.prepare();
                let start = std::time::Instant::now();
                plant.step(black_box(&tau), black_box(1e-3));
                spent += start.elapsed();
                black_box(plant.q()[0]);
            }
            spent
        })
    });
    assert!(
        plant.smooth_periods() > 0,
        "the benched periods were smooth"
    );
}

criterion_group!(benches, bench, bench_smooth);
criterion_main!(benches);
