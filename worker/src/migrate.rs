//! The shared-memory [`Migrator`] of a worker: migrants to and from the island's
//! neighbours, the coordinator's control state, signals and the coordinator's
//! liveness, all through `skyisles-transport`.
//!
//! Asynchronous migration: every `migration_interval` generations the island sends a
//! batch of emigrants to its out-neighbours and takes whatever batches have arrived,
//! never waiting. Synchronous migration: at the end of epoch `e` the island sends its
//! batch tagged `e`, then waits for the epoch-`e` batch of every live in-neighbour and
//! takes them in a fixed order (source island, then batch position); it starts epoch
//! `e + 1` only when the coordinator's `epoch_limit` allows.
//!
//! Migrants are re-evaluated on receipt: the receiver trusts no objective it is sent.

use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use skyisles_evolve::{Gate, Individual, Island, LoopError, MigrationStatus, Migrator, Problem, UavProblem};
use skyisles_transport::{
    ControlReceiver, CoordinatorStatus, Emigrant, Endpoint, EpochInbox, MigrantReceiver, MigrantSender, Received,
    WakeListener,
};

use crate::WorkerPlan;
use crate::records::{MigrationRecord, RecordWriter};

/// How often the coordinator's liveness is checked.
const LIVENESS_EVERY: Duration = Duration::from_millis(250);
/// How long a worker waits for the coordinator to acknowledge its final report.
const FINAL_ACK_TIMEOUT: Duration = Duration::from_secs(2);
/// Sleep of an idle worker between checks.
const IDLE_WAIT: Duration = Duration::from_millis(50);

enum Input {
    Async(MigrantReceiver),
    Sync(EpochInbox),
}

/// Migration and control of one island over the run's shared memory.
pub struct IpcMigrator<'p> {
    plan: &'p WorkerPlan,
    id: u32,
    endpoint: Endpoint,
    wake: WakeListener,
    control: ControlReceiver,
    sender: Option<MigrantSender>,
    input: Input,
    migrations: RecordWriter,
    status: MigrationStatus,
    last_liveness: Instant,
    started: Instant,
    join_timeout: Duration,
    coordinator_seen: bool,
}

impl<'p> IpcMigrator<'p> {
    /// Opens island `id`'s ports on `endpoint`; `sync` chooses epoch-synchronous
    /// migration from `epoch` on; `counters` are the migrants in, out and rejected so far.
    #[allow(clippy::too_many_arguments)]
    pub fn open(
        plan: &'p WorkerPlan,
        id: u32,
        endpoint: Endpoint,
        problem: &UavProblem,
        sync: bool,
        join_timeout: Duration,
        epoch: u64,
        counters: [u64; 3],
    ) -> anyhow::Result<Self> {
        let genome_len = problem.dimension();
        let wake = endpoint.wake_listener()?;
        let control = endpoint.control_receiver()?;
        let targets = plan.targets(id);
        let sender = if targets.is_empty() { None } else { Some(endpoint.migrant_sender(id, genome_len, &targets)?) };
        let receiver = endpoint.migrant_receiver(&plan.sources(id), genome_len)?;
        let input = if sync { Input::Sync(EpochInbox::new(receiver, epoch)) } else { Input::Async(receiver) };
        let migrations = RecordWriter::append(&plan.migrations_path(id)).context("migrations file")?;
        let now = Instant::now();
        let [migrants_in, migrants_out, migrants_rejected] = counters;
        Ok(Self {
            plan,
            id,
            endpoint,
            wake,
            control,
            sender,
            input,
            migrations,
            status: MigrationStatus { epoch, epoch_completed: false, migrants_in, migrants_out, migrants_rejected },
            last_liveness: now - LIVENESS_EVERY,
            started: now,
            join_timeout,
            coordinator_seen: false,
        })
    }

    /// Handles the control state, signals and the coordinator's liveness: `Some`
    /// when the island must stop ([`Gate::Stop`]) or leave ([`Gate::Leave`]).
    fn check(&mut self) -> anyhow::Result<Option<Gate>> {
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

    fn interval(&self) -> u64 {
        self.plan.migration.interval
    }

    /// Whether the island must wait before its next generation: the generation limit
    /// is reached, or (synchronously, at an epoch's start) the coordinator's epoch
    /// limit.
    fn must_wait(&self, generation: u64) -> bool {
        if generation >= self.plan.max_generations {
            return true;
        }
        let epoch_start = generation == self.status.epoch * self.interval();
        matches!(self.input, Input::Sync(_)) && epoch_start && self.status.epoch >= self.control.state().epoch_limit
    }

    fn emigrate(&mut self, island: &mut Island, epoch: u64) -> anyhow::Result<()> {
        let Some(sender) = self.sender.as_mut() else { return Ok(()) };
        let chosen = island.emigrants(self.plan.migration.migrants as usize, &self.plan.migration.selection);
        if chosen.is_empty() {
            return Ok(());
        }
        // The wire carries finite numbers only; the receiver re-evaluates anyway.
        let finite = |v: f64| if v.is_finite() { v } else { f64::MAX };
        let batch: Vec<Emigrant<'_>> = chosen
            .iter()
            .map(|m| Emigrant {
                genome: &m.genome,
                objective: finite(m.evaluation.objective),
                violation: finite(m.evaluation.violation),
                feasible: m.evaluation.feasible,
            })
            .collect();
        sender.send_batch(epoch, island.generation(), &batch)?;
        self.status.migrants_out += batch.len() as u64;
        Ok(())
    }

    fn immigrate_async(&mut self, island: &mut Island, problem: &dyn Problem) -> anyhow::Result<()> {
        let Input::Async(receiver) = &mut self.input else { return Ok(()) };
        let mut received = Vec::new();
        while let Some(r) = receiver.receive()? {
            match r {
                Received::Accepted(m) => received.push(m),
                Received::Rejected(rejection) => {
                    self.status.migrants_rejected += 1;
                    tracing::debug!(island = self.id, ?rejection, "migrant rejected");
                }
            }
        }
        self.take(island, problem, received)
    }

    /// Immigrates received migrants batch by batch (source island, epoch), in order.
    fn take(
        &mut self,
        island: &mut Island,
        problem: &dyn Problem,
        received: Vec<skyisles_transport::Migrant>,
    ) -> anyhow::Result<()> {
        if received.is_empty() {
            return Ok(());
        }
        let mut batches: Vec<((u32, u64), Vec<skyisles_transport::Migrant>)> = Vec::new();
        for m in received {
            let key = (m.island, m.epoch);
            match batches.iter_mut().find(|(k, _)| *k == key) {
                Some((_, batch)) => batch.push(m),
                None => batches.push((key, vec![m])),
            }
        }
        let time_s = unix_now_s() - self.plan.started_unix_s;
        for ((from, _), batch) in batches {
            let generation = batch[0].generation;
            let migrants: Vec<Individual> =
                batch.into_iter().map(|m| Individual::evaluated(problem, m.genome)).collect();
            let objective = migrants.iter().map(|m| m.evaluation.objective).fold(f64::INFINITY, f64::min);
            let stats = island.immigrate(&migrants, &self.plan.migration.replacement);
            self.status.migrants_in += stats.accepted as u64;
            self.status.migrants_rejected += stats.malformed as u64;
            self.migrations.write(&MigrationRecord {
                time_s,
                from,
                to: self.id,
                generation,
                objective,
                accepted: stats.accepted as u32,
            })?;
        }
        self.migrations.flush()?;
        Ok(())
    }

    /// Synchronous mode: waits for every live in-neighbour's batch of `epoch` and
    /// immigrates them. `Some(..)` when the wait was cut short (see [`Self::check`]).
    fn await_epoch(&mut self, island: &mut Island, problem: &dyn Problem, epoch: u64) -> anyhow::Result<Option<Gate>> {
        loop {
            if let Some(gate) = self.check()? {
                return Ok(Some(gate));
            }
            let dead = self.control.state().dead;
            let Input::Sync(inbox) = &mut self.input else { unreachable!("synchronous input") };
            inbox.stash().set_dead_islands(dead);
            if let Some(migrants) = inbox.try_take(epoch)? {
                self.status.migrants_rejected += inbox.take_rejections().len() as u64;
                self.take(island, problem, migrants)?;
                return Ok(None);
            }
            self.wake.wait(IDLE_WAIT)?;
        }
    }

    fn migrate_sync(&mut self, island: &mut Island, problem: &dyn Problem) -> anyhow::Result<Gate> {
        let generation = island.generation();
        let epoch = self.status.epoch;
        if generation == (epoch + 1) * self.interval() {
            self.emigrate(island, epoch)?;
            if let Some(gate) = self.await_epoch(island, problem, epoch)? {
                return Ok(gate);
            }
        } else if generation < self.plan.max_generations {
            return Ok(Gate::Step);
        }
        // The epoch is complete (or cut short by the generation limit).
        self.status.epoch += 1;
        self.status.epoch_completed = true;
        Ok(Gate::Step)
    }

    fn migrate_async(&mut self, island: &mut Island, problem: &dyn Problem) -> anyhow::Result<Gate> {
        let generation = island.generation();
        let interval = self.interval();
        if generation % interval == 0 {
            self.emigrate(island, generation / interval - 1)?;
            self.status.epoch = generation / interval;
            self.status.epoch_completed = true;
        }
        self.immigrate_async(island, problem)?;
        Ok(Gate::Step)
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
                return Ok(false);
            }
            self.wake.wait(IDLE_WAIT)?;
        }
        bail!("the coordinator did not acknowledge the final report within {FINAL_ACK_TIMEOUT:?}")
    }
}

impl Migrator for IpcMigrator<'_> {
    fn gate(&mut self, island: &Island) -> Result<Gate, LoopError> {
        loop {
            if let Some(gate) = self.check()? {
                return Ok(gate);
            }
            if !self.must_wait(island.generation()) {
                return Ok(Gate::Step);
            }
            self.wake.wait(IDLE_WAIT)?;
        }
    }

    fn migrate(&mut self, island: &mut Island, problem: &dyn Problem) -> Result<Gate, LoopError> {
        self.status.epoch_completed = false;
        let gate = match self.input {
            Input::Async(_) => self.migrate_async(island, problem)?,
            Input::Sync(_) => self.migrate_sync(island, problem)?,
        };
        Ok(gate)
    }

    fn status(&self) -> MigrationStatus {
        self.status
    }
}

fn unix_now_s() -> f64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_secs_f64()).unwrap_or(0.0)
}
