//! Island-model population methods for the skyisles UAV optimizer: the seed's GA
//! and improved PSO, the PSO baseline, the memetic island, migration policies, stop criteria, the size
//! limits every configuration is checked against ([`limits`]) and a single-island
//! driver.
//!
//! The shape follows argmin and pagmo2: a [`Problem`] is a small pure trait over
//! normalized genomes in `[0, 1]^d`; an [`Algorithm`] (parameters) starts a
//! [`Population`] (the running search) that an [`Island`] advances one generation at a
//! time and saves whole ([`IslandSnapshot`]); the built-in algorithms are listed once,
//! in [`registry`]. Only the [`Executor`] loops: it steps an island, applies the stop
//! criteria, lets a [`Migrator`] exchange individuals and tells its [`Observer`]s.
//! Selection, replacement and topology are separate pure pieces ([`migration`]). The
//! single-island driver ([`run`]), the in-process [`archipelago`] ([`evolve`]) and the
//! worker process all run that one loop. Nothing here does I/O or knows about
//! processes.
//!
//! The seed is T. V. Chien, N. M. Quan, O.-S. Shin, V.-D. Nguyen, "Metaheuristic
//! Optimization of Trajectory and Dynamic Time Splitting for UAV Communication
//! Systems", arXiv 2504.20425.
//!
//! # Three islands on a ring, in one process
//!
//! ```
//! use skyisles_evolve::*;
//!
//! let problem = Benchmark::new(TestFunction::Rastrigin, 5);
//! let islands = ["ga", "ipso", "pso"]
//!     .map(|name| IslandConfig::with_algorithm(AlgorithmConfig::by_name(name).unwrap()))
//!     .to_vec();
//! let migration = Migration {
//!     topology: "ring".parse().unwrap(),
//!     interval: 10,
//!     migrants: 2,
//!     selection: Selection::Best,
//!     replacement: Replacement::Fair,
//!     sync: true,
//! };
//! let stop = StopCriteria { max_generations: 50, ..Default::default() };
//! let outcome = evolve(&problem, &ArchipelagoConfig { islands, migration, stop, seed: 42 }).unwrap();
//! assert_eq!(outcome.stop, StopReason::MaxGenerations { generations: 50 });
//! assert!(outcome.islands.iter().all(|i| i.generations == 50));
//! ```

pub mod algorithm;
pub mod archipelago;
pub mod benchmarks;
pub mod draws;
pub mod driver;
pub mod exchange;
pub mod executor;
pub mod ga;
pub mod island;
pub mod limits;
pub mod memetic;
pub mod migration;
pub mod operators;
pub mod problem;
pub mod registry;
pub mod stop;
pub mod swarm;
pub mod tally;
pub mod uav;

pub use algorithm::{Algorithm, ConfigError, Population, StepContext};
pub use archipelago::{
    ArchipelagoConfig, ArchipelagoError, ArchipelagoOutcome, ChannelLink, Glimpse, IslandOutcome, Watch, evolve,
    evolve_watched,
};
pub use benchmarks::{Benchmark, TestFunction};
pub use driver::{GenerationRecord, History, Outcome, run};
pub use exchange::{Arrival, Control, EpochMigrator, Link, Taken};
pub use executor::{Ending, Executor, Finished, Gate, Isolated, LoopError, MigrationStatus, Migrator, Observer, View};
pub use ga::GaConfig;
pub use island::{
    ImmigrationStats, Island, IslandConfig, IslandId, IslandSnapshot, Migrant, PopulationStats, island_rng,
};
pub use limits::{MAX_GENERATIONS, MAX_POPULATION, MAX_POPULATION_GENES, MAX_TIME_LIMIT, check_population_genes};
pub use memetic::{MemeticPopulation, SearchStart, SearchState};
pub use migration::{Migration, PolicyParseError, Replacement, ReplacementPlan, Selection, Topology, TopologyError};
pub use problem::{ConstraintHandling, Evaluation, Individual, LocalSearch, Problem, Score};
pub use registry::{AlgorithmConfig, AlgorithmName, MemeticConfig, UnknownAlgorithm};
pub use stop::{StopCriteria, StopReason, StopTracker};
pub use swarm::{
    AtBound, Inertia, InitialVelocity, IpsoConfig, MutationTarget, Neighbourhood, PersonalBest, PsoConfig, Swarm,
    VelocityForm,
};
pub use tally::{Contender, IslandReport, Leader, Membership, Tally};
pub use uav::{Split, UavInit, UavProblem, v_shape_solution};
