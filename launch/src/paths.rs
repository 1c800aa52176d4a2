//! Where things are: the binaries beside `arm`, the project's `launch/` folder, run directories.

use std::path::{Path, PathBuf};

/// Environment variable naming the project root (set by `launch/arm`).
pub const HOME_ENV: &str = "RBF_ARM_HOME";

/// The directory holding `arm` and the service binaries (`arm-plant`, …).
pub fn bin_dir() -> PathBuf {
    std::env::current_exe()
        .ok()
        .and_then(|p| p.parent().map(Path::to_path_buf))
        .unwrap_or_else(|| PathBuf::from("."))
}

/// The project root: `$RBF_ARM_HOME`, else the current directory if it has `launch/`, else the
/// directory two levels above the binaries (`target/<profile>/arm`).
pub fn project_root() -> PathBuf {
    if let Some(h) = std::env::var_os(HOME_ENV) {
        return PathBuf::from(h);
    }
    if Path::new("launch/scenarios").is_dir() {
        return PathBuf::from(".");
    }
    let mut p = bin_dir();
    for _ in 0..3 {
        if p.join("launch/scenarios").is_dir() {
            return p;
        }
        if !p.pop() {
            break;
        }
    }
    PathBuf::from(".")
}

/// The default scenario: the paper's.
pub fn default_scenario() -> PathBuf {
    project_root().join("launch/scenarios/paper.toml")
}

/// A fresh run directory below `base`: `<base>/<YYYYmmdd-HHMMSS>-<tag>` (with a suffix if taken).
pub fn new_run_dir(base: &Path, tag: &str) -> std::io::Result<PathBuf> {
    let stamp = local_timestamp();
    for i in 0..100 {
        let name = if i == 0 {
            format!("{stamp}-{tag}")
        } else {
            format!("{stamp}-{tag}-{i}")
        };
        let dir = base.join(name);
        if !dir.exists() {
            std::fs::create_dir_all(&dir)?;
            return Ok(dir);
        }
    }
    Err(std::io::Error::other("no free run directory name"))
}

fn local_timestamp() -> String {
    // SAFETY: time/localtime_r with valid pointers.
    unsafe {
        let t = libc::time(std::ptr::null_mut());
        let mut tm: libc::tm = std::mem::zeroed();
        libc::localtime_r(&t, &mut tm);
        format!(
            "{:04}{:02}{:02}-{:02}{:02}{:02}",
            tm.tm_year + 1900,
            tm.tm_mon + 1,
            tm.tm_mday,
            tm.tm_hour,
            tm.tm_min,
            tm.tm_sec
        )
    }
}
