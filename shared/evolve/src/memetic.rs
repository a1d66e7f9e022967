//! The memetic island: a base algorithm (the GA by default) beside which the problem's
//! [`LocalSearch`] (for the UAV problem: BCD's convex blocks) climbs plans on a thread
//! of its own; the climbed plans join the population, so that the base recombines
//! local optima and emigrant selection sends them to the neighbours. The islands'
//! diversity and the convex method's precision combine.
//!
//! **What is climbed.** First the local method's own starts
//! ([`LocalSearch::own_starts`]; BCD's V and visit path, and before them, at small N,
//! SLSQP's from the straight path), in two searches: its quick ones
//! ([`LocalSearch::own_first`]), then the others side by side on threads of their own,
//! so the island holds what the local method alone finds sooner than that method would
//! (the base population waits for these climbs, so they have the island's core and,
//! while they last, a share of the other's).
//! Then searches alternate between the island's best member (its own
//! or an immigrant; a fresh start instead when the best is the plan climbed last) and
//! a fresh start drawn from the problem's initial distribution
//! (the multi-start's move: on the UAV problem, random starts climbed by BCD reach
//! better basins than one population converging on one). A climbed plan takes the
//! place of the worst member when it ranks strictly better than that member, so the
//! island's best is never replaced by anything worse: its best only improves.
//!
//! **A clock that fits the island's.** A local search costs as much as hundreds of
//! generations, so the island does not wait for one per generation: a search started
//! after generation `g` is collected after generation `g + every` (the island waits
//! only if it is not done by then), and the next one starts at once. What a search
//! returns depends only on the plan it started from, and it enters at a fixed
//! generation, so the island's course does not depend on timing: a `--sync` run stays
//! reproducible, and a checkpoint (which keeps the search's start, not its thread)
//! resumes exactly.
//!
//! A problem without a local search makes this island its base algorithm alone. The
//! parameters are [`MemeticConfig`](crate::MemeticConfig), listed with the other
//! algorithms in [`registry`](crate::registry) (the config holds its base's).

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::time::Duration;

use rand::RngCore;
use serde::{Deserialize, Serialize};

use crate::algorithm::{Algorithm, ConfigError, Population, StepContext, restore_state, save_state};
use crate::problem::{ConstraintHandling, Evaluation, Individual, LocalSearch, Problem};

/// The searches of the local method's own starts, first (see [`SearchStart::Own`]).
pub const OWN_SEARCHES: u64 = 2;

/// How often an island waiting for its search asks whether its loop is ending.
const INTERRUPT_POLL: Duration = Duration::from_millis(20);

/// What the island keeps of its searches (saved with it).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct SearchState {
    /// The search under way: where it started and the generation after which it is
    /// collected.
    pub pending: Option<(SearchStart, u64)>,
    /// The genome the last search started from (the best is not climbed twice in a
    /// row).
    pub last_start: Option<Vec<f64>>,
    /// Searches collected.
    pub searches: u64,
    /// Plans of collected searches that entered the population.
    pub improved: u64,
}

/// Where a search starts.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum SearchStart {
    /// The local method's own starts ([`LocalSearch::improve_own`]) of one of the two
    /// own searches: 0, its first [`LocalSearch::own_first`]; 1, the rest.
    Own(u8),
    /// A plan: the island's best or a fresh start ([`LocalSearch::improve`]).
    Plan(Individual),
}

#[derive(Serialize, Deserialize)]
struct Saved {
    base: Vec<u8>,
    state: SearchState,
}

/// A search on its thread; its result (the plans it found) is written once. The plans
/// of an own-starts search's climbs that are done are kept as they come (`finished`,
/// by start), for a loop that ends before the whole search is.
#[derive(Debug, Default)]
struct Job {
    result: Mutex<Option<Vec<Vec<f64>>>>,
    finished: Mutex<Vec<(usize, Vec<f64>)>>,
    done: Condvar,
    cancel: AtomicBool,
}

/// The population's hold on a job: when the last copy of the population holding it
/// is dropped, the search is told to give up.
#[derive(Debug)]
struct Ticket(Arc<Job>);

impl Drop for Ticket {
    fn drop(&mut self) {
        self.0.cancel.store(true, Ordering::Relaxed);
    }
}

impl Job {
    /// Runs `search` from `start` and writes its answer; a search that panics finds
    /// nothing (so the island never waits forever for it).
    fn climb(&self, search: &dyn LocalSearch, start: &SearchStart) {
        let climb = || match start {
            SearchStart::Own(group) => own_climbs(search, *group, &self.cancel, &self.finished),
            SearchStart::Plan(plan) => search.improve(&plan.genome, &self.cancel).into_iter().collect(),
        };
        let improved = std::panic::catch_unwind(std::panic::AssertUnwindSafe(climb)).unwrap_or_default();
        *self.result.lock().unwrap_or_else(|e| e.into_inner()) = Some(improved);
        self.done.notify_all();
    }
}

/// The local method's own starts of `group` (see [`SearchStart::Own`]) climbed side by
/// side, one thread each (here, where no thread can be made), their plans in start
/// order; each plan also goes to `finished` as soon as its climb is done.
fn own_climbs(
    search: &dyn LocalSearch,
    group: u8,
    cancel: &AtomicBool,
    finished: &Mutex<Vec<(usize, Vec<f64>)>>,
) -> Vec<Vec<f64>> {
    let (all, first) = (search.own_starts(), search.own_first().min(search.own_starts()));
    let starts = if group == 0 { 0..first } else { first..all };
    let climb = |k: usize| {
        let plan = search.improve_own(k, cancel);
        if let Some(p) = &plan {
            finished.lock().unwrap_or_else(|e| e.into_inner()).push((k, p.clone()));
        }
        plan
    };
    std::thread::scope(|scope| {
        let climbs: Vec<_> = starts
            .map(|k| {
                let on_thread = move || climb(k);
                std::thread::Builder::new().name("local-search".into()).spawn_scoped(scope, on_thread).map_err(|_| k)
            })
            .collect();
        climbs
            .into_iter()
            .filter_map(|c| match c {
                Ok(thread) => thread.join().ok().flatten(),
                Err(k) => climb(k),
            })
            .collect()
    })
}

impl Ticket {
    /// Starts `search` from `start` on a thread of its own; where no thread can be
    /// made, runs it here (slower, the same answer).
    fn launch(search: Arc<dyn LocalSearch>, start: SearchStart) -> Arc<Ticket> {
        let job = Arc::new(Job::default());
        let (on_thread, search_there, start_there) = (Arc::clone(&job), Arc::clone(&search), start.clone());
        let spawned = std::thread::Builder::new()
            .name("local-search".into())
            .spawn(move || on_thread.climb(search_there.as_ref(), &start_there));
        if spawned.is_err() {
            job.climb(search.as_ref(), &start);
        }
        Arc::new(Ticket(job))
    }

    /// The search's plans once it is done (`Ok`); if `interrupted` says so first (asked
    /// every [`INTERRUPT_POLL`]), the search is told to give up and `Err` holds the
    /// plans of the climbs done by then, in start order.
    fn wait(&self, interrupted: impl Fn() -> bool) -> Result<Vec<Vec<f64>>, Vec<Vec<f64>>> {
        let mut slot = self.0.result.lock().unwrap_or_else(|e| e.into_inner());
        loop {
            if let Some(plans) = slot.as_ref() {
                return Ok(plans.clone());
            }
            if interrupted() {
                self.0.cancel.store(true, Ordering::Relaxed);
                let mut done = self.0.finished.lock().unwrap_or_else(|e| e.into_inner()).clone();
                done.sort_by_key(|(k, _)| *k);
                return Err(done.into_iter().map(|(_, plan)| plan).collect());
            }
            slot = self.0.done.wait_timeout(slot, INTERRUPT_POLL).unwrap_or_else(|e| e.into_inner()).0;
        }
    }
}

/// The memetic island's running search: the base's population and the search state.
#[derive(Debug, Clone)]
pub struct MemeticPopulation {
    base: Box<dyn Population>,
    every: u64,
    state: SearchState,
    /// The thread of `state.pending` (none after a restore until the next step).
    job: Option<Arc<Ticket>>,
}

impl MemeticPopulation {
    /// A memetic population over `base`, a search every `every` generations.
    pub fn new(base: Box<dyn Population>, every: u64) -> Self {
        Self { base, every, state: SearchState::default(), job: None }
    }

    /// A population saved by [`Population::save`] over `base_algorithm`'s population.
    pub fn restore(base_algorithm: &dyn Algorithm, every: u64, saved: &[u8]) -> Result<Self, ConfigError> {
        let saved: Saved = restore_state("memetic", saved)?;
        let base = base_algorithm.restore(&saved.base)?;
        Ok(Self { base, every, state: saved.state, job: None })
    }

    /// What the island keeps of its searches.
    pub fn searches(&self) -> &SearchState {
        &self.state
    }

    fn worst_slot(&self, handling: ConstraintHandling) -> usize {
        let current = |i: usize| -> &Evaluation { &self.base.member(i).evaluation };
        (1..self.base.len()).fold(0, |w, i| if handling.compare(current(i), current(w)).is_gt() { i } else { w })
    }

    /// Collects the pending search if it is due after `done` generations; returns the
    /// evaluations made.
    fn collect(&mut self, problem: &dyn Problem, ctx: &StepContext, done: u64) -> u64 {
        if self.state.pending.as_ref().is_none_or(|(_, due)| done < *due) {
            return 0;
        }
        let improved = match self.job.take() {
            Some(job) => match job.wait(|| ctx.interrupted()) {
                Ok(plans) => plans,
                // The loop is ending: what the search's climbs finished enters (the
                // island's last report holds it), and the search stays pending (a
                // checkpoint resumes it).
                Err(done) => return self.enter(problem, ctx, done),
            },
            None => Vec::new(),
        };
        self.state.pending = None;
        self.state.searches += 1;
        self.enter(problem, ctx, improved)
    }

    /// Climbed plans into the population, each in the worst member's place when it ranks
    /// strictly better; returns the evaluations made.
    fn enter(&mut self, problem: &dyn Problem, ctx: &StepContext, improved: Vec<Vec<f64>>) -> u64 {
        let mut evaluations = 0;
        for mut genome in improved.into_iter().filter(|g| g.len() == problem.dimension()) {
            let evaluation = ctx.adjust_and_evaluate(problem, &mut genome);
            evaluations += 1;
            let climbed = Individual { genome, evaluation };
            let slot = self.worst_slot(ctx.handling);
            if ctx.handling.better(&climbed.evaluation, &self.base.member(slot).evaluation) {
                self.base.replace(slot, &climbed, ctx);
                self.state.improved += 1;
            }
        }
        evaluations
    }

    /// Starts the next search: the local method's own starts first (one search for all
    /// of them); then from the best after a fresh start (unless the best was the last
    /// plan climbed), else from a fresh start. Returns the evaluations made.
    fn start_next(
        &mut self,
        search: Arc<dyn LocalSearch>,
        problem: &dyn Problem,
        ctx: &StepContext,
        rng: &mut dyn RngCore,
        done: u64,
    ) -> u64 {
        let own = if search.own_starts() > 0 { OWN_SEARCHES } else { 0 };
        let (start, evaluations) = if self.state.searches < own {
            (SearchStart::Own(self.state.searches as u8), 0)
        } else {
            let best = self.base.best(ctx.handling);
            let from_best =
                (self.state.searches - own) % 2 == 0 && self.state.last_start.as_ref() != Some(&best.genome);
            let (plan, evaluations) = if from_best { (best.clone(), 0) } else { (ctx.start(problem, rng), 1) };
            self.state.last_start = Some(plan.genome.clone());
            (SearchStart::Plan(plan), evaluations)
        };
        self.job = Some(Ticket::launch(search, start.clone()));
        self.state.pending = Some((start, done.saturating_add(self.every)));
        evaluations
    }
}

impl Population for MemeticPopulation {
    fn step(&mut self, problem: &dyn Problem, ctx: &StepContext, rng: &mut dyn RngCore) -> u64 {
        let search = problem.local_search();
        // A restored island restarts its pending search (same start, same result).
        if let (Some(search), Some((start, _)), None) = (&search, &self.state.pending, &self.job) {
            self.job = Some(Ticket::launch(Arc::clone(search), start.clone()));
        }
        let mut evaluations = self.base.step(problem, ctx, rng);
        let done = ctx.generation + 1;
        evaluations += self.collect(problem, ctx, done);
        if let (Some(search), None) = (search, &self.state.pending) {
            evaluations += self.start_next(search, problem, ctx, rng, done);
        }
        evaluations
    }

    fn best(&self, handling: ConstraintHandling) -> &Individual {
        self.base.best(handling)
    }

    fn len(&self) -> usize {
        self.base.len()
    }

    fn member(&self, i: usize) -> &Individual {
        self.base.member(i)
    }

    fn current(&self, i: usize) -> &Evaluation {
        self.base.current(i)
    }

    fn replace(&mut self, slot: usize, migrant: &Individual, ctx: &StepContext) {
        self.base.replace(slot, migrant, ctx);
    }

    fn save(&self) -> Vec<u8> {
        save_state(&Saved { base: self.base.save(), state: self.state.clone() })
    }
}
