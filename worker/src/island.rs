//! The worker's loop: step the island, exchange migrants, report progress, obey the
//! coordinator, checkpoint, and leave when told to or when the coordinator is gone.
//!
//! Asynchronous migration: every `migration_interval` generations the island sends a
//! batch of emigrants to its out-neighbours and takes whatever batches have arrived,
//! never waiting. Synchronous migration: at the end of epoch `e` the island sends its
//! batch tagged `e`, then waits for the epoch-`e` batch of every live in-neighbour and
//! takes them in a fixed order (source island, then batch position); it starts epoch
//! `e + 1` only when the coordinator's `epoch_limit` allows. It reports exactly once per
//! epoch, which is what the coordinator's deterministic stop decision reads.
//!
//! Migrants are re-evaluated on receipt: the receiver trusts no objective it is sent.

use std::path::Path;
use std::time::{Duration, Instant};

use crate::WorkerPlan;
use crate::records::{HistoryRecord, MigrationRecord, RecordWriter};
use anyhow::{Context, bail};
use serde::{Deserialize, Serialize};
use skyisles_evolve::{Individual, Island, Problem, Score, UavProblem};
use skyisles_transport::{
    ControlReceiver, CoordinatorStatus, Emigrant, Endpoint, EpochInbox, MigrantReceiver, MigrantSender, Progress,
    ProgressSender, Received, Role, RunId, RunSpace, Sizing, WakeListener,
};

/// Why the loop ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Exit {
    /// Stopped by the coordinator or a signal, after the final report.
    Stopped,
    /// The coordinator died or left.
    CoordinatorGone,
}

/// A progress report is sent at least every this many generations (and on improvement).
const REPORT_EVERY: u64 = 10;
/// How often the island's state is saved, at the most.
const CHECKPOINT_EVERY: Duration = Duration::from_millis(500);
/// The interval between checkpoints is at least this many times what the last one cost,
/// so a large island (the IPSO state at the largest N is hundreds of MB) spends at most
/// about 1/40 = 2.5% of its time checkpointing.
const CHECKPOINT_COST_FACTOR: u32 = 40;
/// How often the coordinator's liveness is checked.
const LIVENESS_EVERY: Duration = Duration::from_millis(250);
/// How long a worker waits for the coordinator to acknowledge its final report.
const FINAL_ACK_TIMEOUT: Duration = Duration::from_secs(2);
/// Sleep of an idle worker between checks.
const IDLE_WAIT: Duration = Duration::from_millis(50);

/// What a checkpoint file holds (bincode, serde); written from [`CheckpointRef`].
#[derive(Debug, Deserialize)]
struct Checkpoint {
    island: Island,
    epoch: u64,
    migrants_in: u64,
    migrants_out: u64,
    migrants_rejected: u64,
}

/// The same fields as [`Checkpoint`], borrowed: saving copies nothing (serde encodes a
/// reference like the value).
#[derive(Serialize)]
struct CheckpointRef<'a> {
    island: &'a Island,
    epoch: u64,
    migrants_in: u64,
    migrants_out: u64,
    migrants_rejected: u64,
}

const BINCODE: bincode::config::Configuration = bincode::config::standard();

fn read_checkpoint(path: &Path) -> anyhow::Result<Option<Checkpoint>> {
    match std::fs::read(path) {
        Ok(bytes) => {
            let (checkpoint, _) = bincode::serde::decode_from_slice(&bytes, BINCODE)
                .with_context(|| format!("{}: not a checkpoint", path.display()))?;
            Ok(Some(checkpoint))
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(e).with_context(|| format!("cannot read {}", path.display())),
    }
}

enum Input {
    Async(MigrantReceiver),
    Sync(EpochInbox),
}

struct Worker<'p> {
    plan: &'p WorkerPlan,
    id: u32,
    problem: UavProblem,
    island: Island,
    endpoint: Endpoint,
    wake: WakeListener,
    control: ControlReceiver,
    progress: ProgressSender,
    sender: Option<MigrantSender>,
    input: Input,
    history: RecordWriter,
    migrations: RecordWriter,
    epoch: u64,
    migrants_in: u64,
    migrants_out: u64,
    migrants_rejected: u64,
    reported_best: Option<Score>,
    last_checkpoint: Instant,
    checkpoint_every: Duration,
    last_liveness: Instant,
    started: Instant,
    join_timeout: Duration,
    coordinator_seen: bool,
    run_started_unix_s: f64,
}

/// Runs island `id` of `plan` until stopped.
pub fn run(plan: &WorkerPlan, id: u32, resume: bool, join_timeout: Duration) -> anyhow::Result<Exit> {
    let problem = plan.problem().map_err(|e| anyhow::anyhow!(e))?;
    let genome_len = problem.dimension();
    let run_id = RunId::new(&plan.run_id)?;
    let space = RunSpace::new(run_id, Sizing::new(plan.island_count(), plan.migration.migrants)?)?;
    let endpoint = Endpoint::open(&space, Role::Worker(id))?;
    let wake = endpoint.wake_listener()?;
    let control = endpoint.control_receiver()?;
    let progress = endpoint.progress_sender(id, genome_len)?;
    let targets = plan.targets(id);
    let sender = if targets.is_empty() { None } else { Some(endpoint.migrant_sender(id, genome_len, &targets)?) };

    let checkpoint = if resume { read_checkpoint(&plan.checkpoint_path(id))? } else { None };
    let resumed = checkpoint.is_some();
    let (island, epoch, counters) = match checkpoint {
        Some(c) => {
            tracing::info!(island = id, generation = c.island.generation(), "resuming from the checkpoint");
            (c.island, c.epoch, (c.migrants_in, c.migrants_out, c.migrants_rejected))
        }
        None => {
            let config = plan.islands[id as usize].clone();
            (Island::new(&problem, config, plan.seed, u64::from(id))?, 0, (0, 0, 0))
        }
    };
    // A resumed island of a synchronous run has missed its neighbours' batches: it
    // migrates asynchronously from now on, and the coordinator no longer has anyone
    // wait for it.
    let receiver = endpoint.migrant_receiver(&plan.sources(id), genome_len)?;
    let input = if plan.migration.sync && !resume {
        Input::Sync(EpochInbox::new(receiver, epoch))
    } else {
        Input::Async(receiver)
    };
    let history = RecordWriter::append(&plan.history_path(id)).context("history file")?;
    let migrations = RecordWriter::append(&plan.migrations_path(id)).context("migrations file")?;
    let now = Instant::now();
    let mut worker = Worker {
        plan,
        id,
        problem,
        island,
        endpoint,
        wake,
        control,
        progress,
        sender,
        input,
        history,
        migrations,
        epoch,
        migrants_in: counters.0,
        migrants_out: counters.1,
        migrants_rejected: counters.2,
        reported_best: None,
        last_checkpoint: now,
        checkpoint_every: CHECKPOINT_EVERY,
        last_liveness: now - LIVENESS_EVERY,
        started: now,
        join_timeout,
        coordinator_seen: false,
        run_started_unix_s: plan.started_unix_s,
    };
    tracing::info!(
        island = id,
        algorithm = worker.island.config().algorithm.name(),
        sync = plan.migration.sync,
        resumed,
        "worker started"
    );
    if !resumed {
        worker.record_history()?;
    }
    // A first checkpoint at once, so a worker killed early is resumed, not restarted.
    worker.checkpoint()?;
    // The "ready" report: every port of this island exists.
    worker.report(false)?;
    let exit = match worker.input {
        Input::Async(_) => worker.run_async(),
        Input::Sync(_) => worker.run_sync(),
    }?;
    worker.finish(exit)
}

impl Worker<'_> {
    fn run_async(&mut self) -> anyhow::Result<Option<Exit>> {
        let interval = self.plan.migration.interval;
        loop {
            if let Some(exit) = self.check()? {
                return Ok(exit);
            }
            if self.island.generation() >= self.plan.max_generations {
                self.wake.wait(IDLE_WAIT)?;
                continue;
            }
            self.step()?;
            let generation = self.island.generation();
            if generation % interval == 0 {
                self.emigrate(generation / interval - 1)?;
                self.epoch = generation / interval;
            }
            self.immigrate_async()?;
            let improved = self.improved();
            if improved || generation % REPORT_EVERY == 0 || generation >= self.plan.max_generations {
                self.report(false)?;
            }
            self.maybe_checkpoint()?;
        }
    }

    /// `Ok(None)` inside means "stop requested": the caller finishes normally.
    fn run_sync(&mut self) -> anyhow::Result<Option<Exit>> {
        let interval = self.plan.migration.interval;
        loop {
            if let Some(exit) = self.check()? {
                return Ok(exit);
            }
            let full_end = (self.epoch + 1) * interval;
            let end = full_end.min(self.plan.max_generations);
            if self.island.generation() >= self.plan.max_generations || self.epoch >= self.control.state().epoch_limit {
                self.wake.wait(IDLE_WAIT)?;
                continue;
            }
            while self.island.generation() < end {
                self.step()?;
                if let Some(exit) = self.check()? {
                    return Ok(exit);
                }
            }
            if end == full_end {
                self.emigrate(self.epoch)?;
                if let Some(exit) = self.await_epoch(self.epoch)? {
                    return Ok(exit);
                }
            }
            self.epoch += 1;
            self.report(false)?;
            self.maybe_checkpoint()?;
        }
    }

    /// Handles the control state, signals and the coordinator's liveness. `Some(None)`:
    /// stop normally; `Some(Some(exit))`: leave at once.
    fn check(&mut self) -> anyhow::Result<Option<Option<Exit>>> {
        let state = *self.control.poll()?;
        if state.stop {
            return Ok(Some(None));
        }
        if self.endpoint.termination_requested() {
            tracing::info!(island = self.id, "termination requested");
            return Ok(Some(None));
        }
        if self.last_liveness.elapsed() >= LIVENESS_EVERY {
            self.last_liveness = Instant::now();
            match self.endpoint.coordinator_status()? {
                CoordinatorStatus::Alive => self.coordinator_seen = true,
                CoordinatorStatus::Dead => return Ok(Some(Some(Exit::CoordinatorGone))),
                CoordinatorStatus::Missing if self.coordinator_seen || self.started.elapsed() > self.join_timeout => {
                    return Ok(Some(Some(Exit::CoordinatorGone)));
                }
                CoordinatorStatus::Missing => {}
            }
        }
        Ok(None)
    }

    fn step(&mut self) -> anyhow::Result<()> {
        self.island.step(&self.problem);
        self.record_history()
    }

    fn record_history(&mut self) -> anyhow::Result<()> {
        let best = self.island.best().evaluation;
        let stats = self.island.statistics();
        self.history.write(&HistoryRecord {
            island: self.id,
            generation: self.island.generation(),
            best_mbit: if best.feasible { UavProblem::delivered_mbit(&best) } else { 0.0 },
            best_feasible: best.feasible,
            mean_fitness: stats.mean_fitness,
            feasible_fraction: stats.feasible_fraction,
            evaluations: self.island.evaluations(),
        })?;
        Ok(())
    }

    /// Whether the island's best improved since the last report.
    fn improved(&self) -> bool {
        let now = self.island.best_score();
        self.reported_best.is_none_or(|r| now.improves_on(r, 0.0))
    }

    fn emigrate(&mut self, epoch: u64) -> anyhow::Result<()> {
        let Some(sender) = self.sender.as_mut() else { return Ok(()) };
        let chosen = self.island.emigrants(self.plan.migration.migrants as usize, &self.plan.migration.selection);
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
        sender.send_batch(epoch, self.island.generation(), &batch)?;
        self.migrants_out += batch.len() as u64;
        Ok(())
    }

    fn immigrate_async(&mut self) -> anyhow::Result<()> {
        let Input::Async(receiver) = &mut self.input else { return Ok(()) };
        let mut received = Vec::new();
        while let Some(r) = receiver.receive()? {
            match r {
                Received::Accepted(m) => received.push(m),
                Received::Rejected(rejection) => {
                    self.migrants_rejected += 1;
                    tracing::debug!(island = self.id, ?rejection, "migrant rejected");
                }
            }
        }
        self.take(received)
    }

    /// Immigrates received migrants batch by batch (source island, epoch), in order.
    fn take(&mut self, received: Vec<skyisles_transport::Migrant>) -> anyhow::Result<()> {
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
        let time_s = unix_now_s() - self.run_started_unix_s;
        for ((from, _), batch) in batches {
            let generation = batch[0].generation;
            let migrants: Vec<Individual> =
                batch.into_iter().map(|m| Individual::evaluated(&self.problem, m.genome)).collect();
            let objective = migrants.iter().map(|m| m.evaluation.objective).fold(f64::INFINITY, f64::min);
            let stats = self.island.immigrate(&migrants, &self.plan.migration.replacement);
            self.migrants_in += stats.accepted as u64;
            self.migrants_rejected += stats.malformed as u64;
            self.migrations.write(&MigrationRecord {
                time_s,
                from,
                to: self.id,
                generation,
                objective,
                accepted: stats.accepted as u32,
            })?;
        }
        Ok(())
    }

    /// Synchronous mode: waits for every live in-neighbour's batch of `epoch` and
    /// immigrates them. `Some(..)` when the wait was cut short (see [`Worker::check`]).
    fn await_epoch(&mut self, epoch: u64) -> anyhow::Result<Option<Option<Exit>>> {
        loop {
            if let Some(exit) = self.check()? {
                return Ok(Some(exit));
            }
            let dead = self.control.state().dead;
            let Input::Sync(inbox) = &mut self.input else { unreachable!("synchronous input") };
            inbox.stash().set_dead_islands(dead);
            if let Some(migrants) = inbox.try_take(epoch)? {
                self.migrants_rejected += inbox.take_rejections().len() as u64;
                self.take(migrants)?;
                return Ok(None);
            }
            self.wake.wait(IDLE_WAIT)?;
        }
    }

    fn report(&mut self, final_report: bool) -> anyhow::Result<()> {
        let best = self.island.best();
        let stats = self.island.statistics();
        let finite = |v: f64| if v.is_finite() { v } else { f64::MAX };
        let mean = if stats.mean_fitness.is_nan() { f64::INFINITY } else { stats.mean_fitness };
        let report = Progress {
            island: self.id,
            generation: self.island.generation(),
            epoch: self.epoch,
            evaluations: self.island.evaluations(),
            migrants_in: self.migrants_in,
            migrants_out: self.migrants_out,
            migrants_rejected: self.migrants_rejected,
            best_objective: finite(best.evaluation.objective),
            best_violation: finite(best.evaluation.violation),
            best_feasible: best.evaluation.feasible,
            mean_objective: mean,
            feasible_fraction: stats.feasible_fraction,
            final_report,
            best_genome: best.genome.clone(),
            ..Progress::default()
        };
        self.progress.send(&report)?;
        self.reported_best = Some(self.island.best_score());
        self.history.flush()?;
        self.migrations.flush()?;
        Ok(())
    }

    fn maybe_checkpoint(&mut self) -> anyhow::Result<()> {
        if self.last_checkpoint.elapsed() >= self.checkpoint_every {
            self.checkpoint()?;
        }
        Ok(())
    }

    /// Saves the island's state (streamed to a temporary file, then renamed over the
    /// last checkpoint) and sets the next interval from what this one cost.
    fn checkpoint(&mut self) -> anyhow::Result<()> {
        use std::io::Write;
        let started = Instant::now();
        let checkpoint = CheckpointRef {
            island: &self.island,
            epoch: self.epoch,
            migrants_in: self.migrants_in,
            migrants_out: self.migrants_out,
            migrants_rejected: self.migrants_rejected,
        };
        let path = self.plan.checkpoint_path(self.id);
        let tmp = self.plan.checkpoint_tmp_path(self.id);
        let written = std::fs::File::create(&tmp).map_err(anyhow::Error::from).and_then(|file| {
            let mut out = std::io::BufWriter::with_capacity(1 << 20, file);
            bincode::serde::encode_into_std_write(&checkpoint, &mut out, BINCODE).context("encoding the checkpoint")?;
            out.flush()?;
            drop(out);
            std::fs::rename(&tmp, &path)?;
            Ok(())
        });
        written.with_context(|| format!("cannot write {}", path.display()))?;
        let cost = started.elapsed();
        self.last_checkpoint = Instant::now();
        self.checkpoint_every = CHECKPOINT_EVERY.max(cost * CHECKPOINT_COST_FACTOR);
        tracing::trace!(
            island = self.id,
            generation = self.island.generation(),
            cost_ms = cost.as_millis() as u64,
            next_in_ms = self.checkpoint_every.as_millis() as u64,
            "checkpoint written"
        );
        Ok(())
    }

    /// Sends the final report and waits until the coordinator holds it.
    fn finish(mut self, exit: Option<Exit>) -> anyhow::Result<Exit> {
        self.history.flush()?;
        self.migrations.flush()?;
        // After the coordinator's stop nobody resumes the island, and a large state
        // would only delay the final report; leaving for any other reason (a signal,
        // the coordinator gone), the checkpoint is what a respawn resumes from.
        if !self.control.state().stop {
            self.checkpoint()?;
        }
        if let Some(exit) = exit {
            return Ok(exit);
        }
        self.report(true)?;
        let deadline = Instant::now() + FINAL_ACK_TIMEOUT;
        while Instant::now() < deadline {
            if self.control.poll()?.finals.contains(self.id) {
                tracing::info!(island = self.id, generation = self.island.generation(), "stopped");
                return Ok(Exit::Stopped);
            }
            if self.endpoint.coordinator_status()? != CoordinatorStatus::Alive {
                // The acknowledgement may have come just before the coordinator left.
                if self.control.poll()?.finals.contains(self.id) {
                    tracing::info!(island = self.id, generation = self.island.generation(), "stopped");
                    return Ok(Exit::Stopped);
                }
                return Ok(Exit::CoordinatorGone);
            }
            self.wake.wait(IDLE_WAIT)?;
        }
        bail!("the coordinator did not acknowledge the final report within {FINAL_ACK_TIMEOUT:?}")
    }
}

fn unix_now_s() -> f64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_secs_f64()).unwrap_or(0.0)
}
