//! The memetic island: a base algorithm (the GA by default) beside which the problem's
//! [`LocalSearch`] (for the UAV problem: BCD's convex blocks) climbs plans on a thread
//! of its own; the climbed plans join the population, so that the base recombines
//! local optima and emigrant selection sends them to the neighbours. The islands'
//! diversity and the convex method's precision combine.
//!
//! **What is climbed.** Searches alternate between the island's best member (its own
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
//! A problem without a local search makes this island its base algorithm alone.

use std::any::Any;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex};

use rand::RngCore;
use serde::{Deserialize, Serialize};

use crate::algorithm::{Algorithm, ConfigError, Population, StepContext, restore_state, save_state};
use crate::problem::{ConstraintHandling, Evaluation, Individual, LocalSearch, Problem};
use crate::registry::{AlgorithmConfig, AlgorithmName};

/// The memetic island's parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MemeticConfig {
    /// The algorithm that evolves the population (not itself memetic).
    pub base: Box<AlgorithmConfig>,
    /// Generations between the start of a local search and its collection (and so
    /// between two searches).
    pub every: u64,
}

impl Default for MemeticConfig {
    /// The GA with its defaults; a search every 20 generations (measured, see the
    /// README: at 40 and 100 generations a run's stagnation window of 200 holds too few
    /// fresh starts at N = 160).
    fn default() -> Self {
        Self { base: Box::new(AlgorithmName::Ga.defaults()), every: 20 }
    }
}

impl Algorithm for MemeticConfig {
    fn name(&self) -> &'static str {
        "memetic"
    }

    fn population(&self) -> usize {
        self.base.population()
    }

    fn set_population(&mut self, population: usize) {
        self.base.set_population(population);
    }

    fn horizon(&self) -> Option<u64> {
        self.base.horizon()
    }

    fn set_horizon(&mut self, generations: u64) {
        self.base.set_horizon(generations);
    }

    fn validate(&self) -> Result<(), ConfigError> {
        if self.base.kind() == AlgorithmName::Memetic {
            return Err(ConfigError::new("memetic.base", "must be ga, ipso or pso, not memetic"));
        }
        if self.every == 0 {
            return Err(ConfigError::new("memetic.every", "must be at least 1 generation"));
        }
        self.base.validate()
    }

    fn init(&self, problem: &dyn Problem, ctx: &StepContext, rng: &mut dyn RngCore) -> Box<dyn Population> {
        let base = self.base.algorithm().init(problem, ctx, rng);
        Box::new(MemeticPopulation { base, every: self.every, state: SearchState::default(), job: None })
    }

    fn restore(&self, saved: &[u8]) -> Result<Box<dyn Population>, ConfigError> {
        let saved: Saved = restore_state("memetic", saved)?;
        let base = self.base.algorithm().restore(&saved.base)?;
        Ok(Box::new(MemeticPopulation { base, every: self.every, state: saved.state, job: None }))
    }
}

/// What the island keeps of its searches (saved with it).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct SearchState {
    /// The search under way: the plan it started from and the generation after which
    /// it is collected.
    pub pending: Option<(Individual, u64)>,
    /// The genome the last search started from (the best is not climbed twice in a
    /// row).
    pub last_start: Option<Vec<f64>>,
    /// Searches collected.
    pub searches: u64,
    /// Collected searches whose plan entered the population.
    pub improved: u64,
}

#[derive(Serialize, Deserialize)]
struct Saved {
    base: Vec<u8>,
    state: SearchState,
}

/// A search on its thread; its result is written once.
#[derive(Debug, Default)]
struct Job {
    result: Mutex<Option<Option<Vec<f64>>>>,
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
    /// Runs `search` from `genome` and writes its answer; a search that panics finds
    /// nothing (so the island never waits forever for it).
    fn climb(&self, search: &dyn LocalSearch, genome: &[f64]) {
        let climb = || search.improve(genome, &self.cancel);
        let improved = std::panic::catch_unwind(std::panic::AssertUnwindSafe(climb)).unwrap_or(None);
        *self.result.lock().unwrap_or_else(|e| e.into_inner()) = Some(improved);
        self.done.notify_all();
    }
}

impl Ticket {
    /// Starts `search` from `genome` on a thread of its own; where no thread can be
    /// made, runs it here (slower, the same answer).
    fn launch(search: Arc<dyn LocalSearch>, genome: Vec<f64>) -> Arc<Ticket> {
        let job = Arc::new(Job::default());
        let (on_thread, search_there, genome_there) = (Arc::clone(&job), Arc::clone(&search), genome.clone());
        let spawned = std::thread::Builder::new()
            .name("local-search".into())
            .spawn(move || on_thread.climb(search_there.as_ref(), &genome_there));
        if spawned.is_err() {
            job.climb(search.as_ref(), &genome);
        }
        Arc::new(Ticket(job))
    }

    fn wait(&self) -> Option<Vec<f64>> {
        let mut slot = self.0.result.lock().unwrap_or_else(|e| e.into_inner());
        while slot.is_none() {
            slot = self.0.done.wait(slot).unwrap_or_else(|e| e.into_inner());
        }
        slot.clone().flatten()
    }
}

/// The memetic island's running search: the base's population and the search state.
#[derive(Debug)]
pub struct MemeticPopulation {
    base: Box<dyn Population>,
    every: u64,
    state: SearchState,
    /// The thread of `state.pending` (none after a restore until the next step).
    job: Option<Arc<Ticket>>,
}

impl MemeticPopulation {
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
        let improved = self.job.take().and_then(|job| job.wait());
        self.state.pending = None;
        self.state.searches += 1;
        let Some(mut genome) = improved else { return 0 };
        if genome.len() != problem.dimension() {
            return 0;
        }
        ctx.adjust(problem, &mut genome);
        let climbed = Individual::evaluated(problem, genome);
        let slot = self.worst_slot(ctx.handling);
        if ctx.handling.better(&climbed.evaluation, &self.base.member(slot).evaluation) {
            self.base.replace(slot, &climbed, ctx);
            self.state.improved += 1;
        }
        1
    }

    /// Starts the next search: from the best after a fresh start (unless the best was
    /// the last plan climbed), else from a fresh start. Returns the evaluations made.
    fn start_next(
        &mut self,
        search: Arc<dyn LocalSearch>,
        problem: &dyn Problem,
        ctx: &StepContext,
        rng: &mut dyn RngCore,
        done: u64,
    ) -> u64 {
        let best = self.base.best(ctx.handling);
        let (start, evaluations) =
            if self.state.searches % 2 == 0 && self.state.last_start.as_ref() != Some(&best.genome) {
                (best.clone(), 0)
            } else {
                (ctx.start(problem, rng), 1)
            };
        self.job = Some(Ticket::launch(search, start.genome.clone()));
        self.state.last_start = Some(start.genome.clone());
        self.state.pending = Some((start, done + self.every));
        evaluations
    }
}

impl Population for MemeticPopulation {
    fn step(&mut self, problem: &dyn Problem, ctx: &StepContext, rng: &mut dyn RngCore) -> u64 {
        let search = problem.local_search();
        // A restored island restarts its pending search (same start, same result).
        if let (Some(search), Some((start, _)), None) = (&search, &self.state.pending, &self.job) {
            self.job = Some(Ticket::launch(Arc::clone(search), start.genome.clone()));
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

    fn clone_box(&self) -> Box<dyn Population> {
        Box::new(MemeticPopulation {
            base: self.base.clone_box(),
            every: self.every,
            state: self.state.clone(),
            job: self.job.clone(),
        })
    }

    fn as_any(&self) -> &dyn Any {
        self
    }
}

#[cfg(test)]
mod tests {
    use std::time::Duration;

    use super::*;
    use crate::island::{Island, IslandConfig};
    use crate::migration::Replacement;
    use crate::problem::Problem;

    /// Σ (x − 0.3)² over six genes, with an optional local search.
    #[derive(Debug)]
    struct Bowl(Option<Arc<dyn LocalSearch>>);

    impl Problem for Bowl {
        fn dimension(&self) -> usize {
            6
        }
        fn evaluate(&self, genome: &[f64]) -> Evaluation {
            Evaluation::unconstrained(genome.iter().map(|x| (x - 0.3) * (x - 0.3)).sum())
        }
        fn local_search(&self) -> Option<Arc<dyn LocalSearch>> {
            self.0.clone()
        }
    }

    /// Nine tenths of the way to the bowl's bottom; `jitter` sleeps up to 3 ms first,
    /// varying from call to call.
    #[derive(Debug)]
    struct MostOfTheWay {
        jitter: bool,
    }

    impl LocalSearch for MostOfTheWay {
        fn improve(&self, genome: &[f64], _cancel: &AtomicBool) -> Option<Vec<f64>> {
            if self.jitter {
                let nanos = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().subsec_nanos();
                std::thread::sleep(Duration::from_micros(u64::from(nanos % 3000)));
            }
            Some(genome.iter().map(|x| x + 0.9 * (0.3 - x)).collect())
        }
    }

    fn bowl(jitter: bool) -> Bowl {
        Bowl(Some(Arc::new(MostOfTheWay { jitter })))
    }

    fn memetic(every: u64) -> IslandConfig {
        let mut base = AlgorithmName::Ga.defaults();
        base.set_population(20);
        IslandConfig::with_algorithm(AlgorithmConfig::Memetic(MemeticConfig { base: Box::new(base), every }))
    }

    fn searches(island: &Island) -> SearchState {
        island.population().as_any().downcast_ref::<MemeticPopulation>().unwrap().searches().clone()
    }

    #[test]
    fn climbed_plans_enter_and_the_best_never_gets_worse_than_what_it_received() {
        let problem = bowl(false);
        let mut island = Island::new(&problem, memetic(5), 7, 1).unwrap();
        let mut no_immigrants = Island::new(&problem, memetic(5), 7, 1).unwrap();
        let mut ga_alone = {
            let mut base = AlgorithmName::Ga.defaults();
            base.set_population(20);
            Island::new(&problem, IslandConfig::with_algorithm(base), 7, 1).unwrap()
        };
        let mut best_received = f64::INFINITY;
        let mut best_so_far = island.best().evaluation.objective;
        for generation in 0..200u64 {
            if generation % 10 == 3 {
                // An immigrant near the bottom, better than anything the island holds.
                let genome = vec![0.3 + 1e-3 / (generation + 1) as f64; 6];
                let migrant = Individual::evaluated(&problem, genome);
                best_received = best_received.min(migrant.evaluation.objective);
                island.immigrate(&[migrant], &Replacement::Worst);
            }
            island.step(&problem);
            let best = island.best().evaluation.objective;
            assert!(best <= best_so_far, "generation {generation}: the best went from {best_so_far} to {best}");
            assert!(
                best <= best_received,
                "generation {generation}: {best} is worse than an immigrant's {best_received}"
            );
            best_so_far = best;
            no_immigrants.step(&problem);
            ga_alone.step(&problem);
        }
        let state = searches(&island);
        assert!(state.searches >= 35 && state.improved > 0, "{state:?}");
        // Without immigrants the climbs alone still put the memetic island far ahead of
        // its base.
        let (climbed, alone) = (no_immigrants.best().evaluation.objective, ga_alone.best().evaluation.objective);
        assert!(climbed < alone * 1e-3, "memetic {climbed} against the GA's {alone}");
    }

    #[test]
    fn the_course_does_not_depend_on_how_long_the_searches_take() {
        let (slow, quick) = (bowl(true), bowl(false));
        let mut a = Island::new(&slow, memetic(3), 11, 2).unwrap();
        let mut b = Island::new(&quick, memetic(3), 11, 2).unwrap();
        for _ in 0..90 {
            a.step(&slow);
            b.step(&quick);
        }
        assert!(searches(&a).searches >= 25, "{:?}", searches(&a));
        assert_eq!(a.snapshot(), b.snapshot());
    }

    #[test]
    fn a_snapshot_taken_during_a_search_resumes_exactly() {
        let problem = bowl(true);
        let config = memetic(4);
        let mut a = Island::new(&problem, config.clone(), 5, 0).unwrap();
        for _ in 0..41 {
            a.step(&problem);
        }
        assert!(searches(&a).pending.is_some(), "a search is under way at the snapshot");
        let mut b = Island::resume(&config, a.snapshot()).unwrap();
        for _ in 0..40 {
            a.step(&problem);
            b.step(&problem);
        }
        assert_eq!(a.snapshot(), b.snapshot());
    }

    #[test]
    fn without_a_local_search_it_is_its_base_algorithm() {
        let problem = Bowl(None);
        let mut base = AlgorithmName::Ga.defaults();
        base.set_population(20);
        let mut m = Island::new(&problem, memetic(3), 3, 0).unwrap();
        let mut ga = Island::new(&problem, IslandConfig::with_algorithm(base), 3, 0).unwrap();
        for _ in 0..50 {
            m.step(&problem);
            ga.step(&problem);
        }
        assert_eq!(m.best(), ga.best());
        assert_eq!(m.evaluations(), ga.evaluations());
        assert_eq!(searches(&m), SearchState::default());
    }

    #[derive(Debug)]
    struct Panics;

    impl LocalSearch for Panics {
        fn improve(&self, _genome: &[f64], _cancel: &AtomicBool) -> Option<Vec<f64>> {
            panic!("a broken local search")
        }
    }

    #[test]
    fn a_search_that_panics_finds_nothing_and_the_island_goes_on() {
        let problem = Bowl(Some(Arc::new(Panics)));
        let mut island = Island::new(&problem, memetic(2), 1, 0).unwrap();
        for _ in 0..20 {
            island.step(&problem);
        }
        let state = searches(&island);
        assert_eq!((state.searches, state.improved), (9, 0), "{state:?}");
    }

    #[test]
    fn bad_parameters_are_named() {
        let zero = MemeticConfig { every: 0, ..MemeticConfig::default() };
        assert_eq!(zero.validate().unwrap_err().field, "memetic.every");
        let nested = MemeticConfig { base: Box::new(AlgorithmName::Memetic.defaults()), ..MemeticConfig::default() };
        assert_eq!(nested.validate().unwrap_err().field, "memetic.base");
        let mut bad_base = MemeticConfig::default();
        bad_base.base.set_population(0);
        assert!(bad_base.validate().unwrap_err().field.starts_with("ga."), "the base's own checks apply");
    }
}
