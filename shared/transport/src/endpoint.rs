//! A process's attachment to a run ([`Endpoint`]) and the typed ports it hands out.
//!
//! Ports live on the thread that created them (`ipc::Service` ports are not `Send`):
//! create the endpoint and its ports on the thread that runs the transport loop.

use core::time::Duration;

use iceoryx2::node::Node;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;

use crate::error::TransportError;
use crate::message::{
    ControlState, Emigrant, Expect, Migrant, Progress, Received, Rejection, control_from_wire, migrant_from_wire,
    progress_from_wire,
};
use crate::services::{self, WAKE_NOTIFIER_DEAD};
use crate::space::{Ipc, MAX_MIGRANTS_PER_BATCH, Role, RunSpace, names};
use crate::wire::{ControlMessage, MigrantHeader, ProgressHeader};

/// Who handles SIGINT/SIGTERM/SIGHUP.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Signals {
    /// iceoryx2 catches SIGINT and SIGTERM, and this crate SIGHUP (a dropped ssh
    /// session must not kill a worker without its final report); poll
    /// [`Endpoint::termination_requested`] (workers).
    #[default]
    Caught,
    /// Left alone, for a caller with its own handlers (e.g. tokio's, in the coordinator).
    LeftToCaller,
}

/// SIGHUP, caught like iceoryx2 catches SIGINT and SIGTERM: a flag the loop polls.
mod hangup {
    use std::sync::Once;
    use std::sync::atomic::{AtomicBool, Ordering};

    static RECEIVED: AtomicBool = AtomicBool::new(false);
    static INSTALL: Once = Once::new();

    extern "C" fn on_hangup(_: libc::c_int) {
        RECEIVED.store(true, Ordering::Relaxed);
    }

    /// Installs the handler (once per process).
    pub(super) fn catch() {
        INSTALL.call_once(|| {
            // SAFETY: the handler only stores to an atomic, which is async-signal-safe;
            // the sigaction struct is zeroed and then filled as sigaction(2) requires.
            #[allow(unsafe_code)]
            unsafe {
                let mut action: libc::sigaction = std::mem::zeroed();
                action.sa_sigaction = on_hangup as extern "C" fn(libc::c_int) as libc::sighandler_t;
                libc::sigemptyset(&mut action.sa_mask);
                if libc::sigaction(libc::SIGHUP, &action, std::ptr::null_mut()) != 0 {
                    tracing::debug!("cannot catch SIGHUP: {}", std::io::Error::last_os_error());
                }
            }
        });
    }

    /// Whether SIGHUP arrived since [`catch`].
    pub(super) fn received() -> bool {
        RECEIVED.load(Ordering::Relaxed)
    }
}

/// One process's node in a run; every port of the process comes from here.
#[derive(Debug)]
pub struct Endpoint {
    node: Node<Ipc>,
    space: RunSpace,
    role: Role,
}

impl Endpoint {
    /// Attaches the calling process to the run as `role`, with iceoryx2 catching
    /// termination signals. Creating the node also cleans up dead nodes of the run
    /// (e.g. of a killed previous attempt with the same run id).
    pub fn open(space: &RunSpace, role: Role) -> Result<Self, TransportError> {
        Self::open_with(space, role, Signals::Caught)
    }

    /// As [`Endpoint::open`], choosing who handles signals.
    pub fn open_with(space: &RunSpace, role: Role, signals: Signals) -> Result<Self, TransportError> {
        if let Role::Worker(island) = role {
            space.check_island(island)?;
        }
        let name = role.node_name();
        let node_error = |reason: String| TransportError::Node { name: name.clone(), reason };
        let node_name = NodeName::new(&name).map_err(|e| node_error(format!("{e:?}")))?;
        let mode = match signals {
            Signals::Caught => SignalHandlingMode::HandleTerminationRequests,
            Signals::LeftToCaller => SignalHandlingMode::Disabled,
        };
        space.make_node_counter_private()?;
        let node = NodeBuilder::new()
            .name(&node_name)
            .config(space.config())
            .signal_handling_mode(mode)
            .create::<Ipc>()
            .map_err(|e| node_error(format!("{e:?}")))?;
        if signals == Signals::Caught {
            hangup::catch();
        }
        tracing::trace!(run = %space.id(), node = %name, "transport node created");
        Ok(Self { node, space: space.clone(), role })
    }

    /// The run this endpoint belongs to.
    pub fn space(&self) -> &RunSpace {
        &self.space
    }

    /// The role it was opened as.
    pub fn role(&self) -> Role {
        self.role
    }

    pub(crate) fn node(&self) -> &Node<Ipc> {
        &self.node
    }

    /// Whether SIGINT, SIGTERM or SIGHUP arrived (only with [`Signals::Caught`]).
    pub fn termination_requested(&self) -> bool {
        hangup::received() || self.node.wait(Duration::ZERO).is_err()
    }

    fn expect(&self, genome_len: usize) -> Expect {
        Expect { run_tag: self.space.tag(), islands: self.space.sizing().islands(), genome_len }
    }

    /// A waker that can wake the processes of `targets`.
    pub fn waker(&self, targets: &[Role]) -> Result<Waker, TransportError> {
        let mut notifiers = Vec::with_capacity(targets.len());
        for &target in targets {
            let service = services::wake(&self.node, &self.space, target)?;
            let notifier =
                service.notifier_builder().create().map_err(|e| port_error("notifier", &names::wake(target), e))?;
            notifiers.push((target, notifier, service));
        }
        Ok(Waker { notifiers })
    }

    /// The listener on which this process is woken (by migrants, progress, control, or a
    /// dead peer being cleaned up).
    pub fn wake_listener(&self) -> Result<WakeListener, TransportError> {
        let service = services::wake(&self.node, &self.space, self.role)?;
        let listener =
            service.listener_builder().create().map_err(|e| port_error("listener", &names::wake(self.role), e))?;
        Ok(WakeListener {
            listener,
            service_name: names::wake(self.role).map(|n| n.as_str().to_owned())?,
            _service: service,
        })
    }

    /// The sender of island `island`'s emigrants, for genomes of `genome_len` genes; each
    /// batch wakes the workers of `wake` (the island's out-neighbours).
    pub fn migrant_sender(
        &self,
        island: u32,
        genome_len: usize,
        wake: &[u32],
    ) -> Result<MigrantSender, TransportError> {
        let service = services::migrants(&self.node, &self.space, island)?;
        let name = service_label(&names::migrants(island));
        let publisher = service
            .publisher_builder()
            .initial_max_slice_len(genome_len)
            .max_loaned_samples(1)
            .create()
            .map_err(|e| port_error("publisher", &names::migrants(island), e))?;
        let targets: Vec<Role> = wake.iter().map(|&i| Role::Worker(i)).collect();
        for target in &targets {
            if let Role::Worker(i) = target {
                self.space.check_island(*i)?;
            }
        }
        Ok(MigrantSender {
            island,
            genome_len,
            run_tag: self.space.tag(),
            publisher,
            waker: self.waker(&targets)?,
            service_name: name,
            sent: 0,
            _service: service,
        })
    }

    /// A receiver of the migrants of `sources` (the caller's in-neighbours), for genomes
    /// of `genome_len` genes.
    pub fn migrant_receiver(&self, sources: &[u32], genome_len: usize) -> Result<MigrantReceiver, TransportError> {
        let mut sources = sources.to_vec();
        sources.sort_unstable();
        sources.dedup();
        let mut inputs = Vec::with_capacity(sources.len());
        for source in sources {
            let service = services::migrants(&self.node, &self.space, source)?;
            let subscriber = service
                .subscriber_builder()
                .buffer_size(self.space.sizing().migrant_buffer())
                .create()
                .map_err(|e| port_error("subscriber", &names::migrants(source), e))?;
            inputs.push(MigrantInput {
                source,
                subscriber,
                service_name: service_label(&names::migrants(source)),
                _service: service,
            });
        }
        Ok(MigrantReceiver { expect: self.expect(genome_len), inputs, next: 0, accepted: 0, rejected: 0 })
    }

    /// The sender of island `island`'s progress reports; each report wakes the
    /// coordinator.
    pub fn progress_sender(&self, island: u32, genome_len: usize) -> Result<ProgressSender, TransportError> {
        self.space.check_island(island)?;
        let service = services::progress(&self.node, &self.space)?;
        let publisher = service
            .publisher_builder()
            .initial_max_slice_len(genome_len)
            .max_loaned_samples(1)
            .create()
            .map_err(|e| port_error("publisher", &names::progress(), e))?;
        Ok(ProgressSender {
            island,
            genome_len,
            run_tag: self.space.tag(),
            publisher,
            waker: self.waker(&[Role::Coordinator])?,
            service_name: service_label(&names::progress()),
            seq: 0,
            _service: service,
        })
    }

    /// The coordinator's receiver of every worker's progress.
    pub fn progress_receiver(&self, genome_len: usize) -> Result<ProgressReceiver, TransportError> {
        let service = services::progress(&self.node, &self.space)?;
        let subscriber = service
            .subscriber_builder()
            .buffer_size(services::PROGRESS_BUFFER)
            .create()
            .map_err(|e| port_error("subscriber", &names::progress(), e))?;
        Ok(ProgressReceiver {
            expect: self.expect(genome_len),
            subscriber,
            service_name: service_label(&names::progress()),
            rejected: 0,
            _service: service,
        })
    }

    /// The coordinator's control sender; it starts from `initial` (published at once,
    /// and kept as history for workers that subscribe later) and wakes every worker on
    /// each change.
    pub fn control_sender(&self, initial: ControlState) -> Result<ControlSender, TransportError> {
        let service = services::control(&self.node, &self.space)?;
        let publisher = service
            .publisher_builder()
            .max_loaned_samples(1)
            .create()
            .map_err(|e| port_error("publisher", &names::control(), e))?;
        let workers: Vec<Role> = (0..self.space.sizing().islands()).map(Role::Worker).collect();
        let mut sender = ControlSender {
            run_tag: self.space.tag(),
            publisher,
            waker: self.waker(&workers)?,
            service_name: service_label(&names::control()),
            state: initial,
            _service: service,
        };
        sender.publish()?;
        Ok(sender)
    }

    /// A worker's receiver of the coordinator's control state.
    pub fn control_receiver(&self) -> Result<ControlReceiver, TransportError> {
        let service = services::control(&self.node, &self.space)?;
        let subscriber =
            service.subscriber_builder().create().map_err(|e| port_error("subscriber", &names::control(), e))?;
        Ok(ControlReceiver {
            run_tag: self.space.tag(),
            subscriber,
            service_name: service_label(&names::control()),
            state: ControlState::default(),
            rejected: 0,
            _service: service,
        })
    }
}

fn service_label(name: &Result<ServiceName, TransportError>) -> String {
    name.as_ref().map(|n| n.as_str().to_owned()).unwrap_or_default()
}

fn port_error(
    port: &'static str,
    name: &Result<ServiceName, TransportError>,
    e: impl core::fmt::Debug,
) -> TransportError {
    TransportError::Port { port, service: service_label(name), reason: listener_hint(port, format!("{e:?}")) }
}

/// A listener is a Unix socket under the user's root: a long temporary folder makes
/// its path exceed what the kernel allows (108 bytes), which iceoryx2 reports only as
/// a failed creation.
pub(crate) fn listener_hint(port: &str, reason: String) -> String {
    if port != "listener" || !reason.contains("ResourceCreationFailed") {
        return reason;
    }
    let root = crate::space::user_root().map(|r| r.display().to_string()).unwrap_or_default();
    format!("{reason} ({})", too_long_root(&root))
}

/// Why a user root (under TMPDIR) is too long for iceoryx2's files, in the same words
/// whichever limit it meets first: the sockets' 108 bytes or any path's 255.
pub(crate) fn too_long_root(root: &str) -> String {
    format!(
        "iceoryx2's files and sockets live under {root}; with a temporary folder that long their paths \
         can exceed what Unix allows (108 bytes for a socket): set TMPDIR to a shorter folder, e.g. /tmp"
    )
}

fn send_error(service: &str, e: impl core::fmt::Debug) -> TransportError {
    TransportError::Send { service: service.to_owned(), reason: format!("{e:?}") }
}

fn receive_error(service: &str, e: impl core::fmt::Debug) -> TransportError {
    TransportError::Receive { service: service.to_owned(), reason: format!("{e:?}") }
}

/// Why a process was woken.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(usize)]
pub enum WakeReason {
    /// New control state.
    Control = 1,
    /// New progress reports.
    Progress = 2,
    /// New migrants.
    Migrants = 3,
    /// A peer's node died and was cleaned up.
    PeerDied = WAKE_NOTIFIER_DEAD,
}

/// The set of reasons one wait returned for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Wakeups {
    bits: u8,
    interrupted: bool,
}

impl Wakeups {
    /// Whether anything woke the process (or a signal interrupted the wait).
    pub fn any(&self) -> bool {
        self.bits != 0 || self.interrupted
    }

    /// Whether `reason` was among the wake-ups.
    pub fn contains(&self, reason: WakeReason) -> bool {
        self.bits & (1 << reason as usize) != 0
    }

    /// Whether a signal cut the wait short.
    pub fn interrupted(&self) -> bool {
        self.interrupted
    }
}

/// Notifiers towards a fixed set of processes.
#[derive(Debug)]
pub struct Waker {
    notifiers: Vec<(Role, Notifier<Ipc>, services::WakeService)>,
}

impl Waker {
    /// Wakes every target. A target that is not listening (not started yet, or dead) is
    /// no error: it drains its inputs before it first waits.
    pub fn wake(&self, reason: WakeReason) -> Result<(), TransportError> {
        for (target, notifier, _) in &self.notifiers {
            notifier
                .notify_with_custom_event_id(EventId::new(reason as usize))
                .map_err(|e| send_error(&service_label(&names::wake(*target)), e))?;
        }
        Ok(())
    }
}

/// The listener a process sleeps on instead of spinning.
#[derive(Debug)]
pub struct WakeListener {
    listener: Listener<Ipc>,
    service_name: String,
    _service: services::WakeService,
}

/// The listener's socket, readable while a wake-up is pending: for an event loop that
/// waits on it beside other events (tokio's `AsyncFd`), then collects with
/// [`WakeListener::try_wait`].
impl std::os::fd::AsRawFd for WakeListener {
    fn as_raw_fd(&self) -> std::os::fd::RawFd {
        // SAFETY: the descriptor is the listener's own and stays open as long as the
        // listener lives; callers only poll it, they never read, close or duplicate it.
        #[allow(unsafe_code)]
        unsafe {
            self.listener.file_descriptor().native_handle()
        }
    }
}

impl WakeListener {
    /// Sleeps until woken or `timeout` passes; collects every pending wake-up. Always
    /// drain the inputs before waiting: a wake-up that arrived earlier makes this return
    /// at once, so none is lost between the drain and the wait.
    pub fn wait(&self, timeout: Duration) -> Result<Wakeups, TransportError> {
        let mut wakeups = Wakeups::default();
        let collect = |activation: iceoryx2::port::EventActivation| {
            let id = activation.id.as_value();
            if id < 8 {
                wakeups.bits |= 1 << id;
            }
        };
        match self.listener.timed_wait(collect, timeout) {
            Ok(_) => Ok(wakeups),
            Err(iceoryx2::port::listener::ListenerWaitError::InterruptSignal) => {
                Ok(Wakeups { interrupted: true, ..wakeups })
            }
            Err(e) => Err(receive_error(&self.service_name, e)),
        }
    }

    /// Collects pending wake-ups without sleeping. (Not `wait(Duration::ZERO)`: a zero
    /// timeout on the listener's socket means no timeout at all.)
    pub fn try_wait(&self) -> Result<Wakeups, TransportError> {
        let mut wakeups = Wakeups::default();
        let collect = |activation: iceoryx2::port::EventActivation| {
            let id = activation.id.as_value();
            if id < 8 {
                wakeups.bits |= 1 << id;
            }
        };
        match self.listener.try_wait(collect) {
            Ok(_) => Ok(wakeups),
            Err(iceoryx2::port::listener::ListenerWaitError::InterruptSignal) => {
                Ok(Wakeups { interrupted: true, ..wakeups })
            }
            Err(e) => Err(receive_error(&self.service_name, e)),
        }
    }
}

/// Sends one island's emigrants.
#[derive(Debug)]
pub struct MigrantSender {
    island: u32,
    genome_len: usize,
    run_tag: u64,
    publisher: Publisher<Ipc, [f64], MigrantHeader>,
    waker: Waker,
    service_name: String,
    sent: u64,
    _service: services::MigrantService,
}

impl MigrantSender {
    /// Sends the batch of `epoch` (1..=[`MAX_MIGRANTS_PER_BATCH`] emigrants), taken at
    /// `generation`, then wakes the out-neighbours. Returns the number of deliveries
    /// (migrants × connected receivers). An invalid emigrant is refused before anything
    /// is sent.
    pub fn send_batch(&mut self, epoch: u64, generation: u64, batch: &[Emigrant<'_>]) -> Result<usize, TransportError> {
        if batch.is_empty() || batch.len() > MAX_MIGRANTS_PER_BATCH as usize {
            return Err(TransportError::BatchSize { len: batch.len(), max: MAX_MIGRANTS_PER_BATCH });
        }
        for emigrant in batch {
            emigrant
                .check(self.genome_len)
                .map_err(|reason| TransportError::InvalidOutgoing { service: self.service_name.clone(), reason })?;
        }
        let mut deliveries = 0;
        for (index, emigrant) in batch.iter().enumerate() {
            let mut sample =
                self.publisher.loan_slice_uninit(self.genome_len).map_err(|e| send_error(&self.service_name, e))?;
            *sample.user_header_mut() = MigrantHeader {
                run_tag: self.run_tag,
                generation,
                epoch,
                objective: emigrant.objective,
                violation: emigrant.violation,
                island: self.island,
                genome_len: self.genome_len as u32,
                batch_index: index as u32,
                batch_len: batch.len() as u32,
                feasible: u8::from(emigrant.feasible),
                reserved: [0; 7],
            };
            deliveries +=
                sample.write_from_slice(emigrant.genome).send().map_err(|e| send_error(&self.service_name, e))?;
        }
        self.sent += batch.len() as u64;
        self.waker.wake(WakeReason::Migrants)?;
        Ok(deliveries)
    }

    /// Emigrants sent so far.
    pub fn sent(&self) -> u64 {
        self.sent
    }
}

#[derive(Debug)]
struct MigrantInput {
    source: u32,
    subscriber: Subscriber<Ipc, [f64], MigrantHeader>,
    service_name: String,
    _service: services::MigrantService,
}

/// Receives and validates the migrants of a set of source islands.
#[derive(Debug)]
pub struct MigrantReceiver {
    expect: Expect,
    inputs: Vec<MigrantInput>,
    next: usize,
    accepted: u64,
    rejected: u64,
}

impl MigrantReceiver {
    /// The next received migrant or rejection, taking the sources in turn; `None` when
    /// every source's buffer is empty.
    pub fn receive(&mut self) -> Result<Option<Received<Migrant>>, TransportError> {
        for _ in 0..self.inputs.len() {
            let input = &self.inputs[self.next];
            self.next = (self.next + 1) % self.inputs.len();
            let Some(sample) = input.subscriber.receive().map_err(|e| receive_error(&input.service_name, e))? else {
                continue;
            };
            return Ok(Some(
                match migrant_from_wire(&self.expect, input.source, sample.user_header(), sample.payload()) {
                    Ok(migrant) => {
                        self.accepted += 1;
                        Received::Accepted(migrant)
                    }
                    Err(reason) => {
                        self.rejected += 1;
                        tracing::debug!(source = input.source, %reason, "migrant rejected");
                        Received::Rejected(Rejection { source: Some(input.source), reason })
                    }
                },
            ));
        }
        Ok(None)
    }

    /// The source islands, ascending.
    pub fn sources(&self) -> impl Iterator<Item = u32> + '_ {
        self.inputs.iter().map(|i| i.source)
    }

    /// Migrants accepted so far.
    pub fn accepted(&self) -> u64 {
        self.accepted
    }

    /// Messages rejected so far.
    pub fn rejected(&self) -> u64 {
        self.rejected
    }
}

/// Sends one worker's progress reports.
#[derive(Debug)]
pub struct ProgressSender {
    island: u32,
    genome_len: usize,
    run_tag: u64,
    publisher: Publisher<Ipc, [f64], ProgressHeader>,
    waker: Waker,
    service_name: String,
    seq: u64,
    _service: services::ProgressService,
}

impl ProgressSender {
    /// Sends `report` (its `seq` is set here) and wakes the coordinator. Returns whether
    /// a subscriber was connected.
    pub fn send(&mut self, report: &Progress) -> Result<bool, TransportError> {
        let invalid = |reason| TransportError::InvalidOutgoing { service: self.service_name.clone(), reason };
        if report.island != self.island {
            return Err(invalid(crate::error::RejectReason::WrongIsland {
                expected: self.island,
                found: report.island,
            }));
        }
        report.check(self.genome_len).map_err(invalid)?;
        let mut sample =
            self.publisher.loan_slice_uninit(self.genome_len).map_err(|e| send_error(&self.service_name, e))?;
        *sample.user_header_mut() = ProgressHeader { seq: self.seq, ..report.to_wire(self.run_tag) };
        let deliveries =
            sample.write_from_slice(&report.best_genome).send().map_err(|e| send_error(&self.service_name, e))?;
        self.seq += 1;
        self.waker.wake(WakeReason::Progress)?;
        Ok(deliveries > 0)
    }
}

/// The coordinator's receiver of progress reports.
#[derive(Debug)]
pub struct ProgressReceiver {
    expect: Expect,
    subscriber: Subscriber<Ipc, [f64], ProgressHeader>,
    service_name: String,
    rejected: u64,
    _service: services::ProgressService,
}

impl ProgressReceiver {
    /// The next report or rejection; `None` when none is waiting.
    pub fn receive(&mut self) -> Result<Option<Received<Progress>>, TransportError> {
        let Some(sample) = self.subscriber.receive().map_err(|e| receive_error(&self.service_name, e))? else {
            return Ok(None);
        };
        Ok(Some(match progress_from_wire(&self.expect, sample.user_header(), sample.payload()) {
            Ok(progress) => Received::Accepted(progress),
            Err(reason) => {
                self.rejected += 1;
                tracing::debug!(%reason, "progress report rejected");
                Received::Rejected(Rejection { source: None, reason })
            }
        }))
    }

    /// Reports rejected so far.
    pub fn rejected(&self) -> u64 {
        self.rejected
    }
}

/// The coordinator's side of the control state. Each method changes the state, publishes
/// the whole of it and wakes every worker.
#[derive(Debug)]
pub struct ControlSender {
    run_tag: u64,
    publisher: Publisher<Ipc, ControlMessage, ()>,
    waker: Waker,
    service_name: String,
    state: ControlState,
    _service: services::ControlService,
}

impl ControlSender {
    /// The state last published.
    pub fn state(&self) -> &ControlState {
        &self.state
    }

    /// Publishes `state` as the new state (its `seq` is set here).
    pub fn set(&mut self, state: ControlState) -> Result<(), TransportError> {
        self.state = ControlState { seq: self.state.seq, ..state };
        self.publish()
    }

    /// Tells every worker to stop.
    pub fn stop(&mut self) -> Result<(), TransportError> {
        self.set(ControlState { stop: true, ..self.state })
    }

    /// Synchronous mode: lets islands start epochs below `epoch_limit` (never lowers it).
    pub fn continue_to(&mut self, epoch_limit: u64) -> Result<(), TransportError> {
        if epoch_limit <= self.state.epoch_limit {
            return Ok(());
        }
        self.set(ControlState { epoch_limit, ..self.state })
    }

    /// Marks `island` dead (`true`) or back (`false`); publishes only on a change.
    pub fn set_dead(&mut self, island: u32, dead: bool) -> Result<(), TransportError> {
        let mut state = self.state;
        let changed = if dead { state.dead.insert(island) } else { state.dead.remove(island) };
        if changed { self.set(state) } else { Ok(()) }
    }

    /// Acknowledges that the coordinator holds island `island`'s final report, so its
    /// worker may exit. Workers wait for this after sending the final report, because a
    /// publisher that goes away takes with it whatever its subscriber has not yet
    /// connected to (see the crate docs).
    pub fn acknowledge_final(&mut self, island: u32) -> Result<(), TransportError> {
        let mut state = self.state;
        if state.finals.insert(island) { self.set(state) } else { Ok(()) }
    }

    /// Connects workers that subscribed since the last send and hands them the current
    /// state. Call it every loop turn; it is cheap when nothing changed.
    pub fn update_connections(&self) -> Result<(), TransportError> {
        self.publisher.update_connections().map_err(|e| send_error(&self.service_name, e))
    }

    fn publish(&mut self) -> Result<(), TransportError> {
        self.state.seq += 1;
        self.publisher.send_copy(self.state.to_wire(self.run_tag)).map_err(|e| send_error(&self.service_name, e))?;
        self.waker.wake(WakeReason::Control)
    }
}

/// A worker's view of the control state.
#[derive(Debug)]
pub struct ControlReceiver {
    run_tag: u64,
    subscriber: Subscriber<Ipc, ControlMessage, ()>,
    service_name: String,
    state: ControlState,
    rejected: u64,
    _service: services::ControlService,
}

impl ControlReceiver {
    /// Drains the control messages and returns the newest state (a default state with
    /// `seq` 0 until the first arrives).
    pub fn poll(&mut self) -> Result<&ControlState, TransportError> {
        while let Some(sample) = self.subscriber.receive().map_err(|e| receive_error(&self.service_name, e))? {
            match control_from_wire(self.run_tag, sample.payload()) {
                Ok(state) if state.seq > self.state.seq => self.state = state,
                Ok(_) => {}
                Err(reason) => {
                    self.rejected += 1;
                    tracing::debug!(%reason, "control message rejected");
                }
            }
        }
        Ok(&self.state)
    }

    /// The newest state received, without draining.
    pub fn state(&self) -> &ControlState {
        &self.state
    }

    /// Messages rejected so far.
    pub fn rejected(&self) -> u64 {
        self.rejected
    }
}
