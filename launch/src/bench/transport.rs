//! Transport baselines: a two-process ping-pong with the project's real messages
//! ([`JointState`] out, [`JointCommand`] back) over iceoryx2 (publish + Notifier with the peer
//! in `Listener::timed_wait`, or busy-poll on both sides), a Unix datagram socket pair and UDP
//! on loopback.
//!
//! The measuring side ([`ping_pong`]) stamps `CLOCK_MONOTONIC` just before it sends state `k`
//! and again when the command answering `k` (`state_seq == k`) is in hand; the difference is
//! one round trip. The peer ([`run_peer`], the hidden `arm bench-peer` command, a separate
//! process started from the same executable) echoes each state as a command. State
//! `seq == u64::MAX` tells the peer to quit; a peer also quits after [`PEER_IDLE`] without a
//! message, so it never outlives a crashed parent.

use super::stats::Latency;
use super::BenchRunError;
use arm_interfaces::clock::monotonic_ns;
use arm_interfaces::{services, wait, ControlLaw, Domain, JointCommand, JointState, LoopWait};
use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::ipc;
use std::os::unix::net::UnixDatagram;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::Duration;

/// A peer quits after this long without a message.
pub const PEER_IDLE: Duration = Duration::from_secs(5);
/// The measuring side gives up on an answer after this long.
const ANSWER_TIMEOUT: Duration = Duration::from_secs(5);
/// `seq` of the state that tells the peer to quit.
const QUIT: u64 = u64::MAX;
/// Joints in the benchmark messages (the paper's 6-axis arm).
const JOINTS: usize = 6;

/// A transport under test.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Transport {
    /// iceoryx2 publish + Notifier; both sides block in `Listener::timed_wait`.
    IoxEvent,
    /// iceoryx2 publish; both sides busy-poll `Subscriber::receive`.
    IoxSpin,
    /// iceoryx2 publish; each side polls for `ADAPTIVE_SPIN_NS` after its publish, then
    /// blocks in `Listener::timed_wait`; an answer inside the peer's window is not notified
    /// (`arm_interfaces::wait`, as plant and controller do).
    IoxAdaptive,
    /// A pair of bound Unix datagram sockets, blocking reads.
    Uds,
    /// UDP on 127.0.0.1, blocking reads.
    Udp,
}

impl Transport {
    /// The path name in the results (`iox/event`, `iox/spin`, `uds`, `udp`).
    pub fn path(self) -> &'static str {
        match self {
            Transport::IoxEvent => "iox/event",
            Transport::IoxSpin => "iox/spin",
            Transport::IoxAdaptive => "iox/adaptive",
            Transport::Uds => "uds",
            Transport::Udp => "udp",
        }
    }

    /// The wait strategy (`event`, `spin`, `adaptive`, `blocking`).
    pub fn wait(self) -> &'static str {
        match self.loop_wait() {
            Some(w) => w.name(),
            None => "blocking",
        }
    }

    /// The iceoryx2 paths' wait strategy.
    pub fn loop_wait(self) -> Option<LoopWait> {
        match self {
            Transport::IoxEvent => Some(LoopWait::Event),
            Transport::IoxSpin => Some(LoopWait::Spin),
            Transport::IoxAdaptive => Some(LoopWait::Adaptive),
            Transport::Uds | Transport::Udp => None,
        }
    }

    /// The iceoryx2 ping-pong of a wait strategy.
    pub fn iox(wait: LoopWait) -> Transport {
        match wait {
            LoopWait::Event => Transport::IoxEvent,
            LoopWait::Spin => Transport::IoxSpin,
            LoopWait::Adaptive => Transport::IoxAdaptive,
        }
    }

    /// The command-line value of `arm bench-peer --transport`.
    pub fn arg(self) -> &'static str {
        match self {
            Transport::IoxEvent => "iox-event",
            Transport::IoxSpin => "iox-spin",
            Transport::IoxAdaptive => "iox-adaptive",
            Transport::Uds => "uds",
            Transport::Udp => "udp",
        }
    }
}

/// How to run one ping-pong.
#[derive(Debug, Clone)]
pub struct PingPongOptions {
    /// Measured round trips.
    pub samples: usize,
    /// Unmeasured round trips first (for at least [`super::WARMUP_MIN_NS`]).
    pub warmup: usize,
    /// The executable whose `bench-peer` subcommand is the peer (normally `arm` itself).
    pub peer_exe: PathBuf,
    /// CPU for this process and CPU for the peer (no pinning if `None`).
    pub pin: Option<(usize, usize)>,
    /// Set on SIGINT/SIGTERM: the ping-pong stops with [`BenchRunError::Interrupted`].
    pub stop: arm_runtime::StopFlag,
}

/// Plain-old-data messages that can travel as raw bytes over a socket.
trait Wire: Copy {
    fn bytes(&self) -> &[u8] {
        // SAFETY: implementors are #[repr(C)] structs of u64/u32/f64 fields only; reading
        // their bytes (padding included, of which they have none) is defined.
        unsafe {
            std::slice::from_raw_parts(
                self as *const Self as *const u8,
                std::mem::size_of::<Self>(),
            )
        }
    }
    fn from_bytes(b: &[u8]) -> Option<Self> {
        (b.len() == std::mem::size_of::<Self>())
            // SAFETY: the length matches and every bit pattern is a valid value of the
            // implementors (integers and floats only); read_unaligned copes with alignment.
            .then(|| unsafe { std::ptr::read_unaligned(b.as_ptr() as *const Self) })
    }
}
impl Wire for JointState {}
impl Wire for JointCommand {}

fn state(seq: u64) -> JointState {
    let mut s = JointState::zeroed(JOINTS);
    s.seq = seq;
    s.stamp_ns = seq.wrapping_mul(1_000_000);
    s.publish_mono_ns = monotonic_ns();
    s
}

fn answer(s: &JointState) -> JointCommand {
    let mut c = JointCommand::zeroed(s.n(), ControlLaw::None);
    c.seq = s.seq;
    c.state_seq = s.seq;
    c.state_stamp_ns = s.stamp_ns;
    c.state_publish_mono_ns = s.publish_mono_ns;
    c.tau[..s.n()].copy_from_slice(&s.q[..s.n()]);
    c.publish_mono_ns = monotonic_ns();
    c
}

fn ipc_err(what: &str) -> impl Fn(String) -> BenchRunError + '_ {
    move |reason| BenchRunError::Ipc(format!("{what}: {reason}"))
}

/// The peer process: kills it (if still running) and reaps it on drop.
struct Peer(Child);

impl Drop for Peer {
    fn drop(&mut self) {
        if let Ok(None) = self.0.try_wait() {
            let _ = self.0.kill();
        }
        let _ = self.0.wait();
    }
}

fn spawn_peer(opts: &PingPongOptions, t: Transport, addr: &str) -> Result<Peer, BenchRunError> {
    let mut cmd = Command::new(&opts.peer_exe);
    cmd.arg("bench-peer")
        .arg("--transport")
        .arg(t.arg())
        .arg("--addr")
        .arg(addr)
        .stdin(Stdio::null())
        .stdout(Stdio::null());
    super::die_with_parent(&mut cmd);
    if let Some((_, cpu)) = opts.pin {
        cmd.arg("--cpu").arg(cpu.to_string());
    }
    let child = cmd.spawn().map_err(|e| {
        BenchRunError::Spawn(format!("{} bench-peer: {e}", opts.peer_exe.display()))
    })?;
    Ok(Peer(child))
}

/// Pins the calling thread to `cpu`, returning a warning if that is not possible.
pub fn pin_self(cpu: usize) -> Option<String> {
    arm_runtime::realtime::pin_to_cpu(0, cpu).into_iter().next()
}

/// Runs one ping-pong over `t` against a fresh peer process and returns the round trips.
pub fn ping_pong(t: Transport, opts: &PingPongOptions) -> Result<Latency, BenchRunError> {
    match t {
        Transport::IoxEvent | Transport::IoxSpin | Transport::IoxAdaptive => iox_ping(t, opts),
        Transport::Uds => uds_ping(opts),
        Transport::Udp => udp_ping(opts),
    }
}

/// Runs `exchange(k)` (one round trip for state `k`) for warm-up plus samples, recording the
/// measured ones.
fn drive(
    opts: &PingPongOptions,
    mut exchange: impl FnMut(u64) -> Result<(), BenchRunError>,
) -> Result<Latency, BenchRunError> {
    let mut lat = Latency::new();
    let warm_until = monotonic_ns() + super::WARMUP_MIN_NS;
    let mut warm = false;
    let mut k = 0u64;
    while lat.len() < opts.samples as u64 {
        if opts.stop.is_set() {
            return Err(BenchRunError::Interrupted);
        }
        let t0 = monotonic_ns();
        exchange(k)?;
        let t1 = monotonic_ns();
        if warm {
            lat.record_ns(t1 - t0);
        } else {
            warm = k + 1 >= opts.warmup as u64 && t1 >= warm_until;
        }
        k += 1;
    }
    Ok(lat)
}

fn iox_ping(t: Transport, opts: &PingPongOptions) -> Result<Latency, BenchRunError> {
    let domain = Domain::unique("bench-iox");
    let result = (|| {
        let node = domain
            .node("bench")
            .map_err(|e| BenchRunError::Ipc(e.to_string()))?;
        let state_pub = services::joint_state(&node)
            .map_err(|e| BenchRunError::Ipc(e.to_string()))?
            .publisher_builder()
            .create()
            .map_err(|e| ipc_err("state publisher")(format!("{e:?}")))?;
        let state_notifier = services::event(&node, services::JOINT_STATE)
            .map_err(|e| BenchRunError::Ipc(e.to_string()))?
            .notifier_builder()
            .default_event_id(services::EVENT_NEW_SAMPLE)
            .create()
            .map_err(|e| ipc_err("state notifier")(format!("{e:?}")))?;
        let cmd_sub = services::joint_command(&node)
            .map_err(|e| BenchRunError::Ipc(e.to_string()))?
            .subscriber_builder()
            .buffer_size(16)
            .create()
            .map_err(|e| ipc_err("command subscriber")(format!("{e:?}")))?;
        let cmd_listener = services::event(&node, services::JOINT_COMMAND)
            .map_err(|e| BenchRunError::Ipc(e.to_string()))?
            .listener_builder()
            .create()
            .map_err(|e| ipc_err("command listener")(format!("{e:?}")))?;
        let _peer = spawn_peer(opts, t, domain.name())?;
        if let Some((cpu, _)) = opts.pin {
            if let Some(w) = pin_self(cpu) {
                tracing::warn!("{w}");
            }
        }
        let wait = t.loop_wait().unwrap_or_default();
        let mut peer_spin_until = 0u64;
        let mut poller = wait::Poller::default();

        // Handshake: repeat state 0 until the peer answers it (connections are lazy).
        let deadline = monotonic_ns() + ANSWER_TIMEOUT.as_nanos() as u64;
        'hello: loop {
            let _ = state_pub.send_copy(state(0));
            let _ = state_notifier.notify();
            let _ = cmd_listener.timed_wait(|_| {}, Duration::from_millis(20));
            while let Ok(Some(c)) = cmd_sub.receive() {
                if c.payload().state_seq == 0 {
                    break 'hello;
                }
            }
            if opts.stop.is_set() {
                return Err(BenchRunError::Interrupted);
            }
            if monotonic_ns() > deadline {
                return Err(BenchRunError::PeerTimeout(format!(
                    "{}: the peer did not answer within {} s",
                    t.path(),
                    ANSWER_TIMEOUT.as_secs()
                )));
            }
        }

        let lat = drive(opts, |k| {
            let seq = k + 1;
            let mut s = state(seq);
            s.spin_until_mono_ns = poller.spin_until(wait, s.publish_mono_ns);
            state_pub
                .send_copy(s)
                .map_err(|e| ipc_err("send")(format!("{e:?}")))?;
            if wait::must_notify(peer_spin_until, monotonic_ns()) {
                let _ = state_notifier.notify();
            }
            let start = monotonic_ns();
            let mut until = s.spin_until_mono_ns;
            loop {
                while let Ok(Some(c)) = cmd_sub.receive() {
                    if c.payload().state_seq == seq {
                        peer_spin_until = c.payload().spin_until_mono_ns;
                        return Ok(());
                    }
                }
                let ready = || cmd_sub.has_samples().unwrap_or(true);
                let timeout = Duration::from_millis(100);
                await_sample(wait, &mut poller, &mut until, ready, &cmd_listener, timeout);
                if monotonic_ns() - start > ANSWER_TIMEOUT.as_nanos() as u64 {
                    return Err(BenchRunError::PeerTimeout(format!(
                        "{}: no answer to state {seq}",
                        t.path()
                    )));
                }
            }
        })?;
        let _ = state_pub.send_copy(state(QUIT));
        let _ = state_notifier.notify();
        Ok(lat)
    })();
    domain.remove_leftovers();
    result
}

fn scratch_dir(tag: &str) -> PathBuf {
    use std::sync::atomic::{AtomicU32, Ordering};
    static N: AtomicU32 = AtomicU32::new(0);
    let n = N.fetch_add(1, Ordering::Relaxed);
    std::env::temp_dir().join(format!("arm-bench-{tag}-{}-{n}", std::process::id()))
}

fn io(what: &str) -> impl Fn(std::io::Error) -> BenchRunError + '_ {
    move |e| BenchRunError::Ipc(format!("{what}: {e}"))
}

/// Socket operations shared by the UDS and UDP ping-pongs.
trait DatagramSocket {
    fn send_bytes(&self, b: &[u8]) -> std::io::Result<usize>;
    fn recv_bytes(&self, b: &mut [u8]) -> std::io::Result<usize>;
}

impl DatagramSocket for UnixDatagram {
    fn send_bytes(&self, b: &[u8]) -> std::io::Result<usize> {
        self.send(b)
    }
    fn recv_bytes(&self, b: &mut [u8]) -> std::io::Result<usize> {
        self.recv(b)
    }
}

impl DatagramSocket for std::net::UdpSocket {
    fn send_bytes(&self, b: &[u8]) -> std::io::Result<usize> {
        self.send(b)
    }
    fn recv_bytes(&self, b: &mut [u8]) -> std::io::Result<usize> {
        self.recv(b)
    }
}

fn socket_exchange<S: DatagramSocket>(
    sock: &S,
    opts: &PingPongOptions,
    name: &str,
) -> Result<Latency, BenchRunError> {
    let mut buf = [0u8; 1024];
    let lat = drive(opts, |k| {
        sock.send_bytes(state(k).bytes()).map_err(io("send"))?;
        loop {
            let n = sock.recv_bytes(&mut buf).map_err(|e| {
                BenchRunError::PeerTimeout(format!("{name}: no answer to state {k}: {e}"))
            })?;
            if JointCommand::from_bytes(&buf[..n]).is_some_and(|c| c.state_seq == k) {
                return Ok(());
            }
        }
    })?;
    let _ = sock.send_bytes(state(QUIT).bytes());
    Ok(lat)
}

fn uds_ping(opts: &PingPongOptions) -> Result<Latency, BenchRunError> {
    let dir = scratch_dir("uds");
    std::fs::create_dir_all(&dir).map_err(io("scratch dir"))?;
    let result = (|| {
        let sock = UnixDatagram::bind(dir.join("a.sock")).map_err(io("bind a.sock"))?;
        sock.set_read_timeout(Some(ANSWER_TIMEOUT))
            .map_err(io("timeout"))?;
        let _peer = spawn_peer(opts, Transport::Uds, &dir.display().to_string())?;
        if let Some((cpu, _)) = opts.pin {
            if let Some(w) = pin_self(cpu) {
                tracing::warn!("{w}");
            }
        }
        let mut buf = [0u8; 1024];
        sock.recv(&mut buf)
            .map_err(|e| BenchRunError::PeerTimeout(format!("uds: no hello from the peer: {e}")))?;
        sock.connect(dir.join("b.sock"))
            .map_err(io("connect b.sock"))?;
        socket_exchange(&sock, opts, "uds")
    })();
    let _ = std::fs::remove_dir_all(&dir);
    result
}

fn udp_ping(opts: &PingPongOptions) -> Result<Latency, BenchRunError> {
    let sock = std::net::UdpSocket::bind("127.0.0.1:0").map_err(io("bind udp"))?;
    sock.set_read_timeout(Some(ANSWER_TIMEOUT))
        .map_err(io("timeout"))?;
    let addr = sock.local_addr().map_err(io("local addr"))?;
    let _peer = spawn_peer(opts, Transport::Udp, &addr.to_string())?;
    if let Some((cpu, _)) = opts.pin {
        if let Some(w) = pin_self(cpu) {
            tracing::warn!("{w}");
        }
    }
    let mut buf = [0u8; 1024];
    let (_, from) = sock
        .recv_from(&mut buf)
        .map_err(|e| BenchRunError::PeerTimeout(format!("udp: no hello from the peer: {e}")))?;
    sock.connect(from).map_err(io("connect udp"))?;
    socket_exchange(&sock, opts, "udp")
}

/// The peer side of a ping-pong (`arm bench-peer`): joins `addr` (the domain name for
/// iceoryx2, the socket directory for UDS, `host:port` for UDP) and echoes every state as a
/// command until told to quit or idle for [`PEER_IDLE`].
pub fn run_peer(t: Transport, addr: &str, cpu: Option<usize>) -> Result<(), BenchRunError> {
    if let Some(cpu) = cpu {
        if let Some(w) = pin_self(cpu) {
            tracing::warn!("{w}");
        }
    }
    match t {
        Transport::IoxEvent | Transport::IoxSpin | Transport::IoxAdaptive => {
            iox_peer(t.loop_wait().unwrap_or_default(), addr)
        }
        Transport::Uds => {
            let dir = Path::new(addr);
            let sock = UnixDatagram::bind(dir.join("b.sock")).map_err(io("bind b.sock"))?;
            sock.connect(dir.join("a.sock"))
                .map_err(io("connect a.sock"))?;
            sock.set_read_timeout(Some(PEER_IDLE))
                .map_err(io("timeout"))?;
            sock.send(answer(&state(QUIT - 1)).bytes())
                .map_err(io("hello"))?;
            echo(&sock)
        }
        Transport::Udp => {
            let sock = std::net::UdpSocket::bind("127.0.0.1:0").map_err(io("bind udp"))?;
            sock.connect(addr).map_err(io("connect udp"))?;
            sock.set_read_timeout(Some(PEER_IDLE))
                .map_err(io("timeout"))?;
            sock.send(answer(&state(QUIT - 1)).bytes())
                .map_err(io("hello"))?;
            echo(&sock)
        }
    }
}

fn echo<S: DatagramSocket>(sock: &S) -> Result<(), BenchRunError> {
    let mut buf = [0u8; 1024];
    loop {
        let n = match sock.recv_bytes(&mut buf) {
            Ok(n) => n,
            Err(_) => return Ok(()), // idle: the parent is gone
        };
        if let Some(s) = JointState::from_bytes(&buf[..n]) {
            if s.seq == QUIT {
                return Ok(());
            }
            sock.send_bytes(answer(&s).bytes()).map_err(io("send"))?;
        }
    }
}

fn iox_peer(wait: LoopWait, domain: &str) -> Result<(), BenchRunError> {
    let domain = Domain::new(domain).map_err(|e| BenchRunError::Ipc(e.to_string()))?;
    let node = domain
        .node("bench-peer")
        .map_err(|e| BenchRunError::Ipc(e.to_string()))?;
    let state_sub = services::joint_state(&node)
        .map_err(|e| BenchRunError::Ipc(e.to_string()))?
        .subscriber_builder()
        .buffer_size(16)
        .create()
        .map_err(|e| ipc_err("state subscriber")(format!("{e:?}")))?;
    let state_listener = services::event(&node, services::JOINT_STATE)
        .map_err(|e| BenchRunError::Ipc(e.to_string()))?
        .listener_builder()
        .create()
        .map_err(|e| ipc_err("state listener")(format!("{e:?}")))?;
    let cmd_pub = services::joint_command(&node)
        .map_err(|e| BenchRunError::Ipc(e.to_string()))?
        .publisher_builder()
        .create()
        .map_err(|e| ipc_err("command publisher")(format!("{e:?}")))?;
    let cmd_notifier = services::event(&node, services::JOINT_COMMAND)
        .map_err(|e| BenchRunError::Ipc(e.to_string()))?
        .notifier_builder()
        .default_event_id(services::EVENT_NEW_SAMPLE)
        .create()
        .map_err(|e| ipc_err("command notifier")(format!("{e:?}")))?;
    let idle_ns = PEER_IDLE.as_nanos() as u64;
    let mut last = monotonic_ns();
    let mut until = 0u64;
    let mut poller = wait::Poller::default();
    loop {
        let mut got = false;
        while let Ok(Some(sample)) = state_sub.receive() {
            let s: JointState = *sample.payload();
            if s.seq == QUIT {
                return Ok(());
            }
            got = true;
            let mut c = answer(&s);
            c.spin_until_mono_ns = poller.spin_until(wait, c.publish_mono_ns);
            until = c.spin_until_mono_ns;
            let _ = cmd_pub.send_copy(c);
            // The handshake (state 0) is always notified; else unless the parent polls.
            if s.seq == 0 || wait::must_notify(s.spin_until_mono_ns, monotonic_ns()) {
                let _ = cmd_notifier.notify();
            }
        }
        let now = monotonic_ns();
        if got {
            last = now;
        } else if now - last > idle_ns {
            return Ok(());
        }
        let ready = || state_sub.has_samples().unwrap_or(true);
        let timeout = Duration::from_millis(500);
        await_sample(
            wait,
            &mut poller,
            &mut until,
            ready,
            &state_listener,
            timeout,
        );
    }
}

/// One wait for the peer's next sample, as plant and controller wait with `wait`: a pause
/// (spin), or a poll until `until` (then cleared) followed by at most `timeout` on `listener`.
fn await_sample(
    wait: LoopWait,
    poller: &mut wait::Poller,
    until: &mut u64,
    ready: impl FnMut() -> bool,
    listener: &Listener<ipc::Service>,
    timeout: Duration,
) {
    if wait == LoopWait::Spin {
        std::hint::spin_loop();
    } else if !poller.poll_until(std::mem::take(until), ready) {
        let _ = listener.timed_wait(|_| {}, timeout);
    }
}
