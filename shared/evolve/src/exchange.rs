//! The migration protocol of an island, written once: [`EpochMigrator`] is the
//! [`Migrator`] of every runtime, and a [`Link`] is what a runtime supplies (channels
//! between threads, shared memory between processes, a network between hosts).
//!
//! Asynchronous migration: every `interval` generations the island sends a batch of
//! emigrants to its out-neighbours and takes whatever batches have arrived, never
//! waiting. Synchronous migration: at the end of epoch `e` the island sends its batch
//! tagged `e`, then waits for the epoch-`e` batch of every live in-neighbour and takes
//! them in the order the link gives (a fixed order: source island, then position); it
//! starts epoch `e + 1` only when the link's control allows (`epoch_limit`).
//!
//! Migrants are re-evaluated on receipt: an island trusts no objective it is sent.

use std::time::Duration;

use crate::executor::{Gate, LoopError, MigrationStatus, Migrator};
use crate::island::{Island, IslandId, Migrant};
use crate::migration::Migration;
use crate::problem::Problem;

/// How long an island waits on its link before it looks again.
pub const IDLE_WAIT: Duration = Duration::from_millis(50);

/// A batch of genomes from one island, as a link delivers it.
#[derive(Debug, Clone, PartialEq)]
pub struct Arrival {
    /// The sending island.
    pub from: IslandId,
    /// The sender's epoch.
    pub epoch: u64,
    /// The sender's generation when it sent.
    pub generation: u64,
    /// The genomes (not yet evaluated by the receiver).
    pub genomes: Vec<Vec<f64>>,
}

/// One batch taken in, for the link to record.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Taken {
    /// The sending island.
    pub from: IslandId,
    /// The sender's generation when it sent.
    pub generation: u64,
    /// The best objective of the batch, as the receiver evaluated it.
    pub objective: f64,
    /// How many of the batch entered.
    pub accepted: usize,
}

/// What the run's control says.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Control {
    /// Stop ([`Gate::Stop`]) or leave ([`Gate::Leave`]) now; `None` to go on.
    pub halt: Option<Gate>,
    /// Synchronous migration: the first epoch the island may not start yet.
    /// Asynchronous migration: 0 until every island of the run is there (no island
    /// starts before its neighbours can hear it), anything else afterwards.
    pub epoch_limit: u64,
}

/// What a runtime supplies to carry migrants and control.
pub trait Link {
    /// Whether the island has out-neighbours (an island without any selects no
    /// emigrants at all).
    fn has_targets(&self) -> bool;

    /// Sends this island's emigrants of `epoch` to its out-neighbours.
    fn send(&mut self, epoch: u64, generation: u64, emigrants: &[Migrant]) -> Result<(), LoopError>;

    /// Batches that have arrived, without waiting (asynchronous migration).
    fn poll(&mut self) -> Result<Vec<Arrival>, LoopError>;

    /// The epoch-`epoch` batches of every live in-neighbour once all are there, in a
    /// fixed order; `None` while some are missing (synchronous migration).
    fn try_epoch(&mut self, epoch: u64) -> Result<Option<Vec<Arrival>>, LoopError>;

    /// The control state now (stop requests, signals, lost peers, the epoch limit).
    fn control(&mut self) -> Result<Control, LoopError>;

    /// Waits until something may have changed, at most `timeout`.
    fn wait(&mut self, timeout: Duration) -> Result<(), LoopError>;

    /// Migrants the link itself refused since the last call (malformed messages).
    fn take_rejected(&mut self) -> u64;

    /// Records a batch taken in (e.g. as a row of `migrations.csv`).
    fn taken(&mut self, _batch: &Taken) -> Result<(), LoopError> {
        Ok(())
    }
}

/// The migration state machine over any [`Link`].
#[derive(Debug)]
pub struct EpochMigrator<L> {
    link: L,
    migration: Migration,
    sync: bool,
    max_generations: u64,
    status: MigrationStatus,
}

impl<L: Link> EpochMigrator<L> {
    /// Migrates by `migration` over `link` (synchronously when `sync`), never beyond
    /// `max_generations`, from `status` on (zero for a fresh island, a checkpoint's
    /// for a resumed one).
    pub fn new(link: L, migration: Migration, sync: bool, max_generations: u64, status: MigrationStatus) -> Self {
        Self { link, migration, sync, max_generations, status: MigrationStatus { epoch_completed: false, ..status } }
    }

    /// The link.
    pub fn link(&mut self) -> &mut L {
        &mut self.link
    }

    fn interval(&self) -> u64 {
        self.migration.interval
    }

    /// Whether the island must wait before its next generation: the generation limit
    /// is reached, the run has not started (asynchronously), or (synchronously, at an
    /// epoch's start) the epoch limit.
    fn must_wait(&self, generation: u64, control: &Control) -> bool {
        if generation >= self.max_generations {
            return true;
        }
        if !self.sync {
            return generation == 0 && control.epoch_limit == 0;
        }
        let epoch_start = generation == self.status.epoch * self.interval();
        epoch_start && self.status.epoch >= control.epoch_limit
    }

    fn emigrate(&mut self, island: &mut Island, epoch: u64) -> Result<(), LoopError> {
        if !self.link.has_targets() {
            return Ok(());
        }
        let chosen = island.emigrants(self.migration.migrants as usize, &self.migration.selection);
        if chosen.is_empty() {
            return Ok(());
        }
        self.link.send(epoch, island.generation(), &chosen)?;
        self.status.migrants_out += chosen.len() as u64;
        Ok(())
    }

    /// Immigrates batches in the order given.
    fn take(&mut self, island: &mut Island, problem: &dyn Problem, arrivals: Vec<Arrival>) -> Result<(), LoopError> {
        self.status.migrants_rejected += self.link.take_rejected();
        for a in arrivals {
            let migrants = island.evaluate_arrivals(problem, a.genomes);
            let objective = migrants.iter().map(|m| m.evaluation.objective).fold(f64::INFINITY, f64::min);
            let stats = island.immigrate(&migrants, &self.migration.replacement);
            self.status.migrants_in += stats.accepted as u64;
            self.status.migrants_rejected += stats.malformed as u64;
            self.link.taken(&Taken { from: a.from, generation: a.generation, objective, accepted: stats.accepted })?;
        }
        Ok(())
    }

    /// Synchronous: waits for every live in-neighbour's batch of `epoch` and takes
    /// them; `Some(gate)` when the wait was cut short.
    fn await_epoch(
        &mut self,
        island: &mut Island,
        problem: &dyn Problem,
        epoch: u64,
    ) -> Result<Option<Gate>, LoopError> {
        loop {
            if let Some(halt) = self.link.control()?.halt {
                return Ok(Some(halt));
            }
            if let Some(arrivals) = self.link.try_epoch(epoch)? {
                self.take(island, problem, arrivals)?;
                return Ok(None);
            }
            self.link.wait(IDLE_WAIT)?;
        }
    }
}

impl<L: Link> Migrator for EpochMigrator<L> {
    fn gate(&mut self, island: &Island) -> Result<Gate, LoopError> {
        loop {
            let control = self.link.control()?;
            if let Some(halt) = control.halt {
                return Ok(halt);
            }
            if !self.must_wait(island.generation(), &control) {
                return Ok(Gate::Step);
            }
            self.link.wait(IDLE_WAIT)?;
        }
    }

    fn migrate(&mut self, island: &mut Island, problem: &dyn Problem) -> Result<Gate, LoopError> {
        self.status.epoch_completed = false;
        let generation = island.generation();
        let interval = self.interval();
        if self.sync {
            let epoch = self.status.epoch;
            if generation == (epoch + 1) * interval {
                self.emigrate(island, epoch)?;
                if let Some(gate) = self.await_epoch(island, problem, epoch)? {
                    return Ok(gate);
                }
            } else if generation < self.max_generations {
                return Ok(Gate::Step);
            }
            // The epoch is complete (or cut short by the generation limit).
            self.status.epoch += 1;
            self.status.epoch_completed = true;
        } else {
            if generation % interval == 0 {
                self.emigrate(island, generation / interval - 1)?;
                self.status.epoch = generation / interval;
                self.status.epoch_completed = true;
            }
            let arrivals = self.link.poll()?;
            self.take(island, problem, arrivals)?;
        }
        Ok(Gate::Step)
    }

    fn status(&self) -> MigrationStatus {
        self.status
    }

    /// The run's control halts the island (an unreadable control counts as a halt:
    /// the next gate reports its error).
    fn interrupted(&mut self) -> bool {
        self.link.control().map_or(true, |c| c.halt.is_some())
    }
}
