//! SLSQP (Kraft's sequential least-squares quadratic programming, the `slsqp` crate) on
//! the exact split's reduced problem: the free waypoints are the variables, every
//! trajectory gets its exact optimal δ (docs/model.md §13), the objective is −Mbit and
//! the constraints are the model's slacks over their scales (relay, demand, energy,
//! speed, and the keep-out clearance with zones), feasible at ≤ 0. Gradients are forward
//! differences of the model's own kernel.
//!
//! It is the last refinement of a plan BCD has climbed: BCD's SCA steps move the
//! trajectory within a trust region around the current one and stall where the
//! concave surrogates flatten; SLSQP's quasi-Newton steps on the reduced problem go on
//! from there (on the seed preset from 73.050–73.054 to 73.057–73.059 Mbit). Its dense
//! quadratic subproblems cost O(N³) a step, so the polish uses it only for small N.
//!
//! What it returns is the best feasible plan it evaluated (every evaluation is an exact
//! one), so a step that SLSQP takes outside the feasible set is never the answer.

use std::cell::RefCell;

use skyisles_model::{Model, Solution};
use slsqp::{Func, StopTols, minimize};

/// SLSQP is used on plans of at most this many slots: its quadratic subproblems are
/// dense, O(N³) a step (on 2 cores a climb takes 0.15–0.4 s at N = 40, about 5 s at
/// N = 80).
pub const MAX_SLOTS: usize = 48;
/// Model evaluations a climb may make (finite differences included; at N = 40 one
/// converges in 10 000–27 000).
pub const MAX_EVALUATIONS: u64 = 60_000;

/// Model evaluations of a first climb from a rough plan (the straight path) before
/// re-timing moves (`crate::retime`): SLSQP's quasi-Newton steps find the zig-zag in
/// about this many, and from there the moves and a second climb reach in 12–14 000 in
/// all what one long climb (27 000 on the seed preset) reaches without the moves.
pub const FIRST_EVALUATIONS: u64 = 8_000;

/// SLSQP runs at most this many times in a row, each from the best point of the last.
const ROUNDS: usize = 4;
/// The relative gain below which another round does not pay.
const ROUND_GAIN: f64 = 1e-8;

/// What [`sqp_polish`] did.
#[derive(Debug, Clone, PartialEq)]
pub struct SqpOutcome {
    /// The best feasible plan evaluated, or the start when none beat it.
    pub solution: Solution,
    /// Whether `solution` is better than the start (or feasible where the start was not).
    pub improved: bool,
    /// Model evaluations made (finite differences included).
    pub evaluations: u64,
}

/// A problem SLSQP minimizes by forward differences: at a point, its objective and its
/// constraints' values (feasible at ≤ 0). It keeps its own best point (by its own
/// feasibility test, which may be the exact one rather than SLSQP's), which rounds
/// restart from.
pub trait Smooth {
    /// How many constraint values follow the objective.
    fn constraints(&self) -> usize;
    /// The objective and then the constraint values at `x`, into `out`.
    fn values(&self, x: &[f64], out: &mut Vec<f64>);
    /// The best point evaluated so far and its objective, if any is good enough to keep.
    fn best(&self) -> Option<(Vec<f64>, f64)>;
}

/// The point whose values (objective first) and, once asked, Jacobian rows are kept.
#[derive(Default)]
struct Cache {
    evaluations: u64,
    stopped: bool,
    at: Vec<f64>,
    values: Vec<f64>,
    jacobian: Vec<Vec<f64>>,
}

/// [`Smooth`] with SLSQP's callbacks: values and Jacobian once per point, counted; the
/// evaluation limit and `give_up` stop it (zero gradients: SLSQP sees no progress to
/// make and ends).
struct Driver<'a> {
    problem: &'a dyn Smooth,
    bounds: &'a [(f64, f64)],
    max_evaluations: u64,
    give_up: &'a dyn Fn() -> bool,
    cache: RefCell<Cache>,
}

impl Driver<'_> {
    fn values(&self, x: &[f64], out: &mut Vec<f64>) {
        {
            let mut cache = self.cache.borrow_mut();
            cache.evaluations += 1;
            if cache.evaluations >= self.max_evaluations || (self.give_up)() {
                cache.stopped = true;
            }
        }
        self.problem.values(x, out);
        for v in out.iter_mut() {
            if !v.is_finite() {
                *v = 1e30;
            }
        }
    }

    /// Value `k` at `x` (0 the objective, then the constraints, held a margin of
    /// [`MARGIN`] inside) and, when asked, its gradient.
    fn value(&self, k: usize, x: &[f64], gradient: Option<&mut [f64]>) -> f64 {
        if self.cache.borrow().at != x {
            let mut values = Vec::new();
            self.values(x, &mut values);
            let mut cache = self.cache.borrow_mut();
            cache.at = x.to_vec();
            cache.values = values;
            cache.jacobian.clear();
        }
        if let Some(g) = gradient {
            if self.cache.borrow().stopped {
                g.fill(0.0);
            } else {
                if self.cache.borrow().jacobian.is_empty() {
                    let jacobian = self.jacobian(x);
                    self.cache.borrow_mut().jacobian = jacobian;
                }
                let cache = self.cache.borrow();
                for (gi, row) in g.iter_mut().zip(&cache.jacobian) {
                    *gi = row[k];
                }
            }
        }
        self.cache.borrow().values[k] - if k > 0 { MARGIN } else { 0.0 }
    }

    /// Forward differences (backward at an upper bound) of every value at `x`.
    fn jacobian(&self, x: &[f64]) -> Vec<Vec<f64>> {
        let base = self.cache.borrow().values.clone();
        let (mut probe, mut values) = (x.to_vec(), Vec::new());
        (0..x.len())
            .map(|i| {
                let h = 1.49e-8 * x[i].abs().max(1.0);
                let h = if x[i] + h > self.bounds[i].1 { -h } else { h };
                probe[i] = x[i] + h;
                self.values(&probe, &mut values);
                probe[i] = x[i];
                values.iter().zip(&base).map(|(v, b)| (v - b) / h).collect()
            })
            .collect()
    }
}

/// SLSQP's constraints are held this far inside (c ≤ −margin).
const MARGIN: f64 = 1e-10;

/// SLSQP with forward differences on `problem` from `x0` within `bounds`, for at most
/// `max_evaluations` evaluations (differences included) or until `give_up` says so,
/// restarted from the problem's best point while a round gains more than
/// [`ROUND_GAIN`] (at most [`ROUNDS`] rounds). Returns the evaluations made; the answer
/// is the problem's [`Smooth::best`].
pub fn slsqp(
    problem: &dyn Smooth,
    x0: &[f64],
    bounds: &[(f64, f64)],
    max_evaluations: u64,
    give_up: &dyn Fn() -> bool,
) -> u64 {
    let driver = Driver { problem, bounds, max_evaluations, give_up, cache: RefCell::new(Cache::default()) };
    let driver = &driver;
    let value = |k: usize| move |x: &[f64], g: Option<&mut [f64]>, _: &mut ()| driver.value(k, x, g);
    let objective = value(0);
    let conditions: Vec<_> = (1..=problem.constraints()).map(value).collect();
    let conditions: Vec<&dyn Func<()>> = conditions.iter().map(|c| c as &dyn Func<()>).collect();
    // SLSQP's own call limit is a backstop; the evaluation limit above is what binds.
    let calls = (max_evaluations / (x0.len() as u64 + 1)).max(1) as usize + 10;
    let tolerances = StopTols { ftol_rel: 1e-10, ..StopTols::default() };
    // Whatever SLSQP ends with (converged, out of calls, stuck), the answer is the
    // problem's best point. A round that ended early (its quasi-Newton model gone
    // stale) is followed by a fresh one from the best point, while that pays.
    let mut x = x0.to_vec();
    for _ in 0..ROUNDS {
        let before = problem.best().map(|(_, f)| f);
        let _ = minimize(objective, &x, bounds, &conditions, (), calls, Some(tolerances.clone()));
        let Some((best, f)) = problem.best().filter(|_| !driver.cache.borrow().stopped) else { break };
        if before.is_some_and(|b| f >= b - ROUND_GAIN * b.abs()) {
            break;
        }
        x = best;
    }
    driver.cache.borrow().evaluations
}

/// The exact split's reduced problem of a model (the module docs).
struct Reduced<'a> {
    model: &'a Model,
    constraints: usize,
    /// The δ a trajectory keeps when no split is feasible: the start's.
    delta: &'a [f64],
    /// The genome of the last point and the best feasible genome evaluated with its
    /// Σ D_d.
    genome: RefCell<Vec<f64>>,
    best: RefCell<Option<(Vec<f64>, f64)>>,
}

impl Smooth for Reduced<'_> {
    fn constraints(&self) -> usize {
        self.constraints
    }

    fn values(&self, x: &[f64], out: &mut Vec<f64>) {
        let mut genome = self.genome.borrow_mut();
        genome.clear();
        self.model.extend_with_coordinates(x, &mut genome);
        genome.extend_from_slice(self.delta);
        self.model.split_genome(&mut genome);
        let (fitness, scale) = self.model.fitness_scaled(&genome);
        let mut best = self.best.borrow_mut();
        if fitness.feasible && best.as_ref().is_none_or(|(_, b)| fitness.delivered_bits > *b) {
            *best = Some((genome.clone(), fitness.delivered_bits));
        }
        out.clear();
        out.push(-fitness.delivered_bits * 1e-6);
        out.extend(&fitness.slack.constraint_values(&scale)[..self.constraints]);
    }

    fn best(&self) -> Option<(Vec<f64>, f64)> {
        let best = self.best.borrow();
        best.as_ref().map(|(genome, bits)| (self.model.free_coordinates(&self.model.decode(genome)), -bits * 1e-6))
    }
}

/// SLSQP from `start` (a plan that passed [`Model::check_solution`]) on the reduced
/// problem, for at most `max_evaluations` model evaluations or until `give_up` says
/// so: the best feasible plan it evaluated.
pub fn sqp_polish(model: &Model, start: &Solution, max_evaluations: u64, give_up: &dyn Fn() -> bool) -> SqpOutcome {
    let constraints = if model.scenario().geometry.keep_out.is_empty() { 4 } else { 5 };
    let reduced =
        Reduced { model, constraints, delta: &start.delta, genome: RefCell::new(Vec::new()), best: RefCell::new(None) };
    let before = model.fitness_of(start);
    let bounds = model.free_coordinate_bounds();
    let evaluations = slsqp(&reduced, &model.free_coordinates(start), &bounds, max_evaluations, give_up);
    let better = reduced.best.into_inner().filter(|(_, bits)| !before.feasible || *bits > before.delivered_bits);
    match better {
        Some((genome, _)) => SqpOutcome { solution: model.decode(&genome), improved: true, evaluations },
        None => SqpOutcome { solution: start.clone(), improved: false, evaluations },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn from_bcds_answer_it_finds_a_better_feasible_plan() {
        let model = Model::seed_with(&[]).unwrap();
        let options = crate::BcdOptions::default();
        let bcd = crate::solve(&model, &options).unwrap();
        let out = sqp_polish(&model, &bcd.solution, 100_000, &|| false);
        let after = model.evaluate(&out.solution);
        assert!(out.improved && after.feasible, "{out:?}");
        assert!(
            after.delivered_bits > bcd.report.delivered_bits,
            "{} vs {}",
            after.delivered_mbit,
            bcd.report.delivered_mbit
        );
    }

    #[test]
    fn its_budget_binds_and_it_never_returns_worse() {
        let model = Model::seed_with(&[]).unwrap();
        let start = model.straight_solution(0.5);
        let before = model.fitness_of(&start);
        let out = sqp_polish(&model, &start, 500, &|| false);
        assert!(out.evaluations <= 500 + 2 * 39 + 1, "{}", out.evaluations);
        let after = model.fitness_of(&out.solution);
        assert!(after.feasible && after.delivered_bits >= before.delivered_bits);
        let stopped = sqp_polish(&model, &start, 1_000_000, &|| true);
        assert!(stopped.evaluations <= 2 * 39 + 2, "give_up stops it at once: {}", stopped.evaluations);
    }

    #[test]
    fn with_a_zone_its_plans_stay_clear() {
        let model = Model::seed_with(&["geometry.keep_out=[{center = [10, 8], radius_m = 2}]"]).unwrap();
        let start = crate::solve(&model, &crate::BcdOptions::default()).unwrap().solution;
        let out = sqp_polish(&model, &start, 100_000, &|| false);
        let report = model.evaluate(&out.solution);
        assert!(report.feasible && report.slack.keep_out >= -1e-9 * model.step_max(), "{:?}", report.slack);
    }
}
