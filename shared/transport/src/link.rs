//! The shared-memory [`Link`] of an island: migrants to and from its neighbours, the
//! coordinator's control state (stop, epoch limit, dead islands), signals and the
//! coordinator's liveness, over the run's [`Endpoint`]. The migration protocol itself
//! is the evolve crate's `EpochMigrator`, the same as in the in-process archipelago;
//! what a link does with a batch taken in (a row of `migrations.csv`) is its owner's
//! [`Recorder`].

use std::time::{Duration, Instant};

use skyisles_evolve::{Arrival, Control, Gate, Individual, IslandId, Link, LoopError, Taken};

use crate::{
    ControlReceiver, CoordinatorStatus, Emigrant, Endpoint, EpochInbox, MigrantReceiver, MigrantSender, Received,
    TransportError, WakeListener,
};

/// How often the coordinator's liveness is checked.
const LIVENESS_EVERY: Duration = Duration::from_millis(250);
/// How long a worker waits for the coordinator to acknowledge its final report.
pub const FINAL_ACK_TIMEOUT: Duration = Duration::from_secs(2);
/// Sleep of a worker waiting for the coordinator's acknowledgement.
const IDLE_WAIT: Duration = Duration::from_millis(50);

/// What the link does with each batch taken in.
pub type Recorder = Box<dyn FnMut(&Taken) -> Result<(), LoopError>>;

/// An island's place in the run's migration graph.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Ports {
    /// The island.
    pub island: IslandId,
    /// Its out-neighbours.
    pub targets: Vec<IslandId>,
    /// Its in-neighbours.
    pub sources: Vec<IslandId>,
    /// Genes per migrant.
    pub genome_len: usize,
    /// Synchronous migration from this epoch on (the epoch inbox); `None` for
    /// asynchronous migration.
    pub sync_from: Option<u64>,
    /// How long to wait for a coordinator that has not appeared yet.
    pub join_timeout: Duration,
}

/// How the wait for the coordinator's acknowledgement of the final report ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FinalAck {
    /// The coordinator holds the final report.
    Held,
    /// The coordinator left without acknowledging it.
    CoordinatorGone,
    /// No acknowledgement within [`FINAL_ACK_TIMEOUT`].
    TimedOut,
}

enum Input {
    Async(MigrantReceiver),
    Sync(EpochInbox),
}

/// An island's link over the run's shared memory.
pub struct IpcLink {
    id: IslandId,
    endpoint: Endpoint,
    wake: WakeListener,
    control: ControlReceiver,
    sender: Option<MigrantSender>,
    input: Input,
    recorder: Recorder,
    rejected: u64,
    last_liveness: Instant,
    started: Instant,
    join_timeout: Duration,
    coordinator_seen: bool,
}

impl IpcLink {
    /// Opens the ports of `ports.island` on `endpoint`.
    pub fn open(endpoint: Endpoint, ports: Ports, recorder: Recorder) -> Result<Self, TransportError> {
        let wake = endpoint.wake_listener()?;
        let control = endpoint.control_receiver()?;
        let (id, len) = (ports.island, ports.genome_len);
        let sender =
            if ports.targets.is_empty() { None } else { Some(endpoint.migrant_sender(id, len, &ports.targets)?) };
        let receiver = endpoint.migrant_receiver(&ports.sources, len)?;
        let input = match ports.sync_from {
            Some(epoch) => Input::Sync(EpochInbox::new(receiver, epoch)),
            None => Input::Async(receiver),
        };
        let now = Instant::now();
        Ok(Self {
            id,
            endpoint,
            wake,
            control,
            sender,
            input,
            recorder,
            rejected: 0,
            last_liveness: now - LIVENESS_EVERY,
            started: now,
            join_timeout: ports.join_timeout,
            coordinator_seen: false,
        })
    }

    /// After the final report: waits until the coordinator holds it, or is gone.
    pub fn await_final_ack(&mut self) -> Result<FinalAck, TransportError> {
        let deadline = Instant::now() + FINAL_ACK_TIMEOUT;
        while Instant::now() < deadline {
            if self.control.poll()?.finals.contains(self.id) {
                return Ok(FinalAck::Held);
            }
            if self.endpoint.coordinator_status()? != CoordinatorStatus::Alive {
                // The acknowledgement may have come just before the coordinator left.
                let held = self.control.poll()?.finals.contains(self.id);
                return Ok(if held { FinalAck::Held } else { FinalAck::CoordinatorGone });
            }
            self.wake.wait(IDLE_WAIT)?;
        }
        Ok(FinalAck::TimedOut)
    }

    /// Whether the coordinator has told the islands to stop (nobody resumes them then).
    pub fn coordinator_stopped(&self) -> bool {
        self.control.state().stop
    }

    /// The coordinator's stop, signals and the coordinator's liveness.
    fn halt(&mut self) -> Result<Option<Gate>, TransportError> {
        let state = *self.control.poll()?;
        if state.stop {
            return Ok(Some(Gate::Stop));
        }
        if self.endpoint.termination_requested() {
            tracing::info!(island = self.id, "termination requested");
            return Ok(Some(Gate::Stop));
        }
        if self.last_liveness.elapsed() >= LIVENESS_EVERY {
            self.last_liveness = Instant::now();
            match self.endpoint.coordinator_status()? {
                CoordinatorStatus::Alive => self.coordinator_seen = true,
                CoordinatorStatus::Dead => return Ok(Some(Gate::Leave)),
                CoordinatorStatus::Missing if self.coordinator_seen || self.started.elapsed() > self.join_timeout => {
                    return Ok(Some(Gate::Leave));
                }
                CoordinatorStatus::Missing => {}
            }
        }
        Ok(None)
    }
}

/// Groups received migrants into batches by (source island, epoch), in the order the
/// batches were first seen.
fn batches(received: Vec<crate::Migrant>) -> Vec<Arrival> {
    let mut out: Vec<Arrival> = Vec::new();
    for m in received {
        match out.iter_mut().find(|a| (a.from, a.epoch) == (m.island, m.epoch)) {
            Some(a) => a.genomes.push(m.genome),
            None => {
                out.push(Arrival { from: m.island, epoch: m.epoch, generation: m.generation, genomes: vec![m.genome] })
            }
        }
    }
    out
}

impl Link for IpcLink {
    fn has_targets(&self) -> bool {
        self.sender.is_some()
    }

    fn send(&mut self, epoch: u64, generation: u64, emigrants: &[Individual]) -> Result<(), LoopError> {
        let Some(sender) = self.sender.as_mut() else { return Ok(()) };
        // The wire carries finite numbers only; the receiver re-evaluates anyway.
        let finite = |v: f64| if v.is_finite() { v } else { f64::MAX };
        let batch: Vec<Emigrant<'_>> = emigrants
            .iter()
            .map(|m| Emigrant {
                genome: &m.genome,
                objective: finite(m.evaluation.objective),
                violation: finite(m.evaluation.violation),
                feasible: m.evaluation.feasible,
            })
            .collect();
        sender.send_batch(epoch, generation, &batch)?;
        Ok(())
    }

    fn poll(&mut self) -> Result<Vec<Arrival>, LoopError> {
        let Input::Async(receiver) = &mut self.input else { return Ok(Vec::new()) };
        let mut received = Vec::new();
        while let Some(r) = receiver.receive()? {
            match r {
                Received::Accepted(m) => received.push(m),
                Received::Rejected(rejection) => {
                    self.rejected += 1;
                    tracing::debug!(island = self.id, ?rejection, "migrant rejected");
                }
            }
        }
        Ok(batches(received))
    }

    fn try_epoch(&mut self, epoch: u64) -> Result<Option<Vec<Arrival>>, LoopError> {
        let dead = self.control.state().dead;
        let Input::Sync(inbox) = &mut self.input else { unreachable!("synchronous input") };
        inbox.stash().set_dead_islands(dead);
        let Some(migrants) = inbox.try_take(epoch)? else { return Ok(None) };
        self.rejected += inbox.take_rejections().len() as u64;
        Ok(Some(batches(migrants)))
    }

    fn control(&mut self) -> Result<Control, LoopError> {
        let halt = self.halt()?;
        Ok(Control { halt, epoch_limit: self.control.state().epoch_limit })
    }

    fn wait(&mut self, timeout: Duration) -> Result<(), LoopError> {
        self.wake.wait(timeout)?;
        Ok(())
    }

    fn take_rejected(&mut self) -> u64 {
        std::mem::take(&mut self.rejected)
    }

    fn taken(&mut self, batch: &Taken) -> Result<(), LoopError> {
        (self.recorder)(batch)
    }
}
