//! The UAV trajectory and time-splitting problem (docs/model.md §5, problem P1) as a
//! [`Problem`], on top of the model crate, which holds every formula.
//!
//! - objective: −Σ D_d in Mbit (minimized), whether or not feasible;
//! - violation and feasibility: the model's [`Fitness::violation`] and
//!   [`Fitness::feasible`];
//! - seed fitness (for `paper` handling): the model's [`Fitness::paper`];
//! - repair: the model's speed repair of the trajectory, then (with [`Split::Exact`])
//!   the exact time split of the repaired trajectory written into the δ genes;
//! - initialization: the seed's heuristic, every gene drawn from N(υ_mean, σ_υ²)
//!   around the straight start-to-end path with constant δ, clamped to `[0, 1]`;
//!   optionally ([`UavInit`]) a per-member mean δ from a range and a share of the
//!   members drawn around Tran's V-shaped path instead.
//!
//! The choice of σ_υ and δ (the seed gives neither): σ_υ = 0.1 in normalized units
//! (2 m in x, 1 m in y and 0.1 in δ for the `seed` preset's 20 m × 10 m area) keeps
//! the starts near the straight path, which is feasible for the `seed` preset at
//! 40 dBW, while spreading them enough for crossover to work with; υ_mean for δ is
//! 0.5, the midpoint and Tran's starting value, for which the straight path meets
//! both the demand (δ ≳ 0.35) and the energy budget (δ ≲ 0.78) at 40 dBW. At 30 dBW
//! no straight path is feasible (demand needs δ ≳ 0.35, energy allows δ ≲ 0.25), so
//! there the search must find feasibility by moving the trajectory towards the GBS;
//! at 34 dBW only δ ≈ 0.4 is. Under `paper` handling a population without a feasible
//! member has fitness −1 everywhere and stagnates at once.
//!
//! Options beyond the seed, off by default (the default draws exactly the seed's
//! stream). The V-shaped path γ_I → midpoint of ψ_s and ψ_d → γ_F (Tran et al.
//! 2022, computed here from the geometry, [`v_shape_solution`]) is feasible at
//! 30 dBW only for δ ≈ 0.3 and at 34 dBW for δ ≈ 0.3–0.5, and only with little
//! jitter: with σ_υ = 0.1 no V start is feasible at 30 dBW, with 0.05 13 of 20
//! seeds' populations hold one, with 0.03 all 20 do. [`UavInit::mixed`] (half the
//! members around the V with σ_υ = 0.03, every member's mean δ from `[0.1, 0.6]`)
//! makes `paper` handling work at 30 and 34 dBW and lifts the GA and PSO at every
//! power; IPSO, whose early inertia of 0.9 throws a spread-out swarm far outside
//! the feasible set for longer than the 200-generation stagnation window, does
//! better from the seed's starts unless its velocity is bounded
//! (`velocity_limit` 0.1). The default stays the seed's heuristic; the measured
//! tables are in the crate README.

use std::sync::Arc;

use rand::{Rng, RngCore};
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};
use skyisles_model::{Fitness, Model, Scenario, ScenarioErrors, Solution};

use crate::operators::clamp_unit;
use crate::problem::{Evaluation, LocalSearch, Problem};

/// Parameters of the heuristic initialization.
///
/// The defaults are the seed's heuristic as read here (every member around the
/// straight path at δ = 0.5). `delta_range` and `v_shape_fraction` are options
/// beyond the seed, off by default; with both off the random stream, and so every
/// run, is the same as without them.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct UavInit {
    /// σ_υ: standard deviation of every gene around the straight path, normalized.
    pub sigma: f64,
    /// The constant δ of the straight path the starts are drawn around.
    pub delta: f64,
    /// When set, each member first draws its own mean δ uniformly from
    /// `[lo, hi]` (clamped to `[0, 1]`) instead of using `delta`, so that one
    /// population spans the time splits the energy and demand constraints allow.
    pub delta_range: Option<[f64; 2]>,
    /// Probability that a member is drawn around the V-shaped path (γ_I → the
    /// midpoint of ψ_s and ψ_d → γ_F at constant speed, Tran's start) instead of
    /// the straight path; 0 (the default) draws every member around the straight
    /// path, as the seed.
    pub v_shape_fraction: f64,
    /// σ_υ of the members drawn around the V-shaped path; `None` uses `sigma`.
    /// The V leaves little energy to spare at low P_WPT, and a jitter of 0.1
    /// (2 m per waypoint on the `seed` preset) lengthens the flight enough to make
    /// every such start infeasible at 30 dBW, while 0.03 keeps some feasible.
    pub v_shape_sigma: Option<f64>,
}

impl Default for UavInit {
    fn default() -> Self {
        Self { sigma: 0.1, delta: 0.5, delta_range: None, v_shape_fraction: 0.0, v_shape_sigma: None }
    }
}

impl UavInit {
    /// The initialization recommended for scenarios whose straight path is
    /// infeasible (e.g. the `seed` preset at 30 dBW): half the members around the
    /// V-shaped path with σ_υ = 0.03, and every member's mean δ drawn from
    /// `[0.1, 0.6]`. At 30 dBW on the `seed` preset, 20 of 20 seeds' initial
    /// populations of 100 hold a feasible member (13 of 20 with σ_υ = 0.05).
    pub fn mixed() -> Self {
        Self { delta_range: Some([0.1, 0.6]), v_shape_fraction: 0.5, v_shape_sigma: Some(0.03), ..Self::default() }
    }
}

/// How the islands choose the time splits δ.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Split {
    /// δ are genes like the waypoints, evolved by the algorithm (the seed's encoding).
    #[default]
    Genome,
    /// After the repair, every new genome's δ genes are replaced by the exact optimum
    /// for its trajectory (docs/model.md §13; Lamarckian: the genome keeps them), so the
    /// search is over trajectories.
    Exact,
}

impl std::str::FromStr for Split {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "genome" => Ok(Split::Genome),
            "exact" => Ok(Split::Exact),
            other => Err(format!("unknown split {other:?} (expected genome or exact)")),
        }
    }
}

/// The UAV problem of a scenario.
#[derive(Debug, Clone)]
pub struct UavProblem {
    model: Model,
    init: UavInit,
    split: Split,
    /// υ_mean: the straight path's genome.
    straight: Vec<f64>,
    /// The V-shaped path's genome (its δ genes are overwritten per member).
    v_shape: Vec<f64>,
    noise: Normal<f64>,
    v_noise: Normal<f64>,
    /// The memetic island's local search, when the caller gives one (BCD's blocks live
    /// in another crate).
    local_search: Option<Arc<dyn LocalSearch>>,
}

impl UavProblem {
    /// The problem of `scenario`, with the default initialization.
    pub fn new(scenario: &Scenario) -> Result<Self, ScenarioErrors> {
        Ok(Self::from_model(Model::new(scenario)?, UavInit::default()))
    }

    /// The problem of an existing model, with the given initialization. A σ that is
    /// not a positive finite number is taken as 0 (every start is its path exactly).
    pub fn from_model(model: Model, init: UavInit) -> Self {
        let straight = model.straight_genome(init.delta.clamp(0.0, 1.0));
        let v_shape = model.encode(&v_shape_solution(&model, init.delta.clamp(0.0, 1.0)));
        let sigma = |s: f64| if s.is_finite() && s > 0.0 { s } else { 0.0 };
        let noise = Normal::new(0.0, sigma(init.sigma)).expect("a non-negative finite σ");
        let v_noise =
            Normal::new(0.0, sigma(init.v_shape_sigma.unwrap_or(init.sigma))).expect("a non-negative finite σ");
        Self { model, init, split: Split::Genome, straight, v_shape, noise, v_noise, local_search: None }
    }

    /// The same problem with `search` as its [`Problem::local_search`].
    pub fn with_local_search(mut self, search: Arc<dyn LocalSearch>) -> Self {
        self.local_search = Some(search);
        self
    }

    /// The same problem with the time splits chosen by `split`.
    pub fn with_split(mut self, split: Split) -> Self {
        self.split = split;
        self
    }

    /// How the time splits are chosen.
    pub fn split(&self) -> Split {
        self.split
    }

    /// The model evaluated.
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// The initialization parameters.
    pub fn init(&self) -> &UavInit {
        &self.init
    }

    /// The straight-path genome the starts are drawn around.
    pub fn straight_genome(&self) -> &[f64] {
        &self.straight
    }

    /// The V-shaped path's genome at the configured δ (see [`v_shape_solution`]).
    pub fn v_shape_genome(&self) -> &[f64] {
        &self.v_shape
    }

    /// Delivered Mbit of an evaluation made by this problem.
    pub fn delivered_mbit(evaluation: &Evaluation) -> f64 {
        -evaluation.objective
    }

    /// Delivered Mbit of a plan of this objective (−Mbit) when it is feasible, else 0:
    /// how every record and summary shows a best.
    pub fn delivered_mbit_or_zero(feasible: bool, objective: f64) -> f64 {
        if feasible { -objective } else { 0.0 }
    }

    /// The evaluation of a model fitness. The objective is the seed's fitness the
    /// solution would have if it were feasible (−Mbit), so the model's formula is
    /// the only one.
    fn evaluation(f: &Fitness) -> Evaluation {
        Evaluation {
            objective: Fitness { feasible: true, ..*f }.paper(),
            violation: f.violation,
            feasible: f.feasible,
            fitness: f.paper(),
        }
    }
}

impl Problem for UavProblem {
    fn dimension(&self) -> usize {
        self.model.genome_len()
    }

    fn evaluate(&self, genome: &[f64]) -> Evaluation {
        Self::evaluation(&self.model.fitness(genome))
    }

    fn repair(&self, genome: &mut [f64]) {
        self.model.repair_genome(genome);
        if self.split == Split::Exact {
            // A trajectory no δ makes energy-feasible keeps its genes.
            self.model.split_genome(genome);
        }
    }

    /// With the exact split, the split's coefficients are the slots' values the fitness
    /// is made of, so the kernel runs once: the same bits as `repair`, then `evaluate`.
    /// A genome the repair did not write is still the clamped one it was given, so it is
    /// clamped again only when the repair walked it.
    fn repair_and_evaluate(&self, genome: &mut [f64]) -> Evaluation {
        if self.model.repair_genome(genome) {
            clamp_unit(genome);
        }
        if self.split == Split::Exact {
            Self::evaluation(&self.model.split_genome_fitness(genome).1)
        } else {
            self.evaluate(genome)
        }
    }

    fn initial(&self, rng: &mut dyn RngCore) -> Vec<f64> {
        // Draw nothing for an option that is off, so the default stream is the seed's.
        let v = self.init.v_shape_fraction > 0.0 && rng.random::<f64>() < self.init.v_shape_fraction;
        let mut mean = if v { self.v_shape.clone() } else { self.straight.clone() };
        if let Some([lo, hi]) = self.init.delta_range {
            let (lo, hi) = (lo.clamp(0.0, 1.0), hi.clamp(0.0, 1.0));
            let delta = lo + (hi - lo).max(0.0) * rng.random::<f64>();
            let m = self.model.slots() - 1;
            mean[2 * m..].fill(delta);
        }
        let noise = if v { &self.v_noise } else { &self.noise };
        for g in &mut mean {
            *g = (*g + noise.sample(rng)).clamp(0.0, 1.0);
        }
        mean
    }

    fn local_search(&self) -> Option<Arc<dyn LocalSearch>> {
        self.local_search.clone()
    }
}

/// The V-shaped path of Tran et al. (2022): γ_I → the midpoint of ψ_s and ψ_d
/// (clamped into the area) → γ_F, flown at constant speed over the N slots, with
/// every δ = `delta`. Falls back to the straight path when the V is longer than
/// N V_max σ_t. Computed here from the scenario's geometry, so the population
/// methods need nothing from the BCD crate.
pub fn v_shape_solution(model: &Model, delta: f64) -> Solution {
    let g = &model.scenario().geometry;
    let n = model.slots();
    let mid = [
        (0.5 * (g.gbs[0] + g.user[0])).clamp(g.area_x[0], g.area_x[1]),
        (0.5 * (g.gbs[1] + g.user[1])).clamp(g.area_y[0], g.area_y[1]),
    ];
    let len = |a: [f64; 2], b: [f64; 2]| (a[0] - b[0]).hypot(a[1] - b[1]);
    let (l1, l2) = (len(g.start, mid), len(mid, g.end));
    let total = l1 + l2;
    if total > n as f64 * model.step_max() || l1 == 0.0 || l2 == 0.0 {
        return model.straight_solution(delta);
    }
    let lerp = |a: [f64; 2], b: [f64; 2], t: f64| [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])];
    let mut waypoints: Vec<[f64; 2]> = (0..=n)
        .map(|j| {
            let s = total * j as f64 / n as f64;
            if s <= l1 { lerp(g.start, mid, s / l1) } else { lerp(mid, g.end, (s - l1) / l2) }
        })
        .collect();
    waypoints[0] = g.start;
    waypoints[n] = g.end;
    Solution { waypoints, delta: vec![delta; n] }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_pcg::Pcg64;

    #[test]
    fn evaluation_follows_the_model() {
        let p = UavProblem::new(&Scenario::default()).unwrap();
        let g = p.straight_genome().to_vec();
        let f = p.model().fitness(&g);
        let e = p.evaluate(&g);
        assert_eq!(e.objective, -f.delivered_bits * 1e-6);
        assert_eq!(e.fitness, f.paper());
        assert_eq!((e.violation, e.feasible), (f.violation, f.feasible));
        assert!(e.feasible, "the straight path at δ = 0.5 is feasible at 40 dBW");
        assert_eq!(p.dimension(), 3 * 40 - 2);
    }

    #[test]
    fn initial_genomes_scatter_around_the_straight_path() {
        let p = UavProblem::new(&Scenario::default()).unwrap();
        let mut rng = Pcg64::seed_from_u64(9);
        let starts: Vec<Vec<f64>> = (0..200).map(|_| p.initial(&mut rng)).collect();
        let d = p.dimension();
        let mut dev2 = 0.0;
        let mut count = 0;
        for s in &starts {
            assert_eq!(s.len(), d);
            assert!(s.iter().all(|g| (0.0..=1.0).contains(g)));
            for (g, m) in s.iter().zip(p.straight_genome()) {
                // Genes away from the box edges are unclamped and spread with σ.
                if (0.3..0.7).contains(m) {
                    dev2 += (g - m) * (g - m);
                    count += 1;
                }
            }
        }
        let sd = (dev2 / count as f64).sqrt();
        assert!((sd - 0.1).abs() < 0.01, "{sd}");
    }

    #[test]
    fn repair_is_the_models() {
        let p = UavProblem::new(&Scenario::default()).unwrap();
        let mut rng = Pcg64::seed_from_u64(3);
        let mut g: Vec<f64> = (0..p.dimension()).map(|_| rand::Rng::random(&mut rng)).collect();
        let mut expected = g.clone();
        p.model().repair_genome(&mut expected);
        p.repair(&mut g);
        assert_eq!(g, expected);
    }

    /// The fused repair and evaluation leaves the genome `repair` leaves and returns what
    /// `evaluate` returns for it, bit for bit, with either split.
    #[test]
    fn repair_and_evaluate_is_repair_then_evaluate() {
        for split in [Split::Exact, Split::Genome] {
            for p_wpt in ["40 dBW", "34 dBW", "10 dBW"] {
                let mut b = skyisles_model::ScenarioBuilder::new(Scenario::default());
                b.set(&format!("power.p_wpt_w=\"{p_wpt}\"")).unwrap();
                let scenario = b.build().unwrap();
                let p = UavProblem::new(&scenario).unwrap().with_split(split);
                let mut rng = Pcg64::seed_from_u64(5);
                for _ in 0..30 {
                    let mut g: Vec<f64> = (0..p.dimension()).map(|_| rand::Rng::random(&mut rng)).collect();
                    let mut expected = g.clone();
                    p.repair(&mut expected);
                    let evaluation = p.repair_and_evaluate(&mut g);
                    assert_eq!(g, expected, "{split:?} {p_wpt}");
                    assert_eq!(evaluation, p.evaluate(&g), "{split:?} {p_wpt}");
                }
            }
        }
    }

    #[test]
    fn exact_split_repairs_then_writes_the_best_delta() {
        let mut scenario = Scenario::default();
        scenario.power.p_wpt_w = 10f64.powf(3.4); // 34 dBW
        let p = UavProblem::new(&scenario).unwrap().with_split(Split::Exact);
        let mut rng = Pcg64::seed_from_u64(4);
        let mut g: Vec<f64> = p
            .straight_genome()
            .iter()
            .map(|m| (m + 0.05 * rand::Rng::random::<f64>(&mut rng)).clamp(0.0, 1.0))
            .collect();
        let mut expected = g.clone();
        p.model().repair_genome(&mut expected);
        let before = p.evaluate(&expected);
        p.model().split_genome(&mut expected);
        p.repair(&mut g);
        assert_eq!(g, expected);
        let after = p.evaluate(&g);
        assert!(after.feasible, "{after:?}");
        assert!(!before.feasible || after.objective <= before.objective, "{before:?} → {after:?}");
    }

    #[test]
    fn default_init_draws_exactly_the_seed_heuristic() {
        // The options off, the stream is the original one: mean + N(0, σ²) per gene.
        let p = UavProblem::new(&Scenario::default()).unwrap();
        let noise = Normal::new(0.0, 0.1).unwrap();
        let (mut a, mut b) = (Pcg64::seed_from_u64(21), Pcg64::seed_from_u64(21));
        for _ in 0..5 {
            let expected: Vec<f64> =
                p.straight_genome().iter().map(|&m| (m + noise.sample(&mut b)).clamp(0.0, 1.0)).collect();
            assert_eq!(p.initial(&mut a), expected);
        }
    }

    #[test]
    fn v_shape_passes_the_midpoint_of_gbs_and_user_at_constant_speed() {
        let model = Model::new(&Scenario::default()).unwrap();
        let v = v_shape_solution(&model, 0.3);
        let n = model.slots();
        let g = &model.scenario().geometry;
        assert_eq!((v.waypoints[0], v.waypoints[n]), (g.start, g.end));
        // The seed preset's V is symmetric: slot n/2 ends at (10, 0).
        let mid = v.waypoints[n / 2];
        assert!((mid[0] - 10.0).abs() < 1e-9 && mid[1].abs() < 1e-9, "{mid:?}");
        let steps: Vec<f64> = v.waypoints.windows(2).map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1])).collect();
        assert!(steps.iter().all(|s| (s - steps[0]).abs() < 1e-9 && *s <= model.step_max()));
        assert!(v.delta.iter().all(|&d| d == 0.3));
        // Where the straight path is infeasible for every δ (30 dBW), the V at δ = 0.3 is not.
        let mut scenario = Scenario::default();
        scenario.power.p_wpt_w = 1e3;
        let low = Model::new(&scenario).unwrap();
        assert!(low.fitness(&low.encode(&v_shape_solution(&low, 0.3))).feasible);
        assert!((0..=10).all(|k| !low.fitness(&low.straight_genome(k as f64 / 10.0)).feasible));
    }

    #[test]
    fn init_options_spread_delta_and_mix_v_shapes() {
        let model = Model::new(&Scenario::default()).unwrap();
        let m = model.slots() - 1;
        let init = UavInit { sigma: 0.0, delta_range: Some([0.2, 0.4]), v_shape_fraction: 0.5, ..UavInit::default() };
        let p = UavProblem::from_model(model, init);
        let mut rng = Pcg64::seed_from_u64(5);
        let (mut v, mut deltas) = (0, Vec::new());
        let total = 2000;
        for _ in 0..total {
            let s = p.initial(&mut rng);
            let d = s[2 * m];
            assert!(s[2 * m..].iter().all(|&x| x == d), "one δ per member when σ = 0");
            assert!((0.2..=0.4).contains(&d));
            deltas.push(d);
            if s[..2 * m] == p.v_shape_genome()[..2 * m] {
                v += 1;
            } else {
                assert_eq!(s[..2 * m], p.straight_genome()[..2 * m]);
            }
        }
        // Binomial(2000, 0.5): σ ≈ 22; allow 5σ.
        assert!((v as i64 - 1000).abs() < 110, "{v}");
        let mean = deltas.iter().sum::<f64>() / total as f64;
        assert!((mean - 0.3).abs() < 0.01, "{mean}");
        let init: UavInit = serde_json::from_str(r#"{"sigma": 0.1}"#).unwrap();
        assert_eq!(init, UavInit::default());
    }
}
