//! The single-island driver: one island on the [`Executor`] with a history observer
//! and the stop criteria.

use std::time::Duration;

use serde::{Deserialize, Serialize};

use crate::algorithm::ConfigError;
use crate::executor::{Ending, Executor, LoopError, Observer, View};
use crate::island::{Island, IslandConfig};
use crate::problem::{Individual, Problem};
use crate::stop::{StopCriteria, StopReason};
use crate::swarm::IpsoConfig;

/// The state of a run after one generation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GenerationRecord {
    /// Generations completed (0 is the initial population).
    pub generation: u64,
    /// Seconds since the loop started.
    pub time_s: f64,
    /// Objective of the best member.
    pub best_objective: f64,
    /// Seed fitness of the best member.
    pub best_fitness: f64,
    /// Whether the best member is feasible.
    pub best_feasible: bool,
    /// Mean seed fitness of the population.
    pub mean_fitness: f64,
    /// Fraction of feasible members.
    pub feasible_fraction: f64,
    /// Evaluations so far.
    pub evaluations: u64,
}

/// What a run produced.
#[derive(Debug, Clone, PartialEq)]
pub struct Outcome {
    /// The best solution found and its evaluation.
    pub best: Individual,
    /// One record per generation, the initial population first.
    pub history: Vec<GenerationRecord>,
    /// Why the run stopped.
    pub stop: StopReason,
    /// Generations completed.
    pub generations: u64,
    /// Evaluations made.
    pub evaluations: u64,
    /// Wall time of the whole run, initialization included.
    pub elapsed: Duration,
}

impl GenerationRecord {
    /// The record without its time (what two runs of the same seed share).
    pub fn untimed(&self) -> Self {
        Self { time_s: 0.0, ..*self }
    }
}

impl Outcome {
    /// The history without its times (see [`GenerationRecord::untimed`]).
    pub fn untimed_history(&self) -> Vec<GenerationRecord> {
        self.history.iter().map(GenerationRecord::untimed).collect()
    }

    /// Evaluations per second of wall time.
    pub fn evaluations_per_second(&self) -> f64 {
        self.evaluations as f64 / self.elapsed.as_secs_f64().max(f64::MIN_POSITIVE)
    }
}

/// Runs one island from its initial population until `stop` says so.
///
/// An IPSO horizon left at [`IpsoConfig::DEFAULT_HORIZON`] is taken as "not set"
/// and replaced by `stop.max_generations` (unless that is `u64::MAX`, i.e. no
/// generation bound), so the inertia schedule spans the run's budget as the seed's
/// t/T does; at the default budget of 6000 nothing changes. Any other horizon is
/// used as given.
pub fn run(
    problem: &dyn Problem,
    config: &IslandConfig,
    stop: &StopCriteria,
    seed: u64,
) -> Result<Outcome, ConfigError> {
    let mut config = config.clone();
    if config.algorithm.horizon() == Some(IpsoConfig::DEFAULT_HORIZON) && stop.max_generations != u64::MAX {
        config = config.with_generation_budget(stop.max_generations);
    }
    let island = Island::new(problem, config, seed, 0)?;
    let mut history = Vec::new();
    let finished = Executor::new(problem, island)
        .stop_when(stop.clone())
        .observe(History(&mut history))
        .run()
        .expect("an isolated island with an in-memory history cannot fail");
    let Ending::Criteria(reason) = finished.ending else { unreachable!("only the stop criteria end an isolated run") };
    let island = finished.island;
    Ok(Outcome {
        best: island.best().clone(),
        history,
        stop: reason,
        generations: island.generation(),
        evaluations: island.evaluations(),
        elapsed: finished.elapsed,
    })
}

/// Collects one [`GenerationRecord`] per generation, the starting population first.
#[derive(Debug)]
pub struct History<'h>(pub &'h mut Vec<GenerationRecord>);

impl Observer for History<'_> {
    fn started(&mut self, view: &View<'_>) -> Result<(), LoopError> {
        self.0.push(record(view));
        Ok(())
    }

    fn stepped(&mut self, view: &View<'_>) -> Result<(), LoopError> {
        self.0.push(record(view));
        Ok(())
    }
}

/// The history record of an island's current state.
fn record(view: &View<'_>) -> GenerationRecord {
    let island = view.island;
    let best = island.best().evaluation;
    let stats = island.statistics();
    GenerationRecord {
        generation: island.generation(),
        time_s: view.elapsed.as_secs_f64(),
        best_objective: best.objective,
        best_fitness: best.fitness,
        best_feasible: best.feasible,
        mean_fitness: stats.mean_fitness,
        feasible_fraction: stats.feasible_fraction,
        evaluations: island.evaluations(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::benchmarks::{Benchmark, TestFunction};
    use crate::problem::ConstraintHandling;
    use crate::registry::AlgorithmConfig;
    use crate::uav::UavProblem;

    /// 1500 generations of the default population (100), with IPSO's inertia
    /// schedule spanning the same budget.
    const GENERATIONS: u64 = 1500;

    fn config(name: &str, generations: u64) -> IslandConfig {
        let mut algorithm = AlgorithmConfig::by_name(name).unwrap();
        if let AlgorithmConfig::Ipso(c) = &mut algorithm {
            c.horizon = generations;
        }
        IslandConfig::with_algorithm(algorithm)
    }

    fn best_value(function: TestFunction, name: &str, seed: u64) -> f64 {
        let problem = Benchmark::new(function, 10);
        let stop = StopCriteria { max_generations: GENERATIONS, stagnation: 0, ..Default::default() };
        let outcome = run(&problem, &config(name, GENERATIONS), &stop, seed).unwrap();
        assert_eq!(outcome.stop, StopReason::MaxGenerations { generations: GENERATIONS });
        outcome.best.evaluation.objective
    }

    /// Stated tolerances on the distance to the optimum value 0, dimension 10, for the
    /// median of seeds 1–5 (one seed alone is a coin toss near a basin's edge).
    /// Sphere: all converge (PSO exactly). Rastrigin (a unit step in one coordinate
    /// costs ≈ 1): IPSO ends in or next to the global basin; PSO, with constant inertia
    /// and no mutation, converges prematurely a few basins away, as gbest-PSO is known
    /// to; the GA (10 elites, mutation σ = 1/U = 0.025 of the range) a few unit steps
    /// away (over seeds 1–24: median 2.99, upper quartile 3.98). Rosenbrock: all reach
    /// the valley floor near the optimum (seeds 1–5, median: GA 0.17, IPSO 5.5, PSO 0.11).
    #[test]
    fn each_algorithm_reaches_the_known_optima_within_tolerance() {
        let cases = [
            (TestFunction::Sphere, "ga", 1e-4),
            (TestFunction::Sphere, "ipso", 1e-3),
            (TestFunction::Sphere, "pso", 1e-9),
            (TestFunction::Rastrigin, "ga", 4.0),
            (TestFunction::Rastrigin, "ipso", 2.0),
            (TestFunction::Rastrigin, "pso", 6.0),
            (TestFunction::Rosenbrock, "ga", 5.0),
            (TestFunction::Rosenbrock, "ipso", 10.0),
            (TestFunction::Rosenbrock, "pso", 10.0),
        ];
        for (function, name, tolerance) in cases {
            let mut v: Vec<f64> = (1..=5).map(|seed| best_value(function, name, seed)).collect();
            v.sort_by(f64::total_cmp);
            assert!(v[0] >= 0.0, "{function:?} {name}: {v:?} below the optimum");
            assert!(v[2] <= tolerance, "{function:?} {name}: median of {v:?} not within {tolerance}");
        }
    }

    #[test]
    fn optimization_beats_the_initial_population_by_far() {
        // A guard against a driver that does not search: the initial best of the
        // 10-d sphere is ~10; every algorithm must gain three orders of magnitude.
        for name in ["ga", "ipso", "pso"] {
            let problem = Benchmark::new(TestFunction::Sphere, 10);
            let stop = StopCriteria { max_generations: 300, stagnation: 0, ..Default::default() };
            let o = run(&problem, &config(name, 300), &stop, 0).unwrap();
            let first = o.history[0].best_objective;
            assert!(o.best.evaluation.objective < first * 1e-3, "{name}: {first} → {}", o.best.evaluation.objective);
        }
    }

    #[test]
    fn outcome_reports_history_counts_and_reason() {
        let problem = Benchmark::new(TestFunction::Ackley, 5);
        let stop = StopCriteria { max_generations: 40, ..Default::default() };
        for name in ["ga", "ipso", "pso"] {
            let o = run(&problem, &config(name, 40), &stop, 3).unwrap();
            assert_eq!(o.generations, 40);
            assert_eq!(o.history.len(), 41);
            assert_eq!(o.history.last().unwrap().evaluations, o.evaluations);
            assert!(o.history.windows(2).all(|w| w[1].best_objective <= w[0].best_objective
                && w[1].evaluations > w[0].evaluations
                && w[1].generation == w[0].generation + 1));
            assert_eq!(o.best.evaluation.objective, o.history.last().unwrap().best_objective);
            assert!(o.history.iter().all(|r| r.feasible_fraction == 1.0 && r.mean_fitness >= r.best_fitness));
            assert!(o.evaluations_per_second() > 0.0);
            let again = run(&problem, &config(name, 40), &stop, 3).unwrap();
            assert_eq!(again.untimed_history(), o.untimed_history(), "{name}: same seed, same history");
            assert!(o.history.windows(2).all(|w| w[0].time_s <= w[1].time_s), "{name}: times ascend");
            assert_eq!(again.best, o.best);
        }
    }

    #[test]
    fn stagnation_ends_a_run_that_cannot_improve() {
        // A flat function: nothing ever improves on the initial best.
        struct Flat;
        impl Problem for Flat {
            fn dimension(&self) -> usize {
                3
            }
            fn evaluate(&self, _: &[f64]) -> crate::problem::Evaluation {
                crate::problem::Evaluation::unconstrained(1.0)
            }
        }
        let stop = StopCriteria { stagnation: 25, ..Default::default() };
        let o = run(&Flat, &config("ga", 100), &stop, 0).unwrap();
        assert_eq!(o.stop, StopReason::Stagnation { generations: 25, last_improvement: 0 });
        assert_eq!(o.generations, 25);
    }

    #[test]
    fn every_algorithm_ends_feasible_on_the_seed_preset() {
        let problem = UavProblem::new(&skyisles_model::Scenario::default()).unwrap();
        let stop = StopCriteria { max_generations: 60, ..Default::default() };
        for constraints in [ConstraintHandling::Paper, ConstraintHandling::Feasibility] {
            for name in ["ga", "ipso", "pso"] {
                let config = IslandConfig { constraints, ..config(name, 60) };
                let o = run(&problem, &config, &stop, 11).unwrap();
                let e = o.best.evaluation;
                assert!(e.feasible, "{constraints:?} {name}: best infeasible");
                assert_eq!(e.fitness, e.objective);
                let delivered = UavProblem::delivered_mbit(&e);
                // The demand ξ is 20 Mbit; the straight path at δ = 0.5 delivers 28.8.
                assert!(delivered > 28.0, "{constraints:?} {name}: {delivered} Mbit");
                assert!(o.best.genome.iter().all(|g| (0.0..=1.0).contains(g)));
            }
        }
    }

    #[test]
    fn a_default_horizon_follows_the_generation_budget() {
        let problem = Benchmark::new(TestFunction::Rastrigin, 5);
        let stop = StopCriteria { max_generations: 120, stagnation: 0, ..Default::default() };
        let default = IslandConfig::with_algorithm(AlgorithmConfig::by_name("ipso").unwrap());
        assert_eq!(default.algorithm.horizon(), Some(IpsoConfig::DEFAULT_HORIZON));
        let spanned = default.clone().with_generation_budget(120);
        assert_eq!(spanned.algorithm.horizon(), Some(120));
        let a = run(&problem, &default, &stop, 4).unwrap();
        let b = run(&problem, &spanned, &stop, 4).unwrap();
        assert_eq!(a.untimed_history(), b.untimed_history(), "the default horizon is read as the budget");
        // An explicit horizon is kept: another schedule, another run.
        let explicit = default.clone().with_generation_budget(5000);
        let c = run(&problem, &explicit, &stop, 4).unwrap();
        assert_ne!(c.untimed_history(), a.untimed_history());
        // At the default budget the default horizon is the budget: nothing changes.
        let long = StopCriteria { max_generations: IpsoConfig::DEFAULT_HORIZON, ..stop };
        assert_eq!(default.algorithm.horizon(), Some(long.max_generations));
        // The GA and PSO have no horizon.
        let mut ga = AlgorithmConfig::by_name("ga").unwrap();
        ga.set_horizon(7);
        assert_eq!((ga.horizon(), ga), (None, AlgorithmConfig::by_name("ga").unwrap()));
    }
}
