//! Lockstep throughput across real processes, beside a raw iceoryx2 ping-pong measured in the
//! same run with the same message types and the same wait strategy.
//!
//! ```sh
//! cargo bench -p arm-plant --bench lockstep                 # 20 000 steps each
//! cargo bench -p arm-plant --bench lockstep -- --steps 50000 --repeat 3
//! cargo bench -p arm-plant --bench lockstep -- --help
//! ```
//!
//! 1. **plant**: spawns `arm-plant --mode lockstep` (paper6, default 2 RK4 substeps) and acts as
//!    a minimal echo controller: for each JointState it sends a zero-torque JointCommand
//!    answering it and notifies the command event. Steps/s = answered states / wall time.
//! 2. **ping-pong**: spawns this binary again as an echo peer; the parent sends a JointState and
//!    waits for a JointCommand back. Both sides wait as the plant does: drain the subscriber,
//!    else `Listener::timed_wait` on the peer's event.
//!
//! Each is measured with both wait strategies (`--wait both`, the default): **event** (sleep on
//! the iceoryx2 event, as above) and **spin** (busy-poll the subscriber on both sides; the plant
//! runs with `--spin`). The difference between the plant's and the ping-pong's per-step times
//! is what the plant adds per step: the RK4 physics plus its watchdog and bookkeeping.
//!
//! The floor is 40 000 steps/s (40× real time at 1 kHz). With events the raw ping-pong alone
//! is a wake-up of each process per step, which caps the loop before any physics runs; a
//! wake-up across vCPUs costs far more than one on the same CPU, so `--pin CPU` puts both
//! sides of each pair on that CPU (lockstep runs one side at a time). `--pin` with spin waits
//! is refused: two busy-pollers on one CPU only take turns at time slices.

use arm_interfaces::{clock::monotonic_ns, services, ControlLaw, Domain, JointCommand, JointState};
use arm_runtime::CycleStats;
use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::*;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

const HELP: &str = "\
lockstep: arm-plant lockstep steps/s beside a raw iceoryx2 ping-pong (same messages, same waits)

usage: cargo bench -p arm-plant --bench lockstep -- [--steps N] [--warmup N] [--repeat N]

  --steps N    measured steps per run (default 20000)
  --warmup N   unmeasured steps before each run (default 2000)
  --repeat N   runs of each kind, reported one by one (default 1)
  --substeps N RK4 substeps of the plant (default 2, the plant's default)
  --wait W     event, spin or both (default both)
  --pin CPU    both sides of each pair on this CPU (event waits only)
  --help       this text
";

const PING: &str = "rbf-arm-bench/ping";
const PONG: &str = "rbf-arm-bench/pong";

struct Opts {
    waits: Vec<bool>,
    pin: Option<usize>,
    substeps: u64,
    steps: u64,
    warmup: u64,
    repeat: u32,
}

fn parse() -> Result<Option<Opts>, String> {
    let mut o = Opts {
        waits: vec![false, true],
        pin: None,
        substeps: 2,
        steps: 20_000,
        warmup: 2_000,
        repeat: 1,
    };
    let mut it = std::env::args().skip(1);
    while let Some(a) = it.next() {
        let mut num = |name: &str| -> Result<u64, String> {
            it.next()
                .and_then(|v| v.parse().ok())
                .ok_or_else(|| format!("{name} needs a number"))
        };
        match a.as_str() {
            "--help" | "-h" => return Ok(None),
            "--steps" => o.steps = num("--steps")?,
            "--warmup" => o.warmup = num("--warmup")?,
            "--repeat" => o.repeat = num("--repeat")? as u32,
            "--substeps" => o.substeps = num("--substeps")?,
            "--pin" => o.pin = Some(num("--pin")? as usize),
            "--wait" => {
                o.waits = match it.next().as_deref() {
                    Some("event") => vec![false],
                    Some("spin") => vec![true],
                    Some("both") => vec![false, true],
                    _ => return Err("--wait needs event, spin or both".into()),
                }
            }
            "--bench" => {} // added by cargo bench
            "--pong" => {
                let domain = it.next().ok_or("--pong needs a domain")?;
                if let Some(cpu) = std::env::var("ARM_BENCH_PIN")
                    .ok()
                    .and_then(|c| c.parse().ok())
                {
                    pin(0, cpu);
                }
                let spin = it.next().as_deref() == Some("spin");
                pong(&domain, spin);
                std::process::exit(0);
            }
            other => return Err(format!("unknown argument '{other}'\n\n{HELP}")),
        }
    }
    if o.pin.is_some() {
        if o.waits.contains(&true) && o.waits.len() == 1 {
            return Err(
                "--pin with --wait spin: two busy-pollers on one CPU only take turns".into(),
            );
        }
        o.waits = vec![false];
    }
    Ok(Some(o))
}

/// Pins `pid` (0: this process) to `cpu`, or says why not.
fn pin(pid: i32, cpu: usize) {
    for w in arm_runtime::realtime::pin_to_cpu(pid, cpu) {
        eprintln!("lockstep: {w}");
    }
}

struct Guard(Child, Domain);

impl Drop for Guard {
    fn drop(&mut self) {
        // SAFETY: kill(2) on our own child.
        unsafe { libc::kill(self.0.id() as i32, libc::SIGTERM) };
        let _ = self.0.wait();
        self.1.remove_leftovers();
    }
}

fn wait_for_service(node: &Node<ipc::Service>, name: &str, pattern: MessagingPattern) {
    let sn = ServiceName::new(name).unwrap();
    let t = Instant::now();
    while !ipc::Service::does_exist(&sn, node.config(), pattern).unwrap_or(false) {
        assert!(
            t.elapsed() < Duration::from_secs(20),
            "{name} never appeared"
        );
        std::thread::sleep(Duration::from_millis(1));
    }
}

/// Waits like the plant: take a sample if there is one, else block on the event briefly (or,
/// with `spin`, poll again).
fn receive<T: std::fmt::Debug + Copy + ZeroCopySend>(
    sub: &iceoryx2::port::subscriber::Subscriber<ipc::Service, T, ()>,
    listener: &Listener<ipc::Service>,
    spin: bool,
) -> T {
    let t = Instant::now();
    let mut polls = 0u32;
    loop {
        if let Some(s) = sub.receive().unwrap() {
            return *s.payload();
        }
        polls = polls.wrapping_add(1);
        if spin && polls % 4096 != 0 {
            std::hint::spin_loop();
            continue;
        }
        assert!(t.elapsed() < Duration::from_secs(20), "peer went silent");
        if spin {
            let _ = listener.try_wait(|_| {});
        } else {
            let _ = listener.timed_wait(|_| {}, Duration::from_millis(5));
        }
    }
}

struct Result_ {
    steps_per_s: f64,
    p50_us: f64,
    p99_us: f64,
}

fn run_plant(o: &Opts, spin: bool) -> Result_ {
    let domain = Domain::unique("lsb");
    let dir = std::env::temp_dir().join(format!("arm-plant-bench-{}", domain.name()));
    std::fs::create_dir_all(&dir).unwrap();
    let scenario = dir.join("scenario.toml");
    let text = format!(
        "robot = \"paper6\"\nmode = \"lockstep\"\n[plant]\nsubsteps = {}\n",
        o.substeps
    );
    std::fs::write(&scenario, text).unwrap();
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_arm-plant"));
    cmd.args(["--auto-enable", "--domain", domain.name(), "--scenario"])
        .arg(&scenario)
        .args(["--q0", "0,0.5,-1,0,0.5,0"]);
    // The echo controller notifies every command, so the plant waits as the bench's own side.
    cmd.args(["--wait", if spin { "spin" } else { "event" }]);
    let child = cmd
        .env("RUST_LOG", "warn")
        .stdout(Stdio::null())
        .spawn()
        .expect("spawn arm-plant");
    if let Some(cpu) = o.pin {
        pin(child.id() as i32, cpu);
    }
    let _guard = Guard(child, domain.clone());
    let node = domain.node("bench-controller").unwrap();
    wait_for_service(
        &node,
        services::JOINT_STATE,
        MessagingPattern::PublishSubscribe,
    );
    let sub = services::joint_state(&node)
        .unwrap()
        .subscriber_builder()
        .buffer_size(1)
        .create()
        .unwrap();
    let listener = services::event(&node, services::JOINT_STATE)
        .unwrap()
        .listener_builder()
        .create()
        .unwrap();
    let publisher = services::joint_command(&node)
        .unwrap()
        .publisher_builder()
        .create()
        .unwrap();
    let notifier = services::event(&node, services::JOINT_COMMAND)
        .unwrap()
        .notifier_builder()
        .create()
        .unwrap();
    let mut stats = CycleStats::with_capacity(o.steps as usize);
    let mut cmd = JointCommand::zeroed(6, ControlLaw::None);
    let mut t0 = Instant::now();
    let mut last = monotonic_ns();
    for k in 0..(o.warmup + o.steps) {
        if k == o.warmup {
            t0 = Instant::now();
            stats.reset();
        }
        let s: JointState = receive(&sub, &listener, spin);
        let now = monotonic_ns();
        stats.record((now - last) as f64 * 1e-9);
        last = now;
        cmd.seq = k;
        cmd.state_seq = s.seq;
        cmd.state_stamp_ns = s.stamp_ns;
        cmd.state_publish_mono_ns = s.publish_mono_ns;
        cmd.publish_mono_ns = now;
        publisher.send_copy(cmd).unwrap();
        notifier.notify().unwrap();
    }
    let wall = t0.elapsed().as_secs_f64();
    let _ = std::fs::remove_dir_all(&dir);
    let sum = stats.summary();
    Result_ {
        steps_per_s: o.steps as f64 / wall,
        p50_us: sum.p50 * 1e6,
        p99_us: sum.p99 * 1e6,
    }
}

/// Publisher and notifier out, subscriber and listener in.
type BenchPorts<Out, In> = (
    iceoryx2::port::publisher::Publisher<ipc::Service, Out, ()>,
    iceoryx2::port::notifier::Notifier<ipc::Service>,
    iceoryx2::port::subscriber::Subscriber<ipc::Service, In, ()>,
    Listener<ipc::Service>,
);

fn ports<
    Out: std::fmt::Debug + Copy + ZeroCopySend + 'static,
    In: std::fmt::Debug + Copy + ZeroCopySend + 'static,
>(
    node: &Node<ipc::Service>,
    out: &str,
    inp: &str,
) -> BenchPorts<Out, In> {
    let out_name = ServiceName::new(out).unwrap();
    let in_name = ServiceName::new(inp).unwrap();
    let out_svc = node
        .service_builder(&out_name)
        .publish_subscribe::<Out>()
        .subscriber_max_buffer_size(1)
        .open_or_create()
        .unwrap();
    let in_svc = node
        .service_builder(&in_name)
        .publish_subscribe::<In>()
        .subscriber_max_buffer_size(1)
        .open_or_create()
        .unwrap();
    let out_ev = node
        .service_builder(&out_name)
        .event()
        .open_or_create()
        .unwrap();
    let in_ev = node
        .service_builder(&in_name)
        .event()
        .open_or_create()
        .unwrap();
    (
        out_svc.publisher_builder().create().unwrap(),
        out_ev.notifier_builder().create().unwrap(),
        in_svc.subscriber_builder().buffer_size(1).create().unwrap(),
        in_ev.listener_builder().create().unwrap(),
    )
}

/// The echo peer of the ping-pong (a child process).
fn pong(domain: &str, spin: bool) {
    let domain = Domain::new(domain).unwrap();
    let node = domain.node("bench-pong").unwrap();
    let (publisher, notifier, sub, listener) = ports::<JointCommand, JointState>(&node, PONG, PING);
    let mut cmd = JointCommand::zeroed(6, ControlLaw::None);
    loop {
        let s: JointState = receive(&sub, &listener, spin);
        if s.seq == u64::MAX {
            return;
        }
        cmd.seq = s.seq;
        cmd.state_seq = s.seq;
        publisher.send_copy(cmd).unwrap();
        notifier.notify().unwrap();
    }
}

fn run_ping_pong(o: &Opts, spin: bool) -> Result_ {
    let domain = Domain::unique("lsp");
    let node = domain.node("bench-ping").unwrap();
    let (publisher, notifier, sub, listener) = ports::<JointState, JointCommand>(&node, PING, PONG);
    let child = Command::new(std::env::current_exe().unwrap())
        .args(["--pong", domain.name(), if spin { "spin" } else { "event" }])
        .envs(o.pin.map(|c| ("ARM_BENCH_PIN", c.to_string())))
        .spawn()
        .expect("spawn the echo peer");
    let _guard = Guard(child, domain.clone());
    // Wait until the peer's subscriber is connected, or the first ping is lost.
    let t = Instant::now();
    while sub_count(&node) < 1 {
        assert!(
            t.elapsed() < Duration::from_secs(20),
            "echo peer never subscribed"
        );
        std::thread::sleep(Duration::from_millis(1));
    }
    let mut stats = CycleStats::with_capacity(o.steps as usize);
    let mut state = JointState::zeroed(6);
    let mut t0 = Instant::now();
    for k in 0..(o.warmup + o.steps) {
        if k == o.warmup {
            t0 = Instant::now();
            stats.reset();
        }
        let start = monotonic_ns();
        state.seq = k;
        state.publish_mono_ns = start;
        publisher.send_copy(state).unwrap();
        notifier.notify().unwrap();
        let c: JointCommand = receive(&sub, &listener, spin);
        assert_eq!(c.state_seq, k);
        stats.record((monotonic_ns() - start) as f64 * 1e-9);
    }
    let wall = t0.elapsed().as_secs_f64();
    state.seq = u64::MAX;
    publisher.send_copy(state).unwrap();
    notifier.notify().unwrap();
    let sum = stats.summary();
    Result_ {
        steps_per_s: o.steps as f64 / wall,
        p50_us: sum.p50 * 1e6,
        p99_us: sum.p99 * 1e6,
    }
}

fn sub_count(node: &Node<ipc::Service>) -> usize {
    let name = ServiceName::new(PING).unwrap();
    node.service_builder(&name)
        .publish_subscribe::<JointState>()
        .open()
        .map(|s| s.dynamic_config().number_of_subscribers())
        .unwrap_or(0)
}

fn main() {
    let o = match parse() {
        Ok(Some(o)) => o,
        Ok(None) => {
            print!("{HELP}");
            return;
        }
        Err(e) => {
            eprintln!("lockstep: {e}");
            std::process::exit(2);
        }
    };
    println!(
        "lockstep throughput, paper6 with {} RK4 substeps, {} steps after {} warm-up, JointState {} B / JointCommand {} B",
        o.substeps,
        o.steps,
        o.warmup,
        std::mem::size_of::<JointState>(),
        std::mem::size_of::<JointCommand>()
    );
    if let Some(cpu) = o.pin {
        pin(0, cpu);
        println!("pinned: both sides of each pair on CPU {cpu}");
    }
    const FLOOR: f64 = 40_000.0;
    let mut best = [0.0f64; 2];
    for r in 0..o.repeat {
        for &spin in &o.waits {
            let plant = run_plant(&o, spin);
            let pp = run_ping_pong(&o, spin);
            let wait = if spin { "spin " } else { "event" };
            println!(
                "run {r} {wait}: plant lockstep {:>8.0} steps/s (step period p50 {:.1} µs, p99 {:.1} µs) | raw ping-pong {:>8.0} round trips/s (p50 {:.1} µs, p99 {:.1} µs) | plant adds {:.1} µs/step",
                plant.steps_per_s,
                plant.p50_us,
                plant.p99_us,
                pp.steps_per_s,
                pp.p50_us,
                pp.p99_us,
                1e6 / plant.steps_per_s - 1e6 / pp.steps_per_s
            );
            let b = &mut best[usize::from(spin)];
            *b = b.max(plant.steps_per_s);
        }
    }
    for &spin in &o.waits {
        let b = best[usize::from(spin)];
        println!(
            "floor {:.0} steps/s, {}: best {b:.0} steps/s, {}",
            FLOOR,
            if spin { "spin" } else { "event" },
            if b >= FLOOR { "ok" } else { "MISSED" }
        );
    }
}
