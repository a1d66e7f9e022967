//! Island-model population methods for the skyisles UAV optimizer: the seed's GA
//! and improved PSO, the PSO baseline, migration policies, stop criteria, the size
//! limits every configuration is checked against ([`limits`]) and a single-island
//! driver.
//!
//! The shape follows argmin and pagmo2: a [`Problem`] is a small pure trait over
//! normalized genomes in `[0, 1]^d`; an [`Island`] advances its algorithm one
//! generation at a time and serializes whole; selection, replacement and topology
//! are separate pure pieces ([`migration`]); only a driver ([`run`], or a
//! coordinator using [`StopTracker`]) loops and stops. Nothing here does I/O or
//! knows about processes.
//!
//! The seed is T. V. Chien, N. M. Quan, O.-S. Shin, V.-D. Nguyen, "Metaheuristic
//! Optimization of Trajectory and Dynamic Time Splitting for UAV Communication
//! Systems", arXiv 2504.20425.
//!
//! # Two islands on a ring, by hand
//!
//! ```
//! use std::time::Instant;
//! use skyisles_evolve::*;
//!
//! let problem = Benchmark::new(TestFunction::Rastrigin, 5);
//! let config = IslandConfig::with_algorithm(AlgorithmConfig::by_name("ipso").unwrap());
//! let mut islands: Vec<Island> =
//!     (0..2).map(|id| Island::new(&problem, config.clone(), 42, id).unwrap()).collect();
//! let topology: Topology = "ring".parse().unwrap();
//! let mut tracker = StopTracker::new(StopCriteria { max_generations: 50, ..Default::default() });
//! let start = Instant::now();
//! loop {
//!     let best = islands.iter().map(Island::best_score).min_by(Score::total_cmp).unwrap();
//!     let evaluations = islands.iter().map(Island::evaluations).sum();
//!     if tracker.observe(islands[0].generation(), best, evaluations, start.elapsed()).is_some() {
//!         break;
//!     }
//!     for island in &mut islands {
//!         island.step(&problem);
//!     }
//!     if islands[0].generation() % 10 == 0 {
//!         let outgoing: Vec<Vec<Migrant>> =
//!             islands.iter_mut().map(|i| i.emigrants(2, &Selection::Best)).collect();
//!         for (from, migrants) in outgoing.iter().enumerate() {
//!             for to in topology.targets(from, islands.len()) {
//!                 islands[to].immigrate(migrants, &Replacement::Fair);
//!             }
//!         }
//!     }
//! }
//! assert_eq!(islands[0].generation(), 50);
//! ```

pub mod benchmarks;
pub mod driver;
pub mod ga;
pub mod island;
pub mod limits;
pub mod migration;
pub mod operators;
pub mod problem;
pub mod stop;
pub mod swarm;
pub mod uav;

pub use benchmarks::{Benchmark, TestFunction};
pub use driver::{GenerationRecord, Outcome, run};
pub use ga::GaConfig;
pub use island::{
    AlgorithmConfig, ConfigError, ImmigrationStats, Island, IslandConfig, Migrant, Population, PopulationStats,
    island_rng,
};
pub use limits::{MAX_GENERATIONS, MAX_POPULATION, MAX_POPULATION_GENES, MAX_TIME_LIMIT, check_population_genes};
pub use migration::{PolicyParseError, Replacement, ReplacementPlan, Selection, Topology, TopologyError};
pub use problem::{ConstraintHandling, Evaluation, Individual, Problem, Score};
pub use stop::{StopCriteria, StopReason, StopTracker};
pub use swarm::{Inertia, IpsoConfig, PsoConfig};
pub use uav::{UavInit, UavProblem, v_shape_solution};
