//! Taps: the run's services as portable frames, for a bridge that carries them to other
//! hosts ([`Outlet`]: local samples out; [`Inlet`]: remote samples in).
//!
//! A frame is one sample of one service with its header's fields written out in
//! little-endian order, then the payload's numbers: it does not depend on the struct
//! layout or the CPU of either host. A tap forwards what it is given and validates
//! only the frame's shape (kind, lengths, island); the receiving process validates
//! the content as it does for any local sample (run tag, island, genes in `[0, 1]`, …),
//! so a tap adds no trust.
//!
//! Which side taps what ([`TapSide`]):
//! - the coordinator's host exports its islands' migrants and the control state, and
//!   imports the remote islands' migrants and progress reports;
//! - a remote host exports its islands' migrants and progress reports, and imports
//!   the other islands' migrants and the control state. Its inlet's node stands in for
//!   the coordinator there ([`Role::Coordinator`]): the local workers' liveness check
//!   sees the coordinator as long as the inlet lives.

use core::time::Duration;

use iceoryx2::port::listener::Listener;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;

use crate::endpoint::{Endpoint, WakeReason, Waker};
use crate::error::TransportError;
use crate::services;
use crate::space::{Ipc, Role, names};
use crate::wire::{ControlMessage, ISLAND_WORDS, MigrantHeader, ProgressHeader};

/// Which service a frame belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum FrameKind {
    /// `migrants/<i>`: one migrant of source island `i`.
    Migrant(u32),
    /// `progress`: one report.
    Progress,
    /// `control`: the whole control state.
    Control,
}

/// One sample of one service, as portable bytes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Frame {
    /// The service.
    pub kind: FrameKind,
    /// Header fields (little-endian) and then the payload's `f64`s.
    pub bytes: Vec<u8>,
}

const MIGRANT_HEADER_BYTES: usize = 8 * 5 + 4 * 4 + 1;
const PROGRESS_HEADER_BYTES: usize = 8 * 12 + 4 * 2 + 2;
const CONTROL_BYTES: usize = 8 * 3 + 8 * 2 * ISLAND_WORDS + 1;

/// Writes little-endian fields into a byte vector.
struct Put(Vec<u8>);

impl Put {
    fn u64(&mut self, v: u64) -> &mut Self {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    fn f64(&mut self, v: f64) -> &mut Self {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    fn u32(&mut self, v: u32) -> &mut Self {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    fn u8(&mut self, v: u8) -> &mut Self {
        self.0.push(v);
        self
    }
    fn genes(&mut self, genes: &[f64]) {
        for g in genes {
            self.f64(*g);
        }
    }
}

/// Reads little-endian fields; the caller checked the length first.
struct Take<'a>(&'a [u8]);

impl Take<'_> {
    fn bytes<const N: usize>(&mut self) -> [u8; N] {
        let (head, rest) = self.0.split_at(N);
        self.0 = rest;
        head.try_into().unwrap_or([0; N])
    }
    fn u64(&mut self) -> u64 {
        u64::from_le_bytes(self.bytes())
    }
    fn f64(&mut self) -> f64 {
        f64::from_le_bytes(self.bytes())
    }
    fn u32(&mut self) -> u32 {
        u32::from_le_bytes(self.bytes())
    }
    fn u8(&mut self) -> u8 {
        self.bytes::<1>()[0]
    }
    fn genes(&mut self, out: &mut Vec<f64>) {
        out.clear();
        out.extend(self.0.chunks_exact(8).map(|c| f64::from_le_bytes(c.try_into().unwrap_or([0; 8]))));
        self.0 = &[];
    }
}

fn frame_error(reason: String) -> TransportError {
    TransportError::Frame { reason }
}

/// The payload length a frame with `header` bytes of header must have for `genome_len` genes.
fn check_len(what: &str, bytes: &[u8], header: usize, genome_len: usize) -> Result<(), TransportError> {
    let expected = header + 8 * genome_len;
    if bytes.len() != expected {
        return Err(frame_error(format!(
            "{what} frame of {} bytes; this run's are {expected} ({genome_len} genes)",
            bytes.len()
        )));
    }
    Ok(())
}

fn migrant_frame(h: &MigrantHeader, genes: &[f64]) -> Vec<u8> {
    let mut p = Put(Vec::with_capacity(MIGRANT_HEADER_BYTES + 8 * genes.len()));
    p.u64(h.run_tag).u64(h.generation).u64(h.epoch).f64(h.objective).f64(h.violation);
    p.u32(h.island).u32(h.genome_len).u32(h.batch_index).u32(h.batch_len).u8(h.feasible);
    p.genes(genes);
    p.0
}

fn migrant_unframe(bytes: &[u8], genes: &mut Vec<f64>) -> MigrantHeader {
    let mut t = Take(bytes);
    let h = MigrantHeader {
        run_tag: t.u64(),
        generation: t.u64(),
        epoch: t.u64(),
        objective: t.f64(),
        violation: t.f64(),
        island: t.u32(),
        genome_len: t.u32(),
        batch_index: t.u32(),
        batch_len: t.u32(),
        feasible: t.u8(),
        reserved: [0; 7],
    };
    t.genes(genes);
    h
}

fn progress_frame(h: &ProgressHeader, genes: &[f64]) -> Vec<u8> {
    let mut p = Put(Vec::with_capacity(PROGRESS_HEADER_BYTES + 8 * genes.len()));
    p.u64(h.run_tag).u64(h.seq).u64(h.generation).u64(h.epoch).u64(h.evaluations);
    p.u64(h.migrants_in).u64(h.migrants_out).u64(h.migrants_rejected);
    p.f64(h.best_objective).f64(h.best_violation).f64(h.mean_objective).f64(h.feasible_fraction);
    p.u32(h.island).u32(h.genome_len).u8(h.best_feasible).u8(h.final_report);
    p.genes(genes);
    p.0
}

fn progress_unframe(bytes: &[u8], genes: &mut Vec<f64>) -> ProgressHeader {
    let mut t = Take(bytes);
    let h = ProgressHeader {
        run_tag: t.u64(),
        seq: t.u64(),
        generation: t.u64(),
        epoch: t.u64(),
        evaluations: t.u64(),
        migrants_in: t.u64(),
        migrants_out: t.u64(),
        migrants_rejected: t.u64(),
        best_objective: t.f64(),
        best_violation: t.f64(),
        mean_objective: t.f64(),
        feasible_fraction: t.f64(),
        island: t.u32(),
        genome_len: t.u32(),
        best_feasible: t.u8(),
        final_report: t.u8(),
        reserved: [0; 6],
    };
    t.genes(genes);
    h
}

fn control_frame(m: &ControlMessage) -> Vec<u8> {
    let mut p = Put(Vec::with_capacity(CONTROL_BYTES));
    p.u64(m.run_tag).u64(m.seq).u64(m.epoch_limit);
    for w in m.dead.iter().chain(&m.finals) {
        p.u64(*w);
    }
    p.u8(m.stop);
    p.0
}

fn control_unframe(bytes: &[u8]) -> ControlMessage {
    let mut t = Take(bytes);
    let mut m = ControlMessage { run_tag: t.u64(), seq: t.u64(), epoch_limit: t.u64(), ..Default::default() };
    for w in &mut m.dead {
        *w = t.u64();
    }
    for w in &mut m.finals {
        *w = t.u64();
    }
    m.stop = t.u8();
    m
}

impl Frame {
    /// The source island a migrant or progress frame names (read from its bytes; not
    /// checked against anything).
    pub fn island(&self) -> Option<u32> {
        match self.kind {
            FrameKind::Migrant(i) => Some(i),
            FrameKind::Progress if self.bytes.len() >= PROGRESS_HEADER_BYTES => {
                let at = 8 * 12;
                Some(u32::from_le_bytes(self.bytes[at..at + 4].try_into().unwrap_or([0xff; 4])))
            }
            _ => None,
        }
    }

    /// Whether this is a progress frame of an island's final report.
    pub fn is_final_report(&self) -> bool {
        self.kind == FrameKind::Progress && self.bytes.len() >= PROGRESS_HEADER_BYTES && self.bytes[8 * 12 + 9] == 1
    }
}

/// Which end of a run a host is.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum TapSide {
    /// The coordinator's host; `local` are the islands whose workers run here.
    Coordinator {
        /// Islands run on this host.
        local: Vec<u32>,
    },
    /// Another host, running the islands `local`.
    Remote {
        /// Islands run on this host.
        local: Vec<u32>,
    },
}

impl TapSide {
    fn local(&self) -> &[u32] {
        match self {
            TapSide::Coordinator { local } | TapSide::Remote { local } => local,
        }
    }

    /// The islands of a run of `islands` that are not run here.
    fn others(&self, islands: u32) -> Vec<u32> {
        (0..islands).filter(|i| !self.local().contains(i)).collect()
    }
}

type MigrantSub = Subscriber<Ipc, [f64], MigrantHeader>;
type ProgressSub = Subscriber<Ipc, [f64], ProgressHeader>;
type MigrantPub = Publisher<Ipc, [f64], MigrantHeader>;
type ProgressPub = Publisher<Ipc, [f64], ProgressHeader>;

/// Local samples going out: subscribers on what this host exports, woken through the
/// wake-up services of the processes that are not here.
#[derive(Debug)]
pub struct Outlet {
    migrants: Vec<(u32, MigrantSub, services::MigrantService)>,
    progress: Option<(ProgressSub, services::ProgressService)>,
    control: Option<(Subscriber<Ipc, ControlMessage, ()>, services::ControlService)>,
    listeners: Vec<(Listener<Ipc>, services::WakeService)>,
    waitset: WaitSet<Ipc>,
    last_control: Option<Vec<u8>>,
}

/// Remote samples coming in: publishers on what this host imports, and the wakers of
/// the local processes that receive them.
#[derive(Debug)]
pub struct Inlet {
    genome_len: usize,
    migrants: Vec<(u32, MigrantPub, services::MigrantService)>,
    progress: Option<(ProgressPub, services::ProgressService)>,
    control: Option<(Publisher<Ipc, ControlMessage, ()>, services::ControlService)>,
    wake_workers: Waker,
    wake_coordinator: Option<Waker>,
    genes: Vec<f64>,
}

fn sub_error(service: &Result<ServiceName, TransportError>, e: impl core::fmt::Debug) -> TransportError {
    TransportError::Port {
        port: "subscriber",
        service: service.as_ref().map(|n| n.as_str().to_owned()).unwrap_or_default(),
        reason: format!("{e:?}"),
    }
}

fn pub_error(service: &Result<ServiceName, TransportError>, e: impl core::fmt::Debug) -> TransportError {
    TransportError::Port {
        port: "publisher",
        service: service.as_ref().map(|n| n.as_str().to_owned()).unwrap_or_default(),
        reason: format!("{e:?}"),
    }
}

fn io_error(what: &str, e: impl core::fmt::Debug) -> TransportError {
    TransportError::Frame { reason: format!("{what}: {e:?}") }
}

impl Endpoint {
    /// The outlet of this host's side of the run. Create it before the local workers
    /// start: a migrant service has no history, so samples sent before the outlet
    /// subscribed never leave the host.
    pub fn outlet(&self, side: &TapSide) -> Result<Outlet, TransportError> {
        let space = self.space();
        let islands = space.sizing().islands();
        let mut migrants = Vec::new();
        for &island in side.local() {
            let service = services::migrants(self.node(), space, island)?;
            let subscriber = service
                .subscriber_builder()
                .buffer_size(space.sizing().migrant_buffer())
                .create()
                .map_err(|e| sub_error(&names::migrants(island), e))?;
            migrants.push((island, subscriber, service));
        }
        let (mut progress, mut control) = (None, None);
        // Whose wake-ups mean "something to send": the processes that are elsewhere.
        let mut woken: Vec<Role> = side.others(islands).into_iter().map(Role::Worker).collect();
        match side {
            TapSide::Coordinator { .. } => {
                let service = services::control(self.node(), space)?;
                let subscriber = service.subscriber_builder().create().map_err(|e| sub_error(&names::control(), e))?;
                control = Some((subscriber, service));
            }
            TapSide::Remote { .. } => {
                let service = services::progress(self.node(), space)?;
                let subscriber = service
                    .subscriber_builder()
                    .buffer_size(services::PROGRESS_BUFFER)
                    .create()
                    .map_err(|e| sub_error(&names::progress(), e))?;
                progress = Some((subscriber, service));
                woken.push(Role::Coordinator);
            }
        }
        let mut listeners = Vec::new();
        for role in woken {
            let service = services::wake(self.node(), space, role)?;
            let listener = service.listener_builder().create().map_err(|e| TransportError::Port {
                port: "listener",
                service: names::wake(role).map(|n| n.as_str().to_owned()).unwrap_or_default(),
                reason: crate::endpoint::listener_hint("listener", format!("{e:?}")),
            })?;
            listeners.push((listener, service));
        }
        let waitset = WaitSetBuilder::new()
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<Ipc>()
            .map_err(|e| io_error("creating the outlet's wait set", e))?;
        Ok(Outlet { migrants, progress, control, listeners, waitset, last_control: None })
    }

    /// The inlet of this host's side of the run, for genomes of `genome_len` genes.
    pub fn inlet(&self, side: &TapSide, genome_len: usize) -> Result<Inlet, TransportError> {
        let space = self.space();
        let islands = space.sizing().islands();
        let mut migrants = Vec::new();
        for island in side.others(islands) {
            let service = services::migrants(self.node(), space, island)?;
            let publisher = service
                .publisher_builder()
                .initial_max_slice_len(genome_len)
                .max_loaned_samples(1)
                .create()
                .map_err(|e| pub_error(&names::migrants(island), e))?;
            migrants.push((island, publisher, service));
        }
        let (mut progress, mut control, mut wake_coordinator) = (None, None, None);
        match side {
            TapSide::Coordinator { .. } => {
                let service = services::progress(self.node(), space)?;
                let publisher = service
                    .publisher_builder()
                    .initial_max_slice_len(genome_len)
                    .max_loaned_samples(1)
                    .create()
                    .map_err(|e| pub_error(&names::progress(), e))?;
                progress = Some((publisher, service));
                wake_coordinator = Some(self.waker(&[Role::Coordinator])?);
            }
            TapSide::Remote { .. } => {
                let service = services::control(self.node(), space)?;
                let publisher = service
                    .publisher_builder()
                    .max_loaned_samples(1)
                    .create()
                    .map_err(|e| pub_error(&names::control(), e))?;
                control = Some((publisher, service));
            }
        }
        let local: Vec<Role> = side.local().iter().map(|&i| Role::Worker(i)).collect();
        Ok(Inlet {
            genome_len,
            migrants,
            progress,
            control,
            wake_workers: self.waker(&local)?,
            wake_coordinator,
            genes: Vec::with_capacity(genome_len),
        })
    }
}

impl Outlet {
    /// Sleeps until a local process sends something this host exports, or `timeout`
    /// passes. Drain afterwards (and before the first wait).
    pub fn wait(&self, timeout: Duration) -> Result<(), TransportError> {
        let mut guards = Vec::with_capacity(self.listeners.len());
        for (listener, _) in &self.listeners {
            guards.push(self.waitset.attach_notification(listener).map_err(|e| io_error("waiting", e))?);
        }
        self.waitset
            .wait_and_process_once_with_timeout(|_| CallbackProgression::Stop, timeout)
            .map_err(|e| io_error("waiting", e))?;
        drop(guards);
        for (listener, _) in &self.listeners {
            // Collect the pending events so the next wait sleeps again.
            let _ = listener.try_wait(|_| {});
        }
        Ok(())
    }

    /// Appends every waiting sample, as frames, to `out`.
    pub fn drain(&mut self, out: &mut Vec<Frame>) -> Result<(), TransportError> {
        for (island, subscriber, _) in &self.migrants {
            while let Some(s) = subscriber.receive().map_err(|e| io_error("receiving a migrant", e))? {
                out.push(Frame {
                    kind: FrameKind::Migrant(*island),
                    bytes: migrant_frame(s.user_header(), s.payload()),
                });
            }
        }
        if let Some((subscriber, _)) = &self.progress {
            while let Some(s) = subscriber.receive().map_err(|e| io_error("receiving a report", e))? {
                out.push(Frame { kind: FrameKind::Progress, bytes: progress_frame(s.user_header(), s.payload()) });
            }
        }
        if let Some((subscriber, _)) = &self.control {
            while let Some(s) = subscriber.receive().map_err(|e| io_error("receiving the control state", e))? {
                let bytes = control_frame(s.payload());
                self.last_control = Some(bytes.clone());
                out.push(Frame { kind: FrameKind::Control, bytes });
            }
        }
        Ok(())
    }

    /// The newest control state seen (the coordinator's side resends it, so that a host
    /// that joins late, or lost a frame, catches up).
    pub fn last_control(&self) -> Option<Frame> {
        self.last_control.clone().map(|bytes| Frame { kind: FrameKind::Control, bytes })
    }
}

impl Inlet {
    /// Publishes `frame` on its local service and wakes the local processes that
    /// receive it. A frame of a service this host does not import, or of the wrong
    /// shape, is refused.
    pub fn deliver(&mut self, frame: &Frame) -> Result<(), TransportError> {
        match frame.kind {
            FrameKind::Migrant(island) => {
                let Some((_, publisher, _)) = self.migrants.iter().find(|(i, _, _)| *i == island) else {
                    return Err(frame_error(format!("migrants of island {island} are not imported here")));
                };
                check_len("migrant", &frame.bytes, MIGRANT_HEADER_BYTES, self.genome_len)?;
                let header = migrant_unframe(&frame.bytes, &mut self.genes);
                let mut sample = publisher
                    .loan_slice_uninit(self.genes.len())
                    .map_err(|e| io_error("publishing a remote sample", e))?;
                *sample.user_header_mut() = header;
                sample.write_from_slice(&self.genes).send().map_err(|e| io_error("publishing a remote sample", e))?;
                self.wake_workers.wake(WakeReason::Migrants)
            }
            FrameKind::Progress => {
                let Some((publisher, _)) = &self.progress else {
                    return Err(frame_error("progress reports are not imported here".into()));
                };
                check_len("progress", &frame.bytes, PROGRESS_HEADER_BYTES, self.genome_len)?;
                let header = progress_unframe(&frame.bytes, &mut self.genes);
                let mut sample = publisher
                    .loan_slice_uninit(self.genes.len())
                    .map_err(|e| io_error("publishing a remote sample", e))?;
                *sample.user_header_mut() = header;
                sample.write_from_slice(&self.genes).send().map_err(|e| io_error("publishing a remote sample", e))?;
                match &self.wake_coordinator {
                    Some(waker) => waker.wake(WakeReason::Progress),
                    None => Ok(()),
                }
            }
            FrameKind::Control => {
                let Some((publisher, _)) = &self.control else {
                    return Err(frame_error("the control state is not imported here".into()));
                };
                if frame.bytes.len() != CONTROL_BYTES {
                    return Err(frame_error(format!(
                        "control frame of {} bytes; this run's are {CONTROL_BYTES}",
                        frame.bytes.len()
                    )));
                }
                publisher
                    .send_copy(control_unframe(&frame.bytes))
                    .map_err(|e| io_error("publishing a remote sample", e))?;
                self.wake_workers.wake(WakeReason::Control)
            }
        }
    }

    /// Hands the newest control state to local workers that subscribed since the last
    /// delivery (the control service keeps it as history). Call it every loop turn.
    pub fn update_connections(&self) -> Result<(), TransportError> {
        match &self.control {
            Some((publisher, _)) => publisher.update_connections().map_err(|e| io_error("control connections", e)),
            None => Ok(()),
        }
    }
}
