//! # arm-ecat-emu: a cabinet's drives as their own process, on a real wire
//!
//! The EtherCAT SubDevice emulator ([`arm_ecat_emu`]) with the bridge's CiA 402 drive model
//! behind every SubDevice ([`arm_bridge::transport::ethercat::EmulatedDrive`], the same code the
//! in-process emulator runs) and the scenario's true arm behind the drives
//! ([`arm_bridge::emulated::PlantMechanics`]), served on a network interface through an
//! `AF_PACKET` raw socket (root, or CAP_NET_RAW). On one end of a veth pair it is the cabinet the
//! bridge's ethercrab MainDevice reaches on the other end, so the bridge's death is seen from
//! the drives' side: when frames stop, each ESC's SyncManager watchdog (set by the MainDevice to
//! `drive_watchdog_cycles` cycles) takes it out of OP and each drive's reaction on connection
//! loss (0x6007) switches its power stage off, torque to zero, brake on — on wall-clock time.
//!
//! What the drives see is written to a drive-side event log ([`events`]), time-stamped with
//! `CLOCK_MONOTONIC` as it happens ([`watch`]).
//!
//! Stages: [`Args`] → [`EmuSetup::load`] (cabinet and scenario read and validated) → [`run`]
//! (socket opened, frames answered until SIGINT/SIGTERM).

#![warn(missing_docs)]

pub mod events;
pub mod watch;

use arm_bridge::cabinet::Cabinet;
use arm_bridge::emulated::PlantMechanics;
use arm_bridge::transport::ethercat::{emulated_arm, emulated_subdevices, EthercatConfig};
use arm_ecat_emu::runner::{self, RawSocketOpenError};
use arm_ecat_emu::EmulatedSegment;
use arm_interfaces::clock::monotonic_ns;
use arm_runtime::StopFlag;
use events::{Event, EventLog, EventLogError};
use std::path::PathBuf;
use std::sync::{mpsc, Arc};
use std::time::Duration;
use watch::{Observer, Watched};

/// How often the main thread writes the events the emulator thread reported.
const FLUSH_INTERVAL: Duration = Duration::from_millis(5);

/// The command line of `arm-ecat-emu`.
#[derive(Debug, Clone, clap::Parser)]
#[command(
    name = "arm-ecat-emu",
    version,
    about = "rbf-arm EtherCAT SubDevice emulator: a cabinet's CiA 402 drives on a raw socket"
)]
pub struct Args {
    /// The network interface to serve (the far end of the MainDevice's cable, e.g. the peer
    /// of a veth pair). Needs root or CAP_NET_RAW.
    #[arg(long)]
    pub interface: String,
    /// The EtherCAT cabinet file whose drives are emulated (its `[[axis]]` and `[watchdog]`;
    /// its `transport.interface` is the MainDevice's and is not used here).
    #[arg(long)]
    pub cabinet: PathBuf,
    /// The scenario whose true arm is behind the drives (`robot`, `[plant]`, and the initial
    /// position resolved as `arm launch` does: the task's first node plus the offset).
    #[arg(long)]
    pub scenario: PathBuf,
    /// The drive-side event log, JSON lines (created or truncated).
    #[arg(long)]
    pub events: PathBuf,
    /// Run the emulator's threads at this SCHED_FIFO priority (1..=99; needs root or
    /// CAP_SYS_NICE, else a warning): drives answer in hardware whatever the host's load, so
    /// on a shared host the emulator should not wait behind the MainDevice's real-time threads.
    #[arg(long, value_parser = clap::value_parser!(i32).range(1..=99))]
    pub fifo_priority: Option<i32>,
}

/// Why the emulator could not start or stopped with an error.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum EmuRunError {
    /// The cabinet file is unreadable or invalid.
    #[error("{0}")]
    Cabinet(#[from] arm_model::FileLoadError),
    /// The cabinet is not an EtherCAT cabinet, or its EtherCAT settings are invalid.
    #[error("{0}")]
    Ethercat(#[from] arm_bridge::transport::ethercat::EthercatConfigError),
    /// The scenario is unreadable or invalid.
    #[error("scenario {path}: {reason}")]
    Scenario {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// The arm behind the drives does not match the cabinet, or cannot be built.
    #[error("emulated arm: {0}")]
    Arm(String),
    /// The raw socket could not be opened.
    #[error(transparent)]
    Socket(#[from] RawSocketOpenError),
    /// The event log could not be written.
    #[error(transparent)]
    EventLog(#[from] EventLogError),
}

impl arm_runtime::process::ProcessError for EmuRunError {
    fn process_exit_code(&self) -> u8 {
        match self {
            EmuRunError::Socket(_) => arm_runtime::exit::ENVIRONMENT,
            EmuRunError::EventLog(_) => arm_runtime::exit::FAILED,
            _ => arm_runtime::exit::BAD_INPUT,
        }
    }
}

/// Everything the emulator needs, validated, before anything is opened.
pub struct EmuSetup {
    /// The interface served.
    pub interface: String,
    /// The cabinet whose drives are emulated.
    pub cabinet: Cabinet,
    /// Its EtherCAT settings (validated).
    pub ethercat: EthercatConfig,
    /// The true robot behind the drives.
    pub robot: arm_model::Robot,
    /// The scenario's `[plant]`.
    pub plant: arm_plant::PlantConfig,
    /// The arm's initial position, rad.
    pub q0: arm_model::JointVector,
    /// The event log.
    pub events: PathBuf,
    /// SCHED_FIFO priority of the emulator's threads.
    pub fifo_priority: Option<i32>,
}

impl EmuSetup {
    /// Reads and validates the cabinet (an EtherCAT one) and the scenario.
    pub fn load(args: &Args) -> Result<EmuSetup, EmuRunError> {
        let cabinet = Cabinet::load(&args.cabinet)?;
        let ethercat = EthercatConfig::from_cabinet(&cabinet, &args.cabinet.display().to_string())?;
        let bad = |reason: String| EmuRunError::Scenario {
            path: args.scenario.clone(),
            reason,
        };
        let scenario =
            arm_scenario::Scenario::load(&args.scenario).map_err(|e| bad(e.to_string()))?;
        let v = scenario.validate().map_err(|e| bad(e.to_string()))?;
        if v.robot.n() != cabinet.n() {
            return Err(EmuRunError::Arm(format!(
                "robot '{}' has {} joints, cabinet '{}' has {} axes",
                v.robot.name,
                v.robot.n(),
                cabinet.name,
                cabinet.n()
            )));
        }
        Ok(EmuSetup {
            interface: args.interface.clone(),
            cabinet,
            ethercat,
            robot: v.robot,
            plant: scenario.plant,
            q0: v.q0,
            events: args.events.clone(),
            fifo_priority: args.fifo_priority,
        })
    }
}

/// Serves the cabinet's drives on the interface until `stop` is set, writing the event log.
pub fn run(setup: &EmuSetup, stop: StopFlag) -> Result<(), EmuRunError> {
    let n = setup.ethercat.expected_subdevices;
    let cycle_s = setup.cabinet.cycle_time_s;
    let mech = PlantMechanics::new(&setup.robot, &setup.plant, setup.q0)
        .map_err(|e| EmuRunError::Arm(e.to_string()))?;
    let arm = emulated_arm(&setup.cabinet, Box::new(mech));
    let (tx, rx) = mpsc::channel();
    let observer = Arc::new(Observer::new(Arc::clone(&arm), n, cycle_s, tx));
    let segment = EmulatedSegment::new(
        emulated_subdevices(&arm, n)
            .into_iter()
            .enumerate()
            .map(|(k, (esc, drive))| (esc, Watched::new(k, drive, Arc::clone(&observer)))),
    );
    let mut log = EventLog::create(&setup.events)?;
    if let Some(p) = setup.fifo_priority {
        // The emulator thread started below inherits it.
        let rt = arm_runtime::realtime::RtSettings {
            fifo_priority: Some(p),
            ..Default::default()
        };
        for w in arm_runtime::realtime::apply_to_current_thread(&rt) {
            tracing::warn!("arm-ecat-emu: {w}");
        }
    }
    let emulator = runner::spawn_raw_socket(segment, &setup.interface)?;
    let listening = Event::Listening {
        interface: setup.interface.clone(),
        drives: n,
        cycle_s,
        drive_watchdog_cycles: setup.cabinet.watchdog.drive_watchdog_cycles,
        mono_ns: monotonic_ns(),
    };
    log.write([&listening])?;
    tracing::info!(
        interface = %setup.interface,
        drives = n,
        cabinet = %setup.cabinet.name,
        events = %setup.events.display(),
        "emulated EtherCAT drives listening"
    );
    let mut batch = Vec::new();
    while !stop.is_set() {
        std::thread::sleep(FLUSH_INTERVAL);
        batch.extend(rx.try_iter());
        for e in &batch {
            trace(e);
        }
        log.write(&batch)?;
        batch.clear();
    }
    let (frames, watchdog_expiries, al_status_codes) = emulator.with_segment(|s| {
        (
            s.frames_processed(),
            s.escs()
                .iter()
                .map(|e| e.stats().watchdog_expiries)
                .collect(),
            s.escs().iter().map(|e| e.al_status_code()).collect(),
        )
    });
    emulator.stop();
    batch.extend(rx.try_iter());
    batch.push(Event::Stopped {
        frames,
        watchdog_expiries,
        al_status_codes,
        mono_ns: monotonic_ns(),
    });
    log.write(&batch)?;
    tracing::info!(frames, "emulated EtherCAT drives stopped");
    Ok(())
}

/// The operator's view of an event on stderr (transitions only; never per cycle).
fn trace(e: &Event) {
    match e {
        Event::AlState {
            drive,
            from,
            to,
            error,
            ..
        } => tracing::info!(drive, %from, %to, error, "AL state"),
        Event::TorqueOff {
            drive,
            since_outputs_s,
            state,
            error_code,
            ..
        } => tracing::warn!(
            drive,
            since_last_outputs_ms = since_outputs_s * 1e3,
            %state,
            error_code = format_args!("{error_code:#06x}"),
            "torque zero, brake engaged"
        ),
        Event::Cia402 { drive, state, .. } => tracing::debug!(drive, %state, "CiA 402 state"),
        Event::Listening { .. } | Event::Stopped { .. } => {}
    }
}
