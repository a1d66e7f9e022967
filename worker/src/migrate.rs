//! The shared-memory [`Link`] of a worker: migrants to and from the island's
//! neighbours, the coordinator's control state (stop, epoch limit, dead islands),
//! signals and the coordinator's liveness, all through `skyisles-transport`. The
//! migration protocol itself is the evolve crate's `EpochMigrator`, the same as in the
//! in-process archipelago.

use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use skyisles_evolve::{Arrival, Control, Gate, Individual, Link, LoopError, Taken};
use skyisles_transport::{
    ControlReceiver, CoordinatorStatus, Emigrant, Endpoint, EpochInbox, MigrantReceiver, MigrantSender, Received,
    WakeListener,
};

use crate::WorkerPlan;
use skyisles_output::{MigrationRecord, RecordWriter};

/// How often the coordinator's liveness is checked.
const LIVENESS_EVERY: Duration = Duration::from_millis(250);
/// How long a worker waits for the coordinator to acknowledge its final report.
const FINAL_ACK_TIMEOUT: Duration = Duration::from_secs(2);
/// Sleep of a worker waiting for the coordinator's acknowledgement.
const IDLE_WAIT: Duration = Duration::from_millis(50);

enum Input {
    Async(MigrantReceiver),
    Sync(EpochInbox),
}

/// Island `id`'s link over the run's shared memory.
pub struct IpcLink<'p> {
    plan: &'p WorkerPlan,
    id: u32,
    endpoint: Endpoint,
    wake: WakeListener,
    control: ControlReceiver,
    sender: Option<MigrantSender>,
    input: Input,
    migrations: RecordWriter,
    rejected: u64,
    last_liveness: Instant,
    started: Instant,
    join_timeout: Duration,
    coordinator_seen: bool,
}

impl<'p> IpcLink<'p> {
    /// Opens island `id`'s ports on `endpoint` for genomes of `genome_len`; `sync`
    /// chooses the epoch inbox (from `epoch` on) over the asynchronous receiver.
    pub fn open(
        plan: &'p WorkerPlan,
        id: u32,
        endpoint: Endpoint,
        genome_len: usize,
        sync: bool,
        epoch: u64,
        join_timeout: Duration,
    ) -> anyhow::Result<Self> {
        let wake = endpoint.wake_listener()?;
        let control = endpoint.control_receiver()?;
        let targets = plan.targets(id);
        let sender = if targets.is_empty() { None } else { Some(endpoint.migrant_sender(id, genome_len, &targets)?) };
        let receiver = endpoint.migrant_receiver(&plan.sources(id), genome_len)?;
        let input = if sync { Input::Sync(EpochInbox::new(receiver, epoch)) } else { Input::Async(receiver) };
        let migrations = RecordWriter::append(&plan.migrations_path(id)).context("migrations file")?;
        let now = Instant::now();
        Ok(Self {
            plan,
            id,
            endpoint,
            wake,
            control,
            sender,
            input,
            migrations,
            rejected: 0,
            last_liveness: now - LIVENESS_EVERY,
            started: now,
            join_timeout,
            coordinator_seen: false,
        })
    }

    /// After the final report: waits until the coordinator holds it (true), or is gone
    /// (false).
    pub fn await_final_ack(&mut self, generation: u64) -> anyhow::Result<bool> {
        let deadline = Instant::now() + FINAL_ACK_TIMEOUT;
        while Instant::now() < deadline {
            if self.control.poll()?.finals.contains(self.id) {
                tracing::info!(island = self.id, generation, "stopped");
                return Ok(true);
            }
            if self.endpoint.coordinator_status()? != CoordinatorStatus::Alive {
                // The acknowledgement may have come just before the coordinator left.
                return Ok(self.control.poll()?.finals.contains(self.id));
            }
            self.wake.wait(IDLE_WAIT)?;
        }
        bail!("the coordinator did not acknowledge the final report within {FINAL_ACK_TIMEOUT:?}")
    }

    /// Whether the coordinator has told the islands to stop (nobody resumes them then).
    pub fn coordinator_stopped(&self) -> bool {
        self.control.state().stop
    }

    /// The coordinator's stop, signals and the coordinator's liveness.
    fn halt(&mut self) -> anyhow::Result<Option<Gate>> {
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
fn batches(received: Vec<skyisles_transport::Migrant>) -> Vec<Arrival> {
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

impl Link for IpcLink<'_> {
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
        self.migrations.write(&MigrationRecord {
            time_s: skyisles_output::stamp::unix_now_s() - self.plan.started_unix_s,
            from: batch.from,
            to: self.id,
            generation: batch.generation,
            objective: batch.objective,
            accepted: batch.accepted as u32,
        })?;
        self.migrations.flush()?;
        Ok(())
    }
}
