//! The bridge's per-cycle path allocates nothing after start-up: the loop core (gate, watchdog,
//! limits) and the drive line, over the emulated bus (drive models and the paper6 dynamics) and
//! over the EtherCAT transport (ethercrab's process-data cycle, the frames answered on the
//! cycle thread by the in-process SubDevice emulator), with the processes' log installed;
//! counted on the test's thread by a counting global allocator.

use arm_bridge::cabinet::Cabinet;
use arm_bridge::drives::{loop_settings, BridgeCore, DriveLine};
use arm_bridge::emulated::{EmulatedBus, PlantMechanics};
use arm_bridge::transport::ethercat::EthercatBus;
use arm_bridge::transport::Transport;
use arm_interfaces::{ControlLaw, JointCommand, OperatorCommand};
use arm_loop::{LoopCore, Phase};
use arm_model::{JointVector, Robot};
use arm_testkit::{count_allocations, CountingAllocator};

#[global_allocator]
static ALLOCATOR: CountingAllocator = CountingAllocator;

/// Enabled and running with a command every cycle, including the hold stage (gravity model)
/// and the quick stop: zero allocations over 2000 cycles.
/// Enabled and running with a command every cycle, including the hold stage (gravity model)
/// and the quick stop: zero allocations over 2000 cycles of `bus` on `cabinet`, the phase
/// changes logged.
fn a_running_cycle_allocates_nothing<T: Transport>(cabinet: &Cabinet, bus: T, q0: JointVector) {
    // The processes' log: the transitions below go through it.
    let _log = arm_runtime::logging::init();
    let robot = Robot::builtin("paper6").unwrap();
    let (line, _) = DriveLine::open(bus, cabinet).unwrap();
    let mut sut = LoopCore::new(line, loop_settings(cabinet, Some(&robot)));
    let mut cmd = JointCommand::zeroed(6, ControlLaw::PdGravity);
    let mut phase = sut.phase();
    let mut cycle = |sut: &mut BridgeCore<T>, send: bool| {
        if sut.phase() != phase {
            log_transition(phase, sut.phase(), sut.state().seq);
            phase = sut.phase();
        }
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

/// A phase change logged as the loop's shell logs it (fields, a display value, a message).
fn log_transition(from: Phase, to: Phase, seq: u64) {
    tracing::warn!(
        seq,
        from = from.name(),
        to = %to.name(),
        "bridge phase changed: {} -> {}",
        from.name(),
        to.name()
    );
}

fn cabinet(file: &str) -> Cabinet {
    let path = format!(
        "{}/../../launch/cabinets/{file}",
        env!("CARGO_MANIFEST_DIR")
    );
    Cabinet::load(&path).unwrap()
}

fn start() -> (PlantMechanics, JointVector) {
    let robot = Robot::builtin("paper6").unwrap();
    let mut q0 = JointVector::zeros();
    q0[1] = 0.3;
    (
        PlantMechanics::new(&robot, &Default::default(), q0).unwrap(),
        q0,
    )
}

#[test]
fn a_running_bridge_cycle_allocates_nothing() {
    let cabinet = cabinet("emulated.toml");
    let (mech, q0) = start();
    let bus = EmulatedBus::from_cabinet(&cabinet, Box::new(mech));
    a_running_cycle_allocates_nothing(&cabinet, bus, q0);
}

/// The same over EtherCAT: ethercrab's LRW cycle with a prepared waker, the emulated
/// SubDevices answering on this thread (`serve_now`), and the log of the processes installed
/// (the transitions of the counted cycles — hold, quick stop, disable — are logged as the
/// shell logs them, through its allocation-free queue; the log line's call site was first used
/// by the enable's transitions, before the count).
#[test]
fn a_running_bridge_cycle_over_ethercat_allocates_nothing() {
    let cabinet = cabinet("ethercat-emulated.toml");
    let (mech, q0) = start();
    let bus = EthercatBus::emulated(&cabinet, "ethercat-emulated.toml", Box::new(mech)).unwrap();
    a_running_cycle_allocates_nothing(&cabinet, bus, q0);
}
