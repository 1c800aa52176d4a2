//! The `arm-plant` process: iceoryx2 ports, the realtime and lockstep clocks, signals and
//! diagnostics around a [`PlantCore`].
//!
//! Stages: [`Args`] (command line) → [`PlantSetup::load`] (scenario file read and validated, the
//! robot loaded, the initial state resolved; nothing is opened yet) → [`run`] (ports opened,
//! state 0 published, the clock loop until SIGINT/SIGTERM).
//!
//! From the scenario file the plant reads only `robot`, `rate_hz`, `mode` and `[plant]`; other
//! keys and tables are ignored. The initial position is `base + plant.initial.offset_rad`
//! where the base is `--q0` (the supervisor passes the task's first node there; the plant does
//! not read task files) or else `plant.initial.q_rad`.
//!
//! Clocks:
//! - **realtime**: ticks every `1/rate_hz` s of `CLOCK_MONOTONIC` (absolute-deadline sleep, and
//!   optionally a busy spin over the last `--spin-us` µs), applying the newest valid command
//!   (zero-order hold). A tick that starts more than one period late is an overrun; the schedule
//!   then restarts from now instead of bursting.
//! - **lockstep**: publishes state k, waits on the joint-command event (`Listener::timed_wait`)
//!   (or busy-polls the subscriber, with `--spin`) until a valid command answers k, then
//!   integrates and publishes k + 1. The first command
//!   gets `startup_timeout_s` of wall-clock grace, every later one `peer_timeout_s`; when it
//!   expires the plant holds, latched, with `PeerLost`, and keeps publishing at 100 Hz so that
//!   observers see the hold. It never hangs.
//!
//! On SIGINT/SIGTERM the plant engages the brake (`StopRequested`), publishes one last state and
//! returns. After start-up nothing on the loop allocates or logs, except on state transitions.

use crate::config::{PlantConfig, PlantConfigError};
use crate::core::{CoreSettings, PlantCore};
use crate::plant::Plant;
use arm_interfaces::clock::monotonic_ns;
use arm_interfaces::{
    services, Diagnostics, Domain, FaultCode, JointCommand, JointState, OperatorRequest,
    ProcessRole, RecorderProgress,
};
use arm_model::Robot;
use arm_runtime::{CycleStats, DiagnosticsReporter, StopFlag};
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use serde::Deserialize;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// The clock mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Mode {
    /// Wait for the command answering each state (deterministic, as fast as IPC allows).
    Lockstep,
    /// Tick at `rate_hz` from the monotonic clock.
    Realtime,
}

/// The command line of `arm-plant`.
#[derive(Debug, Clone, clap::Parser)]
#[command(
    name = "arm-plant",
    version,
    about = "rbf-arm dynamics simulator (the plant process)"
)]
pub struct Args {
    /// The system's domain (iceoryx2 prefix and root path).
    #[arg(long, default_value = arm_interfaces::domain::DEFAULT_DOMAIN)]
    pub domain: String,
    /// Scenario file (TOML); the plant reads `robot`, `rate_hz`, `mode` and `[plant]`.
    #[arg(long)]
    pub scenario: Option<PathBuf>,
    /// The true robot (built-in name or robot file), overriding the scenario's `robot`.
    #[arg(long)]
    pub robot: Option<String>,
    /// Clock mode, overriding the scenario's `mode` (default realtime).
    #[arg(long, value_enum)]
    pub mode: Option<Mode>,
    /// Tick rate, Hz, overriding the scenario's `rate_hz` (default 1000).
    #[arg(long)]
    pub rate_hz: Option<f64>,
    /// Base initial position, rad, comma separated (the task's first node); the plant adds
    /// `plant.initial.offset_rad` to it.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub q0: Option<Vec<f64>>,
    /// Realtime: busy-spin over the last N µs before each deadline (0 = sleep only).
    #[arg(long, default_value_t = 0)]
    pub spin_us: u64,
    /// Lockstep: busy-poll for the answering command instead of sleeping on its event (the
    /// fastest loop, at the price of a core; pair it with the controller's `--spin`).
    #[arg(long)]
    pub spin: bool,
}

/// Why the plant could not start (or stopped with an error).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum PlantRunError {
    /// The scenario file could not be read or parsed.
    #[error("scenario '{path}': {reason}")]
    Scenario {
        /// The file.
        path: String,
        /// What is wrong.
        reason: String,
    },
    /// The robot description could not be loaded.
    #[error("{0}")]
    Robot(String),
    /// The `[plant]` table, the rate or the initial state is invalid.
    #[error("{0}")]
    Config(#[from] PlantConfigError),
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
    /// iceoryx2 set-up failed.
    #[error("ipc: {0}")]
    Ipc(String),
}

impl PlantRunError {
    /// The process exit code ([`arm_runtime::exit`]).
    pub fn process_exit_code(&self) -> u8 {
        match self {
            PlantRunError::Ipc(_) => arm_runtime::exit::IPC,
            _ => arm_runtime::exit::BAD_INPUT,
        }
    }
}

/// The keys of a scenario file the plant reads (everything else is ignored).
#[derive(Debug, Clone, Default, Deserialize)]
struct ScenarioKeys {
    robot: Option<String>,
    rate_hz: Option<f64>,
    mode: Option<Mode>,
    #[serde(default)]
    plant: PlantConfig,
}

/// Everything the process needs, validated, before any port is opened.
#[derive(Debug, Clone)]
pub struct PlantSetup {
    /// The domain.
    pub domain: Domain,
    /// The robot description (before payload and scaling).
    pub robot: Robot,
    /// The `[plant]` table.
    pub config: PlantConfig,
    /// Clock mode.
    pub mode: Mode,
    /// Tick rate, Hz.
    pub rate_hz: f64,
    /// Initial position, rad.
    pub q0: crate::JointVector,
    /// Realtime busy-spin margin, ns.
    pub spin_ns: u64,
    /// Lockstep: busy-poll for commands instead of waiting on their event.
    pub spin: bool,
}

impl PlantSetup {
    /// Reads the scenario file (if any), applies the command-line overrides and validates.
    pub fn load(args: &Args) -> Result<PlantSetup, PlantRunError> {
        let domain = Domain::new(&args.domain).map_err(|e| PlantRunError::Argument {
            flag: "domain",
            value: args.domain.clone(),
            reason: if matches!(e, arm_interfaces::DomainError::InvalidName(_)) {
                "use 1 to 24 characters of A-Z, a-z, 0-9, '_' or '-'"
            } else {
                "invalid domain"
            },
        })?;
        let (keys, dir) = match &args.scenario {
            Some(path) => {
                let err = |reason: String| PlantRunError::Scenario {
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
            Robot::load_relative(&spec, base).map_err(|e| PlantRunError::Robot(e.to_string()))?;
        let config = keys.plant;
        config.validate_for(robot.n())?;
        let rate_hz = args.rate_hz.or(keys.rate_hz).unwrap_or(1000.0);
        if !(rate_hz.is_finite() && rate_hz > 0.0 && rate_hz <= 1e6) {
            return Err(PlantRunError::Argument {
                flag: "rate-hz",
                value: rate_hz.to_string(),
                reason: "expected a rate in (0, 1e6] Hz",
            });
        }
        let mode = args.mode.or(keys.mode).unwrap_or(Mode::Realtime);
        let q0 = config.initial.resolve(robot.n(), args.q0.as_deref())?;
        Ok(PlantSetup {
            domain,
            robot,
            config,
            mode,
            rate_hz,
            q0,
            spin_ns: args.spin_us.saturating_mul(1000),
            spin: args.spin,
        })
    }
}

fn ipc<E: std::fmt::Debug>(what: &'static str) -> impl Fn(E) -> PlantRunError {
    move |e| PlantRunError::Ipc(format!("{what}: {e:?}"))
}

/// The process's ports.
struct Ports {
    state_svc: services::PubSub<ipc::Service, JointState>,
    state_subscribers: usize,
    state_pub: Publisher<ipc::Service, JointState, ()>,
    state_notifier: Notifier<ipc::Service>,
    cmd_sub: Subscriber<ipc::Service, JointCommand, ()>,
    /// None with `--spin` in lockstep, which busy-polls instead: a listener nobody waits on
    /// would still cost the controller a notification syscall per command.
    cmd_listener: Option<Listener<ipc::Service>>,
    op_sub: Subscriber<ipc::Service, OperatorRequest, ()>,
    progress_sub: Subscriber<ipc::Service, RecorderProgress, ()>,
    /// The newest recorder progress (lockstep flow control), if a recorder reports.
    recorded: Option<RecorderProgress>,
    diag: DiagnosticsReporter<ipc::Service>,
}

/// Loop statistics for the diagnostics report.
struct Stats {
    period: CycleStats,
    exec: CycleStats,
    latency: CycleStats,
    overruns: u64,
    cycles: u64,
    faults: u64,
    last_tick_ns: u64,
    cmd_age_max_ns: u64,
    last_cmd_publish_ns: u64,
    /// Round trip of the newest accepted command (published in the next state), ns.
    last_loop_latency_ns: u64,
    last_fault: Option<FaultCode>,
}

impl Stats {
    fn new(rate_hz: f64) -> Self {
        let cap = (rate_hz as usize).clamp(1000, 100_000);
        Stats {
            period: CycleStats::with_capacity(cap),
            exec: CycleStats::with_capacity(cap),
            latency: CycleStats::with_capacity(cap),
            overruns: 0,
            cycles: 0,
            faults: 0,
            last_tick_ns: 0,
            cmd_age_max_ns: 0,
            last_cmd_publish_ns: 0,
            last_loop_latency_ns: 0,
            last_fault: None,
        }
    }
}

/// The running process: core, ports, statistics.
struct Shell {
    core: PlantCore,
    ports: Ports,
    stats: Stats,
    stop: StopFlag,
}

impl Shell {
    fn publish(&mut self) {
        let mut s = *self.core.state();
        s.loop_latency_ns = self.stats.last_loop_latency_ns;
        s.publish_mono_ns = monotonic_ns();
        let _ = self.ports.state_pub.send_copy(s);
        let _ = self.ports.state_notifier.notify();
        self.note_transition();
    }

    /// Logs a hold once, when it begins (transitions only: never per tick).
    fn note_transition(&mut self) {
        let latched = self.core.latched();
        if latched != self.stats.last_fault {
            if let Some(f) = latched {
                self.stats.faults += 1;
                let s = self.core.state();
                tracing::warn!(seq = s.seq, reason = %f, "plant holds (latched until reset)");
            } else if self.stats.last_fault.is_some() {
                tracing::info!("plant reset: waiting for a valid command");
            }
            self.stats.last_fault = latched;
        }
    }

    /// Offers every received command and operator request to the core.
    fn drain(&mut self) {
        while let Ok(Some(sample)) = self.ports.op_sub.receive() {
            if let Err(e) = self.core.operator(sample.payload()) {
                tracing::warn!("operator request refused: {e}");
            }
        }
        while let Ok(Some(sample)) = self.ports.cmd_sub.receive() {
            let cmd: &JointCommand = sample.payload();
            // Receipt is stamped before validation, as a transport baseline stamps it.
            let now = monotonic_ns();
            if self.core.offer(cmd).is_ok() {
                if cmd.state_publish_mono_ns > 0 && now >= cmd.state_publish_mono_ns {
                    let rtt = now - cmd.state_publish_mono_ns;
                    self.stats.latency.record(rtt as f64 * 1e-9);
                    self.stats.last_loop_latency_ns = rtt;
                }
                self.stats.last_cmd_publish_ns = cmd.publish_mono_ns;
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
        if self.stats.last_cmd_publish_ns > 0 && start > self.stats.last_cmd_publish_ns {
            let age = start - self.stats.last_cmd_publish_ns;
            self.stats.cmd_age_max_ns = self.stats.cmd_age_max_ns.max(age);
        }
        self.core.tick();
        self.publish();
        self.stats.cycles += 1;
        self.stats
            .exec
            .record((monotonic_ns() - start) as f64 * 1e-9);
        if self.ports.diag.due() {
            self.report();
        }
    }

    fn report(&mut self) {
        let st = &mut self.stats;
        let (p, e, l) = (st.period.summary(), st.exec.summary(), st.latency.summary());
        let r = &mut self.ports.diag.report;
        r.cycles = st.cycles;
        r.overruns = st.overruns;
        r.faults = st.faults;
        r.last_fault = st.last_fault.map_or(0, |f| f as u32);
        r.period_mean_s = p.mean;
        r.period_p99_s = p.p99;
        r.period_max_s = p.max;
        r.exec_mean_s = e.mean;
        r.exec_p99_s = e.p99;
        r.exec_max_s = e.max;
        r.latency_p50_s = l.p50;
        r.latency_p99_s = l.p99;
        r.latency_max_s = l.max;
        let s = self.core.state();
        r.set_counter(0, "rejected", s.commands_rejected);
        r.set_counter(1, "gaps", s.sequence_gaps);
        r.set_counter(2, "stale", s.stale_ticks);
        r.set_counter(3, "accepted", self.core.accepted());
        r.set_counter(4, "cmd_age_max_us", st.cmd_age_max_ns / 1000);
        r.set_counter(5, "holding", u64::from(s.is_holding()));
        r.set_counter(6, "fault_code", u64::from(s.fault_code));
        r.set_counter(7, "seq", s.seq);
        self.ports.diag.publish();
        st.period.reset();
        st.exec.reset();
        st.latency.reset();
        st.cmd_age_max_ns = 0;
    }

    /// Waits on the command event for at most `timeout` (returns early on any notification).
    ///
    /// Before it waits, it connects late subscribers: iceoryx2 hands them the history (the
    /// current state) only on the publisher's next send or `update_connections`, and a lockstep
    /// plant does not send while it waits. A new subscriber also gets a wake-up notification,
    /// so a controller blocked on the state event sees the waiting state at once.
    ///
    /// With `spin` it busy-polls the command subscriber instead, and connects late subscribers
    /// only when 4096 polls found nothing.
    fn wait_for_command(&mut self, timeout: Duration) {
        let ports = &mut self.ports;
        if ports.cmd_listener.is_none() {
            for _ in 0..4096 {
                if ports.cmd_sub.has_samples().unwrap_or(true) {
                    return;
                }
                std::hint::spin_loop();
            }
        }
        let _ = ports.state_pub.update_connections();
        let subscribers = ports.state_svc.dynamic_config().number_of_subscribers();
        if subscribers > ports.state_subscribers {
            let _ = ports.state_notifier.notify();
        }
        ports.state_subscribers = subscribers;
        if let Some(l) = &ports.cmd_listener {
            let _ = l.timed_wait(|_| {}, timeout.min(Duration::from_millis(5)));
        }
    }

    /// Lockstep flow control: waits while the recorder is more than half its buffer behind, so
    /// the recording loses nothing however fast the loop runs. A recorder that stops reporting
    /// for a second is no longer waited for (the supervisor handles a dead recorder).
    fn wait_for_recorder(&mut self) {
        const SLACK: u64 = (services::LOSSLESS_BUFFER / 2) as u64;
        const GIVE_UP_NS: u64 = 1_000_000_000;
        let ports = &mut self.ports;
        while let Ok(Some(p)) = ports.progress_sub.receive() {
            ports.recorded = Some(*p);
        }
        let Some(mut p) = ports.recorded else {
            return;
        };
        let seq = self.core.state().seq;
        let mut since = monotonic_ns();
        while seq.saturating_sub(p.state_seq) > SLACK && !self.stop.is_set() {
            if monotonic_ns() - since > GIVE_UP_NS {
                tracing::warn!("the recorder stopped reporting: no longer waiting for it");
                ports.recorded = None;
                return;
            }
            std::thread::sleep(Duration::from_micros(200));
            while let Ok(Some(q)) = ports.progress_sub.receive() {
                if q.state_seq != p.state_seq {
                    since = monotonic_ns();
                }
                p = *q;
            }
            ports.recorded = Some(p);
        }
    }

    fn lockstep(&mut self, cfg: &PlantConfig) {
        const HOLD_PERIOD_NS: u64 = 10_000_000; // 100 Hz while holding
        let startup_ns = (cfg.startup_timeout_s * 1e9) as u64;
        let peer_ns = (cfg.peer_timeout_s * 1e9) as u64;
        let mut next_hold_tick = 0u64;
        while !self.stop.is_set() {
            if self.core.latched().is_some() {
                // Held: keep publishing slowly, still reading operator requests and commands.
                let now = monotonic_ns();
                if now >= next_hold_tick {
                    self.tick();
                    next_hold_tick = now + HOLD_PERIOD_NS;
                }
                self.drain();
                let left = next_hold_tick.saturating_sub(monotonic_ns());
                self.wait_for_command(Duration::from_nanos(left.min(HOLD_PERIOD_NS)));
                continue;
            }
            let grace = if self.core.waiting_for_command() {
                startup_ns
            } else {
                peer_ns
            };
            let deadline = monotonic_ns() + grace;
            loop {
                self.drain();
                if self.core.answered() || self.stop.is_set() || self.core.latched().is_some() {
                    break;
                }
                let now = monotonic_ns();
                if now >= deadline {
                    self.core.peer_lost();
                    break;
                }
                let left = Duration::from_nanos((deadline - now).min(10_000_000));
                self.wait_for_command(left);
            }
            if self.stop.is_set() {
                break;
            }
            if self.core.answered() {
                self.wait_for_recorder();
                self.tick();
            } else {
                // Peer lost or an operator hold: publish the hold at once, then slowly.
                self.tick();
                next_hold_tick = monotonic_ns() + HOLD_PERIOD_NS;
            }
        }
    }

    fn realtime(&mut self, spin_ns: u64) {
        let period = self.core.settings().period_ns;
        let mut next = monotonic_ns() + period;
        while !self.stop.is_set() {
            sleep_until(next.saturating_sub(spin_ns));
            while monotonic_ns() < next {
                std::hint::spin_loop();
            }
            let now = monotonic_ns();
            if now > next + period {
                self.stats.overruns += 1;
                next = now;
            }
            self.drain();
            self.tick();
            next += period;
        }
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

fn open_ports(domain: &Domain, spin: bool) -> Result<(Node<ipc::Service>, Ports), PlantRunError> {
    domain.cleanup_dead_nodes();
    let node = domain.node("plant").map_err(ipc("node"))?;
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
    let cmd_ev = services::event(&node, services::JOINT_COMMAND).map_err(ipc("command event"))?;
    let cmd_listener = if spin {
        None
    } else {
        Some(
            cmd_ev
                .listener_builder()
                .create()
                .map_err(ipc("command listener"))?,
        )
    };
    let op = services::operator(&node).map_err(ipc("operator"))?;
    let op_sub = op
        .subscriber_builder()
        .buffer_size(16)
        .create()
        .map_err(ipc("operator subscriber"))?;
    let progress_sub = services::recorder_progress(&node)
        .map_err(ipc("recorder progress"))?
        .subscriber_builder()
        .buffer_size(1)
        .create()
        .map_err(ipc("recorder progress subscriber"))?;
    let diag = DiagnosticsReporter::new(
        &node,
        Diagnostics::new(ProcessRole::Plant, "plant"),
        1_000_000_000,
    )
    .map_err(ipc("diagnostics"))?;
    Ok((
        node,
        Ports {
            state_svc: state,
            state_subscribers: 0,
            state_pub,
            state_notifier,
            cmd_sub,
            cmd_listener,
            op_sub,
            progress_sub,
            recorded: None,
            diag,
        },
    ))
}

/// Runs the plant process until `stop` is set: opens the ports, publishes state 0, runs the
/// clock loop of `setup.mode`, then holds and publishes a last state.
pub fn run(setup: &PlantSetup, stop: StopFlag) -> Result<(), PlantRunError> {
    let plant = Plant::new(&setup.robot, &setup.config, setup.q0)?;
    let lockstep = setup.mode == Mode::Lockstep;
    let settings = CoreSettings::from_config(&setup.config, setup.rate_hz, lockstep);
    let core = PlantCore::new(plant, settings);
    let spin = setup.spin && lockstep;
    let (_node, ports) = open_ports(&setup.domain, spin)?;
    tracing::info!(
        domain = setup.domain.name(),
        robot = %setup.robot.name,
        mode = ?setup.mode,
        rate_hz = setup.rate_hz,
        spin = setup.spin,
        "plant running"
    );
    let mut shell = Shell {
        core,
        ports,
        stats: Stats::new(setup.rate_hz),
        stop,
    };
    shell.publish();
    match setup.mode {
        Mode::Lockstep => shell.lockstep(&setup.config),
        Mode::Realtime => shell.realtime(setup.spin_ns),
    }
    shell.core.request_stop();
    shell.tick();
    let s = shell.core.state();
    tracing::info!(seq = s.seq, t_s = s.time_s(), "plant stopped (holding)");
    Ok(())
}
