//! # arm-tests: end-to-end tests that start the real binaries
//!
//! The harness gives each test its own iceoryx2 domain and temporary directory, finds the
//! binaries of the workspace (building them once if they are missing), and cleans up — every
//! process it started and every shared-memory file of its domain — when the test ends.
#![warn(missing_docs)]

use arm_interfaces::Domain;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output};
use std::sync::Once;
use std::time::{Duration, Instant};

/// The workspace root.
pub fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ is inside the workspace")
        .to_path_buf()
}

/// The directory of the workspace's binaries for this build profile.
pub fn bin_dir() -> PathBuf {
    // current_exe: target/<profile>/deps/e2e-<hash>
    let exe = std::env::current_exe().expect("test executable path");
    exe.parent()
        .and_then(Path::parent)
        .expect("target/<profile>/deps")
        .to_path_buf()
}

/// The path of one of the workspace's binaries (`arm`, `arm-plant`, …); builds all binaries
/// once if it is missing (`cargo test -p arm-tests` alone does not build other packages' bins).
pub fn bin(name: &str) -> PathBuf {
    static BUILD: Once = Once::new();
    let path = bin_dir().join(name);
    if !path.is_file() {
        BUILD.call_once(|| {
            let release = bin_dir().ends_with("release");
            let mut cmd = Command::new(env!("CARGO"));
            cmd.args(["build", "--bins", "--workspace"])
                .current_dir(workspace_root());
            if release {
                cmd.arg("--release");
            }
            let status = cmd.status().expect("cargo build --bins");
            assert!(status.success(), "building the binaries failed");
        });
    }
    assert!(path.is_file(), "binary {} not found", path.display());
    path
}

/// One test's world: a fresh domain, a temporary directory, and the children it started.
pub struct World {
    /// The domain of this test.
    pub domain: Domain,
    /// A temporary directory removed at the end.
    pub dir: tempfile::TempDir,
    children: Vec<Child>,
    // Held for the world's life: shared by every test, exclusive for [`World::alone`].
    _turn: Turn,
}

/// Tests of the same binary run in parallel; one whose figures depend on the wall clock (a
/// realtime run held to accuracy floors) takes the machine alone. Cargo runs the test binaries
/// one after the other, so this orders every test that could load the machine meanwhile.
static MACHINE: std::sync::RwLock<()> = std::sync::RwLock::new(());

#[allow(dead_code)] // held, never read
enum Turn {
    Shared(std::sync::RwLockReadGuard<'static, ()>),
    Alone(std::sync::RwLockWriteGuard<'static, ()>),
}

impl World {
    /// A fresh world tagged with the test's name.
    pub fn new(tag: &str) -> Self {
        let turn = Turn::Shared(MACHINE.read().unwrap_or_else(|p| p.into_inner()));
        World::with_turn(tag, turn)
    }

    /// A fresh world that runs once every other test of this binary has finished, and keeps
    /// the machine to itself until it is dropped: for realtime runs held to accuracy floors.
    pub fn alone(tag: &str) -> Self {
        let turn = Turn::Alone(MACHINE.write().unwrap_or_else(|p| p.into_inner()));
        World::with_turn(tag, turn)
    }

    fn with_turn(tag: &str, turn: Turn) -> Self {
        World {
            domain: Domain::unique(tag),
            dir: tempfile::tempdir().expect("temp dir"),
            children: Vec::new(),
            _turn: turn,
        }
    }

    /// `arm` with `--domain` set: call `.args(...)` then run it.
    pub fn arm(&self) -> Command {
        let mut c = Command::new(bin("arm"));
        c.env("RBF_ARM_HOME", workspace_root());
        c.current_dir(self.dir.path());
        c
    }

    /// Arguments `--domain <this domain> --out <tmp>/runs`.
    pub fn launch_args(&self) -> Vec<String> {
        vec![
            "--domain".into(),
            self.domain.name().into(),
            "--out".into(),
            self.dir.path().join("runs").display().to_string(),
        ]
    }

    /// Runs `arm launch sim --quiet --no-report` in this world and waits for it to end.
    pub fn launch_sim(&self) -> Output {
        self.arm()
            .args(["launch", "sim", "--quiet", "--no-report"])
            .args(self.launch_args())
            .output()
            .expect("arm launch sim")
    }

    /// Starts a command and keeps it to be killed at the end if still running.
    pub fn spawn(&mut self, mut cmd: Command) -> &mut Child {
        let child = cmd.spawn().expect("spawn");
        self.children.push(child);
        self.children.last_mut().unwrap()
    }

    /// The children started with [`World::spawn`].
    pub fn children_mut(&mut self) -> &mut Vec<Child> {
        &mut self.children
    }

    /// The run directories created under `<tmp>/runs`.
    pub fn run_dirs(&self) -> Vec<PathBuf> {
        let mut v: Vec<PathBuf> = std::fs::read_dir(self.dir.path().join("runs"))
            .map(|r| r.flatten().map(|e| e.path()).collect())
            .unwrap_or_default();
        v.sort();
        v
    }

    /// Pid of the live node named `name` in this domain, waiting up to `timeout`.
    pub fn wait_for_node(&self, name: &str, timeout: Duration) -> Option<i32> {
        let t0 = Instant::now();
        while t0.elapsed() < timeout {
            if let Some(n) = self
                .domain
                .nodes()
                .into_iter()
                .find(|n| n.alive && n.name == name)
            {
                return n.pid;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        None
    }
}

impl Drop for World {
    fn drop(&mut self) {
        for c in self.children.iter_mut() {
            let _ = c.kill();
            let _ = c.wait();
        }
        // A killed supervisor's children die after it. Removing the domain while one of them
        // still tears its node down left the domain's directories behind (re-created after the
        // removal): wait until no process of the domain is alive (10 s at most) first.
        let deadline = Instant::now() + Duration::from_secs(10);
        while Instant::now() < deadline
            && self
                .domain
                .nodes()
                .iter()
                .any(|n| n.alive && n.pid.is_some_and(process_alive))
        {
            std::thread::sleep(Duration::from_millis(20));
        }
        self.domain.remove_leftovers();
    }
}

impl World {
    /// Runs `arm launch <profile> --quiet <args>` and checks that it was refused: exit 2, every
    /// word of `expect` in its output, no node in the domain and no run directory.
    pub fn assert_refused(&self, profile: &str, args: &[String], expect: &[&str]) {
        let out = self
            .arm()
            .args(["launch", profile, "--quiet"])
            .args(args)
            .args(self.launch_args())
            .output()
            .unwrap();
        let msg = text(&out);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {msg}");
        for e in expect {
            assert!(msg.contains(e), "{args:?}: expected '{e}' in: {msg}");
        }
        assert!(
            self.domain.nodes().is_empty(),
            "{args:?}: a process was started"
        );
        assert!(
            self.run_dirs().is_empty(),
            "{args:?}: a run directory was created"
        );
    }
}

/// Asserts that two recordings hold the same joint states and commands, message by message
/// (everything but the wall-clock stamps and the measured latencies and compute times).
pub fn assert_same_states_and_commands(
    a: &arm_analysis::mcap_read::Run,
    b: &arm_analysis::mcap_read::Run,
) {
    use arm_interfaces::JointState;
    assert_eq!(a.states.len(), b.states.len(), "state counts");
    assert_eq!(a.commands.len(), b.commands.len(), "command counts");
    for (x, y) in a.states.iter().zip(&b.states) {
        let strip = |s: &JointState| JointState {
            publish_mono_ns: 0,
            loop_latency_ns: 0,
            ..*s
        };
        assert_eq!(strip(&x.msg), strip(&y.msg), "state {}", x.msg.seq);
    }
    for (x, y) in a.commands.iter().zip(&b.commands) {
        let (x, y) = (&x.msg, &y.msg);
        assert_eq!((x.seq, x.state_seq), (y.seq, y.state_seq));
        assert_eq!(x.tau, y.tau, "command {}", x.seq);
    }
}

/// The paper scenario written into `w`'s directory as `name`, its task path made absolute, with
/// `top_level` lines added among its top-level keys and `tables` appended at the end.
pub fn paper_scenario(w: &World, name: &str, top_level: &str, tables: &str) -> PathBuf {
    let root = workspace_root();
    let paper = std::fs::read_to_string(root.join("launch/scenarios/paper.toml")).unwrap();
    let task = root.join("launch/tasks/paper-table2.toml");
    let text = paper.replacen(
        "task = \"../tasks/paper-table2.toml\"",
        &format!("task = \"{}\"\n{top_level}", task.display()),
        1,
    );
    assert_ne!(text, paper, "the task line was found");
    let path = w.dir.path().join(name);
    std::fs::write(&path, text + "\n" + tables).unwrap();
    path
}

/// stdout + stderr of an output as one string, for assertions and failure messages.
pub fn text(out: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

/// True if a process with this pid still exists (and is not a zombie).
pub fn process_alive(pid: i32) -> bool {
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        Ok(s) => !s.contains(") Z "),
        Err(_) => false,
    }
}

/// Sends a signal to a pid.
pub fn signal(pid: i32, sig: i32) {
    // SAFETY: kill(2).
    unsafe { libc::kill(pid, sig) };
}

/// Waits for a spawned child with piped output and collects it.
pub fn wait_output(child: &mut Child) -> Output {
    use std::io::Read;
    let mut stdout = Vec::new();
    let mut stderr = Vec::new();
    if let Some(mut o) = child.stdout.take() {
        let _ = o.read_to_end(&mut stdout);
    }
    if let Some(mut e) = child.stderr.take() {
        let _ = e.read_to_end(&mut stderr);
    }
    let status = child.wait().expect("wait");
    Output {
        status,
        stdout,
        stderr,
    }
}
