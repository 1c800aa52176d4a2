//! The hot-path algorithms never allocate (checked with a counting global allocator that counts
//! this test's thread only).

use arm_model::rnea::{rnea, Terms};
use arm_model::{crba, dynamics, jacobian, kinematics, JointVector, Robot};
use arm_testkit::{count_allocations, CountingAllocator};

#[global_allocator]
static ALLOCATOR: CountingAllocator = CountingAllocator;

#[test]
fn dynamics_and_kinematics_do_not_allocate() {
    let mut robots: Vec<Robot> = Robot::BUILTINS
        .iter()
        .map(|n| Robot::builtin(n).unwrap())
        .collect();
    // the general joint form (URDF import)
    robots.push(Robot::load(concat!(env!("CARGO_MANIFEST_DIR"), "/robots/ur5.urdf")).unwrap());
    let q = JointVector::from_column_slice(&[0.1, 0.2, -0.3, 0.4, -0.5, 0.6, 0.0]);
    let qd = JointVector::repeat(0.3);
    let mut sink = 0.0;
    for sut in &robots {
        let ((), allocations) = count_allocations(|| {
            sink += rnea(sut, &q, &qd, &qd)[0];
            sink += crba::mass_matrix(sut, &q)[(0, 0)];
            sink += dynamics::gravity(sut, &q)[0];
            sink += dynamics::coriolis(sut, &q, &qd)[0];
            sink += dynamics::coriolis_matrix(sut, &q, &qd)[(0, 0)];
            sink += dynamics::friction(sut, &qd)[0];
            sink += dynamics::forward_dynamics(sut, &q, &qd, &qd, Terms::ALL)[0];
            sink += kinematics::fk(sut, &q).translation.x;
            sink += kinematics::fk_frames(sut, &q).base_from_tool.translation.x;
            sink += jacobian::jacobian(sut, &q)[(0, 0)];
        });
        assert_eq!(allocations, 0, "{} allocated {allocations} times", sut.name);
    }
    assert!(sink.is_finite());
}
