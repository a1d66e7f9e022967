//! The coordinator's host.

use std::collections::{BTreeSet, HashSet};
use std::path::PathBuf;
use std::sync::atomic::AtomicU64;
use std::sync::mpsc::{Receiver, Sender};
use std::sync::{Arc, Mutex};

use skyisles_transport::{FrameKind, Role, RunSpace, TapSide};
use zenoh::Wait;
use zenoh::sample::{Locality, SampleKind};

use crate::keys::JOIN;
use crate::pump::{self, INBOX, Pumps};
use crate::session::off_runtime;
use crate::{
    BridgeError, JoinGrant, JoinRequest, Keys, MAX_UPLOAD_FILE, Seal, Token, UPLOADED_FILES, Upload, ZenohOptions,
    decode, encode, zenoh_error,
};

/// What the coordinator hears from its hub.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum HubEvent {
    /// A host was granted `islands`.
    Joined {
        /// Its islands.
        islands: Vec<u32>,
        /// Its host name, as it says.
        host: String,
    },
    /// A join request or upload without the run's token was refused.
    Refused {
        /// Why.
        reason: String,
    },
    /// Island `i`'s worker is up on its host (its liveliness token appeared).
    Up(u32),
    /// Island `i`'s worker or host went away (its liveliness token disappeared).
    Gone(u32),
    /// Island `i`'s files arrived and were written.
    Files(u32),
}

/// What a hub is started with.
pub struct HubSetup {
    /// How to reach the other hosts.
    pub options: ZenohOptions,
    /// The run's token.
    pub token: Token,
    /// The run's shared-memory space here.
    pub space: RunSpace,
    /// Islands whose workers run here.
    pub local: Vec<u32>,
    /// Islands run by other hosts.
    pub remote: Vec<u32>,
    /// Genes per genome.
    pub genome_len: usize,
    /// The worker plan, as JSON.
    pub plan_json: Vec<u8>,
    /// Where island `i`'s uploaded files go: `<files_dir>/island-<i>/`.
    pub files_dir: PathBuf,
    /// Called from the bridge's threads after each event is queued for
    /// [`Hub::events`]: the coordinator's wake-up, so that it never polls the hub.
    pub on_event: Arc<dyn Fn() + Send + Sync>,
}

impl std::fmt::Debug for HubSetup {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("HubSetup")
            .field("options", &self.options)
            .field("token", &self.token)
            .field("space", &self.space)
            .field("local", &self.local)
            .field("remote", &self.remote)
            .field("genome_len", &self.genome_len)
            .field("plan_json", &self.plan_json.len())
            .field("files_dir", &self.files_dir)
            .finish_non_exhaustive()
    }
}

/// Where the bridge's callbacks put their events: the queue [`Hub::events`] drains,
/// and the wake-up of whoever waits on it.
#[derive(Clone)]
struct EventSink {
    queue: Sender<HubEvent>,
    wake: Arc<dyn Fn() + Send + Sync>,
}

impl EventSink {
    fn send(&self, event: HubEvent) {
        if self.queue.send(event).is_ok() {
            (self.wake)();
        }
    }
}

/// The coordinator host's bridge. Drop it (or [`Hub::close`]) after the run's last
/// remote files arrived; it goes before the run's shared memory is removed.
pub struct Hub {
    pumps: Option<Pumps>,
    zenoh: Option<HubZenoh>,
    events: Receiver<HubEvent>,
    refused: Arc<AtomicU64>,
    unassigned: Arc<Mutex<Vec<u32>>>,
}

struct HubZenoh {
    session: zenoh::Session,
    _data: zenoh::pubsub::Subscriber<()>,
    _alive: zenoh::pubsub::Subscriber<()>,
    _join: zenoh::query::Queryable<()>,
    _files: zenoh::query::Queryable<()>,
    _token: zenoh::liveliness::LivelinessToken,
}

impl HubZenoh {
    /// Undeclares everything and closes the session, off the caller's runtime.
    fn close(self) {
        off_runtime(move || {
            let session = self.session.clone();
            drop(self);
            let _ = session.close().wait();
        });
    }
}

impl std::fmt::Debug for Hub {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Hub").finish_non_exhaustive()
    }
}

impl Hub {
    /// Opens the session, declares the run's keys and starts the pumps; returns once
    /// the local taps exist (start the local workers after this).
    pub fn start(setup: HubSetup) -> Result<Self, BridgeError> {
        let keys = Keys::new(setup.space.id().as_str());
        let seal = Seal::new(&setup.token);
        let session = setup.options.open()?;
        let (queue, events) = std::sync::mpsc::channel();
        let events_tx = EventSink { queue, wake: Arc::clone(&setup.on_event) };
        let refused = Arc::new(AtomicU64::new(0));
        let alive = Arc::new(Mutex::new(HashSet::new()));
        let (inbox_tx, inbox) = std::sync::mpsc::sync_channel(INBOX);
        let remote: Arc<BTreeSet<u32>> = Arc::new(setup.remote.iter().copied().collect());
        let unassigned = Arc::new(Mutex::new(setup.remote.clone()));
        let declared = off_runtime(|| {
            let shared = Shared { remote: &remote, unassigned: &unassigned, alive: &alive, events: &events_tx };
            declare(&session, &keys, &seal, &setup, shared, inbox_tx, &refused)
        });
        let zenoh = match declared {
            Ok(z) => z,
            Err(e) => {
                off_runtime(move || drop(session.close().wait()));
                return Err(e);
            }
        };
        let pumps = pump::start(
            &setup.space,
            TapSide::Coordinator { local: setup.local.clone() },
            Role::Observer,
            setup.genome_len,
            zenoh.session.clone(),
            keys,
            seal,
            inbox,
            Some(alive),
        );
        let pumps = match pumps {
            Ok(p) => p,
            Err(e) => {
                zenoh.close();
                return Err(e);
            }
        };
        Ok(Self { pumps: Some(pumps), zenoh: Some(zenoh), events, refused, unassigned })
    }

    /// The events since the last call.
    pub fn events(&self) -> Vec<HubEvent> {
        self.events.try_iter().collect()
    }

    /// Data samples dropped so far because they were not sealed with the run's token.
    pub fn refused(&self) -> u64 {
        self.refused.load(std::sync::atomic::Ordering::Relaxed)
    }

    /// No host is granted `island` from now on (it was lost before any host joined
    /// with it).
    pub fn retire(&self, island: u32) {
        if let Ok(mut pool) = self.unassigned.lock() {
            pool.retain(|&i| i != island);
        }
    }

    /// Stops the pumps (after a last drain of the local services) and closes the session.
    pub fn close(self) {
        drop(self);
    }
}

impl Drop for Hub {
    fn drop(&mut self) {
        if let Some(mut p) = self.pumps.take() {
            p.stop();
        }
        if let Some(z) = self.zenoh.take() {
            z.close();
        }
    }
}

/// What the hub's callbacks share with it.
struct Shared<'a> {
    remote: &'a Arc<BTreeSet<u32>>,
    unassigned: &'a Arc<Mutex<Vec<u32>>>,
    alive: &'a Arc<Mutex<HashSet<u32>>>,
    events: &'a EventSink,
}

fn declare(
    session: &zenoh::Session,
    keys: &Keys,
    seal: &Seal,
    setup: &HubSetup,
    shared: Shared<'_>,
    inbox: std::sync::mpsc::SyncSender<Frame>,
    refused: &Arc<AtomicU64>,
) -> Result<HubZenoh, BridgeError> {
    let Shared { remote, unassigned, alive, events } = shared;
    let accept = {
        let remote = remote.clone();
        move |kind| match kind {
            FrameKind::Migrant(i) => remote.contains(&i),
            FrameKind::Progress => true,
            FrameKind::Control => false,
        }
    };
    let data = session
        .declare_subscriber(keys.all_data())
        .allowed_origin(Locality::Remote)
        .callback(pump::data_callback(keys.clone(), seal.clone(), accept, inbox, refused.clone()))
        .wait()
        .map_err(zenoh_error)?;
    let alive_sub = {
        let (keys, remote, alive, events) = (keys.clone(), remote.clone(), alive.clone(), Mutex::new(events.clone()));
        let seal = seal.clone();
        session
            .liveliness()
            .declare_subscriber(keys.islands_alive())
            .history(true)
            .callback(move |sample| {
                // A token without the run's proof is a forgery: it counts for nothing.
                let Some(island) = seal.proven(sample.key_expr().as_str()).and_then(|k| keys.island_of(k)) else {
                    return;
                };
                if !remote.contains(&island) {
                    return;
                }
                let Ok(events) = events.lock().map(|e| e.clone()) else { return };
                match sample.kind() {
                    SampleKind::Put => {
                        if let Ok(mut a) = alive.lock() {
                            a.insert(island);
                        }
                        events.send(HubEvent::Up(island));
                    }
                    // zenoh keeps a key alive while anyone holds a token of it: one who
                    // saw the key and declared it too cannot end it for its owner.
                    SampleKind::Delete => {
                        if let Ok(mut a) = alive.lock() {
                            a.remove(&island);
                        }
                        events.send(HubEvent::Gone(island));
                    }
                }
            })
            .wait()
            .map_err(zenoh_error)?
    };
    let join = {
        let unassigned = unassigned.clone();
        let grant_base = (setup.space.id().as_str().to_owned(), setup.plan_json.clone());
        let (seal, events) = (seal.clone(), Mutex::new(events.clone()));
        session
            .declare_queryable(JOIN)
            .callback(move |query| {
                let send = |event| {
                    if let Ok(e) = events.lock() {
                        e.send(event);
                    }
                };
                let payload = query.payload().map(|p| p.to_bytes().into_owned()).unwrap_or_default();
                let Some(body) = seal.open(JOIN, &payload) else {
                    tracing::warn!("refused a join request: it is not sealed with this run's token");
                    send(HubEvent::Refused { reason: "a join request with another token".into() });
                    let _ = query.reply_err("refused: the token is not this run's").wait();
                    return;
                };
                if let Some(reason) = crate::version_mismatch(body) {
                    tracing::warn!("refused a join request: {reason}");
                    send(HubEvent::Refused { reason: reason.clone() });
                    let _ = query.reply_err(format!("refused: {reason}")).wait();
                    return;
                }
                let request: JoinRequest = match decode(body, 1 << 16) {
                    Ok(r) => r,
                    Err(e) => {
                        let _ = query.reply_err(format!("refused: unreadable request ({e})")).wait();
                        return;
                    }
                };
                let islands = {
                    let Ok(mut pool) = unassigned.lock() else { return };
                    let n = if request.islands == 0 { pool.len() } else { (request.islands as usize).min(pool.len()) };
                    pool.drain(..n).collect::<Vec<u32>>()
                };
                if islands.is_empty() {
                    tracing::warn!(host = %request.host, "a join request, but no remote island is left to join");
                    let _ = query.reply_err("refused: no remote island of the run is left to join").wait();
                    return;
                }
                tracing::debug!(host = %request.host, zid = %request.zid, ?islands, "a host joined");
                let grant = JoinGrant { run_id: grant_base.0.clone(), plan_json: grant_base.1.clone(), islands };
                send(HubEvent::Joined { islands: grant.islands.clone(), host: request.host.clone() });
                let _ = query.reply(JOIN, seal.seal(JOIN, &encode(&grant))).wait();
            })
            .wait()
            .map_err(zenoh_error)?
    };
    let files = {
        let key = keys.files();
        let (seal, events, remote, dir) =
            (seal.clone(), Mutex::new(events.clone()), remote.clone(), setup.files_dir.clone());
        session
            .declare_queryable(key.clone())
            .callback(move |query| {
                let payload = query.payload().map(|p| p.to_bytes().into_owned()).unwrap_or_default();
                let Some(body) = seal.open(&key, &payload) else {
                    tracing::warn!("refused an upload: it is not sealed with this run's token");
                    let _ = query.reply_err("refused: the token is not this run's").wait();
                    return;
                };
                let result = decode::<Upload>(body, 3 * MAX_UPLOAD_FILE + (1 << 16))
                    .and_then(|upload| store(&dir, &remote, &upload).map(|()| upload.island));
                match result {
                    Ok(island) => {
                        if let Ok(e) = events.lock() {
                            e.send(HubEvent::Files(island));
                        }
                        let _ = query.reply(key.as_str(), seal.seal(&key, b"stored")).wait();
                    }
                    Err(e) => {
                        tracing::warn!("an upload refused: {e}");
                        let _ = query.reply_err(format!("refused: {e}")).wait();
                    }
                }
            })
            .wait()
            .map_err(zenoh_error)?
    };
    let token =
        session.liveliness().declare_token(seal.prove(&keys.coordinator_alive())).wait().map_err(zenoh_error)?;
    Ok(HubZenoh { session: session.clone(), _data: data, _alive: alive_sub, _join: join, _files: files, _token: token })
}

use skyisles_transport::Frame;

/// Writes an island's uploaded files: only the names of [`UPLOADED_FILES`], only for
/// remote islands, each written atomically.
fn store(dir: &std::path::Path, remote: &BTreeSet<u32>, upload: &Upload) -> Result<(), String> {
    if !remote.contains(&upload.island) {
        return Err(format!("island {} is not run by another host", upload.island));
    }
    let island_dir = dir.join(format!("island-{}", upload.island));
    for (name, bytes) in &upload.files {
        if !UPLOADED_FILES.contains(&name.as_str()) {
            return Err(format!("{name:?} is not a file an island uploads"));
        }
        if bytes.len() > MAX_UPLOAD_FILE {
            return Err(format!("{name}: {} bytes; at most {MAX_UPLOAD_FILE}", bytes.len()));
        }
    }
    std::fs::create_dir_all(&island_dir).map_err(|e| format!("{}: {e}", island_dir.display()))?;
    for (name, bytes) in &upload.files {
        skyisles_output::write_atomic(&island_dir.join(name), bytes).map_err(|e| e.to_string())?;
    }
    Ok(())
}
