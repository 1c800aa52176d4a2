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
/// and the quick stop: zero allocations over 2000 cycles of `bus` on `cabinet`, the phase
/// changes logged; `pace`: a sleep after each cycle (none: back to back).
fn a_running_cycle_allocates_nothing<T: Transport>(
    cabinet: &Cabinet,
    bus: T,
    q0: JointVector,
    pace: Option<std::time::Duration>,
) {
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
        if let Some(p) = pace {
            std::thread::sleep(p);
        }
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
    a_running_cycle_allocates_nothing(&cabinet, bus, q0, None);
}

/// The same over EtherCAT: ethercrab's LRW cycle with a prepared waker, the emulated
/// SubDevices answering on this thread (`serve_now`), and the log of the processes installed
/// (the transitions of the counted cycles — hold, quick stop, disable — are logged as the
/// shell logs them, through its allocation-free queue; the log line's call site was first used
/// by the enable's transitions, before the count).
///
/// At the cabinet's cycle period, as in operation. Each exchange arms ethercrab's PDU timeout,
/// an `async_io::Timer`: its insert and remove go onto async-io's bounded queue of timer
/// operations (1000), which async-io's own thread moves into a `BTreeMap`. Only when that
/// thread has not run for 500 cycles does the cycle thread drain the queue itself, and the
/// map may then allocate a node. Back to back, 500 cycles take 5–10 ms here, and on a loaded
/// machine that thread missed them (1 allocation in 2 of 10 runs); at 1 ms a cycle it would
/// have to be starved for half a second.
#[test]
fn a_running_bridge_cycle_over_ethercat_allocates_nothing() {
    let cabinet = cabinet("ethercat-emulated.toml");
    let (mech, q0) = start();
    let bus = EthercatBus::emulated(&cabinet, "ethercat-emulated.toml", Box::new(mech)).unwrap();
    let period = std::time::Duration::from_nanos(cabinet.cycle_ns());
    a_running_cycle_allocates_nothing(&cabinet, bus, q0, Some(period));
}
