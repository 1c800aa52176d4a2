//! The control path allocates nothing: `PlantCore::offer` and `PlantCore::tick` (with every
//! disturbance, environment and sensor model switched on) run under a counting allocator.

use arm_interfaces::{ControlLaw, JointCommand, OperatorCommand};
use arm_model::{JointVector, Robot};
use arm_plant::{plant_core, Disturbance, Environment, Plant, PlantConfig, SensorConfig};
use arm_testkit::{count_allocations, CountingAllocator};

#[global_allocator]
static ALLOCATOR: CountingAllocator = CountingAllocator;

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
    let ((), allocations) = count_allocations(|| {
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
    });
    assert_eq!(allocations, 0, "allocations on the control path");
    assert_eq!(sut.state().seq, 200);
}
