//! The process supervisor: spawn, wait for readiness, stream logs, watch, stop in order.
//!
//! Every child is started with `PR_SET_PDEATHSIG = SIGTERM`, so if the supervisor itself dies
//! (even by `kill -9`) its children are asked to stop and the loop-closing process goes to its
//! safe state. Each child's stdout and stderr are streamed with its name as a prefix, appended to
//! `<run_dir>/logs/<name>.log`, and the last lines are kept for error messages.
//!
//! Each supervisor makes a fresh [`LaunchKey`] and writes it as the first line of every child's
//! stdin (a pipe only the child reads), with `RBF_ARM_LAUNCH_KEY=stdin` telling the child to
//! read it: the key is never on a command line or in an environment, both of which any
//! process of the user can read in `/proc`. The controller signs its commands with it and the
//! supervisor its operator requests; the loop closer obeys nothing else.

use crate::profile::ProcessSpec;
use crate::CliError;
use arm_interfaces::auth::{KEY_ENV, KEY_FROM_STDIN};
use arm_interfaces::{services, Domain, LaunchKey};
use std::collections::VecDeque;
use std::io::{BufRead, BufReader, Write};
use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Lines of each child's log kept for error messages.
const TAIL_LINES: usize = 12;

/// A running child process.
pub struct ChildProc {
    /// Its name in the profile.
    pub name: String,
    child: Child,
    tail: Arc<Mutex<VecDeque<String>>>,
    status: Option<ExitStatus>,
    streams: Vec<std::thread::JoinHandle<()>>,
}

impl ChildProc {
    /// The process id.
    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// The last lines it printed.
    pub fn tail(&self) -> Vec<String> {
        self.tail
            .lock()
            .map(|t| t.iter().cloned().collect())
            .unwrap_or_default()
    }

    /// The exit status, if it has exited (reaps it, and waits for its last output lines).
    pub fn poll(&mut self) -> Option<ExitStatus> {
        if self.status.is_none() {
            if let Ok(Some(s)) = self.child.try_wait() {
                self.status = Some(s);
                // The pipes close with the process: collect what it printed last.
                for h in self.streams.drain(..) {
                    let _ = h.join();
                }
            }
        }
        self.status
    }

    fn signal(&self, sig: i32) {
        if self.status.is_none() {
            // SAFETY: plain kill(2) on our own child's pid.
            unsafe { libc::kill(self.child.id() as i32, sig) };
        }
    }
}

/// Describes an exit status for humans: `exit code 3 (peer lost)` (names from
/// [`arm_runtime::exit::TABLE`]) or `killed by signal 9 (SIGKILL)`.
pub fn describe_status(s: &ExitStatus) -> String {
    if let Some(code) = s.code() {
        match arm_runtime::exit::name(code) {
            Some(name) => format!("exit code {code} ({name})"),
            None => format!("exit code {code}"),
        }
    } else if let Some(sig) = s.signal() {
        let name = match sig {
            libc::SIGKILL => "SIGKILL",
            libc::SIGTERM => "SIGTERM",
            libc::SIGINT => "SIGINT",
            libc::SIGSEGV => "SIGSEGV",
            libc::SIGABRT => "SIGABRT",
            libc::SIGBUS => "SIGBUS",
            _ => "signal",
        };
        format!("killed by signal {sig} ({name})")
    } else {
        "unknown status".into()
    }
}

/// Starts, watches and stops the processes of one run.
pub struct Supervisor {
    children: Vec<ChildProc>,
    bin_dir: PathBuf,
    log_dir: PathBuf,
    echo: bool,
    key: LaunchKey,
}

impl Supervisor {
    /// A supervisor that finds binaries in `bin_dir` and writes logs to `log_dir`; `echo`
    /// streams children's output to the terminal too.
    pub fn new(bin_dir: PathBuf, log_dir: PathBuf, echo: bool) -> Result<Self, CliError> {
        std::fs::create_dir_all(&log_dir)
            .map_err(|e| CliError::output("create log directory", &log_dir, e))?;
        let key = LaunchKey::generate().map_err(|e| CliError::Failed(e.to_string()))?;
        Ok(Supervisor {
            children: Vec::new(),
            bin_dir,
            log_dir,
            echo,
            key,
        })
    }

    /// This launch's key (signs the supervisor's operator requests).
    pub fn key(&self) -> &LaunchKey {
        &self.key
    }

    /// The running (or exited, not yet removed) children.
    pub fn children(&mut self) -> &mut [ChildProc] {
        &mut self.children
    }

    /// Spawns one process with already-expanded arguments and extra environment.
    pub fn spawn(
        &mut self,
        spec: &ProcessSpec,
        args: &[String],
        env: &[(String, String)],
    ) -> Result<u32, CliError> {
        let exe = self.bin_dir.join(&spec.binary);
        if !exe.is_file() {
            return Err(CliError::Failed(format!(
                "binary '{}' for process '{}' not found (build with `cargo build --release --bins`, or use ./launch/arm which does)",
                exe.display(),
                spec.name
            )));
        }
        let mut cmd = Command::new(&exe);
        cmd.args(args)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped());
        for (k, v) in env {
            cmd.env(k, v);
        }
        cmd.env(KEY_ENV, KEY_FROM_STDIN);
        // SAFETY: only async-signal-safe calls between fork and exec.
        unsafe {
            cmd.pre_exec(|| {
                libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM);
                // Children ignore the terminal's Ctrl-C; the supervisor stops them in order.
                libc::setpgid(0, 0);
                Ok(())
            });
        }
        let mut child = cmd.spawn().map_err(|e| {
            CliError::Failed(format!(
                "cannot start '{}' ({}): {e}",
                spec.name,
                exe.display()
            ))
        })?;
        let pid = child.id();
        if let Some(mut stdin) = child.stdin.take() {
            // 33 bytes into an empty pipe never block; the pipe closes here (EOF after it).
            let _ = writeln!(stdin, "{}", self.key.to_hex());
        }
        let tail = Arc::new(Mutex::new(VecDeque::with_capacity(TAIL_LINES)));
        let log_path = self.log_dir.join(format!("{}.log", spec.name));
        let log = Arc::new(Mutex::new(
            std::fs::OpenOptions::new()
                .create(true)
                .append(true)
                .open(&log_path)
                .map_err(|e| CliError::output("write log", &log_path, e))?,
        ));
        let mut streams = Vec::new();
        if let Some(out) = child.stdout.take() {
            streams.push(stream(
                out,
                &spec.name,
                tail.clone(),
                log.clone(),
                self.echo,
            ));
        }
        if let Some(err) = child.stderr.take() {
            streams.push(stream(err, &spec.name, tail.clone(), log, self.echo));
        }
        self.children.push(ChildProc {
            name: spec.name.clone(),
            child,
            tail,
            status: None,
            streams,
        });
        Ok(pid)
    }

    /// Waits until `spec`'s readiness condition holds, the child exits (an error naming it and
    /// its last log lines), `stop` is set, or `timeout` passes (an error naming it).
    pub fn wait_ready(
        &mut self,
        spec: &ProcessSpec,
        domain: &Domain,
        ready_file: Option<&Path>,
        timeout: Duration,
        stop: &arm_runtime::StopFlag,
    ) -> Result<(), CliError> {
        let node = domain
            .node("arm-ready-probe")
            .map_err(|e| CliError::ipc("node 'arm-ready-probe'", e))?;
        let t0 = Instant::now();
        loop {
            if let Some(c) = self.children.iter_mut().find(|c| c.name == spec.name) {
                if let Some(s) = c.poll() {
                    return Err(CliError::PeerLost(format!(
                        "process '{}' exited before it was ready ({}); last lines of its log:\n{}",
                        spec.name,
                        describe_status(&s),
                        indent(&c.tail())
                    )));
                }
            }
            let ready = match (&spec.ready_service, ready_file) {
                (Some(svc), _) => services::exists(&node, svc),
                (None, Some(f)) => f.exists(),
                (None, None) => true,
            };
            if ready {
                return Ok(());
            }
            if stop.is_set() {
                return Err(CliError::Interrupted(format!(
                    "while waiting for '{}' to be ready",
                    spec.name
                )));
            }
            if t0.elapsed() > timeout {
                let what = spec
                    .ready_service
                    .clone()
                    .map(|s| format!("service '{s}' did not appear"))
                    .unwrap_or_else(|| "its ready file did not appear".into());
                let tail = self
                    .children
                    .iter()
                    .find(|c| c.name == spec.name)
                    .map(|c| c.tail())
                    .unwrap_or_default();
                return Err(CliError::PeerLost(format!(
                    "process '{}' was not ready within {:.1} s: {what}; last lines of its log:\n{}",
                    spec.name,
                    timeout.as_secs_f64(),
                    indent(&tail)
                )));
            }
            std::thread::sleep(Duration::from_millis(2));
        }
    }

    /// The first child that has exited since the last call, with its status.
    pub fn next_exit(&mut self, already: &[String]) -> Option<(String, ExitStatus, Vec<String>)> {
        for c in self.children.iter_mut() {
            if already.contains(&c.name) {
                continue;
            }
            if let Some(s) = c.poll() {
                return Some((c.name.clone(), s, c.tail()));
            }
        }
        None
    }

    /// Stops the children in `order`: SIGTERM, up to `grace` each, then SIGKILL. Returns each
    /// child's exit status.
    pub fn stop(&mut self, order: &[String], grace: Duration) -> Vec<(String, ExitStatus)> {
        let mut out = Vec::new();
        for name in order {
            let Some(c) = self.children.iter_mut().find(|c| &c.name == name) else {
                continue;
            };
            c.signal(libc::SIGTERM);
            let t0 = Instant::now();
            while c.poll().is_none() && t0.elapsed() < grace {
                std::thread::sleep(Duration::from_millis(1));
            }
            if c.poll().is_none() {
                c.signal(libc::SIGKILL);
                let _ = c.child.wait().map(|s| c.status = Some(s));
            }
            if let Some(s) = c.status {
                out.push((c.name.clone(), s));
            }
        }
        out
    }
}

impl Drop for Supervisor {
    fn drop(&mut self) {
        for c in self.children.iter_mut() {
            if c.poll().is_none() {
                c.signal(libc::SIGKILL);
                let _ = c.child.wait();
            }
        }
    }
}

fn stream<R: std::io::Read + Send + 'static>(
    reader: R,
    name: &str,
    tail: Arc<Mutex<VecDeque<String>>>,
    log: Arc<Mutex<std::fs::File>>,
    echo: bool,
) -> std::thread::JoinHandle<()> {
    let name = name.to_string();
    std::thread::spawn(move || {
        for line in BufReader::new(reader).lines().map_while(Result::ok) {
            if let Ok(mut f) = log.lock() {
                let _ = writeln!(f, "{line}");
            }
            if echo {
                crate::progress::echo_named(&name, &line);
            }
            if let Ok(mut t) = tail.lock() {
                if t.len() == TAIL_LINES {
                    t.pop_front();
                }
                t.push_back(line);
            }
        }
    })
}

/// Indents log lines for an error message.
pub fn indent(lines: &[String]) -> String {
    if lines.is_empty() {
        return "    (no output)".into();
    }
    lines
        .iter()
        .map(|l| format!("    {l}"))
        .collect::<Vec<_>>()
        .join("\n")
}
