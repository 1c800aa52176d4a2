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
//!
//! Files: this one (binaries, processes, the shared trajectory and task helpers),
//! `closed_loop.rs` (plant and controller, with readers: [`run_loop`]), `full_stack.rs`
//! (planner, controller, plant and recorder: [`run_full_stack`]).

mod canary;
mod closed_loop;
mod full_stack;
mod viewer_client;

pub use canary::{Canaries, MachineTicks, CANARY_FIFO};
pub use closed_loop::{run_loop, LoopMeasurement, LoopMode, LoopSpec, CONTROLLER_FIFO, PLANT_FIFO};
pub use full_stack::{run_full_stack, StackMeasurement};

use super::stats::Latency;
use super::BenchRunError;
use arm_interfaces::clock::monotonic_ns;
use arm_interfaces::{
    services, ControlLaw, Domain, JointCommand, JointState, LoopWait, Trajectory, MAX_JOINTS,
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

/// A spawned service process, stopped (SIGTERM, then SIGKILL after 3 s) on drop; it stops by
/// itself if this process dies ([`crate::bench::die_with_parent`]).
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
        Proc::spawn_with_env(exe, args, log_dir, tag, &[])
    }

    /// [`Proc::spawn`] with `env` added to the environment (real-time settings).
    pub fn spawn_with_env(
        exe: &Path,
        args: &[String],
        log_dir: &Path,
        tag: &str,
        env: &[(String, String)],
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
        let mut cmd = Command::new(exe);
        cmd.args(args)
            .envs(env.iter().map(|(k, v)| (k, v)))
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(file);
        crate::bench::die_with_parent(&mut cmd);
        let child = cmd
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

/// The scheduling policy of process (main thread) `pid`: true if SCHED_FIFO.
pub fn holds_fifo(pid: i32) -> bool {
    // SAFETY: plain query of another thread's policy; -1 (no such thread) is not FIFO.
    unsafe { libc::sched_getscheduler(pid) == libc::SCHED_FIFO }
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
