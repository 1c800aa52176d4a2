//! The `arm-bridge` process: its command line and setup, then the shared clock-master shell
//! ([`arm_loop::shell`]) around a [`DriveLine`] over a [`Transport`].
//!
//! Stages: [`Args`] (command line) → [`BridgeSetup::load`] (cabinet and scenario read and
//! validated, the robot loaded; nothing is opened yet) → [`run`] (transport opened to OP, ports
//! opened, the cycle loop until SIGINT/SIGTERM, then quick stop → disable → bus shutdown).
//!
//! From the scenario file the bridge reads only `robot` and `[plant]` (the emulated arm behind
//! the emulated drives; `plant.initial.q_rad` is its initial position) — other keys are
//! ignored. The robot also gives the gravity compensation of the position hold.
//!
//! The bridge is the clock master at the bus cycle. Each cycle: operator requests and new commands are drained (through the
//! loop core's gate), the outputs computed, the process image exchanged, the feedback checked
//! and the `JointState` published (with its event notification), stamped with
//! `CLOCK_MONOTONIC`. It starts DISABLED and enables on an `OperatorRequest::Enable` (or
//! `--auto-enable`), exactly as the simulator does: both run [`arm_loop::LoopCore`].
//!
//! **The simulator of a cabinet** (`--emulate`, what `arm launch sim --cabinet FILE` runs): the
//! cabinet's drives are emulated in process ([`EmulatedBus`] built from its `[[axis]]`, whatever
//! its transport kind) in front of the scenario's true arm ([`PlantMechanics`] from `[plant]`,
//! exactly as the plant process builds it). With `--mode lockstep` (emulated drives only) the
//! shell's lockstep clock drives the line on simulated time ([`SimulatedClock`]): stamps from 0
//! as the plant's, each state waits for its answer, the run ends at `--end-s`; everything else —
//! the drive line, the units, the limits, the watchdog, the enabling — is the realtime bridge's.
//!
//! After start-up nothing on the loop allocates; it logs only on transitions (faults, enable).

use crate::cabinet::{Cabinet, TransportKind};
use crate::drives::{loop_settings, DriveLine};
use crate::emulated::{EmulatedBus, PlantMechanics};
use crate::sim_clock::SimulatedClock;
use crate::transport::{Transport, TransportOpenError};
use arm_interfaces::{Domain, ProcessRole};
use arm_loop::shell::{self, Clock, PortError, ShellConfig};
use arm_loop::LoopCore;
use arm_model::Robot;
use arm_plant::service::{domain_arg, ArmSetup, PlantRunError};
use arm_runtime::scenario_file::Mode;
use arm_runtime::StopFlag;
use std::path::PathBuf;
use std::time::Duration;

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
    /// Emulate the cabinet's drives in process (from its `[[axis]]`), whatever its transport
    /// kind: the simulator of that cabinet.
    #[arg(long)]
    pub emulate: bool,
    /// Clock: `realtime` (the bus cycle, default) or `lockstep` (simulated time, each state
    /// waits for its answer; emulated drives only).
    #[arg(long)]
    pub mode: Option<Mode>,
    /// Lockstep: stop ticking at this simulated time, s (`inf`: never).
    #[arg(long)]
    pub end_s: Option<f64>,
}

/// Why the bridge could not start (or stopped with an error).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum BridgeRunError {
    /// The cabinet file is unreadable or invalid.
    #[error("{0}")]
    Cabinet(#[from] arm_model::FileLoadError),
    /// The scenario, the robot, or the arm behind an emulated cabinet is invalid.
    #[error(transparent)]
    Arm(#[from] PlantRunError),
    /// The robot does not match the cabinet.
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
    #[error(transparent)]
    Ipc(#[from] PortError),
}

impl arm_runtime::process::ProcessError for BridgeRunError {
    /// The process exit code ([`arm_runtime::exit`]).
    fn process_exit_code(&self) -> u8 {
        match self {
            BridgeRunError::Ipc(_) => arm_runtime::exit::IPC,
            BridgeRunError::Arm(e) => e.process_exit_code(),
            BridgeRunError::Transport(_) => arm_runtime::exit::FAULT,
            _ => arm_runtime::exit::BAD_INPUT,
        }
    }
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
    /// The drives are emulated in process ([`EmulatedBus`]), whatever the transport kind.
    pub emulate: bool,
    /// The clock mode.
    pub mode: Mode,
    /// Lockstep: the simulated end of the run, ns.
    pub end_ns: Option<u64>,
}

impl BridgeSetup {
    /// Reads and validates the cabinet and the scenario.
    pub fn load(args: &Args) -> Result<BridgeSetup, BridgeRunError> {
        let domain = domain_arg(&args.domain).map_err(BridgeRunError::Arm)?;
        let cabinet = Cabinet::load(&args.cabinet)?;
        let arm = ArmSetup::load(
            args.scenario.as_deref(),
            args.robot.as_deref(),
            args.q0.as_deref(),
        )?;
        if arm.robot.n() != cabinet.n() {
            return Err(BridgeRunError::Robot(format!(
                "robot '{}' has {} joints, cabinet '{}' has {} axes",
                arm.robot.name,
                arm.robot.n(),
                cabinet.name,
                cabinet.n()
            )));
        }
        let emulate = args.emulate || cabinet.transport.kind == TransportKind::Emulated;
        let mode = args.mode.unwrap_or(Mode::Realtime);
        if mode == Mode::Lockstep && !emulate {
            return Err(BridgeRunError::Argument {
                flag: "mode",
                value: "lockstep".into(),
                reason: "a real bus runs in realtime; lockstep needs emulated drives (--emulate)",
            });
        }
        Ok(BridgeSetup {
            domain,
            cabinet,
            cabinet_path: args.cabinet.clone(),
            robot: arm.robot,
            plant: arm.config,
            q0: arm.q0,
            auto_enable: args.auto_enable,
            emulate,
            mode,
            end_ns: end_ns(args.end_s)?,
        })
    }
}

/// `--end-s` in ns: `None` for none, `inf` or a time past 10⁹ s; refused if negative or NaN.
fn end_ns(end_s: Option<f64>) -> Result<Option<u64>, BridgeRunError> {
    match end_s {
        None => Ok(None),
        Some(e) if e.is_nan() || e < 0.0 => Err(BridgeRunError::Argument {
            flag: "end-s",
            value: e.to_string(),
            reason: "expected a simulated time >= 0 s, or inf",
        }),
        Some(e) => Ok((e < 1e9).then(|| (e * 1e9).round() as u64)),
    }
}

/// Builds the cabinet's transport (not yet opened): the emulated drives in process if
/// `setup.emulate` or the cabinet's transport is `emulated`, else its EtherCAT line.
pub fn make_transport(setup: &BridgeSetup) -> Result<Box<dyn Transport>, BridgeRunError> {
    let arm = || PlantMechanics::new(&setup.robot, &setup.plant, setup.q0);
    if setup.emulate || setup.cabinet.transport.kind == TransportKind::Emulated {
        let mech = arm().map_err(|e| BridgeRunError::Robot(format!("emulated arm: {e}")))?;
        return Ok(Box::new(EmulatedBus::from_cabinet(
            &setup.cabinet,
            Box::new(mech),
        )));
    }
    let origin = setup.cabinet_path.display().to_string();
    let bus =
        crate::transport::ethercat::EthercatBus::from_cabinet(&setup.cabinet, &origin, || {
            arm()
                .map(|m| Box::new(m) as Box<dyn crate::emulated::Mechanics>)
                .map_err(|e| format!("emulated arm: {e}"))
        })?;
    Ok(Box::new(bus))
}

/// Runs the bridge until `stop` is set and the stop sequence finished: opens the ports, then the
/// transport (to OP), runs the shared clock-master shell (on simulated time in lockstep), then
/// shuts the bus down.
pub fn run(setup: &BridgeSetup, stop: StopFlag) -> Result<(), BridgeRunError> {
    arm_runtime::realtime::apply_from_env();
    let n = setup.cabinet.n();
    let mut settings = loop_settings(&setup.cabinet, Some(&setup.robot));
    let lockstep = setup.mode == Mode::Lockstep;
    settings.lockstep = lockstep;
    settings
        .validate(n)
        .map_err(|e| BridgeRunError::Robot(format!("cabinet '{}': {e}", setup.cabinet.name)))?;
    let bus = make_transport(setup)?;
    let clock = if lockstep {
        Clock::Lockstep {
            startup_timeout: Duration::from_secs_f64(setup.plant.startup_timeout_s),
            peer_timeout: Duration::from_secs_f64(setup.plant.peer_timeout_s),
            wait: arm_interfaces::LoopWait::default(),
            end_ns: setup.end_ns,
        }
    } else {
        Clock::Realtime { spin_ns: 0 }
    };
    let cfg = ShellConfig {
        name: "bridge",
        role: ProcessRole::Bridge,
        clock,
        auto_enable: setup.auto_enable,
    };
    // Ports first: once the bus is in OP, outputs must flow every cycle or the drives'
    // watchdogs (a few cycles) take them out of OP.
    let ports = shell::open(&setup.domain, &cfg)?;
    let (mut line, info) = DriveLine::open(bus, &setup.cabinet)?;
    if setup.emulate {
        line.set_simulated(true);
    }
    tracing::info!(
        axes = info.n_axes,
        "every drive's rated torque (0x6076), max torque (0x6072) and mode (0x6060) read back as the cabinet file says"
    );
    tracing::info!(
        domain = setup.domain.name(),
        cabinet = %setup.cabinet.name,
        axes = n,
        cycle_s = setup.cabinet.cycle_time_s,
        robot = %setup.robot.name,
        mode = setup.mode.name(),
        emulated = setup.emulate,
        "bridge running (disabled until an enable request)"
    );
    let shutdown = if lockstep {
        // The enabling sequence bounds the cycles before torque (its timeout), plus a margin.
        let max_hidden = (setup.cabinet.enable.timeout_s / setup.cabinet.cycle_time_s).ceil();
        let timed = SimulatedClock::new(line, settings.period_ns, max_hidden as u64 + 10);
        let mut core = shell::run(ports, LoopCore::new(timed, settings), &cfg, stop);
        core.hardware_mut().inner_mut().transport_mut().shutdown()
    } else {
        let mut core = shell::run(ports, LoopCore::new(line, settings), &cfg, stop);
        core.hardware_mut().transport_mut().shutdown()
    };
    if let Err(e) = shutdown {
        tracing::warn!("{e}");
    }
    Ok(())
}
