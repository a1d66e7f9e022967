//! Particle swarms: the seed's improved PSO (IPSO, Algorithm 2 of arXiv
//! 2504.20425) and the standard global-best PSO it is compared against
//! (J. Kennedy, R. Eberhart, "Particle swarm optimization", ICNN 1995,
//! doi 10.1109/ICNN.1995.488968, with Shi and Eberhart's inertia weight).
//!
//! One generation, for every particle: v ← w v + c1 r1 (pbest − x) + c2 r2 (gbest − x)
//! with r1, r2 ~ U(0, 1) per gene; x ← x + v kept in `[0, 1]` (plus the optional
//! repair); evaluate; update the personal best. Then the global best is updated
//! (synchronously, once per generation). IPSO then mutates: each gene of each
//! position receives N(0, σ²) with probability `mutation_rate`, clamped to `[0, 1]`.
//! A mutated position is the point the particle moves from next generation; it is
//! not evaluated on its own, so mutation costs no evaluation.
//!
//! IPSO's inertia is w = w_max − (w_max − w_min)(t/T)^0.5 with t the island's
//! generation count and T the configured `horizon` (set it to the run's maximum
//! generations); past T it stays at w_min. PSO keeps w constant. The seed's t/T runs
//! over the generation budget, so T should equal the run's maximum generations:
//! [`IslandConfig::with_generation_budget`](crate::IslandConfig::with_generation_budget)
//! sets it, and the driver [`run`](crate::run) does so itself when `horizon` is left
//! at [`IpsoConfig::DEFAULT_HORIZON`] (6000, the seed's budget, so a default run is
//! unchanged). An island built directly with [`Island::new`](crate::Island::new) uses
//! the horizon it is given.
//!
//! Readings of the seed: "N(0, 0.1)" is taken as a standard deviation of 0.1 in
//! normalized units; "some genes" as each gene with probability 0.1. The PSO
//! baseline's constant inertia is Clerc's 0.7298 (also pygmo's default).
//!
//! Option beyond the seed: `velocity_limit` bounds |v| per gene (off by default,
//! as the seed). A bound of 0.1 keeps IPSO's early, high-inertia swarm near the
//! feasible set; the crate README records what it measured at 30, 34 and 40 dBW.
//!
//! Velocities that decay below the smallest normal float are set to zero, in the
//! algorithm itself (deterministic and portable, unlike the CPU's flush-to-zero mode):
//! a converged swarm otherwise spends much of its time on subnormal arithmetic.
//!
//! Migration: an immigrant that replaces a particle becomes its position and its
//! personal best, and the particle's velocity is reset to zero (v_0 = 0, as for a
//! new particle): the old velocity pointed away from a point it no longer holds.
//! Velocities and personal bests of all other particles persist.

use std::any::Any;

use rand::{Rng, RngCore};
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

use crate::algorithm::{Algorithm, ConfigError, Population, StepContext, restore_state, save_state};
use crate::ga::check_rate;
use crate::limits::MAX_POPULATION;
use crate::operators::clamp_unit;
use crate::problem::{ConstraintHandling, Evaluation, Individual, Problem};

/// Parameters of IPSO, with the seed's defaults.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct IpsoConfig {
    /// Swarm size S.
    pub population: usize,
    /// Cognitive coefficient c1.
    pub c1: f64,
    /// Social coefficient c2.
    pub c2: f64,
    /// Inertia at t = 0.
    pub w_max: f64,
    /// Inertia at t = T.
    pub w_min: f64,
    /// T of the inertia schedule, in generations.
    pub horizon: u64,
    /// Per-gene probability of the Gaussian mutation.
    pub mutation_rate: f64,
    /// Standard deviation of the mutation, in normalized units.
    pub mutation_sigma: f64,
    /// Optional bound on |v| per gene; `None` leaves velocities unbounded, as the seed.
    pub velocity_limit: Option<f64>,
}

impl Default for IpsoConfig {
    fn default() -> Self {
        Self {
            population: 100,
            c1: 1.5,
            c2: 1.5,
            w_max: 0.9,
            w_min: 0.1,
            horizon: Self::DEFAULT_HORIZON,
            mutation_rate: 0.1,
            mutation_sigma: 0.1,
            velocity_limit: None,
        }
    }
}

/// Parameters of the baseline PSO (docs/model.md §7 R7).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PsoConfig {
    /// Swarm size S.
    pub population: usize,
    /// Cognitive coefficient c1.
    pub c1: f64,
    /// Social coefficient c2.
    pub c2: f64,
    /// Constant inertia w.
    pub inertia: f64,
    /// Optional bound on |v| per gene.
    pub velocity_limit: Option<f64>,
}

impl Default for PsoConfig {
    fn default() -> Self {
        Self { population: 100, c1: 1.5, c2: 1.5, inertia: 0.7298, velocity_limit: None }
    }
}

/// The inertia weight as a function of the generation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Inertia {
    /// w stays the same.
    Constant(f64),
    /// w = max − (max − min)(t/horizon)^0.5, then min once t ≥ horizon.
    SqrtDecay {
        /// w at t = 0.
        max: f64,
        /// w at t = horizon.
        min: f64,
        /// The horizon T in generations.
        horizon: u64,
    },
}

impl Inertia {
    /// The inertia at generation `t`.
    pub fn at(self, t: u64) -> f64 {
        match self {
            Self::Constant(w) => w,
            Self::SqrtDecay { max, min, horizon } => {
                let frac = if horizon == 0 { 1.0 } else { (t as f64 / horizon as f64).min(1.0) };
                max - (max - min) * frac.sqrt()
            }
        }
    }
}

/// What a swarm generation needs, whichever variant configured it.
#[derive(Debug, Clone, Copy)]
pub(crate) struct SwarmParams {
    pub population: usize,
    pub c1: f64,
    pub c2: f64,
    pub inertia: Inertia,
    pub mutation: Option<(f64, f64)>,
    pub velocity_limit: Option<f64>,
}

impl IpsoConfig {
    /// The default inertia horizon T: the seed's 6000-generation budget. The
    /// driver [`run`](crate::run) reads a horizon left at this value as "not set"
    /// and spans the schedule over the stop criteria's `max_generations` instead
    /// (identical at the default budget of 6000).
    pub const DEFAULT_HORIZON: u64 = 6000;

    pub(crate) fn params(&self) -> SwarmParams {
        SwarmParams {
            population: self.population,
            c1: self.c1,
            c2: self.c2,
            inertia: Inertia::SqrtDecay { max: self.w_max, min: self.w_min, horizon: self.horizon },
            mutation: Some((self.mutation_rate, self.mutation_sigma)),
            velocity_limit: self.velocity_limit,
        }
    }

    /// Checks every parameter, naming the first one out of range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.params().validate("ipso")?;
        check_rate("ipso.mutation_rate", self.mutation_rate)?;
        if !(self.mutation_sigma.is_finite() && self.mutation_sigma > 0.0) {
            return Err(ConfigError::new("ipso.mutation_sigma", "must be a positive number"));
        }
        if !(self.w_min.is_finite() && self.w_max.is_finite()) {
            return Err(ConfigError::new("ipso.w_max", "w_max and w_min must be finite"));
        }
        Ok(())
    }
}

impl PsoConfig {
    pub(crate) fn params(&self) -> SwarmParams {
        SwarmParams {
            population: self.population,
            c1: self.c1,
            c2: self.c2,
            inertia: Inertia::Constant(self.inertia),
            mutation: None,
            velocity_limit: self.velocity_limit,
        }
    }

    /// Checks every parameter, naming the first one out of range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if !self.inertia.is_finite() {
            return Err(ConfigError::new("pso.inertia", "must be finite"));
        }
        self.params().validate("pso")
    }
}

impl Algorithm for IpsoConfig {
    fn name(&self) -> &'static str {
        "ipso"
    }

    fn population(&self) -> usize {
        self.population
    }

    fn set_population(&mut self, population: usize) {
        self.population = population;
    }

    fn horizon(&self) -> Option<u64> {
        Some(self.horizon)
    }

    fn set_horizon(&mut self, generations: u64) {
        self.horizon = generations;
    }

    fn validate(&self) -> Result<(), ConfigError> {
        IpsoConfig::validate(self)
    }

    fn init(&self, problem: &dyn Problem, ctx: &StepContext, rng: &mut dyn RngCore) -> Box<dyn Population> {
        Box::new(Swarm::init(self.params(), problem, ctx, rng))
    }

    fn restore(&self, saved: &[u8]) -> Result<Box<dyn Population>, ConfigError> {
        Ok(Box::new(Swarm::restore(self.name(), self.params(), saved)?))
    }
}

impl Algorithm for PsoConfig {
    fn name(&self) -> &'static str {
        "pso"
    }

    fn population(&self) -> usize {
        self.population
    }

    fn set_population(&mut self, population: usize) {
        self.population = population;
    }

    fn validate(&self) -> Result<(), ConfigError> {
        PsoConfig::validate(self)
    }

    fn init(&self, problem: &dyn Problem, ctx: &StepContext, rng: &mut dyn RngCore) -> Box<dyn Population> {
        Box::new(Swarm::init(self.params(), problem, ctx, rng))
    }

    fn restore(&self, saved: &[u8]) -> Result<Box<dyn Population>, ConfigError> {
        Ok(Box::new(Swarm::restore(self.name(), self.params(), saved)?))
    }
}

impl SwarmParams {
    fn validate(&self, name: &'static str) -> Result<(), ConfigError> {
        let field = |f: &str| format!("{name}.{f}");
        if self.population < 2 {
            return Err(ConfigError::new(field("population"), "must be at least 2"));
        }
        if self.population > MAX_POPULATION {
            return Err(ConfigError::new(field("population"), format!("must be at most {MAX_POPULATION}")));
        }
        if !(self.c1.is_finite() && self.c2.is_finite() && self.c1 >= 0.0 && self.c2 >= 0.0) {
            return Err(ConfigError::new(field("c1/c2"), "must be finite and non-negative"));
        }
        if let Some(v) = self.velocity_limit
            && !(v.is_finite() && v > 0.0)
        {
            return Err(ConfigError::new(field("velocity_limit"), "must be a positive number"));
        }
        Ok(())
    }
}

/// One particle: where it is, how it moves, and the best point it has seen.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Particle {
    /// Current position (normalized genome).
    pub position: Vec<f64>,
    /// Current velocity.
    pub velocity: Vec<f64>,
    /// Evaluation of the position when it was last evaluated (before any mutation).
    pub current: Evaluation,
    /// The personal best.
    pub best: Individual,
}

/// A swarm: its particles and the global best.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SwarmState {
    /// The particles.
    pub particles: Vec<Particle>,
    /// The best personal best so far.
    pub global: Individual,
}

/// A running swarm: the parameters of the variant that built it and its state.
#[derive(Debug, Clone)]
pub struct Swarm {
    params: SwarmParams,
    /// Particles and global best (what is saved).
    pub state: SwarmState,
}

impl Swarm {
    /// A swarm of heuristic starts with zero velocities.
    fn init(params: SwarmParams, problem: &dyn Problem, ctx: &StepContext, rng: &mut dyn RngCore) -> Self {
        let d = problem.dimension();
        let particles: Vec<Particle> = (0..params.population)
            .map(|_| {
                let best = ctx.start(problem, rng);
                Particle { position: best.genome.clone(), velocity: vec![0.0; d], current: best.evaluation, best }
            })
            .collect();
        let global = particles
            .iter()
            .map(|p| &p.best)
            .min_by(|a, b| ctx.handling.compare(&a.evaluation, &b.evaluation))
            .expect("a swarm has at least two particles")
            .clone();
        Self { params, state: SwarmState { particles, global } }
    }

    fn restore(name: &str, params: SwarmParams, saved: &[u8]) -> Result<Self, ConfigError> {
        let state: SwarmState = restore_state(name, saved)?;
        if state.particles.len() != params.population {
            let reason = format!("{} particles, not {}", state.particles.len(), params.population);
            return Err(ConfigError::new(format!("{name}.state"), reason));
        }
        Ok(Self { params, state })
    }

    fn update_global(&mut self, handling: ConstraintHandling) {
        let state = &mut self.state;
        let best = state
            .particles
            .iter()
            .map(|p| &p.best)
            .min_by(|a, b| handling.compare(&a.evaluation, &b.evaluation))
            .expect("a swarm is never empty");
        if handling.better(&best.evaluation, &state.global.evaluation) {
            state.global.clone_from(best);
        }
    }
}

impl Population for Swarm {
    /// Advances one generation at generation index `ctx.generation`.
    fn step(&mut self, problem: &dyn Problem, ctx: &StepContext, rng: &mut dyn RngCore) -> u64 {
        let params = self.params;
        let w = params.inertia.at(ctx.generation);
        let vmax = params.velocity_limit.unwrap_or(f64::INFINITY);
        let state = &mut self.state;
        let gbest = &state.global.genome;
        for p in &mut state.particles {
            let genes = p.position.iter_mut().zip(p.velocity.iter_mut()).zip(&p.best.genome).zip(gbest);
            for (((x, v), pbest), gbest) in genes {
                let r1: f64 = rng.random();
                let r2: f64 = rng.random();
                let next = w * *v + params.c1 * r1 * (pbest - *x) + params.c2 * r2 * (gbest - *x);
                // A velocity that has decayed below the normal range is zero: subnormal
                // arithmetic is slow on every CPU, and the step it makes is nothing.
                let next = next.clamp(-vmax, vmax);
                *v = if next.abs() < f64::MIN_POSITIVE { 0.0 } else { next };
                *x += *v;
            }
            ctx.adjust(problem, &mut p.position);
            p.current = problem.evaluate(&p.position);
            if ctx.handling.better(&p.current, &p.best.evaluation) {
                p.best.genome.clone_from(&p.position);
                p.best.evaluation = p.current;
            }
        }
        self.update_global(ctx.handling);
        if let Some((rate, sigma)) = params.mutation {
            let noise = Normal::new(0.0, sigma).expect("validated mutation_sigma");
            for p in &mut self.state.particles {
                for g in p.position.iter_mut() {
                    if rng.random::<f64>() < rate {
                        *g += noise.sample(rng);
                    }
                }
                clamp_unit(&mut p.position);
            }
        }
        self.state.particles.len() as u64
    }

    fn best(&self, _handling: ConstraintHandling) -> &Individual {
        &self.state.global
    }

    fn len(&self) -> usize {
        self.state.particles.len()
    }

    /// The personal best of particle `i`: what migration selects from.
    fn member(&self, i: usize) -> &Individual {
        &self.state.particles[i].best
    }

    fn current(&self, i: usize) -> &Evaluation {
        &self.state.particles[i].current
    }

    /// Puts `migrant` in place of particle `slot` (position and personal best;
    /// zero velocity) and updates the global best.
    fn replace(&mut self, slot: usize, migrant: &Individual, ctx: &StepContext) {
        let p = &mut self.state.particles[slot];
        p.position.clone_from(&migrant.genome);
        p.velocity.fill(0.0);
        p.current = migrant.evaluation;
        p.best.clone_from(migrant);
        self.update_global(ctx.handling);
    }

    fn save(&self) -> Vec<u8> {
        save_state(&self.state)
    }

    fn clone_box(&self) -> Box<dyn Population> {
        Box::new(self.clone())
    }

    fn as_any(&self) -> &dyn Any {
        self
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inertia_schedule_matches_the_formula() {
        let t = 6000;
        let w = IpsoConfig::default().params().inertia;
        assert_eq!(w.at(0), 0.9);
        // (1/4)^0.5 = 1/2: w = 0.9 − 0.8 / 2 = 0.5.
        assert!((w.at(t / 4) - 0.5).abs() < 1e-15);
        assert!((w.at(t) - 0.1).abs() < 1e-15);
        assert!((w.at(2 * t) - 0.1).abs() < 1e-15);
        let mid = 0.9 - 0.8 * (1234.0f64 / 6000.0).sqrt();
        assert_eq!(w.at(1234), mid);
        assert_eq!(PsoConfig::default().params().inertia.at(5000), 0.7298);
    }

    #[test]
    fn a_converged_swarm_holds_no_subnormal_velocities() {
        use crate::benchmarks::{Benchmark, TestFunction};
        use crate::island::{Island, IslandConfig};
        use crate::registry::AlgorithmConfig;
        let p = Benchmark::new(TestFunction::Sphere, 4);
        let mut config = AlgorithmConfig::by_name("pso").unwrap();
        config.set_population(10);
        let mut island = Island::new(&p, IslandConfig::with_algorithm(config), 3, 0).unwrap();
        for _ in 0..4000 {
            island.step(&p);
        }
        let swarm = island.population().as_any().downcast_ref::<Swarm>().unwrap();
        let velocities = || swarm.state.particles.iter().flat_map(|q| q.velocity.iter());
        assert!(velocities().all(|v| *v == 0.0 || v.abs() >= f64::MIN_POSITIVE));
        assert!(velocities().any(|v| *v == 0.0), "the swarm has converged");
    }

    #[test]
    fn configs_reject_bad_values() {
        let bad = IpsoConfig { mutation_rate: 1.5, ..Default::default() };
        assert_eq!(bad.validate().unwrap_err().field, "ipso.mutation_rate");
        let bad = PsoConfig { population: 1, ..Default::default() };
        assert_eq!(bad.validate().unwrap_err().field, "pso.population");
        let bad = PsoConfig { velocity_limit: Some(-1.0), ..Default::default() };
        assert_eq!(bad.validate().unwrap_err().field, "pso.velocity_limit");
        assert!(IpsoConfig::default().validate().is_ok());
    }
}
