//! An archipelago in one process: one thread per island, each island on its own
//! [`Executor`] with the [`EpochMigrator`] over a [`ChannelLink`], migrants carried by
//! channels along the topology's edges, and one board where the islands post their
//! bests and the global stop is decided (the [`Tally`] the coordinator of worker
//! processes decides with). The same migration settings ([`Migration`]) and the same loop as
//! the multi-process run, so it serves as a library and as the test bed of the
//! migration protocol.
//!
//! Synchronous migration is deterministic: at the end of epoch `e` every island sends
//! its batch, waits for the epoch-`e` batch of each in-neighbour and takes them in
//! source order; the last island to finish epoch `e` applies the stop criteria to the
//! global best of that epoch, and every island stops at that same epoch. Asynchronous
//! migration never waits for a neighbour; the stop criteria follow the slowest island.

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError, Sender};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use crate::algorithm::ConfigError;
use crate::exchange::{Arrival, Control, EpochMigrator, Link};
use crate::executor::{Ending, Executor, Gate, LoopError, MigrationStatus, Observer, View};
use crate::island::{Island, IslandConfig, IslandId, Migrant};
use crate::migration::Migration;
use crate::problem::{Individual, Problem, Score};
use crate::stop::{StopCriteria, StopReason};
use crate::tally::{IslandReport, Tally};

/// How long a blocked island waits before it looks whether the run failed.
const POLL: Duration = Duration::from_millis(50);

/// An archipelago's settings.
#[derive(Debug, Clone, PartialEq)]
pub struct ArchipelagoConfig {
    /// One configuration per island, island `i` at index `i`.
    pub islands: Vec<IslandConfig>,
    /// How migrants move.
    pub migration: Migration,
    /// The global stop criteria (applied to the best over all islands).
    pub stop: StopCriteria,
    /// The run seed; island `i` draws from stream `i` of it.
    pub seed: u64,
}

/// One island's end.
#[derive(Debug, Clone, PartialEq)]
pub struct IslandOutcome {
    /// Its best.
    pub best: Individual,
    /// Generations it completed.
    pub generations: u64,
    /// Evaluations it made.
    pub evaluations: u64,
    /// Its migration counters.
    pub migration: MigrationStatus,
}

/// What an archipelago produced.
#[derive(Debug, Clone, PartialEq)]
pub struct ArchipelagoOutcome {
    /// The best over all islands.
    pub best: Individual,
    /// Why it stopped.
    pub stop: StopReason,
    /// Per island, in island order.
    pub islands: Vec<IslandOutcome>,
    /// Wall time.
    pub elapsed: Duration,
    /// The run's progress: the board's state each time the run's generation advanced.
    pub trace: Vec<Glimpse>,
}

/// Why an archipelago did not run to its stop.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ArchipelagoError {
    /// A setting is out of range.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// An island failed while running.
    #[error("island {island} failed: {reason}")]
    Island {
        /// The island.
        island: IslandId,
        /// What happened.
        reason: String,
    },
}

/// A running archipelago seen from another thread: what the board has decided so far,
/// and a stop on request ([`evolve_watched`]). A front end polls [`Watch::glimpse`]
/// for its progress display, or takes every new generation's state with
/// [`Watch::wait_new`] for a callback, and calls [`Watch::interrupt`] on Ctrl-C.
#[derive(Debug, Default)]
pub struct Watch {
    interrupted: AtomicBool,
    glimpse: Mutex<Glimpse>,
    /// The trace's entries that [`Watch::wait_new`] has not handed out yet.
    news: Mutex<Vec<Glimpse>>,
    arrived: Condvar,
    closed: AtomicBool,
}

/// The board's state as a [`Watch`] shows it.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Glimpse {
    /// The run's generation (the slowest live island's, or the last decided epoch's).
    pub generation: u64,
    /// Evaluations of every island's latest report.
    pub evaluations: u64,
    /// The global best so far (none before the first report).
    pub best: Option<Score>,
    /// Whether the stop is decided.
    pub stopping: bool,
    /// Seconds since the archipelago started.
    pub time_s: f64,
}

impl Watch {
    /// Asks the islands to stop now: each ends its generation and the run returns the
    /// best so far with [`StopReason::Interrupted`] (unless another stop came first).
    pub fn interrupt(&self) {
        self.interrupted.store(true, Ordering::Relaxed);
    }

    /// Whether [`Watch::interrupt`] was called.
    pub fn interrupted(&self) -> bool {
        self.interrupted.load(Ordering::Relaxed)
    }

    /// The latest state.
    pub fn glimpse(&self) -> Glimpse {
        *self.glimpse.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
    }

    /// Every state of the run's trace (one per new generation of the run, or decided
    /// epoch) since the last call, in order; waits up to `timeout` while there is none,
    /// unless the watch is closed.
    pub fn wait_new(&self, timeout: Duration) -> Vec<Glimpse> {
        let news = self.news.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
        let (mut news, _) = self
            .arrived
            .wait_timeout_while(news, timeout, |news| news.is_empty() && !self.closed.load(Ordering::Acquire))
            .unwrap_or_else(|poisoned| poisoned.into_inner());
        std::mem::take(&mut *news)
    }

    /// Says that no more states will come (the run has ended): a [`Watch::wait_new`]
    /// returns at once from now on.
    pub fn close(&self) {
        let _news = self.news.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
        self.closed.store(true, Ordering::Release);
        self.arrived.notify_all();
    }

    fn record(&self, glimpse: Glimpse) {
        self.news.lock().unwrap_or_else(|poisoned| poisoned.into_inner()).push(glimpse);
        self.arrived.notify_all();
    }
}

/// Where islands post their progress and learn of the global stop.
#[derive(Debug)]
struct Board {
    state: Mutex<BoardState>,
    started: Instant,
    watch: Arc<Watch>,
}

#[derive(Debug)]
struct BoardState {
    /// The islands' bests by epoch (synchronous) or generation, and the stop decision.
    tally: Tally<Score>,
    /// An island failed: everyone leaves.
    failed: bool,
    /// What [`ArchipelagoOutcome::trace`] returns.
    trace: Vec<Glimpse>,
    /// Synchronous runs: the generations inside an epoch that some but not every island
    /// has reached, with how many have, their evaluations and their best.
    between: BTreeMap<u64, (usize, u64, Score)>,
}

impl Board {
    /// The state, with the watcher's interrupt applied.
    fn lock(&self) -> MutexGuard<'_, BoardState> {
        let mut state = self.state.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
        if self.watch.interrupted() {
            state.tally.interrupt();
        }
        state
    }

    /// An island's progress: at the end of each epoch (synchronous) or generation.
    /// Islands that wait look at the board again within [`POLL`].
    fn post(&self, report: IslandReport<Score>) {
        let mut state = self.lock();
        state.tally.post(report);
        let tally = &mut state.tally;
        let elapsed = self.started.elapsed();
        let stopping = tally.decide(elapsed).is_some();
        let glimpse = Glimpse {
            generation: tally.generation(),
            evaluations: tally.evaluations(),
            best: tally.leader().map(|l| l.best),
            stopping,
            time_s: elapsed.as_secs_f64(),
        };
        if glimpse.best.is_some() && state.trace.last().is_none_or(|last| last.generation < glimpse.generation) {
            state.trace.push(glimpse);
            self.watch.record(glimpse);
        }
        *self.watch.glimpse.lock().unwrap_or_else(|poisoned| poisoned.into_inner()) = glimpse;
    }

    /// A synchronous run's island ended a generation inside an epoch (its end is
    /// [`Board::post`]ed): once every island has, the run's best at that generation (no
    /// stop is decided there) joins the trace, so a synchronous run's trace has every
    /// generation as an asynchronous run's has.
    fn between_epochs(&self, islands: usize, generation: u64, evaluations: u64, best: Score) {
        let mut state = self.lock();
        let entry = state.between.entry(generation).or_insert((0, 0, best));
        entry.0 += 1;
        entry.1 += evaluations;
        if best.total_cmp(&entry.2).is_lt() {
            entry.2 = best;
        }
        let (count, evaluations, best) = *entry;
        if count < islands {
            return;
        }
        state.between.remove(&generation);
        let glimpse = Glimpse {
            generation,
            evaluations,
            best: Some(best),
            stopping: false,
            time_s: self.started.elapsed().as_secs_f64(),
        };
        if state.trace.last().is_none_or(|last| last.generation < generation) {
            state.trace.push(glimpse);
            self.watch.record(glimpse);
        }
    }

    fn fail(&self) {
        self.lock().failed = true;
    }
}

/// The in-process [`Link`]: channels to the island's out-neighbours, one inbox, and
/// the shared board as the control.
#[derive(Debug)]
pub struct ChannelLink {
    id: IslandId,
    sync: bool,
    targets: Vec<Sender<Arrival>>,
    sources: Vec<IslandId>,
    inbox: Receiver<Arrival>,
    stash: Vec<Arrival>,
    board: Arc<Board>,
}

impl Link for ChannelLink {
    fn has_targets(&self) -> bool {
        !self.targets.is_empty()
    }

    fn send(&mut self, epoch: u64, generation: u64, emigrants: &[Migrant]) -> Result<(), LoopError> {
        let genomes: Vec<Vec<f64>> = emigrants.iter().map(|m| m.genome.clone()).collect();
        for tx in &self.targets {
            // A neighbour that has ended drops its inbox; nothing waits for the batch.
            let _ = tx.send(Arrival { from: self.id, epoch, generation, genomes: genomes.clone() });
        }
        Ok(())
    }

    fn poll(&mut self) -> Result<Vec<Arrival>, LoopError> {
        let mut arrived = std::mem::take(&mut self.stash);
        arrived.extend(self.inbox.try_iter());
        arrived.sort_by_key(|a| (a.from, a.epoch));
        Ok(arrived)
    }

    fn try_epoch(&mut self, epoch: u64) -> Result<Option<Vec<Arrival>>, LoopError> {
        self.stash.extend(self.inbox.try_iter());
        let complete = self.sources.iter().all(|s| self.stash.iter().any(|a| a.epoch == epoch && a.from == *s));
        if !complete {
            return Ok(None);
        }
        let (mut now, later): (Vec<Arrival>, Vec<Arrival>) = self.stash.drain(..).partition(|a| a.epoch == epoch);
        self.stash = later;
        now.sort_by_key(|a| a.from);
        Ok(Some(now))
    }

    fn control(&mut self) -> Result<Control, LoopError> {
        let state = self.board.lock();
        let halt = if state.failed {
            Some(Gate::Leave)
        } else if state.tally.stop().is_some() {
            Some(Gate::Stop)
        } else {
            None
        };
        // Epoch e may start once epochs 0 … e − 1 are decided.
        Ok(Control { halt, epoch_limit: if self.sync { state.tally.next_epoch() + 1 } else { u64::MAX } })
    }

    fn wait(&mut self, timeout: Duration) -> Result<(), LoopError> {
        // Whatever comes first: a batch, or a look at the board again soon.
        match self.inbox.recv_timeout(timeout.min(POLL)) {
            Ok(arrival) => self.stash.push(arrival),
            Err(RecvTimeoutError::Timeout | RecvTimeoutError::Disconnected) => {}
        }
        Ok(())
    }

    fn take_rejected(&mut self) -> u64 {
        0
    }
}

/// Posts an island's progress to the board: once per epoch (synchronous) or once per
/// generation (asynchronous).
#[derive(Debug)]
struct BoardReporter {
    id: IslandId,
    sync: bool,
    islands: usize,
    board: Arc<Board>,
}

impl Observer for BoardReporter {
    fn migrated(&mut self, view: &View<'_>) -> Result<(), LoopError> {
        let island = view.island;
        let generation = island.generation();
        let evaluations = island.evaluations();
        let epoch = match self.sync {
            false => None,
            true if view.migration.epoch_completed => Some(view.migration.epoch - 1),
            true => {
                self.board.between_epochs(self.islands, generation, evaluations, island.best_score());
                return Ok(());
            }
        };
        self.board.post(IslandReport { island: self.id, epoch, generation, evaluations, best: island.best_score() });
        Ok(())
    }
}

/// Runs the archipelago until the global stop criteria end it.
pub fn evolve(
    problem: &(dyn Problem + Sync),
    config: &ArchipelagoConfig,
) -> Result<ArchipelagoOutcome, ArchipelagoError> {
    evolve_watched(problem, config, &Arc::new(Watch::default()))
}

/// [`evolve`], watched from another thread: `watch` shows the progress and stops the
/// run on request.
pub fn evolve_watched(
    problem: &(dyn Problem + Sync),
    config: &ArchipelagoConfig,
    watch: &Arc<Watch>,
) -> Result<ArchipelagoOutcome, ArchipelagoError> {
    let n = config.islands.len();
    if n == 0 {
        return Err(ConfigError::new("islands", "at least one island is needed").into());
    }
    // Every island id fits (below: `as IslandId` cannot truncate).
    IslandId::try_from(n).map_err(|_| ConfigError::new("islands", format!("{n}: too many islands")))?;
    let migration = &config.migration;
    migration.topology.validate(n).map_err(|e| ConfigError::new("migration.topology", e.to_string()))?;
    if migration.interval == 0 {
        return Err(ConfigError::new("migration.interval", "must be at least 1").into());
    }
    let islands: Vec<Island> = config
        .islands
        .iter()
        .enumerate()
        .map(|(i, c)| Island::new(problem, c.clone(), config.seed, i as u64))
        .collect::<Result<_, _>>()?;
    let started = Instant::now();
    let board = Arc::new(Board {
        state: Mutex::new(BoardState {
            tally: Tally::new(n, config.stop.clone(), migration.sync),
            failed: false,
            trace: Vec::new(),
            between: BTreeMap::new(),
        }),
        started,
        watch: Arc::clone(watch),
    });
    let (senders, inboxes): (Vec<Sender<Arrival>>, Vec<Receiver<Arrival>>) = (0..n).map(|_| mpsc::channel()).unzip();
    let max_generations = config.stop.max_generations;
    let links: Vec<ChannelLink> = inboxes
        .into_iter()
        .enumerate()
        .map(|(id, inbox)| ChannelLink {
            id: id as IslandId,
            sync: migration.sync,
            targets: migration.topology.targets(id, n).into_iter().map(|t| senders[t].clone()).collect(),
            sources: migration.topology.sources(id, n).into_iter().map(|s| s as u32).collect(),
            inbox,
            stash: Vec::new(),
            board: Arc::clone(&board),
        })
        .collect();
    drop(senders);
    let finished: Vec<Result<(Island, MigrationStatus), String>> = std::thread::scope(|scope| {
        let handles: Vec<_> = islands
            .into_iter()
            .zip(links)
            .enumerate()
            .map(|(id, (island, link))| {
                let board = Arc::clone(&board);
                let migrator = EpochMigrator::new(
                    link,
                    migration.clone(),
                    migration.sync,
                    max_generations,
                    MigrationStatus::default(),
                );
                let reporter =
                    BoardReporter { id: id as IslandId, sync: migration.sync, islands: n, board: Arc::clone(&board) };
                scope.spawn(move || {
                    let result = Executor::new(problem, island).migrate_with(migrator).observe(reporter).run();
                    if !matches!(&result, Ok(f) if f.ending == Ending::Requested) {
                        board.fail();
                    }
                    result.map(|f| (f.island, f.migration)).map_err(|e| e.to_string())
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap_or_else(|_| Err("the island's thread panicked".into()))).collect()
    });
    let mut outcomes = Vec::with_capacity(n);
    let mut bests = Vec::with_capacity(n);
    for (id, result) in finished.into_iter().enumerate() {
        let (island, migration) =
            result.map_err(|reason| ArchipelagoError::Island { island: id as IslandId, reason })?;
        bests.push(island.best_score());
        outcomes.push(IslandOutcome {
            best: island.best().clone(),
            generations: island.generation(),
            evaluations: island.evaluations(),
            migration,
        });
    }
    let mut state = board.lock();
    let stop = state.tally.stop().cloned().expect("the islands end only at the global stop");
    let trace = std::mem::take(&mut state.trace);
    let winner = (0..n).min_by(|&a, &b| bests[a].total_cmp(&bests[b])).expect("at least one island");
    Ok(ArchipelagoOutcome {
        best: outcomes[winner].best.clone(),
        stop,
        islands: outcomes,
        elapsed: started.elapsed(),
        trace,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::benchmarks::{Benchmark, TestFunction};
    use crate::migration::{Replacement, Selection, Topology};
    use crate::registry::AlgorithmConfig;

    fn config(islands: &[&str], topology: &str, sync: bool, max_generations: u64) -> ArchipelagoConfig {
        let islands = islands
            .iter()
            .map(|name| {
                let mut algorithm = AlgorithmConfig::by_name(name).unwrap();
                algorithm.set_population(20);
                algorithm.set_horizon(max_generations);
                IslandConfig::with_algorithm(algorithm)
            })
            .collect();
        ArchipelagoConfig {
            islands,
            migration: Migration {
                topology: topology.parse::<Topology>().unwrap(),
                interval: 5,
                migrants: 2,
                selection: Selection::Best,
                replacement: Replacement::Worst,
                sync,
            },
            stop: StopCriteria { max_generations, stagnation: 0, ..Default::default() },
            seed: 9,
        }
    }

    fn problem() -> Benchmark {
        Benchmark::new(TestFunction::Rastrigin, 8)
    }

    #[test]
    fn synchronous_runs_are_identical_and_stop_together() {
        let c = config(&["ga", "ipso", "pso"], "ring", true, 60);
        let a = evolve(&problem(), &c).unwrap();
        let b = evolve(&problem(), &c).unwrap();
        assert_eq!(a.stop, StopReason::MaxGenerations { generations: 60 });
        assert_eq!(a.best, b.best);
        assert_eq!(a.islands, b.islands);
        // One trace entry per generation (the epochs' ends decided ones), the best never
        // worse than before; the stop decided at the last.
        assert_eq!(a.trace.iter().map(|g| g.generation).collect::<Vec<_>>(), (1..=60).collect::<Vec<_>>());
        assert_eq!(
            a.trace,
            b.trace.iter().zip(&a.trace).map(|(b, a)| Glimpse { time_s: a.time_s, ..*b }).collect::<Vec<_>>()
        );
        assert!(a.trace.iter().all(|g| g.stopping == (g.generation == 60)));
        assert!(a.trace.windows(2).all(|w| w[1].best.unwrap().value <= w[0].best.unwrap().value));
        assert_eq!(a.trace.last().and_then(|g| g.best).map(|s| s.value), Some(a.best.evaluation.fitness));
        for island in &a.islands {
            assert_eq!(island.generations, 60);
            assert_eq!(island.migration.epoch, 12);
            // Two migrants to the one out-neighbour per epoch.
            assert_eq!(island.migration.migrants_out, 24);
        }
        let best = a.islands.iter().map(|i| i.best.evaluation.objective).fold(f64::INFINITY, f64::min);
        assert_eq!(a.best.evaluation.objective, best);
    }

    #[test]
    fn a_partial_last_epoch_ends_at_the_generation_limit() {
        let a = evolve(&problem(), &config(&["ga", "ga"], "bi-ring", true, 23)).unwrap();
        assert_eq!(a.stop, StopReason::MaxGenerations { generations: 23 });
        assert!(a.islands.iter().all(|i| i.generations == 23 && i.migration.epoch == 5));
    }

    #[test]
    fn migrants_travel_along_the_edges_only() {
        for sync in [true, false] {
            let a = evolve(&problem(), &config(&["ga", "ga", "ga"], "0-1", sync, 40)).unwrap();
            let [zero, one, two] = &a.islands[..] else { panic!("three islands") };
            assert!(zero.migration.migrants_out > 0, "sync {sync}");
            assert_eq!(zero.migration.migrants_in, 0, "sync {sync}");
            assert_eq!(one.migration.migrants_out, 0, "sync {sync}");
            assert_eq!((two.migration.migrants_in, two.migration.migrants_out), (0, 0), "sync {sync}");
            assert!(a.islands.iter().all(|i| i.generations <= 40), "sync {sync}");
        }
    }

    #[test]
    fn an_asynchronous_run_stops_when_the_slowest_island_reaches_the_limit() {
        let a = evolve(&problem(), &config(&["ipso", "pso"], "ring", false, 50)).unwrap();
        assert_eq!(a.stop, StopReason::MaxGenerations { generations: 50 });
        assert!(a.islands.iter().all(|i| i.generations == 50));
    }

    #[test]
    fn stagnation_is_judged_on_the_global_best() {
        let mut c = config(&["ga", "ga"], "ring", true, 5000);
        c.stop.stagnation = 30;
        let a = evolve(&problem(), &c).unwrap();
        assert!(matches!(a.stop, StopReason::Stagnation { .. }), "{:?}", a.stop);
        let generations = a.islands[0].generations;
        assert!(generations < 5000 && a.islands.iter().all(|i| i.generations == generations));
    }

    #[test]
    fn a_watcher_sees_the_progress_and_stops_the_run() {
        for sync in [true, false] {
            let c = config(&["ga", "pso"], "ring", sync, 1_000_000);
            let watch = Arc::new(Watch::default());
            let a = std::thread::scope(|scope| {
                let watcher = scope.spawn(|| {
                    let mut seen = Glimpse::default();
                    while seen.generation < 30 {
                        std::thread::sleep(Duration::from_millis(2));
                        let now = watch.glimpse();
                        assert!(now.generation >= seen.generation, "the generation never goes back");
                        seen = now;
                    }
                    watch.interrupt();
                    seen
                });
                let a = evolve_watched(&problem(), &c, &watch).unwrap();
                (a, watcher.join().unwrap())
            });
            let (a, seen) = a;
            assert_eq!(a.stop, StopReason::Interrupted, "sync {sync}");
            assert!(seen.best.is_some() && !seen.stopping, "sync {sync}: {seen:?}");
            assert!(a.islands.iter().all(|i| i.generations >= 30 && i.generations < 1_000_000), "sync {sync}");
            let best = a.islands.iter().map(|i| i.best.evaluation.objective).fold(f64::INFINITY, f64::min);
            assert_eq!(a.best.evaluation.objective, best, "sync {sync}");
        }
    }

    #[test]
    fn a_watcher_that_takes_the_news_sees_every_state_of_the_trace_in_order() {
        for sync in [true, false] {
            let c = config(&["ga", "pso"], "ring", sync, 80);
            let watch = Arc::new(Watch::default());
            let (a, seen) = std::thread::scope(|scope| {
                let watcher = scope.spawn(|| {
                    let mut seen = Vec::new();
                    loop {
                        let news = watch.wait_new(Duration::from_secs(600));
                        if news.is_empty() {
                            return seen;
                        }
                        seen.extend(news);
                    }
                });
                let a = evolve_watched(&problem(), &c, &watch).unwrap();
                watch.close();
                (a, watcher.join().unwrap())
            });
            assert_eq!(seen, a.trace, "sync {sync}");
            assert!(seen.len() >= 2 && seen.windows(2).all(|w| w[0].generation < w[1].generation), "sync {sync}");
            if sync {
                // One state per generation: the callback sees each of them.
                assert_eq!(seen.last().map(|g| g.generation), Some(80));
            }
        }
    }

    /// A problem that counts its evaluations.
    struct Counted(Benchmark, std::sync::atomic::AtomicU64);

    impl Problem for Counted {
        fn dimension(&self) -> usize {
            self.0.dimension()
        }
        fn evaluate(&self, genome: &[f64]) -> crate::problem::Evaluation {
            self.1.fetch_add(1, Ordering::Relaxed);
            self.0.evaluate(genome)
        }
    }

    #[test]
    fn every_evaluation_is_counted_migrants_included() {
        for sync in [true, false] {
            let counted = Counted(problem(), Default::default());
            let a = evolve(&counted, &config(&["ga", "pso", "ipso"], "full", sync, 40)).unwrap();
            let reported: u64 = a.islands.iter().map(|i| i.evaluations).sum();
            let migrants: u64 = a.islands.iter().map(|i| i.migration.migrants_out).sum();
            assert!(migrants > 0, "sync {sync}");
            assert_eq!(reported, counted.1.load(Ordering::Relaxed), "sync {sync}");
        }
    }

    #[test]
    fn bad_settings_name_the_field() {
        let mut c = config(&["ga"], "0-3", true, 10);
        assert!(matches!(evolve(&problem(), &c), Err(ArchipelagoError::Config(e)) if e.field == "migration.topology"));
        c.migration.topology = Topology::Ring;
        c.migration.interval = 0;
        assert!(matches!(evolve(&problem(), &c), Err(ArchipelagoError::Config(e)) if e.field == "migration.interval"));
        c.islands.clear();
        assert!(matches!(evolve(&problem(), &c), Err(ArchipelagoError::Config(e)) if e.field == "islands"));
    }
}
