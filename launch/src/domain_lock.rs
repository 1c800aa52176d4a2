//! [`DomainLock`]: at most one supervisor per domain, even when two start at the same moment.
//!
//! Looking for live nodes before starting is not enough: two supervisors started together both
//! find the domain empty, and both start a system. So each holds an exclusive `flock(2)` on
//! `<domain root>/supervisor.lock` (owner-only, with its pid inside) for the whole run; the
//! kernel drops the lock when the process ends, however it ends, so a supervisor killed by
//! SIGKILL never blocks the next one.

use crate::CliError;
use arm_interfaces::Domain;
use std::io::{Read, Seek, Write};
use std::os::unix::fs::OpenOptionsExt;
use std::os::unix::io::AsRawFd;
use std::path::PathBuf;

/// The held lock of one domain; released when dropped (or when the process ends).
#[derive(Debug)]
pub struct DomainLock {
    _file: std::fs::File,
    /// The lock file.
    pub path: PathBuf,
}

impl DomainLock {
    /// Takes the domain's lock, or says which supervisor holds it (exit 5).
    pub fn acquire(domain: &Domain) -> Result<DomainLock, CliError> {
        domain
            .ensure_private_root()
            .map_err(|e| CliError::ipc("the shared-memory root", e))?;
        let path = domain.root_dir().join("supervisor.lock");
        let io = |e: std::io::Error| {
            CliError::Ipc(format!(
                "cannot open the domain lock {}: {e}",
                path.display()
            ))
        };
        let mut file = std::fs::OpenOptions::new()
            .create(true)
            .truncate(false)
            .read(true)
            .write(true)
            .mode(0o600)
            .open(&path)
            .map_err(io)?;
        // SAFETY: flock(2) on a descriptor this function owns.
        let rc = unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) };
        if rc != 0 {
            let e = std::io::Error::last_os_error();
            if e.raw_os_error() != Some(libc::EWOULDBLOCK) {
                return Err(io(e));
            }
            let mut holder = String::new();
            let _ = file.read_to_string(&mut holder);
            return Err(CliError::Ipc(format!(
                "another system is running in domain '{}': its supervisor (pid {}) holds {}; \
                 stop it or choose another --domain",
                domain.name(),
                holder.trim(),
                path.display()
            )));
        }
        let _ = file.set_len(0);
        let _ = file.rewind();
        let _ = write!(file, "{}", std::process::id());
        Ok(DomainLock { _file: file, path })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_lock_of_a_domain_is_refused_naming_the_holder_and_a_dropped_one_is_free() {
        let domain = Domain::unique("lock");
        let first = DomainLock::acquire(&domain).unwrap();
        let err = DomainLock::acquire(&domain).unwrap_err().to_string();
        assert!(err.contains("another system is running in domain"), "{err}");
        assert!(err.contains(&std::process::id().to_string()), "{err}");
        drop(first);
        let again = DomainLock::acquire(&domain).unwrap();
        drop(again);
        domain.remove_leftovers();
    }
}
