//! A host that joins a run.

use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use skyisles_transport::{FrameKind, Role, RunSpace, TapSide};
use zenoh::Wait;
use zenoh::sample::{Locality, SampleKind};

use crate::keys::JOIN;
use crate::pump::{self, INBOX, Pumps};
use crate::session::off_runtime;
use crate::{
    BridgeError, JoinGrant, JoinRequest, Keys, Seal, Token, Upload, ZenohOptions, decode, encode, zenoh_error,
};

/// What the coordinator granted.
#[derive(Debug, Clone)]
pub struct Grant {
    /// The run id.
    pub run_id: String,
    /// The worker plan (JSON), to be checked like any plan file.
    pub plan_json: Vec<u8>,
    /// The islands this host runs.
    pub islands: Vec<u32>,
}

/// A joining host's bridge.
pub struct Spoke {
    session: zenoh::Session,
    seal: Seal,
    keys: Option<Keys>,
    pumps: Option<Pumps>,
    data: Option<zenoh::pubsub::Subscriber<()>>,
    coordinator: Option<zenoh::pubsub::Subscriber<()>>,
    tokens: Mutex<HashMap<u32, zenoh::liveliness::LivelinessToken>>,
    coordinator_seen: Arc<AtomicBool>,
    /// Since when the coordinator's token has been gone (a Delete not yet followed by a
    /// Put).
    coordinator_absent: Arc<Mutex<Option<Instant>>>,
    refused: Arc<AtomicU64>,
}

/// How long the coordinator's token must stay gone before its host counts as gone: a
/// link zenoh re-establishes at once (a Delete, then a Put) does not end the islands.
pub const COORDINATOR_GRACE: Duration = Duration::from_secs(2);

impl std::fmt::Debug for Spoke {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Spoke").finish_non_exhaustive()
    }
}

/// How long one join request waits for answers.
const ASK_EVERY: Duration = Duration::from_secs(2);

impl Spoke {
    /// Connects and asks for islands (`islands` 0: as many as are left) until a
    /// coordinator answers or `wait` passes. A refusal (another run's token, no
    /// island left) is an error that says so.
    pub fn connect(
        options: &ZenohOptions,
        token: &Token,
        islands: u32,
        host: String,
        wait: Duration,
    ) -> Result<(Self, Grant), BridgeError> {
        let session = options.open()?;
        let seal = Seal::new(token);
        let request = JoinRequest { version: crate::VERSION.to_owned(), zid: session.zid().to_string(), islands, host };
        let asked = off_runtime(|| ask(&session, &seal, &request, wait));
        let grant = match asked {
            Ok(g) => g,
            Err(e) => {
                off_runtime(move || drop(session.close().wait()));
                return Err(e);
            }
        };
        let spoke = Self {
            session,
            seal,
            keys: None,
            pumps: None,
            data: None,
            coordinator: None,
            tokens: Mutex::new(HashMap::new()),
            coordinator_seen: Arc::new(AtomicBool::new(false)),
            coordinator_absent: Arc::new(Mutex::new(None)),
            refused: Arc::new(AtomicU64::new(0)),
        };
        Ok((spoke, grant))
    }

    /// Starts the taps of this host's islands `local` in `space` (the granted plan's),
    /// then declares each island's liveliness token. Start the workers after this.
    pub fn attach(&mut self, space: &RunSpace, local: &[u32], genome_len: usize) -> Result<(), BridgeError> {
        let keys = Keys::new(space.id().as_str());
        let (inbox_tx, inbox) = std::sync::mpsc::sync_channel(INBOX);
        let accept = {
            let local = local.to_vec();
            move |kind| match kind {
                FrameKind::Migrant(i) => !local.contains(&i),
                FrameKind::Control => true,
                FrameKind::Progress => false,
            }
        };
        let (session, seal, refused) = (self.session.clone(), self.seal.clone(), self.refused.clone());
        let (seen, absent) = (self.coordinator_seen.clone(), self.coordinator_absent.clone());
        let proof = self.seal.clone();
        let declared = off_runtime(|| -> Result<_, BridgeError> {
            let data = session
                .declare_subscriber(keys.all_data())
                .allowed_origin(Locality::Remote)
                .callback(pump::data_callback(keys.clone(), seal.clone(), accept, inbox_tx, refused))
                .wait()
                .map_err(zenoh_error)?;
            let coordinator = session
                .liveliness()
                .declare_subscriber(keys.coordinator_alive_any())
                .history(true)
                .callback(move |sample| {
                    // Only the run's own token (its key carries the proof) counts.
                    if proof.proven(sample.key_expr().as_str()).is_none() {
                        return;
                    }
                    let Ok(mut absent) = absent.lock() else { return };
                    match sample.kind() {
                        SampleKind::Put => {
                            seen.store(true, Ordering::Relaxed);
                            *absent = None;
                        }
                        SampleKind::Delete => {
                            absent.get_or_insert_with(Instant::now);
                        }
                    }
                })
                .wait()
                .map_err(zenoh_error)?;
            Ok((data, coordinator))
        })?;
        self.data = Some(declared.0);
        self.coordinator = Some(declared.1);
        let side = TapSide::Remote { local: local.to_vec() };
        // The inlet's node stands in for the coordinator on this host.
        let pumps = pump::start(
            space,
            side,
            Role::Coordinator,
            genome_len,
            self.session.clone(),
            keys.clone(),
            self.seal.clone(),
            inbox,
            None,
        )?;
        self.pumps = Some(pumps);
        let session = self.session.clone();
        let tokens = off_runtime(|| -> Result<Vec<_>, BridgeError> {
            local
                .iter()
                .map(|&i| {
                    let key = self.seal.prove(&keys.island_alive(i));
                    session.liveliness().declare_token(key).wait().map(|t| (i, t)).map_err(zenoh_error)
                })
                .collect()
        })?;
        if let Ok(mut held) = self.tokens.lock() {
            held.extend(tokens);
        }
        self.keys = Some(keys);
        Ok(())
    }

    /// Whether the coordinator's host went away: its token was deleted and has not come
    /// back for [`COORDINATOR_GRACE`].
    pub fn coordinator_gone(&self) -> bool {
        self.coordinator_absent.lock().is_ok_and(|a| a.is_some_and(|since| since.elapsed() >= COORDINATOR_GRACE))
    }

    /// Data samples dropped so far because they were not sealed with the run's token.
    pub fn refused(&self) -> u64 {
        self.refused.load(Ordering::Relaxed)
    }

    /// Island `island`'s worker is done here: its token goes.
    pub fn island_done(&self, island: u32) {
        let token = self.tokens.lock().ok().and_then(|mut t| t.remove(&island));
        if let Some(token) = token {
            off_runtime(move || drop(token.undeclare().wait()));
        }
    }

    /// Sends an island's files to the coordinator and waits (at most `timeout`) until
    /// it says they are stored.
    pub fn upload(&self, upload: &Upload, timeout: Duration) -> Result<(), BridgeError> {
        let Some(keys) = &self.keys else {
            return Err(BridgeError::Refused("not attached to a run".into()));
        };
        let key = keys.files();
        let sealed = self.seal.seal(&key, &encode(upload));
        off_runtime(|| {
            let replies =
                self.session.get(key.as_str()).payload(sealed).timeout(timeout).wait().map_err(zenoh_error)?;
            while let Ok(reply) = replies.recv() {
                match reply.result() {
                    Ok(sample) if self.seal.open(&key, &sample.payload().to_bytes()).is_some() => return Ok(()),
                    Ok(_) => {}
                    Err(e) => {
                        return Err(BridgeError::Refused(
                            String::from_utf8_lossy(&e.payload().to_bytes()).into_owned(),
                        ));
                    }
                }
            }
            Err(BridgeError::Refused(format!("the coordinator did not store island {}'s files", upload.island)))
        })
    }

    /// Stops the pumps (after a last drain) and closes the session.
    pub fn close(self) {
        drop(self);
    }
}

impl Drop for Spoke {
    fn drop(&mut self) {
        if let Some(mut p) = self.pumps.take() {
            p.stop();
        }
        let tokens: Vec<_> = self.tokens.lock().map(|mut t| t.drain().map(|(_, v)| v).collect()).unwrap_or_default();
        let (data, coordinator, session) = (self.data.take(), self.coordinator.take(), self.session.clone());
        off_runtime(move || {
            drop(tokens);
            drop(data);
            drop(coordinator);
            let _ = session.close().wait();
        });
    }
}

fn ask(session: &zenoh::Session, seal: &Seal, request: &JoinRequest, wait: Duration) -> Result<Grant, BridgeError> {
    let sealed = seal.seal(JOIN, &encode(request));
    let until = Instant::now() + wait;
    loop {
        let replies = session.get(JOIN).payload(sealed.clone()).timeout(ASK_EVERY).wait().map_err(zenoh_error)?;
        let mut refusal = None;
        while let Ok(reply) = replies.recv() {
            match reply.result() {
                Ok(sample) => {
                    let bytes = sample.payload().to_bytes();
                    let Some(body) = seal.open(JOIN, &bytes) else { continue };
                    let grant: JoinGrant = decode(body, 1 << 30).map_err(BridgeError::Refused)?;
                    return Ok(Grant { run_id: grant.run_id, plan_json: grant.plan_json, islands: grant.islands });
                }
                Err(e) => refusal = Some(String::from_utf8_lossy(&e.payload().to_bytes()).into_owned()),
            }
        }
        if let Some(reason) = refusal {
            return Err(BridgeError::Refused(format!("the coordinator {reason}")));
        }
        if Instant::now() >= until {
            return Err(BridgeError::NoAnswer(format!(
                "no coordinator answered within {:.0} s (is `skyisles run --listen …` running there, and reachable?)",
                wait.as_secs_f64()
            )));
        }
        std::thread::sleep(Duration::from_millis(200));
    }
}
