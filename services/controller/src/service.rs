//! The `arm-controller` process: iceoryx2 ports, the stale-state watchdog and diagnostics around
//! a [`Controller`].
//!
//! Each cycle: wait for the next joint state ([`LoopWait`]: in lockstep, `adaptive` polls the
//! subscriber for 50 µs after each command before it blocks on the event; `event` blocks at
//! once, `spin` only polls and opens no listener), take the newest [`JointState`], sample the
//! trajectory at the state's stamp, compute and saturate, publish a [`JointCommand`] echoing
//! the state's `seq` and stamps, notify the joint-command event unless the plant is still
//! polling for it ([`arm_interfaces::wait`]); only then run the law's learning step and take
//! a newer [`Trajectory`] if one arrived (invalid ones are ignored with a warning), so that
//! neither delays the answer. Without a trajectory or a state to answer, a trajectory is
//! looked for at once.
//!
//! - Before a trajectory: hold the first measured position. After it ends: hold its last
//!   point (the trajectory samples at rest there).
//! - Lockstep (state has [`StatusBits::LOCKSTEP`]): no answer until a valid trajectory is held;
//!   the waiting state is answered as soon as one arrives.
//! - No state for `stale_after_ms` (wall clock): stop commanding (count a stale episode);
//!   the plant or bridge holds on its own watchdog.
//! - The plant holds or faults: keep answering, apply `rbf.on_fault` to Ŵ.
//! - A non-finite torque: send nothing, count a fault.
//! - Diagnostics once a second (counters `commands`, `rejected_traj`, `stale`, `law`, then the
//!   controller's own limiter activity, see [`set_limiter_counters`]); SIGINT/SIGTERM (the
//!   [`StopFlag`]) end the loop cleanly.
//! - With `delay_cycles` > 0 the trajectory is sampled d cycles after the state's stamp
//!   ([`Controller::setpoint_stamp_ns`]).
//! - Live tuning (`arm set`, `arm switch`): after the cycle's command and learning step, the
//!   tuning server is looked at and a due request decided ([`crate::live`]); the command
//!   path never waits for it.

use crate::config::ControllerConfig;
use crate::controller::{Controller, MeasuredState};
use arm_interfaces::{
    clock::monotonic_ns, services, wait, ControlLaw, Diagnostics, Domain, FaultCode, JointCommand,
    JointState, LoopWait, ProcessRole, Setpoint, StatusBits, Trajectory, MAX_JOINTS,
};
use arm_model::Robot;
use arm_runtime::scenario_file::{RobotSpec, ScenarioFile, DEFAULT_RATE_HZ, DEFAULT_ROBOT};
use arm_runtime::{CycleStats, DiagnosticsReporter, StopFlag};
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::ipc;
use std::path::PathBuf;
use std::time::Duration;

/// What the process was asked to do (the parsed command line).
#[derive(Debug, Clone, PartialEq)]
pub struct ServiceArgs {
    /// The domain (iceoryx2 prefix and root).
    pub domain: String,
    /// The scenario file; its `robot`, `rate_hz` and `[controller]` are read.
    pub scenario: Option<PathBuf>,
    /// The robot when no scenario is given (built-in name or file).
    pub robot: String,
    /// Overrides `[controller] law`.
    pub law: Option<ControlLaw>,
    /// `key=value` overrides of `[controller]`, applied in order.
    pub set: Vec<(String, String)>,
    /// How to wait for the next state ([`LoopWait`]; adaptive polling applies in lockstep).
    pub wait: LoopWait,
}

impl Default for ServiceArgs {
    fn default() -> Self {
        ServiceArgs {
            domain: arm_interfaces::domain::DEFAULT_DOMAIN.to_string(),
            scenario: None,
            robot: DEFAULT_ROBOT.to_string(),
            law: None,
            set: Vec::new(),
            wait: LoopWait::default(),
        }
    }
}

/// Why the process could not start or stopped with an error.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ControllerRunError {
    /// The scenario or the robot file could not be loaded (or `[controller]` has an unknown
    /// key or a wrong type).
    #[error(transparent)]
    File(#[from] arm_model::FileLoadError),
    /// The controller configuration is invalid.
    #[error(transparent)]
    Config(#[from] crate::config::ControllerConfigError),
    /// The controller could not be built.
    #[error(transparent)]
    Create(#[from] crate::controller::ControllerCreateError),
    /// The domain or a node could not be created.
    #[error(transparent)]
    Domain(#[from] arm_interfaces::DomainError),
    /// A service or port could not be opened.
    #[error(transparent)]
    Ipc(#[from] services::ServiceOpenError),
    /// The profile requires real-time settings the machine refused (`rt.required`).
    #[error(transparent)]
    Realtime(#[from] arm_runtime::realtime::RtRequiredError),
    /// The supervisor said it hands a launch key, and none could be read.
    #[error(transparent)]
    Key(#[from] arm_interfaces::LaunchKeyError),
}

impl ControllerRunError {
    /// The process exit code for this error (`arm_runtime::exit`).
    pub fn exit_code(&self) -> u8 {
        match self {
            ControllerRunError::Domain(_)
            | ControllerRunError::Ipc(_)
            | ControllerRunError::Realtime(_) => arm_runtime::exit::IPC,
            _ => arm_runtime::exit::BAD_INPUT,
        }
    }
}

/// The parts of a scenario file the controller reads.
#[derive(Debug, Clone, PartialEq)]
pub struct ControllerSetup {
    /// The true robot (the nominal model is derived from it).
    pub robot: Robot,
    /// Control rate, Hz.
    pub rate_hz: f64,
    /// The validated `[controller]` table with overrides applied.
    pub config: ControllerConfig,
}

/// Reads `robot`, `rate_hz` and `[controller]` from the scenario (see
/// [`arm_runtime::ScenarioFile`]), applies `--law` and `--set`, validates. The scenario's
/// `robot`, if written, wins over `--robot`.
pub fn setup(args: &ServiceArgs) -> Result<ControllerSetup, ControllerRunError> {
    let mut robot = RobotSpec::from_arg(&args.robot);
    let mut rate_hz = DEFAULT_RATE_HZ;
    let mut config = ControllerConfig::default();
    if let Some(path) = &args.scenario {
        let file = ScenarioFile::load(path)?;
        if file.robot_written {
            robot = file.robot.clone();
        }
        rate_hz = file.rate_hz;
        config = file.section("controller")?;
    }
    if let Some(law) = args.law {
        config.law = law;
    }
    for (k, v) in &args.set {
        config.set(k, v)?;
    }
    config.validate()?;
    let robot = robot.load()?;
    Ok(ControllerSetup {
        robot,
        rate_hz,
        config,
    })
}

/// Counters of one run, for diagnostics and tests.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RunCounters {
    /// Commands published.
    pub commands: u64,
    /// States not answered because of a non-finite torque or input.
    pub faults: u64,
    /// Trajectories refused as invalid.
    pub rejected_trajectories: u64,
    /// Times state went silent for longer than `stale_after_ms`.
    pub stale_episodes: u64,
    /// Cycles whose compute time exceeded the control period.
    pub overruns: u64,
    /// Live-tuning requests decided (applied or refused).
    pub tuning_decided: u64,
}

/// Runs the controller process until `stop` is set. Returns the counters of the run.
pub fn run(args: &ServiceArgs, stop: &StopFlag) -> Result<RunCounters, ControllerRunError> {
    let setup = setup(args)?;
    // Commands are signed with the launch's key: the loop closer obeys no other process.
    let key = arm_interfaces::LaunchKey::from_launch()?;
    // This thread runs the cycle: it alone takes the profile's priority and CPUs.
    arm_runtime::realtime::apply_cycle_thread_from_env("controller")?;
    let domain = Domain::new(&args.domain)?;
    domain.cleanup_dead_nodes();
    let node = domain.node("controller")?;
    let open_err = |service: &'static str| {
        move |e: &dyn std::fmt::Debug| services::ServiceOpenError {
            service,
            reason: format!("{e:?}"),
        }
    };
    let state_sub = services::joint_state(&node)?
        .subscriber_builder()
        .buffer_size(1)
        .create()
        .map_err(|e| open_err(services::JOINT_STATE)(&e))?;
    let traj_sub = services::trajectory(&node)?
        .subscriber_builder()
        .buffer_size(1)
        .create()
        .map_err(|e| open_err(services::TRAJECTORY)(&e))?;
    let cmd_pub = services::joint_command(&node)?
        .publisher_builder()
        .create()
        .map_err(|e| open_err(services::JOINT_COMMAND)(&e))?;
    // Spinning, nothing waits on the state event, and a listener would still cost the plant a
    // notification syscall per state.
    let state_listener = if !args.wait.listens() {
        None
    } else {
        Some(
            services::event(&node, services::JOINT_STATE)?
                .listener_builder()
                .create()
                .map_err(|e| open_err(services::JOINT_STATE)(&e))?,
        )
    };
    let cmd_notifier = services::event(&node, services::JOINT_COMMAND)?
        .notifier_builder()
        .default_event_id(services::EVENT_NEW_SAMPLE)
        .create()
        .map_err(|e| open_err(services::JOINT_COMMAND)(&e))?;
    let mut tuning = crate::live::TuningPort::open(&node, key)?;
    let mut reporter = DiagnosticsReporter::new(
        &node,
        Diagnostics::new(ProcessRole::Controller, "controller"),
        1_000_000_000,
    )?;

    let mut law = setup.config.law;
    let n = setup.robot.n();
    let mut controller = Controller::new(&setup.config, &setup.robot, setup.rate_hz)?;
    let period_s = 1.0 / setup.rate_hz;
    let period_ns = (1e9 / setup.rate_hz).round() as u64;
    // The setpoint sampled ahead for the next state (`prepare_next`): (its stamp, it).
    let mut next_sp: Option<(u64, Setpoint)> = None;
    let stale_ns = (setup.config.stale_after_ms * 1e6) as u64;
    tracing::info!(
        law = law.name(),
        robot = setup.robot.name.as_str(),
        rate_hz = setup.rate_hz,
        nodes = controller.network().map_or(0, |net| net.nodes()),
        wait = %args.wait,
        "controller ready"
    );

    let mut exec = CycleStats::with_capacity(4096);
    let mut reaction = CycleStats::with_capacity(4096);
    let mut counters = RunCounters::default();
    let mut trajectory: Option<Trajectory> = None;
    let mut hold_q: Option<[f64; MAX_JOINTS]> = None;
    let mut pending: Option<JointState> = None;
    let mut last_answered: Option<u64> = None;
    let mut last_state_wall = monotonic_ns();
    let mut stale = false;
    let mut seq = 0u64;
    let mut cycles = 0u64;
    let mut last_fault = FaultCode::None;
    let mut warned_size = false;
    // Until when the last command said this loop polls for the next state (lockstep).
    let mut spin_until = 0u64;
    let mut poller = wait::Poller::default();

    while !stop.is_set() {
        match &state_listener {
            Some(l) => {
                let ready = || state_sub.has_samples().unwrap_or(true);
                if !poller.poll_until(spin_until, ready) {
                    let _ = l.timed_wait(|_| {}, Duration::from_millis(5));
                }
                spin_until = 0;
            }
            None => {
                // Busy-poll until a state arrives (or a stop, a trajectory, a report is due).
                wait::spin_polls(100_000, || state_sub.has_samples().unwrap_or(true));
            }
        }

        // The newest state, then (only while there is no trajectory or no state to answer:
        // otherwise after the answer, off the critical path) the newest valid trajectory.
        while let Ok(Some(sample)) = state_sub.receive() {
            pending = Some(*sample.payload());
            last_state_wall = monotonic_ns();
            stale = false;
        }
        if (trajectory.is_none() || pending.is_none())
            && take_trajectory(
                &traj_sub,
                &mut controller,
                &mut trajectory,
                &mut counters,
                n,
            )
        {
            next_sp = None;
        }
        let now = monotonic_ns();
        if now.saturating_sub(last_state_wall) > stale_ns && !stale {
            stale = true;
            counters.stale_episodes += 1;
            tracing::warn!(
                "no joint state for {} ms: not commanding",
                setup.config.stale_after_ms
            );
        }

        if let Some(state) = pending {
            if last_answered == Some(state.seq) {
                pending = None;
            } else if state.n() != n {
                if !warned_size {
                    tracing::warn!(
                        state_joints = state.n(),
                        robot_joints = n,
                        "joint state ignored: wrong joint count"
                    );
                    warned_size = true;
                }
                pending = None;
            } else if state.status_bits().has(StatusBits::LOCKSTEP) && trajectory.is_none() {
                // Lockstep: the plant waits for this answer; keep the state until a plan arrives.
            } else {
                pending = None;
                let t0 = monotonic_ns();
                let hold = *hold_q.get_or_insert(state.q);
                // With delay compensation the law acts on the state d cycles ahead, so the
                // setpoint is sampled there too.
                let at = controller.setpoint_stamp_ns(state.stamp_ns);
                let sp = match (&trajectory, next_sp.take()) {
                    (Some(_), Some((stamp, sp))) if stamp == at => sp,
                    (Some(t), _) => t.sample(at),
                    (None, _) => Setpoint::at_rest(&hold),
                };
                controller
                    .set_fault(state.is_holding() || state.status_bits().has(StatusBits::FAULT));
                let measured = MeasuredState::from_joint_state(&state);
                // τ first; the adaptation step runs once the command is on its way.
                match controller.command(&measured, &sp) {
                    Ok(out) => {
                        let compute_ns = monotonic_ns() - t0;
                        let mut cmd = JointCommand::zeroed(n, law);
                        cmd.seq = seq;
                        cmd.state_seq = state.seq;
                        cmd.state_stamp_ns = state.stamp_ns;
                        cmd.state_publish_mono_ns = state.publish_mono_ns;
                        cmd.compute_ns = compute_ns;
                        cmd.tau[..n].copy_from_slice(&out.tau.as_slice()[..n]);
                        cmd.limited = out.limited_joints(n);
                        cmd.publish_mono_ns = monotonic_ns();
                        // Only a lockstep plant answers within the polling window.
                        if state.status_bits().has(StatusBits::LOCKSTEP) {
                            cmd.spin_until_mono_ns =
                                poller.spin_until(args.wait, cmd.publish_mono_ns);
                        }
                        if let Some(k) = &key {
                            k.sign_command(&mut cmd);
                        }
                        if cmd_pub.send_copy(cmd).is_ok() {
                            // A plant still polling for this answer sees it without an event.
                            if wait::must_notify(state.spin_until_mono_ns, monotonic_ns()) {
                                let _ = cmd_notifier.notify();
                            }
                            spin_until = cmd.spin_until_mono_ns;
                            seq += 1;
                            counters.commands += 1;
                        }
                        let t1 = monotonic_ns();
                        controller.learn();
                        // The next state most likely comes a period on: its setpoint, and the
                        // law's work on it, now rather than on the loop's path.
                        if let Some(t) = &trajectory {
                            let next = controller.setpoint_stamp_ns(state.stamp_ns + period_ns);
                            let sp = t.sample(next);
                            controller.prepare_next(&sp);
                            next_sp = Some((next, sp));
                        }
                        let cycle_s = (compute_ns + (monotonic_ns() - t1)) as f64 * 1e-9;
                        exec.record(cycle_s);
                        if cycle_s > period_s {
                            counters.overruns += 1;
                        }
                        reaction.record(
                            cmd.publish_mono_ns.saturating_sub(state.publish_mono_ns) as f64 * 1e-9,
                        );
                    }
                    Err(e) => {
                        if counters.faults == 0 {
                            tracing::error!("{e}: no command sent for state {}", state.seq);
                        }
                        counters.faults += 1;
                        last_fault = FaultCode::NumericalFault;
                    }
                }
                last_answered = Some(state.seq);
                cycles += 1;
                if take_trajectory(
                    &traj_sub,
                    &mut controller,
                    &mut trajectory,
                    &mut counters,
                    n,
                ) {
                    next_sp = None;
                }
                // A cycle boundary, the command sent: the place for a live change.
                if let Some(d) = tuning.after_command(&mut controller, &state, trajectory.as_ref())
                {
                    law = d.law;
                    counters.tuning_decided += 1;
                }
            }
        }

        if reporter.due() {
            let ex = exec.summary();
            let re = reaction.summary();
            reporter.set_timing(None, &ex, &re);
            let r = &mut reporter.report;
            r.cycles = cycles;
            r.overruns = counters.overruns;
            r.faults = counters.faults;
            r.last_fault = last_fault as u32;
            r.set_counter(0, "commands", counters.commands);
            r.set_counter(1, "rejected_traj", counters.rejected_trajectories);
            r.set_counter(2, "stale", counters.stale_episodes);
            r.set_counter(3, "law", law as u64);
            // Times the adaptive wait lost its CPU and blocked for a while (`wait::Poller`).
            r.set_counter(
                LIMITER_COUNTER_SLOT + 2 * MAX_JOINTS,
                "wait_backoffs",
                poller.backoffs,
            );
            set_limiter_counters(r, controller.limiter_counts(), n);
            reporter.publish();
            exec.reset();
            reaction.reset();
        }
    }
    tracing::info!(
        commands = counters.commands,
        faults = counters.faults,
        wait_backoffs = poller.backoffs,
        "controller stopped"
    );
    Ok(counters)
}

/// First counter slot of the per-joint limiter counters.
pub const LIMITER_COUNTER_SLOT: usize = 4;

/// Publishes the controller's own limiter activity per joint: `sat_j1` … in slots 4 … 3+n and
/// `slew_j1` … in slots 11 … 10+n (cycles in which saturation, or the slew limit, changed
/// joint i's torque).
pub fn set_limiter_counters(
    r: &mut Diagnostics,
    counts: &crate::laws::shaping::LimiterCounts,
    n: usize,
) {
    use arm_interfaces::diagnostics::joint_counters::{SATURATED, SLEWED};
    r.set_joint_counters(LIMITER_COUNTER_SLOT, &SATURATED, &counts.saturation[..n]);
    r.set_joint_counters(
        LIMITER_COUNTER_SLOT + MAX_JOINTS,
        &SLEWED,
        &counts.slew[..n],
    );
}

/// Takes the newest valid trajectory waiting on `sub` (preparing the law for it); invalid ones
/// are counted and logged. True if one was taken.
fn take_trajectory(
    sub: &Subscriber<ipc::Service, Trajectory, ()>,
    controller: &mut Controller,
    trajectory: &mut Option<Trajectory>,
    counters: &mut RunCounters,
    n: usize,
) -> bool {
    let mut taken = false;
    while let Ok(Some(sample)) = sub.receive() {
        let t: &Trajectory = sample.payload();
        match t.validate() {
            Ok(()) if t.n() == n => {
                controller.prepare(t);
                *trajectory = Some(*t);
                taken = true;
                tracing::info!(id = t.id, segments = t.n_segments, "trajectory taken");
            }
            Ok(()) => {
                counters.rejected_trajectories += 1;
                tracing::warn!(
                    id = t.id,
                    joints = t.n(),
                    robot_joints = n,
                    "trajectory ignored: wrong joint count"
                );
            }
            Err(e) => {
                counters.rejected_trajectories += 1;
                tracing::warn!(id = t.id, "trajectory ignored: {e}");
            }
        }
    }
    taken
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::laws::shaping::LimiterCounts;

    #[test]
    fn limiter_counters_fill_one_slot_per_joint_for_saturation_and_for_slew() {
        let mut r = Diagnostics::new(ProcessRole::Controller, "controller");
        let mut c = LimiterCounts::default();
        c.saturation[0] = 3;
        c.slew[0] = 2;
        c.slew[5] = 7;
        set_limiter_counters(&mut r, &c, 6);
        let named: Vec<(String, u64)> = r
            .counters()
            .map(|k| (k.name().to_string(), k.value))
            .collect();
        assert_eq!(named.len(), 12);
        assert_eq!(named[0], ("sat_j1".to_string(), 3));
        assert_eq!(named[6], ("slew_j1".to_string(), 2));
        assert_eq!(named[11], ("slew_j6".to_string(), 7));
        assert_eq!(r.counters[LIMITER_COUNTER_SLOT].name(), "sat_j1");
        assert_eq!(
            r.counters[LIMITER_COUNTER_SLOT + MAX_JOINTS].name(),
            "slew_j1"
        );
    }
}
