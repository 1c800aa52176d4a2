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
/// Created atomically (`create_dir`, which fails on an existing directory), so two launches in
/// the same second never share one, and nothing already recorded is written over.
pub fn new_run_dir(base: &Path, tag: &str) -> std::io::Result<PathBuf> {
    new_run_dir_at(base, tag, &local_timestamp())
}

fn new_run_dir_at(base: &Path, tag: &str, stamp: &str) -> std::io::Result<PathBuf> {
    std::fs::create_dir_all(base)?;
    for i in 0..1000 {
        let name = if i == 0 {
            format!("{stamp}-{tag}")
        } else {
            format!("{stamp}-{tag}-{i}")
        };
        let dir = base.join(name);
        match std::fs::create_dir(&dir) {
            Ok(()) => return Ok(dir),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
            Err(e) => return Err(e),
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn launches_in_the_same_second_get_distinct_run_directories_even_from_many_threads() {
        let base = tempfile::tempdir().unwrap();
        let dirs: Vec<PathBuf> = std::thread::scope(|s| {
            let hs: Vec<_> = (0..16)
                .map(|_| s.spawn(|| new_run_dir_at(base.path(), "paper", "20261217-000000")))
                .collect();
            hs.into_iter().map(|h| h.join().unwrap().unwrap()).collect()
        });
        let mut names: Vec<_> = dirs
            .iter()
            .map(|d| d.file_name().unwrap().to_owned())
            .collect();
        names.sort();
        names.dedup();
        assert_eq!(names.len(), 16, "{names:?}");
        assert!(dirs.iter().all(|d| d.is_dir()));
    }

    #[test]
    fn an_existing_run_directory_is_never_reused() {
        let base = tempfile::tempdir().unwrap();
        let first = new_run_dir_at(base.path(), "t", "s").unwrap();
        std::fs::write(first.join("metrics.json"), "kept").unwrap();
        let second = new_run_dir_at(base.path(), "t", "s").unwrap();
        assert_ne!(first, second);
        assert_eq!(
            std::fs::read_to_string(first.join("metrics.json")).unwrap(),
            "kept"
        );
    }
}
