//! [`Check`]: one finding of `arm doctor` (pass / warn / fail, what was seen, the fix), and the
//! two renderers: aligned text for the terminal, and `--json` as
//! `[{"check", "status", "detail", "fix"}]`.

use serde::Serialize;
use std::path::{Path, PathBuf};

/// How a check came out.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Status {
    /// Nothing to do.
    Pass,
    /// Works, but not as a first run on a cabinet should.
    Warn,
    /// Will not work (or not safely): fix it before a run.
    Fail,
}

impl Status {
    /// `PASS`, `WARN`, `FAIL`.
    pub fn label(self) -> &'static str {
        match self {
            Status::Pass => "PASS",
            Status::Warn => "WARN",
            Status::Fail => "FAIL",
        }
    }
}

/// One finding.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Check {
    /// What was checked (`kernel`, `isolated CPUs`, …).
    pub check: String,
    /// The verdict.
    pub status: Status,
    /// What was seen, with the figures.
    pub detail: String,
    /// A command or a configuration line that fixes it (empty when it passes).
    pub fix: String,
}

impl Check {
    /// A passing check.
    pub fn pass(check: &str, detail: impl Into<String>) -> Check {
        Check::new(check, Status::Pass, detail, "")
    }

    /// A warning with its fix.
    pub fn warn(check: &str, detail: impl Into<String>, fix: impl Into<String>) -> Check {
        Check::new(check, Status::Warn, detail, fix)
    }

    /// A failure with its fix.
    pub fn fail(check: &str, detail: impl Into<String>, fix: impl Into<String>) -> Check {
        Check::new(check, Status::Fail, detail, fix)
    }

    /// Any check.
    pub fn new(
        check: &str,
        status: Status,
        detail: impl Into<String>,
        fix: impl Into<String>,
    ) -> Check {
        Check {
            check: check.to_string(),
            status,
            detail: detail.into(),
            fix: fix.into(),
        }
    }
}

/// The terminal rendering: one line per check, its fix indented below, then a count.
pub fn render_text(checks: &[Check]) -> String {
    let width = checks.iter().map(|c| c.check.len()).max().unwrap_or(0);
    let mut out = String::new();
    for c in checks {
        out.push_str(&format!(
            "{}  {:width$}  {}\n",
            c.status.label(),
            c.check,
            c.detail
        ));
        if !c.fix.is_empty() {
            out.push_str(&format!("      {:width$}  fix: {}\n", "", c.fix));
        }
    }
    let n = |s: Status| checks.iter().filter(|c| c.status == s).count();
    out.push_str(&format!(
        "{} pass, {} warn, {} fail\n",
        n(Status::Pass),
        n(Status::Warn),
        n(Status::Fail)
    ));
    out
}

/// The `--json` rendering: `[{"check", "status", "detail", "fix"}]`.
pub fn render_json(checks: &[Check]) -> String {
    serde_json::to_string_pretty(checks).unwrap_or_else(|_| "[]".into())
}

/// The machine the checks look at: every file is read below `root` (`/` on the real machine,
/// a faked `/proc` and `/sys` tree in tests).
#[derive(Debug, Clone)]
pub struct Machine {
    /// The root of the file tree.
    pub root: PathBuf,
}

impl Machine {
    /// The machine under `root`.
    pub fn new(root: impl Into<PathBuf>) -> Machine {
        Machine { root: root.into() }
    }

    /// `abs` (an absolute path such as `/proc/version`) below the root.
    pub fn path(&self, abs: impl AsRef<Path>) -> PathBuf {
        let abs = abs.as_ref();
        self.root.join(abs.strip_prefix("/").unwrap_or(abs))
    }

    /// The text of a file, trimmed; `None` if it cannot be read.
    pub fn read(&self, abs: impl AsRef<Path>) -> Option<String> {
        std::fs::read_to_string(self.path(abs))
            .ok()
            .map(|s| s.trim().to_string())
    }

    /// True when this is the running machine itself (syscalls then describe the same system).
    pub fn is_live(&self) -> bool {
        self.root == Path::new("/")
    }
}

/// Parses a kernel CPU list (`0-1,3`; empty = none). Malformed parts are skipped.
pub fn parse_cpulist(s: &str) -> Vec<usize> {
    let mut v = Vec::new();
    for part in s.trim().split(',').map(str::trim).filter(|p| !p.is_empty()) {
        match part.split_once('-') {
            Some((a, b)) => {
                if let (Ok(a), Ok(b)) = (a.parse::<usize>(), b.parse::<usize>()) {
                    v.extend(a..=b);
                }
            }
            None => v.extend(part.parse::<usize>().ok()),
        }
    }
    v.sort_unstable();
    v.dedup();
    v
}

/// A CPU list written the kernel's way (`0-1,3`).
pub fn format_cpulist(cpus: &[usize]) -> String {
    let mut parts = Vec::new();
    let mut i = 0;
    while i < cpus.len() {
        let mut j = i;
        while j + 1 < cpus.len() && cpus[j + 1] == cpus[j] + 1 {
            j += 1;
        }
        parts.push(if i == j {
            cpus[i].to_string()
        } else {
            format!("{}-{}", cpus[i], cpus[j])
        });
        i = j + 1;
    }
    if parts.is_empty() {
        "none".into()
    } else {
        parts.join(",")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_json_has_exactly_check_status_detail_fix() {
        let json = render_json(&[
            Check::pass("kernel", "PREEMPT_RT"),
            Check::fail("nic", "no enp3s0", "ip link"),
        ]);
        let v: serde_json::Value = serde_json::from_str(&json).unwrap();
        let rows = v.as_array().unwrap();
        assert_eq!(rows.len(), 2);
        for r in rows {
            let mut keys: Vec<&str> = r.as_object().unwrap().keys().map(|k| k.as_str()).collect();
            keys.sort_unstable();
            assert_eq!(keys, ["check", "detail", "fix", "status"]);
        }
        assert_eq!(rows[0]["status"], "pass");
        assert_eq!(rows[1]["status"], "fail");
        assert_eq!(rows[1]["fix"], "ip link");
    }

    #[test]
    fn the_text_shows_each_fix_under_its_check_and_counts() {
        let t = render_text(&[
            Check::pass("kernel", "PREEMPT_RT"),
            Check::warn(
                "governor",
                "schedutil",
                "cpupower frequency-set -g performance",
            ),
        ]);
        assert!(t.contains("PASS  kernel    PREEMPT_RT"), "{t}");
        assert!(t.contains("fix: cpupower"), "{t}");
        assert!(t.ends_with("1 pass, 1 warn, 0 fail\n"), "{t}");
    }

    #[test]
    fn cpu_lists_parse_and_print_the_kernel_way() {
        assert_eq!(parse_cpulist("0-1,3\n"), vec![0, 1, 3]);
        assert_eq!(parse_cpulist(""), Vec::<usize>::new());
        assert_eq!(format_cpulist(&[0, 1, 3]), "0-1,3");
        assert_eq!(format_cpulist(&[]), "none");
    }

    #[test]
    fn paths_are_read_below_the_root() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::create_dir_all(dir.path().join("proc")).unwrap();
        std::fs::write(dir.path().join("proc/version"), "Linux 6.1\n").unwrap();
        let m = Machine::new(dir.path());
        assert_eq!(m.read("/proc/version").as_deref(), Some("Linux 6.1"));
        assert!(!m.is_live());
    }
}
