//! Particle swarms: the seed's improved PSO (IPSO, Algorithm 2 of arXiv
//! 2504.20425) and the standard PSO it is compared against.
//!
//! One generation, for every particle: v ← χ (w v + c1 r1 (pbest − x) + c2 r2 (lbest − x))
//! with r1, r2 ~ U(0, 1) per gene, each component of v bounded by the velocity limit;
//! x ← x + v kept in `[0, 1]` (plus the optional repair); evaluate; update the
//! personal best. lbest is the best personal best the particle's neighbourhood held at
//! the start of the generation (synchronous update): the whole swarm's (`global`, the
//! gbest PSO) or that of its ring neighbours. IPSO then mutates (below).
//!
//! **IPSO** (the seed's Algorithm 2): χ = 1, the inertia w = w_max − (w_max −
//! w_min)(t/T)^0.5 with t the island's generation count and T the configured `horizon`
//! (set it to the run's maximum generations; past T it stays at w_min), the global
//! neighbourhood, v_0 = 0, and a Gaussian mutation after the global-best update: each
//! gene with probability `mutation_rate` receives N(0, σ²), clamped to `[0, 1]`. The
//! seed's t/T runs over the generation budget, so T should equal the run's maximum
//! generations:
//! [`IslandConfig::with_generation_budget`](crate::IslandConfig::with_generation_budget)
//! sets it, and the driver [`run`](crate::run) does so itself when `horizon` is left
//! at [`IpsoConfig::DEFAULT_HORIZON`] (6000, the seed's budget, so a default run is
//! unchanged). An island built directly with [`Island::new`](crate::Island::new) uses
//! the horizon it is given.
//!
//! Readings of Algorithm 2, each an option of [`IpsoConfig`] (docs/model.md §7 R16,
//! R18): "N(0, 0.1)" is a standard deviation of 0.1 in normalized units; "some genes"
//! each gene with probability 0.1; the mutation applies to the particles' positions
//! (`mutation = "position"`: the mutated position is the point the particle moves from
//! next generation, not evaluated on its own, so it costs no evaluation) or to a copy of
//! the global best that is evaluated and replaces the worst particle's position when
//! not worse (`"global-best"`); the personal best moves to a position that is strictly
//! better (`personal_best = "improving"`) or also to one that is as good
//! (`"not-worse"`, pagmo2's rule: under the seed's fitness every infeasible plan scores
//! −1, so there the personal best follows the particle); the velocity bound
//! `velocity_limit` (none in the seed); and the initial velocity (`v_0 = 0` as the seed,
//! or uniform in ±`velocity_limit`).
//!
//! **PSO** (the baseline, docs/model.md §7 R7): the standard global-best PSO the
//! seed's reading names — constant inertia, no mutation, c1 = c2 = 1.5 — as the
//! literature runs it: the inertia form (J. Kennedy, R. Eberhart, "Particle swarm
//! optimization", ICNN 1995, doi 10.1109/ICNN.1995.488968, with Shi and Eberhart's
//! inertia weight) with w = 0.7298 (Clerc and Kennedy's χ, IEEE TEC 6(1), 2002, doi
//! 10.1109/4235.985692: their constriction χ = 0.7298 with φ = 4.1 is this inertia form
//! with c = χ · 2.05 ≈ 1.5), each velocity component bounded by half the gene's range
//! (0.5 of `[0, 1]`), a component whose step leaves `[0, 1]` stopped at the bound,
//! random initial velocities and the not-worse personal-best rule (D. Bratton,
//! J. Kennedy, "Defining a standard for particle swarm optimization", SIS 2007, doi
//! 10.1109/SIS.2007.368035). pagmo2's `pso` defaults (the peer of `deploy/peers/`:
//! variant 5, `omega` 0.7298, `eta1` = `eta2` = 2.05, `max_vel` 0.5, an lbest ring,
//! `neighb_type` 2, `neighb_param` 4) are `form = "constriction"`, `c1 = c2 = 2.05`,
//! `neighbourhood = "ring"` (J. Kennedy, R. Mendes, CEC 2002, doi
//! 10.1109/CEC.2002.1004493). [`PsoConfig::seed_baseline`] is the earlier straw man:
//! the same inertia form with unbounded velocities, v_0 = 0, positions clamped.
//!
//! Velocities that decay below the smallest normal float (`VELOCITY_FLOOR`) are set
//! to zero, in the algorithm itself (deterministic and portable, unlike the CPU's
//! flush-to-zero mode): a converged swarm would otherwise compute with subnormal
//! floats, which is slow and moves no position.
//!
//! Migration: an immigrant that replaces a particle becomes its position and its
//! personal best, and the particle's velocity is reset to zero (v_0 = 0, as for a
//! new particle): the old velocity pointed away from a point it no longer holds.
//! Velocities and personal bests of all other particles persist.

use rand::{Rng, RngCore};
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

use crate::algorithm::{Algorithm, ConfigError, Population, StepContext, restore_state, save_state};
use crate::draws::{Draws, Lanes, unit_halves};
use crate::ga::check_rate;
use crate::limits::MAX_POPULATION;
use crate::operators::{GaussianMutation, clamp_unit};
use crate::problem::{ConstraintHandling, Evaluation, Individual, Problem};

/// The smallest velocity component a swarm keeps: a component of smaller magnitude
/// becomes exactly 0 ([`flush_velocity`]).
///
/// It is `f64::MIN_POSITIVE` (2⁻¹⁰²², the smallest normal float), so exactly the
/// subnormal components are flushed, and none of them could move a position: for a
/// position x ≥ 2⁻⁹⁶⁸ (≈ 4·10⁻²⁹²) the floats next to x, above and below, are at least
/// 2 · 2⁻¹⁰²² away, so x + v rounds to x with or without the flush. Only a gene within
/// 2⁻⁹⁶⁸ of the lower bound can come out different, and then by less than 2⁻¹⁰²²; the next
/// velocity w v + … likewise differs by less than w · 2⁻¹⁰²². A floor relative to the
/// position (half its ulp) would also drop the normal velocities too small to move it,
/// but those cost no more than any other float: the subnormal ones are what is slow.
pub(crate) const VELOCITY_FLOOR: f64 = f64::MIN_POSITIVE;

/// `v`, or 0 when |v| < [`VELOCITY_FLOOR`] (a subnormal velocity component).
fn flush_velocity(v: f64) -> f64 {
    if v.abs() < VELOCITY_FLOOR { 0.0 } else { v }
}

/// The coefficients of one generation's velocity update.
struct Motion {
    w: f64,
    c1: f64,
    c2: f64,
    chi: f64,
    vmax: f64,
}

/// A particle's genes for [`fly`]: its position and velocity, its personal and
/// neighbourhood bests, and one draw each (its r1 and r2, [`unit_halves`]).
struct Genes<'a> {
    x: &'a mut [f64],
    v: &'a mut [f64],
    pbest: &'a [f64],
    lbest: &'a [f64],
    draws: &'a [u64],
}

/// One particle's move: each gene's velocity χ(w v + c1 r1 (p − x) + c2 r2 (l − x)) within
/// ±vmax, flushed to zero below the normal range, then the position step; with `STOP`, a
/// gene that left [0, 1] stops at the bound.
///
/// Written with selects, not branches (genes reach the bounds at random, so a branch would
/// mispredict), so that the genes are computed a vector at a time; χ = 1 multiplies exactly.
#[inline(always)]
fn fly<const STOP: bool>(Genes { x, v, pbest, lbest, draws }: Genes<'_>, m: &Motion) {
    let d = x.len();
    let (v, pbest, lbest, draws) = (&mut v[..d], &pbest[..d], &lbest[..d], &draws[..d]);
    for j in 0..d {
        let (r1, r2) = unit_halves(draws[j]);
        let next = m.chi * (m.w * v[j] + m.c1 * r1 * (pbest[j] - x[j]) + m.c2 * r2 * (lbest[j] - x[j]));
        // f64::clamp, without its check of the bounds (validated with the parameters).
        let bounded = if next < -m.vmax {
            -m.vmax
        } else if next > m.vmax {
            m.vmax
        } else {
            next
        };
        // A velocity that has decayed below the normal range is zero: subnormal
        // arithmetic is slow, and the step it makes is nothing (VELOCITY_FLOOR).
        let velocity = flush_velocity(bounded);
        let position = x[j] + velocity;
        if STOP {
            let inside = (0.0..=1.0).contains(&position);
            x[j] = position.clamp(0.0, 1.0);
            v[j] = if inside { velocity } else { 0.0 };
        } else {
            x[j] = position;
            v[j] = velocity;
        }
    }
}

/// [`fly`] on the widest vectors the CPU has: AVX2 where it runs (four genes at a time),
/// else the baseline's SSE2. The two give the same bits: the update has no multiply-add
/// to fuse, and its selects are the same comparisons.
#[inline(always)]
fn fly_widest<const STOP: bool>(genes: Genes<'_>, m: &Motion) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU runs AVX2 (detected just above).
        #[allow(unsafe_code)]
        return unsafe { fly_avx2::<STOP>(genes, m) };
    }
    fly::<STOP>(genes, m)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn fly_avx2<const STOP: bool>(genes: Genes<'_>, m: &Motion) {
    fly::<STOP>(genes, m)
}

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
    /// What the mutation applies to.
    pub mutation: MutationTarget,
    /// When a particle's personal best moves to its new position.
    pub personal_best: PersonalBest,
    /// Optional bound on |v| per gene; `None` (or `inf` in a file) leaves velocities
    /// unbounded, as the seed.
    pub velocity_limit: Option<f64>,
    /// The particles' velocities at the start.
    pub initial_velocity: InitialVelocity,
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
            mutation: MutationTarget::Position,
            personal_best: PersonalBest::Improving,
            velocity_limit: None,
            initial_velocity: InitialVelocity::Zero,
        }
    }
}

/// What IPSO's Gaussian mutation applies to, after the global-best update.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MutationTarget {
    /// Every particle's position, gene by gene; the mutated position is where the
    /// particle moves from next generation (not evaluated on its own).
    #[default]
    Position,
    /// A copy of the global best, gene by gene (at least one gene), evaluated; it
    /// replaces the position of the particle whose current point is worst when it is
    /// not worse than that point, and becomes the global best when it is better. One
    /// evaluation per generation.
    GlobalBest,
}

/// When a particle's personal best moves to the position it has just evaluated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PersonalBest {
    /// Only to a strictly better position.
    #[default]
    Improving,
    /// Also to an equally good one (pagmo2's `<=`). Under the seed's fitness every
    /// infeasible plan scores −1, so a particle that has seen nothing feasible keeps
    /// its current position as its best and the swarm keeps moving.
    NotWorse,
}

impl PersonalBest {
    /// Whether a personal best at `best` moves to a position evaluated as `new`.
    pub fn moves(self, handling: ConstraintHandling, new: &Evaluation, best: &Evaluation) -> bool {
        match self {
            Self::Improving => handling.better(new, best),
            Self::NotWorse => handling.compare(new, best) != std::cmp::Ordering::Greater,
        }
    }
}

/// The particles' velocities at the start.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum InitialVelocity {
    /// v_0 = 0 (the seed).
    #[default]
    Zero,
    /// Each component uniform in ±`velocity_limit` (±1 without a finite limit), as
    /// pagmo2.
    Uniform,
}

/// The velocity update's form.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum VelocityForm {
    /// Clerc and Kennedy's constriction: v ← χ (v + c1 r1 (p − x) + c2 r2 (l − x)).
    Constriction,
    /// Shi and Eberhart's inertia weight: v ← w v + c1 r1 (p − x) + c2 r2 (l − x).
    #[default]
    Inertia,
}

/// What happens to a velocity component whose step leaves `[0, 1]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum AtBound {
    /// The position is clamped to the bound and the component set to zero, as pagmo2
    /// (the particle does not keep pushing against the wall).
    #[default]
    Stop,
    /// The position is clamped to the bound; the velocity is kept (the seed's "positions
    /// kept in [0, 1]").
    Clamp,
}

/// Whose best a particle follows besides its own.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Neighbourhood {
    /// The best of the `ring_radius` particles on each side of it in a ring (itself
    /// not counted, as pagmo2's lbest).
    Ring,
    /// The best of the whole swarm (gbest).
    #[default]
    Global,
}

/// Parameters of the PSO baseline (docs/model.md §7 R7): the standard PSO, with
/// pagmo2's defaults (see the module docs for the sources).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PsoConfig {
    /// Swarm size S.
    pub population: usize,
    /// Constriction (χ) or inertia (w) form of the velocity update.
    pub form: VelocityForm,
    /// The constriction factor χ (form `constriction`).
    pub chi: f64,
    /// The constant inertia w (form `inertia`).
    pub inertia: f64,
    /// Cognitive coefficient c1 (φ1 in the constriction form).
    pub c1: f64,
    /// Social coefficient c2 (φ2 in the constriction form).
    pub c2: f64,
    /// Optional bound on |v| per gene, as a fraction of the gene's range `[0, 1]`;
    /// `inf` in a file (or `None`) leaves velocities unbounded.
    pub velocity_limit: Option<f64>,
    /// Global best or lbest ring.
    pub neighbourhood: Neighbourhood,
    /// Ring neighbours on each side (neighbourhood `ring`).
    pub ring_radius: usize,
    /// A velocity component whose step leaves `[0, 1]`: stopped or kept.
    pub at_bound: AtBound,
    /// When a particle's personal best moves to its new position.
    pub personal_best: PersonalBest,
    /// The particles' velocities at the start.
    pub initial_velocity: InitialVelocity,
}

impl Default for PsoConfig {
    fn default() -> Self {
        Self {
            population: 100,
            form: VelocityForm::Inertia,
            chi: 0.7298,
            inertia: 0.7298,
            c1: 1.5,
            c2: 1.5,
            velocity_limit: Some(0.5),
            neighbourhood: Neighbourhood::Global,
            ring_radius: 2,
            at_bound: AtBound::Stop,
            personal_best: PersonalBest::NotWorse,
            initial_velocity: InitialVelocity::Uniform,
        }
    }
}

impl PsoConfig {
    /// The earlier baseline: gbest PSO in the inertia form, constant w = 0.7298,
    /// c1 = c2 = 1.5 (the seed's IPSO coefficients), unbounded velocities, v_0 = 0.
    pub fn seed_baseline() -> Self {
        Self {
            form: VelocityForm::Inertia,
            c1: 1.5,
            c2: 1.5,
            velocity_limit: None,
            neighbourhood: Neighbourhood::Global,
            at_bound: AtBound::Clamp,
            personal_best: PersonalBest::Improving,
            initial_velocity: InitialVelocity::Zero,
            ..Self::default()
        }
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

/// IPSO's mutation: rate, σ and target.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Mutation {
    pub rate: f64,
    pub sigma: f64,
    pub target: MutationTarget,
}

/// What a swarm generation needs, whichever variant configured it.
#[derive(Debug, Clone, Copy)]
pub(crate) struct SwarmParams {
    pub population: usize,
    /// χ of the constriction form; 1 for the inertia form.
    pub chi: f64,
    pub c1: f64,
    pub c2: f64,
    pub inertia: Inertia,
    pub mutation: Option<Mutation>,
    pub velocity_limit: Option<f64>,
    /// `None`: the global best; `Some(k)`: the ring of k neighbours on each side.
    pub ring_radius: Option<usize>,
    pub at_bound: AtBound,
    pub personal_best: PersonalBest,
    pub initial_velocity: InitialVelocity,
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
            chi: 1.0,
            c1: self.c1,
            c2: self.c2,
            inertia: Inertia::SqrtDecay { max: self.w_max, min: self.w_min, horizon: self.horizon },
            mutation: Some(Mutation { rate: self.mutation_rate, sigma: self.mutation_sigma, target: self.mutation }),
            velocity_limit: self.velocity_limit,
            ring_radius: None,
            at_bound: AtBound::Clamp,
            personal_best: self.personal_best,
            initial_velocity: self.initial_velocity,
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
        let (chi, inertia) = match self.form {
            VelocityForm::Constriction => (self.chi, 1.0),
            VelocityForm::Inertia => (1.0, self.inertia),
        };
        SwarmParams {
            population: self.population,
            chi,
            c1: self.c1,
            c2: self.c2,
            inertia: Inertia::Constant(inertia),
            mutation: None,
            velocity_limit: self.velocity_limit,
            ring_radius: (self.neighbourhood == Neighbourhood::Ring).then_some(self.ring_radius),
            at_bound: self.at_bound,
            personal_best: self.personal_best,
            initial_velocity: self.initial_velocity,
        }
    }

    /// Checks every parameter, naming the first one out of range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if !self.inertia.is_finite() {
            return Err(ConfigError::new("pso.inertia", "must be finite"));
        }
        if !(self.chi.is_finite() && self.chi > 0.0 && self.chi <= 1.0) {
            return Err(ConfigError::new("pso.chi", "must be in (0, 1]"));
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
            && (v.is_nan() || v <= 0.0)
        {
            return Err(ConfigError::new(field("velocity_limit"), "must be a positive number (inf: unbounded)"));
        }
        if self.ring_radius == Some(0) {
            return Err(ConfigError::new(field("ring_radius"), "must be at least 1"));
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
    /// Scratch, not saved (recomputed every generation): the personal bests of each
    /// particle's ring guide, one genome after the other; empty for the global best.
    guides: Vec<f64>,
    /// Scratch: a particle's random draws, one per gene (its r1 and r2).
    draws: Vec<u64>,
    /// Scratch: the generation's evaluations of the new positions.
    evaluated: Vec<Evaluation>,
}

impl Swarm {
    /// A swarm of heuristic starts with zero (or uniform) velocities.
    fn init(params: SwarmParams, problem: &dyn Problem, ctx: &StepContext, rng: &mut dyn RngCore) -> Self {
        let d = problem.dimension();
        let vmax = params.velocity_limit.filter(|v| v.is_finite()).unwrap_or(1.0);
        let particles: Vec<Particle> = (0..params.population)
            .map(|_| {
                let best = ctx.start(problem, rng);
                // Nothing is drawn for v_0 = 0, so the seed's stream is unchanged.
                let velocity = match params.initial_velocity {
                    InitialVelocity::Zero => vec![0.0; d],
                    InitialVelocity::Uniform => {
                        (0..d).map(|_| flush_velocity(vmax * (2.0 * rng.random::<f64>() - 1.0))).collect()
                    }
                };
                Particle { position: best.genome.clone(), velocity, current: best.evaluation, best }
            })
            .collect();
        let global = particles
            .iter()
            .map(|p| &p.best)
            .min_by(|a, b| ctx.handling.compare(&a.evaluation, &b.evaluation))
            .expect("a swarm has at least two particles")
            .clone();
        Self {
            params,
            state: SwarmState { particles, global },
            guides: Vec::new(),
            draws: Vec::new(),
            evaluated: Vec::new(),
        }
    }

    fn restore(name: &str, params: SwarmParams, saved: &[u8]) -> Result<Self, ConfigError> {
        let state: SwarmState = restore_state(name, saved)?;
        if state.particles.len() != params.population {
            let reason = format!("{} particles, not {}", state.particles.len(), params.population);
            return Err(ConfigError::new(format!("{name}.state"), reason));
        }
        Ok(Self { params, state, guides: Vec::new(), draws: Vec::new(), evaluated: Vec::new() })
    }

    /// For every particle, the personal best it follows: the best among its ring
    /// neighbours' (`ring_radius` on each side, itself not counted; the first of
    /// equals), copied into `guides`. Nothing for the global best.
    fn ring_guides(&mut self, handling: ConstraintHandling) {
        self.guides.clear();
        let Some(k) = self.params.ring_radius else { return };
        let particles = &self.state.particles;
        let n = particles.len();
        for i in 0..n {
            let mut guide: Option<usize> = None;
            for j in 1..=k.min(n) {
                for q in [(i + j) % n, (i + n - j % n) % n] {
                    if q != i
                        && guide.is_none_or(|g| {
                            handling.better(&particles[q].best.evaluation, &particles[g].best.evaluation)
                        })
                    {
                        guide = Some(q);
                    }
                }
            }
            self.guides.extend_from_slice(&particles[guide.unwrap_or(i)].best.genome);
        }
    }

    /// IPSO's mutation of the global best ([`MutationTarget::GlobalBest`]): a mutated,
    /// adjusted and evaluated copy takes the place of the worst current point when not
    /// worse than it (zero velocity, personal best by the usual rule), and of the global
    /// best when better.
    fn mutate_global(
        &mut self,
        problem: &dyn Problem,
        ctx: &StepContext,
        rng: &mut Draws,
        mutation: &GaussianMutation,
    ) {
        let mut genome = self.state.global.genome.clone();
        let mutated = mutation.apply(&mut genome, rng) > 0;
        if !mutated && !genome.is_empty() {
            let i = rng.random_range(0..genome.len());
            genome[i] += mutation.noise().sample(rng);
        }
        let evaluation = ctx.adjust_and_evaluate(problem, &mut genome);
        let handling = ctx.handling;
        let particles = &mut self.state.particles;
        let worst = (0..particles.len())
            .max_by(|&a, &b| handling.compare(&particles[a].current, &particles[b].current))
            .expect("a swarm is never empty");
        let p = &mut particles[worst];
        if handling.compare(&evaluation, &p.current) != std::cmp::Ordering::Greater {
            p.position.clone_from(&genome);
            p.velocity.fill(0.0);
            p.current = evaluation;
            if self.params.personal_best.moves(handling, &evaluation, &p.best.evaluation) {
                p.best.genome.clone_from(&genome);
                p.best.evaluation = evaluation;
            }
        }
        if handling.better(&evaluation, &self.state.global.evaluation) {
            self.state.global = Individual { genome, evaluation };
        }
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
        let rng = &mut Draws::new(rng);
        let params = self.params;
        let w = params.inertia.at(ctx.generation);
        let vmax = params.velocity_limit.unwrap_or(f64::INFINITY);
        self.ring_guides(ctx.handling);
        let state = &mut self.state;
        let d = state.global.genome.len();
        let stop = params.at_bound == AtBound::Stop;
        let mut evaluations = 0;
        // A particle's numbers are drawn first, by four generators side by side, so that
        // the velocities are computed without waiting on a generator.
        let mut lanes = Lanes::new(rng);
        self.draws.resize(d, 0);
        for (i, p) in state.particles.iter_mut().enumerate() {
            // The neighbourhood's best as it stood at the start of the generation.
            let lbest = self.guides.get(i * d..(i + 1) * d).unwrap_or(&state.global.genome);
            lanes.fill(&mut self.draws);
            let motion = Motion { w, c1: params.c1, c2: params.c2, chi: params.chi, vmax };
            let genes =
                Genes { x: &mut p.position, v: &mut p.velocity, pbest: &p.best.genome, lbest, draws: &self.draws };
            if stop { fly_widest::<true>(genes, &motion) } else { fly_widest::<false>(genes, &motion) }
        }
        // The new positions, evaluated together (the guides are the generation's start's,
        // and no evaluation draws a random number: the same as one by one).
        let mut positions: Vec<&mut [f64]> = state.particles.iter_mut().map(|p| p.position.as_mut_slice()).collect();
        self.evaluated.resize(positions.len(), Evaluation::unconstrained(f64::INFINITY));
        ctx.adjust_and_evaluate_batch(problem, &mut positions, &mut self.evaluated);
        for (p, current) in state.particles.iter_mut().zip(&self.evaluated) {
            p.current = *current;
            evaluations += 1;
            if params.personal_best.moves(ctx.handling, &p.current, &p.best.evaluation) {
                p.best.genome.clone_from(&p.position);
                p.best.evaluation = p.current;
            }
        }
        self.update_global(ctx.handling);
        if let Some(m) = params.mutation {
            let mutation = GaussianMutation::new(m.rate, Normal::new(0.0, m.sigma).expect("validated mutation_sigma"));
            match m.target {
                MutationTarget::Position => {
                    for p in &mut self.state.particles {
                        mutation.apply(&mut p.position, rng);
                        clamp_unit(&mut p.position);
                    }
                }
                MutationTarget::GlobalBest => {
                    self.mutate_global(problem, ctx, rng, &mutation);
                    evaluations += 1;
                }
            }
        }
        evaluations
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
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_pcg::Pcg64;

    /// The AVX2 build of the move and the baseline's give the same bits, on genes that
    /// hit both bounds, the velocity limit and the flush to zero, in both bound modes.
    #[test]
    fn every_build_of_the_move_is_the_same() {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            let mut draws = Draws::new(&mut Pcg64::seed_from_u64(3));
            let d = 37;
            let genes = |draws: &mut Draws, scale: f64| -> Vec<f64> {
                (0..d).map(|_| (draws.next_u64() >> 11) as f64 / (1u64 << 53) as f64 * scale - 0.25 * scale).collect()
            };
            for case in 0..50 {
                let (x0, mut pbest, mut lbest) =
                    (genes(&mut draws, 1.5), genes(&mut draws, 1.5), genes(&mut draws, 1.5));
                // Every fifth gene at its bests with a tiny velocity: it decays below the
                // flush floor.
                let mut v0 = genes(&mut draws, 1.0);
                for j in (0..d).step_by(5) {
                    (pbest[j], lbest[j], v0[j]) = (x0[j], x0[j], v0[j] * 1e-308);
                }
                let r: Vec<u64> = (0..d).map(|_| draws.next_u64()).collect();
                let m = Motion { w: 0.7, c1: 1.5, c2: 1.5, chi: if case % 2 == 0 { 1.0 } else { 0.73 }, vmax: 0.3 };
                for stop in [false, true] {
                    let (mut xa, mut va, mut xb, mut vb) = (x0.clone(), v0.clone(), x0.clone(), v0.clone());
                    let a = Genes { x: &mut xa, v: &mut va, pbest: &pbest, lbest: &lbest, draws: &r };
                    let b = Genes { x: &mut xb, v: &mut vb, pbest: &pbest, lbest: &lbest, draws: &r };
                    if stop {
                        fly::<true>(a, &m);
                        fly_widest::<true>(b, &m);
                    } else {
                        fly::<false>(a, &m);
                        fly_widest::<false>(b, &m);
                    }
                    let bits = |v: &[f64]| v.iter().map(|g| g.to_bits()).collect::<Vec<_>>();
                    assert_eq!((bits(&xa), bits(&va)), (bits(&xb), bits(&vb)), "case {case}, stop {stop}");
                    assert!(va.contains(&0.0) && va.iter().any(|&v| v.abs() == 0.3), "case {case}");
                }
            }
        }
    }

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
        // The PSO's constant inertia, or χ of its constriction form.
        assert_eq!(PsoConfig::seed_baseline().params().inertia.at(5000), 0.7298);
        let standard = PsoConfig::default().params();
        assert_eq!((standard.chi, standard.inertia.at(5000)), (1.0, 0.7298));
        let constriction = PsoConfig { form: VelocityForm::Constriction, ..PsoConfig::default() }.params();
        assert_eq!((constriction.chi, constriction.inertia.at(5000)), (0.7298, 1.0));
    }

    /// A swarm of `n` particles on the 4-d sphere, its personal bests `values` apart.
    fn sphere_swarm(config: PsoConfig, n: usize) -> (crate::benchmarks::Benchmark, Swarm) {
        use crate::benchmarks::{Benchmark, TestFunction};
        let p = Benchmark::new(TestFunction::Sphere, 4);
        let ctx = StepContext::new(ConstraintHandling::Paper, false, 0);
        let mut rng = Pcg64::seed_from_u64(5);
        let swarm = Swarm::init(PsoConfig { population: n, ..config }.params(), &p, &ctx, &mut rng);
        (p, swarm)
    }

    #[test]
    fn ring_guides_are_the_best_of_the_neighbours_on_each_side() {
        let (p, mut swarm) =
            sphere_swarm(PsoConfig { neighbourhood: Neighbourhood::Ring, ring_radius: 2, ..PsoConfig::default() }, 8);
        // Personal bests with objective i for particle i, except particle 5, the best.
        for (i, q) in swarm.state.particles.iter_mut().enumerate() {
            q.best.genome = vec![0.1 * i as f64; 4];
            q.best.evaluation = Evaluation::unconstrained(if i == 5 { -1.0 } else { i as f64 });
        }
        swarm.ring_guides(ConstraintHandling::Paper);
        let guide = |i: usize| swarm.guides[i * 4] / 0.1;
        // 0 sees 6, 7, 1, 2 → 1; 1 sees 7, 0, 2, 3 → 0; 3 sees 1, 2, 4, 5 → 5; 5 sees
        // 3, 4, 6, 7 (not itself) → 3.
        let expected = [1.0, 0.0, 0.0, 5.0, 5.0, 3.0, 5.0, 5.0];
        for (i, e) in expected.iter().enumerate() {
            assert!((guide(i) - e).abs() < 1e-9, "particle {i} follows {}", guide(i));
        }
        // The global neighbourhood has no ring guides: every particle follows the swarm's best.
        let (_, mut global) =
            sphere_swarm(PsoConfig { neighbourhood: Neighbourhood::Global, ..PsoConfig::default() }, 8);
        global.ring_guides(ConstraintHandling::Paper);
        assert!(global.guides.is_empty());
        // A radius beyond the swarm is the whole ring but the particle itself.
        let (_, mut wide) =
            sphere_swarm(PsoConfig { neighbourhood: Neighbourhood::Ring, ring_radius: 50, ..PsoConfig::default() }, 3);
        wide.ring_guides(ConstraintHandling::Paper);
        assert_eq!(wide.guides.len(), 3 * p.dimension());
    }

    #[test]
    fn velocities_stay_within_the_limit_and_stop_at_the_bounds() {
        use crate::benchmarks::{Benchmark, TestFunction};
        let p = Benchmark::new(TestFunction::Sphere, 6);
        for (at_bound, limit) in [(AtBound::Stop, 0.2), (AtBound::Clamp, 0.05)] {
            let config = PsoConfig { population: 12, velocity_limit: Some(limit), at_bound, ..PsoConfig::default() };
            let ctx = StepContext::new(ConstraintHandling::Paper, false, 0);
            let mut rng = Pcg64::seed_from_u64(9);
            let mut swarm = Swarm::init(config.params(), &p, &ctx, &mut rng);
            // Uniform initial velocities fill ±limit.
            let v0: Vec<f64> = swarm.state.particles.iter().flat_map(|q| q.velocity.clone()).collect();
            assert!(v0.iter().all(|v| v.abs() <= limit) && v0.iter().any(|v| v.abs() > 0.5 * limit));
            for _ in 0..30 {
                swarm.step(&p, &ctx, &mut rng);
                for q in &swarm.state.particles {
                    for (x, v) in q.position.iter().zip(&q.velocity) {
                        assert!(v.abs() <= limit, "{at_bound:?}: |v| = {v}");
                        assert!((0.0..=1.0).contains(x));
                        if at_bound == AtBound::Stop && (*x == 0.0 || *x == 1.0) {
                            assert_eq!(*v, 0.0, "a particle at a bound keeps no velocity");
                        }
                    }
                }
            }
        }
    }

    /// Under the seed's fitness every infeasible point scores −1: with `not-worse` the
    /// personal best follows the particle across such points, with `improving` it stays.
    #[test]
    fn the_personal_best_rule_decides_ties() {
        struct Flat;
        impl Problem for Flat {
            fn dimension(&self) -> usize {
                3
            }
            fn evaluate(&self, _: &[f64]) -> Evaluation {
                Evaluation { objective: 0.0, violation: 1.0, feasible: false, fitness: -1.0 }
            }
        }
        let ctx = StepContext::new(ConstraintHandling::Paper, false, 0);
        for (rule, follows) in [(PersonalBest::Improving, false), (PersonalBest::NotWorse, true)] {
            let config = IpsoConfig { population: 6, personal_best: rule, ..IpsoConfig::default() };
            let mut rng = Pcg64::seed_from_u64(2);
            let mut swarm = Swarm::init(config.params(), &Flat, &ctx, &mut rng);
            let start: Vec<Vec<f64>> = swarm.state.particles.iter().map(|q| q.best.genome.clone()).collect();
            for _ in 0..5 {
                swarm.step(&Flat, &ctx, &mut rng);
            }
            let moved = swarm.state.particles.iter().zip(&start).filter(|(q, s)| &q.best.genome != *s).count();
            assert_eq!(moved > 0, follows, "{rule:?}: {moved} personal bests moved");
        }
        let e = |f: f64| Evaluation::unconstrained(f);
        assert!(PersonalBest::NotWorse.moves(ConstraintHandling::Paper, &e(1.0), &e(1.0)));
        assert!(!PersonalBest::Improving.moves(ConstraintHandling::Paper, &e(1.0), &e(1.0)));
        assert!(!PersonalBest::NotWorse.moves(ConstraintHandling::Paper, &e(2.0), &e(1.0)));
    }

    /// The global-best mutation costs one evaluation per generation, keeps the global
    /// best monotone, and never lets the mutated point replace a better current point.
    #[test]
    fn the_global_best_mutation_is_evaluated_and_never_loses() {
        use crate::benchmarks::{Benchmark, TestFunction};
        let p = Benchmark::new(TestFunction::Rastrigin, 5);
        let ctx = StepContext::new(ConstraintHandling::Paper, false, 0);
        let config = IpsoConfig { population: 10, mutation: MutationTarget::GlobalBest, ..IpsoConfig::default() };
        let mut rng = Pcg64::seed_from_u64(4);
        let mut swarm = Swarm::init(config.params(), &p, &ctx, &mut rng);
        let mut last = swarm.state.global.evaluation.objective;
        for g in 0..200 {
            let ctx = StepContext { generation: g, ..ctx };
            assert_eq!(swarm.step(&p, &ctx, &mut rng), 11);
            let now = swarm.state.global.evaluation.objective;
            assert!(now <= last);
            assert_eq!(p.evaluate(&swarm.state.global.genome).objective, now);
            last = now;
        }
        // Positions mutation (the default) evaluates nothing extra.
        let mut swarm =
            Swarm::init(IpsoConfig { population: 10, ..IpsoConfig::default() }.params(), &p, &ctx, &mut rng);
        assert_eq!(swarm.step(&p, &ctx, &mut rng), 10);
    }

    #[test]
    fn options_read_in_kebab_case_and_the_seed_baseline_is_the_earlier_pso() {
        let c: IpsoConfig = serde_json::from_str(
            r#"{"mutation": "global-best", "personal_best": "not-worse", "initial_velocity": "uniform"}"#,
        )
        .unwrap();
        assert_eq!(
            (c.mutation, c.personal_best, c.initial_velocity),
            (MutationTarget::GlobalBest, PersonalBest::NotWorse, InitialVelocity::Uniform)
        );
        assert!(serde_json::from_str::<IpsoConfig>(r#"{"mutation": "everything"}"#).is_err());
        let p: PsoConfig =
            serde_json::from_str(r#"{"form": "inertia", "neighbourhood": "global", "at_bound": "clamp"}"#).unwrap();
        assert_eq!(
            (p.form, p.neighbourhood, p.at_bound),
            (VelocityForm::Inertia, Neighbourhood::Global, AtBound::Clamp)
        );
        let old = PsoConfig::seed_baseline();
        assert_eq!((old.c1, old.c2, old.velocity_limit, old.form), (1.5, 1.5, None, VelocityForm::Inertia));
        let d = PsoConfig::default();
        assert_eq!(
            (d.form, d.inertia, d.c1, d.c2, d.velocity_limit),
            (VelocityForm::Inertia, 0.7298, 1.5, 1.5, Some(0.5))
        );
        assert_eq!(d.neighbourhood, Neighbourhood::Global, "docs/model.md R7: the global-best PSO");
    }

    /// Swarms whose velocities decay geometrically once they have converged (the
    /// standard PSO, its unbounded straw man, IPSO without mutation down to w = 0.1)
    /// never hold a subnormal velocity component; without the flush they do within a
    /// few thousand generations.
    #[test]
    fn a_converged_swarm_holds_no_subnormal_velocities() {
        use crate::benchmarks::{Benchmark, TestFunction};
        let p = Benchmark::new(TestFunction::Sphere, 4);
        let ipso = IpsoConfig { population: 10, mutation_rate: 0.0, horizon: 500, ..IpsoConfig::default() };
        let swarms = [
            ("pso", PsoConfig { population: 10, ..PsoConfig::default() }.params()),
            ("seed-baseline", PsoConfig { population: 10, ..PsoConfig::seed_baseline() }.params()),
            ("ipso", ipso.params()),
        ];
        let (mut subnormal, mut moving) = (Vec::new(), Vec::new());
        for (name, params) in swarms {
            let ctx = StepContext::new(ConstraintHandling::Paper, false, 0);
            let mut rng = Pcg64::seed_from_u64(3);
            let mut swarm = Swarm::init(params, &p, &ctx, &mut rng);
            for g in 0..4000 {
                swarm.step(&p, &StepContext { generation: g, ..ctx }, &mut rng);
                let velocities = || swarm.state.particles.iter().flat_map(|q| q.velocity.iter());
                if let Some(v) = velocities().find(|v| v.is_subnormal()) {
                    subnormal.push(format!("{name}: {v:e} at generation {g}"));
                    break;
                }
            }
            if swarm.state.particles.iter().flat_map(|q| q.velocity.iter()).all(|v| *v != 0.0) {
                moving.push(name);
            }
        }
        assert!(subnormal.is_empty(), "subnormal velocity components: {subnormal:?}");
        assert!(moving.is_empty(), "swarms with no zero velocity component, not converged: {moving:?}");
    }

    /// The floor flushes exactly the subnormals, and a flushed component could not
    /// have moved a position of at least 2⁻⁹⁶⁸; the bound is tight (at 2⁻⁹⁶⁹ a
    /// subnormal step down rounds to the float below).
    #[test]
    fn the_velocity_floor_flushes_only_steps_that_move_nothing() {
        let tiny = f64::from_bits(1);
        let largest_subnormal = f64::MIN_POSITIVE - tiny;
        assert!(largest_subnormal.is_subnormal());
        for v in [tiny, largest_subnormal, 1e-310, -tiny, -largest_subnormal, -0.0] {
            assert_eq!(flush_velocity(v).to_bits(), 0, "{v:e} becomes +0");
        }
        for v in [f64::MIN_POSITIVE, -f64::MIN_POSITIVE, 1e-300, 0.5, -0.25] {
            assert_eq!(flush_velocity(v), v);
        }
        let lowest = 2f64.powi(-968);
        let mut rng = Pcg64::seed_from_u64(8);
        let positions = (0..2000).map(|_| rng.random::<f64>()).chain([lowest, 1.5 * lowest, 1e-200, 1.0]);
        for x in positions.collect::<Vec<_>>() {
            for v in [tiny, largest_subnormal, -tiny, -largest_subnormal, 3e-309, -3e-309] {
                assert_eq!(x + v, x, "x = {x:e}, v = {v:e}");
            }
        }
        let below = 2f64.powi(-969);
        assert_ne!(below - largest_subnormal, below);
    }

    #[test]
    fn configs_reject_bad_values() {
        let bad = IpsoConfig { mutation_rate: 1.5, ..Default::default() };
        assert_eq!(bad.validate().unwrap_err().field, "ipso.mutation_rate");
        let bad = PsoConfig { population: 1, ..Default::default() };
        assert_eq!(bad.validate().unwrap_err().field, "pso.population");
        let bad = PsoConfig { velocity_limit: Some(-1.0), ..Default::default() };
        assert_eq!(bad.validate().unwrap_err().field, "pso.velocity_limit");
        let bad = IpsoConfig { velocity_limit: Some(f64::NAN), ..Default::default() };
        assert_eq!(bad.validate().unwrap_err().field, "ipso.velocity_limit");
        let bad = PsoConfig { neighbourhood: Neighbourhood::Ring, ring_radius: 0, ..Default::default() };
        assert_eq!(bad.validate().unwrap_err().field, "pso.ring_radius");
        let bad = PsoConfig { chi: 1.5, ..Default::default() };
        assert_eq!(bad.validate().unwrap_err().field, "pso.chi");
        // Unbounded is allowed (`inf` in a file), and a global swarm ignores the radius.
        assert!(PsoConfig { velocity_limit: Some(f64::INFINITY), ..Default::default() }.validate().is_ok());
        assert!(
            PsoConfig { ring_radius: 0, neighbourhood: Neighbourhood::Global, ..Default::default() }.validate().is_ok()
        );
        assert!(IpsoConfig::default().validate().is_ok());
    }
}
