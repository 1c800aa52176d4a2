//! # Latency benchmarks between processes (`arm bench latency`)
//! (Over 600 lines: the options' checks and the run of every path in order with its stop handling;
//! the paths themselves are in `transport.rs` and `system/`.)
//!
//! Stages: options ([`BenchOptions`], validated by the command) → measure each path in turn
//! ([`run_latency`]: transport baselines, the real loop per law, realtime ticks, fan-out, the
//! full stack), each in its own fresh [`arm_interfaces::Domain`] that is cleaned up afterwards
//! → summarize ([`stats::PathResult`] rows with ratios to their baselines) → report
//! ([`render_table`], `latency.json`, the CDF PNG, [`render_compare`] against an older run).
//!
//! Paths and their baselines:
//!
//! | path | what | baseline |
//! |---|---|---|
//! | `iox/event`, `iox/spin` | iceoryx2 ping-pong, [`transport`] | — |
//! | `uds`, `udp` | socket ping-pong | — |
//! | `loop/lockstep/<law>` | plant ⇄ controller, state publish → command receipt | `iox/<wait>` |
//! | `compute/<law>` | `JointCommand::compute_ns` | — |
//! | `loop/realtime-<rate>hz/rbf` | the same in realtime, with tick jitter and misses | `iox/<wait>` |
//! | `fanout/lockstep/rbf` | the loop with recorder and planner reading | `loop/lockstep/rbf` |
//! | `stack/lockstep` | full stack: loop period, `sim_speed` | — |
//!
//! A path whose binaries are missing, or whose processes fail, becomes a row with `skipped`
//! set to the reason; the run goes on.
//!
//! # Examples
//!
//! ```no_run
//! use arm_launch::bench::{run_latency, render_table, BenchOptions, Wait};
//! let opts = BenchOptions { samples: 2000, ..BenchOptions::default() };
//! let report = run_latency(&opts, &|line| eprintln!("{line}"));
//! println!("{}", render_table(&report.rows));
//! ```

pub mod plot;
pub mod stats;
pub mod system;
pub mod transport;

use arm_interfaces::{ControlLaw, Domain, LoopWait};
use arm_runtime::StopFlag;
use stats::{fill_ratios, Latency, PathChange, PathResult, RoundRatios};
use std::path::PathBuf;
use std::time::Duration;
use transport::{PingPongOptions, Transport};

/// Why a benchmark path could not be measured.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum BenchRunError {
    /// A binary the path needs is missing.
    #[error("{0}")]
    Skipped(String),
    /// A process could not be started.
    #[error("cannot start {0}")]
    Spawn(String),
    /// iceoryx2 or socket set-up failed.
    #[error("ipc: {0}")]
    Ipc(String),
    /// A peer stopped answering.
    #[error("timeout: {0}")]
    PeerTimeout(String),
    /// The system under test started but never answered.
    #[error("no answer: {0}")]
    NoAnswer(String),
    /// A process of the system under test exited.
    #[error("{0}")]
    Peer(String),
    /// A file could not be written.
    #[error("{0}")]
    Io(String),
    /// SIGINT or SIGTERM arrived: the path was stopped, its processes and domain removed.
    #[error("interrupted")]
    Interrupted,
}

/// The wait strategy of the real loop (and of its iceoryx2 baseline): plant and controller
/// get it as `--wait` ([`LoopWait`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum Wait {
    /// Poll for 50 µs after each publish, then block on the event; an answer inside the
    /// peer's window is not notified (the lockstep default).
    #[default]
    Adaptive,
    /// Block on iceoryx2 events at once.
    Event,
    /// Busy-poll (isolated cores only).
    Spin,
}

impl Wait {
    /// The plant's and controller's strategy.
    pub fn loop_wait(self) -> LoopWait {
        match self {
            Wait::Adaptive => LoopWait::Adaptive,
            Wait::Event => LoopWait::Event,
            Wait::Spin => LoopWait::Spin,
        }
    }

    /// `adaptive`, `event` or `spin`.
    pub fn name(self) -> &'static str {
        self.loop_wait().name()
    }

    /// The iceoryx2 ping-pong of this strategy.
    pub fn transport(self) -> Transport {
        Transport::iox(self.loop_wait())
    }

    /// The iceoryx2 baseline path of this strategy.
    pub fn baseline(self) -> &'static str {
        self.transport().path()
    }
}

/// What `arm bench latency` measures and how.
#[derive(Debug, Clone)]
pub struct BenchOptions {
    /// Wait strategy of the real loop.
    pub wait: Wait,
    /// Samples per path.
    pub samples: usize,
    /// Realtime tick rates, Hz (the lockstep plant steps at the first).
    pub rates_hz: Vec<f64>,
    /// CPUs to pin to: the measuring side on the first, its peer on the second.
    pub pin: Vec<usize>,
    /// Output directory (`latency.json`, `latency.png`, `logs/`).
    pub out: PathBuf,
    /// Control laws of the real loop.
    pub laws: Vec<ControlLaw>,
    /// Rounds of the interleaved loop-against-baseline measurement (fewer than 2: none).
    pub rounds: usize,
    /// Wall seconds per realtime row (`None`: `samples` ticks, at most 20 s).
    pub realtime_s: Option<f64>,
    /// Realtime rows: plant and controller ask for SCHED_FIFO and locked memory.
    pub rt: bool,
    /// The executable whose `bench-peer` subcommand is the ping-pong peer.
    pub peer_exe: PathBuf,
    /// Set on SIGINT/SIGTERM: the path under way stops (its processes and domain removed)
    /// and no further path starts.
    pub stop: StopFlag,
}

impl Default for BenchOptions {
    fn default() -> Self {
        BenchOptions {
            wait: Wait::default(),
            samples: 20_000,
            rates_hz: vec![1000.0, 4000.0],
            pin: Vec::new(),
            out: PathBuf::from("bench"),
            laws: ControlLaw::ALL.to_vec(),
            rounds: 5,
            realtime_s: None,
            rt: true,
            peer_exe: std::env::current_exe().unwrap_or_else(|_| PathBuf::from("arm")),
            stop: StopFlag::new(),
        }
    }
}

/// The shortest warm-up of a measured path, ns. Two processes just started often share one
/// CPU (a child starts where its parent ran), and pollers that yield to each other there pay
/// a context switch a hop (an adaptive ping-pong 8–9 µs instead of 2–3 µs) until the scheduler
/// moves one, which takes milliseconds: a warm-up of a few hundred round trips measured the
/// placement, not the path.
pub const WARMUP_MIN_NS: u64 = 50_000_000;

impl BenchOptions {
    /// Unmeasured cycles before each path's samples (lasting at least [`WARMUP_MIN_NS`]).
    pub fn warmup(&self) -> usize {
        (self.samples / 10).clamp(20, 2000)
    }

    /// True when `pin` puts both sides (plant and controller) on one CPU.
    pub fn one_cpu(&self) -> bool {
        match self.pin.as_slice() {
            [_] => true,
            [a, b, ..] => a == b,
            [] => false,
        }
    }
}

/// Every row of a run and the distributions behind the measured ones (for the figure).
#[derive(Debug, Clone, Default)]
pub struct BenchReport {
    /// One row per path, ratios filled.
    pub rows: Vec<PathResult>,
    /// Latency distributions by path (measured paths only).
    pub distributions: Vec<(String, Latency)>,
    /// True if SIGINT/SIGTERM stopped the run before every path was measured.
    pub interrupted: bool,
    /// The real loop against its baseline in interleaved rounds (`--rounds`).
    pub interleaved: Option<RoundRatios>,
}

impl BenchReport {
    fn push(&mut self, row: PathResult, dist: Option<Latency>) {
        if let Some(d) = dist {
            if !d.is_empty() {
                self.distributions.push((row.path.clone(), d));
            }
        }
        self.rows.push(row);
    }
}

/// Makes a spawned process stop by itself when this process dies, even by SIGKILL
/// (`PR_SET_PDEATHSIG = SIGTERM`, checked against a parent that died before the call), and
/// puts it in its own process group, so a terminal's Ctrl-C reaches only this process, which
/// then stops it in order.
pub fn die_with_parent(cmd: &mut std::process::Command) {
    use std::os::unix::process::CommandExt;
    let parent = std::process::id() as libc::pid_t;
    // SAFETY: only async-signal-safe calls between fork and exec.
    unsafe {
        cmd.pre_exec(move || {
            libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM);
            if libc::getppid() != parent {
                // The parent died before the death signal was armed.
                libc::_exit(1);
            }
            libc::setpgid(0, 0);
            Ok(())
        });
    }
}

/// The benchmark's own domains (`bench-…-<pid>-…`) whose process is gone (it was killed
/// before it could remove them): their files in the shared-memory root and in `/dev/shm` are
/// removed. Returns the names removed. Domains of a live process are left alone.
pub fn reclaim_stale_domains() -> Vec<String> {
    let mut names = std::collections::BTreeSet::new();
    let base = Domain::new(arm_interfaces::domain::DEFAULT_DOMAIN)
        .ok()
        .and_then(|d| d.root_dir().parent().map(|p| p.to_path_buf()));
    if let Some(base) = base {
        if let Ok(entries) = std::fs::read_dir(base) {
            names.extend(
                entries
                    .flatten()
                    .map(|e| e.file_name().to_string_lossy().into_owned()),
            );
        }
    }
    if let Ok(entries) = std::fs::read_dir("/dev/shm") {
        for e in entries.flatten() {
            let n = e.file_name().to_string_lossy().into_owned();
            if let Some(rest) = n.strip_prefix("arm_") {
                if let Some((domain, _)) = rest.split_once('_') {
                    names.insert(domain.to_string());
                }
            }
        }
    }
    let me = std::process::id();
    let mut removed = Vec::new();
    for name in names {
        let Some(pid) = bench_domain_pid(&name) else {
            continue;
        };
        if pid == me || std::path::Path::new(&format!("/proc/{pid}")).exists() {
            continue;
        }
        if let Ok(d) = Domain::new(&name) {
            d.remove_leftovers();
            removed.push(name);
        }
    }
    removed
}

/// The pid in a domain name made by `Domain::unique("bench-…")`: `bench-xx-<pid>-<n>x<r>`.
fn bench_domain_pid(name: &str) -> Option<u32> {
    let rest = name.strip_prefix("bench-")?;
    let mut parts = rest.split('-');
    let _tag = parts.next()?;
    let pid = parts.next()?.parse().ok()?;
    let last = parts.next()?;
    (parts.next().is_none() && last.contains('x')).then_some(pid)
}

fn skip_reason(e: &BenchRunError) -> String {
    match e {
        BenchRunError::Skipped(s) => s.clone(),
        other => other.to_string(),
    }
}

/// How many paths [`run_latency`] measures (each announced by one `progress` line): the four
/// transport baselines, one loop per law, one per realtime rate, the viewer, the fan-out and the
/// full stack.
pub fn path_count(opts: &BenchOptions) -> usize {
    4 + opts.laws.len() + usize::from(opts.rounds >= 2) + opts.rates_hz.len() + 3
}

/// Measures every path in turn; `progress` gets one line per path as it starts.
pub fn run_latency(opts: &BenchOptions, progress: &dyn Fn(&str)) -> BenchReport {
    let mut rep = BenchReport::default();
    // Before each path: SIGINT/SIGTERM ends the run (the path under way already stopped its
    // processes and removed its domain).
    macro_rules! stop_here {
        () => {
            if opts.stop.is_set() {
                rep.interrupted = true;
                fill_ratios(&mut rep.rows);
                return rep;
            }
        };
    }
    let warmup = opts.warmup();
    let logs = opts.out.join("logs");
    let pin_pair = opts
        .pin
        .first()
        .map(|&a| (a, opts.pin.get(1).copied().unwrap_or(a)));

    // 1. Transport baselines.
    for t in [
        Transport::IoxEvent,
        Transport::IoxSpin,
        Transport::IoxAdaptive,
        Transport::Uds,
        Transport::Udp,
    ] {
        if t == Transport::IoxSpin && opts.one_cpu() {
            let why =
                "both sides pinned to one CPU: two busy-pollers only take turns at time slices";
            rep.push(
                PathResult::skipped(t.path(), t.wait(), why.to_string()),
                None,
            );
            continue;
        }
        stop_here!();
        progress(&format!(
            "measuring {} ({} round trips)",
            t.path(),
            opts.samples
        ));
        let o = PingPongOptions {
            samples: opts.samples,
            warmup,
            peer_exe: opts.peer_exe.clone(),
            pin: pin_pair,
            stop: opts.stop.clone(),
        };
        match transport::ping_pong(t, &o) {
            Ok(l) => rep.push(PathResult::from_latency(t.path(), t.wait(), &l), Some(l)),
            Err(e) => rep.push(
                PathResult::skipped(t.path(), t.wait(), skip_reason(&e)),
                None,
            ),
        }
    }

    let wait = opts.wait.name();
    let base = opts.wait.baseline();
    let lockstep_rate = opts.rates_hz.first().copied().unwrap_or(1000.0);
    let spec =
        |law: ControlLaw, mode: system::LoopMode, readers: bool, tag: String| system::LoopSpec {
            law,
            mode,
            wait: opts.wait.loop_wait(),
            readers,
            viewer: false,
            rt: false,
            samples: opts.samples,
            warmup,
            lockstep_rate_hz: lockstep_rate,
            pin: opts.pin.clone(),
            log_dir: logs.clone(),
            tag,
            stop: opts.stop.clone(),
        };

    // 2. The real loop, each law, lockstep.
    for &law in &opts.laws {
        let path = format!("loop/lockstep/{}", law.name());
        let cpath = format!("compute/{}", law.name());
        stop_here!();
        progress(&format!("measuring {path}"));
        match system::run_loop(&spec(law, system::LoopMode::Lockstep, false, path.clone())) {
            Ok(m) => {
                let mut row = PathResult::from_latency(&path, wait, &m.latency)
                    .with_baseline(base)
                    .with_note("state publish -> command receipt in the bench process; includes the control law");
                if let Some(s) = m.sim_speed {
                    row.extra.insert("sim_speed".into(), s);
                }
                row.extra
                    .insert("late_wakeups".into(), m.late_wakeups as f64);
                row.extra
                    .insert("compute_p50_us".into(), m.compute.quantile_us(0.5));
                row.extra
                    .insert("reaction_p50_us".into(), m.reaction.quantile_us(0.5));
                row.extra
                    .insert("reaction_p99_us".into(), m.reaction.quantile_us(0.99));
                rep.push(row, Some(m.latency));
                let crow = PathResult::from_latency(&cpath, "-", &m.compute).with_note(
                    "JointCommand::compute_ns: sample the trajectory + control law + saturation",
                );
                rep.push(crow, Some(m.compute));
            }
            Err(e) => {
                let why = skip_reason(&e);
                rep.push(
                    PathResult::skipped(&path, wait, why.clone()).with_baseline(base),
                    None,
                );
                rep.push(PathResult::skipped(&cpath, "-", why), None);
            }
        }
    }

    // 2b. The loop against its baseline, interleaved: one ratio of two sequential runs is at
    // the mercy of the VM's minute-to-minute swings; rounds of both show the spread.
    let law = opts
        .laws
        .iter()
        .copied()
        .find(|l| *l == ControlLaw::Rbf)
        .or(opts.laws.first().copied());
    if let (true, Some(law)) = (opts.rounds >= 2, law) {
        let path = format!("loop/lockstep/{}", law.name());
        stop_here!();
        progress(&format!(
            "measuring {path} against {base}, interleaved in {} rounds",
            opts.rounds
        ));
        let per_round = (opts.samples / opts.rounds).max(100);
        let baseline = opts.wait.transport();
        let mut rr = RoundRatios {
            path: path.clone(),
            baseline: base.to_string(),
            samples_per_round: per_round,
            rounds: Vec::new(),
        };
        for _ in 0..opts.rounds {
            stop_here!();
            let o = PingPongOptions {
                samples: per_round,
                warmup,
                peer_exe: opts.peer_exe.clone(),
                pin: pin_pair,
                stop: opts.stop.clone(),
            };
            let Ok(b) = transport::ping_pong(baseline, &o) else {
                break;
            };
            let mut s = spec(
                law,
                system::LoopMode::Lockstep,
                false,
                format!("{path}-rounds"),
            );
            s.samples = per_round;
            let Ok(m) = system::run_loop(&s) else {
                break;
            };
            rr.rounds
                .push((m.latency.quantile_us(0.5), b.quantile_us(0.5)));
        }
        if let (Some((median, lo, hi)), Some(row)) =
            (rr.spread(), rep.rows.iter_mut().find(|r| r.path == path))
        {
            row.extra.insert("interleaved_ratio_median".into(), median);
            row.extra.insert("interleaved_ratio_min".into(), lo);
            row.extra.insert("interleaved_ratio_max".into(), hi);
            row.extra
                .insert("interleaved_rounds".into(), rr.rounds.len() as f64);
        }
        rep.interleaved = Some(rr);
    }

    // Realtime ticks.
    for &hz in &opts.rates_hz {
        let path = format!("loop/realtime-{hz:.0}hz/rbf");
        stop_here!();
        progress(&format!("measuring {path}"));
        let mut s = spec(
            ControlLaw::Rbf,
            system::LoopMode::Realtime(hz),
            false,
            path.clone(),
        );
        // Realtime runs take samples / rate of wall time: at most 20 s unless asked.
        s.samples = match opts.realtime_s {
            Some(secs) => (hz * secs).round() as usize,
            None => s.samples.min((hz * 20.0) as usize),
        }
        .max(1);
        s.rt = opts.rt;
        match system::run_loop(&s) {
            Ok(m) => {
                let mut row = PathResult::from_latency(&path, wait, &m.latency)
                    .with_baseline(base)
                    .with_note(
                        "realtime: loop latency per tick; jitter = |state spacing - period|",
                    );
                if let Some(j) = &m.jitter {
                    row.extra.insert("jitter_p50_us".into(), j.quantile_us(0.5));
                    row.extra
                        .insert("jitter_p99_us".into(), j.quantile_us(0.99));
                    row.extra
                        .insert("jitter_p999_us".into(), j.quantile_us(0.999));
                    row.extra.insert("jitter_max_us".into(), j.max_us());
                }
                if let Some(held) = m.fifo_held {
                    row.extra
                        .insert("sched_fifo".into(), if held { 1.0 } else { 0.0 });
                }
                row.extra.insert("seconds".into(), m.ticks as f64 / hz);
                if let Some(c) = &m.machine {
                    // Per CPU, so it reads against the loop's one tick stream.
                    let cpus = (c.ticks as f64 / m.ticks.max(1) as f64).round().max(1.0);
                    row.extra
                        .insert("machine_misses_per_cpu".into(), c.misses as f64 / cpus);
                    row.extra
                        .insert("machine_jitter_p999_us".into(), c.jitter.quantile_us(0.999));
                    row.extra
                        .insert("machine_jitter_max_us".into(), c.jitter.max_us());
                }
                row.extra
                    .insert("deadline_misses".into(), m.deadline_misses as f64);
                row.extra.insert("ticks".into(), m.ticks as f64);
                row.extra
                    .insert("compute_p99_us".into(), m.compute.quantile_us(0.99));
                row.extra
                    .insert("reaction_p50_us".into(), m.reaction.quantile_us(0.5));
                rep.push(row, Some(m.latency));
            }
            Err(e) => rep.push(
                PathResult::skipped(&path, wait, skip_reason(&e)).with_baseline(base),
                None,
            ),
        }
    }

    // The first realtime loop again with a viewer connected and streaming: its cost.
    if let Some(&hz) = opts.rates_hz.first() {
        let base_path = format!("loop/realtime-{hz:.0}hz/rbf");
        let path = format!("viewer/realtime-{hz:.0}hz/rbf");
        stop_here!();
        progress(&format!(
            "measuring {path} (arm-viewer and a Foxglove client streaming)"
        ));
        let mut s = spec(
            ControlLaw::Rbf,
            system::LoopMode::Realtime(hz),
            false,
            path.clone(),
        );
        s.viewer = true;
        s.rt = opts.rt;
        s.samples = s.samples.min((hz * 20.0) as usize).max(1);
        match system::run_loop(&s) {
            Ok(m) => {
                let mut row = PathResult::from_latency(&path, wait, &m.latency)
                    .with_baseline(&base_path)
                    .with_note(format!(
                        "the loop of {base_path} with arm-viewer forwarding every channel to a connected Foxglove client ({} messages received); ratio = p50 / p50 without it (goal <= 1.05)",
                        m.viewer_messages
                    ));
                row.extra
                    .insert("viewer_messages".into(), m.viewer_messages as f64);
                row.extra
                    .insert("deadline_misses".into(), m.deadline_misses as f64);
                rep.push(row, Some(m.latency));
            }
            Err(e) => rep.push(
                PathResult::skipped(&path, wait, skip_reason(&e)).with_baseline(&base_path),
                None,
            ),
        }
    }

    // 3. Fan-out.
    let path = "fanout/lockstep/rbf".to_string();
    stop_here!();
    progress(&format!("measuring {path}"));
    match system::run_loop(&spec(
        ControlLaw::Rbf,
        system::LoopMode::Lockstep,
        true,
        path.clone(),
    )) {
        Ok(m) if m.readers.iter().any(|r| r == "recorder" || r == "planner") => {
            let mut row = PathResult::from_latency(&path, wait, &m.latency)
                .with_baseline("loop/lockstep/rbf")
                .with_note(format!("extra readers: {}", m.readers.join("; ")));
            if let Some(s) = m.sim_speed {
                row.extra.insert("sim_speed".into(), s);
            }
            rep.push(row, Some(m.latency));
        }
        Ok(m) => rep.push(
            PathResult::skipped(
                &path,
                wait,
                format!("no extra reader could run: {}", m.readers.join("; ")),
            ),
            None,
        ),
        Err(e) => rep.push(PathResult::skipped(&path, wait, skip_reason(&e)), None),
    }

    // 4. Full stack.
    let path = "stack/lockstep".to_string();
    stop_here!();
    progress(&format!(
        "measuring {path} (the paper task until the planner's verdict)"
    ));
    match system::run_full_stack(
        &logs,
        lockstep_rate,
        opts.wait.loop_wait(),
        &opts.pin,
        Duration::from_secs(180),
        &opts.stop,
    ) {
        Ok(m) => {
            let mut row = PathResult::from_latency(&path, wait, &m.period).with_note(format!(
                "loop period (state to state); {}; planner: {}",
                m.processes.join(", "),
                m.planner_exit
            ));
            row.extra.insert("sim_speed".into(), m.sim_speed);
            row.extra.insert("sim_s".into(), m.sim_s);
            row.extra.insert("wall_s".into(), m.wall_s);
            row.extra.insert("max_at_sim_s".into(), m.longest_at_s);
            rep.push(row, Some(m.period));
        }
        Err(e) => rep.push(PathResult::skipped(&path, wait, skip_reason(&e)), None),
    }

    stop_here!();
    fill_ratios(&mut rep.rows);
    rep
}

fn fmt_us(v: f64) -> String {
    if v >= 1000.0 {
        format!("{v:.0}")
    } else if v >= 100.0 {
        format!("{v:.1}")
    } else {
        format!("{v:.2}")
    }
}

/// The terminal table: one line per path (µs), skipped paths with their reason, and the
/// extra figures of each path below it.
pub fn render_table(rows: &[PathResult]) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:<30} {:<8} {:>7} {:>9} {:>9} {:>9} {:>9} {:>9}  {:<20} {:>6}",
        "path",
        "wait",
        "samples",
        "p50 µs",
        "p90 µs",
        "p99 µs",
        "p99.9 µs",
        "max µs",
        "baseline",
        "×p50"
    );
    for r in rows {
        if let Some(why) = &r.skipped {
            let _ = writeln!(s, "{:<30} {:<8} skipped: {why}", r.path, r.wait);
            continue;
        }
        let _ = writeln!(
            s,
            "{:<30} {:<8} {:>7} {:>9} {:>9} {:>9} {:>9} {:>9}  {:<20} {:>6}",
            r.path,
            r.wait,
            r.samples,
            fmt_us(r.p50_us),
            fmt_us(r.p90_us),
            fmt_us(r.p99_us),
            fmt_us(r.p999_us),
            fmt_us(r.max_us),
            r.baseline.as_deref().unwrap_or("-"),
            r.ratio_p50
                .map(|x| format!("{x:.2}"))
                .unwrap_or_else(|| "-".into()),
        );
        if !r.extra.is_empty() {
            let extra: Vec<String> = r
                .extra
                .iter()
                .map(|(k, v)| {
                    if v.fract() == 0.0 && v.abs() < 1e12 {
                        format!("{k}={v:.0}")
                    } else {
                        format!("{k}={v:.2}")
                    }
                })
                .collect();
            let _ = writeln!(s, "{:<30}   {}", "", extra.join("  "));
        }
    }
    s
}

/// The floors of issue 10, checked against a run: one line each, `ok`, `MISSED` or `n/a`.
pub fn render_floors(rows: &[PathResult], wait: Wait) -> String {
    let get = |p: &str| {
        rows.iter()
            .find(|r| r.path == p && r.skipped.is_none() && r.samples > 0)
    };
    let mut out = String::new();
    let verdict = |ok: bool| if ok { "ok" } else { "MISSED" };
    match get("loop/lockstep/rbf").and_then(|r| r.ratio_p50) {
        Some(x) => {
            out += &format!(
                "floor: real loop p50 <= 1.3x {} p50: {x:.2}x {}\n",
                wait.baseline(),
                verdict(x <= 1.3)
            )
        }
        None => out += "floor: real loop p50 <= 1.3x baseline: n/a\n",
    }
    match get("compute/rbf") {
        Some(r) => {
            out += &format!(
                "floor: rbf compute p99 <= 5 µs: {:.2} µs {}\n",
                r.p99_us,
                verdict(r.p99_us <= 5.0)
            )
        }
        None => out += "floor: rbf compute p99 <= 5 µs: n/a\n",
    }
    if let Some(m) = get("loop/lockstep/rbf").and_then(|r| r.extra.get("interleaved_ratio_median"))
    {
        out += &format!(
            "goal: real loop p50 <= 1.1x {} p50, median over the interleaved rounds: {m:.2}x {}\n",
            wait.baseline(),
            verdict(*m <= 1.1)
        );
    }
    // Issue 18: 60x with a waiting loop, 100x with two busy-polling cores.
    let floor = if wait == Wait::Spin { 100.0 } else { 60.0 };
    match get("stack/lockstep").and_then(|r| r.extra.get("sim_speed").copied()) {
        Some(x) => {
            // The machine's minute, measured in the same run: the loop without the recorder
            // and the planner, and its transport's ping-pong.
            let loop_alone = get("loop/lockstep/rbf").and_then(|r| r.extra.get("sim_speed"));
            let ping = get(wait.baseline()).map(|r| r.p50_us);
            let context = match (loop_alone, ping) {
                (Some(l), Some(p)) => format!(
                    " (this run: the loop alone {l:.1}x, stack/loop {:.2}; {} p50 {p:.2} µs)",
                    x / l,
                    wait.baseline()
                ),
                _ => String::new(),
            };
            out += &format!(
                "floor: full stack >= {floor:.0}x real time ({}): {x:.1}x {}{context}\n",
                wait.name(),
                verdict(x >= floor)
            )
        }
        None => out += &format!("floor: full stack >= {floor:.0}x real time: n/a\n"),
    }
    out + &render_realtime(rows)
}

/// One line on the real-time priority the realtime rows got, then one per realtime row:
/// deadline misses over its seconds and the tick jitter's p99.9.
pub fn render_realtime(rows: &[PathResult]) -> String {
    let rt: Vec<&PathResult> = rows
        .iter()
        .filter(|r| r.path.starts_with("loop/realtime-") && r.skipped.is_none())
        .collect();
    if rt.is_empty() {
        return String::new();
    }
    let held: Vec<Option<bool>> = rt
        .iter()
        .map(|r| r.extra.get("sched_fifo").map(|v| *v > 0.0))
        .collect();
    let mut out = if held.iter().all(|h| *h == Some(true)) {
        format!(
            "real-time priority: held (plant SCHED_FIFO {}, controller {}, memory locked)\n",
            system::PLANT_FIFO,
            system::CONTROLLER_FIFO
        )
    } else if held.iter().all(|h| h.is_none()) {
        "real-time priority: not asked (--no-rt): the realtime rows ran on the normal scheduler\n"
            .to_string()
    } else {
        "real-time priority: NOT held: the realtime rows ran on the normal scheduler (run as root or with CAP_SYS_NICE; `arm doctor` checks)\n"
            .to_string()
    };
    for r in rt {
        let x = |k: &str| r.extra.get(k).copied().unwrap_or(f64::NAN);
        out += &format!(
            "{}: {:.0} deadline misses in {:.1} s, tick jitter p99.9 {:.1} µs, max {:.1} µs",
            r.path,
            x("deadline_misses"),
            x("seconds"),
            x("jitter_p999_us"),
            x("jitter_max_us")
        );
        if r.extra.contains_key("machine_misses_per_cpu") {
            out += &format!(
                "; the machine in the same seconds (one idle timer thread per CPU, SCHED_FIFO 85 when held): {:.1} misses per CPU, jitter p99.9 {:.1} µs, max {:.1} µs",
                x("machine_misses_per_cpu"),
                x("machine_jitter_p999_us"),
                x("machine_jitter_max_us")
            );
        }
        out += "\n";
    }
    out
}

/// The change per path against an older run (`--compare OLD.json`).
pub fn render_compare(changes: &[PathChange]) -> String {
    use std::fmt::Write;
    let pct = |x: Option<f64>| {
        x.map(|v| format!("{:+.1}%", v * 100.0))
            .unwrap_or_else(|| "-".into())
    };
    let val = |x: Option<f64>| x.map(fmt_us).unwrap_or_else(|| "-".into());
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:<30} {:>9} {:>9} {:>8} {:>9} {:>9} {:>8}",
        "path", "old p50", "new p50", "Δp50", "old p99", "new p99", "Δp99"
    );
    for c in changes {
        let _ = writeln!(
            s,
            "{:<30} {:>9} {:>9} {:>8} {:>9} {:>9} {:>8}",
            c.path,
            val(c.p50_us.0),
            val(c.p50_us.1),
            pct(c.p50_change()),
            val(c.p99_us.0),
            val(c.p99_us.1),
            pct(c.p99_change()),
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(path: &str, p50: u64) -> PathResult {
        let mut l = Latency::new();
        for _ in 0..10 {
            l.record_ns(p50);
        }
        PathResult::from_latency(path, "event", &l)
    }

    #[test]
    fn the_table_shows_every_path_and_why_one_was_skipped() {
        let mut rows = vec![
            row("iox/event", 8_000),
            row("loop/lockstep/rbf", 10_000).with_baseline("iox/event"),
            PathResult::skipped("fanout/lockstep/rbf", "event", "'arm-recorder' not found"),
        ];
        fill_ratios(&mut rows);
        let sut = render_table(&rows);
        assert!(sut.contains("iox/event"));
        assert!(sut.contains("1.25"), "{sut}");
        assert!(sut.contains("skipped: 'arm-recorder' not found"));
    }

    #[test]
    fn floors_are_judged_from_the_rows() {
        let mut rows = vec![
            row("iox/event", 8_000),
            row("loop/lockstep/rbf", 12_000).with_baseline("iox/event"),
            row("compute/rbf", 3_000),
        ];
        let mut stack = row("stack/lockstep", 20_000);
        stack.extra.insert("sim_speed".into(), 45.0);
        rows.push(stack);
        fill_ratios(&mut rows);
        let sut = render_floors(&rows, Wait::Event);
        // without the loop's own sim speed, no same-run context
        assert!(!sut.contains("this run:"), "{sut}");
        rows[1].extra.insert("sim_speed".into(), 90.0);
        let sut = render_floors(&rows, Wait::Event);
        assert!(
            sut.contains(
                "(this run: the loop alone 90.0x, stack/loop 0.50; iox/event p50 8.00 µs)"
            ),
            "{sut}"
        );
        assert!(sut.contains("1.50x MISSED"), "{sut}");
        assert!(sut.contains("3.00 µs ok"), "{sut}");
        assert!(
            sut.contains(">= 60x real time (event): 45.0x MISSED"),
            "{sut}"
        );
        rows.last_mut()
            .unwrap()
            .extra
            .insert("sim_speed".into(), 61.0);
        assert!(render_floors(&rows, Wait::Adaptive).contains("61.0x ok"));
        assert!(render_floors(&rows, Wait::Spin).contains(">= 100x real time (spin): 61.0x MISSED"));
    }

    #[test]
    fn the_realtime_lines_say_whether_fifo_was_held_and_count_misses() {
        let rt = |held: Option<f64>, misses: f64| {
            let mut r = row("loop/realtime-1000hz/rbf", 50_000);
            r.extra.insert("deadline_misses".into(), misses);
            r.extra.insert("seconds".into(), 60.0);
            r.extra.insert("jitter_p999_us".into(), 12.5);
            r.extra.insert("jitter_max_us".into(), 40.0);
            if let Some(h) = held {
                r.extra.insert("sched_fifo".into(), h);
            }
            r
        };
        let sut = render_realtime(&[rt(Some(1.0), 0.0)]);
        assert!(sut.starts_with("real-time priority: held"), "{sut}");
        assert!(
            sut.contains("0 deadline misses in 60.0 s, tick jitter p99.9 12.5 µs"),
            "{sut}"
        );
        assert!(render_realtime(&[rt(Some(0.0), 3.0)]).contains("NOT held"));
        assert!(render_realtime(&[rt(None, 3.0)]).contains("not asked"));
        assert_eq!(render_realtime(&[row("iox/event", 1)]), "");
    }

    #[test]
    fn only_the_benchmarks_own_domain_names_give_a_pid() {
        assert_eq!(bench_domain_pid("bench-lp-4242-3x17"), Some(4242));
        assert_eq!(bench_domain_pid("bench-io-7-0x0"), Some(7));
        assert_eq!(bench_domain_pid("bench"), None);
        assert_eq!(bench_domain_pid("bench-lp-x-3x17"), None);
        assert_eq!(bench_domain_pid("compare"), None);
        assert_eq!(bench_domain_pid("bench-lp-12-3x1-more"), None);
    }

    #[test]
    fn a_dead_benchmarks_domain_is_reclaimed_and_a_live_ones_is_kept() {
        // A pid that is not running: the highest a kernel hands out, plus one.
        let dead = Domain::new("bench-lp-4194305-0x1").unwrap();
        let live = Domain::new(&format!("bench-lp-{}-0x2", std::process::id())).unwrap();
        for d in [&dead, &live] {
            d.ensure_private_root().unwrap();
        }
        let removed = reclaim_stale_domains();
        assert!(removed.contains(&dead.name().to_string()), "{removed:?}");
        assert!(!dead.root_dir().exists());
        assert!(live.root_dir().exists());
        live.remove_leftovers();
    }

    #[test]
    fn the_comparison_prints_the_relative_change() {
        let old = vec![row("uds", 4_000)];
        let new = vec![row("uds", 3_000)];
        let sut = render_compare(&stats::compare(&old, &new));
        assert!(sut.contains("-25.0%"), "{sut}");
    }
}
