//! `arm bench latency`: latency between processes, with baselines measured in the same run
//! (see [`crate::bench`]), and the hidden `arm bench-peer`, the second process of a ping-pong.
//!
//! Stages: parse and validate the flags (and read `--compare OLD.json`) before anything runs →
//! remove the domains of a benchmark that was killed → measure every path (SIGINT/SIGTERM stop
//! the path under way, its processes and its domain, and end the run with exit 130) → print the table and the floors, write `latency.json` and
//! `latency.png` into `--out`, print the change against the old run.

use crate::bench::{self, stats, transport::Transport, BenchOptions, Wait};
use crate::CliError;
use arm_interfaces::ControlLaw;
use arm_runtime::StopFlag;
use std::path::PathBuf;

/// Most samples per path `--samples` takes (at 1 kHz the realtime paths are capped at 20 s
/// anyway; ten million round trips of the fastest path take minutes).
pub const MAX_SAMPLES: usize = 10_000_000;

/// Most rounds `--rounds` takes.
pub const MAX_ROUNDS: usize = 100;

/// `arm bench …`
#[derive(Debug, clap::Subcommand)]
pub enum BenchCommand {
    /// Round-trip latency of every path that matters, beside transport baselines.
    Latency(LatencyArgs),
}

/// `arm bench latency` flags.
#[derive(Debug, Clone, clap::Args)]
pub struct LatencyArgs {
    /// Wait strategy of the real loop (and of the iceoryx2 baseline it is compared with).
    #[arg(long, value_enum, default_value_t = Wait::Adaptive)]
    pub wait: Wait,
    /// Samples per path.
    #[arg(long, default_value_t = 20_000)]
    pub samples: usize,
    /// Rounds in which the real loop (rbf) and its iceoryx2 baseline are measured in turn
    /// (baseline, loop, baseline, …; `--samples` split over them): the ratio's median and
    /// range. 0 or 1: no interleaved measurement.
    #[arg(long, default_value_t = 5)]
    pub rounds: usize,
    /// Realtime tick rates, Hz, comma separated (the lockstep plant steps at the first).
    #[arg(long, value_delimiter = ',', default_values_t = [1000.0, 4000.0])]
    pub rate: Vec<f64>,
    /// CPUs to pin to, comma separated: the measuring side (and plant) on the first, the peer
    /// (and controller) on the second.
    #[arg(long, value_delimiter = ',')]
    pub pin: Vec<usize>,
    /// Output directory for latency.json, latency.png and the process logs.
    #[arg(long, default_value = "bench")]
    pub out: PathBuf,
    /// An older latency.json: print the change per path.
    #[arg(long, value_name = "OLD.json")]
    pub compare: Option<PathBuf>,
    /// Control laws of the real loop, comma separated (default: all).
    #[arg(long, value_delimiter = ',')]
    pub law: Vec<ControlLaw>,
    /// Wall seconds per realtime row (default: `--samples` ticks, at most 20 s), e.g. 60.
    #[arg(long, value_name = "SECONDS")]
    pub realtime_s: Option<f64>,
    /// Realtime rows on the normal scheduler (by default plant and controller ask for
    /// SCHED_FIFO 90 and 80 and locked memory, as the hardware profile does).
    #[arg(long)]
    pub no_rt: bool,
}

/// `arm bench-peer` (hidden): the echoing side of one ping-pong.
#[derive(Debug, Clone, clap::Args)]
pub struct BenchPeerArgs {
    /// The transport.
    #[arg(long, value_enum)]
    pub transport: Transport,
    /// Domain (iceoryx2), socket directory (uds) or host:port (udp) of the measuring side.
    #[arg(long)]
    pub addr: String,
    /// CPU to pin to.
    #[arg(long)]
    pub cpu: Option<usize>,
}

/// Checks the flags; the error names the flag and the value.
pub fn options(a: &LatencyArgs) -> Result<BenchOptions, CliError> {
    if a.samples == 0 || a.samples > MAX_SAMPLES {
        return Err(CliError::BadInput(format!(
            "--samples {}: expected 1 to {MAX_SAMPLES}",
            a.samples
        )));
    }
    if a.rounds > MAX_ROUNDS {
        return Err(CliError::BadInput(format!(
            "--rounds {}: expected 0 to {MAX_ROUNDS}",
            a.rounds
        )));
    }
    if let Some(r) = a
        .rate
        .iter()
        .find(|r| !(r.is_finite() && **r > 0.0 && **r <= 100_000.0))
    {
        return Err(CliError::BadInput(format!(
            "--rate {r}: expected a rate in (0, 100000] Hz"
        )));
    }
    if a.rate.is_empty() {
        return Err(CliError::BadInput("--rate: give at least one rate".into()));
    }
    let cpus = online_cpus();
    if let Some(c) = a.pin.iter().find(|c| **c >= cpus) {
        return Err(CliError::BadInput(format!(
            "--pin {c}: this machine has CPUs 0..{}",
            cpus - 1
        )));
    }
    if let Some(secs) = a.realtime_s {
        if !(secs.is_finite() && secs > 0.0 && secs <= 3600.0) {
            return Err(CliError::BadInput(format!(
                "--realtime-s {secs}: expected (0, 3600] seconds"
            )));
        }
    }
    let mut o = BenchOptions {
        wait: a.wait,
        realtime_s: a.realtime_s,
        rt: !a.no_rt,
        samples: a.samples,
        rounds: a.rounds,
        rates_hz: a.rate.clone(),
        pin: a.pin.clone(),
        out: a.out.clone(),
        ..BenchOptions::default()
    };
    if o.wait == Wait::Spin && o.one_cpu() {
        return Err(CliError::BadInput(format!(
            "--wait spin --pin {}: two busy-polling sides on one CPU only take turns at the \
             scheduler's time slices; give two CPUs, or use --wait event to co-locate the loop",
            a.pin
                .iter()
                .map(|c| c.to_string())
                .collect::<Vec<_>>()
                .join(",")
        )));
    }
    if !a.law.is_empty() {
        o.laws = a.law.clone();
    }
    Ok(o)
}

fn online_cpus() -> usize {
    // SAFETY: plain sysconf query.
    unsafe { libc::sysconf(libc::_SC_NPROCESSORS_ONLN) }.max(1) as usize
}

/// Runs `arm bench …`.
pub fn run(c: BenchCommand) -> Result<(), CliError> {
    match c {
        BenchCommand::Latency(a) => latency(&a),
    }
}

fn latency(a: &LatencyArgs) -> Result<(), CliError> {
    let mut opts = options(a)?;
    opts.stop = StopFlag::install()
        .map_err(|e| CliError::Ipc(format!("cannot install the signal handler: {e}")))?;
    let old = match &a.compare {
        Some(p) => {
            Some(stats::read_json(p).map_err(|e| CliError::BadInput(format!("--compare {e}")))?)
        }
        None => None,
    };
    std::fs::create_dir_all(opts.out.join("logs"))
        .map_err(|e| CliError::output("create", &opts.out.join("logs"), e))?;
    for d in bench::reclaim_stale_domains() {
        eprintln!("arm bench: removed domain '{d}' left by a benchmark that was killed");
    }
    // A bar over the paths on a terminal; the same lines as always otherwise.
    let progress = crate::progress::Progress::new(
        "arm bench",
        bench::path_count(&opts) as u64,
        crate::progress::stderr_is_terminal(),
        true,
    );
    let report = bench::run_latency(&opts, &|line| progress.step(line));
    progress.finish();
    if report.interrupted {
        return Err(CliError::Interrupted(
            "arm bench stopped before every path ran; its processes and domains are removed".into(),
        ));
    }
    println!("{}", bench::render_table(&report.rows));
    print!("{}", bench::render_floors(&report.rows, opts.wait));
    if let Some(r) = &report.interleaved {
        println!("{}", r.render());
    }
    let json = opts.out.join("latency.json");
    stats::write_json(&json, &report.rows).map_err(|e| CliError::Io(e.to_string()))?;
    let png = opts.out.join("latency.png");
    let series: Vec<(String, &stats::Latency)> = report
        .distributions
        .iter()
        .map(|(n, l)| (n.clone(), l))
        .collect();
    bench::plot::plot_cdf(&png, "rbf-arm: latency between processes (CDF)", &series)
        .map_err(|e| CliError::Io(e.to_string()))?;
    println!("wrote {} and {}", json.display(), png.display());
    if let Some(old) = old {
        println!(
            "\nchange against {}:",
            a.compare
                .as_ref()
                .map(|p| p.display().to_string())
                .unwrap_or_default()
        );
        print!(
            "{}",
            bench::render_compare(&stats::compare(&old, &report.rows))
        );
    }
    Ok(())
}

/// Runs `arm bench-peer`.
pub fn run_peer(a: BenchPeerArgs) -> Result<(), CliError> {
    let cpus = online_cpus();
    if let Some(c) = a.cpu.filter(|c| *c >= cpus) {
        return Err(CliError::BadInput(format!(
            "--cpu {c}: this machine has CPUs 0..{}",
            cpus - 1
        )));
    }
    bench::transport::run_peer(a.transport, &a.addr, a.cpu)
        .map_err(|e| CliError::Ipc(e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cli::{Cli, Command};
    use clap::Parser;

    fn parse(args: &[&str]) -> LatencyArgs {
        let cli = Cli::try_parse_from(args).unwrap();
        match cli.command {
            Command::Bench(BenchCommand::Latency(a)) => a,
            other => panic!("parsed as {other:?}"),
        }
    }

    #[test]
    fn bench_latency_flags_parse_into_options() {
        let a = parse(&[
            "arm",
            "bench",
            "latency",
            "--wait",
            "spin",
            "--samples",
            "500",
            "--rate",
            "1000,2000",
            "--law",
            "rbf,pd",
            "--out",
            "/tmp/x",
        ]);
        let sut = options(&a).unwrap();
        assert_eq!(sut.wait, Wait::Spin);
        assert_eq!(sut.samples, 500);
        assert_eq!(sut.rates_hz, vec![1000.0, 2000.0]);
        assert_eq!(sut.laws, vec![ControlLaw::Rbf, ControlLaw::Pd]);
        assert_eq!(sut.out, PathBuf::from("/tmp/x"));
    }

    #[test]
    fn bad_bench_flags_are_refused_naming_the_flag() {
        let e = options(&parse(&["arm", "bench", "latency", "--samples", "0"])).unwrap_err();
        assert!(e.to_string().contains("--samples 0"), "{e}");
        let e = options(&parse(&[
            "arm",
            "bench",
            "latency",
            "--samples",
            "1000000000000",
        ]))
        .unwrap_err();
        assert!(e.to_string().contains("--samples 1000000000000"), "{e}");
        let e = options(&parse(&["arm", "bench", "latency", "--rate", "0"])).unwrap_err();
        assert!(e.to_string().contains("--rate 0"), "{e}");
        let e = options(&parse(&["arm", "bench", "latency", "--rounds", "101"])).unwrap_err();
        assert!(e.to_string().contains("--rounds 101"), "{e}");
        let ok = options(&parse(&["arm", "bench", "latency", "--rounds", "0"])).unwrap();
        assert_eq!(ok.rounds, 0);
        let e = options(&parse(&[
            "arm", "bench", "latency", "--wait", "spin", "--pin", "0,0",
        ]))
        .unwrap_err();
        assert!(e.to_string().contains("--wait spin --pin 0,0"), "{e}");
        let e = options(&parse(&["arm", "bench", "latency", "--pin", "4096"])).unwrap_err();
        assert!(e.to_string().contains("--pin 4096"), "{e}");
    }

    #[test]
    fn the_peer_command_is_hidden_but_parses() {
        let cli = Cli::try_parse_from([
            "arm",
            "bench-peer",
            "--transport",
            "udp",
            "--addr",
            "127.0.0.1:9",
        ])
        .unwrap();
        assert!(matches!(cli.command, Command::BenchPeer(_)));
        use clap::CommandFactory;
        let help = Cli::command().render_help().to_string();
        assert!(!help.contains("bench-peer"), "{help}");
    }
}
