//! Shared memory: the size and free space of `/dev/shm` against what a domain needs, stale
//! iceoryx2 nodes of rbf-arm domains, and the owner and mode of the shared-memory root
//! (`/dev/shm/rbf-arm`, or `$RBF_ARM_SHM_DIR`; one directory per domain below it, see
//! `arm_interfaces::Domain`).

use super::check::{Check, Machine};
use arm_interfaces::Domain;
use std::os::unix::fs::MetadataExt;
use std::path::{Path, PathBuf};

/// The shared-memory root of every domain (the parent of `Domain::root_dir`) on this machine.
pub fn shm_base() -> PathBuf {
    Domain::new("x")
        .ok()
        .and_then(|d| d.root_dir().parent().map(Path::to_path_buf))
        .unwrap_or_else(|| PathBuf::from("/dev/shm/rbf-arm"))
}

/// Size and free space of a file system, bytes (`statvfs`).
pub fn statvfs(path: &Path) -> Option<(u64, u64)> {
    let c = std::ffi::CString::new(path.as_os_str().as_encoded_bytes()).ok()?;
    // SAFETY: statvfs writes one struct; the path is NUL-terminated.
    let mut s: libc::statvfs = unsafe { std::mem::zeroed() };
    // SAFETY: as above.
    if unsafe { libc::statvfs(c.as_ptr(), &mut s) } != 0 {
        return None;
    }
    let f = s.f_frsize as u64;
    Some((s.f_blocks as u64 * f, s.f_bavail as u64 * f))
}

fn mib(b: u64) -> String {
    format!("{:.0} MiB", b as f64 / (1024.0 * 1024.0))
}

/// `/dev/shm`: free space for four domains passes, for one warns, less fails.
pub fn dev_shm(m: &Machine, need_bytes: u64) -> Check {
    judge_dev_shm(statvfs(&m.path("/dev/shm")), need_bytes)
}

/// The verdict on `/dev/shm`'s (size, free) in bytes.
pub fn judge_dev_shm(size_free: Option<(u64, u64)>, need: u64) -> Check {
    const NAME: &str = "/dev/shm";
    let fix = "fstab: 'tmpfs /dev/shm tmpfs defaults,size=1G 0 0' (or: mount -o remount,size=1G /dev/shm); in a container: --shm-size=1g";
    match size_free {
        None => Check::fail(NAME, "no /dev/shm: iceoryx2 needs a tmpfs there", fix),
        Some((size, free)) => {
            let detail = format!(
                "{} free of {}; one domain needs ~{}",
                mib(free),
                mib(size),
                mib(need)
            );
            if free >= 4 * need {
                Check::pass(NAME, detail)
            } else if free >= need {
                Check::warn(NAME, format!("{detail}: room for few domains"), fix)
            } else {
                Check::fail(NAME, format!("{detail}: a launch will fail"), fix)
            }
        }
    }
}

/// The nodes of one domain.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct DomainNodes {
    /// The domain's name (its directory below the root).
    pub domain: String,
    /// Names of live nodes.
    pub alive: Vec<String>,
    /// Names of dead nodes (their process died without cleaning up).
    pub dead: Vec<String>,
    /// Nodes whose details cannot be read (another user's, or half written).
    pub unreadable: usize,
}

/// The domains under the shared-memory root `base` (read below the machine's root).
pub fn domains(m: &Machine, base: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(m.path(base))
        .map(|r| {
            r.flatten()
                .filter(|e| e.path().is_dir())
                .map(|e| e.file_name().to_string_lossy().to_string())
                .collect()
        })
        .unwrap_or_default();
    v.sort();
    v
}

/// Lists each domain's nodes through iceoryx2 (only meaningful on the live machine).
pub fn list_nodes(names: &[String]) -> Vec<DomainNodes> {
    names
        .iter()
        .filter_map(|n| Domain::new(n).ok())
        .map(|d| {
            let mut dn = DomainNodes {
                domain: d.name().to_string(),
                ..DomainNodes::default()
            };
            for node in d.nodes() {
                match (node.alive, node.name.is_empty()) {
                    (_, true) => dn.unreadable += 1,
                    (true, false) => dn.alive.push(node.name),
                    (false, false) => dn.dead.push(node.name),
                }
            }
            dn
        })
        .collect()
}

/// No dead node passes; dead nodes warn (the next launch in that domain cleans them); nodes
/// nobody can read fail (another user's: every process must run as one user).
pub fn judge_stale(domains: &[DomainNodes], base: &Path) -> Check {
    const NAME: &str = "stale iceoryx2 nodes";
    let base = base.display();
    let unreadable: Vec<&DomainNodes> = domains.iter().filter(|d| d.unreadable > 0).collect();
    if !unreadable.is_empty() {
        let names: Vec<String> = unreadable
            .iter()
            .map(|d| format!("'{}' ({} nodes)", d.domain, d.unreadable))
            .collect();
        return Check::fail(
            NAME,
            format!("unreadable nodes in {}: another user's, or corrupt", names.join(", ")),
            format!("run every process as one user; when nothing of the domain runs: rm -r {base}/<domain> /dev/shm/arm_<domain>_*"),
        );
    }
    let stale: Vec<String> = domains
        .iter()
        .filter(|d| !d.dead.is_empty())
        .map(|d| format!("'{}': {}", d.domain, d.dead.join(", ")))
        .collect();
    let live: usize = domains.iter().map(|d| d.alive.len()).sum();
    if stale.is_empty() {
        Check::pass(
            NAME,
            format!(
                "none ({} domains under {base}, {live} live nodes)",
                domains.len()
            ),
        )
    } else {
        Check::warn(
            NAME,
            format!("dead nodes in {}", stale.join("; ")),
            format!("the next launch in that domain cleans them up; or, when nothing of it runs: rm -r {base}/<domain> /dev/shm/arm_<domain>_*"),
        )
    }
}

/// The shared-memory root's owner and mode, for the user `uid` that runs the stack: missing
/// (the first launch creates it) or owned with mode 0750 passes, group/world-writable warns,
/// another owner fails (iceoryx2 needs one user for every process and the files).
pub fn root_owner(m: &Machine, base: &Path, uid: u32) -> Check {
    const NAME: &str = "shm root owner";
    let path = m.path(base);
    let shown = base.display();
    let Ok(md) = std::fs::metadata(&path) else {
        return Check::pass(
            NAME,
            format!("{shown} not created yet: the first launch creates it, owned by its user"),
        );
    };
    let mode = md.mode() & 0o7777;
    let detail = format!("{shown}: uid {}, mode {mode:04o}", md.uid());
    if md.uid() != uid {
        Check::fail(
            NAME,
            format!("{detail}, but the stack runs as uid {uid}"),
            format!("sudo chown -R {uid}: {shown} (or remove it when nothing runs)"),
        )
    } else if mode & 0o022 != 0 {
        Check::warn(
            NAME,
            format!("{detail}: writable by other users"),
            format!("chmod 0750 {shown}"),
        )
    } else {
        Check::pass(NAME, detail)
    }
}

#[cfg(test)]
mod tests {
    use super::super::testing::fake;
    use super::*;
    use crate::command::doctor::check::Status;
    use std::os::unix::fs::PermissionsExt;

    const MIB: u64 = 1024 * 1024;

    #[test]
    fn dev_shm_with_room_passes_tight_warns_full_or_missing_fails() {
        let (_d, m) = fake(&[("dev/shm/.keep", "")]);
        assert_eq!(dev_shm(&m, MIB).status, Status::Pass);
        let c = judge_dev_shm(Some((64 * MIB, 20 * MIB)), 16 * MIB);
        assert_eq!(c.status, Status::Warn, "{c:?}");
        assert!(c.detail.starts_with("20 MiB free of 64 MiB"), "{c:?}");
        assert_eq!(
            judge_dev_shm(Some((64 * MIB, MIB)), 16 * MIB).status,
            Status::Fail
        );
        let (_d, m) = fake(&[]);
        assert_eq!(dev_shm(&m, MIB).status, Status::Fail);
    }

    #[test]
    fn dead_nodes_warn_unreadable_ones_fail_and_domains_are_listed_from_the_root() {
        let (_d, m) = fake(&[
            ("dev/shm/rbf-arm/cell-a/nodes/.keep", ""),
            ("dev/shm/rbf-arm/cell-b/nodes/.keep", ""),
        ]);
        let base = Path::new("/dev/shm/rbf-arm");
        assert_eq!(domains(&m, base), ["cell-a", "cell-b"]);
        let d = |dead: &[&str], unreadable| DomainNodes {
            domain: "cell-a".into(),
            alive: vec!["planner".into()],
            dead: dead.iter().map(|s| s.to_string()).collect(),
            unreadable,
        };
        assert_eq!(judge_stale(&[d(&[], 0)], base).status, Status::Pass);
        let c = judge_stale(&[d(&["plant"], 0)], base);
        assert_eq!(c.status, Status::Warn);
        assert!(c.detail.contains("'cell-a': plant"), "{c:?}");
        assert_eq!(judge_stale(&[d(&[], 2)], base).status, Status::Fail);
    }

    #[test]
    fn the_shm_root_owned_passes_world_writable_warns_another_owner_fails() {
        let (dir, m) = fake(&[("dev/shm/rbf-arm/.keep", "")]);
        let base = Path::new("/dev/shm/rbf-arm");
        let me = std::fs::metadata(dir.path()).unwrap().uid();
        let root = dir.path().join("dev/shm/rbf-arm");
        std::fs::set_permissions(&root, std::fs::Permissions::from_mode(0o750)).unwrap();
        assert_eq!(root_owner(&m, base, me).status, Status::Pass);
        std::fs::set_permissions(&root, std::fs::Permissions::from_mode(0o777)).unwrap();
        assert_eq!(root_owner(&m, base, me).status, Status::Warn);
        let c = root_owner(&m, base, me + 1);
        assert_eq!(c.status, Status::Fail, "{c:?}");
        assert!(c.fix.contains("chown"), "{c:?}");
        assert_eq!(
            root_owner(&m, Path::new("/nowhere"), me).status,
            Status::Pass
        );
    }
}
