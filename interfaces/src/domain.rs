//! [`Domain`]: one running system's name, and the iceoryx2 configuration it implies.
//!
//! A domain sets the iceoryx2 prefix (`arm_<name>_`, which separates the flat shared-memory
//! names in `/dev/shm`) and a root path on tmpfs (`/dev/shm/rbf-arm/<name>/`, which holds the
//! node and service files). On the default root `/tmp/iceoryx2` each entity costs an `fsync` of
//! several milliseconds; on tmpfs it costs microseconds. Every process of a system must use the
//! same domain; tests use a fresh one each, so they run in parallel without seeing each other.

use iceoryx2::config::Config;
use iceoryx2::node::NodeView;
use iceoryx2::prelude::*;
use std::path::PathBuf;

/// Environment variable that moves the base directory of every domain (default `/dev/shm/rbf-arm`).
pub const SHM_DIR_ENV: &str = "RBF_ARM_SHM_DIR";

/// Longest domain name. iceoryx2 events use Unix datagram sockets whose path (at most 108
/// bytes, `sun_path`) contains the root path and the prefix: longer names fail at run time.
pub const MAX_DOMAIN_LEN: usize = 24;

/// The longest root path (`<base>/<domain>/`) plus file prefix (`arm_<domain>_`) whose event
/// sockets iceoryx2 0.10 can create, bytes: it adds 36 to them, and a Unix socket path has at
/// most 108 (measured: 72 works, 73 fails with `ListenerCreateError::ResourceCreationFailed`).
pub const MAX_ROOT_AND_PREFIX_LEN: usize = 72;

/// The domain used when none is given.
pub const DEFAULT_DOMAIN: &str = "default";

/// Why a domain name was refused, or a node could not be created.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum DomainError {
    /// The name is empty, too long or has characters other than `[A-Za-z0-9_-]`.
    #[error("invalid domain name '{0}': use 1 to {MAX_DOMAIN_LEN} characters of A-Z, a-z, 0-9, '_' or '-'")]
    InvalidName(String),
    /// iceoryx2 refused to create the node.
    #[error("cannot create iceoryx2 node '{node}' in domain '{domain}': {reason}")]
    NodeCreation {
        /// The domain.
        domain: String,
        /// The node's name.
        node: String,
        /// iceoryx2's reason.
        reason: String,
    },
    /// The domain's root path and file prefix are too long for iceoryx2's event sockets.
    #[error("shared-memory root '{path}' is too long: with the domain's file prefix it takes {len} bytes, and at most {MAX_ROOT_AND_PREFIX_LEN} fit iceoryx2's event sockets (a Unix socket path has at most 108 bytes); fix: a shorter ${SHM_DIR_ENV} or domain name")]
    RootTooLong {
        /// The domain's root directory.
        path: PathBuf,
        /// Its length plus the file prefix's, bytes.
        len: usize,
    },
    /// The domain's root directory (or the base above it) could be tampered with by another
    /// user: owned by someone else, or writable by group or others.
    #[error("unsafe shared-memory root '{path}': {reason}; fix: {fix}")]
    UnsafeRoot {
        /// The directory.
        path: PathBuf,
        /// What is wrong with it.
        reason: String,
        /// The command that fixes it.
        fix: String,
    },
}

/// A live or dead iceoryx2 node of a domain, as listed by [`Domain::nodes`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NodeInfo {
    /// The node's name (`plant`, `controller`, …), empty if unknown.
    pub name: String,
    /// The process id, if known.
    pub pid: Option<i32>,
    /// False if its process died without cleaning up.
    pub alive: bool,
}

/// A named running system.
#[derive(Debug, Clone)]
pub struct Domain {
    name: String,
    config: Config,
}

impl Domain {
    /// Validates `name` and builds the domain's iceoryx2 configuration.
    pub fn new(name: &str) -> Result<Self, DomainError> {
        let valid = !name.is_empty()
            && name.len() <= MAX_DOMAIN_LEN
            && name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
        if !valid {
            return Err(DomainError::InvalidName(name.to_string()));
        }
        let mut config = Config::default();
        let prefix = format!("arm_{name}_");
        config.global.prefix =
            FileName::new(prefix.as_bytes()).map_err(|_| DomainError::InvalidName(name.into()))?;
        let root = format!("{}/{}/", base_dir().display(), name);
        let root = Path::new(root.as_bytes()).map_err(|_| DomainError::InvalidName(name.into()))?;
        config.global.set_root_path(&root);
        Ok(Domain {
            name: name.to_string(),
            config,
        })
    }

    /// A fresh domain with a unique name (`<tag>-<pid>-<n><r>`, tag cut to 8 characters), for
    /// tests and benchmarks.
    pub fn unique(tag: &str) -> Self {
        use std::sync::atomic::{AtomicU32, Ordering};
        static NEXT: AtomicU32 = AtomicU32::new(0);
        let n = NEXT.fetch_add(1, Ordering::Relaxed);
        let r = crate::clock::monotonic_ns() % 1000;
        let tag: String = tag
            .chars()
            .filter(|c| c.is_ascii_alphanumeric() || *c == '-' || *c == '_')
            .take(8)
            .collect();
        Domain::new(&format!("{tag}-{}-{n}x{r}", std::process::id()))
            .expect("generated domain names are valid")
    }

    /// The domain's name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The iceoryx2 configuration every process of this domain must use.
    pub fn config(&self) -> &Config {
        &self.config
    }

    /// The root directory of the domain's node and service files.
    pub fn root_dir(&self) -> PathBuf {
        base_dir().join(&self.name)
    }

    /// Creates an inter-process node named `node` (signal handling disabled: processes handle
    /// SIGINT/SIGTERM themselves and check a flag every cycle).
    pub fn node(&self, node: &str) -> Result<Node<ipc::Service>, DomainError> {
        self.node_of::<ipc::Service>(node)
    }

    /// Creates a node of any iceoryx2 service kind (`ipc`, `local`, …).
    pub fn node_of<S: iceoryx2::service::Service>(
        &self,
        node: &str,
    ) -> Result<Node<S>, DomainError> {
        let err = |reason: String| DomainError::NodeCreation {
            domain: self.name.clone(),
            node: node.to_string(),
            reason,
        };
        let name = NodeName::new(node).map_err(|e| err(format!("{e:?}")))?;
        self.ensure_private_root()?;
        NodeBuilder::new()
            .name(&name)
            .config(&self.config)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<S>()
            .map_err(|e| err(format!("{e:?}")))
    }

    /// Creates the base directory and the domain's root owner-only (0700) if they are missing,
    /// and refuses either if it belongs to another user or is writable by group or others:
    /// whoever can write there can replace the domain's service files.
    pub fn ensure_private_root(&self) -> Result<(), DomainError> {
        use std::os::unix::fs::{DirBuilderExt, MetadataExt};
        let global = &self.config.global;
        let len = global.root_path().as_bytes().len() + global.prefix.as_bytes().len();
        if len > MAX_ROOT_AND_PREFIX_LEN {
            return Err(DomainError::RootTooLong {
                path: self.root_dir(),
                len,
            });
        }
        for dir in [base_dir(), self.root_dir()] {
            let created = std::fs::DirBuilder::new().mode(0o700).create(&dir);
            if let Err(e) = created {
                if e.kind() != std::io::ErrorKind::AlreadyExists {
                    return Err(DomainError::UnsafeRoot {
                        reason: format!("cannot create it: {e}"),
                        fix: format!("mkdir -m 700 -p {}", dir.display()),
                        path: dir,
                    });
                }
            }
            let meta = std::fs::symlink_metadata(&dir).map_err(|e| DomainError::UnsafeRoot {
                reason: format!("cannot read it: {e}"),
                fix: format!("mkdir -m 700 -p {}", dir.display()),
                path: dir.clone(),
            })?;
            // SAFETY: geteuid has no preconditions and cannot fail.
            let me = unsafe { libc::geteuid() };
            let problem = if !meta.is_dir() {
                Some("not a directory (a symlink or a file)".to_string())
            } else if meta.uid() != me {
                Some(format!(
                    "owned by uid {}, not by this user ({me})",
                    meta.uid()
                ))
            } else if meta.mode() & 0o022 != 0 {
                Some(format!(
                    "mode {:o} lets group or others write",
                    meta.mode() & 0o777
                ))
            } else {
                None
            };
            if let Some(reason) = problem {
                return Err(DomainError::UnsafeRoot {
                    fix: format!(
                        "remove it (nothing of rbf-arm may run) or `chmod 700 {}` as its owner",
                        dir.display()
                    ),
                    reason,
                    path: dir,
                });
            }
        }
        Ok(())
    }

    /// Lists the domain's nodes, alive and dead.
    pub fn nodes(&self) -> Vec<NodeInfo> {
        let mut out = Vec::new();
        let _ = Node::<ipc::Service>::list(&self.config, |state| {
            match state {
                NodeState::Alive(v) => out.push(info(v.details(), true)),
                NodeState::Dead(v) => out.push(info(v.details(), false)),
                NodeState::Inaccessible(_) | NodeState::Undefined(_) => out.push(NodeInfo {
                    name: String::new(),
                    pid: None,
                    alive: false,
                }),
            }
            CallbackProgression::Continue
        });
        out
    }

    /// Live nodes of the domain, other than the calling process's own.
    pub fn live_peers(&self) -> Vec<NodeInfo> {
        let me = std::process::id() as i32;
        self.nodes()
            .into_iter()
            .filter(|n| n.alive && n.pid != Some(me))
            .collect()
    }

    /// Removes the resources of dead nodes (processes killed without cleanup). Returns how many
    /// nodes were cleaned up. Safe while other processes run.
    pub fn cleanup_dead_nodes(&self) -> u64 {
        let mut cleaned = 0;
        let _ = Node::<ipc::Service>::list(&self.config, |state| {
            if let NodeState::Dead(view) = state {
                if view.try_remove_stale_resources().is_ok() {
                    cleaned += 1;
                }
            }
            CallbackProgression::Continue
        });
        cleaned
    }

    /// Removes every file the domain left behind: the root directory and the shared-memory
    /// segments with its prefix (iceoryx2 keeps one per prefix by design). Only call this when
    /// no process of the domain runs any more.
    pub fn remove_leftovers(&self) {
        self.cleanup_dead_nodes();
        let _ = std::fs::remove_dir_all(self.root_dir());
        let prefix = format!("arm_{}_", self.name);
        if let Ok(entries) = std::fs::read_dir("/dev/shm") {
            for e in entries.flatten() {
                if e.file_name().to_string_lossy().starts_with(&prefix) {
                    let _ = std::fs::remove_file(e.path());
                }
            }
        }
    }

    /// Paths in `/dev/shm` and the root directory that still belong to the domain.
    pub fn leftovers(&self) -> Vec<PathBuf> {
        let mut out = Vec::new();
        let prefix = format!("arm_{}_", self.name);
        if let Ok(entries) = std::fs::read_dir("/dev/shm") {
            for e in entries.flatten() {
                let name = e.file_name().to_string_lossy().to_string();
                // The node-id counter segment is kept by design; everything else is a leak.
                if name.starts_with(&prefix) && !name.ends_with(".global_mgmt") {
                    out.push(e.path());
                }
            }
        }
        let root = self.root_dir();
        for sub in ["nodes", "services"] {
            if let Ok(entries) = std::fs::read_dir(root.join(sub)) {
                out.extend(entries.flatten().map(|e| e.path()));
            }
        }
        out
    }
}

fn info(details: &Option<iceoryx2::node::NodeDetails>, alive: bool) -> NodeInfo {
    match details {
        Some(d) => NodeInfo {
            name: d.name().to_string(),
            pid: Some(d.process_id().value()),
            alive,
        },
        None => NodeInfo {
            name: String::new(),
            pid: None,
            alive,
        },
    }
}

fn base_dir() -> PathBuf {
    std::env::var_os(SHM_DIR_ENV)
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("/dev/shm/rbf-arm"))
}
