//! The genetic algorithm of the seed (Algorithm 1 of Chien, Quan, Shin, Nguyen,
//! "Metaheuristic Optimization of Trajectory and Dynamic Time Splitting for UAV
//! Communication Systems", arXiv 2504.20425).
//!
//! One generation: keep the `elite` best members unchanged; fill the rest of the
//! next population with children of roulette-selected parents (p_k = F_k / Σ F_j on
//! the selection values of the constraint handling), made by gene-wise arithmetic
//! crossover at rate ε_c, Gaussian mutation N(0, U⁻²) at gene rate ε_m, the
//! individual adjustment back into `[0, 1]` and, if enabled, the problem's repair.
//!
//! Readings of the seed. "N(0, U⁻²)" is a variance, so the mutation's standard
//! deviation is 1/U in normalized units; the seed gives no value for U, and it
//! names elitism without a count. Both are configuration values; the defaults
//! (U = 40, 10 elites) were chosen by measurement on the `seed` preset, recorded in
//! the crate README ("GA readings measured").

use rand::RngCore;
use rand_distr::Normal;
use serde::{Deserialize, Serialize};

use crate::algorithm::{Algorithm, ConfigError, Population, StepContext, restore_state, save_state};
use crate::draws::Draws;
use crate::limits::MAX_POPULATION;
use crate::operators::{GaussianMutation, arithmetic_crossover, cumulate, roulette_pick, roulette_weights};
use crate::problem::{ConstraintHandling, Evaluation, Individual, Problem};

/// Parameters of the GA, with the seed's defaults.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GaConfig {
    /// Population size S.
    pub population: usize,
    /// Members copied unchanged into the next generation (the seed gives no count).
    pub elite: usize,
    /// Gene crossover rate ε_c.
    pub crossover_rate: f64,
    /// Gene mutation rate ε_m.
    pub mutation_rate: f64,
    /// U of the mutation N(0, U⁻²): the mutation step's standard deviation is 1/U
    /// (the seed gives no value; 40 = N of the `seed` preset, see the module docs).
    pub mutation_u: f64,
}

impl Default for GaConfig {
    fn default() -> Self {
        Self { population: 100, elite: 10, crossover_rate: 0.8, mutation_rate: 0.1, mutation_u: 40.0 }
    }
}

impl GaConfig {
    /// Sets the population, keeping the elite's share of it (at least one member when
    /// there was an elite, and always fewer than the population).
    pub fn set_population(&mut self, population: usize) {
        let share = self.elite as f64 / self.population.max(1) as f64;
        let elite = (share * population as f64).round() as usize;
        self.elite = elite.max(usize::from(self.elite > 0)).min(population.saturating_sub(1));
        self.population = population;
    }

    /// Checks every parameter, naming the first one out of range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if self.population < 2 {
            return Err(ConfigError::new("ga.population", "must be at least 2"));
        }
        if self.population > MAX_POPULATION {
            return Err(ConfigError::new("ga.population", format!("must be at most {MAX_POPULATION}")));
        }
        if self.elite >= self.population {
            return Err(ConfigError::new("ga.elite", "must be smaller than the population"));
        }
        check_rate("ga.crossover_rate", self.crossover_rate)?;
        check_rate("ga.mutation_rate", self.mutation_rate)?;
        if !(self.mutation_u.is_finite() && self.mutation_u > 0.0) {
            return Err(ConfigError::new("ga.mutation_u", "must be a positive number"));
        }
        Ok(())
    }

    fn noise(&self) -> Normal<f64> {
        Normal::new(0.0, 1.0 / self.mutation_u).expect("validated mutation_u")
    }
}

/// Checks that a probability lies in `[0, 1]`.
pub(crate) fn check_rate(field: &'static str, rate: f64) -> Result<(), ConfigError> {
    if (0.0..=1.0).contains(&rate) { Ok(()) } else { Err(ConfigError::new(field, "must be a probability in [0, 1]")) }
}

/// Buffers reused from generation to generation; not part of the saved state.
#[derive(Debug, Clone, Default)]
struct Scratch {
    next: Vec<Individual>,
    spare: Vec<f64>,
    order: Vec<usize>,
    values: Vec<f64>,
    weights: Vec<f64>,
    cumulative: Vec<f64>,
    evaluated: Vec<Evaluation>,
}

impl Algorithm for GaConfig {
    fn name(&self) -> &'static str {
        "ga"
    }

    fn population(&self) -> usize {
        self.population
    }

    fn set_population(&mut self, population: usize) {
        GaConfig::set_population(self, population);
    }

    fn validate(&self) -> Result<(), ConfigError> {
        GaConfig::validate(self)
    }

    fn init(&self, problem: &dyn Problem, ctx: &StepContext, rng: &mut dyn RngCore) -> Box<dyn Population> {
        let members = (0..self.population).map(|_| ctx.start(problem, rng)).collect();
        Box::new(GaState { config: self.clone(), members, scratch: Scratch::default() })
    }

    fn restore(&self, saved: &[u8]) -> Result<Box<dyn Population>, ConfigError> {
        let members: Vec<Individual> = restore_state("ga", saved)?;
        if members.len() != self.population {
            return Err(ConfigError::new("ga.state", format!("{} members, not {}", members.len(), self.population)));
        }
        Ok(Box::new(GaState { config: self.clone(), members, scratch: Scratch::default() }))
    }
}

/// The GA's population. Saves the members alone (the parameters come with the
/// algorithm, the buffers are rebuilt).
#[derive(Debug, Clone)]
pub struct GaState {
    config: GaConfig,
    /// The current members, in no particular order.
    pub members: Vec<Individual>,
    scratch: Scratch,
}

impl Population for GaState {
    fn step(&mut self, problem: &dyn Problem, ctx: &StepContext, rng: &mut dyn RngCore) -> u64 {
        let rng = &mut Draws::new(rng);
        let config = &self.config;
        let s = self.members.len();
        let d = problem.dimension();
        let sc = &mut self.scratch;
        if sc.next.len() != s {
            sc.next = self.members.clone();
        }
        sc.spare.resize(d, 0.0);

        // Elitism.
        sc.order.clear();
        sc.order.extend(0..s);
        let members = &self.members;
        // The elite as a stable sort would rank them (ties by index), without sorting the
        // rest.
        let rank = |a: &usize, b: &usize| {
            ctx.handling.compare(&members[*a].evaluation, &members[*b].evaluation).then(a.cmp(b))
        };
        let elite = config.elite.min(s);
        if elite > 0 && elite < s {
            sc.order.select_nth_unstable_by(elite - 1, rank);
        }
        sc.order[..elite].sort_unstable_by(rank);
        for (slot, &k) in sc.order[..elite].iter().enumerate() {
            sc.next[slot].clone_from(&members[k]);
        }

        // Roulette wheel on the handling's selection values.
        ctx.handling.selection_values(members.iter().map(|m| &m.evaluation), &mut sc.values);
        roulette_weights(&sc.values, &mut sc.weights);
        cumulate(&sc.weights, &mut sc.cumulative);

        let mutation = GaussianMutation::new(config.mutation_rate, config.noise());
        let mut slot = elite;
        while slot < s {
            let a = &members[roulette_pick(&sc.cumulative, rng)].genome;
            let b = &members[roulette_pick(&sc.cumulative, rng)].genome;
            let has_second = slot + 1 < s;
            let (head, tail) = sc.next.split_at_mut(slot + 1);
            let first = &mut head[slot];
            let second_genome = if has_second { &mut tail[0].genome } else { &mut sc.spare };
            arithmetic_crossover(a, b, config.crossover_rate, rng, &mut first.genome, second_genome);
            mutation.apply(&mut first.genome, rng);
            if has_second {
                mutation.apply(&mut tail[0].genome, rng);
            }
            slot += 2;
        }
        // The children, evaluated together (no evaluation draws a random number, so
        // the draws are those of evaluating each child as it is made).
        let children = &mut sc.next[elite..];
        let mut genomes: Vec<&mut [f64]> = children.iter_mut().map(|c| c.genome.as_mut_slice()).collect();
        sc.evaluated.resize(genomes.len(), Evaluation::unconstrained(f64::INFINITY));
        ctx.adjust_and_evaluate_batch(problem, &mut genomes, &mut sc.evaluated);
        for (child, evaluation) in children.iter_mut().zip(&sc.evaluated) {
            child.evaluation = *evaluation;
        }
        std::mem::swap(&mut self.members, &mut sc.next);
        (s - elite) as u64
    }

    fn best(&self, handling: ConstraintHandling) -> &Individual {
        self.members.iter().min_by(|a, b| handling.compare(&a.evaluation, &b.evaluation)).expect("never empty")
    }

    fn len(&self) -> usize {
        self.members.len()
    }

    fn member(&self, i: usize) -> &Individual {
        &self.members[i]
    }

    fn current(&self, i: usize) -> &Evaluation {
        &self.members[i].evaluation
    }

    fn replace(&mut self, slot: usize, migrant: &Individual, _ctx: &StepContext) {
        self.members[slot].clone_from(migrant);
    }

    fn save(&self) -> Vec<u8> {
        save_state(&self.members)
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn resizing_keeps_the_elite_share_and_stays_valid() {
        let mut c = super::GaConfig::default();
        c.set_population(60);
        assert_eq!((c.population, c.elite), (60, 6));
        c.set_population(8);
        assert_eq!((c.population, c.elite), (8, 1));
        c.validate().unwrap();
        let mut none = super::GaConfig { elite: 0, ..Default::default() };
        none.set_population(50);
        assert_eq!(none.elite, 0);
    }

    use super::*;
    use rand::SeedableRng;
    use rand_distr::Distribution;
    use rand_pcg::Pcg64;

    #[test]
    fn default_mutation_step_is_one_over_u() {
        let c = GaConfig::default();
        assert_eq!((c.population, c.elite, c.mutation_u), (100, 10, 40.0));
        let noise = c.noise();
        let mut rng = Pcg64::seed_from_u64(8);
        let n = 50_000;
        let var = (0..n).map(|_| noise.sample(&mut rng).powi(2)).sum::<f64>() / n as f64;
        assert!((var.sqrt() - 0.025).abs() < 5e-4, "{}", var.sqrt());
        let bad = GaConfig { mutation_u: 0.0, ..c };
        assert_eq!(bad.validate().unwrap_err().field, "ga.mutation_u");
    }
}
