//! [`run_full_stack`]: planner, controller, plant (lockstep) and recorder on the paper task,
//! measured as simulated seconds per wall second.

use super::*;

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
    /// The simulated time at the end of the longest period, s (where the stall was).
    pub longest_at_s: f64,
}

/// Runs planner, controller, plant (lockstep) and recorder on the paper task until the planner
/// gives its verdict, and measures the simulation speed. `wait`: how the plant and the
/// controller wait for each other's messages (the others poll on timers). `pin`: the plant
/// on the first CPU, the controller on the second (or the first); the others are not pinned.
/// This process only polls the state channel every 20 ms (no event wake-ups), so it adds no
/// work to the loop. `stop` (SIGINT/SIGTERM) ends it with [`BenchRunError::Interrupted`].
pub fn run_full_stack(
    log_dir: &Path,
    rate_hz: f64,
    wait: LoopWait,
    pin: &[usize],
    timeout: Duration,
    stop: &arm_runtime::StopFlag,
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
        looped.extend(to_args(&["--wait", wait.name()]));
        let q0: Vec<String> = task_first_node_rad(&task)
            .map_err(BenchRunError::Skipped)?
            .iter()
            .map(|q| format!("{q}"))
            .collect();
        let mut procs = Vec::new();
        match find_binary("arm-recorder") {
            Ok(exe) => {
                // The recorder takes no scenario: it records whatever the domain carries.
                // The bench's own scratch recording: a new one each run (the recorder never
                // overwrites a file).
                let recording = log_dir.join("stack-recording");
                let _ = std::fs::remove_file(&recording);
                let mut a = to_args(&["--domain", &d]);
                a.extend(to_args(&["--out", &recording.display().to_string()]));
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
            // The plant starts disabled; in lockstep time stands still until it is enabled.
            "--auto-enable",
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
        let mut longest = 0u64;
        loop {
            while let Ok(Some(s)) = state_sub.receive() {
                let s: JointState = *s.payload();
                if first.is_none() {
                    first = Some(s);
                }
                // The loop runs once the controller answers state 0 (with the plan: the gap
                // before state 1 is the start-up, not a period, as `sim_speed` counts it).
                if let Some(p) = last {
                    if s.seq == p.seq + 1 && moving.is_some() {
                        let period = s.publish_mono_ns.saturating_sub(p.publish_mono_ns);
                        m.period.record_ns(period);
                        if period > longest {
                            longest = period;
                            m.longest_at_s = s.stamp_ns as f64 * 1e-9;
                        }
                    }
                }
                if s.seq == 1 {
                    moving = Some(s);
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
            if stop.is_set() {
                return Err(BenchRunError::Interrupted);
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
