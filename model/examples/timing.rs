//! Per-call timings of the model's algorithms for `puma560`, `ur5` and the same UR5 imported
//! from URDF (`ur5_urdf`: `model/robots/ur5.urdf`, the general joint form), as the minimum over
//! 300 batches of 1000 calls: robust when other work shares the CPU (criterion's means are not).
//!
//! ```sh
//! cargo run --release -p arm-model --example timing
//! ```
use arm_model::rnea::{rnea, rnea_with, Terms};
use arm_model::{crba, dynamics, jacobian, kinematics, JointVector, Robot};
use std::hint::black_box;
use std::time::Instant;

fn time<F: FnMut() -> f64>(mut f: F) -> f64 {
    let mut best = f64::INFINITY;
    let mut sink = 0.0;
    for _ in 0..300 {
        let t = Instant::now();
        for _ in 0..1000 {
            sink += f();
        }
        best = best.min(t.elapsed().as_secs_f64() / 1000.0);
    }
    black_box(sink);
    best * 1e9
}

fn main() {
    for name in ["puma560", "ur5", "ur5_urdf"] {
        let r = match name {
            "ur5_urdf" => Robot::load(concat!(env!("CARGO_MANIFEST_DIR"), "/robots/ur5.urdf")),
            _ => Robot::load(name),
        }
        .unwrap();
        let q = JointVector::from_column_slice(&[0.3, -0.7, 1.1, 0.4, -0.9, 0.2, 0.0]);
        let qd = JointVector::from_column_slice(&[0.5, -0.2, 0.8, -0.4, 0.3, 0.6, 0.0]);
        let qdd = JointVector::from_column_slice(&[1.5, -1.2, 0.8, 1.4, -1.3, 0.6, 0.0]);
        let rr = &r;
        println!("{name}: fk {:.0} ns, tool_pose {:.0}, fk_frames {:.0}, jacobian {:.0}, rnea {:.0}, rnea_nofric {:.0}, mass {:.0}, gravity {:.0}, coriolis_matrix {:.0}, fd {:.0}",
            time(|| kinematics::fk(black_box(rr), black_box(&q)).translation.x),
            time(|| kinematics::tool_pose(black_box(rr), black_box(&q)).1.x),
            time(|| kinematics::fk_frames(black_box(rr), black_box(&q)).base_from_tool.translation.x),
            time(|| jacobian::jacobian(black_box(rr), black_box(&q))[(0, 0)]),
            time(|| rnea(black_box(rr), black_box(&q), black_box(&qd), black_box(&qdd))[0]),
            time(|| rnea_with(black_box(rr), black_box(&q), black_box(&qd), black_box(&qdd), Terms::NO_FRICTION)[0]),
            time(|| crba::mass_matrix(black_box(rr), black_box(&q))[(0, 0)]),
            time(|| dynamics::gravity(black_box(rr), black_box(&q))[0]),
            time(|| dynamics::coriolis_matrix(black_box(rr), black_box(&q), black_box(&qd))[(0, 0)]),
            time(|| dynamics::forward_dynamics(black_box(rr), black_box(&q), black_box(&qd), black_box(&qdd), Terms::ALL)[0]),
        );
    }
}
