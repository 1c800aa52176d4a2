//! Live tuning costs the cycle nothing when nobody asks: looking at the tuning server with no
//! request waiting allocates nothing, and neither does a cycle while a switch's bumpless
//! transfer fades (a counting global allocator; style: "Hot paths never allocate").

use arm_controller::controller::tuning::LoopCondition;
use arm_controller::live::{TuningPort, POLL_INTERVAL_NS};
use arm_controller::{Controller, ControllerConfig, MeasuredState};
use arm_interfaces::{ControlLaw, Domain, JointState, Setpoint, StatusBits};
use arm_model::Robot;
use arm_testkit::{count_allocations, CountingAllocator};
use std::time::Duration;

#[global_allocator]
static ALLOCATOR: CountingAllocator = CountingAllocator;

#[test]
fn polling_with_no_request_waiting_allocates_nothing() {
    let domain = Domain::unique("ctl-live-alloc");
    let node = domain.node("controller").unwrap();
    let robot = Robot::builtin("planar2").unwrap();
    let mut c = Controller::new(&ControllerConfig::default(), &robot, 1000.0).unwrap();
    let mut port = TuningPort::open(&node, None).unwrap();
    let mut state = JointState::zeroed(2);
    state.status = StatusBits::ENABLED;
    // The first looks connect the server's ports; from then on a look is a plain receive.
    for _ in 0..3 {
        assert!(port.after_command(&mut c, &state, None).is_none());
        std::thread::sleep(Duration::from_nanos(POLL_INTERVAL_NS + 1_000_000));
    }
    let ((), allocations) = count_allocations(|| {
        for k in 0..20 {
            state.seq = k;
            assert!(port.after_command(&mut c, &state, None).is_none());
            std::thread::sleep(Duration::from_nanos(POLL_INTERVAL_NS + 1_000_000));
        }
    });
    assert_eq!(allocations, 0, "a look at an empty tuning server allocated");
    drop(port);
    drop(node);
    domain.remove_leftovers();
}

#[test]
fn a_cycle_during_a_bumpless_transfer_allocates_nothing() {
    let robot = Robot::builtin("paper6").unwrap();
    let cfg = ControllerConfig {
        law: ControlLaw::Pd,
        ..Default::default()
    };
    let sp = Setpoint::at_rest(&[0.0; 6]);
    let mut state = MeasuredState::at_rest(0.0, &robot);
    state.q[1] = 0.01;
    let running = LoopCondition {
        enabled: true,
        holding: false,
    };
    // Grid centres: the switch to rbf needs no trajectory.
    let mut grid = cfg;
    grid.rbf.centres = arm_controller::config::CentrePlacement::Grid;
    let mut c = Controller::new(&grid, &robot, 1000.0).unwrap();
    c.update(&state, &sp).unwrap();
    let change = c.check_switch(ControlLaw::Rbf, running, None).unwrap();
    c.apply(change, None);
    c.update(&state, &sp).unwrap();
    let ((), allocations) = count_allocations(|| {
        for k in 2..500 {
            state.t = k as f64 * 1e-3;
            std::hint::black_box(c.update(&state, &sp).unwrap());
        }
    });
    assert_eq!(allocations, 0);
    assert!(
        c.transfer_offset().iter().any(|d| *d != 0.0),
        "the transfer still fades"
    );
}
