//! `arm launch sim|hardware`: run a scenario as separate processes and report on it.
//! (Over 600 lines: the stages share one plan, one supervisor and one node; split by stage, each
//! part would take all three as arguments.)
//!
//! A cabinet (`--cabinet FILE`, else the scenario's `cabinet` key) turns `sim` into
//! `sim-cabinet`: the simulator of that cabinet (the bridge with its drives emulated, lockstep by
//! default). The cabinet's actuator description goes to the controller on every cabinet path.
//!
//! Stages: (1) parse the command line; (2) build a [`LaunchPlan`]: load the profile, load the
//! scenario with the command-line overrides, validate everything (scenario, robot, task, cabinet)
//! and write the resolved scenario into a fresh run directory — nothing is started on bad input;
//! (3) [`launch_run`]: clean up dead nodes of the domain, refuse if a live system runs there,
//! start the processes in profile order waiting for each to be ready, supervise (progress,
//! child deaths, Ctrl-C), stop in order; (4) report: metrics, plots and the summary table.

use crate::profile::{expand, Profile};
use crate::supervisor::{describe_status, indent, Supervisor};
use crate::viewer::{add_viewer, is_viewer, ViewArgs, ViewOptions};
use crate::{paths, CliError};
use arm_interfaces::{
    services, ControlLaw, Domain, JointState, LaunchKey, OperatorCommand, OperatorRequest,
    PlannerPhase, PlannerStatus, StatusBits,
};
use arm_runtime::scenario_file::{RobotSpec, ScenarioFile};
use arm_runtime::{exit, StopFlag};
use arm_scenario::Mode;
use std::collections::BTreeMap;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Arguments of `arm launch`.
#[derive(Debug, Clone, clap::Args)]
pub struct LaunchArgs {
    /// Which process closes the loop: `sim` (dynamics plant; with a cabinet, the bridge with
    /// the cabinet's drives emulated) or `hardware` (cabinet bridge), or a profile TOML file.
    pub profile: String,
    /// Scenario file (default: launch/scenarios/paper.toml, the paper scenario).
    #[arg(long)]
    pub scenario: Option<PathBuf>,
    /// Task file, overriding the scenario's.
    #[arg(long)]
    pub task: Option<PathBuf>,
    /// Robot (built-in name, robot TOML or URDF), overriding the scenario's.
    #[arg(long)]
    pub robot: Option<String>,
    /// The end of a URDF robot's chain (default: the end of the longest chain).
    #[arg(long, value_name = "LINK", requires = "robot")]
    pub tip: Option<String>,
    /// Leave a URDF robot's `<dynamics damping friction>` out.
    #[arg(long, requires = "robot")]
    pub no_friction: bool,
    /// Control law, overriding the scenario's.
    #[arg(long)]
    pub law: Option<ControlLaw>,
    /// Clock mode, `lockstep` or `realtime`, overriding the scenario's (hardware is always
    /// realtime; the simulator of a cabinet runs either).
    #[arg(long, value_parser = crate::scenario_file::parse_mode)]
    pub mode: Option<Mode>,
    /// iceoryx2 domain of this system.
    #[arg(long, default_value = arm_interfaces::domain::DEFAULT_DOMAIN)]
    pub domain: String,
    /// Directory for the run directories (default: ./runs).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Cabinet file, overriding the scenario's `cabinet` (hardware: default
    /// launch/cabinets/emulated.toml; sim: simulate this cabinet's path).
    #[arg(long)]
    pub cabinet: Option<PathBuf>,
    /// Seconds each process may take to become ready.
    #[arg(long, default_value_t = 15.0)]
    pub ready_timeout_s: f64,
    /// Do not stream the processes' logs to the terminal (they are still in <run>/logs/).
    #[arg(long)]
    pub quiet: bool,
    /// Skip the report (metrics and plots) at the end.
    #[arg(long)]
    pub no_report: bool,
    /// The live view (`--view`, `--view-port`, `--view-bind`, `--view-decimate`).
    #[command(flatten)]
    pub view: ViewArgs,
}

/// A validated launch: everything checked, nothing started yet.
#[derive(Debug, Clone)]
pub struct LaunchPlan {
    /// The profile.
    pub profile: Profile,
    /// The domain.
    pub domain: Domain,
    /// This run's directory.
    pub run_dir: PathBuf,
    /// The resolved scenario in the run directory.
    pub scenario: PathBuf,
    /// The law.
    pub law: ControlLaw,
    /// The run's simulated end in lockstep, s (see `scenario_file::Draft::end_s`).
    pub end_s: f64,
    /// The mode.
    pub mode: Mode,
    /// The true robot's name or file.
    pub robot: String,
    /// Cabinet file (hardware, or the simulator of a cabinet).
    pub cabinet: Option<PathBuf>,
    /// Readiness timeout per process.
    pub ready_timeout: Duration,
    /// How long each process may take to stop on SIGTERM before it is killed: at least the
    /// loop closer's whole stop sequence (a cabinet's quick stop, then disable, each bounded by
    /// its `quick_stop_timeout_s`).
    pub stop_grace: Duration,
    /// Stream children's logs to the terminal.
    pub echo_logs: bool,
    /// Show live progress (a terminal is attached).
    pub progress: bool,
    /// Compute the report at the end.
    pub report: bool,
}

/// How a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// The planner's verdict: reached within tolerance.
    Reached,
    /// The planner's verdict: not reached.
    NotReached,
}

/// The result of a finished run.
#[derive(Debug, Clone)]
pub struct RunOutcome {
    /// The run directory (recording, logs, scenario, metrics, plots).
    pub run_dir: PathBuf,
    /// The planner's verdict.
    pub verdict: Verdict,
    /// Metrics computed from the recording (if the report ran).
    pub metrics: Option<arm_analysis::metrics::Metrics>,
    /// The fault the loop latched while the job ran, described (`None`: none latched).
    pub latched: Option<String>,
}

/// Runs `arm launch`.
pub fn run(args: LaunchArgs) -> Result<(), CliError> {
    let stop = StopFlag::install().map_err(|e| CliError::Failed(format!("signal handler: {e}")))?;
    let plan = plan(&args)?;
    let outcome = launch_run(&plan, &stop)?;
    if let Some(m) = &outcome.metrics {
        print_summary(m);
    }
    eprintln!("run directory: {}", outcome.run_dir.display());
    let unhealthy = outcome.metrics.as_ref().map(|m| m.unhealthy.clone());
    if let Some(fault) = &outcome.latched {
        let goal = match outcome.verdict {
            Verdict::Reached => "reached",
            Verdict::NotReached => "NOT reached",
        };
        return Err(CliError::Fault(format!(
            "{fault}; the arm was stopped safely (quick stop, then disable); goal {goal}"
        )));
    }
    match outcome.verdict {
        Verdict::Reached if unhealthy.as_ref().is_some_and(|u| !u.is_empty()) => {
            Err(CliError::Unhealthy(format!(
                "goal reached, but the run is unhealthy: {}",
                unhealthy.unwrap_or_default().join("; ")
            )))
        }
        Verdict::Reached => Ok(()),
        Verdict::NotReached => Err(CliError::Failed(
            "the planner's verdict: goal NOT reached within tolerance".into(),
        )),
    }
}

/// `--robot` with `--tip` and `--no-friction` as URDF options (`arm.urdf#tip=tool0,no-friction`).
fn robot_arg(args: &LaunchArgs) -> Result<Option<String>, CliError> {
    let Some(robot) = &args.robot else {
        return Ok(None);
    };
    let (path, mut options) = arm_model::urdf::split_spec(robot)
        .map_err(|e| CliError::BadInput(format!("--robot: {e}")))?;
    if let Some(tip) = &args.tip {
        options.tip = Some(tip.clone());
    }
    options.friction &= !args.no_friction;
    Ok(Some(arm_model::urdf::spec_with_options(path, &options)))
}

/// Stage 2: validate everything and prepare the run directory.
pub fn plan(args: &LaunchArgs) -> Result<LaunchPlan, CliError> {
    let load_profile = |p: &str| Profile::load(p).map_err(|e| CliError::BadInput(e.to_string()));
    let mut profile = load_profile(&args.profile)?;
    let domain = Domain::new(&args.domain).map_err(|e| CliError::BadInput(e.to_string()))?;
    let scenario_src = args
        .scenario
        .clone()
        .unwrap_or_else(paths::default_scenario);
    let scenario_file = ScenarioFile::load(&scenario_src)?;
    let named_cabinet = match &args.cabinet {
        Some(c) => Some((c.clone(), "--cabinet")),
        None => scenario_cabinet(&scenario_file).map(|c| (c, "the scenario's `cabinet`")),
    };
    if named_cabinet.is_some() {
        if let Some(alt) = profile.with_cabinet.clone() {
            profile = load_profile(&alt)?;
        }
    }
    if let Some(view) = ViewOptions::from_args(&args.view)? {
        add_viewer(&mut profile, &view);
    }
    let hardware = !profile.can_lockstep();
    if hardware && args.mode == Some(Mode::Lockstep) {
        return Err(CliError::BadInput(
            "--mode lockstep is only possible with the simulator: hardware runs in realtime".into(),
        ));
    }
    if !(args.ready_timeout_s.is_finite()
        && args.ready_timeout_s > 0.0
        && args.ready_timeout_s <= 3600.0)
    {
        return Err(CliError::BadInput(format!(
            "--ready-timeout-s must be in (0, 3600] s, got {}",
            args.ready_timeout_s
        )));
    }
    let cabinet = if profile.takes_cabinet() {
        let (c, from) = named_cabinet.unwrap_or_else(|| {
            let default = paths::project_root().join("launch/cabinets/emulated.toml");
            (default, "the default cabinet")
        });
        let c = absolute(&c).map_err(|_| {
            CliError::BadInput(format!("{from}: cabinet file '{}' not found", c.display()))
        })?;
        let cab = arm_bridge::cabinet::Cabinet::load(&c)?;
        check_cabinet_rate(&cab, &c, &scenario_file)?;
        let robot = match &robot_arg(args)? {
            Some(r) => RobotSpec::from_arg(r),
            None => scenario_file.robot.clone(),
        }
        .load()?;
        if robot.n() != cab.n() {
            return Err(CliError::BadInput(format!(
                "cabinet '{}' has {} axes, robot '{}' has {} joints",
                c.display(),
                cab.n(),
                robot.name,
                robot.n()
            )));
        }
        Some((c, cab))
    } else {
        if let Some((_, from)) = named_cabinet {
            return Err(CliError::BadInput(format!(
                "{from} does not apply to profile '{}' (its loop closer takes no cabinet)",
                profile.name
            )));
        }
        None
    };
    let overrides = crate::scenario_file::Overrides {
        task: args.task.clone(),
        robot: robot_arg(args)?,
        law: args.law,
        mode: if hardware {
            Some(Mode::Realtime)
        } else {
            args.mode
        },
        actuator: cabinet.as_ref().map(|(_, cab)| cab.actuator_limits()),
    };
    let stop_grace = match &cabinet {
        // (The cabinet's own bounds keep `qs` small; the clamp keeps a Duration from overflowing.)
        Some((_, cab)) => {
            Duration::from_secs_f64((2.0 * cab.watchdog.quick_stop_timeout_s + 0.5).min(600.0))
        }
        None => Duration::from_millis(500),
    };
    let draft = crate::scenario_file::load_with_overrides(&scenario_src, &overrides)?;
    let cabinet = cabinet.map(|(c, _)| c);
    // Before anything is made: a shared-memory root others could write is refused (exit 5).
    domain
        .ensure_private_root()
        .map_err(|e| CliError::ipc("the shared-memory root", e))?;
    let base = args.out.clone().unwrap_or_else(|| PathBuf::from("runs"));
    let tag = format!("{}-{}-{}", draft.name, draft.law.name(), profile.name);
    let run_dir = paths::new_run_dir(&base, &tag)
        .map_err(|e| CliError::output("create a run directory in", &base, e))?;
    let scenario = run_dir.join("scenario.toml");
    if let Err(e) = draft.write_resolved(&scenario) {
        let _ = std::fs::remove_dir_all(&run_dir);
        return Err(e);
    }
    let interactive = std::io::stderr().is_terminal();
    Ok(LaunchPlan {
        profile,
        domain,
        run_dir,
        scenario,
        law: draft.law,
        end_s: draft.end_s,
        mode: draft.mode,
        robot: draft.robot,
        cabinet,
        ready_timeout: Duration::from_secs_f64(args.ready_timeout_s),
        stop_grace,
        echo_logs: !args.quiet,
        progress: interactive && !args.quiet,
        report: !args.no_report,
    })
}

fn absolute(p: &Path) -> std::io::Result<PathBuf> {
    std::fs::canonicalize(p)
}

/// The scenario's `cabinet`, resolved like its robot file: against the scenario's folder, or
/// (a relative path not found there) against the project root.
fn scenario_cabinet(file: &ScenarioFile) -> Option<PathBuf> {
    let resolved = file.cabinet.clone()?;
    let raw = file.table().get("cabinet").and_then(|v| v.as_str());
    match raw.map(Path::new) {
        Some(r) if r.is_relative() && !resolved.exists() => {
            let root = paths::project_root().join(r);
            Some(if root.exists() { root } else { resolved })
        }
        _ => Some(resolved),
    }
}

/// The bridge ticks at the cabinet's cycle, the controller at the scenario's `rate_hz`: they
/// must agree.
fn check_cabinet_rate(
    cab: &arm_bridge::cabinet::Cabinet,
    path: &Path,
    scenario: &ScenarioFile,
) -> Result<(), CliError> {
    let cycle_hz = 1.0 / cab.cycle_time_s;
    if (scenario.rate_hz * cab.cycle_time_s - 1.0).abs() > 1e-9 {
        return Err(CliError::BadInput(format!(
            "scenario '{}': rate_hz = {} Hz, but cabinet '{}' cycles at {cycle_hz} Hz \
             (cycle_time_s = {} s): set rate_hz = {cycle_hz}",
            scenario.path.display(),
            scenario.rate_hz,
            path.display(),
            cab.cycle_time_s
        )));
    }
    Ok(())
}

/// Stage 3 and 4: start, supervise, stop, report.
pub fn launch_run(plan: &LaunchPlan, stop: &StopFlag) -> Result<RunOutcome, CliError> {
    let domain = &plan.domain;
    // One supervisor per domain, even when two start at once (held for the whole run).
    let _lock = crate::domain_lock::DomainLock::acquire(domain)?;
    let cleaned = domain.cleanup_dead_nodes();
    if cleaned > 0 {
        eprintln!(
            "arm: cleaned up {cleaned} dead node(s) left in domain '{}' by an earlier run",
            domain.name()
        );
    }
    let live = domain.live_peers();
    if !live.is_empty() {
        let who: Vec<String> = live
            .iter()
            .map(|n| format!("{} (pid {})", n.name, n.pid.unwrap_or(-1)))
            .collect();
        return Err(CliError::Ipc(format!(
            "another system is running in domain '{}': {}; stop it or choose another --domain",
            domain.name(),
            who.join(", ")
        )));
    }

    let mut vars: BTreeMap<&str, String> = BTreeMap::new();
    vars.insert("domain", domain.name().to_string());
    vars.insert("scenario", plan.scenario.display().to_string());
    vars.insert("run_dir", plan.run_dir.display().to_string());
    vars.insert("law", plan.law.name().to_string());
    vars.insert("mode", plan.mode.name().to_string());
    // Lockstep ends at a fixed simulated time, so two runs record the same states.
    vars.insert(
        "end_s",
        if plan.mode == Mode::Lockstep {
            format!("{}", plan.end_s)
        } else {
            "inf".to_string()
        },
    );
    vars.insert(
        "cabinet",
        plan.cabinet
            .as_ref()
            .map(|c| c.display().to_string())
            .unwrap_or_default(),
    );

    let mut sup = Supervisor::new(paths::bin_dir(), plan.run_dir.join("logs"), plan.echo_logs)?;
    let node = domain
        .node("arm-supervisor")
        .map_err(|e| CliError::ipc("node 'arm-supervisor'", e))?;
    let mut rt_warnings = Vec::new();
    // `arm set` / `arm switch` may ask from now on; requests wait until the run is supervised.
    let mut relay = crate::tuning_relay::TuningRelay::open(&node, *sup.key())?;

    let started = start_all(plan, &mut sup, &vars, stop, &mut rt_warnings, &node);
    if let Err(e) = started {
        let order = plan.profile.stop_order.clone();
        sup.stop(&order, Duration::from_millis(500));
        drop(relay);
        drop(node);
        domain.remove_leftovers();
        return Err(e);
    }
    if !rt_warnings.is_empty() {
        eprintln!(
            "arm: warning: real-time settings not applied (the run goes on without them): {}",
            rt_warnings.join("; ")
        );
    }

    let result = supervise(plan, &mut sup, stop, &node, &mut relay);
    drop(relay);
    if result.is_ok() && plan.mode != Mode::Lockstep {
        // The job is done: power the loop down while the controller still answers, so that
        // stopping the controller is not a command timeout (a latched fault at every end).
        disable_loop(&node, sup.key(), Duration::from_secs(1));
    }
    let order: Vec<String> = plan.profile.stop_order.clone();
    // On Ctrl-C the others stop at once, but the loop closer gets the whole stop sequence of
    // its hardware (quick stop, then disable) before anything is forced.
    let grace = if stop.is_set() {
        plan.stop_grace
    } else {
        Duration::from_secs(3).max(plan.stop_grace)
    };
    let statuses = sup.stop(&order, grace);
    drop(sup);
    drop(node);
    domain.remove_leftovers();

    let (verdict, latched) = result?;
    for (name, s) in statuses.iter().filter(|(_, s)| !s.success()) {
        tracing::debug!("{name} ended with {}", describe_status(s));
    }
    let metrics = if plan.report {
        match report_run(&plan.run_dir, &plan.robot) {
            Ok(mut m) => {
                // The planner's exit status is its verdict, even if it exited before the
                // recorder wrote its last status report.
                m.reached = Some(verdict == Verdict::Reached);
                let path = plan.run_dir.join("metrics.json");
                if let Ok(json) = serde_json::to_string_pretty(&m) {
                    let _ = std::fs::write(path, json);
                }
                Some(m)
            }
            Err(e) => {
                eprintln!("arm: warning: the report failed: {e}");
                None
            }
        }
    } else {
        None
    };
    Ok(RunOutcome {
        run_dir: plan.run_dir.clone(),
        verdict,
        metrics,
        latched,
    })
}

fn start_all(
    plan: &LaunchPlan,
    sup: &mut Supervisor,
    vars: &BTreeMap<&str, String>,
    stop: &StopFlag,
    rt_warnings: &mut Vec<String>,
    node: &iceoryx2::prelude::Node<iceoryx2::prelude::ipc::Service>,
) -> Result<(), CliError> {
    for spec in &plan.profile.processes {
        let args = spec
            .args
            .iter()
            .map(|a| expand(a, vars))
            .collect::<Result<Vec<_>, _>>()
            .map_err(CliError::BadInput)?;
        let mut env = Vec::new();
        if spec.rt.mlockall {
            env.push((
                arm_runtime::realtime::MLOCKALL_ENV.to_string(),
                "1".to_string(),
            ));
        }
        // Per thread: the child applies them to its cycle thread only; a probe here tells
        // now whether it can (same user, limits and capabilities).
        let thread_rt = arm_runtime::realtime::ThreadRt {
            settings: arm_runtime::realtime::RtSettings {
                fifo_priority: spec.rt.fifo_priority_in(plan.mode),
                cpus: spec.rt.cpus.clone(),
                mlockall: false,
            },
            required: spec.rt.required,
        };
        env.extend(thread_rt.env());
        rt_warnings.extend(
            arm_runtime::realtime::probe(&thread_rt.settings)
                .into_iter()
                .map(|w| format!("{}: {w}", spec.name)),
        );
        sup.spawn(spec, &args, &env)?;
        let ready_file = spec
            .ready_file
            .as_ref()
            .map(|f| expand(f, vars).map(PathBuf::from))
            .transpose()
            .map_err(CliError::BadInput)?;
        sup.wait_ready(
            spec,
            &plan.domain,
            ready_file.as_deref(),
            plan.ready_timeout,
            stop,
        )?;
        // Lockstep: time stands still until the enable, so it goes out at once. Realtime (and
        // every cabinet): only once the controller answers (see `supervise`), so that the
        // watchdog, which arms at enable, never sees a controller that is not yet warm.
        if plan.profile.enable_after.as_deref() == Some(spec.name.as_str())
            && plan.mode == Mode::Lockstep
        {
            send_operator(node, sup.key(), OperatorCommand::Enable)?;
        }
    }
    Ok(())
}

/// Sends `cmd`, signed with the launch's key, to the loop closer.
fn send_operator(
    node: &iceoryx2::prelude::Node<iceoryx2::prelude::ipc::Service>,
    key: &LaunchKey,
    cmd: OperatorCommand,
) -> Result<(), CliError> {
    let svc = services::operator(node).map_err(|e| CliError::ipc("operator service", e))?;
    let publisher = svc
        .publisher_builder()
        .create()
        .map_err(|e| CliError::ipc("operator channel", e))?;
    // The bridge may connect lazily: repeat for a moment so the request is not lost.
    for i in 0..20 {
        let mut req = OperatorRequest::new(i, cmd);
        key.sign_operator(&mut req);
        let _ = publisher.send_copy(req);
        std::thread::sleep(Duration::from_millis(5));
    }
    Ok(())
}

/// Asks the loop closer to disable and waits (at most `bound`) until its state says it left
/// the running phase: from then on its watchdog is disarmed.
fn disable_loop(
    node: &iceoryx2::prelude::Node<iceoryx2::prelude::ipc::Service>,
    key: &LaunchKey,
    bound: Duration,
) {
    let sub = services::joint_state(node)
        .ok()
        .and_then(|s| s.subscriber_builder().buffer_size(1).create().ok());
    if send_operator(node, key, OperatorCommand::Disable).is_err() {
        return;
    }
    let Some(sub) = sub else { return };
    let until = Instant::now() + bound;
    while Instant::now() < until {
        while let Ok(Some(s)) = sub.receive() {
            if !s.status_bits().has(StatusBits::ENABLED) {
                return;
            }
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    tracing::warn!("the loop did not leave the running phase within {bound:?} of the disable");
}

/// What a latched fault in `s` says, naming the loop closer (`plant` or `bridge`).
fn describe_latch(s: &JointState, closer: &str) -> String {
    let name = s.fault().map(|f| f.name()).unwrap_or("unknown fault");
    let joint = match s.fault_axis {
        u32::MAX => String::new(),
        a => format!(" on joint {}", u64::from(a) + 1),
    };
    format!(
        "the {closer} latched fault '{name}'{joint} at state {} (t = {:.3} s)",
        s.seq,
        s.time_s()
    )
}

/// Watches the run until the job ends, a child dies, or a stop is requested; the job's
/// verdict, and the first fault the loop latched meanwhile.
fn supervise(
    plan: &LaunchPlan,
    sup: &mut Supervisor,
    stop: &StopFlag,
    node: &iceoryx2::prelude::Node<iceoryx2::prelude::ipc::Service>,
    relay: &mut crate::tuning_relay::TuningRelay,
) -> Result<(Verdict, Option<String>), CliError> {
    let status_sub = services::planner_status(node)
        .ok()
        .and_then(|s| s.subscriber_builder().buffer_size(1).create().ok());
    let state_sub = services::joint_state(node)
        .ok()
        .and_then(|s| s.subscriber_builder().buffer_size(1).create().ok());
    let mut last_status: Option<PlannerStatus> = None;
    let mut last_state: Option<JointState> = None;
    let mut latched: Option<String> = None;
    let closer = if plan.profile.can_lockstep() {
        "plant"
    } else {
        "bridge"
    };
    let mut enable_pending = plan.profile.enable_after.is_some() && plan.mode != Mode::Lockstep;
    let mut last_print = Instant::now();
    let job = plan.profile.job.clone();
    // On a terminal, an indicatif bar over the trajectory (per mille), the line below it.
    let bar = crate::progress::Progress::new("arm launch", 1000, plan.progress, false);
    // Processes whose exit the run survives (the viewer).
    let mut survived: Vec<String> = Vec::new();
    loop {
        if stop.is_set() {
            bar.finish();
            return Err(CliError::Interrupted(
                "stopped on request; every process was stopped in order and the recording kept"
                    .into(),
            ));
        }
        if let Some((name, status, tail)) = sup.next_exit(&survived) {
            bar.finish();
            if is_viewer(&name) {
                eprintln!(
                    "arm: warning: the viewer exited ({}); the run goes on without the live view; last lines of its log:\n{}",
                    describe_status(&status),
                    indent(&tail)
                );
                survived.push(name);
                continue;
            }
            if name == job {
                // The planner may end before the last state was read here.
                if let Some(sub) = &state_sub {
                    while let Ok(Some(s)) = sub.receive() {
                        note_latch(&mut latched, &s, closer);
                    }
                }
                return match status.code() {
                    Some(0) => Ok((Verdict::Reached, latched)),
                    Some(c) if c == exit::FAILED as i32 => Ok((Verdict::NotReached, latched)),
                    _ => Err(CliError::Failed(format!(
                        "process '{name}' failed ({}); last lines of its log:\n{}",
                        describe_status(&status),
                        indent(&tail)
                    ))),
                };
            }
            let holding = last_state
                .map(|s| {
                    if s.is_holding() {
                        " (the arm holds)"
                    } else {
                        ""
                    }
                })
                .unwrap_or("");
            return Err(CliError::PeerLost(format!(
                "process '{name}' died ({}){holding}; the others were stopped in order; last lines of its log:\n{}",
                describe_status(&status),
                indent(&tail)
            )));
        }
        if let Some(sub) = &status_sub {
            while let Ok(Some(s)) = sub.receive() {
                last_status = Some(*s);
            }
        }
        if let Some(sub) = &state_sub {
            while let Ok(Some(s)) = sub.receive() {
                note_latch(&mut latched, &s, closer);
                last_state = Some(*s);
            }
        }
        // The loop has accepted a command: the controller answers, enable now.
        if enable_pending && last_state.is_some_and(|s| s.last_command_seq != u64::MAX) {
            enable_pending = false;
            send_operator(node, sup.key(), OperatorCommand::Enable)?;
        }
        relay.poll(node);
        if plan.progress && last_print.elapsed() > Duration::from_millis(100) {
            last_print = Instant::now();
            if let Some(s) = &last_status {
                bar.set(
                    (s.progress.clamp(0.0, 1.0) * 1000.0) as u64,
                    progress_line(s, last_state.as_ref()),
                );
            }
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// Keeps the first latched fault seen.
fn note_latch(latched: &mut Option<String>, s: &JointState, closer: &str) {
    if latched.is_none() && s.status_bits().has(StatusBits::FAULT) {
        *latched = Some(describe_latch(s, closer));
    }
}

/// One line of live progress.
pub fn progress_line(s: &PlannerStatus, state: Option<&JointState>) -> String {
    let phase = s.phase().map(PlannerPhase::name).unwrap_or("?");
    let hold = state
        .filter(|st| st.is_holding())
        .map(|st| format!("  HOLD ({})", st.fault().map(|f| f.name()).unwrap_or("?")))
        .unwrap_or_default();
    format!(
        "[{phase:>9}] segment {:>2}/{:<2} {:>5.1}%  ee error {:>7.3} mm  max |e| {:>7.4} rad{hold}   ",
        (s.segment + 1).min(s.n_segments.max(1)),
        s.n_segments,
        s.progress * 100.0,
        s.ee_error_m * 1e3,
        s.max_joint_error
    )
}

/// Computes the run's metrics and plots from its recording (`metrics.json`, PNG figures).
fn report_run(run_dir: &Path, robot: &str) -> Result<arm_analysis::metrics::Metrics, CliError> {
    let robot = arm_model::Robot::load(robot)?;
    arm_analysis::report::report_run(run_dir, &robot).map_err(|e| CliError::Failed(e.to_string()))
}

/// Prints the end-of-run summary table.
pub fn print_summary(m: &arm_analysis::metrics::Metrics) {
    println!("{}", arm_analysis::report::format_metrics(m));
}
