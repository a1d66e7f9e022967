//! The two threads of every bridge: local samples out to zenoh, remote samples in.
//! iceoryx2 ports stay on the thread that made them, so each thread opens its own
//! node; both start before the host's workers do.

use std::collections::{HashMap, HashSet};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError, SyncSender};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use skyisles_transport::{Endpoint, Frame, FrameKind, Role, RunSpace, Signals, TapSide};
use zenoh::Wait;
use zenoh::qos::CongestionControl;

use crate::{BridgeError, CONTROL_RESEND, Keys, Seal};

/// How long a pump sleeps at most before it looks at its stop flag.
const TURN: Duration = Duration::from_millis(50);
/// Reports of one island held back until its liveliness token is seen.
const HELD_PER_ISLAND: usize = 16;
/// How long a remote host waits for the coordinator's subscriptions before its workers start.
const MATCH_WAIT: Duration = Duration::from_secs(5);

/// Frames waiting for the inlet, from zenoh's callbacks.
pub(crate) const INBOX: usize = 4096;

/// What both pumps share.
pub(crate) struct Pumps {
    pub stop: Arc<AtomicBool>,
    pub threads: Vec<JoinHandle<()>>,
}

impl Pumps {
    pub fn stop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}

/// Starts the outlet and the inlet of `side` and waits until both have their ports.
#[allow(clippy::too_many_arguments)]
pub(crate) fn start(
    space: &RunSpace,
    side: TapSide,
    inlet_role: Role,
    genome_len: usize,
    session: zenoh::Session,
    keys: Keys,
    seal: Seal,
    inbox: Receiver<Frame>,
    gate: Option<Arc<Mutex<HashSet<u32>>>>,
) -> Result<Pumps, BridgeError> {
    let stop = Arc::new(AtomicBool::new(false));
    let (ready_tx, ready_rx) = std::sync::mpsc::channel::<Result<(), String>>();
    let mut threads = Vec::new();
    let outlet = {
        let (space, side, stop, ready) = (space.clone(), side.clone(), stop.clone(), ready_tx.clone());
        std::thread::Builder::new().name("bridge-out".into()).spawn(move || {
            if let Err(e) = outlet_loop(&space, &side, &session, &keys, &seal, &stop, &ready) {
                let _ = ready.send(Err(e.to_string()));
                tracing::error!("bridge outlet: {e}");
            }
        })
    };
    threads.push(outlet.map_err(|e| BridgeError::Zenoh(format!("a bridge thread: {e}")))?);
    let inlet = {
        let (space, stop, ready) = (space.clone(), stop.clone(), ready_tx);
        std::thread::Builder::new().name("bridge-in".into()).spawn(move || {
            if let Err(e) = inlet_loop(&space, &side, inlet_role, genome_len, &inbox, gate.as_deref(), &stop, &ready) {
                let _ = ready.send(Err(e.to_string()));
                tracing::error!("bridge inlet: {e}");
            }
        })
    };
    threads.push(inlet.map_err(|e| BridgeError::Zenoh(format!("a bridge thread: {e}")))?);
    let mut pumps = Pumps { stop, threads };
    for _ in 0..2 {
        match ready_rx.recv() {
            Ok(Ok(())) => {}
            Ok(Err(e)) => {
                pumps.stop();
                return Err(BridgeError::Zenoh(e));
            }
            Err(_) => {
                pumps.stop();
                return Err(BridgeError::Zenoh("a bridge thread ended while starting".into()));
            }
        }
    }
    Ok(pumps)
}

fn outlet_loop(
    space: &RunSpace,
    side: &TapSide,
    session: &zenoh::Session,
    keys: &Keys,
    seal: &Seal,
    stop: &AtomicBool,
    ready: &std::sync::mpsc::Sender<Result<(), String>>,
) -> Result<(), BridgeError> {
    let endpoint = Endpoint::open_with(space, Role::Observer, Signals::LeftToCaller)?;
    let mut outlet = endpoint.outlet(side)?;
    let mut publishers = HashMap::new();
    let kinds: Vec<FrameKind> = match side {
        TapSide::Coordinator { local } => {
            local.iter().map(|&i| FrameKind::Migrant(i)).chain([FrameKind::Control]).collect()
        }
        TapSide::Remote { local } => {
            local.iter().map(|&i| FrameKind::Migrant(i)).chain([FrameKind::Progress]).collect()
        }
    };
    for kind in kinds {
        let key = keys.data(kind);
        let publisher = session
            .declare_publisher(key.clone())
            .congestion_control(CongestionControl::Block)
            .wait()
            .map_err(crate::zenoh_error)?;
        publishers.insert(kind, (key, publisher, crate::seal::Stream::new()?));
    }
    if let TapSide::Remote { .. } = side {
        // The coordinator's host subscribes to every data key: once it matches the
        // progress key, the first reports and migrants from here reach it.
        let (_, progress, _) = &publishers[&FrameKind::Progress];
        let until = Instant::now() + MATCH_WAIT;
        while !progress.matching_status().wait().map(|m| m.matching()).unwrap_or(false) && Instant::now() < until {
            std::thread::sleep(Duration::from_millis(10));
        }
    }
    let _ = ready.send(Ok(()));
    let mut frames = Vec::new();
    let mut last_resend = Instant::now();
    let resend = matches!(side, TapSide::Coordinator { .. });
    while !stop.load(Ordering::Relaxed) {
        outlet.drain(&mut frames)?;
        if resend && last_resend.elapsed() >= CONTROL_RESEND {
            last_resend = Instant::now();
            if frames.iter().all(|f| f.kind != FrameKind::Control) {
                frames.extend(outlet.last_control());
            }
        }
        for frame in frames.drain(..) {
            let Some((key, publisher, stream)) = publishers.get_mut(&frame.kind) else { continue };
            if let Err(e) = publisher.put(stream.seal(seal, key, &frame.bytes)).wait() {
                tracing::warn!("bridge: sending on {key}: {e}");
            }
        }
        outlet.wait(TURN)?;
    }
    // What the local workers sent last (final reports) still goes out.
    outlet.drain(&mut frames)?;
    for frame in frames.drain(..) {
        if let Some((key, publisher, stream)) = publishers.get_mut(&frame.kind) {
            let _ = publisher.put(stream.seal(seal, key, &frame.bytes)).wait();
        }
    }
    Ok(())
}

#[allow(clippy::too_many_arguments)]
fn inlet_loop(
    space: &RunSpace,
    side: &TapSide,
    role: Role,
    genome_len: usize,
    inbox: &Receiver<Frame>,
    gate: Option<&Mutex<HashSet<u32>>>,
    stop: &AtomicBool,
    ready: &std::sync::mpsc::Sender<Result<(), String>>,
) -> Result<(), BridgeError> {
    let endpoint = Endpoint::open_with(space, role, Signals::LeftToCaller)?;
    let mut inlet = endpoint.inlet(side, genome_len)?;
    let _ = ready.send(Ok(()));
    let mut held: HashMap<u32, Vec<Frame>> = HashMap::new();
    let deliver = |inlet: &mut skyisles_transport::Inlet, frame: &Frame| {
        if let Err(e) = inlet.deliver(frame) {
            tracing::debug!("bridge: a remote frame not delivered: {e}");
        }
    };
    while !stop.load(Ordering::Relaxed) {
        inlet.update_connections()?;
        let frame = match inbox.recv_timeout(TURN) {
            Ok(frame) => Some(frame),
            Err(RecvTimeoutError::Timeout) => None,
            Err(RecvTimeoutError::Disconnected) => break,
        };
        // Reports of an island whose token is not seen yet wait: the token is declared
        // after its host's subscriptions, so from then on this host's migrants and
        // control state reach it.
        let is_open = |island: u32| gate.is_none_or(|g| g.lock().is_ok_and(|open| open.contains(&island)));
        if !held.is_empty() {
            held.retain(|&island, frames| {
                if !is_open(island) {
                    return true;
                }
                for f in frames.drain(..) {
                    deliver(&mut inlet, &f);
                }
                false
            });
        }
        let Some(frame) = frame else { continue };
        match (frame.kind, frame.island()) {
            (FrameKind::Progress, Some(island)) if !is_open(island) => {
                let q = held.entry(island).or_default();
                if q.len() == HELD_PER_ISLAND {
                    q.remove(0);
                }
                q.push(frame);
            }
            _ => deliver(&mut inlet, &frame),
        }
    }
    Ok(())
}

/// The callback of a host's data subscriber: opens the seal, keeps what `accept`
/// takes, counts and logs the rest.
pub(crate) fn data_callback(
    keys: Keys,
    seal: Seal,
    accept: impl Fn(FrameKind) -> bool + Send + Sync + 'static,
    inbox: SyncSender<Frame>,
    refused: Arc<std::sync::atomic::AtomicU64>,
) -> impl Fn(zenoh::sample::Sample) + Send + Sync + 'static {
    let inbox = Mutex::new(inbox);
    let replays = Mutex::new(crate::seal::Replays::default());
    move |sample| {
        let key = sample.key_expr().as_str();
        let Some(kind) = keys.kind_of(key) else { return };
        if !accept(kind) {
            return;
        }
        let bytes = sample.payload().to_bytes();
        let opened = match replays.lock() {
            Ok(mut replays) => replays.open(&seal, key, &bytes),
            Err(_) => return,
        };
        let body = match opened {
            Ok(body) => body,
            Err(why) => {
                let n = refused.fetch_add(1, Ordering::Relaxed) + 1;
                if n == 1 || n % 1000 == 0 {
                    let what = match why {
                        crate::seal::Dropped::NotSealed => "not sealed with the run's token",
                        crate::seal::Dropped::Replayed => "replayed or out of order",
                    };
                    tracing::warn!(refused = n, "bridge: dropped a sample on {key}: {what}");
                }
                return;
            }
        };
        let frame = Frame { kind, bytes: body.to_vec() };
        if let Ok(inbox) = inbox.lock()
            && inbox.try_send(frame).is_err()
        {
            tracing::debug!("bridge: inbox full; a remote sample dropped");
        }
    }
}
