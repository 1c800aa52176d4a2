//! `arm top [--domain NAME] [--once]`: the live [`Diagnostics`] of every process of a running
//! system, one row per process, refreshed every `--interval-s` (ANSI clear when stdout is a
//! terminal).
//!
//! Stages: open the diagnostics channel of the domain (as one more subscriber) → collect the
//! newest report per process ([`TopView::update`]) → render ([`TopView::render`]) with each
//! process's state: `ok`, `silent N.Ns` (no report for more than [`SILENT_AFTER_S`]) or `dead`
//! (its iceoryx2 node is dead or gone, from `Domain::nodes()`). `--once` waits until every
//! diagnostics publisher of the domain has reported (at most [`ONCE_WAIT_S`]) and prints one
//! snapshot.

use crate::CliError;
use arm_interfaces::clock::monotonic_ns;
use arm_interfaces::domain::{NodeInfo, DEFAULT_DOMAIN};
use arm_interfaces::{services, Diagnostics, Domain, ProcessRole};
use iceoryx2::prelude::*;
use std::collections::BTreeMap;
use std::io::{IsTerminal, Write};
use std::time::Duration;

/// A process without a report for longer than this (s) is shown as silent.
pub const SILENT_AFTER_S: f64 = 2.5;
/// The node name `arm top` itself uses (not shown as a process).
pub const TOP_NODE: &str = "arm-top";
/// `--once` waits at most this long (s) for every publisher's report.
pub const ONCE_WAIT_S: f64 = 2.5;

/// `arm top` flags.
#[derive(Debug, Clone, clap::Args)]
pub struct TopArgs {
    /// Domain of the running system.
    #[arg(long, default_value = DEFAULT_DOMAIN)]
    pub domain: String,
    /// Print one snapshot and exit.
    #[arg(long)]
    pub once: bool,
    /// Refresh period, s.
    #[arg(long, default_value_t = 1.0)]
    pub interval_s: f64,
}

/// The liveness of one process.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Liveness {
    /// Reporting.
    Ok,
    /// No report for this many seconds (over [`SILENT_AFTER_S`]).
    Silent(f64),
    /// Its node is dead or no longer listed.
    Dead,
}

/// The newest report of every process seen.
#[derive(Debug, Clone, Default)]
pub struct TopView {
    rows: BTreeMap<(u32, String), (Diagnostics, u64)>,
}

impl TopView {
    /// An empty view.
    pub fn new() -> Self {
        Self::default()
    }

    /// Takes a report received at `now_ns` (`CLOCK_MONOTONIC`).
    pub fn update(&mut self, d: &Diagnostics, now_ns: u64) {
        self.rows
            .insert((d.pid, d.name().to_string()), (*d, now_ns));
    }

    /// Number of processes seen.
    pub fn len(&self) -> usize {
        self.rows.len()
    }

    /// True if no report arrived yet.
    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }

    /// The liveness of process `pid` last heard of at `seen_ns`.
    pub fn liveness(pid: u32, seen_ns: u64, now_ns: u64, nodes: &[NodeInfo]) -> Liveness {
        let alive = nodes.iter().any(|n| n.alive && n.pid == Some(pid as i32));
        if !alive {
            return Liveness::Dead;
        }
        let age = now_ns.saturating_sub(seen_ns) as f64 * 1e-9;
        if age > SILENT_AFTER_S {
            Liveness::Silent(age)
        } else {
            Liveness::Ok
        }
    }

    /// The table at `now_ns`, given the domain's nodes.
    pub fn render(&self, domain: &str, now_ns: u64, nodes: &[NodeInfo]) -> String {
        use std::fmt::Write;
        let mut s = String::new();
        let live = nodes.iter().filter(|n| n.alive).count();
        let dead = nodes.len() - live;
        let _ = writeln!(
            s,
            "arm top: domain '{domain}', {} processes reporting, {live} live nodes, {dead} dead",
            self.rows.len()
        );
        let _ = writeln!(
            s,
            "{:<12} {:>7} {:<10} {:>10} {:>23} {:>23} {:>23} {:>8} {:>6}  {:<10} counters",
            "name",
            "pid",
            "role",
            "cycles",
            "period ms mean/p99/max",
            "exec µs mean/p99/max",
            "latency µs p50/p99/max",
            "overruns",
            "faults",
            "state"
        );
        let ms = |v: f64| format!("{:.3}", v * 1e3);
        let us = |v: f64| format!("{:.1}", v * 1e6);
        for ((pid, name), (d, seen)) in &self.rows {
            let role = ProcessRole::from_u32(d.role)
                .map(|r| r.name())
                .unwrap_or("?");
            let state = match Self::liveness(*pid, *seen, now_ns, nodes) {
                Liveness::Ok => "ok".to_string(),
                Liveness::Silent(age) => format!("silent {age:.1}s"),
                Liveness::Dead => "dead".to_string(),
            };
            let counters = counter_list(d);
            let _ = writeln!(
                s,
                "{:<12} {:>7} {:<10} {:>10} {:>23} {:>23} {:>23} {:>8} {:>6}  {:<10} {}",
                name,
                pid,
                role,
                d.cycles,
                format!(
                    "{}/{}/{}",
                    ms(d.period_mean_s),
                    ms(d.period_p99_s),
                    ms(d.period_max_s)
                ),
                format!(
                    "{}/{}/{}",
                    us(d.exec_mean_s),
                    us(d.exec_p99_s),
                    us(d.exec_max_s)
                ),
                format!(
                    "{}/{}/{}",
                    us(d.latency_p50_s),
                    us(d.latency_p99_s),
                    us(d.latency_max_s)
                ),
                d.overruns,
                d.faults,
                state,
                counters.join(" ")
            );
        }
        // Nodes of the domain that sent nothing yet (or died before we heard from them).
        for n in nodes {
            let reported = self.rows.keys().any(|(pid, _)| Some(*pid as i32) == n.pid);
            if reported
                || n.name == TOP_NODE
                || (n.alive && n.pid == Some(std::process::id() as i32))
            {
                continue;
            }
            let pid = n.pid.map(|p| p.to_string()).unwrap_or_else(|| "?".into());
            let state = if n.alive { "no report" } else { "dead" };
            let name = if n.name.is_empty() {
                "?"
            } else {
                n.name.as_str()
            };
            let _ = writeln!(s, "{name:<12} {pid:>7} {:<10} {:>10} {state}", "-", "-");
        }
        if self.rows.is_empty() {
            let _ = writeln!(s, "(no diagnostics received yet)");
        }
        s
    }
}

/// Runs `arm top`.
pub fn run(a: TopArgs) -> Result<(), CliError> {
    if !(a.interval_s.is_finite() && (0.05..=3600.0).contains(&a.interval_s)) {
        return Err(CliError::BadInput(format!(
            "--interval-s {}: expected 0.05 to 3600 s",
            a.interval_s
        )));
    }
    let domain =
        Domain::new(&a.domain).map_err(|e| CliError::BadInput(format!("--domain: {e}")))?;
    let node = domain
        .node("arm-top")
        .map_err(|e| CliError::ipc("node 'arm-top'", e))?;
    let svc = services::diagnostics(&node).map_err(|e| CliError::ipc("diagnostics service", e))?;
    let sub = svc
        .subscriber_builder()
        .buffer_size(256)
        .create()
        .map_err(|e| CliError::ipc("diagnostics subscriber", e))?;
    let mut view = TopView::new();
    let drain = |view: &mut TopView| {
        while let Ok(Some(s)) = sub.receive() {
            view.update(s.payload(), monotonic_ns());
        }
    };

    if a.once {
        let end = monotonic_ns() + (ONCE_WAIT_S * 1e9) as u64;
        loop {
            drain(&mut view);
            let publishers = svc.dynamic_config().number_of_publishers();
            if (publishers > 0 && view.len() >= publishers) || monotonic_ns() >= end {
                break;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        print!(
            "{}",
            view.render(domain.name(), monotonic_ns(), &domain.nodes())
        );
        return Ok(());
    }

    let stop = arm_runtime::StopFlag::install()
        .map_err(|e| CliError::ipc("cannot install the signal handler", e))?;
    let tty = std::io::stdout().is_terminal();
    let period = Duration::from_secs_f64(a.interval_s);
    while !stop.is_set() {
        drain(&mut view);
        let text = view.render(domain.name(), monotonic_ns(), &domain.nodes());
        let mut out = std::io::stdout().lock();
        let res = if tty {
            write!(out, "\x1b[2J\x1b[H{text}")
        } else {
            writeln!(out, "{text}")
        };
        if res.and_then(|_| out.flush()).is_err() {
            return Ok(()); // broken pipe: the reader went away
        }
        let end = monotonic_ns() + period.as_nanos() as u64;
        while monotonic_ns() < end && !stop.is_set() {
            std::thread::sleep(Duration::from_millis(50));
        }
    }
    Ok(())
}

/// The counters of `d` as `name=value`, with the per-joint ones (`kind_jN`) shown as one
/// `kind=[v1,v2,…]` list per kind.
fn counter_list(d: &Diagnostics) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    let mut lists: Vec<(String, Vec<u64>)> = Vec::new();
    for c in d.counters() {
        let name = c.name();
        match name.rsplit_once("_j") {
            Some((kind, j)) if j.parse::<u8>().is_ok() => {
                match lists.iter_mut().find(|(k, _)| k == kind) {
                    Some((_, values)) => values.push(c.value),
                    None => lists.push((kind.to_string(), vec![c.value])),
                }
            }
            _ => out.push(format!("{name}={}", c.value)),
        }
    }
    for (kind, values) in lists {
        let values: Vec<String> = values.iter().map(u64::to_string).collect();
        out.push(format!("{kind}=[{}]", values.join(",")));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn node(pid: i32, alive: bool) -> NodeInfo {
        NodeInfo {
            name: "plant".into(),
            pid: Some(pid),
            alive,
        }
    }

    fn report(pid: u32) -> Diagnostics {
        let mut d = Diagnostics::new(ProcessRole::Plant, "plant");
        d.pid = pid;
        d.cycles = 1234;
        d.period_mean_s = 0.001;
        d.exec_p99_s = 4.2e-6;
        d.set_counter(0, "rejected", 3);
        d
    }

    #[test]
    fn a_reporting_process_is_a_row_with_its_figures() {
        let mut sut = TopView::new();
        sut.update(&report(42), 1_000);
        let text = sut.render("d", 1_000 + 500_000_000, &[node(42, true)]);
        assert!(text.contains("plant"), "{text}");
        assert!(text.contains("1234"), "{text}");
        assert!(text.contains("1.000/"), "{text}");
        assert!(text.contains("rejected=3"), "{text}");
        assert!(text.contains(" ok "), "{text}");
    }

    #[test]
    fn per_joint_counters_are_shown_as_one_list_per_kind() {
        let mut d = report(1);
        d.set_joint_counters(
            12,
            &arm_interfaces::diagnostics::joint_counters::SLEWED,
            &[0, 4, 1],
        );
        d.set_counter(6, "slew_limited", 5);
        assert_eq!(
            counter_list(&d),
            vec!["rejected=3", "slew_limited=5", "slew=[0,4,1]"]
        );
    }

    #[test]
    fn a_process_without_a_report_for_over_2_5_s_is_silent() {
        let now = 10_000_000_000;
        assert_eq!(
            TopView::liveness(7, now - 2_000_000_000, now, &[node(7, true)]),
            Liveness::Ok
        );
        assert!(
            matches!(TopView::liveness(7, now - 3_000_000_000, now, &[node(7, true)]), Liveness::Silent(a) if (a - 3.0).abs() < 1e-9)
        );
    }

    #[test]
    fn a_process_whose_node_is_dead_or_gone_is_dead() {
        assert_eq!(
            TopView::liveness(7, 0, 0, &[node(7, false)]),
            Liveness::Dead
        );
        assert_eq!(TopView::liveness(7, 0, 0, &[node(8, true)]), Liveness::Dead);
        let mut sut = TopView::new();
        sut.update(&report(7), 0);
        assert!(sut.render("d", 0, &[]).contains("dead"));
    }

    #[test]
    fn a_node_that_never_reported_is_listed_with_its_state() {
        let sut = TopView::new();
        let mut dead = node(11, false);
        dead.name = "controller".into();
        let text = sut.render("d", 0, &[node(10, true), dead]);
        let row = |name: &str| {
            text.lines()
                .find(|l| l.starts_with(name))
                .unwrap()
                .to_string()
        };
        assert!(row("plant").ends_with("no report"), "{text}");
        assert!(row("controller").ends_with("dead"), "{text}");
    }

    #[test]
    fn a_newer_report_replaces_the_older_one() {
        let mut sut = TopView::new();
        let mut d = report(5);
        sut.update(&d, 0);
        d.cycles = 99_999;
        sut.update(&d, 1);
        assert_eq!(sut.len(), 1);
        assert!(sut.render("d", 1, &[node(5, true)]).contains("99999"));
    }
}
