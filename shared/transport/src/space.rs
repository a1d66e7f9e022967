//! Where a run lives: its validated id, the iceoryx2 configuration that isolates it, the
//! names of its services and the buffer sizes every process must agree on.
//!
//! Two runs (or two parallel tests) never see each other because every shared-memory
//! file, node record and service of a run carries the prefix `sky_<run id>_`.

use core::fmt;

use iceoryx2::config::Config;
use iceoryx2::prelude::{FileName, SemanticString, ServiceName};
use serde::{Deserialize, Serialize};

use crate::error::TransportError;
pub use crate::wire::{MAX_ISLANDS, MAX_MIGRANTS_PER_BATCH};

/// The iceoryx2 service flavour of the whole run: processes, shared memory, ports that
/// stay on the thread that made them.
pub(crate) type Ipc = iceoryx2::service::ipc::Service;

/// Longest run id accepted. The prefix lands in file names under `/dev/shm`, which also
/// carry service hashes; a short id keeps every name well below the 255-byte limit.
pub const MAX_RUN_ID_LEN: usize = 40;

/// In synchronous migration, how many epochs ahead of the slowest live island the
/// coordinator may let any island run: `epoch_limit <= min completed epochs +
/// EPOCH_WINDOW`. The migrant buffers are sized from it, so a batch is never lost while
/// the window holds.
pub const EPOCH_WINDOW: u64 = 4;

/// A validated run id: 1 to [`MAX_RUN_ID_LEN`] characters of `[A-Za-z0-9-]`.
///
/// No `_` (it separates the id from the rest of a file name), no `/`, dots or spaces
/// (they would end up in file names).
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct RunId(String);

impl RunId {
    /// Checks `id` and wraps it.
    pub fn new(id: &str) -> Result<Self, TransportError> {
        let invalid = |reason: &'static str| TransportError::InvalidRunId { id: id.to_owned(), reason };
        if id.is_empty() {
            return Err(invalid("must not be empty"));
        }
        if id.len() > MAX_RUN_ID_LEN {
            return Err(invalid("longer than 40 characters"));
        }
        if !id.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'-') {
            return Err(invalid("only ASCII letters, digits and '-' are allowed"));
        }
        Ok(Self(id.to_owned()))
    }

    /// The id as given.
    pub fn as_str(&self) -> &str {
        &self.0
    }

    /// Where the lock a coordinator holds on this id lives for as long as it runs:
    /// `<user root>/skyisles-run-<id>.lock`, in the user's private [`user_root`]. A
    /// second run of this user with the id of a live one must not start: its clean-up
    /// of "stale" shared memory would take the live run's. Another user's runs cannot
    /// be harmed that way (the clean-up removes only the user's own files), so the
    /// claim is the user's alone, and nobody else can hold (squat) it.
    pub fn claim_path(&self) -> Result<std::path::PathBuf, TransportError> {
        Ok(user_root()?.join(format!("{}{}.lock", Self::CLAIM_PREFIX, self.0)))
    }

    /// The start of every claim file's name.
    pub const CLAIM_PREFIX: &'static str = "skyisles-run-";
}

/// A run's secret: 128 random bits, drawn by the coordinator and handed to the workers
/// in the plan file (private to its user). The run's file prefix and the tag every
/// message carries derive from it, so another process can neither guess the run's
/// shared-memory names nor forge its messages without reading the plan.
#[derive(Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub struct RunSecret([u8; 16]);

impl RunSecret {
    /// A new secret from the operating system's random source.
    pub fn generate() -> Result<Self, TransportError> {
        use std::io::Read;
        let mut bytes = [0u8; 16];
        std::fs::File::open("/dev/urandom")
            .and_then(|mut f| f.read_exact(&mut bytes))
            .map_err(|e| TransportError::Secret { reason: format!("/dev/urandom: {e}") })?;
        Ok(Self(bytes))
    }

    /// Its bits (for what needs 128 random bits of its own, e.g. a stream's id).
    pub fn bytes(&self) -> [u8; 16] {
        self.0
    }

    /// A secret with the given bits (tests and tools that share one on purpose).
    pub fn from_bytes(bytes: [u8; 16]) -> Self {
        Self(bytes)
    }

    /// A hash of the run id under this secret, for one `purpose`.
    fn digest(&self, purpose: &str, id: &RunId) -> [u8; 32] {
        use sha2::{Digest, Sha256};
        let mut h = Sha256::new();
        h.update(purpose.as_bytes());
        h.update([0]);
        h.update(id.as_str().as_bytes());
        h.update([0]);
        h.update(self.0);
        h.finalize().into()
    }
}

impl fmt::Debug for RunSecret {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("RunSecret(..)")
    }
}

impl From<RunSecret> for String {
    fn from(secret: RunSecret) -> String {
        secret.0.iter().map(|b| format!("{b:02x}")).collect()
    }
}

impl TryFrom<String> for RunSecret {
    type Error = String;

    fn try_from(hex: String) -> Result<Self, String> {
        let bad =
            || format!("a run secret is 32 hexadecimal digits, not {:?}", hex.chars().take(40).collect::<String>());
        if hex.len() != 32 || !hex.bytes().all(|b| b.is_ascii_hexdigit()) {
            return Err(bad());
        }
        let mut bytes = [0u8; 16];
        for (i, byte) in bytes.iter_mut().enumerate() {
            *byte = u8::from_str_radix(&hex[2 * i..2 * i + 2], 16).map_err(|_| bad())?;
        }
        Ok(Self(bytes))
    }
}

impl fmt::Display for RunId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

/// Buffer and port counts of a run's services, derived from the run's shape.
///
/// Every process of a run must build the same `Sizing` (the coordinator passes the
/// island count and migrants per batch to its workers): a process that asks an existing
/// service for more than it was created with fails to open it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Sizing {
    islands: u32,
    migrants_per_batch: u32,
}

impl Sizing {
    /// Sizing for `islands` islands (1..=[`MAX_ISLANDS`]) sending up to
    /// `migrants_per_batch` migrants (1..=[`MAX_MIGRANTS_PER_BATCH`]) per exchange.
    pub fn new(islands: u32, migrants_per_batch: u32) -> Result<Self, TransportError> {
        if !(1..=MAX_ISLANDS).contains(&islands) {
            return Err(TransportError::InvalidSizing {
                field: "islands",
                reason: format!("{islands} is not in 1..={MAX_ISLANDS}"),
            });
        }
        if !(1..=MAX_MIGRANTS_PER_BATCH).contains(&migrants_per_batch) {
            return Err(TransportError::InvalidSizing {
                field: "migrants_per_batch",
                reason: format!("{migrants_per_batch} is not in 1..={MAX_MIGRANTS_PER_BATCH}"),
            });
        }
        Ok(Self { islands, migrants_per_batch })
    }

    /// Number of islands of the run.
    pub fn islands(&self) -> u32 {
        self.islands
    }

    /// Most migrants per batch.
    pub fn migrants_per_batch(&self) -> u32 {
        self.migrants_per_batch
    }

    /// Nodes that may attach to one service: every worker, the coordinator, and as many
    /// again for respawned workers whose dead predecessors are not yet cleaned up.
    pub(crate) fn max_nodes(&self) -> usize {
        2 * self.islands as usize + 4
    }

    /// Subscribers of one island's migrant service: any other island, the coordinator,
    /// and respawn slack.
    pub(crate) fn migrant_subscribers(&self) -> usize {
        2 * self.islands as usize + 2
    }

    /// Per-connection buffer of a migrant subscriber: a whole window of epochs of
    /// batches, plus one, so a synchronous island that is busy evaluating loses nothing
    /// while its neighbours run at most [`EPOCH_WINDOW`] epochs ahead.
    pub(crate) fn migrant_buffer(&self) -> usize {
        self.migrants_per_batch as usize * (EPOCH_WINDOW as usize + 2)
    }

    /// Publishers on the progress service: every worker, with respawn slack.
    pub(crate) fn progress_publishers(&self) -> usize {
        2 * self.islands as usize + 2
    }

    /// Notifiers on one wake-up service: anyone may wake anyone.
    pub(crate) fn wake_notifiers(&self) -> usize {
        2 * self.islands as usize + 4
    }
}

/// Who a process is within a run; it names the process's node, which is how liveness
/// checks tell processes apart.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Role {
    /// The single coordinator.
    Coordinator,
    /// The worker evolving this island.
    Worker(u32),
    /// Anything else attached to the run (monitors, tests, benchmarks).
    Observer,
}

impl Role {
    /// The node name of this role.
    pub fn node_name(&self) -> String {
        match self {
            Role::Coordinator => "coordinator".to_owned(),
            Role::Worker(island) => format!("worker-{island}"),
            Role::Observer => "observer".to_owned(),
        }
    }

    /// The role a node name stands for, if it is one of ours.
    pub fn from_node_name(name: &str) -> Option<Self> {
        match name {
            "coordinator" => Some(Role::Coordinator),
            "observer" => Some(Role::Observer),
            _ => name.strip_prefix("worker-").and_then(|n| n.parse().ok()).map(Role::Worker),
        }
    }
}

/// The name space of one run: its id, sizing and iceoryx2 configuration.
#[derive(Debug, Clone)]
pub struct RunSpace {
    id: RunId,
    secret: RunSecret,
    prefix: String,
    tag: u64,
    sizing: Sizing,
    config: Config,
}

/// The directory under which iceoryx2 keeps this user's static service and node files
/// (`/tmp/skyisles-<uid>/`), created private to the user; refused when another user
/// owns it or others may write to it.
pub fn user_root() -> Result<std::path::PathBuf, TransportError> {
    use std::os::unix::fs::{DirBuilderExt, MetadataExt, PermissionsExt};
    // SAFETY: geteuid(2) cannot fail and has no memory-safety requirements.
    #[allow(unsafe_code)]
    let me = unsafe { libc::geteuid() };
    let root = std::env::temp_dir().join(format!("skyisles-{me}"));
    let unsafe_root = |reason: String| TransportError::UnsafeRoot { path: root.display().to_string(), reason };
    match std::fs::DirBuilder::new().mode(0o700).create(&root) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {}
        Err(e) => return Err(unsafe_root(format!("cannot create it: {e}"))),
    }
    let meta = root.symlink_metadata().map_err(|e| unsafe_root(e.to_string()))?;
    if !meta.file_type().is_dir() {
        return Err(unsafe_root("is not a directory (a link or a file is never followed)".into()));
    }
    if meta.uid() != me {
        return Err(unsafe_root(format!("belongs to user {}, not to this user ({me})", meta.uid())));
    }
    if meta.permissions().mode() & 0o077 != 0 {
        return Err(unsafe_root(format!(
            "mode {:o}: other users may use it (chmod 700 it, or remove it)",
            meta.permissions().mode() & 0o777
        )));
    }
    Ok(root)
}

impl RunSpace {
    /// The space of run `id` under `secret` with the given sizing: files named
    /// `sky_<id>_<8 hex digits of the secret's hash>_…`, iceoryx2's own files under
    /// [`user_root`], and messages tagged with a hash of the id and the secret.
    pub fn new(id: RunId, secret: &RunSecret, sizing: Sizing) -> Result<Self, TransportError> {
        let mark: String = secret.digest("skyisles prefix", &id)[..4].iter().map(|b| format!("{b:02x}")).collect();
        let mut space = Self::with_prefix(id, *secret, mark, sizing)?;
        space.bind(&[]);
        Ok(space)
    }

    /// Binds the message tag to `binding` as well (the worker plan's digest): a process
    /// that joins with other settings than the run's, even with the run's secret, sends
    /// messages every other process of the run rejects and counts.
    pub fn bind(&mut self, binding: &[u8]) {
        use sha2::{Digest, Sha256};
        let key = self.secret.digest("skyisles message tag", &self.id);
        let tag = Sha256::new().chain_update(key).chain_update(binding).finalize();
        self.tag = u64::from_le_bytes(tag[..8].try_into().expect("8 bytes"));
    }

    /// The space with the prefix mark `mark` (what follows the id in the file names).
    fn with_prefix(id: RunId, secret: RunSecret, mark: String, sizing: Sizing) -> Result<Self, TransportError> {
        let mut config = Config::default();
        let prefix = format!("sky_{}_{mark}_", id.as_str());
        config.global.prefix = FileName::new(prefix.as_bytes()).map_err(|e| TransportError::InvalidRunId {
            id: id.to_string(),
            reason: if matches!(e, iceoryx2::prelude::SemanticStringError::ExceedsMaximumLength) {
                "prefix too long for a file name"
            } else {
                "prefix is not a valid file name"
            },
        })?;
        let root = user_root()?;
        let mut root_text = root.display().to_string();
        root_text.push('/');
        // iceoryx2 stops the process (a panic) on a path beyond 255 bytes: refuse first.
        if root_text.len() + prefix.len() + LONGEST_NAME_AFTER_PREFIX > MAX_PATH {
            return Err(TransportError::UnsafeRoot {
                path: root.display().to_string(),
                reason: crate::endpoint::too_long_root(&root.display().to_string()),
            });
        }
        let root_path = iceoryx2::prelude::Path::new(root_text.as_bytes())
            .map_err(|e| TransportError::UnsafeRoot { path: root_text.clone(), reason: format!("{e:?}") })?;
        config.global.set_root_path(&root_path);
        Ok(Self { id, secret, prefix, tag: 0, sizing, config })
    }

    /// The tag every message of the run carries.
    pub(crate) fn tag(&self) -> u64 {
        self.tag
    }

    /// The run id.
    pub fn id(&self) -> &RunId {
        &self.id
    }

    /// The run's sizing.
    pub fn sizing(&self) -> &Sizing {
        &self.sizing
    }

    /// The iceoryx2 configuration every node of the run is created with.
    pub(crate) fn config(&self) -> &Config {
        &self.config
    }

    /// Makes sure the run's node counter exists and is the user's alone before a node
    /// of the run is created. iceoryx2 keeps one counter per prefix in shared memory
    /// (`/dev/shm/<prefix>node.<version>.global_mgmt`) and, when it makes it, makes it
    /// writable by every user (mode 0666): anyone could truncate it or fill it with
    /// 0xff and make every node of the run fail. Made here first, with iceoryx2's own
    /// storage type and layout but private (mode 0600), iceoryx2 only opens it.
    pub(crate) fn make_node_counter_private(&self) -> Result<(), TransportError> {
        use iceoryx2_cal::dynamic_storage::{DynamicStorage, DynamicStorageBuilder};
        use iceoryx2_cal::named_concept::{NamedConceptBuilder, NamedConceptConfiguration, NamedConceptMgmt};
        type Storage = <Ipc as iceoryx2::service::Service>::PersistentDynamicStorage<NodeCounter>;
        let failed = |reason: String| TransportError::NodeList { reason: format!("the run's node counter: {reason}") };
        let global = &self.config.global;
        let version = iceoryx2_bb_elementary::package_version::PackageVersion::get();
        let mut suffix = global.node.global_mgmt_suffix;
        suffix
            .insert_bytes(0, format!(".{}_{}_{}", version.major(), version.minor(), version.patch()).as_bytes())
            .map_err(|e| failed(format!("{e:?}")))?;
        let mut config = <Storage as NamedConceptMgmt>::Configuration::default()
            .prefix(&global.prefix)
            .suffix(&suffix)
            .path_hint(global.root_path());
        // The file's name carries a hash of the stored type's name: iceoryx2's own.
        // SAFETY: NodeCounter has the layout of the type named (one AtomicU32, repr(C)),
        // which the test `the_node_counter_is_private` holds to the file iceoryx2 opens.
        #[allow(unsafe_code)]
        unsafe {
            <Storage as DynamicStorage<NodeCounter>>::__internal_set_type_name_in_config(
                &mut config,
                ICEORYX2_NODE_COUNTER_TYPE,
            );
        }
        let name = FileName::new(b"node").map_err(|e| failed(format!("{e:?}")))?;
        <Storage as DynamicStorage<NodeCounter>>::Builder::new(&name)
            .has_ownership(false)
            .config(&config)
            .timeout(global.creation_timeout)
            .enable_global_access(false)
            .initializer(|_, _| true)
            .open_or_create()
            .map(drop)
            .map_err(|e| failed(format!("{e:?}")))
    }

    /// Removes what a finished run leaves behind: iceoryx2 keeps one 16-byte node
    /// counter per prefix in shared memory (`/dev/shm/sky_<id>_…global_mgmt`) after
    /// every node is gone. Call it once the run is over (the coordinator, after its
    /// workers exited and its endpoint is dropped). Returns `false`, removing nothing,
    /// while any node of the run, alive or dead, still exists; `true` once none does
    /// (the counter removed now, or by another process before).
    pub fn remove_residue(&self) -> Result<bool, TransportError> {
        if self.node_count()? > 0 {
            return Ok(false);
        }
        // The node counter is a file of the run's prefix; no process uses the prefix
        // any more (no node of the run exists, and a run's nodes are only created while
        // it runs). Only regular files of the calling user are removed.
        let prefix = &self.prefix;
        let Ok(entries) = std::fs::read_dir(SHM_DIR) else { return Ok(true) };
        for entry in entries.flatten() {
            let name = entry.file_name();
            let Some(name) = name.to_str() else { continue };
            if name.starts_with(prefix.as_str()) && name.ends_with(".global_mgmt") && owned_file(&entry.path()) {
                std::fs::remove_file(entry.path()).map_err(|e| TransportError::NodeList {
                    reason: format!("removing the node counter {name}: {e}"),
                })?;
            }
        }
        Ok(true)
    }

    /// What the coordinator calls last: once no node of the run is alive, its dead nodes
    /// are cleaned up (a worker killed at the stop leaves one) and then
    /// [`RunSpace::remove_residue`]. `false` while a node is alive, or a dead one's
    /// clean-up failed (its residue is left for the next run to clean).
    pub fn remove_residue_and_dead_nodes(&self) -> Result<bool, TransportError> {
        if self.has_live_node()? {
            return Ok(false);
        }
        self.remove_residue()
    }

    /// How many nodes of the run exist, alive or dead.
    fn node_count(&self) -> Result<usize, TransportError> {
        let mut nodes = 0usize;
        iceoryx2::node::Node::<Ipc>::list(&self.config, |_| {
            nodes += 1;
            iceoryx2::prelude::CallbackProgression::Continue
        })
        .map_err(|e| TransportError::NodeList { reason: format!("{e:?}") })?;
        Ok(nodes)
    }

    /// Removes the run's node and service records under the user root (files of the
    /// run's prefix, the user's own): what a run whose nodes died while they were being
    /// made leaves there. Only for a run with no node left, and only records older than
    /// [`STALE_RECORD_AGE`]: a run that is starting this instant has records before its
    /// first node is listed, and removing them would cut its processes apart.
    fn remove_records(&self) {
        let old = |path: &std::path::Path| {
            path.symlink_metadata()
                .and_then(|m| m.modified())
                .ok()
                .and_then(|t| t.elapsed().ok())
                .is_some_and(|age| age >= STALE_RECORD_AGE)
        };
        for dir in root_record_dirs() {
            let Ok(entries) = std::fs::read_dir(&dir) else { continue };
            for entry in entries.flatten() {
                let (name, path) = (entry.file_name(), entry.path());
                if name.to_str().is_some_and(|n| n.starts_with(self.prefix.as_str())) && owned_file(&path) && old(&path)
                {
                    let _ = std::fs::remove_file(path);
                }
            }
        }
    }

    /// Whether any node of the run is alive (or in a state that cannot be told apart
    /// from alive). When none is, the dead ones are cleaned up (never while a live one
    /// exists: its coordinator must see its dead workers itself).
    fn has_live_node(&self) -> Result<bool, TransportError> {
        use iceoryx2::node::{Node, NodeState};
        use iceoryx2::prelude::CallbackProgression;
        let list_error = |e| TransportError::NodeList { reason: format!("{e:?}") };
        let mut live = false;
        Node::<Ipc>::list(&self.config, |node| {
            live |= !matches!(node, NodeState::Dead(_));
            CallbackProgression::Continue
        })
        .map_err(list_error)?;
        if live {
            return Ok(true);
        }
        Node::<Ipc>::list(&self.config, |node| {
            if let NodeState::Dead(view) = node
                && let Err(e) = view.blocking_remove_stale_resources(STALE_CLEANUP_TIMEOUT)
            {
                tracing::debug!(run = %self.id, error = ?e, "clean-up of a dead node failed");
            }
            CallbackProgression::Continue
        })
        .map_err(list_error)?;
        Ok(false)
    }

    /// Checks that `island` exists in this run.
    pub(crate) fn check_island(&self, island: u32) -> Result<(), TransportError> {
        if island < self.sizing.islands {
            Ok(())
        } else {
            Err(TransportError::IslandOutOfRange { island, islands: self.sizing.islands })
        }
    }
}

use counter::NodeCounter;

/// The type name iceoryx2 0.10 stores its node counter under (`State` of its
/// `GlobalManagementSegment`); the counter's file name carries its hash.
const ICEORYX2_NODE_COUNTER_TYPE: &str = "iceoryx2::node::global_management_segment::State";

mod counter {
    use iceoryx2::prelude::ZeroCopySend;

    /// The layout of iceoryx2's node counter (its `GlobalManagementSegment`'s state).
    #[derive(Debug, Default, ZeroCopySend)]
    #[repr(C)]
    pub(crate) struct NodeCounter {
        node_counter: iceoryx2_bb_concurrency::atomic::AtomicU32,
    }
}

/// How old a record under the user root must be before the stale-run sweep may remove
/// it (a starting run's are younger: it lists no node for an instant).
const STALE_RECORD_AGE: core::time::Duration = core::time::Duration::from_secs(60);

/// How long cleaning one dead node of a stale run may wait for another process
/// cleaning it at the same time.
const STALE_CLEANUP_TIMEOUT: core::time::Duration = core::time::Duration::from_millis(100);

/// The longest path iceoryx2 accepts.
const MAX_PATH: usize = 255;

/// The longest file name iceoryx2 makes under the root after a run's prefix: the node
/// counter's (`<40 hex digits of a type hash>_node.<version>.global_mgmt`), with room.
const LONGEST_NAME_AFTER_PREFIX: usize = 72;

/// Where iceoryx2 keeps its shared memory on this system.
const SHM_DIR: &str = "/dev/shm";

/// Whether `path` is a regular file of the calling user (a link is judged by its own
/// owner, never followed).
fn owned_file(path: &std::path::Path) -> bool {
    use std::os::unix::fs::MetadataExt;
    // SAFETY: geteuid(2) cannot fail and has no memory-safety requirements.
    #[allow(unsafe_code)]
    let me = unsafe { libc::geteuid() };
    path.symlink_metadata().is_ok_and(|m| m.uid() == me && m.file_type().is_file())
}

/// The run (id, prefix mark) a file name `sky_<run id>_<8 hex digits>_…` belongs to.
fn run_of(name: &str) -> Option<(String, String)> {
    let rest = name.strip_prefix("sky_")?;
    let (id, rest) = rest.split_once('_')?;
    let (mark, _) = rest.split_once('_')?;
    let is_mark = mark.len() == 8 && mark.bytes().all(|b| b.is_ascii_hexdigit());
    (is_mark && RunId::new(id).is_ok()).then(|| (id.to_owned(), mark.to_owned()))
}

/// The folders under the user root where iceoryx2 keeps a run's node and service
/// records (files named with the run's prefix).
fn root_record_dirs() -> Vec<std::path::PathBuf> {
    user_root().map(|root| vec![root.join("nodes"), root.join("services")]).unwrap_or_default()
}

/// Removes what other runs of skyisles left behind: a killed run (`kill -9`, a crash, a
/// run stopped while hundreds of workers were still starting) leaves its node counter
/// and the files of its dead nodes in shared memory, and node and service records under
/// the user root; generated run ids are not reused, so nobody else would remove them.
///
/// Only runs whose every file under [`SHM_DIR`] and the user root carries skyisles's
/// prefix (`sky_<run id>_`) and belongs to the calling user are considered, and of those
/// only runs without a live node: their dead nodes are cleaned up, then the node
/// counter and the remaining records are removed. `keep` (the caller's own run) is left
/// alone. Returns the runs cleaned; problems are logged at debug level and skipped,
/// never fatal.
pub fn remove_stale_runs(keep: &RunId) -> Vec<RunId> {
    use std::collections::BTreeMap;

    // (Run id, prefix mark) → every file is ours. (Not only runs with a node counter: a
    // run starting while another process sweeps may lose its counter, and its files
    // must still go once it is over.)
    let mut runs: BTreeMap<(String, String), bool> = BTreeMap::new();
    let dirs: Vec<std::path::PathBuf> =
        std::iter::once(std::path::PathBuf::from(SHM_DIR)).chain(root_record_dirs()).collect();
    for dir in &dirs {
        let Ok(entries) = std::fs::read_dir(dir) else { continue };
        for entry in entries.flatten() {
            let name = entry.file_name();
            let Some(run) = name.to_str().and_then(run_of) else { continue };
            if run.0 == keep.as_str() {
                continue;
            }
            let ours = owned_file(&entry.path());
            *runs.entry(run).or_insert(true) &= ours;
        }
    }
    let mut cleaned = Vec::new();
    for ((id, mark), ours) in runs {
        if !ours {
            continue;
        }
        let Ok(run_id) = RunId::new(&id) else { continue };
        let space = match Sizing::new(1, 1)
            .and_then(|sizing| RunSpace::with_prefix(run_id.clone(), RunSecret([0; 16]), mark, sizing))
        {
            Ok(space) => space,
            Err(_) => continue,
        };
        match space.has_live_node() {
            Ok(false) => {}
            Ok(true) => continue,
            Err(e) => {
                tracing::debug!(run = %id, "cannot list the nodes of a stale run: {e}");
                continue;
            }
        }
        // Its dead nodes are cleaned up (their services went with them); the node
        // counter, if any, and the records no node holds any more are the rest.
        match space.remove_residue() {
            Err(e) => tracing::debug!(run = %id, "removing the shared memory of a stale run: {e}"),
            Ok(_) if space.node_count().is_ok_and(|n| n == 0) => {
                space.remove_records();
                tracing::debug!(run = %id, "what a stale run left behind removed");
                cleaned.push(run_id);
            }
            Ok(_) => tracing::debug!(run = %id, "nodes of a stale run remain; left for later"),
        }
    }
    cleaned
}

/// Names of a run's services; the prefix, not the name, separates runs.
pub(crate) mod names {
    use super::*;

    fn service(name: &str) -> Result<ServiceName, TransportError> {
        ServiceName::new(name).map_err(|e| TransportError::Service {
            service: name.to_owned(),
            reason: format!("invalid service name: {e:?}"),
        })
    }

    /// Elites emigrating from `island`.
    pub(crate) fn migrants(island: u32) -> Result<ServiceName, TransportError> {
        service(&format!("skyisles/migrants/{island}"))
    }

    /// Workers' progress reports to the coordinator.
    pub(crate) fn progress() -> Result<ServiceName, TransportError> {
        service("skyisles/progress")
    }

    /// The coordinator's control state.
    pub(crate) fn control() -> Result<ServiceName, TransportError> {
        service("skyisles/control")
    }

    /// Wake-ups for the process of `role`.
    pub(crate) fn wake(role: Role) -> Result<ServiceName, TransportError> {
        service(&format!("skyisles/wake/{}", role.node_name()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn run_ids_are_checked() {
        assert!(RunId::new("20250101-abc").is_ok());
        assert!(RunId::new("").is_err());
        assert!(RunId::new("a_b").is_err());
        assert!(RunId::new("a/b").is_err());
        assert!(RunId::new("..").is_err());
        assert!(RunId::new(&"x".repeat(41)).is_err());
        assert!(RunId::new(&"x".repeat(40)).is_ok());
    }

    #[test]
    fn tags_and_prefixes_follow_the_id_and_the_secret() {
        let sizing = Sizing::new(2, 1).unwrap();
        let space = |id: &str, s: u8| RunSpace::new(RunId::new(id).unwrap(), &RunSecret::from_bytes([s; 16]), sizing);
        let a = space("run-a", 1).unwrap();
        assert_eq!(a.tag(), space("run-a", 1).unwrap().tag());
        assert_eq!(a.prefix, space("run-a", 1).unwrap().prefix);
        for other in [space("run-b", 1).unwrap(), space("run-a", 2).unwrap()] {
            assert_ne!(a.tag(), other.tag());
            assert_ne!(a.prefix, other.prefix);
        }
        assert!(a.prefix.starts_with("sky_run-a_") && a.prefix.len() == "sky_run-a_".len() + 9, "{}", a.prefix);
        let mut bound = space("run-a", 1).unwrap();
        bound.bind(b"plan digest");
        assert_eq!(bound.prefix, a.prefix, "a binding changes the tag only");
        assert_ne!(bound.tag(), a.tag());
    }

    #[test]
    fn a_secret_reads_back_from_its_hex_form_and_never_prints() {
        let secret = RunSecret::generate().unwrap();
        let hex = String::from(secret);
        assert_eq!(hex.len(), 32);
        assert_eq!(RunSecret::try_from(hex.clone()).unwrap(), secret);
        assert_ne!(RunSecret::generate().unwrap(), secret);
        assert!(!format!("{secret:?}").contains(&hex[..8]));
        for bad in ["", "00", &"g".repeat(32), &"0".repeat(33)] {
            assert!(RunSecret::try_from(bad.to_string()).is_err(), "{bad:?}");
        }
    }

    /// The node counter of a run is the user's alone, whoever makes it first: what
    /// iceoryx2 alone would make is writable by every user of the host.
    #[test]
    fn the_node_counter_is_private() {
        use std::os::unix::fs::PermissionsExt;
        let id = RunId::new(&format!("counter-{}", std::process::id())).unwrap();
        let space = RunSpace::new(id, &RunSecret::generate().unwrap(), Sizing::new(1, 1).unwrap()).unwrap();
        let endpoint = crate::endpoint::Endpoint::open(&space, Role::Observer).unwrap();
        let counters: Vec<_> = std::fs::read_dir(SHM_DIR)
            .unwrap()
            .flatten()
            .filter(|e| {
                let n = e.file_name().to_string_lossy().into_owned();
                n.starts_with(&space.prefix) && n.ends_with(".global_mgmt")
            })
            .collect();
        assert_eq!(counters.len(), 1, "the run's one node counter");
        let mode = counters[0].metadata().unwrap().permissions().mode() & 0o777;
        assert_eq!(mode, 0o600, "{mode:o}");
        drop(endpoint);
        assert!(space.remove_residue().unwrap(), "removed once the node is gone");
    }

    #[test]
    fn the_user_root_is_private() {
        use std::os::unix::fs::PermissionsExt;
        let root = user_root().unwrap();
        let mode = root.metadata().unwrap().permissions().mode();
        assert_eq!(mode & 0o077, 0, "{mode:o}");
    }

    #[test]
    fn sizing_is_checked() {
        assert!(Sizing::new(0, 1).is_err());
        assert!(Sizing::new(MAX_ISLANDS + 1, 1).is_err());
        assert!(Sizing::new(4, 0).is_err());
        let s = Sizing::new(4, 2).unwrap();
        assert_eq!(s.migrant_buffer(), 2 * (EPOCH_WINDOW as usize + 2));
    }

    #[test]
    fn roles_round_trip_through_node_names() {
        for role in [Role::Coordinator, Role::Worker(0), Role::Worker(17), Role::Observer] {
            assert_eq!(Role::from_node_name(&role.node_name()), Some(role));
        }
        assert_eq!(Role::from_node_name("worker-x"), None);
        assert_eq!(Role::from_node_name("iox2"), None);
    }
}
