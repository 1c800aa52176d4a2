//! The `arm-planner` process: the imperative shell around [`crate::plan()`] and [`Monitor`].
//!
//! Stages:
//! 1. Inputs: the scenario's planner keys and the task file, validated and (unless the plan
//!    starts from the measured state) planned before any IPC: a bad task exits
//!    [`exit::BAD_INPUT`] with the error and publishes nothing.
//! 2. Waits for the newest [`JointState`] (history 1: the plant's state 0 arrives even if it
//!    was published before the planner started) that can follow a trajectory — any state in
//!    lockstep, an enabled one in realtime — for at most `state_timeout_s`. A state with a
//!    latched fault ends the wait at once: [`exit::FAILED`], nothing published.
//! 3. Publishes the [`Trajectory`] with `start_ns = state.stamp_ns + lead_s` and notifies the
//!    trajectory event.
//! 4. Tracks: each state goes to the [`Monitor`]; its reports are published on the planner-
//!    status channel at `status_hz` (plant time), the last one with the verdict (not reached,
//!    [`crate::monitor::FAULT_LINGER_S`] after a state with a latched fault). Exit
//!    [`exit::OK`] when reached, [`exit::FAILED`] when not, [`exit::PEER_LOST`] if the state
//!    stops for `stale_after_s` (`state_timeout_s` until the first state after the planned-on
//!    one: in lockstep the controller must first take the trajectory and answer). SIGINT/SIGTERM
//!    end it with [`exit::OK`].
//!
//! The planner polls the joint state (every 1 ms before the first state, every 5 ms after) and
//! drains the whole batch each time, so in lockstep it reads hundreds of states per wake-up
//! and never adds a notification to the plant's tick.

use crate::config::{PlannerSettings, ScenarioReadError};
use crate::{plan, plan_from, Monitor, Plan, PlanError, Task};
use arm_interfaces::clock::{monotonic_ns, s_to_ns};
use arm_interfaces::{
    services, Diagnostics, Domain, JointState, ProcessRole, StatusBits, Trajectory,
};
use arm_model::FileLoadError;
use arm_model::JointVector;
use arm_runtime::{exit, DiagnosticsReporter, StopFlag};
use iceoryx2::port::update_connections::UpdateConnections;
use std::path::PathBuf;
use std::time::Duration;
use tracing::{error, info, warn};

/// Command line of `arm-planner`.
#[derive(Debug, Clone, clap::Parser)]
#[command(
    name = "arm-planner",
    version,
    about = "rbf-arm planner: task → trajectory, then the verdict"
)]
pub struct Args {
    /// Domain (system name) to join.
    #[arg(long, default_value = arm_interfaces::domain::DEFAULT_DOMAIN)]
    pub domain: String,
    /// Scenario file: reads `task`, `robot`, `settle_s` and `[planner]`.
    #[arg(long)]
    pub scenario: Option<PathBuf>,
    /// Task file (overrides the scenario's `task`).
    #[arg(long)]
    pub task: Option<PathBuf>,
}

/// Poll period before the first state (how late the plan can follow it).
const STARTUP_POLL: Duration = Duration::from_millis(1);
/// Poll period while tracking: ~200 wake-ups per second. The planner does not listen to the
/// joint-state event: a listener costs the plant one more notification per tick on the loop's
/// critical path, and the lossless subscriber buffer holds every state between two polls.
const PACING: Duration = Duration::from_millis(5);

/// Why the planner stopped without a verdict. [`PlannerRunError::exit_code`] maps each to the
/// table in [`arm_runtime::exit`].
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PlannerRunError {
    /// The scenario file or its `[planner]` table was refused.
    #[error(transparent)]
    Scenario(#[from] ScenarioReadError),
    /// The task (or the scenario's robot) file was refused.
    #[error(transparent)]
    File(#[from] FileLoadError),
    /// Neither `--task` nor a scenario `task`.
    #[error("no task: give --task FILE or a scenario with a 'task' key")]
    NoTask,
    /// The scenario's robot and the task's robot, or the joint state, disagree on the joints.
    #[error("{what} has {n} joints, task robot '{robot}' has {task}")]
    JointMismatch {
        /// The other side, e.g. `scenario robot 'paper6'` or `the joint state`.
        what: String,
        /// Its joint count.
        n: usize,
        /// The task's robot.
        robot: String,
        /// The task robot's joint count.
        task: usize,
    },
    /// The task cannot be planned.
    #[error("{origin}: {source}")]
    Plan {
        /// The task file.
        origin: String,
        /// Why.
        source: PlanError,
    },
    /// `--domain` is not a valid domain name.
    #[error(transparent)]
    Domain(#[from] arm_interfaces::DomainError),
    /// A node, service or port could not be created.
    #[error("{what}: {source}")]
    Ipc {
        /// What was being opened.
        what: &'static str,
        /// iceoryx2's error.
        #[source]
        source: Box<dyn std::error::Error + Send + Sync + 'static>,
    },
    /// No joint state arrived in time, or it stopped while tracking.
    #[error("{0}")]
    PeerLost(String),
}

impl PlannerRunError {
    /// The process exit code ([`arm_runtime::exit`]).
    pub fn exit_code(&self) -> u8 {
        match self {
            PlannerRunError::Ipc { .. } => exit::IPC,
            PlannerRunError::PeerLost(_) => exit::PEER_LOST,
            _ => exit::BAD_INPUT,
        }
    }
}

/// Runs the planner until its verdict, a failure or a stop request; returns the exit code.
pub fn run(args: &Args, stop: &StopFlag) -> u8 {
    match run_inner(args, stop) {
        Ok(code) => code,
        Err(e) => {
            error!("{e}");
            e.exit_code()
        }
    }
}

fn ipc<E: std::error::Error + Send + Sync + 'static>(
    what: &'static str,
) -> impl FnOnce(E) -> PlannerRunError {
    move |e| PlannerRunError::Ipc {
        what,
        source: Box::new(e),
    }
}

fn run_inner(args: &Args, stop: &StopFlag) -> Result<u8, PlannerRunError> {
    // Stage 1: inputs.
    let settings = match &args.scenario {
        Some(p) => PlannerSettings::from_scenario(p)?,
        None => PlannerSettings::default(),
    };
    let cfg = settings.planner;
    let task_path = args
        .task
        .clone()
        .or(settings.task.clone())
        .ok_or(PlannerRunError::NoTask)?;
    let task = Task::load(&task_path)?;
    let mismatch = |what: String, n: usize| PlannerRunError::JointMismatch {
        what,
        n,
        robot: task.robot.name.clone(),
        task: task.robot.n(),
    };
    if let Some(r) = &settings.robot {
        let truth = r.load()?;
        if truth.n() != task.robot.n() {
            return Err(mismatch(
                format!("scenario robot '{}'", truth.name),
                truth.n(),
            ));
        }
    }
    let plan_err = |source| PlannerRunError::Plan {
        origin: task.origin.clone(),
        source,
    };
    let early: Option<Plan> = if cfg.prepend_from_state {
        None
    } else {
        Some(plan(&task).map_err(plan_err)?)
    };
    if let Some(p) = &early {
        info!("{}: planned\n{}", task.origin, p.report);
    }

    // Stage 2: IPC and the first state.
    let domain = Domain::new(&args.domain)?;
    let node = domain.node("planner").map_err(ipc("planner node"))?;
    let state_svc = services::joint_state(&node).map_err(ipc("joint-state service"))?;
    let state_sub = state_svc
        .subscriber_builder()
        .buffer_size(services::LOSSLESS_BUFFER)
        .create()
        .map_err(ipc("joint-state subscriber"))?;
    let traj_pub = services::trajectory(&node)
        .map_err(ipc("trajectory service"))?
        .publisher_builder()
        .create()
        .map_err(ipc("trajectory publisher (is another planner running?)"))?;
    let traj_notifier = services::event(&node, services::TRAJECTORY)
        .map_err(ipc("trajectory event"))?
        .notifier_builder()
        .default_event_id(services::EVENT_NEW_SAMPLE)
        .create()
        .map_err(ipc("trajectory notifier"))?;
    let status_pub = services::planner_status(&node)
        .map_err(ipc("planner-status service"))?
        .publisher_builder()
        .create()
        .map_err(ipc("planner-status publisher"))?;
    let status_notifier = services::event(&node, services::PLANNER_STATUS)
        .map_err(ipc("planner-status event"))?
        .notifier_builder()
        .default_event_id(services::EVENT_NEW_SAMPLE)
        .create()
        .map_err(ipc("planner-status notifier"))?;
    let mut diag = DiagnosticsReporter::new(
        &node,
        Diagnostics::new(ProcessRole::Planner, "planner"),
        1_000_000_000,
    )
    .map_err(ipc("diagnostics publisher"))?;

    info!(
        "waiting for the joint state on domain '{}' (at most {} s)",
        domain.name(),
        cfg.state_timeout_s
    );
    let deadline = monotonic_ns() + s_to_ns(cfg.state_timeout_s);
    let mut waiting_logged = false;
    let state = loop {
        if stop.is_set() {
            info!("stop requested before the first joint state");
            return Ok(exit::OK);
        }
        let mut latest: Option<JointState> = None;
        while let Ok(Some(s)) = state_sub.receive() {
            latest = Some(*s.payload());
        }
        // A trajectory starts once the arm can follow it: in lockstep time stands still until
        // the loop runs, so any state will do; in realtime the first enabled one (a cabinet's
        // enabling sequence, brake release and torque ramp take a good part of a second).
        if let Some(s) = latest {
            let bits = s.status_bits();
            if bits.has(StatusBits::LOCKSTEP) || bits.has(StatusBits::ENABLED) {
                break s;
            }
            // A fault latched before the start (the loop stalled, an e-stop): it stays until
            // an operator reset, so there is nothing to wait for and nothing will be tracked.
            if bits.has(StatusBits::FAULT) {
                let fault = s.fault().map_or("unknown", |f| f.name());
                warn!(
                    "verdict: NOT reached: the loop latched fault '{fault}' at state {} before \
                     the trajectory started; nothing was published",
                    s.seq
                );
                return Ok(exit::FAILED);
            }
            if !waiting_logged {
                info!("waiting for the loop to be enabled before starting the trajectory");
                waiting_logged = true;
            }
        }
        let now = monotonic_ns();
        if now >= deadline {
            return Err(PlannerRunError::PeerLost(format!(
                "no joint state on domain '{}' within {} s: is the plant or bridge running?",
                domain.name(),
                cfg.state_timeout_s
            )));
        }
        std::thread::sleep(Duration::from_nanos(deadline - now).min(STARTUP_POLL));
    };
    if state.n() != task.robot.n() {
        return Err(mismatch("the joint state".into(), state.n()));
    }

    // Stage 3: plan (from the state if asked) and publish.
    let mut p = match early {
        Some(p) => p,
        None => {
            let mut q = JointVector::zeros();
            for j in 0..state.n() {
                q[j] = state.q[j];
            }
            let p = plan_from(&task, &q).map_err(plan_err)?;
            info!(
                "{}: planned from the measured state\n{}",
                task.origin, p.report
            );
            p
        }
    };
    p.trajectory.id = 1;
    p.trajectory.start_ns = state.stamp_ns + s_to_ns(cfg.lead_s);
    publish_trajectory(&traj_pub, &p.trajectory)?;
    let _ = traj_notifier.notify();
    info!(
        "trajectory {} published: {} segments, {:.3} s, start at {:.6} s (state {} + lead {} s)",
        p.trajectory.id,
        p.trajectory.n_segments,
        p.trajectory.duration_s(),
        p.trajectory.start_ns as f64 * 1e-9,
        state.seq,
        cfg.lead_s
    );

    // Stage 4: track until the verdict.
    let mut monitor = Monitor::new(task.robot.clone(), p.trajectory, cfg, settings.settle_s);
    let publish_status = |s: &arm_interfaces::PlannerStatus| {
        let _ = status_pub.send_copy(*s);
        let _ = status_notifier.notify();
    };
    // Until the loop moves on from the planned-on state (lockstep: the controller first has to
    // take the trajectory and answer), the start-up timeout applies, then `stale_after_s`.
    let stale_ns = s_to_ns(cfg.stale_after_s);
    let startup_ns = s_to_ns(cfg.state_timeout_s);
    let first_seq = state.seq;
    let mut moving = false;
    let mut pending = Some(state);
    let mut last_state_wall = monotonic_ns();
    // States that never reached this subscriber (it fell a whole buffer behind): the verdict
    // and the reports then rest on fewer states than the loop ran.
    let mut missed: u64 = 0;
    let mut last_seq = state.seq;
    loop {
        if stop.is_set() {
            info!("stop requested while tracking");
            return Ok(exit::OK);
        }
        let mut got = false;
        let mut next = pending.take();
        loop {
            let s = match next.take() {
                Some(s) => s,
                None => match state_sub.receive() {
                    Ok(Some(sample)) => *sample.payload(),
                    _ => break,
                },
            };
            got = true;
            moving |= s.seq != first_seq;
            missed += s.seq.saturating_sub(last_seq + 1);
            last_seq = last_seq.max(s.seq);
            diag.report.cycles += 1;
            let obs = monitor.observe(&s);
            if let Some(report) = obs.report {
                publish_status(&report);
            }
            if obs.done {
                let st = monitor.status();
                let reached = st.phase() == Some(arm_interfaces::PlannerPhase::Reached);
                if missed > 0 {
                    warn!(
                        "{missed} joint states never reached the planner (it fell {} states \
                         behind): its reports and verdict rest on the others",
                        services::LOSSLESS_BUFFER
                    );
                }
                let cause = match monitor.fault_at_ns() {
                    Some(at) => format!(
                        ", the loop latched fault '{}' at {:.3} s and stopped the arm",
                        s.fault().map_or("unknown", |f| f.name()),
                        at as f64 * 1e-9
                    ),
                    None => String::new(),
                };
                let msg = format!(
                    "verdict at {:.3} s: {}{cause} (end-effector error {:.3} mm, tolerance {} mm; largest joint error now {:.5} rad, tolerance {} rad)",
                    st.stamp_ns as f64 * 1e-9,
                    st.phase().map(|p| p.name()).unwrap_or("?"),
                    st.ee_error_m * 1e3,
                    cfg.tolerance_mm,
                    st.joint_error.iter().fold(0.0f64, |m, e| m.max(e.abs())),
                    cfg.joint_tolerance_rad
                );
                return if reached {
                    info!("{msg}");
                    Ok(exit::OK)
                } else {
                    warn!("{msg}");
                    Ok(exit::FAILED)
                };
            }
        }
        let now = monotonic_ns();
        if got {
            last_state_wall = now;
        } else if now - last_state_wall > if moving { stale_ns } else { startup_ns } {
            let report = monitor.fail();
            publish_status(&report);
            return Err(PlannerRunError::PeerLost(format!(
                "joint state silent for more than {} s while tracking: verdict failed",
                if moving {
                    cfg.stale_after_s
                } else {
                    cfg.state_timeout_s
                }
            )));
        }
        // History 1 reaches a subscriber that connected after the send (a late controller,
        // the recorder, `arm`) only when the publisher refreshes its connections.
        let _ = traj_pub.update_connections();
        let _ = status_pub.update_connections();
        if diag.due() {
            diag.report.set_counter(0, "missed_states", missed);
            diag.publish();
        }
        std::thread::sleep(PACING);
    }
}

fn publish_trajectory<S: iceoryx2::service::Service>(
    publisher: &iceoryx2::port::publisher::Publisher<S, Trajectory, ()>,
    trajectory: &Trajectory,
) -> Result<(), PlannerRunError> {
    let sample = publisher.loan_uninit().map_err(ipc("trajectory loan"))?;
    sample
        .write_payload(*trajectory)
        .send()
        .map_err(ipc("trajectory send"))?;
    Ok(())
}
