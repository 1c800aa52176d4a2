//! The `arm-bridge` process: iceoryx2 ports, the bus-cycle clock, signals and diagnostics
//! around a [`Supervisor`] and a [`Transport`].
//!
//! Stages: [`Args`] (command line) → [`BridgeSetup::load`] (cabinet and scenario read and
//! validated, the robot loaded; nothing is opened yet) → [`run`] (transport opened to OP, ports
//! opened, the cycle loop until SIGINT/SIGTERM, then quick stop → disable → bus shutdown).
//!
//! From the scenario file the bridge reads only `robot` and `[plant]` (the emulated arm behind
//! the emulated drives; `plant.initial.q_rad` is its initial position) — other keys are
//! ignored. The robot also gives the gravity compensation of the position hold.
//!
//! The bridge is the clock master at the bus cycle (realtime only: there is no lockstep on a
//! real cabinet). Each cycle: operator requests and new commands are drained (through the
//! gate), the outputs computed, the process image exchanged, the feedback checked and the
//! `JointState` published (with its event notification), stamped with `CLOCK_MONOTONIC`.
//! It starts DISABLED and enables on an `OperatorRequest::Enable` (or `--auto-enable`).
//!
//! After start-up nothing on the loop allocates; it logs only on transitions (faults, enable).

use crate::cabinet::{Cabinet, CabinetLoadError, TransportKind};
use crate::emulated::{EmulatedBus, PlantMechanics};
use crate::supervisor::{bus_setup, Phase, Supervisor};
use crate::transport::{AxisInputs, AxisOutputs, Transport, TransportOpenError, MAX_AXES};
use arm_interfaces::clock::monotonic_ns;
use arm_interfaces::{
    services, Diagnostics, Domain, FaultCode, JointCommand, JointState, OperatorCommand,
    OperatorRequest, ProcessRole,
};
use arm_model::Robot;
use arm_runtime::{CycleStats, DiagnosticsReporter, StopFlag};
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// The command line of `arm-bridge`.
#[derive(Debug, Clone, clap::Parser)]
#[command(
    name = "arm-bridge",
    version,
    about = "rbf-arm hardware bridge: CiA 402 drives, the safety supervisor, emulated drives"
)]
pub struct Args {
    /// The system's domain (iceoryx2 prefix and root path).
    #[arg(long, default_value = arm_interfaces::domain::DEFAULT_DOMAIN)]
    pub domain: String,
    /// Cabinet description (TOML, e.g. launch/cabinets/emulated.toml).
    #[arg(long)]
    pub cabinet: PathBuf,
    /// Scenario file (TOML); the bridge reads `robot` and `[plant]`.
    #[arg(long)]
    pub scenario: Option<PathBuf>,
    /// The robot (built-in name or file), overriding the scenario's `robot` (default paper6).
    #[arg(long)]
    pub robot: Option<String>,
    /// Base initial position of the emulated arm, rad, comma separated (the task's first node);
    /// `plant.initial.offset_rad` is added to it. Default: `plant.initial.q_rad`, else zero.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub q0: Option<Vec<f64>>,
    /// Enable the drives at start instead of waiting for an operator Enable request.
    #[arg(long)]
    pub auto_enable: bool,
}

/// Why the bridge could not start (or stopped with an error).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum BridgeRunError {
    /// The cabinet file is unreadable or invalid.
    #[error("{0}")]
    Cabinet(#[from] CabinetLoadError),
    /// The scenario file could not be read or parsed.
    #[error("scenario '{path}': {reason}")]
    Scenario {
        /// The file.
        path: String,
        /// What is wrong.
        reason: String,
    },
    /// The robot could not be loaded or does not match the cabinet.
    #[error("{0}")]
    Robot(String),
    /// A command-line value is invalid.
    #[error("--{flag} {value}: {reason}")]
    Argument {
        /// The flag.
        flag: &'static str,
        /// The value.
        value: String,
        /// What is expected.
        reason: &'static str,
    },
    /// The bus did not come up.
    #[error("transport: {0}")]
    Transport(#[from] TransportOpenError),
    /// iceoryx2 set-up failed.
    #[error("ipc: {0}")]
    Ipc(String),
}

impl BridgeRunError {
    /// The process exit code ([`arm_runtime::exit`]).
    pub fn process_exit_code(&self) -> u8 {
        match self {
            BridgeRunError::Ipc(_) => arm_runtime::exit::IPC,
            BridgeRunError::Transport(_) => arm_runtime::exit::FAULT,
            _ => arm_runtime::exit::BAD_INPUT,
        }
    }
}

/// The keys of a scenario file the bridge reads.
#[derive(Debug, Clone, Default, Deserialize)]
struct ScenarioKeys {
    robot: Option<String>,
    #[serde(default)]
    plant: arm_plant::PlantConfig,
}

/// Everything the process needs, validated, before anything is opened.
#[derive(Debug, Clone)]
pub struct BridgeSetup {
    /// The domain.
    pub domain: Domain,
    /// The cabinet.
    pub cabinet: Cabinet,
    /// The cabinet file (named in errors).
    pub cabinet_path: PathBuf,
    /// The robot (same joint count as the cabinet).
    pub robot: Robot,
    /// The `[plant]` table for the emulated arm.
    pub plant: arm_plant::PlantConfig,
    /// Initial position of the emulated arm, rad.
    pub q0: arm_model::JointVector,
    /// Enable at start.
    pub auto_enable: bool,
}

impl BridgeSetup {
    /// Reads and validates the cabinet and the scenario.
    pub fn load(args: &Args) -> Result<BridgeSetup, BridgeRunError> {
        let domain = Domain::new(&args.domain).map_err(|_| BridgeRunError::Argument {
            flag: "domain",
            value: args.domain.clone(),
            reason: "use 1 to 24 characters of A-Z, a-z, 0-9, '_' or '-'",
        })?;
        let cabinet = Cabinet::load(&args.cabinet)?;
        let (keys, dir) = match &args.scenario {
            Some(path) => {
                let err = |reason: String| BridgeRunError::Scenario {
                    path: path.display().to_string(),
                    reason,
                };
                let text = std::fs::read_to_string(path).map_err(|e| err(e.to_string()))?;
                let keys: ScenarioKeys = toml::from_str(&text).map_err(|e| err(e.to_string()))?;
                (keys, path.parent().map(Path::to_path_buf))
            }
            None => (ScenarioKeys::default(), None),
        };
        let spec = args
            .robot
            .clone()
            .or(keys.robot.clone())
            .unwrap_or_else(|| "paper6".to_string());
        let base = if args.robot.is_some() {
            None
        } else {
            dir.as_deref()
        };
        let robot =
            Robot::load_relative(&spec, base).map_err(|e| BridgeRunError::Robot(e.to_string()))?;
        if robot.n() != cabinet.n() {
            return Err(BridgeRunError::Robot(format!(
                "robot '{}' has {} joints, cabinet '{}' has {} axes",
                robot.name,
                robot.n(),
                cabinet.name,
                cabinet.n()
            )));
        }
        let plant = keys.plant;
        plant
            .validate_for(robot.n())
            .map_err(|e| BridgeRunError::Scenario {
                path: args
                    .scenario
                    .as_ref()
                    .map_or("-".into(), |p| p.display().to_string()),
                reason: format!("[plant]: {e}"),
            })?;
        let q0 = plant
            .initial
            .resolve(robot.n(), args.q0.as_deref())
            .map_err(|e| BridgeRunError::Scenario {
                path: args
                    .scenario
                    .as_ref()
                    .map_or("-".into(), |p| p.display().to_string()),
                reason: format!("[plant.initial]: {e}"),
            })?;
        Ok(BridgeSetup {
            domain,
            cabinet,
            cabinet_path: args.cabinet.clone(),
            robot,
            plant,
            q0,
            auto_enable: args.auto_enable,
        })
    }
}

/// Builds the cabinet's transport (not yet opened).
pub fn make_transport(setup: &BridgeSetup) -> Result<Box<dyn Transport>, BridgeRunError> {
    match setup.cabinet.transport.kind {
        TransportKind::Emulated => {
            let mech = PlantMechanics::new(&setup.robot, &setup.plant, setup.q0)
                .map_err(|e| BridgeRunError::Robot(format!("emulated arm: {e}")))?;
            Ok(Box::new(EmulatedBus::from_cabinet(
                &setup.cabinet,
                Box::new(mech),
            )))
        }
        TransportKind::Ethercat => {
            let origin = setup.cabinet_path.display().to_string();
            let bus = crate::transport::ethercat::EthercatBus::from_cabinet(
                &setup.cabinet,
                &origin,
                || {
                    PlantMechanics::new(&setup.robot, &setup.plant, setup.q0)
                        .map(|m| Box::new(m) as Box<dyn crate::emulated::Mechanics>)
                        .map_err(|e| format!("emulated arm: {e}"))
                },
            )?;
            Ok(Box::new(bus))
        }
    }
}

fn ipc<E: std::fmt::Debug>(what: &'static str) -> impl Fn(E) -> BridgeRunError {
    move |e| BridgeRunError::Ipc(format!("{what}: {e:?}"))
}

struct Ports {
    state_pub: Publisher<ipc::Service, JointState, ()>,
    state_notifier: Notifier<ipc::Service>,
    cmd_sub: Subscriber<ipc::Service, JointCommand, ()>,
    op_sub: Subscriber<ipc::Service, OperatorRequest, ()>,
    diag: DiagnosticsReporter<ipc::Service>,
}

fn open_ports(domain: &Domain) -> Result<(Node<ipc::Service>, Ports), BridgeRunError> {
    domain.cleanup_dead_nodes();
    let node = domain.node("bridge").map_err(ipc("node"))?;
    let state = services::joint_state(&node).map_err(ipc("joint state"))?;
    let state_pub = state.publisher_builder().create().map_err(ipc(
        "joint state publisher (is another plant or bridge running in this domain?)",
    ))?;
    let state_ev = services::event(&node, services::JOINT_STATE).map_err(ipc("state event"))?;
    let state_notifier = state_ev
        .notifier_builder()
        .default_event_id(services::EVENT_NEW_SAMPLE)
        .create()
        .map_err(ipc("state notifier"))?;
    let cmd = services::joint_command(&node).map_err(ipc("joint command"))?;
    let cmd_sub = cmd
        .subscriber_builder()
        .buffer_size(4)
        .create()
        .map_err(ipc("command subscriber"))?;
    let op = services::operator(&node).map_err(ipc("operator"))?;
    let op_sub = op
        .subscriber_builder()
        .buffer_size(16)
        .create()
        .map_err(ipc("operator subscriber"))?;
    let diag = DiagnosticsReporter::new(
        &node,
        Diagnostics::new(ProcessRole::Bridge, "bridge"),
        1_000_000_000,
    )
    .map_err(ipc("diagnostics"))?;
    Ok((
        node,
        Ports {
            state_pub,
            state_notifier,
            cmd_sub,
            op_sub,
            diag,
        },
    ))
}

struct Stats {
    period: CycleStats,
    exec: CycleStats,
    latency: CycleStats,
    overruns: u64,
    cycles: u64,
    last_tick_ns: u64,
    last_latched: Option<(FaultCode, u32)>,
    last_phase: Phase,
}

struct Shell {
    sup: Supervisor,
    bus: Box<dyn Transport>,
    ports: Ports,
    stats: Stats,
    out: [AxisOutputs; MAX_AXES],
    inp: [AxisInputs; MAX_AXES],
    n: usize,
}

impl Shell {
    fn drain(&mut self) {
        while let Ok(Some(sample)) = self.ports.op_sub.receive() {
            let cmd = sample.payload().command;
            match self.sup.operator(cmd) {
                Ok(()) => {
                    if let Some(c) = OperatorCommand::from_u32(cmd) {
                        tracing::info!(request = ?c, "operator request accepted");
                    }
                }
                Err(e) => tracing::debug!("operator request refused: {e}"),
            }
        }
        while let Ok(Some(sample)) = self.ports.cmd_sub.receive() {
            let cmd: &JointCommand = sample.payload();
            if self.sup.offer_command(cmd).is_ok() {
                let now = monotonic_ns();
                if cmd.state_publish_mono_ns > 0 && now >= cmd.state_publish_mono_ns {
                    self.stats
                        .latency
                        .record((now - cmd.state_publish_mono_ns) as f64 * 1e-9);
                }
            }
        }
    }

    fn tick(&mut self) {
        let start = monotonic_ns();
        if self.stats.last_tick_ns > 0 {
            self.stats
                .period
                .record((start - self.stats.last_tick_ns) as f64 * 1e-9);
        }
        self.stats.last_tick_ns = start;
        let n = self.n;
        self.sup.outputs(&mut self.out[..n]);
        let health = self.bus.exchange(&self.out[..n], &mut self.inp[..n]);
        self.sup.feedback(&self.inp[..n], health, monotonic_ns());
        let mut s = *self.sup.state();
        s.publish_mono_ns = monotonic_ns();
        let _ = self.ports.state_pub.send_copy(s);
        let _ = self.ports.state_notifier.notify();
        self.stats.cycles += 1;
        self.note_transition();
        self.stats
            .exec
            .record((monotonic_ns() - start) as f64 * 1e-9);
        if self.ports.diag.due() {
            self.report();
        }
    }

    /// Logs phase changes and latches once, when they happen (never per cycle).
    fn note_transition(&mut self) {
        let phase = self.sup.phase();
        if phase != self.stats.last_phase {
            tracing::info!(
                from = self.stats.last_phase.name(),
                to = phase.name(),
                "bridge phase"
            );
            self.stats.last_phase = phase;
        }
        let latched = self.sup.latched();
        if latched != self.stats.last_latched {
            if latched.is_none() {
                tracing::info!("bridge reset: disabled, waiting for an enable request");
            }
            self.stats.last_latched = latched;
        }
    }

    fn report(&mut self) {
        let st = &mut self.stats;
        let (p, e, l) = (st.period.summary(), st.exec.summary(), st.latency.summary());
        let b = self.sup.bus_counters();
        let g = self.sup.gate_counters();
        let r = &mut self.ports.diag.report;
        r.cycles = st.cycles;
        r.overruns = st.overruns;
        r.faults = b.faults;
        r.last_fault = self.sup.state().fault_code;
        r.period_mean_s = p.mean;
        r.period_p99_s = p.p99;
        r.period_max_s = p.max;
        r.exec_mean_s = e.mean;
        r.exec_p99_s = e.p99;
        r.exec_max_s = e.max;
        r.latency_p50_s = l.p50;
        r.latency_p99_s = l.p99;
        r.latency_max_s = l.max;
        r.set_counter(0, "rejected", g.rejected);
        r.set_counter(1, "gaps", g.sequence_gaps);
        r.set_counter(2, "duplicates", g.duplicates);
        r.set_counter(3, "stale", self.sup.state().stale_ticks);
        r.set_counter(4, "lost_cycles", b.lost_cycles);
        r.set_counter(5, "late_cycles", b.late_cycles);
        r.set_counter(6, "wkc_errors", b.wkc_errors);
        r.set_counter(7, "not_op", b.not_op_cycles);
        r.set_counter(8, "stale_feedback", b.stale_feedback);
        r.set_counter(9, "feedback_jumps", b.feedback_jumps);
        r.set_counter(10, "slew_limited", b.slew_limited);
        r.set_counter(11, "phase", self.sup.phase() as u64);
        self.ports.diag.publish();
        st.period.reset();
        st.exec.reset();
        st.latency.reset();
    }
}

/// Sleeps until `CLOCK_MONOTONIC` reaches `deadline_ns` (absolute; immune to drift).
fn sleep_until(deadline_ns: u64) {
    let ts = libc::timespec {
        tv_sec: (deadline_ns / 1_000_000_000) as libc::time_t,
        tv_nsec: (deadline_ns % 1_000_000_000) as libc::c_long,
    };
    // SAFETY: a valid timespec; a null remainder is allowed with TIMER_ABSTIME.
    while unsafe {
        libc::clock_nanosleep(
            libc::CLOCK_MONOTONIC,
            libc::TIMER_ABSTIME,
            &ts,
            std::ptr::null_mut(),
        )
    } == libc::EINTR
    {}
}

/// Runs the bridge until `stop` is set and the stop sequence finished: opens the transport (to
/// OP) and the ports, runs the cycle loop, then quick stop → disable → bus shutdown.
pub fn run(setup: &BridgeSetup, stop: StopFlag) -> Result<(), BridgeRunError> {
    arm_runtime::realtime::apply_from_env();
    let bus = make_transport(setup)?;
    // Ports first: once the bus is in OP, outputs must flow every cycle or the drives'
    // watchdogs (a few cycles) take them out of OP.
    let (_node, ports) = open_ports(&setup.domain)?;
    let mut sup = Supervisor::new(&setup.cabinet, Some(&setup.robot));
    sup.set_simulated(setup.cabinet.transport.kind == TransportKind::Emulated);
    let n = setup.cabinet.n();
    let period = bus.period_ns();
    let cap = ((1e9 / period as f64) as usize).clamp(1000, 100_000);
    let mut shell = Shell {
        sup,
        bus,
        ports,
        stats: Stats {
            period: CycleStats::with_capacity(cap),
            exec: CycleStats::with_capacity(cap),
            latency: CycleStats::with_capacity(cap),
            overruns: 0,
            cycles: 0,
            last_tick_ns: 0,
            last_latched: None,
            last_phase: Phase::Disabled,
        },
        out: [AxisOutputs::default(); MAX_AXES],
        inp: [AxisInputs::default(); MAX_AXES],
        n,
    };
    let info = shell.bus.open(&bus_setup(&setup.cabinet))?;
    shell.tick(); // state 0, right after OP
    for (k, (a, c)) in info.axes.iter().zip(&setup.cabinet.axes).enumerate() {
        let expected = (c.rated_torque_nm * 1000.0).round() as u32;
        if a.rated_torque_mnm != expected {
            tracing::warn!(
                axis = k,
                drive_mnm = a.rated_torque_mnm,
                cabinet_mnm = expected,
                "rated torque (0x6076) differs from the cabinet file"
            );
        }
    }
    tracing::info!(
        domain = setup.domain.name(),
        cabinet = %setup.cabinet.name,
        axes = n,
        cycle_s = setup.cabinet.cycle_time_s,
        robot = %setup.robot.name,
        "bridge running (disabled until an enable request)"
    );
    if setup.auto_enable {
        if let Err(e) = shell.sup.operator(OperatorCommand::Enable as u32) {
            tracing::warn!("auto-enable refused: {e}");
        }
    }
    let mut next = monotonic_ns() + period;
    let mut stopping = false;
    loop {
        if stop.is_set() && !stopping {
            stopping = true;
            tracing::info!("stop requested: quick stop, then disable");
            shell.sup.request_stop();
        }
        if stopping && shell.sup.is_stopped() {
            break;
        }
        sleep_until(next);
        let now = monotonic_ns();
        if now > next + period {
            shell.stats.overruns += 1;
            next = now;
        }
        shell.drain();
        shell.tick();
        next += period;
    }
    shell.tick(); // a last state showing the disabled drives
    if let Err(e) = shell.bus.shutdown() {
        tracing::warn!("{e}");
    }
    let s = shell.sup.state();
    tracing::info!(
        seq = s.seq,
        "bridge stopped (drives disabled, brakes engaged)"
    );
    Ok(())
}
