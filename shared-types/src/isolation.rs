//! Where a launch's iceoryx2 files live, and a launch's hold on them.
//!
//! An [`Isolation`] is a shared-memory prefix and a root folder: two launches (or tests) with
//! different isolations never see each other's services. Child processes get theirs through
//! `REACHCAST_IOX_PREFIX` and `REACHCAST_IOX_ROOT`.
//!
//! Whoever owns a launch (the supervisor, `reachcast demo`, a test) first takes the isolation's
//! [`Claim`], before any node exists in it, and releases it once every process has stopped:
//! - the root folder is the launching user's alone: created fresh with mode 0700, or refused if it
//!   exists with another owner or a wider mode;
//! - one launch at a time: the claim holds an exclusive lock on `launch.lock` in the root (the
//!   kernel drops it when its holder dies, even by SIGKILL), and refuses while live iceoryx2 nodes
//!   of another process use the isolation (the orphans of a launch killed without its children);
//! - the dead nodes of an earlier launch that was killed are cleaned up through iceoryx2's own
//!   dead-node cleanup;
//! - iceoryx2's node-counter segment, whose name is fixed for a prefix, must be the user's and
//!   writable by nobody else (the vendored iceoryx2 creates it 0600; see `vendor/README.md`);
//! - release removes only what the launch made: dead nodes' resources through iceoryx2, the
//!   node-counter segment through iceoryx2, the lock file, and the folders it created (or found
//!   holding nothing but an earlier launch's lock file and empty folders) once they are empty.
//!   Never a recursive delete, never a scan of `/dev/shm`.

use std::fs::{File, OpenOptions};
use std::io::{Read, Write};
use std::os::unix::fs::{DirBuilderExt, MetadataExt, OpenOptionsExt};
use std::path::{Path, PathBuf};

use iceoryx2::node::{NodeListFailure, NodeView};
use iceoryx2::prelude::*;

/// Environment variable naming the shared-memory prefix.
pub const PREFIX_VAR: &str = "REACHCAST_IOX_PREFIX";
/// Environment variable naming the root path of iceoryx2's files.
pub const ROOT_VAR: &str = "REACHCAST_IOX_ROOT";
/// The prefix of a launch that does not name one.
pub const DEFAULT_PREFIX: &str = "reachcast_";
/// The longest prefix: iceoryx2 appends up to ~60 bytes to it in a 255-byte file name.
pub const MAX_PREFIX: usize = 64;

/// The lock file in the root folder; it holds the claiming process's pid.
const LOCK_FILE: &str = "launch.lock";

/// iceoryx2's node-counter segment in `/dev/shm`, after the prefix: the hash of its stored type,
/// `_node`, the iceoryx2 version and `.global_mgmt` (iceoryx2's `GlobalManagementSegment`), the
/// same for every launch of a prefix. A test holds that a node creates exactly this file, so an
/// iceoryx2 upgrade that renames it is caught.
pub const NODE_SEGMENT: &str = "9204dd183d1c4d8e1ff592a30766ffa6765aa8b5_node.0_10_0.global_mgmt";

/// Where a launch's iceoryx2 files live: the shared-memory prefix and the root path. A launch
/// file's `[isolation]` table; `root` defaults to [`default_root`].
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Isolation {
    /// Prefix of the shared-memory segments in `/dev/shm`: letters, digits, `_`, `-` and `.`, not
    /// empty, no path separator.
    pub prefix: String,
    /// Folder of iceoryx2's node, service and event files: an absolute path.
    #[serde(default = "default_root_string")]
    pub root: String,
}

/// Why an isolation cannot be used or claimed. Each message says what to change.
#[derive(Debug, thiserror::Error)]
pub enum IsolationError {
    /// The prefix is empty, too long, or has a character that is not allowed.
    #[error(
        "iceoryx2 prefix {0:?} is not allowed: use 1 to {MAX_PREFIX} letters, digits, '_', '-' or '.', not starting with '.'"
    )]
    Prefix(String),
    /// The root is not an absolute path of a folder below `/`.
    #[error("iceoryx2 root {0:?} is not allowed: use an absolute path below / without '..'")]
    Root(String),
    /// iceoryx2 refused the prefix or the root.
    #[error("iceoryx2 refuses {what} {value:?}: {source}")]
    Iceoryx2 {
        /// "prefix" or "root".
        what: &'static str,
        /// The value.
        value: String,
        /// What iceoryx2 said.
        #[source]
        source: SemanticStringError,
    },
    /// The root exists but is not this user's private folder.
    #[error(
        "iceoryx2 root {root} is owned by uid {uid} with mode {mode:04o}; a launch needs a folder of its own user with mode 0700: remove it, or give the launch another [isolation] root"
    )]
    UnsafeRoot {
        /// The folder.
        root: String,
        /// Its owner.
        uid: u32,
        /// Its permission bits.
        mode: u32,
    },
    /// The root exists and is not a folder (or is a symbolic link).
    #[error(
        "iceoryx2 root {0} exists and is not a folder; give the launch another [isolation] root"
    )]
    RootNotAFolder(String),
    /// iceoryx2's node-counter segment belongs to another user or is writable by others.
    #[error(
        "{path} is owned by uid {uid} with mode {mode:04o}: another user could stop every node of this launch; remove it as its owner, or give the launch another [isolation] prefix"
    )]
    ForeignSegment {
        /// The segment.
        path: String,
        /// Its owner.
        uid: u32,
        /// Its permission bits.
        mode: u32,
    },
    /// Another launch holds the isolation.
    #[error(
        "another launch (pid {pid}) runs in this isolation (prefix {prefix}, root {root}); stop it first, or give this launch another [isolation]"
    )]
    Busy {
        /// The holder's pid, as its lock file says.
        pid: String,
        /// The prefix.
        prefix: String,
        /// The root.
        root: String,
    },
    /// Live processes use the isolation although no launch holds it.
    #[error(
        "processes still use this isolation (prefix {prefix}): {nodes}; stop them first, or give this launch another [isolation]"
    )]
    InUse {
        /// The live nodes, as `name (pid N)`.
        nodes: String,
        /// The prefix.
        prefix: String,
    },
    /// Nodes this user may not inspect: another user's.
    #[error(
        "{0} iceoryx2 node(s) of another user are in this isolation; give the launch another [isolation]"
    )]
    ForeignNodes(usize),
    /// iceoryx2 could not list the nodes.
    #[error("listing the iceoryx2 nodes of prefix {prefix}: {source:?}")]
    List {
        /// The prefix.
        prefix: String,
        /// What iceoryx2 said.
        source: NodeListFailure,
    },
    /// A file operation failed.
    #[error("{path}: {source}")]
    Io {
        /// The file or folder.
        path: String,
        /// What the OS said.
        #[source]
        source: std::io::Error,
    },
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> IsolationError + '_ {
    move |source| IsolationError::Io {
        path: path.display().to_string(),
        source,
    }
}

/// The user's runtime folder for reachcast: `$XDG_RUNTIME_DIR/reachcast` when the session has one
/// (a tmpfs of the user's own, mode 0700, emptied at logout), else `/tmp/reachcast-<uid>`.
pub fn default_root() -> PathBuf {
    match std::env::var_os("XDG_RUNTIME_DIR").map(PathBuf::from) {
        Some(dir) if dir.is_absolute() => dir.join("reachcast"),
        _ => std::env::temp_dir().join(format!("reachcast-{}", nix::unistd::geteuid())),
    }
}

fn default_root_string() -> String {
    default_root().display().to_string()
}

impl Isolation {
    /// From `REACHCAST_IOX_PREFIX` and `REACHCAST_IOX_ROOT`, defaulting to [`DEFAULT_PREFIX`] and
    /// [`default_root`].
    pub fn from_env() -> Self {
        Self {
            prefix: std::env::var(PREFIX_VAR).unwrap_or_else(|_| DEFAULT_PREFIX.into()),
            root: std::env::var(ROOT_VAR).unwrap_or_else(|_| default_root_string()),
        }
    }

    /// An isolation of this process's own, for a launch, a replay or a test: prefix
    /// `rc{tag}{pid}_`, root `{temp}/reachcast-iox-{tag}-{pid}`.
    pub fn private(tag: &str) -> Self {
        let id = std::process::id();
        Self {
            prefix: format!("rc{tag}{id}_"),
            root: std::env::temp_dir()
                .join(format!("reachcast-iox-{tag}-{id}"))
                .display()
                .to_string(),
        }
    }

    /// Checks the prefix (letters, digits, `_`, `-`, `.`; 1 to [`MAX_PREFIX`]; not starting with
    /// `.`) and the root (absolute, below `/`, no `..`).
    pub fn validate(&self) -> Result<(), IsolationError> {
        let prefix = &self.prefix;
        let allowed = |c: char| c.is_ascii_alphanumeric() || "_-.".contains(c);
        if prefix.is_empty()
            || prefix.len() > MAX_PREFIX
            || prefix.starts_with('.')
            || !prefix.chars().all(allowed)
        {
            return Err(IsolationError::Prefix(prefix.clone()));
        }
        let root = Path::new(&self.root);
        let below_slash = root.components().count() > 1;
        let no_parent = root
            .components()
            .all(|c| c != std::path::Component::ParentDir);
        if !(root.is_absolute() && below_slash && no_parent) {
            return Err(IsolationError::Root(self.root.clone()));
        }
        Ok(())
    }

    /// The iceoryx2 configuration: defaults with this prefix and root path, once both are valid.
    pub fn config(&self) -> Result<Config, IsolationError> {
        self.validate()?;
        let mut config = Config::default();
        config.global.prefix =
            FileName::new(self.prefix.as_bytes()).map_err(|source| IsolationError::Iceoryx2 {
                what: "prefix",
                value: self.prefix.clone(),
                source,
            })?;
        let root = format!("{}/", self.root.trim_end_matches('/'));
        let path = iceoryx2::prelude::Path::new(root.as_bytes()).map_err(|source| {
            IsolationError::Iceoryx2 {
                what: "root",
                value: root.clone(),
                source,
            }
        })?;
        config.global.set_root_path(&path);
        Ok(config)
    }

    /// The environment that gives a child process this isolation.
    pub fn env(&self) -> [(&'static str, &str); 2] {
        [(PREFIX_VAR, &self.prefix), (ROOT_VAR, &self.root)]
    }

    /// Creates the root folder with mode 0700 if it is missing, or checks that it is this user's
    /// with no access for others: what every process does before its node, once [`Self::config`]
    /// has validated the isolation, so that one started by hand is as private as a launch.
    pub(crate) fn private_root(&self) -> Result<(), IsolationError> {
        private_folder(Path::new(&self.root)).map(drop)
    }

    /// iceoryx2's node-counter segment of this prefix.
    pub fn node_segment(&self) -> PathBuf {
        PathBuf::from(format!("/dev/shm/{}{NODE_SEGMENT}", self.prefix))
    }

    /// Takes the isolation for a launch; see the module's documentation. Nodes of this process are
    /// not counted as users: a launch's owner may open its own ports first.
    pub fn claim(&self) -> Result<Claim, IsolationError> {
        let config = self.config()?;
        let root = PathBuf::from(&self.root);
        let created = private_folder(&root)?;
        let lock_path = root.join(LOCK_FILE);
        let mut lock = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .mode(0o600)
            .custom_flags(nix::libc::O_NOFOLLOW)
            .open(&lock_path)
            .map_err(io(&lock_path))?;
        if let Err(e) = lock.try_lock() {
            let mut pid = String::new();
            let _ = lock.read_to_string(&mut pid);
            return Err(match e {
                std::fs::TryLockError::WouldBlock => IsolationError::Busy {
                    pid: pid.trim().to_string(),
                    prefix: self.prefix.clone(),
                    root: self.root.clone(),
                },
                std::fs::TryLockError::Error(source) => io(&lock_path)(source),
            });
        }
        lock.set_len(0).map_err(io(&lock_path))?;
        write!(lock, "{}", std::process::id()).map_err(io(&lock_path))?;
        let stale_segment = self.check_node_segment()?;
        let nodes = Nodes::list(&config, &self.prefix)?;
        if nodes.foreign > 0 {
            return Err(IsolationError::ForeignNodes(nodes.foreign));
        }
        if !nodes.alive.is_empty() {
            return Err(IsolationError::InUse {
                nodes: nodes.alive.join(", "),
                prefix: self.prefix.clone(),
            });
        }
        if stale_segment && nodes.own == 0 {
            remove_node_segment(&config);
        }
        // What a launch that was killed leaves: its lock file and iceoryx2's empty folders. Such a
        // root is a launch's, to remove again.
        let created = created.or_else(|| launch_leftovers(&root).then_some(root.clone()));
        Ok(Claim {
            isolation: self.clone(),
            config,
            lock: Some(lock),
            created,
            cleaned: nodes.cleaned,
        })
    }

    /// Refuses a node-counter segment that another user owns or may write; says whether it is this
    /// user's but wider than 0600 (made by an unpatched iceoryx2), to be made anew.
    fn check_node_segment(&self) -> Result<bool, IsolationError> {
        let path = self.node_segment();
        let meta = match std::fs::symlink_metadata(&path) {
            Ok(meta) => meta,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(false),
            Err(e) => return Err(io(&path)(e)),
        };
        let mode = meta.mode() & 0o7777;
        if meta.uid() != nix::unistd::geteuid().as_raw() || !meta.file_type().is_file() {
            return Err(IsolationError::ForeignSegment {
                path: path.display().to_string(),
                uid: meta.uid(),
                mode,
            });
        }
        Ok(mode & 0o077 != 0)
    }
}

/// Makes `root` a folder of this user's with mode 0700, or checks that it is one. Returns the
/// topmost folder it created, if any.
fn private_folder(root: &Path) -> Result<Option<PathBuf>, IsolationError> {
    let topmost = root
        .ancestors()
        .take_while(|dir| !dir.exists())
        .last()
        .map(Path::to_path_buf);
    if topmost.is_some() {
        std::fs::DirBuilder::new()
            .recursive(true)
            .mode(0o700)
            .create(root)
            .map_err(io(root))?;
    }
    // Checked after creating too: a folder someone else made in between is refused.
    let meta = std::fs::symlink_metadata(root).map_err(io(root))?;
    if !meta.file_type().is_dir() {
        return Err(IsolationError::RootNotAFolder(root.display().to_string()));
    }
    let mode = meta.mode() & 0o7777;
    if meta.uid() != nix::unistd::geteuid().as_raw() || mode & 0o077 != 0 {
        return Err(IsolationError::UnsafeRoot {
            root: root.display().to_string(),
            uid: meta.uid(),
            mode,
        });
    }
    Ok(topmost)
}

/// The nodes of an isolation, as [`Isolation::claim`] and [`Claim::release`] see them; the dead
/// ones are cleaned up on the way.
struct Nodes {
    /// Live nodes of other processes, as `name (pid N)`.
    alive: Vec<String>,
    /// Live nodes of this process.
    own: usize,
    /// Nodes this user may not inspect.
    foreign: usize,
    /// Dead nodes whose resources were removed.
    cleaned: usize,
}

impl Nodes {
    fn list(config: &Config, prefix: &str) -> Result<Self, IsolationError> {
        let me = std::process::id();
        let mut nodes = Self {
            alive: Vec::new(),
            own: 0,
            foreign: 0,
            cleaned: 0,
        };
        Node::<ipc::Service>::list(config, |state| {
            match state {
                NodeState::Alive(view) => {
                    let pid = view
                        .id()
                        .pid::<ipc::Service>()
                        .map(|p| p.value() as u32)
                        .ok();
                    if pid == Some(me) {
                        nodes.own += 1;
                    } else {
                        let name = view
                            .details()
                            .as_ref()
                            .map_or_else(|| "a node".to_string(), |d| d.name().to_string());
                        let pid = pid.map_or_else(|| "?".into(), |p| p.to_string());
                        nodes.alive.push(format!("{name} (pid {pid})"));
                    }
                }
                NodeState::Dead(view) => {
                    if view.try_remove_stale_resources().is_ok() {
                        nodes.cleaned += 1;
                    }
                }
                NodeState::Inaccessible(_) => nodes.foreign += 1,
                // Missing or altered node files: nothing iceoryx2 can clean, nothing alive.
                NodeState::Undefined(_) => {}
            }
            CallbackProgression::Continue
        })
        .map_err(|source| IsolationError::List {
            prefix: prefix.into(),
            source,
        })?;
        Ok(nodes)
    }
}

/// Removes the node-counter segment through iceoryx2.
fn remove_node_segment(config: &Config) {
    // SAFETY: iceoryx2 requires that no other process uses the domain. The caller holds the
    // isolation's lock and has just seen no live node of any process in it.
    #[allow(unsafe_code)]
    let _ = unsafe { iceoryx2::testing::remove_global_mgmt_segment::<ipc::Service>(config) };
}

/// A launch's hold on its isolation, from before its first node until after its last process
/// stopped; see the module's documentation. Dropping it releases it as [`Claim::release`] does.
#[derive(Debug)]
pub struct Claim {
    isolation: Isolation,
    config: Config,
    lock: Option<File>,
    created: Option<PathBuf>,
    cleaned: usize,
}

/// What [`Claim::release`] left and removed.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Released {
    /// Dead nodes whose resources were removed (at claim and at release).
    pub cleaned_nodes: usize,
    /// Live nodes of other processes that joined the isolation: their files stay.
    pub alive: Vec<String>,
    /// Files that stay in the root folder: not the launch's own, or in use.
    pub left: Vec<PathBuf>,
}

impl Claim {
    /// The isolation held.
    pub fn isolation(&self) -> &Isolation {
        &self.isolation
    }

    /// Dead nodes of an earlier launch that the claim cleaned up.
    pub fn cleaned_nodes(&self) -> usize {
        self.cleaned
    }

    /// Removes what the launch made, once its processes and this process's nodes are gone; see
    /// the module's documentation.
    pub fn release(mut self) -> Result<Released, IsolationError> {
        self.release_now()
    }

    fn release_now(&mut self) -> Result<Released, IsolationError> {
        let Some(lock) = self.lock.take() else {
            return Ok(Released::default());
        };
        let nodes = Nodes::list(&self.config, &self.isolation.prefix)?;
        let mut released = Released {
            cleaned_nodes: self.cleaned + nodes.cleaned,
            alive: nodes.alive,
            left: Vec::new(),
        };
        if released.alive.is_empty() && nodes.own == 0 && nodes.foreign == 0 {
            remove_node_segment(&self.config);
        }
        let root = PathBuf::from(&self.isolation.root);
        let lock_path = root.join(LOCK_FILE);
        std::fs::remove_file(&lock_path).map_err(io(&lock_path))?;
        drop(lock);
        if let Some(topmost) = &self.created {
            files_below(&root, true, &mut released.left);
            for dir in root.ancestors() {
                if !dir.starts_with(topmost) || std::fs::remove_dir(dir).is_err() {
                    break;
                }
            }
        } else {
            files_below(&root, false, &mut released.left);
        }
        Ok(released)
    }
}

impl Drop for Claim {
    fn drop(&mut self) {
        let _ = self.release_now();
    }
}

/// Collects the files below `dir` into `files`; with `prune`, also removes the folders below `dir`
/// (not `dir`) that are empty, deepest first.
fn files_below(dir: &Path, prune: bool, files: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for entry in entries.flatten() {
        let path = entry.path();
        if entry.file_type().is_ok_and(|t| t.is_dir()) {
            files_below(&path, prune, files);
            if prune {
                let _ = std::fs::remove_dir(&path);
            }
        } else {
            files.push(path);
        }
    }
}

/// Whether `root` holds nothing but the lock file and empty folders.
fn launch_leftovers(root: &Path) -> bool {
    let mut files = Vec::new();
    files_below(root, false, &mut files);
    files.iter().all(|f| *f == root.join(LOCK_FILE))
}
