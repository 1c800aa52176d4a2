//! The `arm-plant` process: its command line and setup, then the shared clock-master shell
//! ([`arm_loop::shell`]) around a [`PlantCore`](crate::PlantCore).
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
//! The plant starts disabled (brake on) like the cabinet, and enables on the supervisor's
//! operator Enable (or `--auto-enable`). The clocks, the lockstep waits and their timeouts
//! (`startup_timeout_s`, `peer_timeout_s`) are the shell's, documented in [`arm_loop::shell`].
//! On SIGINT/SIGTERM the plant brakes (`StopRequested`), publishes one last state and returns.

use crate::config::{PlantConfig, PlantConfigError};
use crate::plant::Plant;
use crate::sim::plant_core;
use arm_interfaces::{Domain, LoopWait, ProcessRole};
use arm_loop::shell::{self, Clock, PortError, ShellConfig};
use arm_model::{FileLoadError, Robot};
use arm_runtime::scenario_file::{Mode, RobotSpec, ScenarioFile, DEFAULT_RATE_HZ};
use arm_runtime::StopFlag;
use std::path::{Path, PathBuf};
use std::time::Duration;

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
    #[arg(long)]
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
    /// Lockstep: how to wait for the answering command: event (block at once), adaptive
    /// (poll for 50 µs after each state, then block), spin (poll only, no listener: the
    /// fastest loop at the price of a core; pair it with the controller's `--wait spin`).
    #[arg(long, default_value = "adaptive")]
    pub wait: LoopWait,
    /// Enable at once instead of waiting for an operator Enable (tests and benches; a realtime
    /// plant enabled before its controller runs times out and latches).
    #[arg(long)]
    pub auto_enable: bool,
    /// Lockstep: stop ticking at this simulated time, s (`inf`: never); the supervisor passes
    /// the trajectory's end plus the settle time, so a run ends at a fixed simulated time.
    #[arg(long)]
    pub end_s: Option<f64>,
}

/// Why the plant could not start (or stopped with an error).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PlantRunError {
    /// The scenario or robot file could not be read, parsed or validated.
    #[error(transparent)]
    File(#[from] FileLoadError),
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
    #[error(transparent)]
    Ipc(#[from] PortError),
}

impl arm_runtime::process::ProcessError for PlantRunError {
    /// The process exit code ([`arm_runtime::exit`]).
    fn process_exit_code(&self) -> u8 {
        match self {
            PlantRunError::Ipc(_) => arm_runtime::exit::IPC,
            _ => arm_runtime::exit::BAD_INPUT,
        }
    }
}

/// The arm a clock master simulates (the plant) or emulates behind its drives (the bridge):
/// read once from the scenario file with the command-line overrides, validated.
#[derive(Debug, Clone)]
pub struct ArmSetup {
    /// The scenario file, if one was given.
    pub file: Option<ScenarioFile>,
    /// The robot description (before payload and scaling).
    pub robot: Robot,
    /// The `[plant]` table.
    pub config: PlantConfig,
    /// Initial position, rad.
    pub q0: crate::JointVector,
}

impl ArmSetup {
    /// The scenario at `scenario` (if any), its robot unless `robot` names one, its `[plant]`
    /// table, and the initial position `base + plant.initial.offset_rad` with the base `q0` (or
    /// `plant.initial.q_rad`).
    pub fn load(
        scenario: Option<&Path>,
        robot: Option<&str>,
        q0: Option<&[f64]>,
    ) -> Result<ArmSetup, PlantRunError> {
        let file = scenario.map(ScenarioFile::load).transpose()?;
        let spec = match (robot, &file) {
            (Some(r), _) => RobotSpec::from_arg(r),
            (None, Some(f)) => f.robot.clone(),
            (None, None) => RobotSpec::default(),
        };
        let robot = spec.load()?;
        let config: PlantConfig = match &file {
            Some(f) => f.section("plant")?,
            None => PlantConfig::default(),
        };
        config.validate_for(robot.n())?;
        let q0 = config.initial.resolve(robot.n(), q0)?;
        Ok(ArmSetup {
            file,
            robot,
            config,
            q0,
        })
    }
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
    /// Lockstep: how to wait for commands.
    pub wait: LoopWait,
    /// Enable at once instead of waiting for the supervisor's request.
    pub auto_enable: bool,
    /// Lockstep: the simulated end of the run, ns.
    pub end_ns: Option<u64>,
}

/// The domain of `--domain`, or the error naming the flag.
pub fn domain_arg(name: &str) -> Result<Domain, PlantRunError> {
    Domain::new(name).map_err(|e| PlantRunError::Argument {
        flag: "domain",
        value: name.to_string(),
        reason: if matches!(e, arm_interfaces::DomainError::InvalidName(_)) {
            "use 1 to 24 characters of A-Z, a-z, 0-9, '_' or '-'"
        } else {
            "invalid domain"
        },
    })
}

impl PlantSetup {
    /// Reads the scenario file (if any), applies the command-line overrides and validates.
    pub fn load(args: &Args) -> Result<PlantSetup, PlantRunError> {
        let domain = domain_arg(&args.domain)?;
        let arm = ArmSetup::load(
            args.scenario.as_deref(),
            args.robot.as_deref(),
            args.q0.as_deref(),
        )?;
        let rate_hz = args
            .rate_hz
            .or(arm.file.as_ref().map(|f| f.rate_hz))
            .unwrap_or(DEFAULT_RATE_HZ);
        if !(rate_hz.is_finite() && rate_hz > 0.0 && rate_hz <= 1e6) {
            return Err(PlantRunError::Argument {
                flag: "rate-hz",
                value: rate_hz.to_string(),
                reason: "expected a rate in (0, 1e6] Hz",
            });
        }
        // A spin window past the tick period would busy-poll the whole time.
        if args.spin_us as f64 > 1e6 / rate_hz {
            return Err(PlantRunError::Argument {
                flag: "spin-us",
                value: args.spin_us.to_string(),
                reason: "expected at most one tick period (1e6 / rate-hz µs)",
            });
        }
        // Without a scenario the plant alone defaults to realtime, its hardware-like clock.
        let written = arm.file.as_ref().and_then(|f| f.mode_written);
        let mode = args.mode.or(written).unwrap_or(Mode::Realtime);
        let end_ns = match args.end_s {
            Some(e) if e.is_nan() || e < 0.0 => {
                return Err(PlantRunError::Argument {
                    flag: "end-s",
                    value: e.to_string(),
                    reason: "expected a simulated time >= 0 s, or inf",
                })
            }
            Some(e) if e.is_finite() && e < 1e9 => Some((e * 1e9).round() as u64),
            _ => None,
        };
        Ok(PlantSetup {
            domain,
            robot: arm.robot,
            config: arm.config,
            mode,
            rate_hz,
            q0: arm.q0,
            spin_ns: args.spin_us.saturating_mul(1000),
            wait: args.wait,
            auto_enable: args.auto_enable,
            end_ns,
        })
    }
}

/// Runs the plant process until `stop` is set: builds the plant and its loop core, then the
/// shared clock-master shell ([`arm_loop::shell::run`]) until SIGINT/SIGTERM.
pub fn run(setup: &PlantSetup, stop: StopFlag) -> Result<(), PlantRunError> {
    let plant = Plant::new(&setup.robot, &setup.config, setup.q0)?;
    let lockstep = setup.mode == Mode::Lockstep;
    let core = plant_core(plant, &setup.config, setup.rate_hz, lockstep);
    let clock = if lockstep {
        Clock::Lockstep {
            startup_timeout: Duration::from_secs_f64(setup.config.startup_timeout_s),
            peer_timeout: Duration::from_secs_f64(setup.config.peer_timeout_s),
            wait: setup.wait,
            end_ns: setup.end_ns,
        }
    } else {
        Clock::Realtime {
            spin_ns: setup.spin_ns,
        }
    };
    tracing::info!(
        domain = setup.domain.name(),
        robot = %setup.robot.name,
        mode = ?setup.mode,
        rate_hz = setup.rate_hz,
        wait = %setup.wait,
        "plant running (disabled until an enable request)"
    );
    let cfg = ShellConfig {
        name: "plant",
        role: ProcessRole::Plant,
        clock,
        auto_enable: setup.auto_enable,
    };
    let ports = shell::open(&setup.domain, &cfg)?;
    shell::run(ports, core, &cfg, stop);
    Ok(())
}
