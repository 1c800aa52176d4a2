//! [`run_loop`]: the `arm-plant` and `arm-controller` binaries in a loop (one law, lockstep or
//! realtime), optionally with the recorder and planner reading along, measured from this
//! process as the module `bench::system` describes.

use super::*;
use arm_interfaces::{OperatorCommand, OperatorRequest, StatusBits};

/// The clock mode of a loop run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LoopMode {
    /// The plant waits for each answer.
    Lockstep,
    /// The plant ticks at the rate, Hz.
    Realtime(f64),
}

/// SCHED_FIFO priority of the plant's cycle thread in realtime rows (the hardware profile's
/// bridge).
pub const PLANT_FIFO: i32 = 90;
/// SCHED_FIFO priority of the controller in realtime rows (the hardware profile's).
pub const CONTROLLER_FIFO: i32 = 80;

/// One loop run.
#[derive(Debug, Clone)]
pub struct LoopSpec {
    /// Control law of the controller.
    pub law: ControlLaw,
    /// Clock mode.
    pub mode: LoopMode,
    /// How plant and controller wait for each other (lockstep; the controller in realtime
    /// too); with `Spin` this process also polls instead of waiting on events.
    pub wait: LoopWait,
    /// Also start the recorder and the planner (fan-out).
    pub readers: bool,
    /// Also start `arm-viewer` with a Foxglove client connected and streaming every channel.
    pub viewer: bool,
    /// Measured loop latencies.
    pub samples: usize,
    /// Commands ignored first.
    pub warmup: usize,
    /// The plant's step rate in lockstep, Hz.
    pub lockstep_rate_hz: f64,
    /// CPUs to pin to: plant and this process on the first, controller on the second.
    pub pin: Vec<usize>,
    /// Realtime: give plant and controller SCHED_FIFO ([`PLANT_FIFO`], [`CONTROLLER_FIFO`],
    /// as the hardware profile does) and locked memory.
    pub rt: bool,
    /// Where process logs (and the recorder's file) go.
    pub log_dir: PathBuf,
    /// Name of the run, used in log file names.
    pub tag: String,
    /// Set on SIGINT/SIGTERM: the run stops with [`BenchRunError::Interrupted`].
    pub stop: arm_runtime::StopFlag,
}

/// What one loop run measured.
#[derive(Debug, Clone, Default)]
pub struct LoopMeasurement {
    /// Loop latency: command receipt − the answered state's `publish_mono_ns` (by the plant in
    /// lockstep, by this process in realtime).
    pub latency: Latency,
    /// The controller's compute time per command (`compute_ns`).
    pub compute: Latency,
    /// Controller reaction: command `publish_mono_ns` − the state's `publish_mono_ns` (one hop
    /// plus the control law, stamped by plant and controller only: this process plays no part).
    pub reaction: Latency,
    /// Realtime only: |state spacing − period|.
    pub jitter: Option<Latency>,
    /// Realtime only: ticks late by more than half a period, plus lost ticks.
    pub deadline_misses: u64,
    /// State spacings looked at.
    pub ticks: u64,
    /// Simulated seconds per wall second over the run (lockstep).
    pub sim_speed: Option<f64>,
    /// Wake-ups that found more than one new command (not counted as latency samples).
    pub late_wakeups: u64,
    /// Realtime with [`LoopSpec::rt`]: whether plant and controller held SCHED_FIFO once the
    /// loop ran (`None`: not asked).
    pub fifo_held: Option<bool>,
    /// Realtime: the machine's own timer misses over the same seconds ([`super::Canaries`]).
    pub machine: Option<super::MachineTicks>,
    /// The extra readers that ran (fan-out), or why one did not.
    pub readers: Vec<String>,
    /// With the viewer: the data messages its client received.
    pub viewer_messages: u64,
}

/// Runs one loop and measures it. Missing binaries come back as `Err(Skipped)`.
pub fn run_loop(spec: &LoopSpec) -> Result<LoopMeasurement, BenchRunError> {
    let plant_exe = find_binary("arm-plant").map_err(BenchRunError::Skipped)?;
    let controller_exe = find_binary("arm-controller").map_err(BenchRunError::Skipped)?;
    std::fs::create_dir_all(&spec.log_dir)
        .map_err(|e| BenchRunError::Io(format!("{}: {e}", spec.log_dir.display())))?;
    if !spec.pin.is_empty() {
        unpin_self();
    }
    // One retry with a fresh domain: a process that failed to join at start-up (seen once in
    // a loaded run: the controller never saw a state) is not what the benchmark measures.
    let mut result = Err(BenchRunError::Peer(String::new()));
    for attempt in 0..2 {
        let domain = Domain::unique("bench-lp");
        result = run_loop_in(spec, &domain, &plant_exe, &controller_exe);
        domain.remove_leftovers();
        match &result {
            Err(BenchRunError::NoAnswer(why)) if attempt == 0 => {
                tracing::warn!("{}: {why}; retrying once", spec.tag);
            }
            _ => break,
        }
    }
    result
}

fn run_loop_in(
    spec: &LoopSpec,
    domain: &Domain,
    plant_exe: &Path,
    controller_exe: &Path,
) -> Result<LoopMeasurement, BenchRunError> {
    let mut m = LoopMeasurement::default();
    let node = domain.node("bench").map_err(ipc("node"))?;
    let state_sub = services::joint_state(&node)
        .map_err(ipc("joint state"))?
        .subscriber_builder()
        .buffer_size(4096)
        .create()
        .map_err(ipc("state subscriber"))?;
    let cmd_sub = services::joint_command(&node)
        .map_err(ipc("joint command"))?
        .subscriber_builder()
        .buffer_size(4096)
        .create()
        .map_err(ipc("command subscriber"))?;
    let lockstep = spec.mode == LoopMode::Lockstep;
    // A listener costs the controller one more notification per command: lockstep has none.
    let cmd_listener = if lockstep {
        None
    } else {
        Some(
            services::event(&node, services::JOINT_COMMAND)
                .map_err(ipc("command event"))?
                .listener_builder()
                .create()
                .map_err(ipc("command listener"))?,
        )
    };
    let state_listener = services::event(&node, services::JOINT_STATE)
        .map_err(ipc("state event"))?
        .listener_builder()
        .create()
        .map_err(ipc("state listener"))?;

    // The scenario every process reads: rate and mode only (robots default to paper6).
    let (mode_name, rate) = match spec.mode {
        LoopMode::Lockstep => ("lockstep", spec.lockstep_rate_hz),
        LoopMode::Realtime(hz) => ("realtime", hz),
    };
    let scenario = spec
        .log_dir
        .join(format!("{}-scenario.toml", spec.tag.replace('/', "_")));
    std::fs::write(
        &scenario,
        format!("rate_hz = {rate:?}\nmode = \"{mode_name}\"\n"),
    )
    .map_err(|e| BenchRunError::Io(format!("{}: {e}", scenario.display())))?;
    let scenario_arg = scenario.display().to_string();
    let d = domain.name().to_string();
    let task = paper_task();

    let mut plant_args = to_args(&["--domain", &d, "--scenario", &scenario_arg]);
    plant_args.extend(to_args(&[
        "--mode",
        mode_name,
        "--rate-hz",
        &rate.to_string(),
    ]));
    if let Some(q0) = task.as_deref().and_then(|t| task_first_node_rad(t).ok()) {
        let q0: Vec<String> = q0.iter().map(|q| format!("{q}")).collect();
        plant_args.push(format!("--q0={}", q0.join(",")));
    }
    // The plant starts disabled. In lockstep time stands still until it is enabled, so it may
    // enable at once; in realtime this process enables it once the controller answers, as the
    // supervisor does (an enabled plant without commands would time out).
    if lockstep {
        plant_args.push("--auto-enable".into());
    }
    let op_pub = services::operator(&node)
        .map_err(ipc("operator"))?
        .publisher_builder()
        .create()
        .map_err(ipc("operator publisher"))?;
    let mut ctrl_args = to_args(&["--domain", &d, "--scenario", &scenario_arg]);
    ctrl_args.extend(to_args(&["--law", spec.law.name()]));
    ctrl_args.extend(to_args(&["--wait", spec.wait.name()]));
    if lockstep {
        plant_args.extend(to_args(&["--wait", spec.wait.name()]));
    }

    let mut procs: Vec<Proc> = Vec::new();
    let mut planner_runs = false;
    if spec.readers {
        match find_binary("arm-recorder") {
            Ok(exe) => {
                let out = spec
                    .log_dir
                    .join(format!("{}-recording", spec.tag.replace('/', "_")));
                // The bench's scratch recording: a new one each run (the recorder never
                // overwrites a file).
                let _ = std::fs::remove_file(&out);
                let args = to_args(&["--domain", &d, "--out", &out.display().to_string()]);
                procs.push(Proc::spawn(&exe, &args, &spec.log_dir, &spec.tag)?);
                m.readers.push("recorder".into());
            }
            Err(e) => m.readers.push(format!("no recorder: {e}")),
        }
        match (find_binary("arm-planner"), &task) {
            (Ok(exe), Some(t)) => {
                let args = to_args(&["--domain", &d, "--task", &t.display().to_string()]);
                procs.push(Proc::spawn(&exe, &args, &spec.log_dir, &spec.tag)?);
                m.readers.push("planner".into());
                planner_runs = true;
            }
            (Err(e), _) => m.readers.push(format!("no planner: {e}")),
            (_, None) => m.readers.push("no planner: task file missing".into()),
        }
    }
    let viewer = if spec.viewer {
        let exe = find_binary("arm-viewer").map_err(BenchRunError::Skipped)?;
        m.readers.push("viewer with a Foxglove client".into());
        Some(super::viewer_client::ViewerClient::start(
            &exe,
            &d,
            &spec.log_dir,
            &spec.tag,
            &mut procs,
        )?)
    } else {
        None
    };
    let traj_pub = if planner_runs {
        None
    } else {
        Some(
            services::trajectory(&node)
                .map_err(ipc("trajectory"))?
                .publisher_builder()
                .create()
                .map_err(ipc("trajectory publisher"))?,
        )
    };
    let rt = spec.rt && !lockstep;
    let rt_env = |prio: i32| -> Vec<(String, String)> {
        if !rt {
            return Vec::new();
        }
        let mut env = arm_runtime::realtime::ThreadRt {
            settings: arm_runtime::realtime::RtSettings {
                fifo_priority: Some(prio),
                ..Default::default()
            },
            required: false,
        }
        .env();
        env.push((arm_runtime::realtime::MLOCKALL_ENV.into(), "1".into()));
        env
    };
    procs.push(Proc::spawn_with_env(
        controller_exe,
        &ctrl_args,
        &spec.log_dir,
        &spec.tag,
        &rt_env(CONTROLLER_FIFO),
    )?);
    let ctrl_pid = procs.last().map(|p| p.pid());
    procs.push(Proc::spawn_with_env(
        plant_exe,
        &plant_args,
        &spec.log_dir,
        &spec.tag,
        &rt_env(PLANT_FIFO),
    )?);
    let plant_pid = procs.last().map(|p| p.pid());
    if let (Some(&a), Some(c), Some(p)) = (spec.pin.first(), ctrl_pid, plant_pid) {
        let b = spec.pin.get(1).copied().unwrap_or(a);
        pin_to(p, a);
        pin_to(c, b);
        pin_to(0, a);
    }

    // The planner ends on its own after its verdict; the others must keep running.
    let check = |procs: &mut Vec<Proc>| -> Result<(), BenchRunError> {
        for p in procs.iter_mut().filter(|p| p.name != "arm-planner") {
            if let Some(why) = p.exited() {
                return Err(BenchRunError::Peer(why));
            }
        }
        Ok(())
    };

    // The first state, then the trajectory.
    let start_deadline = monotonic_ns() + STARTUP_TIMEOUT.as_nanos() as u64;
    let first: JointState = loop {
        if let Ok(Some(s)) = state_sub.receive() {
            break *s.payload();
        }
        check(&mut procs)?;
        if spec.stop.is_set() {
            return Err(BenchRunError::Interrupted);
        }
        if monotonic_ns() > start_deadline {
            return Err(BenchRunError::PeerTimeout(format!(
                "no joint state within {} s",
                STARTUP_TIMEOUT.as_secs()
            )));
        }
        let _ = state_listener.timed_wait(|_| {}, Duration::from_millis(50));
    };
    drop(state_listener);
    if let Some(p) = &traj_pub {
        // The paper task's length whatever `--samples`: the RBF laws place a centre every
        // 0.5 s of trajectory, so their cost per cycle (23 centres) must not depend on the run.
        p.send_copy(move_trajectory(
            &first,
            0.2,
            BENCH_TRAJECTORY_S,
            first.stamp_ns,
        ))
        .map_err(ipc("trajectory send"))?;
    }

    let period_ns = match spec.mode {
        LoopMode::Realtime(hz) => Some((1e9 / hz) as u64),
        LoopMode::Lockstep => None,
    };
    if period_ns.is_some() {
        m.jitter = Some(Latency::new());
    }
    let expected_s = (spec.samples + spec.warmup) as f64 / rate;
    let run_deadline = monotonic_ns() + ((expected_s * 4.0 + 20.0) * 1e9) as u64;
    let answer_deadline = monotonic_ns() + STARTUP_TIMEOUT.as_nanos() as u64;
    let mut canaries: Option<super::Canaries> = None;
    let mut commands = 0usize;
    let mut last_state: Option<JointState> = Some(first);
    let mut measured_first: Option<JointState> = None;
    let mut polls = 0u32;
    // Measured once `spec.warmup` commands came and `WARMUP_MIN_NS` passed.
    let warm_until = monotonic_ns() + crate::bench::WARMUP_MIN_NS;
    let mut warm = false;
    while m.latency.len() < spec.samples as u64 {
        match &cmd_listener {
            None => std::thread::sleep(Duration::from_millis(1)),
            Some(_) if spec.wait == LoopWait::Spin => std::thread::yield_now(),
            Some(l) => {
                let _ = l.timed_wait(|_| {}, Duration::from_millis(100));
            }
        }
        let t_recv = monotonic_ns();
        let mut fresh = 0u32;
        let mut newest: Option<JointCommand> = None;
        while let Ok(Some(c)) = cmd_sub.receive() {
            let c: JointCommand = *c.payload();
            fresh += 1;
            commands += 1;
            warm = warm || (commands > spec.warmup && monotonic_ns() >= warm_until);
            if warm {
                m.compute.record_ns(c.compute_ns);
                if c.state_publish_mono_ns > 0 {
                    m.reaction
                        .record_ns(c.publish_mono_ns.saturating_sub(c.state_publish_mono_ns));
                }
            }
            newest = Some(c);
        }
        if let (Some(c), false) = (newest, lockstep) {
            if warm && c.state_publish_mono_ns > 0 {
                if fresh == 1 {
                    m.latency
                        .record_ns(t_recv.saturating_sub(c.state_publish_mono_ns));
                } else {
                    m.late_wakeups += 1;
                }
            }
        }
        while let Ok(Some(s)) = state_sub.receive() {
            let s: JointState = *s.payload();
            let answered_once = s.last_command_seq != u64::MAX;
            if !lockstep && answered_once && !s.status_bits().has(StatusBits::ENABLED) {
                let _ = op_pub.send_copy(OperatorRequest::new(1, OperatorCommand::Enable));
            }
            if lockstep && warm && s.loop_latency_ns > 0 {
                let answered = last_state.is_some_and(|p| p.last_command_seq != s.last_command_seq);
                if answered && m.latency.len() < spec.samples as u64 {
                    m.latency.record_ns(s.loop_latency_ns);
                }
            }
            if warm {
                if measured_first.is_none() {
                    measured_first = Some(s);
                    // The machine's baseline over the measured seconds.
                    canaries = period_ns.map(|p| super::Canaries::start(p, rt));
                }
                if let (Some(prev), Some(period)) = (last_state, period_ns) {
                    if s.seq > prev.seq {
                        let spacing = s.publish_mono_ns.saturating_sub(prev.publish_mono_ns);
                        let lost = s.seq - prev.seq - 1;
                        m.ticks += 1;
                        m.deadline_misses += lost;
                        if lost == 0 {
                            if let Some(j) = m.jitter.as_mut() {
                                j.record_ns(spacing.abs_diff(period));
                            }
                            if spacing * 2 > period * 3 {
                                m.deadline_misses += 1;
                            }
                        }
                    }
                }
            }
            last_state = Some(s);
        }
        polls = polls.wrapping_add(1);
        if fresh == 0 || polls % 1024 == 0 {
            check(&mut procs)?;
            if spec.stop.is_set() {
                return Err(BenchRunError::Interrupted);
            }
            if commands == 0 && monotonic_ns() > answer_deadline {
                return Err(BenchRunError::NoAnswer(format!(
                    "the controller answered no state within {} s",
                    STARTUP_TIMEOUT.as_secs()
                )));
            }
            if monotonic_ns() > run_deadline {
                return Err(BenchRunError::PeerTimeout(format!(
                    "only {} of {} loop samples within {:.0} s",
                    m.latency.len(),
                    spec.samples,
                    expected_s * 4.0 + 20.0
                )));
            }
        }
    }
    if let (Some(a), Some(b), LoopMode::Lockstep) = (measured_first, last_state, spec.mode) {
        let wall = b.publish_mono_ns.saturating_sub(a.publish_mono_ns);
        if wall > 0 && b.stamp_ns > a.stamp_ns {
            m.sim_speed = Some((b.stamp_ns - a.stamp_ns) as f64 / wall as f64);
        }
    }
    m.machine = canaries.map(super::Canaries::finish);
    if rt {
        // Their cycle threads are their main threads.
        m.fifo_held = Some(
            [ctrl_pid, plant_pid]
                .iter()
                .all(|p| p.is_some_and(holds_fifo)),
        );
    }
    for p in procs.iter_mut().rev() {
        p.stop();
    }
    if let Some(v) = viewer {
        m.viewer_messages = v.finish();
    }
    Ok(m)
}
