//! One island of a run in this process: the plan's island on the evolve crate's
//! [`Executor`], with the [`EpochMigrator`] over the shared-memory [`IpcLink`]
//! (migrants, the coordinator's control, signals, the coordinator's liveness) and three observers: the history
//! file, the progress reports and the checkpoints.
//!
//! Reports: asynchronous islands report on improvement, every [`REPORT_EVERY`]
//! generations and at the generation limit; synchronous islands report exactly once
//! per epoch, which is what the coordinator's deterministic stop decision reads.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::Context;
use skyisles_evolve::{
    Ending, EpochMigrator, Executor, Island, LoopError, MigrationStatus, Observer, Problem, Score, Taken, UavProblem,
    View,
};
use skyisles_transport::{Endpoint, FINAL_ACK_TIMEOUT, FinalAck, IpcLink, Ports, Progress, ProgressSender, Role};

use crate::WorkerPlan;
use crate::checkpoint::{self, Checkpoint, Owner};
use skyisles_output::{HistoryRecord, MigrationRecord, RecordWriter};

/// Why the worker ended.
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

/// Runs island `id` of `plan` until stopped.
pub fn run(plan: &WorkerPlan, id: u32, resume: bool, join_timeout: Duration) -> anyhow::Result<Exit> {
    let problem = plan.problem().map_err(|e| anyhow::anyhow!(e))?;
    let genome_len = problem.dimension();
    let space = plan.space()?;
    let endpoint = Endpoint::open(&space, Role::Worker(id))?;
    let progress = endpoint.progress_sender(id, genome_len)?;

    let config = &plan.islands[id as usize];
    yield_to_climbs(plan, id);
    let owner = Owner { run_id: &plan.run_id, island: id, algorithm: config.algorithm.name() };
    let checkpoint_path = plan.checkpoint_path(id);
    let resumed = match resume.then(|| checkpoint::read(&checkpoint_path, owner)).transpose()?.flatten() {
        None => None,
        Some(Ok(c)) => match Island::resume(config, c.island) {
            Ok(island) => {
                let status = MigrationStatus {
                    epoch: c.epoch,
                    epoch_completed: false,
                    migrants_in: c.migrants_in,
                    migrants_out: c.migrants_out,
                    migrants_rejected: c.migrants_rejected,
                };
                Some((island, status))
            }
            Err(e) => {
                tracing::warn!(island = id, "checkpoint refused ({e}); starting the island afresh");
                None
            }
        },
        Some(Err(e)) => {
            tracing::warn!(
                island = id,
                "{}: checkpoint refused: {e}; starting the island afresh",
                checkpoint_path.display()
            );
            None
        }
    };
    if let Some((island, ..)) = &resumed {
        tracing::info!(island = id, generation = island.generation(), "resuming from the checkpoint");
    }
    let from_checkpoint = resumed.is_some();
    let (island, status) = match resumed {
        Some(r) => r,
        None => (Island::new(&problem, config.clone(), plan.seed, u64::from(id))?, MigrationStatus::default()),
    };
    // A resumed island of a synchronous run has missed its neighbours' batches: it
    // migrates asynchronously from now on, and the coordinator no longer has anyone
    // wait for it.
    let sync = plan.migration.sync && !resume;
    let ports = Ports {
        island: id,
        targets: plan.targets(id),
        sources: plan.sources(id),
        genome_len,
        sync_from: sync.then_some(status.epoch),
        join_timeout,
    };
    let mut migrations = RecordWriter::append(&plan.migrations_path(id)).context("migrations file")?;
    let started_unix_s = plan.started_unix_s;
    let record = move |batch: &Taken| -> Result<(), LoopError> {
        migrations.write(&MigrationRecord {
            time_s: skyisles_output::stamp::unix_now_s() - started_unix_s,
            from: batch.from,
            to: id,
            generation: batch.generation,
            objective: batch.objective,
            accepted: batch.accepted as u32,
        })?;
        Ok(migrations.flush()?)
    };
    let link = IpcLink::open(endpoint, ports, Box::new(record))?;
    let mut migrator = EpochMigrator::new(link, plan.migration.clone(), sync, plan.max_generations, status);
    let history = HistoryFile {
        id,
        out: RecordWriter::append(&plan.history_path(id)).context("history file")?,
        skip_start: from_checkpoint,
        started_unix_s,
        time_s: 0.0,
    };
    let mut checkpoints =
        Checkpoints { path: checkpoint_path.clone(), owner, last: Instant::now(), every: CHECKPOINT_EVERY, history };
    let mut reports = Reports { id, progress, sync, max_generations: plan.max_generations, reported_best: None };
    tracing::info!(island = id, algorithm = config.algorithm.name(), sync, resumed = from_checkpoint, "worker started");

    let finished = Executor::new(&problem, island)
        .migrate_with(&mut migrator)
        .observe(&mut checkpoints)
        .observe(&mut reports)
        .run()
        .map_err(|e| anyhow::anyhow!(e))?;
    // After the coordinator's stop nobody resumes the island, and a large state would
    // only delay the exit; leaving for any other reason (a signal, the coordinator
    // gone), the checkpoint is what a respawn resumes from.
    if !migrator.link().coordinator_stopped() {
        checkpoints.write(&finished.island, finished.migration)?;
    }
    match finished.ending {
        Ending::Abandoned => Ok(Exit::CoordinatorGone),
        Ending::Requested | Ending::Criteria(_) => match migrator.link().await_final_ack()? {
            FinalAck::Held => {
                tracing::info!(island = id, generation = finished.island.generation(), "stopped");
                Ok(Exit::Stopped)
            }
            FinalAck::CoordinatorGone => Ok(Exit::CoordinatorGone),
            FinalAck::TimedOut => {
                anyhow::bail!("the coordinator did not acknowledge the final report within {FINAL_ACK_TIMEOUT:?}")
            }
        },
    }
}

/// How much lower (in nice levels) an island without climbs runs than one with them.
const CLIMB_PRIORITY: libc::c_int = 10;

/// In a run with a memetic island, an island that climbs nothing lowers its CPU priority
/// by [`CLIMB_PRIORITY`]: where the islands' threads outnumber the cores, the memetic
/// island's first climbs (BCD's and SLSQP's own starts, side by side, the run's answer at
/// small N) go first, and the other islands take what they leave (on 2 cores the seed
/// preset's best comes 0.1–0.2 s sooner). Where cores are free it changes nothing. A
/// refusal (a sandbox without `setpriority`) is logged and ignored.
fn yield_to_climbs(plan: &WorkerPlan, id: u32) {
    let climbs = |i: &skyisles_evolve::IslandConfig| i.algorithm.own_starts_climbed_after().is_some();
    if climbs(&plan.islands[id as usize]) || !plan.islands.iter().any(climbs) {
        return;
    }
    // SAFETY: setpriority(2) on this process (who = 0) reads and writes no memory of ours.
    #[allow(unsafe_code)]
    let done = unsafe { libc::setpriority(libc::PRIO_PROCESS, 0, CLIMB_PRIORITY) };
    if done != 0 {
        tracing::debug!(island = id, error = %std::io::Error::last_os_error(), "priority not lowered");
    }
}

/// Appends one history row per generation to the island's `history.csv`.
struct HistoryFile {
    id: u32,
    out: RecordWriter,
    /// A resumed island's starting generation is already in the file.
    skip_start: bool,
    /// The run's start (the plan's), and the time of the last row written: a clock set
    /// back never makes the column go back.
    started_unix_s: f64,
    time_s: f64,
}

impl HistoryFile {
    fn write(&mut self, island: &Island) -> std::io::Result<()> {
        let best = island.best().evaluation;
        let stats = island.statistics();
        self.time_s = self.time_s.max(skyisles_output::stamp::unix_now_s() - self.started_unix_s);
        self.out.write(&HistoryRecord {
            island: self.id,
            generation: island.generation(),
            time_s: self.time_s,
            best_mbit: UavProblem::delivered_mbit_or_zero(best.feasible, best.objective),
            best_feasible: best.feasible,
            mean_fitness: stats.mean_fitness,
            feasible_fraction: stats.feasible_fraction,
            evaluations: island.evaluations(),
        })
    }
}

impl Observer for HistoryFile {
    fn started(&mut self, view: &View<'_>) -> Result<(), LoopError> {
        if !self.skip_start {
            self.write(view.island)?;
        }
        Ok(self.out.flush()?)
    }

    fn stepped(&mut self, view: &View<'_>) -> Result<(), LoopError> {
        Ok(self.write(view.island)?)
    }

    fn migrated(&mut self, view: &View<'_>) -> Result<(), LoopError> {
        if view.migration.epoch_completed || view.island.generation() % REPORT_EVERY == 0 {
            self.out.flush()?;
        }
        Ok(())
    }

    fn finished(&mut self, _view: &View<'_>, _ending: &Ending) -> Result<(), LoopError> {
        Ok(self.out.flush()?)
    }
}

/// Saves the island's whole state at start and every [`CHECKPOINT_EVERY`] (or
/// [`CHECKPOINT_COST_FACTOR`] times the last one's cost, if longer); the worker writes
/// the last one itself when it leaves. It holds the history file: a checkpoint of
/// generation g is written only once the history rows up to g are out of the process
/// (flushed), so a worker killed after it and resumed from it loses no row.
struct Checkpoints<'p> {
    path: PathBuf,
    owner: Owner<'p>,
    last: Instant,
    every: Duration,
    history: HistoryFile,
}

impl Checkpoints<'_> {
    fn write(&mut self, island: &Island, m: MigrationStatus) -> anyhow::Result<()> {
        self.history.out.flush().context("history file")?;
        let started = Instant::now();
        let checkpoint = Checkpoint {
            island: island.snapshot(),
            epoch: m.epoch,
            migrants_in: m.migrants_in,
            migrants_out: m.migrants_out,
            migrants_rejected: m.migrants_rejected,
        };
        checkpoint::write(&self.path, self.owner, &checkpoint)?;
        self.last = Instant::now();
        self.every = CHECKPOINT_EVERY.max((self.last - started) * CHECKPOINT_COST_FACTOR);
        tracing::trace!(
            generation = island.generation(),
            every_ms = self.every.as_millis() as u64,
            "checkpoint written"
        );
        Ok(())
    }
}

impl Observer for Checkpoints<'_> {
    fn started(&mut self, view: &View<'_>) -> Result<(), LoopError> {
        self.history.started(view)?;
        // At once, so a worker killed early is resumed, not restarted.
        Ok(self.write(view.island, view.migration)?)
    }

    fn stepped(&mut self, view: &View<'_>) -> Result<(), LoopError> {
        self.history.stepped(view)
    }

    fn migrated(&mut self, view: &View<'_>) -> Result<(), LoopError> {
        self.history.migrated(view)?;
        if self.last.elapsed() >= self.every {
            self.write(view.island, view.migration)?;
        }
        Ok(())
    }

    fn finished(&mut self, view: &View<'_>, ending: &Ending) -> Result<(), LoopError> {
        self.history.finished(view, ending)
    }
}

/// Sends progress reports to the coordinator: the "ready" report at start, the
/// reports of the loop, and the final report of a normal stop.
struct Reports {
    id: u32,
    progress: ProgressSender,
    sync: bool,
    max_generations: u64,
    reported_best: Option<Score>,
}

impl Reports {
    fn send(&mut self, view: &View<'_>, final_report: bool) -> Result<(), LoopError> {
        let island = view.island;
        let best = island.best();
        let stats = island.statistics();
        let m = view.migration;
        let finite = |v: f64| if v.is_finite() { v } else { f64::MAX };
        let mean = if stats.mean_fitness.is_nan() { f64::INFINITY } else { stats.mean_fitness };
        let report = Progress {
            island: self.id,
            generation: island.generation(),
            epoch: m.epoch,
            evaluations: island.evaluations(),
            migrants_in: m.migrants_in,
            migrants_out: m.migrants_out,
            migrants_rejected: m.migrants_rejected,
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
        self.reported_best = Some(island.best_score());
        Ok(())
    }

    /// Whether the island's best improved since the last report.
    fn improved(&self, island: &Island) -> bool {
        self.reported_best.is_none_or(|r| island.best_score().improves_on(r, 0.0))
    }
}

impl Observer for Reports {
    fn started(&mut self, view: &View<'_>) -> Result<(), LoopError> {
        // The "ready" report: every port of this island exists.
        self.send(view, false)
    }

    fn migrated(&mut self, view: &View<'_>) -> Result<(), LoopError> {
        let generation = view.island.generation();
        let due = if self.sync {
            view.migration.epoch_completed
        } else {
            self.improved(view.island) || generation % REPORT_EVERY == 0 || generation >= self.max_generations
        };
        if due { self.send(view, false) } else { Ok(()) }
    }

    fn finished(&mut self, view: &View<'_>, ending: &Ending) -> Result<(), LoopError> {
        if *ending == Ending::Abandoned { Ok(()) } else { self.send(view, true) }
    }
}
