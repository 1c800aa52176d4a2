//! The `arm-bridge` process end to end: the real binary on the emulated cabinet (six emulated
//! CiA 402 drives in front of the paper6 arm's rigid-body dynamics), over real iceoryx2 in a
//! unique domain, with an in-test controller that answers every state with the gravity torque.

use arm_interfaces::{
    services, ControlLaw, Domain, FaultCode, JointCommand, JointState, LaunchKey, OperatorCommand,
    OperatorRequest, StatusBits,
};
use arm_model::{JointVector, Robot};
use std::process::{Child, Command};
use std::time::{Duration, Instant};

/// Hang guard only (never asserted as a performance bound).
const HANG_GUARD: Duration = Duration::from_secs(60);

struct Bridge {
    child: Child,
    domain: Domain,
    _dir: tempfile::TempDir,
}

impl Drop for Bridge {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
        self.domain.remove_leftovers();
    }
}

fn spawn(tag: &str) -> Bridge {
    spawn_keyed(tag, None)
}

/// Spawns the bridge as the supervisor does when `key` is given: the key on its stdin.
fn spawn_keyed(tag: &str, key: Option<LaunchKey>) -> Bridge {
    let domain = Domain::unique(tag);
    let dir = tempfile::tempdir().unwrap();
    let scenario = dir.path().join("scenario.toml");
    std::fs::write(
        &scenario,
        "robot = \"paper6\"\n[plant]\ninitial = { q_rad = [0.0, 0.3, -0.3, 0.0, 0.2, 0.0] }\n",
    )
    .unwrap();
    let cabinet = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../launch/cabinets/emulated.toml"
    );
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_arm-bridge"));
    cmd.args([
        "--domain",
        domain.name(),
        "--cabinet",
        cabinet,
        "--scenario",
    ])
    .arg(&scenario);
    if key.is_some() {
        cmd.env(
            arm_interfaces::auth::KEY_ENV,
            arm_interfaces::auth::KEY_FROM_STDIN,
        )
        .stdin(std::process::Stdio::piped());
    }
    let mut child = cmd.spawn().unwrap();
    if let (Some(k), Some(mut stdin)) = (&key, child.stdin.take()) {
        use std::io::Write;
        writeln!(stdin, "{}", k.to_hex()).unwrap();
    }
    Bridge {
        child,
        domain,
        _dir: dir,
    }
}

/// The bridge's states, as seen by a test controller that answers each one.
struct Peer {
    robot: Robot,
    node: iceoryx2::prelude::Node<iceoryx2::prelude::ipc::Service>,
    state_sub:
        iceoryx2::port::subscriber::Subscriber<iceoryx2::prelude::ipc::Service, JointState, ()>,
    cmd_pub:
        iceoryx2::port::publisher::Publisher<iceoryx2::prelude::ipc::Service, JointCommand, ()>,
    op_pub:
        iceoryx2::port::publisher::Publisher<iceoryx2::prelude::ipc::Service, OperatorRequest, ()>,
    listener: iceoryx2::port::listener::Listener<iceoryx2::prelude::ipc::Service>,
    seq: u64,
    /// Signs the answers (the launch's key, as the launched controller has it).
    key: Option<LaunchKey>,
    /// Also sends, after each answer, an unsigned command with this much more torque on
    /// joint 2 and a `seq` far ahead (a foreign stream).
    forge_nm: Option<f64>,
}

/// Retries `f` while the bridge process creates the same services (open-or-create races).
fn retry<T, E: std::fmt::Debug>(what: &str, mut f: impl FnMut() -> Result<T, E>) -> T {
    let start = Instant::now();
    loop {
        match f() {
            Ok(v) => return v,
            Err(e) => {
                assert!(start.elapsed() < HANG_GUARD, "{what}: {e:?}");
                std::thread::sleep(Duration::from_millis(20));
            }
        }
    }
}

impl Peer {
    fn new(domain: &Domain) -> Peer {
        let node = domain.node("test-controller").unwrap();
        let state_sub = retry("state subscriber", || {
            services::joint_state(&node)
                .map_err(|e| format!("{e:?}"))?
                .subscriber_builder()
                .buffer_size(services::LOSSLESS_BUFFER)
                .create()
                .map_err(|e| format!("{e:?}"))
        });
        let cmd_pub = retry("command publisher", || {
            services::joint_command(&node)
                .map_err(|e| format!("{e:?}"))?
                .publisher_builder()
                .create()
                .map_err(|e| format!("{e:?}"))
        });
        let op_pub = retry("operator publisher", || {
            services::operator(&node)
                .map_err(|e| format!("{e:?}"))?
                .publisher_builder()
                .create()
                .map_err(|e| format!("{e:?}"))
        });
        let listener = retry("state listener", || {
            services::event(&node, services::JOINT_STATE)
                .map_err(|e| format!("{e:?}"))?
                .listener_builder()
                .create()
                .map_err(|e| format!("{e:?}"))
        });
        Peer {
            robot: Robot::builtin("paper6").unwrap(),
            node,
            state_sub,
            cmd_pub,
            op_pub,
            listener,
            seq: 0,
            key: None,
            forge_nm: None,
        }
    }

    /// Waits for new states, answers the newest with the gravity torque, returns all received.
    fn step(&mut self) -> Vec<JointState> {
        let _ = self.listener.timed_wait(|_| {}, Duration::from_millis(100));
        let mut got = vec![];
        while let Ok(Some(s)) = self.state_sub.receive() {
            got.push(*s.payload());
        }
        if let Some(s) = got.last() {
            let mut q = JointVector::zeros();
            q.as_mut_slice()[..6].copy_from_slice(&s.q[..6]);
            let g = arm_model::dynamics::gravity(&self.robot, &q);
            self.seq += 1;
            let mut c = JointCommand::zeroed(6, ControlLaw::PdGravity);
            c.seq = self.seq;
            c.state_seq = s.seq;
            c.state_stamp_ns = s.stamp_ns;
            c.state_publish_mono_ns = s.publish_mono_ns;
            c.publish_mono_ns = arm_interfaces::clock::monotonic_ns();
            c.tau[..6].copy_from_slice(&g.as_slice()[..6]);
            let mut forged = c;
            if let Some(k) = &self.key {
                k.sign_command(&mut c);
            }
            let _ = self.cmd_pub.send_copy(c);
            if let Some(extra) = self.forge_nm {
                forged.seq += 1_000_000;
                forged.tau[1] += extra;
                let _ = self.cmd_pub.send_copy(forged);
            }
        }
        got
    }

    fn until(&mut self, what: &str, mut pred: impl FnMut(&JointState) -> bool) -> JointState {
        let start = Instant::now();
        loop {
            if let Some(s) = self.step().into_iter().find(|s| pred(s)) {
                return s;
            }
            assert!(start.elapsed() < HANG_GUARD, "never saw: {what}");
        }
    }

    fn operator(&mut self, cmd: OperatorCommand) {
        self.op_pub.send_copy(OperatorRequest::new(1, cmd)).unwrap();
    }
}

/// The bridge starts disabled (holding, `NotEnabled`) however long commands flow; an operator
/// Enable brings the drives up; SIGTERM then runs quick stop → disable and the process exits 0,
/// its last states showing the drives disabled with `StopRequested`.
#[test]
fn bridge_starts_disabled_enables_on_request_and_stops_cleanly_on_sigterm() {
    let mut sut = spawn("brt");
    let mut peer = Peer::new(&sut.domain);
    let _ = &peer.node;
    // Disabled while commands flow.
    let first = peer.until("a first state", |_| true);
    assert!(first
        .status_bits()
        .has(StatusBits::HOLDING | StatusBits::SIMULATED));
    let mut seen = 0;
    while seen < 200 {
        for s in peer.step() {
            seen += 1;
            assert!(
                !s.status_bits().has(StatusBits::ENABLED),
                "enabled on its own"
            );
            assert_eq!(s.fault(), Some(FaultCode::NotEnabled));
        }
    }
    peer.operator(OperatorCommand::Enable);
    let enabled = peer.until("enabled", |s| s.status_bits().has(StatusBits::ENABLED));
    assert_eq!(enabled.fault(), Some(FaultCode::None));
    // Run enabled for a while: commands accepted, no fault.
    let later = peer.until("200 states after enable", |s| s.seq > enabled.seq + 200);
    assert!(
        later.status_bits().has(StatusBits::ENABLED),
        "{}",
        later.status_bits().describe()
    );
    assert!(later.last_command_seq != u64::MAX);
    // SIGTERM.
    // SAFETY: plain kill(2) on our own child's pid.
    unsafe { libc::kill(sut.child.id() as i32, libc::SIGTERM) };
    let stopping = peer.until("the quick stop", |s| {
        s.status_bits().has(StatusBits::QUICK_STOPPED)
            && s.fault() == Some(FaultCode::StopRequested)
    });
    assert!(!stopping.status_bits().has(StatusBits::ENABLED));
    let start = Instant::now();
    let status = loop {
        peer.step();
        if let Some(st) = sut.child.try_wait().unwrap() {
            break st;
        }
        assert!(
            start.elapsed() < HANG_GUARD,
            "bridge did not exit after SIGTERM"
        );
    };
    assert_eq!(status.code(), Some(0));
    let mut last = stopping;
    for s in peer.step() {
        last = s;
    }
    assert!(last.status_bits().has(StatusBits::HOLDING));
    assert!(!last
        .status_bits()
        .has(StatusBits::QUICK_STOPPED | StatusBits::ENABLED));
    assert_eq!(last.fault(), Some(FaultCode::StopRequested));
}

/// With the launch's key, forged enable/reset requests leave the drives disabled, and a
/// valid-looking foreign command stream (right stamps, seq ahead, finite torque) never
/// reaches them: it latches `foreign-commands`.
#[test]
fn with_a_launch_key_forged_requests_and_a_foreign_stream_never_reach_the_drives() {
    let key = LaunchKey::generate().unwrap();
    let sut = spawn_keyed("brk", Some(key));
    let mut peer = Peer::new(&sut.domain);
    peer.key = Some(key);
    let mut seen = 0;
    let mut i = 0;
    while seen < 200 {
        let c = [OperatorCommand::Enable, OperatorCommand::Reset][i % 2];
        peer.op_pub
            .send_copy(OperatorRequest::new(i as u64, c))
            .unwrap();
        i += 1;
        for s in peer.step() {
            seen += 1;
            assert!(
                !s.status_bits().has(StatusBits::ENABLED),
                "a forged request enabled the drives"
            );
        }
    }
    let mut enable = OperatorRequest::new(1_000, OperatorCommand::Enable);
    key.sign_operator(&mut enable);
    peer.op_pub.send_copy(enable).unwrap();
    let enabled = peer.until("enabled by the signed request", |s| {
        s.status_bits().has(StatusBits::ENABLED)
    });
    let running = peer.until("100 states enabled", |s| s.seq > enabled.seq + 100);
    assert_eq!(running.fault(), Some(FaultCode::None));
    // The forged extra pushes away from zero, so that the quick stop the latch starts (torque
    // toward 0) can never look like it.
    let robot = Robot::builtin("paper6").unwrap();
    let gravity = |s: &JointState| {
        let mut q = JointVector::zeros();
        q.as_mut_slice()[..6].copy_from_slice(&s.q[..6]);
        arm_model::dynamics::gravity(&robot, &q)[1]
    };
    let push = 30.0_f64.copysign(gravity(&running));
    peer.forge_nm = Some(push);
    let latched = peer.until("the foreign stream latched", |s| {
        let g = gravity(s);
        assert!(
            (s.tau_measured[1] - g) * push.signum() < 15.0,
            "a foreign torque reached joint 2: {} N·m, gravity {g} N·m",
            s.tau_measured[1]
        );
        s.fault() == Some(FaultCode::ForeignCommands)
    });
    assert!(latched.status_bits().has(StatusBits::FAULT));
}

/// A bad cabinet file is refused before anything starts, with the field named, exit code 2.
#[test]
fn a_bad_cabinet_file_is_refused_with_the_field_named() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad.toml");
    let good = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../launch/cabinets/emulated.toml"
    ))
    .unwrap();
    std::fs::write(
        &path,
        good.replace("gear_ratio = 53.7063", "gear_ratio = 0.0"),
    )
    .unwrap();
    let domain = Domain::unique("brb");
    let out = Command::new(env!("CARGO_BIN_EXE_arm-bridge"))
        .args(["--domain", domain.name(), "--cabinet"])
        .arg(&path)
        .output()
        .unwrap();
    domain.remove_leftovers();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("axis[2].gear_ratio"), "{err}");
}
