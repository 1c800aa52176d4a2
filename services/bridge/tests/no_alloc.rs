//! The bridge's per-cycle path allocates nothing after start-up: the loop core (gate, watchdog,
//! limits) and the drive line, and the emulated bus (drive models and the paper6 dynamics),
//! counted on the test's thread by a counting global allocator.

use arm_bridge::cabinet::Cabinet;
use arm_bridge::drives::{loop_settings, BridgeCore, DriveLine};
use arm_bridge::emulated::{EmulatedBus, PlantMechanics};
use arm_interfaces::{ControlLaw, JointCommand, OperatorCommand};
use arm_loop::{LoopCore, Phase};
use arm_model::{JointVector, Robot};
use arm_testkit::{count_allocations, CountingAllocator};

#[global_allocator]
static ALLOCATOR: CountingAllocator = CountingAllocator;

/// Enabled and running with a command every cycle, including the hold stage (gravity model)
/// and the quick stop: zero allocations over 2000 cycles.
#[test]
fn a_running_bridge_cycle_allocates_nothing() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../launch/cabinets/emulated.toml"
    );
    let cabinet = Cabinet::load(path).unwrap();
    let robot = Robot::builtin("paper6").unwrap();
    let mut q0 = JointVector::zeros();
    q0[1] = 0.3;
    let mech = PlantMechanics::new(&robot, &Default::default(), q0).unwrap();
    let bus = EmulatedBus::from_cabinet(&cabinet, Box::new(mech));
    let (line, _) = DriveLine::open(bus, &cabinet).unwrap();
    let mut sut = LoopCore::new(line, loop_settings(&cabinet, Some(&robot)));
    let mut cmd = JointCommand::zeroed(6, ControlLaw::PdGravity);
    let mut cycle = |sut: &mut BridgeCore<EmulatedBus>, send: bool| {
        if send {
            cmd.seq += 1;
            cmd.state_seq = sut.state().seq;
            let s = sut.state();
            for j in 0..6 {
                cmd.tau[j] = 100.0 * (q0[j] - s.q[j]) - 10.0 * s.qd[j];
            }
            let _ = sut.offer(&cmd);
        }
        sut.tick();
    };
    sut.operator(OperatorCommand::Enable as u32).unwrap();
    let mut k = 0;
    while sut.phase() != Phase::Running {
        k += 1;
        cycle(&mut sut, true);
        assert!(k < 1000, "never enabled");
    }
    let ((), allocations) = count_allocations(|| {
        for _ in 0..1000 {
            cycle(&mut sut, true);
        }
        for _ in 0..1000 {
            // reuse, hold (gravity model), timeout, quick stop, disable
            cycle(&mut sut, false);
        }
    });
    assert_eq!(sut.phase(), Phase::Disabled);
    assert_eq!(allocations, 0, "allocations on the cycle path");
}
