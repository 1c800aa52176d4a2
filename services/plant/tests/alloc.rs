//! The control path allocates nothing: `PlantCore::offer` and `PlantCore::tick` (with every
//! disturbance, environment and sensor model switched on) run under a counting allocator.

use arm_interfaces::{ControlLaw, JointCommand, OperatorCommand};
use arm_model::{JointVector, Robot};
use arm_plant::{plant_core, Disturbance, Environment, Plant, PlantConfig, SensorConfig};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicU64, Ordering};

struct Counting;
static ALLOCATIONS: AtomicU64 = AtomicU64::new(0);

thread_local! {
    // Only the test's own thread counts (the harness's threads may allocate meanwhile).
    static COUNTING: Cell<bool> = const { Cell::new(false) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if COUNTING.with(Cell::get) {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        }
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn ticking_and_offering_commands_never_allocates() {
    let robot = Robot::builtin("paper6").unwrap();
    let mut disturbance = Disturbance::paper(6);
    disturbance[0] = Disturbance::Noise {
        std_dev_nm: 1.0,
        bandwidth_hz: 10.0,
        seed: 1,
    };
    let cfg = PlantConfig {
        disturbance,
        environment: Environment::Wrench {
            force_n: [0.0, 0.0, -5.0],
            torque_nm: [0.0; 3],
        },
        sensors: SensorConfig {
            encoder_resolution_rad: 1e-5,
            position_noise_rad: 1e-5,
            velocity_noise_rad_s: 1e-4,
            seed: 2,
            delay_one_cycle: true,
        },
        ..Default::default()
    };
    let mut q0 = JointVector::zeros();
    q0[1] = 0.5;
    let plant = Plant::new(&robot, &cfg, q0).unwrap();
    let mut sut = plant_core(plant, &cfg, 1000.0, true);
    sut.operator(OperatorCommand::Enable as u32).unwrap();
    let mut cmd = JointCommand::zeroed(6, ControlLaw::None);
    COUNTING.with(|c| c.set(true));
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    for k in 0..200u64 {
        cmd.seq = k;
        cmd.state_seq = sut.state().seq;
        cmd.tau[1] = 30.0;
        let _ = sut.offer(&cmd);
        if k % 7 == 0 {
            cmd.tau[2] = f64::NAN; // rejected path too
            let _ = sut.offer(&cmd);
            cmd.tau[2] = 0.0;
        }
        sut.tick();
    }
    let after = ALLOCATIONS.load(Ordering::Relaxed);
    COUNTING.with(|c| c.set(false));
    assert_eq!(after - before, 0, "allocations on the control path");
    assert_eq!(sut.state().seq, 200);
}
