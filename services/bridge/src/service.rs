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
//! The bridge is the clock master at the bus cycle (realtime only: there is no lockstep on a
//! real cabinet). Each cycle: operator requests and new commands are drained (through the
//! loop core's gate), the outputs computed, the process image exchanged, the feedback checked
//! and the `JointState` published (with its event notification), stamped with
//! `CLOCK_MONOTONIC`. It starts DISABLED and enables on an `OperatorRequest::Enable` (or
//! `--auto-enable`), exactly as the simulator does: both run [`arm_loop::LoopCore`].
//!
//! After start-up nothing on the loop allocates; it logs only on transitions (faults, enable).

use crate::cabinet::{Cabinet, TransportKind};
use crate::drives::{loop_settings, DriveLine};
use crate::emulated::{EmulatedBus, PlantMechanics};
use crate::transport::{Transport, TransportOpenError};
use arm_interfaces::{Domain, ProcessRole};
use arm_loop::shell::{self, Clock, PortError, ShellConfig};
use arm_loop::LoopCore;
use arm_model::Robot;
use arm_plant::service::{domain_arg, ArmSetup, PlantRunError};
use arm_runtime::StopFlag;
use std::path::PathBuf;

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
        Ok(BridgeSetup {
            domain,
            cabinet,
            cabinet_path: args.cabinet.clone(),
            robot: arm.robot,
            plant: arm.config,
            q0: arm.q0,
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

/// Runs the bridge until `stop` is set and the stop sequence finished: opens the ports, then the
/// transport (to OP), runs the shared clock-master shell, then shuts the bus down.
pub fn run(setup: &BridgeSetup, stop: StopFlag) -> Result<(), BridgeRunError> {
    arm_runtime::realtime::apply_from_env();
    let n = setup.cabinet.n();
    let settings = loop_settings(&setup.cabinet, Some(&setup.robot));
    settings
        .validate(n)
        .map_err(|e| BridgeRunError::Robot(format!("cabinet '{}': {e}", setup.cabinet.name)))?;
    let bus = make_transport(setup)?;
    let cfg = ShellConfig {
        name: "bridge",
        role: ProcessRole::Bridge,
        clock: Clock::Realtime { spin_ns: 0 },
        auto_enable: setup.auto_enable,
    };
    // Ports first: once the bus is in OP, outputs must flow every cycle or the drives'
    // watchdogs (a few cycles) take them out of OP.
    let ports = shell::open(&setup.domain, &cfg)?;
    let (line, info) = DriveLine::open(bus, &setup.cabinet)?;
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
    let core = LoopCore::new(line, settings);
    tracing::info!(
        domain = setup.domain.name(),
        cabinet = %setup.cabinet.name,
        axes = n,
        cycle_s = setup.cabinet.cycle_time_s,
        robot = %setup.robot.name,
        "bridge running (disabled until an enable request)"
    );
    let mut core = shell::run(ports, core, &cfg, stop);
    if let Err(e) = core.hardware_mut().transport_mut().shutdown() {
        tracing::warn!("{e}");
    }
    Ok(())
}
