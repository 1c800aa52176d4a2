//! The hot-path algorithms never allocate (checked with a counting global allocator; one test
//! in this binary so that no other thread allocates meanwhile).

use arm_model::rnea::{rnea, Terms};
use arm_model::{crba, dynamics, jacobian, kinematics, JointVector, Robot};
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;
static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn dynamics_and_kinematics_do_not_allocate() {
    let robots: Vec<Robot> = Robot::BUILTINS
        .iter()
        .map(|n| Robot::builtin(n).unwrap())
        .collect();
    let q = JointVector::from_column_slice(&[0.1, 0.2, -0.3, 0.4, -0.5, 0.6, 0.0]);
    let qd = JointVector::repeat(0.3);
    let mut sink = 0.0;
    for sut in &robots {
        let before = ALLOCATIONS.load(Ordering::SeqCst);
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
        let after = ALLOCATIONS.load(Ordering::SeqCst);
        assert_eq!(
            after,
            before,
            "{} allocated {} times",
            sut.name,
            after - before
        );
    }
    assert!(sink.is_finite());
}
