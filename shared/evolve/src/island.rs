//! An island: one algorithm, its population and its random stream, advanced one
//! generation at a time, able to send emigrants and take immigrants between
//! generations. It knows nothing of processes or transport; its whole state saves as
//! an [`IslandSnapshot`], so that a checkpoint or a respawned worker resumes it
//! exactly.
//!
//! The random stream is PCG-64 (M. E. O'Neill, "PCG: a family of simple fast
//! space-efficient statistically good algorithms for random number generation",
//! HMC-CS-2014-0905) seeded from the run seed, with the island id as the PCG
//! stream selector, so islands of one run draw from distinct streams.

use std::sync::Arc;

use rand_pcg::Pcg64;
use serde::{Deserialize, Serialize};

use crate::algorithm::{Algorithm, ConfigError, Population, StepContext};
use crate::migration::{Replacement, Selection};
use crate::problem::{ConstraintHandling, Evaluation, Individual, Problem, Score};
use crate::registry::AlgorithmConfig;

/// An individual sent from one island to another.
pub type Migrant = Individual;

/// Everything that defines how an island searches.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct IslandConfig {
    /// The algorithm and its parameters.
    pub algorithm: AlgorithmConfig,
    /// How infeasible solutions are ranked.
    pub constraints: ConstraintHandling,
    /// Whether to apply the problem's repair (for the UAV: the speed repair) to
    /// every new genome, after the individual adjustment into `[0, 1]`.
    pub repair: bool,
}

impl Default for IslandConfig {
    /// The GA with `paper` constraint handling and the repair on.
    fn default() -> Self {
        Self { algorithm: AlgorithmConfig::default(), constraints: ConstraintHandling::Paper, repair: true }
    }
}

impl IslandConfig {
    /// The given algorithm with the default handling and repair.
    pub fn with_algorithm(algorithm: AlgorithmConfig) -> Self {
        Self { algorithm, ..Self::default() }
    }

    /// The same configuration with IPSO's inertia horizon set to the run's
    /// generation budget (see [`AlgorithmConfig::set_horizon`]).
    pub fn with_generation_budget(mut self, max_generations: u64) -> Self {
        self.algorithm.set_horizon(max_generations);
        self
    }
}

/// What happened to a batch of immigrants.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct ImmigrationStats {
    /// Immigrants that took a resident's place.
    pub accepted: usize,
    /// Well-formed immigrants the replacement policy turned away.
    pub declined: usize,
    /// Immigrants rejected as malformed: wrong length, a non-finite gene or one
    /// outside `[0, 1]`, or an evaluation with NaN or a negative violation.
    pub malformed: usize,
}

impl ImmigrationStats {
    /// Immigrants that did not enter, for whatever reason.
    pub fn rejected(&self) -> usize {
        self.declined + self.malformed
    }
}

/// Summary statistics of the current population.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PopulationStats {
    /// Mean of the members' seed fitness, over the members whose fitness is finite.
    pub mean_fitness: f64,
    /// Fraction of feasible members.
    pub feasible_fraction: f64,
}

/// An island's whole state, as a checkpoint keeps it. It names its algorithm, so that
/// it is never resumed under another one.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct IslandSnapshot {
    /// The algorithm's short name.
    pub algorithm: String,
    /// The genome length.
    pub dimension: usize,
    /// The population as [`Population::save`] wrote it.
    pub population: Vec<u8>,
    /// The random stream.
    pub rng: Pcg64,
    /// Generations completed.
    pub generation: u64,
    /// Evaluations made.
    pub evaluations: u64,
}

/// The number of an island in its run (0, 1, …), everywhere an island is named: in
/// migrants' origins, reports, plans, files and on the wire.
pub type IslandId = u32;

/// An island of the archipelago.
#[derive(Debug, Clone)]
pub struct Island {
    algorithm: Arc<dyn Algorithm>,
    constraints: ConstraintHandling,
    repair: bool,
    dimension: usize,
    population: Box<dyn Population>,
    rng: Pcg64,
    generation: u64,
    evaluations: u64,
}

impl PartialEq for Island {
    /// Same algorithm name, handling and repair, and the same saved state.
    fn eq(&self, other: &Self) -> bool {
        self.constraints == other.constraints && self.repair == other.repair && self.snapshot() == other.snapshot()
    }
}

/// The random stream of island `island_id` in a run seeded with `run_seed`.
pub fn island_rng(run_seed: u64, island_id: u64) -> Pcg64 {
    let hi = splitmix64(run_seed);
    let lo = splitmix64(hi ^ run_seed.rotate_left(17));
    Pcg64::new(((hi as u128) << 64) | lo as u128, island_id as u128)
}

/// SplitMix64's finalizer: spreads a seed's bits over the whole word.
fn splitmix64(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

impl Island {
    /// Creates an island of a built-in algorithm and its initial population (which
    /// costs one evaluation per member).
    pub fn new(
        problem: &dyn Problem,
        config: IslandConfig,
        run_seed: u64,
        island_id: u64,
    ) -> Result<Self, ConfigError> {
        Self::with_algorithm(
            problem,
            config.algorithm.to_shared(),
            config.constraints,
            config.repair,
            run_seed,
            island_id,
        )
    }

    /// Creates an island of any [`Algorithm`] and its initial population.
    pub fn with_algorithm(
        problem: &dyn Problem,
        algorithm: Arc<dyn Algorithm>,
        constraints: ConstraintHandling,
        repair: bool,
        run_seed: u64,
        island_id: u64,
    ) -> Result<Self, ConfigError> {
        algorithm.validate()?;
        if problem.dimension() == 0 {
            return Err(ConfigError::new("problem.dimension", "must be at least 1"));
        }
        let mut rng = island_rng(run_seed, island_id);
        let ctx = StepContext::new(constraints, repair, 0);
        let population = algorithm.init(problem, &ctx, &mut rng);
        let evaluations = algorithm.population() as u64;
        Ok(Self {
            algorithm,
            constraints,
            repair,
            dimension: problem.dimension(),
            population,
            rng,
            generation: 0,
            evaluations,
        })
    }

    /// The island's whole state.
    pub fn snapshot(&self) -> IslandSnapshot {
        IslandSnapshot {
            algorithm: self.algorithm.name().to_string(),
            dimension: self.dimension,
            population: self.population.save(),
            rng: self.rng.clone(),
            generation: self.generation,
            evaluations: self.evaluations,
        }
    }

    /// Resumes a built-in algorithm's island from `snapshot`.
    pub fn resume(config: &IslandConfig, snapshot: IslandSnapshot) -> Result<Self, ConfigError> {
        Self::restore(config.algorithm.to_shared(), config.constraints, config.repair, snapshot)
    }

    /// Resumes an island of `algorithm` from `snapshot`; refuses a snapshot of another
    /// algorithm or of a population these parameters would not build.
    pub fn restore(
        algorithm: Arc<dyn Algorithm>,
        constraints: ConstraintHandling,
        repair: bool,
        snapshot: IslandSnapshot,
    ) -> Result<Self, ConfigError> {
        algorithm.validate()?;
        if snapshot.algorithm != algorithm.name() {
            let reason = format!("is a {} island, not {}", snapshot.algorithm, algorithm.name());
            return Err(ConfigError::new("snapshot.algorithm", reason));
        }
        let population = algorithm.restore(&snapshot.population)?;
        let wrong_length = (0..population.len()).any(|i| population.member(i).genome.len() != snapshot.dimension);
        if snapshot.dimension == 0 || wrong_length {
            return Err(ConfigError::new("snapshot.dimension", "members do not have the snapshot's genome length"));
        }
        Ok(Self {
            algorithm,
            constraints,
            repair,
            dimension: snapshot.dimension,
            population,
            rng: snapshot.rng,
            generation: snapshot.generation,
            evaluations: snapshot.evaluations,
        })
    }

    /// Advances one generation. `problem` must be the one the island was created
    /// with (its dimension is checked).
    pub fn step(&mut self, problem: &dyn Problem) {
        self.step_interruptible(problem, None);
    }

    /// [`Island::step`], telling a step that would wait (the memetic island for its
    /// climb) to give up when `interrupt` says the loop is ending: the generation is
    /// then complete but its climb is not collected (a checkpoint keeps it pending).
    pub fn step_interruptible(&mut self, problem: &dyn Problem, interrupt: Option<&dyn Fn() -> bool>) {
        assert_eq!(problem.dimension(), self.dimension, "island stepped with a problem of another dimension");
        let ctx = StepContext { interrupt, ..StepContext::new(self.constraints, self.repair, self.generation) };
        self.evaluations += self.population.step(problem, &ctx, &mut self.rng);
        self.generation += 1;
    }

    /// The best solution the island holds (for a swarm: the global best).
    pub fn best(&self) -> &Individual {
        self.population.best(self.constraints)
    }

    /// The value a stop tracker follows: the constraint handling's score of the best.
    pub fn best_score(&self) -> Score {
        self.constraints.score(&self.best().evaluation)
    }

    /// The members migration chooses from (for a swarm: the personal bests).
    fn member_evaluations(&self) -> Vec<Evaluation> {
        (0..self.population.len()).map(|i| self.population.member(i).evaluation).collect()
    }

    /// Copies of up to `k` members chosen by `selection`, for sending away. The
    /// island keeps its members (migration copies, as in pagmo's `preserve`).
    pub fn emigrants(&mut self, k: usize, selection: &Selection) -> Vec<Migrant> {
        let members = self.member_evaluations();
        let chosen = selection.select(&members, k, self.constraints, &mut self.rng);
        chosen.into_iter().map(|i| self.population.member(i).clone()).collect()
    }

    /// Evaluates genomes another island sent (an island trusts no objective it is
    /// sent); the evaluations count among this island's.
    pub fn evaluate_arrivals(&mut self, problem: &dyn Problem, genomes: Vec<Vec<f64>>) -> Vec<Migrant> {
        self.evaluations += genomes.len() as u64;
        genomes.into_iter().map(|g| Individual::evaluated(problem, g)).collect()
    }

    /// Takes immigrants by `replacement`. Malformed ones are rejected and counted
    /// first; well-formed ones are trusted as evaluated (nothing is re-evaluated).
    pub fn immigrate(&mut self, migrants: &[Migrant], replacement: &Replacement) -> ImmigrationStats {
        let (valid, invalid): (Vec<&Migrant>, Vec<&Migrant>) = migrants.iter().partition(|m| self.is_well_formed(m));
        let residents = self.member_evaluations();
        let incoming: Vec<Evaluation> = valid.iter().map(|m| m.evaluation).collect();
        let plan = replacement.plan(&residents, &incoming, self.constraints, &mut self.rng);
        let ctx = StepContext::new(self.constraints, self.repair, self.generation);
        for &(slot, i) in &plan.moves {
            self.population.replace(slot, valid[i], &ctx);
        }
        ImmigrationStats { accepted: plan.moves.len(), declined: plan.declined, malformed: invalid.len() }
    }

    /// Whether a migrant may enter this island at all.
    pub fn is_well_formed(&self, m: &Migrant) -> bool {
        m.genome.len() == self.dimension
            && m.genome.iter().all(|g| (0.0..=1.0).contains(g))
            && m.evaluation.is_well_formed()
    }

    /// Statistics of the current population (for a swarm: the particles' current
    /// positions as last evaluated).
    pub fn statistics(&self) -> PopulationStats {
        let n = self.population.len();
        let current: Vec<&Evaluation> = (0..n).map(|i| self.population.current(i)).collect();
        let finite: Vec<f64> = current.iter().map(|e| e.fitness).filter(|f| f.is_finite()).collect();
        let mean_fitness = if finite.is_empty() { f64::NAN } else { finite.iter().sum::<f64>() / finite.len() as f64 };
        let feasible = current.iter().filter(|e| e.feasible).count();
        PopulationStats { mean_fitness, feasible_fraction: feasible as f64 / n as f64 }
    }

    /// The algorithm and its parameters.
    pub fn algorithm(&self) -> &dyn Algorithm {
        self.algorithm.as_ref()
    }

    /// How the island ranks infeasible solutions.
    pub fn constraints(&self) -> ConstraintHandling {
        self.constraints
    }

    /// The genome length.
    pub fn dimension(&self) -> usize {
        self.dimension
    }

    /// Generations completed.
    pub fn generation(&self) -> u64 {
        self.generation
    }

    /// Evaluations made, the initial population included.
    pub fn evaluations(&self) -> u64 {
        self.evaluations
    }

    /// The algorithm-specific state (population, velocities, personal bests).
    pub fn population(&self) -> &dyn Population {
        self.population.as_ref()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::benchmarks::{Benchmark, TestFunction};
    use crate::ga::GaConfig;
    use crate::problem::ConstraintHandling;

    fn rastrigin() -> Benchmark {
        Benchmark::new(TestFunction::Rastrigin, 10)
    }

    fn small(name: &str) -> IslandConfig {
        // Each algorithm's own defaults but the population (the GA keeps its 10 elites).
        let mut algorithm: AlgorithmConfig =
            serde_json::from_value(serde_json::json!({ name: { "population": 30 } })).unwrap();
        algorithm.set_horizon(100);
        IslandConfig::with_algorithm(algorithm)
    }

    const ALGORITHMS: [&str; 3] = ["ga", "ipso", "pso"];

    fn encode(island: &Island) -> Vec<u8> {
        bincode::serde::encode_to_vec(island.snapshot(), bincode::config::standard()).unwrap()
    }

    fn decode(name: &str, bytes: &[u8]) -> Island {
        let snapshot = bincode::serde::decode_from_slice(bytes, bincode::config::standard()).unwrap().0;
        Island::resume(&small(name), snapshot).unwrap()
    }

    #[test]
    fn same_seed_same_island_bit_for_bit() {
        let p = rastrigin();
        for name in ALGORITHMS {
            let mut a = Island::new(&p, small(name), 42, 3).unwrap();
            let mut b = Island::new(&p, small(name), 42, 3).unwrap();
            for _ in 0..30 {
                a.step(&p);
                b.step(&p);
            }
            assert_eq!(a, b, "{name}");
            assert_eq!(encode(&a), encode(&b), "{name}");
        }
    }

    #[test]
    fn different_seeds_or_islands_give_different_trajectories() {
        let p = rastrigin();
        for name in ALGORITHMS {
            let runs: Vec<Island> = [(1, 0), (2, 0), (1, 1)]
                .into_iter()
                .map(|(seed, id)| {
                    let mut i = Island::new(&p, small(name), seed, id).unwrap();
                    for _ in 0..10 {
                        i.step(&p);
                    }
                    i
                })
                .collect();
            assert_ne!(runs[0].best().genome, runs[1].best().genome, "{name}: other run seed");
            assert_ne!(runs[0].best().genome, runs[2].best().genome, "{name}: other island");
        }
    }

    #[test]
    fn save_restore_resumes_exactly() {
        let p = rastrigin();
        for name in ALGORITHMS {
            let mut straight = Island::new(&p, small(name), 7, 0).unwrap();
            let mut first = straight.clone();
            for _ in 0..100 {
                straight.step(&p);
            }
            for _ in 0..50 {
                first.step(&p);
            }
            let mut resumed = decode(name, &encode(&first));
            assert_eq!(resumed, first);
            for _ in 0..50 {
                resumed.step(&p);
            }
            assert_eq!(resumed, straight, "{name}");
            assert_eq!(resumed.generation(), 100);
            assert_eq!(resumed.evaluations(), straight.evaluations());
        }
    }

    #[test]
    fn counters_count() {
        let p = rastrigin();
        let mut ga = Island::new(&p, small("ga"), 0, 0).unwrap();
        assert_eq!((ga.generation(), ga.evaluations()), (0, 30));
        ga.step(&p);
        // Ten elites (the default) are copied, 20 children evaluated.
        assert_eq!((ga.generation(), ga.evaluations()), (1, 50));
        let mut pso = Island::new(&p, small("pso"), 0, 0).unwrap();
        pso.step(&p);
        assert_eq!(pso.evaluations(), 60);
    }

    #[test]
    fn best_never_gets_worse() {
        let p = rastrigin();
        for name in ALGORITHMS {
            let mut i = Island::new(&p, small(name), 5, 0).unwrap();
            let mut last = i.best().evaluation.objective;
            for _ in 0..40 {
                i.step(&p);
                let now = i.best().evaluation.objective;
                assert!(now <= last, "{name}: {now} > {last}");
                last = now;
            }
        }
    }

    fn migrant(genome: Vec<f64>, objective: f64) -> Migrant {
        Migrant { genome, evaluation: Evaluation::unconstrained(objective) }
    }

    #[test]
    fn malformed_migrants_are_rejected_and_counted() {
        let p = rastrigin();
        for name in ALGORITHMS {
            let mut i = Island::new(&p, small(name), 0, 0).unwrap();
            let before = i.clone();
            let mut nan_gene = vec![0.5; 10];
            nan_gene[3] = f64::NAN;
            let mut outside = vec![0.5; 10];
            outside[9] = 1.0 + 1e-12;
            let mut negative_violation = migrant(vec![0.5; 10], -1.0);
            negative_violation.evaluation.violation = -0.1;
            let bad = vec![
                migrant(vec![0.5; 9], -1.0),
                migrant(nan_gene, -1.0),
                migrant(outside, -1.0),
                migrant(vec![0.5; 10], f64::NAN),
                negative_violation,
            ];
            let stats = i.immigrate(&bad, &Replacement::Worst);
            assert_eq!(stats, ImmigrationStats { accepted: 0, declined: 0, malformed: 5 }, "{name}");
            assert_eq!(stats.rejected(), 5);
            assert_eq!(i.population().save(), before.population().save(), "{name}: population untouched");
        }
    }

    #[test]
    fn well_formed_migrants_are_trusted_not_reevaluated() {
        let p = rastrigin();
        for name in ALGORITHMS {
            let mut i = Island::new(&p, small(name), 0, 0).unwrap();
            let evaluations = i.evaluations();
            // Its true value is far from −5; the island takes the migrant's word.
            let claimed = migrant(vec![0.9; 10], -5.0);
            let hopeless = migrant(vec![0.1; 10], 1e9);
            let stats = i.immigrate(&[claimed.clone(), hopeless], &Replacement::Fair);
            assert_eq!(stats, ImmigrationStats { accepted: 1, declined: 1, malformed: 0 }, "{name}");
            assert_eq!(i.best(), &claimed, "{name}");
            assert_eq!(i.evaluations(), evaluations);
            // The newcomer is among the emigrants it would send on.
            assert_eq!(i.emigrants(1, &Selection::Best), vec![claimed], "{name}");
        }
    }

    #[test]
    fn an_immigrant_particle_starts_at_rest_with_the_migrant_as_its_memory() {
        let p = rastrigin();
        let mut i = Island::new(&p, small("ipso"), 0, 0).unwrap();
        for _ in 0..5 {
            i.step(&p);
        }
        let m = migrant(vec![0.25; 10], -1.0);
        assert_eq!(i.immigrate(std::slice::from_ref(&m), &Replacement::Worst).accepted, 1);
        let s = &(i.population() as &dyn std::any::Any).downcast_ref::<crate::Swarm>().expect("a swarm").state;
        let particle = s.particles.iter().find(|q| q.best == m).expect("the migrant's particle");
        assert_eq!(particle.position, m.genome);
        assert!(particle.velocity.iter().all(|&v| v == 0.0));
        assert_eq!(s.global, m);
        // Other particles kept their velocities.
        assert!(s.particles.iter().any(|q| q.velocity.iter().any(|&v| v != 0.0)));
    }

    #[test]
    fn emigrants_are_copies_of_the_best() {
        let p = rastrigin();
        let mut i = Island::new(&p, small("ga"), 1, 0).unwrap();
        let best = i.best().clone();
        let out = i.emigrants(3, &Selection::Best);
        assert_eq!(out.len(), 3);
        assert_eq!(out[0], best);
        assert!(out.windows(2).all(|w| w[0].evaluation.objective <= w[1].evaluation.objective));
        assert_eq!(i.best(), &best, "emigration copies");
    }

    #[test]
    fn invalid_configurations_are_refused_with_the_field() {
        let p = rastrigin();
        let config = IslandConfig::with_algorithm(AlgorithmConfig::Ga(GaConfig { elite: 100, ..Default::default() }));
        let e = Island::new(&p, config, 0, 0).unwrap_err();
        assert_eq!(e.field, "ga.elite");
        assert!(e.to_string().contains("ga.elite"), "{e}");
        let config: IslandConfig =
            serde_json::from_str(r#"{"algorithm": {"ipso": {"population": 20}}, "constraints": "feasibility"}"#)
                .unwrap();
        assert_eq!(config.algorithm.population(), 20);
        assert_eq!(config.constraints, ConstraintHandling::Feasibility);
        assert!(config.repair);
        assert!(serde_json::from_str::<IslandConfig>(r#"{"algorithm": {"de": {}}}"#).is_err());
    }

    #[test]
    fn a_snapshot_resumes_only_its_own_algorithm_and_intact_state() {
        let p = rastrigin();
        let ga = Island::new(&p, small("ga"), 1, 0).unwrap();
        let e = Island::resume(&small("ipso"), ga.snapshot()).unwrap_err();
        assert_eq!(e.field, "snapshot.algorithm");
        assert!(e.reason.contains("ga"), "{e}");
        let mut cut = ga.snapshot();
        cut.population.truncate(cut.population.len() / 2);
        assert_eq!(Island::resume(&small("ga"), cut).unwrap_err().field, "ga.state");
        let mut other_size = small("ga");
        other_size.algorithm.set_population(31);
        assert_eq!(Island::resume(&other_size, ga.snapshot()).unwrap_err().field, "ga.state");
        let mut wrong_dimension = ga.snapshot();
        wrong_dimension.dimension = 11;
        assert_eq!(Island::resume(&small("ga"), wrong_dimension).unwrap_err().field, "snapshot.dimension");
    }

    /// Adding an algorithm is one `Algorithm` + `Population` implementation: this
    /// random search runs on an island, on the executor and migrates, with no other
    /// change anywhere.
    mod a_new_algorithm {
        use std::sync::Arc;

        use rand::{Rng, RngCore};

        use super::*;
        use crate::algorithm::{Algorithm, Population, StepContext};
        use crate::executor::{Ending, Executor};
        use crate::stop::{StopCriteria, StopReason};

        #[derive(Debug, Clone)]
        struct RandomSearch(usize);

        #[derive(Debug, Clone)]
        struct Samples(Vec<Individual>);

        impl Algorithm for RandomSearch {
            fn name(&self) -> &'static str {
                "random"
            }
            fn population(&self) -> usize {
                self.0
            }
            fn set_population(&mut self, population: usize) {
                self.0 = population;
            }
            fn validate(&self) -> Result<(), ConfigError> {
                if self.0 == 0 { Err(ConfigError::new("random.population", "must be at least 1")) } else { Ok(()) }
            }
            fn init(&self, problem: &dyn Problem, ctx: &StepContext, rng: &mut dyn RngCore) -> Box<dyn Population> {
                Box::new(Samples((0..self.0).map(|_| ctx.start(problem, rng)).collect()))
            }
            fn restore(&self, _saved: &[u8]) -> Result<Box<dyn Population>, ConfigError> {
                Err(ConfigError::new("random.state", "not saved"))
            }
        }

        impl Population for Samples {
            fn step(&mut self, problem: &dyn Problem, ctx: &StepContext, rng: &mut dyn RngCore) -> u64 {
                for m in &mut self.0 {
                    let genome: Vec<f64> = (0..problem.dimension()).map(|_| rng.random()).collect();
                    let candidate = Individual::evaluated(problem, genome);
                    if ctx.handling.better(&candidate.evaluation, &m.evaluation) {
                        *m = candidate;
                    }
                }
                self.0.len() as u64
            }
            fn best(&self, handling: ConstraintHandling) -> &Individual {
                self.0.iter().min_by(|a, b| handling.compare(&a.evaluation, &b.evaluation)).unwrap()
            }
            fn len(&self) -> usize {
                self.0.len()
            }
            fn member(&self, i: usize) -> &Individual {
                &self.0[i]
            }
            fn current(&self, i: usize) -> &Evaluation {
                &self.0[i].evaluation
            }
            fn replace(&mut self, slot: usize, migrant: &Individual, _ctx: &StepContext) {
                self.0[slot] = migrant.clone();
            }
            fn save(&self) -> Vec<u8> {
                Vec::new()
            }
        }

        #[test]
        fn runs_on_the_executor_and_trades_migrants_with_a_ga() {
            let p = rastrigin();
            let island =
                Island::with_algorithm(&p, Arc::new(RandomSearch(8)), ConstraintHandling::Paper, false, 3, 0).unwrap();
            assert_eq!(island.algorithm().name(), "random");
            let first = island.best().evaluation.objective;
            let stop = StopCriteria { max_generations: 20, stagnation: 0, ..Default::default() };
            let done = Executor::new(&p, island).stop_when(stop).run().unwrap();
            assert_eq!(done.ending, Ending::Criteria(StopReason::MaxGenerations { generations: 20 }));
            let mut random = done.island;
            assert_eq!(random.evaluations(), 8 + 20 * 8);
            assert!(random.best().evaluation.objective <= first);
            let mut ga = Island::new(&p, small("ga"), 3, 1).unwrap();
            let best_ga = ga.emigrants(1, &Selection::Best);
            let stats = random.immigrate(&best_ga, &Replacement::Worst);
            assert_eq!(stats.accepted + stats.declined, 1);
            assert_eq!(ga.immigrate(&random.emigrants(2, &Selection::Best), &Replacement::Worst).malformed, 0);
        }
    }

    #[test]
    fn island_streams_differ() {
        use rand::Rng;
        let a: u64 = island_rng(9, 0).random();
        let b: u64 = island_rng(9, 1).random();
        let c: u64 = island_rng(10, 0).random();
        assert!(a != b && a != c && b != c);
        assert_eq!(island_rng(9, 1), island_rng(9, 1));
    }

    mod properties {
        use super::*;
        use proptest::prelude::*;

        fn gene() -> impl Strategy<Value = f64> {
            prop_oneof![8 => 0.0f64..=1.0, 1 => -1.0f64..2.0, 1 => Just(f64::NAN), 1 => Just(f64::INFINITY)]
        }

        fn any_migrant() -> impl Strategy<Value = Migrant> {
            (
                proptest::collection::vec(gene(), 9..12),
                prop_oneof![4 => -50.0f64..50.0, 1 => Just(f64::NAN)],
                prop_oneof![4 => Just(0.0), 1 => -1.0f64..1.0],
            )
                .prop_map(|(genome, objective, violation)| Migrant {
                    genome,
                    evaluation: Evaluation { objective, violation, feasible: violation == 0.0, fitness: objective },
                })
        }

        proptest! {
            #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]
            #[test]
            fn immigration_counts_everyone_and_keeps_members_valid(
                migrants in proptest::collection::vec(any_migrant(), 0..40),
                name in prop_oneof![Just("ga"), Just("ipso"), Just("pso")],
                policy in prop_oneof![Just(Replacement::Worst), Just(Replacement::Random), Just(Replacement::Fair)],
            ) {
                let p = rastrigin();
                let mut island = Island::new(&p, small(name), 0, 0).unwrap();
                let malformed = migrants.iter().filter(|m| !island.is_well_formed(m)).count();
                let stats = island.immigrate(&migrants, &policy);
                prop_assert_eq!(stats.malformed, malformed);
                prop_assert_eq!(stats.accepted + stats.rejected(), migrants.len());
                for m in island.emigrants(30, &Selection::Best) {
                    prop_assert!(island.is_well_formed(&m));
                }
                island.step(&p);
                prop_assert_eq!(island.generation(), 1);
            }
        }
    }
}
