//! The real system under test: the `arm-plant` and `arm-controller` binaries in a loop (each
//! law, lockstep and realtime), the same loop with the recorder and planner reading along
//! (fan-out), and the full stack in lockstep (simulated seconds per wall second).
//!
//! The benchmark process joins the system's fresh domain as one more reader of the joint-state
//! and joint-command channels. Each command echoes `state_publish_mono_ns`, the
//! `CLOCK_MONOTONIC` stamp the plant put on the state it answers, so a receipt time minus that
//! stamp is one full loop: plant publish → controller wake-up, sample, control law, publish →
//! wake-up of the receiver.
//! - **lockstep**: the receiver is the plant, which closes the loop and reports the round trip
//!   of each command in the next state (`JointState::loop_latency_ns`). This process only polls
//!   every millisecond, so it adds no listener, no wake-up and no core to the loop. With
//!   `--wait spin` both plant and controller busy-poll.
//! - **realtime**: the plant reads commands only at its tick, so the receiver is this process,
//!   waiting on the joint-command event (or polling, with `--wait spin`). A wake-up that finds
//!   more than one new command is not counted (this process was late, not the loop); the count
//!   of such wake-ups is reported as `late_wakeups`.
//!
//! The controller's own compute time comes from `JointCommand::compute_ns`. In realtime, the
//! spacing of consecutive states' `publish_mono_ns` gives the tick jitter (|spacing − period|)
//! and the deadline misses (a spacing over 1.5 periods, or a gap in `seq`).
//!
//! Without a planner the benchmark publishes the trajectory itself (a quintic of 0.2 rad per
//! joint over 11 s, the paper task's length, from the first state; then it holds), so the
//! controller tracks a moving reference and, in lockstep, starts answering.

use super::stats::Latency;
use super::BenchRunError;
use arm_interfaces::clock::monotonic_ns;
use arm_interfaces::{
    services, ControlLaw, Domain, JointCommand, JointState, Trajectory, MAX_JOINTS,
};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::Duration;

/// Duration of the benchmark's own trajectory, s: the paper task's 11 segments of 1 s.
const BENCH_TRAJECTORY_S: f64 = 11.0;

/// Longest wait for the plant's first state.
const STARTUP_TIMEOUT: Duration = Duration::from_secs(15);

/// Where the service binaries are looked up: beside the running executable, then in the
/// directory named by this variable, then on `PATH`.
pub const BIN_DIR_ENV: &str = "ARM_BIN_DIR";

/// Finds the executable `name` (`arm-plant`, …) or says where it was looked for.
pub fn find_binary(name: &str) -> Result<PathBuf, String> {
    let mut dirs: Vec<PathBuf> = Vec::new();
    if let Ok(exe) = std::env::current_exe() {
        if let Some(d) = exe.parent() {
            dirs.push(d.to_path_buf());
            // Test binaries live in target/<profile>/deps.
            if d.ends_with("deps") {
                if let Some(p) = d.parent() {
                    dirs.push(p.to_path_buf());
                }
            }
        }
    }
    if let Some(d) = std::env::var_os(BIN_DIR_ENV) {
        dirs.push(PathBuf::from(d));
    }
    if let Some(path) = std::env::var_os("PATH") {
        dirs.extend(std::env::split_paths(&path));
    }
    for d in &dirs {
        let p = d.join(name);
        if p.is_file() {
            return Ok(p);
        }
    }
    Err(format!(
        "'{name}' not found beside arm, in ${BIN_DIR_ENV} or on PATH (build it: cargo build --release --bins)"
    ))
}

/// A spawned service process, stopped (SIGTERM, then SIGKILL after 3 s) on drop.
pub struct Proc {
    name: String,
    child: Child,
    log: PathBuf,
}

impl Proc {
    /// Starts `exe args…` with stderr to `log_dir/<tag>-<name>.log`.
    pub fn spawn(
        exe: &Path,
        args: &[String],
        log_dir: &Path,
        tag: &str,
    ) -> Result<Proc, BenchRunError> {
        let name = exe
            .file_name()
            .map(|n| n.to_string_lossy().to_string())
            .unwrap_or_default();
        let slug: String = tag
            .chars()
            .map(|c| {
                if c.is_ascii_alphanumeric() || c == '-' {
                    c
                } else {
                    '_'
                }
            })
            .collect();
        let log = log_dir.join(format!("{slug}-{name}.log"));
        let file = std::fs::File::create(&log)
            .map_err(|e| BenchRunError::Io(format!("{}: {e}", log.display())))?;
        let child = Command::new(exe)
            .args(args)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(file)
            .spawn()
            .map_err(|e| BenchRunError::Spawn(format!("{}: {e}", exe.display())))?;
        Ok(Proc { name, child, log })
    }

    /// The process id.
    pub fn pid(&self) -> i32 {
        self.child.id() as i32
    }

    /// If the process has exited: why, with the last line of its log.
    pub fn exited(&mut self) -> Option<String> {
        match self.child.try_wait() {
            Ok(Some(status)) => {
                let text = std::fs::read_to_string(&self.log).unwrap_or_default();
                let last = text
                    .lines()
                    .rev()
                    .find(|l| !l.trim().is_empty())
                    .unwrap_or("");
                Some(format!("{} exited ({status}): {}", self.name, last.trim()))
            }
            _ => None,
        }
    }

    /// Waits up to `timeout` for the process to end on its own; true if it did.
    pub fn wait_for_exit(&mut self, timeout: Duration) -> bool {
        let end = monotonic_ns() + timeout.as_nanos() as u64;
        while monotonic_ns() < end {
            if let Ok(Some(_)) = self.child.try_wait() {
                return true;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        false
    }

    /// SIGTERM, then SIGKILL if it is still running after 3 s; reaps it.
    pub fn stop(&mut self) {
        if let Ok(None) = self.child.try_wait() {
            // SAFETY: plain syscall on a pid we spawned and have not reaped.
            unsafe { libc::kill(self.pid(), libc::SIGTERM) };
            if !self.wait_for_exit(Duration::from_secs(3)) {
                let _ = self.child.kill();
            }
        }
        let _ = self.child.wait();
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        self.stop();
    }
}

/// The clock mode of a loop run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LoopMode {
    /// The plant waits for each answer.
    Lockstep,
    /// The plant ticks at the rate, Hz.
    Realtime(f64),
}

/// One loop run.
#[derive(Debug, Clone)]
pub struct LoopSpec {
    /// Control law of the controller.
    pub law: ControlLaw,
    /// Clock mode.
    pub mode: LoopMode,
    /// Controller and this process busy-poll instead of waiting on events.
    pub spin: bool,
    /// Also start the recorder and the planner (fan-out).
    pub readers: bool,
    /// Measured loop latencies.
    pub samples: usize,
    /// Commands ignored first.
    pub warmup: usize,
    /// The plant's step rate in lockstep, Hz.
    pub lockstep_rate_hz: f64,
    /// CPUs to pin to: plant and this process on the first, controller on the second.
    pub pin: Vec<usize>,
    /// Where process logs (and the recorder's file) go.
    pub log_dir: PathBuf,
    /// Name of the run, used in log file names.
    pub tag: String,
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
    /// The extra readers that ran (fan-out), or why one did not.
    pub readers: Vec<String>,
}

/// The paper's task and the scenario file, if present in the source tree.
pub fn paper_task() -> Option<PathBuf> {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("tasks/paper-table2.toml");
    p.is_file().then_some(p)
}

/// `launch/scenarios/paper.toml`, if present in the source tree.
pub fn paper_scenario() -> Option<PathBuf> {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/paper.toml");
    p.is_file().then_some(p)
}

/// The first node of a task file, rad (the plant's `--q0`).
pub fn task_first_node_rad(task: &Path) -> Result<Vec<f64>, String> {
    let text = std::fs::read_to_string(task).map_err(|e| format!("{}: {e}", task.display()))?;
    let v: toml::Table = toml::from_str(&text).map_err(|e| format!("{}: {e}", task.display()))?;
    let node = v
        .get("node")
        .and_then(|n| n.as_array())
        .and_then(|a| a.first())
        .ok_or_else(|| format!("{}: no [[node]]", task.display()))?;
    let joints: Vec<f64> = node
        .get("joints")
        .and_then(|j| j.as_array())
        .ok_or_else(|| format!("{}: node 0 has no joints", task.display()))?
        .iter()
        .map(|x| x.as_float().or_else(|| x.as_integer().map(|i| i as f64)))
        .collect::<Option<_>>()
        .ok_or_else(|| format!("{}: node 0 joints are not numbers", task.display()))?;
    let deg = node.get("joints_unit").and_then(|u| u.as_str()) == Some("deg");
    Ok(joints
        .into_iter()
        .map(|q| if deg { q.to_radians() } else { q })
        .collect())
}

/// A quintic rest-to-rest move of `delta` rad per joint over `duration_s`, from `q0`.
pub fn move_trajectory(q0: &JointState, delta: f64, duration_s: f64, start_ns: u64) -> Trajectory {
    let n = q0.n();
    let mut t = Trajectory::empty(n);
    t.id = 1;
    t.start_ns = start_ns;
    t.n_segments = 1;
    t.durations[0] = duration_s;
    let tt = duration_s;
    for j in 0..n.min(MAX_JOINTS) {
        let c = &mut t.coeffs[0][j];
        c[0] = q0.q[j];
        c[3] = 10.0 * delta / tt.powi(3);
        c[4] = -15.0 * delta / tt.powi(4);
        c[5] = 6.0 * delta / tt.powi(5);
    }
    t
}

fn ipc<E: std::fmt::Debug>(what: &'static str) -> impl Fn(E) -> BenchRunError {
    move |e| BenchRunError::Ipc(format!("{what}: {e:?}"))
}

fn pin_to(pid: i32, cpu: usize) {
    for w in arm_runtime::realtime::pin_to_cpu(pid, cpu) {
        tracing::warn!("{w}");
    }
}

/// Lets this process run on every online CPU again (children inherit the mask, so a pinned
/// baseline must not leave the system under test squeezed onto one CPU).
pub fn unpin_self() {
    // SAFETY: plain sysconf query.
    let n = unsafe { libc::sysconf(libc::_SC_NPROCESSORS_ONLN) }.max(1) as usize;
    let _ = arm_runtime::realtime::apply(&arm_runtime::realtime::RtSettings {
        fifo_priority: None,
        cpus: (0..n).collect(),
        mlockall: false,
    });
}

fn to_args(v: &[&str]) -> Vec<String> {
    v.iter().map(|s| s.to_string()).collect()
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
    let mut ctrl_args = to_args(&["--domain", &d, "--scenario", &scenario_arg]);
    ctrl_args.extend(to_args(&["--law", spec.law.name()]));
    if spec.spin {
        ctrl_args.push("--spin".into());
        if lockstep {
            plant_args.push("--spin".into());
        }
    }

    let mut procs: Vec<Proc> = Vec::new();
    let mut planner_runs = false;
    if spec.readers {
        match find_binary("arm-recorder") {
            Ok(exe) => {
                let out = spec
                    .log_dir
                    .join(format!("{}-recording", spec.tag.replace('/', "_")));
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
    procs.push(Proc::spawn(
        controller_exe,
        &ctrl_args,
        &spec.log_dir,
        &spec.tag,
    )?);
    let ctrl_pid = procs.last().map(|p| p.pid());
    procs.push(Proc::spawn(
        plant_exe,
        &plant_args,
        &spec.log_dir,
        &spec.tag,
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
    let mut commands = 0usize;
    let mut last_state: Option<JointState> = Some(first);
    let mut measured_first: Option<JointState> = None;
    let mut polls = 0u32;
    while m.latency.len() < spec.samples as u64 {
        match &cmd_listener {
            None => std::thread::sleep(Duration::from_millis(1)),
            Some(_) if spec.spin => std::thread::yield_now(),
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
            if commands > spec.warmup {
                m.compute.record_ns(c.compute_ns);
                if c.state_publish_mono_ns > 0 {
                    m.reaction
                        .record_ns(c.publish_mono_ns.saturating_sub(c.state_publish_mono_ns));
                }
            }
            newest = Some(c);
        }
        if let (Some(c), false) = (newest, lockstep) {
            if commands > spec.warmup && c.state_publish_mono_ns > 0 {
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
            if lockstep && s.seq > spec.warmup as u64 && s.loop_latency_ns > 0 {
                let answered = last_state.is_some_and(|p| p.last_command_seq != s.last_command_seq);
                if answered && m.latency.len() < spec.samples as u64 {
                    m.latency.record_ns(s.loop_latency_ns);
                }
            }
            if commands > spec.warmup {
                if measured_first.is_none() {
                    measured_first = Some(s);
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
    for p in procs.iter_mut().rev() {
        p.stop();
    }
    Ok(m)
}

/// What the full-stack run measured.
#[derive(Debug, Clone, Default)]
pub struct StackMeasurement {
    /// Simulated seconds per wall second, first state to last.
    pub sim_speed: f64,
    /// Simulated seconds covered.
    pub sim_s: f64,
    /// Wall seconds taken.
    pub wall_s: f64,
    /// The loop period (spacing of consecutive states' publish stamps), ns.
    pub period: Latency,
    /// The planner's exit status.
    pub planner_exit: String,
    /// Processes that ran, or why one did not.
    pub processes: Vec<String>,
}

/// Runs planner, controller, plant (lockstep) and recorder on the paper task until the planner
/// gives its verdict, and measures the simulation speed. With `spin`, the plant and the
/// controller busy-poll for each other's messages (the others poll on timers). `pin`: the plant
/// on the first CPU, the controller on the second (or the first); the others are not pinned.
/// This process only polls the state channel every 20 ms (no event wake-ups), so it adds no
/// work to the loop.
pub fn run_full_stack(
    log_dir: &Path,
    rate_hz: f64,
    spin: bool,
    pin: &[usize],
    timeout: Duration,
) -> Result<StackMeasurement, BenchRunError> {
    let plant_exe = find_binary("arm-plant").map_err(BenchRunError::Skipped)?;
    let controller_exe = find_binary("arm-controller").map_err(BenchRunError::Skipped)?;
    let planner_exe = find_binary("arm-planner").map_err(BenchRunError::Skipped)?;
    let task = paper_task()
        .ok_or_else(|| BenchRunError::Skipped("launch/tasks/paper-table2.toml missing".into()))?;
    std::fs::create_dir_all(log_dir)
        .map_err(|e| BenchRunError::Io(format!("{}: {e}", log_dir.display())))?;
    unpin_self();
    let domain = Domain::unique("bench-st");
    let r = (|| {
        let mut m = StackMeasurement::default();
        let node = domain.node("bench").map_err(ipc("node"))?;
        let state_sub = services::joint_state(&node)
            .map_err(ipc("joint state"))?
            .subscriber_builder()
            .buffer_size(services::LOSSLESS_BUFFER)
            .create()
            .map_err(ipc("state subscriber"))?;
        let d = domain.name().to_string();
        let scenario = paper_scenario();
        let mut common = to_args(&["--domain", &d]);
        if let Some(s) = &scenario {
            common.extend(to_args(&["--scenario", &s.display().to_string()]));
        }
        let mut looped = common.clone();
        if spin {
            looped.push("--spin".into());
        }
        let q0: Vec<String> = task_first_node_rad(&task)
            .map_err(BenchRunError::Skipped)?
            .iter()
            .map(|q| format!("{q}"))
            .collect();
        let mut procs = Vec::new();
        match find_binary("arm-recorder") {
            Ok(exe) => {
                // The recorder takes no scenario: it records whatever the domain carries.
                let mut a = to_args(&["--domain", &d]);
                a.extend(to_args(&[
                    "--out",
                    &log_dir.join("stack-recording").display().to_string(),
                ]));
                procs.push(Proc::spawn(&exe, &a, log_dir, "stack")?);
                m.processes.push("recorder".into());
            }
            Err(e) => m.processes.push(format!("no recorder: {e}")),
        }
        let mut a = common.clone();
        a.extend(to_args(&["--task", &task.display().to_string()]));
        let mut planner = Proc::spawn(&planner_exe, &a, log_dir, "stack")?;
        procs.push(Proc::spawn(&controller_exe, &looped, log_dir, "stack")?);
        let ctrl_pid = procs.last().map(Proc::pid);
        let mut a = looped.clone();
        a.extend(to_args(&[
            "--mode",
            "lockstep",
            "--rate-hz",
            &rate_hz.to_string(),
        ]));
        a.push(format!("--q0={}", q0.join(",")));
        procs.push(Proc::spawn(&plant_exe, &a, log_dir, "stack")?);
        if let (Some(&p), Some(c), Some(plant)) = (pin.first(), ctrl_pid, procs.last()) {
            pin_to(plant.pid(), p);
            pin_to(c, pin.get(1).copied().unwrap_or(p));
        }
        m.processes
            .extend(["planner", "controller", "plant"].map(String::from));

        let deadline = monotonic_ns() + timeout.as_nanos() as u64;
        let mut first: Option<JointState> = None;
        let mut moving: Option<JointState> = None;
        let mut last: Option<JointState> = None;
        loop {
            while let Ok(Some(s)) = state_sub.receive() {
                let s: JointState = *s.payload();
                if first.is_none() {
                    first = Some(s);
                }
                // The loop runs once the controller answers state 0.
                if s.seq == 1 {
                    moving = Some(s);
                }
                if let Some(p) = last {
                    if s.seq == p.seq + 1 && moving.is_some() {
                        m.period
                            .record_ns(s.publish_mono_ns.saturating_sub(p.publish_mono_ns));
                    }
                }
                last = Some(s);
            }
            if let Some(why) = planner.exited() {
                m.planner_exit = why;
                break;
            }
            for p in procs.iter_mut() {
                if let Some(why) = p.exited() {
                    return Err(BenchRunError::Peer(why));
                }
            }
            if monotonic_ns() > deadline {
                return Err(BenchRunError::PeerTimeout(format!(
                    "the planner gave no verdict within {} s",
                    timeout.as_secs()
                )));
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        let (a, b) = match (moving.or(first), last) {
            (Some(a), Some(b)) if b.seq > a.seq => (a, b),
            _ => return Err(BenchRunError::Peer("the loop never ran".into())),
        };
        m.sim_s = (b.stamp_ns - a.stamp_ns) as f64 * 1e-9;
        m.wall_s = b.publish_mono_ns.saturating_sub(a.publish_mono_ns) as f64 * 1e-9;
        m.sim_speed = if m.wall_s > 0.0 {
            m.sim_s / m.wall_s
        } else {
            0.0
        };
        for p in procs.iter_mut().rev() {
            p.stop();
        }
        Ok(m)
    })();
    domain.remove_leftovers();
    r
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_benchmark_trajectory_is_valid_and_moves_by_delta() {
        let mut s = JointState::zeroed(6);
        s.q[2] = 0.5;
        let sut = move_trajectory(&s, 0.2, 2.0, 1_000);
        sut.validate().unwrap();
        let start = sut.sample(1_000);
        let end = sut.sample(1_000 + 2_000_000_000);
        assert!((start.q[2] - 0.5).abs() < 1e-12);
        assert!((end.q[2] - 0.7).abs() < 1e-9, "{}", end.q[2]);
        assert!(end.qd[2].abs() < 1e-9);
    }

    #[test]
    fn the_first_task_node_is_read_in_radians() {
        let dir = std::env::temp_dir().join(format!("arm-bench-task-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("t.toml");
        std::fs::write(&p, "[[node]]\njoints = [90, 0]\njoints_unit = \"deg\"\n").unwrap();
        let q = task_first_node_rad(&p).unwrap();
        assert!((q[0] - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        std::fs::write(&p, "name = 'x'\n").unwrap();
        assert!(task_first_node_rad(&p).unwrap_err().contains("no [[node]]"));
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_missing_binary_is_reported_with_where_it_was_looked_for() {
        let err = find_binary("arm-no-such-binary").unwrap_err();
        assert!(
            err.contains("arm-no-such-binary") && err.contains("PATH"),
            "{err}"
        );
    }
}
