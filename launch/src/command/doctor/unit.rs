//! With `--unit FILE`: does the unit's user get what the unit asks for? The `[Service]` lines
//! `User=`, `Limit*=`, `AmbientCapabilities=`, `CapabilityBoundingSet=`, `CPUAffinity=`,
//! `Restart=`, `KillSignal=`, `TimeoutStopSec=` are read and compared with what the profile
//! and the cabinet need, the user with `/etc/passwd`, and the user's login limits with
//! `/etc/security/limits.conf` and `limits.d`.
//!
//! Honest about its reach: systemd applies `Limit*` and the capabilities to the service itself
//! (limits.d applies to logins only, e.g. an operator running `arm` by hand as that user);
//! what systemd really granted shows only once it runs: `systemctl show rbf-arm -p
//! LimitRTPRIO,LimitMEMLOCK` and `grep Cap /proc/$(pidof arm)/status`.

use super::check::{format_cpulist, parse_cpulist, Check, Machine};
use super::Needs;
use std::path::Path;

/// The `[Service]` lines of a unit, in order (a key may repeat).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Unit {
    lines: Vec<(String, String)>,
}

impl Unit {
    /// Parses a unit file's text (comments, other sections and continuation lines ignored).
    pub fn parse(text: &str) -> Unit {
        let mut in_service = false;
        let mut lines = Vec::new();
        for l in text.lines().map(str::trim) {
            if l.starts_with('[') {
                in_service = l == "[Service]";
            } else if in_service && !l.starts_with('#') && !l.starts_with(';') {
                if let Some((k, v)) = l.split_once('=') {
                    lines.push((k.trim().to_string(), v.trim().to_string()));
                }
            }
        }
        Unit { lines }
    }

    /// The last value of `key` (systemd: the last assignment wins).
    pub fn get(&self, key: &str) -> Option<&str> {
        self.lines
            .iter()
            .rev()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.as_str())
    }

    /// Every word of every `key=` line (lists such as `AmbientCapabilities=` accumulate).
    pub fn words(&self, key: &str) -> Vec<String> {
        self.lines
            .iter()
            .filter(|(k, _)| k == key)
            .flat_map(|(_, v)| v.split_whitespace().map(str::to_string))
            .collect()
    }

    /// The `--cabinet` argument of `ExecStart=`, if any.
    pub fn cabinet_arg(&self) -> Option<String> {
        let exec = self.get("ExecStart")?;
        let mut words = exec.split_whitespace();
        while let Some(w) = words.next() {
            if w == "--cabinet" {
                return words.next().map(str::to_string);
            }
            if let Some(v) = w.strip_prefix("--cabinet=") {
                return Some(v.to_string());
            }
        }
        None
    }
}

/// A `Limit*=` value (soft part of `soft:hard`): a number, or `None` for `infinity`; bytes
/// take K, M, G suffixes (1024-based).
pub fn parse_limit(v: &str) -> Option<Option<u64>> {
    let soft = v.split(':').next()?.trim();
    if soft == "infinity" {
        return Some(None);
    }
    let (num, mul) = match soft.char_indices().last()? {
        (i, 'K') => (&soft[..i], 1u64 << 10),
        (i, 'M') => (&soft[..i], 1 << 20),
        (i, 'G') => (&soft[..i], 1 << 30),
        _ => (soft, 1),
    };
    num.parse::<u64>().ok().map(|n| Some(n * mul))
}

/// A systemd time span (`30`, `30s`, `2min`, `500ms`), s.
pub fn parse_seconds(v: &str) -> Option<f64> {
    let v = v.trim();
    let split = v
        .find(|c: char| !c.is_ascii_digit() && c != '.')
        .unwrap_or(v.len());
    let n: f64 = v[..split].parse().ok()?;
    let scale = match v[split..].trim() {
        "" | "s" | "sec" => 1.0,
        "ms" => 1e-3,
        "m" | "min" => 60.0,
        _ => return None,
    };
    Some(n * scale)
}

/// The uid of `user` in `/etc/passwd`.
pub fn uid_of(m: &Machine, user: &str) -> Option<u32> {
    m.read("/etc/passwd")?.lines().find_map(|l| {
        let f: Vec<&str> = l.split(':').collect();
        (f.first() == Some(&user))
            .then(|| f.get(2)?.parse().ok())
            .flatten()
    })
}

/// The user: set, and known to the machine.
pub fn user(m: &Machine, unit: &Unit) -> (Check, Option<(String, u32)>) {
    const NAME: &str = "unit: User=";
    let Some(user) = unit.get("User") else {
        return (
            Check::fail(
                NAME,
                "no User=: the whole stack would run as root",
                "User=rbf-arm (a dedicated system user)",
            ),
            None,
        );
    };
    match uid_of(m, user) {
        Some(uid) => (
            Check::pass(NAME, format!("{user} (uid {uid})")),
            Some((user.to_string(), uid)),
        ),
        None => (
            Check::fail(
                NAME,
                format!("user '{user}' does not exist"),
                format!("sudo useradd --system --no-create-home --shell /usr/sbin/nologin {user}"),
            ),
            None,
        ),
    }
}

/// LimitRTPRIO and LimitMEMLOCK against what the profile needs.
pub fn limits(unit: &Unit, needs: &Needs) -> Check {
    const NAME: &str = "unit: limits";
    let mut problems = Vec::new();
    let mut seen = Vec::new();
    if let Some(need) = needs.max_priority {
        match unit.get("LimitRTPRIO").map(parse_limit) {
            Some(Some(None)) => seen.push("LimitRTPRIO=infinity".to_string()),
            Some(Some(Some(l))) if l >= need as u64 => seen.push(format!("LimitRTPRIO={l}")),
            Some(Some(Some(l))) => problems.push(format!(
                "LimitRTPRIO={l} below {need} ({})",
                needs.priority_use
            )),
            _ => problems.push(format!("no LimitRTPRIO= (the profile needs {need})")),
        }
    }
    if needs.mlockall {
        match unit.get("LimitMEMLOCK").map(parse_limit) {
            Some(Some(None)) => seen.push("LimitMEMLOCK=infinity".to_string()),
            Some(Some(Some(l))) if l >= needs.memlock_bytes => {
                seen.push(format!("LimitMEMLOCK={l} (finite)"))
            }
            Some(Some(Some(l))) => problems.push(format!(
                "LimitMEMLOCK={l} below the ~{} bytes a locked process needs",
                needs.memlock_bytes
            )),
            _ => problems.push("no LimitMEMLOCK= (the profile locks memory)".to_string()),
        }
    }
    let note = "set by systemd for the service (limits.d does not apply to services)";
    if problems.is_empty() {
        Check::pass(NAME, format!("{}; {note}", seen.join(", ")))
    } else {
        let p = needs.max_priority.unwrap_or(1);
        Check::fail(
            NAME,
            problems.join("; "),
            format!("LimitRTPRIO={p} and LimitMEMLOCK=infinity"),
        )
    }
}

/// The user's login limits (limits.conf, limits.d): what an operator running `arm` by hand as
/// that user gets.
pub fn login_limits(m: &Machine, user: &str, needs: &Needs) -> Check {
    const NAME: &str = "unit: login limits";
    let mut files = vec![m.path("/etc/security/limits.conf")];
    if let Ok(r) = std::fs::read_dir(m.path("/etc/security/limits.d")) {
        let mut v: Vec<_> = r
            .flatten()
            .map(|e| e.path())
            .filter(|p| p.extension().is_some_and(|e| e == "conf"))
            .collect();
        v.sort();
        files.extend(v);
    }
    let mut rtprio = None;
    let mut memlock = None;
    for f in files {
        let Ok(text) = std::fs::read_to_string(&f) else {
            continue;
        };
        for l in text.lines().map(str::trim).filter(|l| !l.starts_with('#')) {
            let w: Vec<&str> = l.split_whitespace().collect();
            if w.len() == 4 && (w[0] == user || w[0] == "*") && w[1] != "hard" {
                match w[2] {
                    "rtprio" => rtprio = Some(w[3].to_string()),
                    "memlock" => memlock = Some(w[3].to_string()),
                    _ => {}
                }
            }
        }
    }
    let need = needs.max_priority.unwrap_or(0);
    let prio_ok = rtprio
        .as_deref()
        .and_then(|r| r.parse::<i32>().ok())
        .is_some_and(|r| r >= need)
        || need == 0;
    let mem_ok = !needs.mlockall || memlock.as_deref() == Some("unlimited");
    let detail = format!(
        "limits.d for {user}: rtprio {}, memlock {} (only for runs by hand; the unit's own limits apply to the service)",
        rtprio.as_deref().unwrap_or("unset"),
        memlock.as_deref().unwrap_or("unset")
    );
    if prio_ok && mem_ok {
        Check::pass(NAME, detail)
    } else {
        Check::warn(NAME, detail, format!("/etc/security/limits.d/rbf-arm.conf: '{user} - rtprio {need}' and '{user} - memlock unlimited'"))
    }
}

/// AmbientCapabilities (and CapabilityBoundingSet, if set): CAP_NET_RAW for a real line,
/// CAP_SYS_NICE for the priorities.
pub fn capabilities(unit: &Unit, needs_raw: bool) -> Check {
    const NAME: &str = "unit: capabilities";
    let ambient = unit.words("AmbientCapabilities");
    let bounding = unit.words("CapabilityBoundingSet");
    let has = |c: &str| {
        ambient.iter().any(|a| a == c) && (bounding.is_empty() || bounding.iter().any(|b| b == c))
    };
    let fix = "AmbientCapabilities=CAP_NET_RAW CAP_SYS_NICE (and the same in CapabilityBoundingSet= if it is set)";
    let detail = format!(
        "AmbientCapabilities={}{}",
        ambient.join(" "),
        if bounding.is_empty() {
            String::new()
        } else {
            format!(", CapabilityBoundingSet={}", bounding.join(" "))
        }
    );
    if needs_raw && !has("CAP_NET_RAW") {
        Check::fail(
            NAME,
            format!("{detail}: no CAP_NET_RAW, the bridge cannot open the NIC"),
            fix,
        )
    } else if !has("CAP_SYS_NICE") {
        Check::warn(
            NAME,
            format!("{detail}: no CAP_SYS_NICE, priorities rest on LimitRTPRIO alone"),
            fix,
        )
    } else {
        Check::pass(NAME, detail)
    }
}

/// Restart=no (a latched fault needs an operator), KillSignal=SIGINT (the ordered stop),
/// TimeoutStopSec longer than the quick stop.
pub fn stopping(unit: &Unit, needs: &Needs) -> Check {
    const NAME: &str = "unit: stop and restart";
    let restart = unit.get("Restart").unwrap_or("no");
    let kill = unit.get("KillSignal").unwrap_or("SIGTERM");
    // systemd's default stop timeout is 90 s.
    let timeout = unit
        .get("TimeoutStopSec")
        .map(parse_seconds)
        .unwrap_or(Some(90.0));
    let detail = format!(
        "Restart={restart}, KillSignal={kill}, TimeoutStopSec={}; the ordered stop takes up to {:.1} s",
        timeout.map_or("?".to_string(), |t| format!("{t}s")),
        needs.stop_grace_s
    );
    let fix = format!(
        "Restart=no, KillSignal=SIGINT, TimeoutStopSec={:.0}",
        (needs.stop_grace_s + 5.0).ceil()
    );
    if restart != "no" {
        Check::fail(
            NAME,
            format!("{detail}: a latched fault must wait for an operator, not a restart"),
            fix,
        )
    } else if timeout.is_none_or(|t| t <= needs.stop_grace_s) {
        Check::fail(
            NAME,
            format!("{detail}: systemd would kill the bridge during its quick stop"),
            fix,
        )
    } else if kill != "SIGINT" && kill != "INT" {
        Check::warn(
            NAME,
            format!("{detail}: arm stops in order on SIGINT (128 + 2 = exit 130)"),
            fix,
        )
    } else {
        Check::pass(NAME, detail)
    }
}

/// CPUAffinity of the supervisor: set, on existing CPUs, off the loop's CPUs.
pub fn cpu_affinity(m: &Machine, unit: &Unit, needs: &Needs) -> Check {
    const NAME: &str = "unit: CPUAffinity";
    let online = parse_cpulist(&m.read("/sys/devices/system/cpu/online").unwrap_or_default());
    let Some(v) = unit.get("CPUAffinity") else {
        return Check::warn(
            NAME,
            "not set: the supervisor may run on the loop's CPU",
            "CPUAffinity=0 1 (the housekeeping CPUs)",
        );
    };
    let cpus = parse_cpulist(&v.replace(' ', ","));
    let missing: Vec<usize> = cpus
        .iter()
        .copied()
        .filter(|c| !online.contains(c))
        .collect();
    let shared: Vec<usize> = cpus
        .iter()
        .copied()
        .filter(|c| needs.loop_cpus.contains(c))
        .collect();
    let detail = format!(
        "CPU {} (online {})",
        format_cpulist(&cpus),
        format_cpulist(&online)
    );
    if cpus.is_empty() || (!online.is_empty() && !missing.is_empty()) {
        Check::fail(
            NAME,
            format!("{detail}: CPU {} does not exist", format_cpulist(&missing)),
            "CPUAffinity= with online CPUs",
        )
    } else if !shared.is_empty() {
        Check::warn(
            NAME,
            format!(
                "{detail}: includes the loop's CPU {}",
                format_cpulist(&shared)
            ),
            "CPUAffinity= without the loop's CPUs",
        )
    } else {
        Check::pass(
            NAME,
            format!("{detail}; processes set their cycle threads' CPUs themselves"),
        )
    }
}

/// Every unit check; the user's uid (for the shared-memory root check) if known.
pub fn checks(
    m: &Machine,
    path: &Path,
    needs: &Needs,
    needs_raw: bool,
) -> (Vec<Check>, Option<u32>) {
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) => {
            return (
                vec![Check::fail(
                    "unit file",
                    format!("{}: {e}", path.display()),
                    "arm doctor --unit launch/systemd/rbf-arm.service",
                )],
                None,
            )
        }
    };
    let unit = Unit::parse(&text);
    let (u, who) = user(m, &unit);
    let mut v = vec![u, limits(&unit, needs)];
    if let Some((name, _)) = &who {
        v.push(login_limits(m, name, needs));
    }
    v.push(capabilities(&unit, needs_raw));
    v.push(stopping(&unit, needs));
    v.push(cpu_affinity(m, &unit, needs));
    (v, who.map(|(_, uid)| uid))
}

#[cfg(test)]
mod tests {
    use super::super::testing::{fake, needs_on};
    use super::*;
    use crate::command::doctor::check::Status;

    const UNIT: &str = include_str!("../../../systemd/rbf-arm.service");

    #[test]
    fn the_shipped_unit_passes_every_unit_check_for_an_existing_user() {
        let (_d, m) = fake(&[
            (
                "etc/passwd",
                "root:x:0:0::/root:/bin/sh\nrbf-arm:x:998:998::/nonexistent:/usr/sbin/nologin\n",
            ),
            (
                "etc/security/limits.d/rbf-arm.conf",
                "rbf-arm - rtprio 95\nrbf-arm - memlock unlimited\n",
            ),
            ("sys/devices/system/cpu/online", "0-3"),
        ]);
        let unit = Unit::parse(UNIT);
        assert_eq!(
            unit.cabinet_arg().as_deref(),
            Some("/etc/rbf-arm/cabinet.toml")
        );
        let needs = needs_on(&[2]);
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("u.service");
        std::fs::write(&path, UNIT).unwrap();
        let (checks, uid) = checks(&m, &path, &needs, true);
        assert_eq!(uid, Some(998));
        for c in &checks {
            assert_eq!(c.status, Status::Pass, "{c:?}");
        }
    }

    #[test]
    fn missing_limits_and_a_restart_fail_a_missing_affinity_warns() {
        let unit = Unit::parse("[Service]\nUser=x\nRestart=on-failure\nLimitRTPRIO=50\n");
        let needs = needs_on(&[2]);
        let c = limits(&unit, &needs);
        assert_eq!(c.status, Status::Fail);
        assert!(c.detail.contains("LimitRTPRIO=50 below 91"), "{c:?}");
        assert_eq!(stopping(&unit, &needs).status, Status::Fail);
        let (_d, m) = fake(&[("sys/devices/system/cpu/online", "0-3")]);
        assert_eq!(cpu_affinity(&m, &unit, &needs).status, Status::Warn);
        let on_loop = Unit::parse("[Service]\nCPUAffinity=1 2\n");
        assert_eq!(cpu_affinity(&m, &on_loop, &needs).status, Status::Warn);
        let absent = Unit::parse("[Service]\nCPUAffinity=0 9\n");
        assert_eq!(cpu_affinity(&m, &absent, &needs).status, Status::Fail);
    }

    #[test]
    fn capabilities_without_net_raw_fail_without_sys_nice_warn() {
        let u = |s: &str| Unit::parse(&format!("[Service]\n{s}\n"));
        assert_eq!(
            capabilities(&u("AmbientCapabilities=CAP_NET_RAW CAP_SYS_NICE"), true).status,
            Status::Pass
        );
        assert_eq!(
            capabilities(&u("AmbientCapabilities=CAP_NET_RAW"), true).status,
            Status::Warn
        );
        assert_eq!(
            capabilities(&u("AmbientCapabilities=CAP_SYS_NICE"), true).status,
            Status::Fail
        );
        let bounded =
            u("AmbientCapabilities=CAP_NET_RAW CAP_SYS_NICE\nCapabilityBoundingSet=CAP_SYS_NICE");
        assert_eq!(capabilities(&bounded, true).status, Status::Fail);
    }

    #[test]
    fn no_user_fails_an_unknown_user_fails_login_limits_unset_warn() {
        let (_d, m) = fake(&[("etc/passwd", "root:x:0:0::/root:/bin/sh\n")]);
        assert_eq!(user(&m, &Unit::parse("[Service]\n")).0.status, Status::Fail);
        let (c, who) = user(&m, &Unit::parse("[Service]\nUser=rbf-arm\n"));
        assert_eq!((c.status, who), (Status::Fail, None));
        assert!(c.fix.contains("useradd"), "{c:?}");
        assert_eq!(
            login_limits(&m, "rbf-arm", &needs_on(&[])).status,
            Status::Warn
        );
    }

    #[test]
    fn limits_and_time_spans_parse_the_systemd_way() {
        assert_eq!(parse_limit("infinity"), Some(None));
        assert_eq!(parse_limit("95:99"), Some(Some(95)));
        assert_eq!(parse_limit("64M"), Some(Some(64 << 20)));
        assert_eq!(parse_seconds("30"), Some(30.0));
        assert_eq!(parse_seconds("2min"), Some(120.0));
        assert_eq!(parse_seconds("500ms"), Some(0.5));
        assert_eq!(parse_seconds("soon"), None);
    }
}
