//! `arm doctor [--cabinet FILE] [--domain D] [--unit FILE] [--json]`: checks the machine the
//! way a controls engineer would before a first run on a cabinet PC, each finding a [`Check`]
//! (pass / warn / fail, what was seen, the fix). Exit 0 when nothing fails, 1 otherwise.
//!
//! One module per group of checks, each reading from a [`Machine`] root (`/` here, a faked
//! `/proc` and `/sys` tree in tests): [`kernel`] (PREEMPT_RT, isolated CPUs, governor),
//! [`limits`] (RLIMIT_RTPRIO, RLIMIT_MEMLOCK, SCHED_FIFO and mlockall tried), [`timing`]
//! (timer resolution, wake-up jitter), [`shm`] (`/dev/shm`, stale nodes, the root's owner),
//! [`cabinet`] (file, NIC, coalescing, CAP_NET_RAW), [`threads`] (`--domain`: each running
//! thread's policy and CPUs), [`unit`] (`--unit`: the systemd unit against its user).

pub mod cabinet;
pub mod check;
pub mod kernel;
pub mod limits;
pub mod shm;
pub mod threads;
pub mod timing;
pub mod unit;

pub use check::{Check, Machine, Status};

use crate::profile::Profile;
use crate::CliError;
use arm_bridge::cabinet::Cabinet;
use std::path::PathBuf;
use std::time::Duration;

/// Locked memory one process needs, bytes: `VmLck` of a running `arm launch hardware --cabinet
/// launch/cabinets/ethercat-emulated.toml` was 266 MiB for the bridge (emulator included) and
/// 134 MiB for the controller; with headroom.
pub const MEMLOCK_NEED_BYTES: u64 = 512 << 20;
/// Shared memory one running domain takes in `/dev/shm`, bytes: 59 MiB of `arm_<domain>_*`
/// segments during the same run; with headroom.
pub const DOMAIN_SHM_BYTES: u64 = 128 << 20;

/// `arm doctor` flags.
#[derive(Debug, Clone, clap::Args)]
pub struct DoctorArgs {
    /// A cabinet file: also check that it validates, its NIC, coalescing and CAP_NET_RAW.
    #[arg(long)]
    pub cabinet: Option<PathBuf>,
    /// A running system's domain: check each of its processes' threads (policy, CPUs).
    #[arg(long)]
    pub domain: Option<String>,
    /// A systemd unit: check that its user gets what it asks for.
    #[arg(long)]
    pub unit: Option<PathBuf>,
    /// The profile whose real-time settings are expected (default `hardware`; with
    /// `--domain`, `sim` when a plant runs in it).
    #[arg(long)]
    pub profile: Option<String>,
    /// Length of the wake-up jitter measurement, s (0 skips it).
    #[arg(long, default_value_t = 2.0)]
    pub jitter_s: f64,
    /// Print the checks as JSON: `[{"check","status","detail","fix"}]`.
    #[arg(long)]
    pub json: bool,
    /// Read the machine below this directory instead of `/` (tests; syscall-based checks
    /// still describe the running machine).
    #[arg(long, default_value = "/", hide = true)]
    pub root: PathBuf,
}

/// What the profile and the cabinet ask of the machine.
#[derive(Debug, Clone, PartialEq)]
pub struct Needs {
    /// CPUs the loop (the loop-closing process) is pinned to.
    pub loop_cpus: Vec<usize>,
    /// The highest SCHED_FIFO priority any thread gets (the bridge's ecat-txrx: one above it).
    pub max_priority: Option<i32>,
    /// Who gets which priority, for messages (`bridge 90, ecat-txrx 91, controller 80`).
    pub priority_use: String,
    /// Some process locks its memory.
    pub mlockall: bool,
    /// Locked memory one process needs, bytes.
    pub memlock_bytes: u64,
    /// The cycle, s.
    pub cycle_s: f64,
    /// The longest ordered stop (the cabinet's quick stop then disable), s.
    pub stop_grace_s: f64,
}

impl Needs {
    /// From a profile and, if given, a cabinet.
    pub fn new(profile: &Profile, cabinet: Option<&Cabinet>) -> Needs {
        let mut uses = Vec::new();
        let mut max = None;
        for p in &profile.processes {
            if let Some(prio) = p.rt.fifo_priority {
                uses.push(format!("{} {prio}", p.name));
                max = max.max(Some(prio));
                if p.name == "bridge" {
                    uses.push(format!("ecat-txrx {}", (prio + 1).min(99)));
                    max = max.max(Some((prio + 1).min(99)));
                }
            }
        }
        let loop_cpus = profile
            .processes
            .iter()
            .find(|p| p.name == profile.loop_closer())
            .map(|p| p.rt.cpus.clone())
            .unwrap_or_default();
        Needs {
            loop_cpus,
            max_priority: max,
            priority_use: uses.join(", "),
            mlockall: profile.processes.iter().any(|p| p.rt.mlockall),
            memlock_bytes: MEMLOCK_NEED_BYTES,
            cycle_s: cabinet.map_or(0.001, |c| c.cycle_time_s),
            stop_grace_s: cabinet.map_or(0.5, |c| 2.0 * c.watchdog.quick_stop_timeout_s + 0.5),
        }
    }
}

/// Longest wake-up jitter measurement `--jitter-s` takes, s.
pub const MAX_JITTER_S: f64 = 60.0;

/// Runs every check that applies and returns them in order.
pub fn run_checks(a: &DoctorArgs) -> Result<Vec<Check>, CliError> {
    if !(a.jitter_s.is_finite() && (0.0..=MAX_JITTER_S).contains(&a.jitter_s)) {
        return Err(CliError::BadInput(format!(
            "--jitter-s {}: expected 0 (skip) to {MAX_JITTER_S} s",
            a.jitter_s
        )));
    }
    let m = Machine::new(&a.root);
    let unit_text = a
        .unit
        .as_ref()
        .and_then(|u| std::fs::read_to_string(u).ok());
    let cabinet_path = a.cabinet.clone().or_else(|| {
        unit_text
            .as_deref()
            .and_then(|t| unit::Unit::parse(t).cabinet_arg())
            .map(PathBuf::from)
    });
    let mut out = Vec::new();
    let cabinet = cabinet_path.as_ref().and_then(|p| {
        let (c, cab) = cabinet::validates(p);
        out.push(c);
        cab
    });
    let domain = a
        .domain
        .as_deref()
        .map(arm_interfaces::Domain::new)
        .transpose()
        .map_err(|e| CliError::BadInput(e.to_string()))?;
    let nodes = domain.as_ref().map(|d| d.nodes()).unwrap_or_default();
    let profile_name = a.profile.clone().unwrap_or_else(|| {
        let plant = nodes.iter().any(|n| n.alive && n.name == "plant");
        if plant { "sim" } else { "hardware" }.to_string()
    });
    let profile = Profile::load(&profile_name).map_err(|e| CliError::BadInput(e.to_string()))?;
    let needs = Needs::new(&profile, cabinet.as_ref());

    let mut checks = vec![
        kernel::preempt_rt(&m),
        kernel::isolated_cpus(&m, &needs),
        kernel::governor(&m, &needs),
        limits::rtprio(&m, &needs),
        limits::memlock(&m, &needs),
        limits::judge_tried(&limits::try_now(&needs)),
        timing::judge_resolution(timing::clock_resolution_ns(), needs.cycle_s),
    ];
    if a.jitter_s > 0.0 {
        let d = Duration::from_secs_f64(a.jitter_s);
        let j = timing::measure(&needs, needs.cycle_s, d);
        checks.push(timing::judge_jitter(&j, needs.cycle_s, d));
    }
    let base = shm::shm_base();
    checks.push(shm::dev_shm(&m, DOMAIN_SHM_BYTES));
    if m.is_live() {
        checks.push(shm::judge_stale(
            &shm::list_nodes(&shm::domains(&m, &base)),
            &base,
        ));
    }
    let mut owner = current_euid();
    if let Some(u) = &a.unit {
        let needs_raw = cabinet
            .as_ref()
            .is_none_or(|c| cabinet::interface(c).is_some());
        let (unit_checks, uid) = unit::checks(&m, u, &needs, needs_raw);
        checks.extend(unit_checks);
        owner = uid.unwrap_or(owner);
    }
    checks.push(shm::root_owner(&m, &base, owner));
    if let Some(c) = &cabinet {
        let iface = cabinet::interface(c);
        let i = iface.as_deref();
        checks.push(cabinet::nic(&m, i));
        let coal = i.map_or(Ok((0, 0)), cabinet::read_coalescing);
        checks.push(cabinet::judge_coalescing(i, coal, c.cycle_time_s));
        checks.push(cabinet::judge_raw_socket(i, cabinet::try_raw_socket()));
    }
    if let Some(d) = &domain {
        checks.extend(domain_threads(&m, d.name(), &nodes, &profile));
    }
    out.extend(checks);
    Ok(out)
}

/// One check per running process of the domain (by pid), from `/proc`.
pub fn domain_threads(
    m: &Machine,
    domain: &str,
    nodes: &[arm_interfaces::domain::NodeInfo],
    profile: &Profile,
) -> Vec<Check> {
    let me = std::process::id() as i32;
    let mode = threads::domain_mode(m, nodes);
    let mut seen = Vec::new();
    let mut v = Vec::new();
    for n in nodes.iter().filter(|n| n.alive) {
        let Some(pid) = n.pid.filter(|p| *p != me && !seen.contains(p)) else {
            continue;
        };
        seen.push(pid);
        let t = threads::read_threads(m, pid);
        v.push(threads::judge_process(
            &n.name,
            pid,
            &t,
            threads::rt_of(profile, &n.name)
                .map(|rt| threads::in_mode(rt, mode))
                .as_ref(),
        ));
    }
    if v.is_empty() {
        v.push(Check::fail(
            "threads",
            format!("no running process in domain '{domain}'"),
            format!(
                "arm launch {} --domain {domain}, then arm doctor --domain {domain}",
                profile.name
            ),
        ));
    }
    v
}

fn current_euid() -> u32 {
    // SAFETY: geteuid never fails.
    unsafe { libc::geteuid() }
}

/// `arm doctor`: prints the checks (text or `--json`); fails (exit 1) if any check fails.
pub fn run(a: DoctorArgs) -> Result<(), CliError> {
    let checks = run_checks(&a)?;
    if a.json {
        println!("{}", check::render_json(&checks));
    } else {
        print!("{}", check::render_text(&checks));
    }
    let failed = checks.iter().filter(|c| c.status == Status::Fail).count();
    if failed > 0 {
        return Err(CliError::Failed(format!(
            "doctor: {failed} check(s) failed"
        )));
    }
    Ok(())
}

#[cfg(test)]
pub(crate) mod testing {
    //! Faked machines for the checks' tests.
    use super::*;

    /// A temp dir with `files` (relative path, content) written below it, as a machine root.
    pub fn fake(files: &[(&str, &str)]) -> (tempfile::TempDir, Machine) {
        let dir = tempfile::tempdir().expect("temp dir");
        for (rel, text) in files {
            let p = dir.path().join(rel);
            std::fs::create_dir_all(p.parent().expect("a parent")).expect("dirs");
            std::fs::write(&p, text).expect("write");
        }
        let m = Machine::new(dir.path());
        (dir, m)
    }

    /// The hardware profile's needs with the loop pinned to `cpus`.
    pub fn needs_on(cpus: &[usize]) -> Needs {
        let mut n = Needs::new(&Profile::load("hardware").expect("built-in"), None);
        n.loop_cpus = cpus.to_vec();
        n
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_hardware_profile_needs_the_exchange_thread_one_above_the_bridge() {
        let n = Needs::new(&Profile::load("hardware").unwrap(), None);
        assert_eq!(n.max_priority, Some(91));
        assert_eq!(n.priority_use, "bridge 90, ecat-txrx 91, controller 80");
        assert!(n.mlockall);
    }

    #[test]
    fn a_domain_with_nothing_running_fails_the_thread_check() {
        let (_d, m) = testing::fake(&[]);
        let c = domain_threads(&m, "nobody", &[], &Profile::load("sim").unwrap());
        assert_eq!(c[0].status, Status::Fail);
    }
}
