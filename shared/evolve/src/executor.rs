//! The one loop that advances an island, after argmin's `Executor`: it steps the
//! island, applies the stop criteria, lets a [`Migrator`] exchange individuals
//! between generations, and tells its [`Observer`]s (history rows, progress reports,
//! checkpoints) what happened. The single-island driver ([`run`](crate::run)), the
//! worker process and the in-process [archipelago](crate::archipelago) all run
//! this loop; none keeps one of its own.
//!
//! One iteration: ask the migrator whether to step ([`Migrator::gate`]: a
//! synchronous migrator waits at its epoch barrier there, a remote-controlled one
//! reports a stop request); step; tell the observers ([`Observer::stepped`]); let
//! the migrator exchange individuals ([`Migrator::migrate`]); tell the observers
//! again ([`Observer::migrated`]); then apply the local stop criteria, if any.

use std::error::Error as StdError;
use std::time::{Duration, Instant};

use crate::island::Island;
use crate::problem::Problem;
use crate::stop::{StopCriteria, StopReason, StopTracker};

/// The error an observer or migrator fails with (their own I/O or transport errors).
pub type LoopError = Box<dyn StdError + Send + Sync>;

/// Why the loop ended.
#[derive(Debug, Clone, PartialEq)]
pub enum Ending {
    /// A local stop criterion was met.
    Criteria(StopReason),
    /// The migrator was told to stop (a coordinator's stop, a signal); the island
    /// ends normally.
    Requested,
    /// The migrator lost its peers (a coordinator gone); the island leaves at once.
    Abandoned,
}

/// What the migrator lets the loop do next.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Gate {
    /// Step one generation.
    Step,
    /// Stop normally ([`Ending::Requested`]).
    Stop,
    /// Leave at once ([`Ending::Abandoned`]).
    Leave,
}

/// Migration counters of an island, for reports and records.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct MigrationStatus {
    /// Migration epochs completed.
    pub epoch: u64,
    /// Whether the last [`Migrator::migrate`] completed an epoch.
    pub epoch_completed: bool,
    /// Immigrants accepted.
    pub migrants_in: u64,
    /// Emigrants sent.
    pub migrants_out: u64,
    /// Immigrants rejected (malformed, or refused by the transport).
    pub migrants_rejected: u64,
}

/// Exchanges individuals between this island and others.
pub trait Migrator {
    /// Before each generation: whether to step. A synchronous migrator blocks here
    /// until its epoch may start; one run by a coordinator reports its stop requests.
    fn gate(&mut self, island: &Island) -> Result<Gate, LoopError>;

    /// After each generation: send emigrants and take immigrants as due (a
    /// synchronous migrator waits for its in-neighbours' batches of the epoch).
    fn migrate(&mut self, island: &mut Island, problem: &dyn Problem) -> Result<Gate, LoopError>;

    /// The counters so far.
    fn status(&self) -> MigrationStatus;

    /// Whether the loop has been told to end (its next [`gate`](Self::gate) would not
    /// step): asked by a generation that would otherwise wait. Default: never.
    fn interrupted(&mut self) -> bool {
        false
    }
}

impl<M: Migrator + ?Sized> Migrator for &mut M {
    fn gate(&mut self, island: &Island) -> Result<Gate, LoopError> {
        (**self).gate(island)
    }

    fn migrate(&mut self, island: &mut Island, problem: &dyn Problem) -> Result<Gate, LoopError> {
        (**self).migrate(island, problem)
    }

    fn status(&self) -> MigrationStatus {
        (**self).status()
    }

    fn interrupted(&mut self) -> bool {
        (**self).interrupted()
    }
}

/// A migrator for an island alone: it never stops the loop and exchanges nothing.
#[derive(Debug, Clone, Copy, Default)]
pub struct Isolated;

impl Migrator for Isolated {
    fn gate(&mut self, _island: &Island) -> Result<Gate, LoopError> {
        Ok(Gate::Step)
    }

    fn migrate(&mut self, _island: &mut Island, _problem: &dyn Problem) -> Result<Gate, LoopError> {
        Ok(Gate::Step)
    }

    fn status(&self) -> MigrationStatus {
        MigrationStatus::default()
    }
}

/// What an observer is shown.
#[derive(Debug, Clone, Copy)]
pub struct View<'a> {
    /// The island after the event.
    pub island: &'a Island,
    /// The migrator's counters.
    pub migration: MigrationStatus,
    /// Wall time since the loop started.
    pub elapsed: Duration,
}

/// Watches the loop; every hook has an empty default.
pub trait Observer {
    /// Before the first generation (the initial or resumed population).
    fn started(&mut self, _view: &View<'_>) -> Result<(), LoopError> {
        Ok(())
    }

    /// After each generation, before migration.
    fn stepped(&mut self, _view: &View<'_>) -> Result<(), LoopError> {
        Ok(())
    }

    /// After each generation's migration.
    fn migrated(&mut self, _view: &View<'_>) -> Result<(), LoopError> {
        Ok(())
    }

    /// Once, when the loop has ended.
    fn finished(&mut self, _view: &View<'_>, _ending: &Ending) -> Result<(), LoopError> {
        Ok(())
    }
}

impl<O: Observer + ?Sized> Observer for &mut O {
    fn started(&mut self, view: &View<'_>) -> Result<(), LoopError> {
        (**self).started(view)
    }

    fn stepped(&mut self, view: &View<'_>) -> Result<(), LoopError> {
        (**self).stepped(view)
    }

    fn migrated(&mut self, view: &View<'_>) -> Result<(), LoopError> {
        (**self).migrated(view)
    }

    fn finished(&mut self, view: &View<'_>, ending: &Ending) -> Result<(), LoopError> {
        (**self).finished(view, ending)
    }
}

/// What the loop hands back.
#[derive(Debug)]
pub struct Finished {
    /// The island as it ended.
    pub island: Island,
    /// Why it ended.
    pub ending: Ending,
    /// The migrator's counters at the end.
    pub migration: MigrationStatus,
    /// Wall time of the loop.
    pub elapsed: Duration,
}

/// Owns the loop of one island.
pub struct Executor<'a> {
    problem: &'a dyn Problem,
    island: Island,
    stop: Option<StopTracker>,
    migrator: Box<dyn Migrator + 'a>,
    observers: Vec<Box<dyn Observer + 'a>>,
    started: Instant,
}

impl<'a> Executor<'a> {
    /// An executor for `island` on `problem`: no stop criteria, no migration, no
    /// observers yet.
    pub fn new(problem: &'a dyn Problem, island: Island) -> Self {
        Self {
            problem,
            island,
            stop: None,
            migrator: Box::new(Isolated),
            observers: Vec::new(),
            started: Instant::now(),
        }
    }

    /// Applies `criteria` to the island's own best after every generation (and to
    /// the population it starts from).
    pub fn stop_when(mut self, criteria: StopCriteria) -> Self {
        self.stop = Some(StopTracker::new(criteria));
        self
    }

    /// Exchanges individuals through `migrator`.
    pub fn migrate_with(mut self, migrator: impl Migrator + 'a) -> Self {
        self.migrator = Box::new(migrator);
        self
    }

    /// Attaches an observer; observers are told in the order attached.
    pub fn observe(mut self, observer: impl Observer + 'a) -> Self {
        self.observers.push(Box::new(observer));
        self
    }

    fn tell(&mut self, event: impl Fn(&mut dyn Observer, &View<'_>) -> Result<(), LoopError>) -> Result<(), LoopError> {
        let view = View { island: &self.island, migration: self.migrator.status(), elapsed: self.started.elapsed() };
        for o in &mut self.observers {
            event(o.as_mut(), &view)?;
        }
        Ok(())
    }

    fn criteria_met(&mut self) -> Option<StopReason> {
        let island = &self.island;
        let elapsed = self.started.elapsed();
        self.stop.as_mut()?.observe(island.generation(), island.best_score(), island.evaluations(), elapsed)
    }

    /// Runs the loop until a stop criterion, the migrator or an error ends it.
    /// Observers are told `finished` whenever the loop ends without an error.
    pub fn run(mut self) -> Result<Finished, LoopError> {
        self.started = Instant::now();
        self.tell(|o, v| o.started(v))?;
        let ending = loop {
            if let Some(reason) = self.criteria_met() {
                break Ending::Criteria(reason);
            }
            match self.migrator.gate(&self.island)? {
                Gate::Step => {}
                Gate::Stop => break Ending::Requested,
                Gate::Leave => break Ending::Abandoned,
            }
            {
                // A generation that would wait gives up once the loop is ending: the
                // migrator halts it, or the time limit has passed.
                let limit = self.stop.as_ref().and_then(|s| s.criteria().time_limit);
                let (started, migrator) = (self.started, std::cell::RefCell::new(&mut self.migrator));
                let interrupt = || limit.is_some_and(|l| started.elapsed() >= l) || migrator.borrow_mut().interrupted();
                self.island.step_interruptible(self.problem, Some(&interrupt));
            }
            self.tell(|o, v| o.stepped(v))?;
            let after = self.migrator.migrate(&mut self.island, self.problem)?;
            self.tell(|o, v| o.migrated(v))?;
            match after {
                Gate::Step => {}
                Gate::Stop => break Ending::Requested,
                Gate::Leave => break Ending::Abandoned,
            }
        };
        self.tell(|o, v| o.finished(v, &ending))?;
        Ok(Finished { migration: self.migrator.status(), elapsed: self.started.elapsed(), island: self.island, ending })
    }
}
