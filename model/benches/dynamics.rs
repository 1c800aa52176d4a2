//! Kinematics and dynamics timings for `puma560` and `ur5` (criterion).
//!
//! ```sh
//! cargo bench -p arm-model -- --warm-up-time 1 --measurement-time 2
//! cargo bench -p arm-model -- ur5/rnea        # one algorithm (criterion filter)
//! cargo bench -p arm-model -- ur5_urdf/        # the UR5 imported from model/robots/ur5.urdf
//! ```
//!
//! The fixture (robot, random q, q̇, q̈, τ from a fixed seed) is built outside the timed loop;
//! every input and result goes through `black_box`. Pinocchio's side, its command and the
//! figures of both with their dates: docs/benchmarks.md (*Dynamics against Pinocchio*,
//! `model/benches/pinocchio/run.sh`). Pin the CPU (`taskset -c 1`) for steadier figures; on a
//! shared, loaded machine `cargo run --release -p arm-model --example timing` (minimum of
//! batches) is steadier.

use arm_model::rnea::{rnea, Terms};
use arm_model::{crba, dynamics, jacobian, kinematics, JointVector, Robot};
use criterion::{black_box, criterion_group, criterion_main, Criterion};
use rand::{Rng, SeedableRng};

struct Fixture {
    robot: Robot,
    q: JointVector,
    qd: JointVector,
    qdd: JointVector,
    tau: JointVector,
}

fn fixture(name: &str) -> Fixture {
    let robot = match name {
        // the general joint form: the same UR5 imported from URDF
        "ur5_urdf" => Robot::load(concat!(env!("CARGO_MANIFEST_DIR"), "/robots/ur5.urdf"))
            .expect("model/robots/ur5.urdf"),
        _ => Robot::builtin(name).expect("built-in robot"),
    };
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let mut v = |scale: f64| {
        let mut x = JointVector::zeros();
        for i in 0..robot.n() {
            x[i] = rng.gen_range(-scale..scale);
        }
        x
    };
    let (q, qd, qdd, tau) = (v(1.5), v(1.0), v(2.0), v(10.0));
    Fixture {
        robot,
        q,
        qd,
        qdd,
        tau,
    }
}

fn bench_robot(c: &mut Criterion, name: &str) {
    let f = fixture(name);
    let mut g = c.benchmark_group(name);
    g.bench_function("fk", |b| {
        b.iter(|| kinematics::fk(black_box(&f.robot), black_box(&f.q)))
    });
    // the tool pose as a rotation matrix and a position, like Pinocchio's placements (`fk`
    // also turns the rotation into a quaternion)
    g.bench_function("tool_pose", |b| {
        b.iter(|| kinematics::tool_pose(black_box(&f.robot), black_box(&f.q)))
    });
    g.bench_function("fk_frames", |b| {
        b.iter(|| kinematics::fk_frames(black_box(&f.robot), black_box(&f.q)))
    });
    g.bench_function("jacobian", |b| {
        b.iter(|| jacobian::jacobian(black_box(&f.robot), black_box(&f.q)))
    });
    g.bench_function("rnea", |b| {
        b.iter(|| {
            rnea(
                black_box(&f.robot),
                black_box(&f.q),
                black_box(&f.qd),
                black_box(&f.qdd),
            )
        })
    });
    g.bench_function("mass_matrix", |b| {
        b.iter(|| crba::mass_matrix(black_box(&f.robot), black_box(&f.q)))
    });
    g.bench_function("gravity", |b| {
        b.iter(|| dynamics::gravity(black_box(&f.robot), black_box(&f.q)))
    });
    g.bench_function("coriolis_matrix", |b| {
        b.iter(|| dynamics::coriolis_matrix(black_box(&f.robot), black_box(&f.q), black_box(&f.qd)))
    });
    g.bench_function("forward_dynamics", |b| {
        b.iter(|| {
            dynamics::forward_dynamics(
                black_box(&f.robot),
                black_box(&f.q),
                black_box(&f.qd),
                black_box(&f.tau),
                Terms::ALL,
            )
        })
    });
    g.finish();
}

fn benches(c: &mut Criterion) {
    bench_robot(c, "puma560");
    bench_robot(c, "ur5");
    bench_robot(c, "ur5_urdf");
}

criterion_group!(dynamics_benches, benches);
criterion_main!(dynamics_benches);
