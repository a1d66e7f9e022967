//! What an island algorithm is, as two small traits after argmin's `Solver` (parameters
//! that start and advance a search) and its `State` (what the search holds between
//! generations):
//!
//! - [`Algorithm`]: the parameters. It validates itself, builds the initial
//!   [`Population`] and restores a saved one.
//! - [`Population`]: the running search. It advances one generation at a time, names
//!   its best, offers its members to emigrant selection, takes immigrants into a slot,
//!   and saves itself as bytes.
//!
//! An [`Island`](crate::Island) drives any pair of them; the built-in algorithms are
//! registered by name in [`registry`](crate::registry). Nothing here does I/O or
//! knows about processes or migration transport.

use dyn_clone::DynClone;
use std::any::Any;
use std::fmt::Debug;

use rand::RngCore;
use thiserror::Error;

use crate::operators::clamp_unit;
use crate::problem::{ConstraintHandling, Evaluation, Individual, Problem};

/// A configuration value out of range.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
#[error("invalid configuration `{field}`: {reason}")]
pub struct ConfigError {
    /// The offending field, e.g. `ga.mutation_rate`.
    pub field: String,
    /// Why it is rejected.
    pub reason: String,
}

impl ConfigError {
    /// A rejection of `field` for `reason`.
    pub fn new(field: impl Into<String>, reason: impl Into<String>) -> Self {
        Self { field: field.into(), reason: reason.into() }
    }
}

/// What an algorithm's generation needs to know besides its own state.
#[derive(Clone, Copy)]
pub struct StepContext<'a> {
    /// How infeasible solutions are ranked.
    pub handling: ConstraintHandling,
    /// Whether the problem's repair follows the adjustment into `[0, 1]`.
    pub repair: bool,
    /// Generations completed before this one.
    pub generation: u64,
    /// Whether the loop around the step has been told to end (a stop, a signal, the
    /// coordinator gone): a step that would wait (the memetic island for its climb)
    /// asks it, and gives up waiting when it says so. Called on the step's thread.
    pub interrupt: Option<&'a dyn Fn() -> bool>,
}

impl std::fmt::Debug for StepContext<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("StepContext")
            .field("handling", &self.handling)
            .field("repair", &self.repair)
            .field("generation", &self.generation)
            .field("interrupt", &self.interrupt.is_some())
            .finish()
    }
}

impl StepContext<'_> {
    /// The context of a step nobody interrupts.
    pub fn new(handling: ConstraintHandling, repair: bool, generation: u64) -> Self {
        StepContext { handling, repair, generation, interrupt: None }
    }

    /// Whether the loop around the step has been told to end.
    pub fn interrupted(&self) -> bool {
        self.interrupt.is_some_and(|f| f())
    }

    /// The individual adjustment into `[0, 1]`, then the optional repair, then the
    /// evaluation: the one place every algorithm brings a new genome back into shape
    /// (see [`Problem::repair_and_evaluate`]).
    pub fn adjust_and_evaluate(&self, problem: &dyn Problem, genome: &mut [f64]) -> Evaluation {
        clamp_unit(genome);
        if self.repair { problem.repair_and_evaluate(genome) } else { problem.evaluate(genome) }
    }

    /// [`StepContext::adjust_and_evaluate`] of a generation's new genomes at once
    /// ([`Problem::evaluate_batch`]), their evaluations written to `out` in order.
    pub fn adjust_and_evaluate_batch(&self, problem: &dyn Problem, genomes: &mut [&mut [f64]], out: &mut [Evaluation]) {
        for genome in genomes.iter_mut() {
            clamp_unit(genome);
        }
        problem.evaluate_batch(genomes, self.repair, out);
    }

    /// A heuristic start: the problem's initial genome, adjusted and evaluated.
    pub fn start(&self, problem: &dyn Problem, rng: &mut dyn RngCore) -> Individual {
        let mut genome = problem.initial(rng);
        assert_eq!(genome.len(), problem.dimension(), "Problem::initial returned a genome of the wrong length");
        let evaluation = self.adjust_and_evaluate(problem, &mut genome);
        Individual { genome, evaluation }
    }
}

/// An algorithm's parameters: they check themselves and start (or restore) a search.
pub trait Algorithm: Debug + Send + Sync {
    /// The short name the registry knows it by (`ga`, `ipso`, `pso`, …).
    fn name(&self) -> &'static str;

    /// The population (swarm) size.
    fn population(&self) -> usize;

    /// Sets the population size (an algorithm with derived sizes keeps their shares).
    fn set_population(&mut self, population: usize);

    /// Checks every parameter, naming the first one out of range.
    fn validate(&self) -> Result<(), ConfigError>;

    /// The initial population (one evaluation per member).
    fn init(&self, problem: &dyn Problem, ctx: &StepContext, rng: &mut dyn RngCore) -> Box<dyn Population>;

    /// A population saved by [`Population::save`] with these parameters.
    fn restore(&self, saved: &[u8]) -> Result<Box<dyn Population>, ConfigError>;
}

/// A running search: what an algorithm holds from one generation to the next.
///
/// A `Box<dyn Population>` clones (dyn-clone), and `&dyn Population` upcasts to
/// `&dyn Any` for tests and tools that inspect one algorithm's state.
pub trait Population: Debug + Send + Any + DynClone {
    /// Advances one generation; returns the number of evaluations made.
    fn step(&mut self, problem: &dyn Problem, ctx: &StepContext, rng: &mut dyn RngCore) -> u64;

    /// The best solution held (for a swarm: the global best).
    fn best(&self, handling: ConstraintHandling) -> &Individual;

    /// The number of members emigrant selection and immigrant replacement work on.
    fn len(&self) -> usize;

    /// Never true: a population has at least one member.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Member `i` as migration sees it (for a swarm: particle `i`'s personal best).
    fn member(&self, i: usize) -> &Individual;

    /// The evaluation of member `i`'s current point, for population statistics (for
    /// a swarm: the particle's position as last evaluated).
    fn current(&self, i: usize) -> &Evaluation;

    /// Puts `migrant` in place of member `slot`.
    fn replace(&mut self, slot: usize, migrant: &Individual, ctx: &StepContext);

    /// The whole state as bytes, for [`Algorithm::restore`].
    fn save(&self) -> Vec<u8>;
}

dyn_clone::clone_trait_object!(Population);

/// The binary form of saved populations (bincode's standard configuration).
pub(crate) const BINCODE: bincode::config::Configuration = bincode::config::standard();

/// Saves a serde state as bytes.
pub(crate) fn save_state<T: serde::Serialize>(state: &T) -> Vec<u8> {
    bincode::serde::encode_to_vec(state, BINCODE).expect("an in-memory population always encodes")
}

/// Restores a serde state saved by [`save_state`], refusing trailing or missing bytes.
pub(crate) fn restore_state<T: serde::de::DeserializeOwned>(name: &str, saved: &[u8]) -> Result<T, ConfigError> {
    let bad = |reason: String| ConfigError::new(format!("{name}.state"), reason);
    let (state, used) = bincode::serde::decode_from_slice(saved, BINCODE).map_err(|e| bad(e.to_string()))?;
    if used != saved.len() {
        return Err(bad(format!("{} trailing bytes", saved.len() - used)));
    }
    Ok(state)
}
