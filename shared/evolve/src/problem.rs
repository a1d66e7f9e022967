//! The problem interface the algorithms are generic over, and how candidate
//! solutions are ranked under a constraint-handling rule.
//!
//! A problem is a pure function of a normalized genome in `[0, 1]^d` (the seed's
//! υ-normalization: every decision value scaled by its bounds). It returns an
//! [`Evaluation`]: the objective to minimize, a non-negative constraint violation,
//! the feasibility verdict and the seed's scalar fitness (objective when feasible, a
//! penalty otherwise). Ranking is a separate concern: [`ConstraintHandling`] orders
//! evaluations either by the seed's scalar fitness (`paper`) or by Deb's feasibility
//! rules (`feasibility`; K. Deb, "An efficient constraint handling method for genetic
//! algorithms", CMAME 186, 2000, doi 10.1016/S0045-7825(99)00389-8).

use std::cmp::Ordering;
use std::fmt::Debug;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use rand::{Rng, RngCore};

use crate::operators::clamp_unit;
use serde::{Deserialize, Serialize};

/// What evaluating one genome yields. All values are for minimization.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Evaluation {
    /// The raw objective, meaningful whether or not the genome is feasible.
    pub objective: f64,
    /// Total constraint violation, `>= 0`; `0` when every constraint holds.
    pub violation: f64,
    /// Whether every constraint holds (within the problem's own tolerance).
    pub feasible: bool,
    /// The seed's scalar fitness: `objective` when feasible, the problem's penalty
    /// value otherwise. Used by [`ConstraintHandling::Paper`].
    pub fitness: f64,
}

impl Evaluation {
    /// An evaluation of an unconstrained problem: always feasible, fitness = objective.
    pub fn unconstrained(objective: f64) -> Self {
        Self { objective, violation: 0.0, feasible: true, fitness: objective }
    }

    /// Whether the numbers could have come from a well-behaved problem: no NaN and a
    /// non-negative violation. Infinities are allowed (a problem may use them as
    /// penalties, e.g. the violation of a degenerate genome) but NaN never is.
    pub fn is_well_formed(&self) -> bool {
        !self.objective.is_nan() && !self.fitness.is_nan() && self.violation >= 0.0
    }
}

/// An optimization problem over the unit hypercube `[0, 1]^dimension`.
///
/// Implementations must be pure: the same genome always gives the same evaluation,
/// with no I/O and no interior randomness. Evaluation takes `&self` so that an island
/// can evaluate while it holds mutable state of its own.
pub trait Problem {
    /// Number of genes.
    fn dimension(&self) -> usize;

    /// Evaluates a genome of length [`Problem::dimension`] with genes in `[0, 1]`.
    fn evaluate(&self, genome: &[f64]) -> Evaluation;

    /// Problem-specific repair applied to a genome already clamped to `[0, 1]`
    /// (for the UAV problem: the speed repair of the trajectory). Must keep every
    /// gene in `[0, 1]`. Default: no repair.
    fn repair(&self, _genome: &mut [f64]) {}

    /// [`Problem::repair`] of a genome already clamped to `[0, 1]` (as
    /// [`crate::algorithm::StepContext::adjust_and_evaluate`] gives it), the genes clamped
    /// back into `[0, 1]` (a repair must stay in the box; this enforces it rather than
    /// trusts it), then [`Problem::evaluate`]. A
    /// problem whose repair already computes what its evaluation needs overrides this to
    /// do that work once; the evaluation it returns must be exactly what `evaluate`
    /// returns for the genome it leaves.
    fn repair_and_evaluate(&self, genome: &mut [f64]) -> Evaluation {
        self.repair(genome);
        clamp_unit(genome);
        self.evaluate(genome)
    }

    /// A generation's new genomes at once (already clamped to `[0, 1]`): each
    /// repaired and evaluated as [`Problem::repair_and_evaluate`] does (only
    /// evaluated when `repair` is off), its evaluation written to `out` at its index.
    /// The default takes them one by one; a problem that is cheaper in batches (a
    /// Python problem's `batch_fitness`) overrides it, with the same results.
    fn evaluate_batch(&self, genomes: &mut [&mut [f64]], repair: bool, out: &mut [Evaluation]) {
        for (genome, evaluation) in genomes.iter_mut().zip(out) {
            *evaluation = if repair { self.repair_and_evaluate(genome) } else { self.evaluate(genome) };
        }
    }

    /// A starting genome. Default: uniform in `[0, 1]^d`. Problems with a good
    /// heuristic (the UAV's straight path) override this.
    fn initial(&self, rng: &mut dyn RngCore) -> Vec<f64> {
        (0..self.dimension()).map(|_| rng.random::<f64>()).collect()
    }

    /// A local search the memetic island climbs its best plans with (for the UAV
    /// problem: BCD's convex blocks). Default: none.
    fn local_search(&self) -> Option<Arc<dyn LocalSearch>> {
        None
    }
}

/// A deterministic local improvement of a genome, run on a thread of its own beside an
/// island (see [`memetic`](crate::memetic)).
pub trait LocalSearch: Debug + Send + Sync {
    /// A better genome than `genome` (genes in `[0, 1]`), or `None` when it finds none.
    /// The same genome always gives the same answer. When `cancel` becomes true the
    /// answer is no longer wanted and the search may return `None` early.
    fn improve(&self, genome: &[f64], cancel: &AtomicBool) -> Option<Vec<f64>>;

    /// How many starts of its own the method has (BCD: its V and its visit path). A
    /// memetic island climbs them first, so that it holds the local method's own answer
    /// as soon as that method alone would.
    fn own_starts(&self) -> usize {
        0
    }

    /// How many of the own starts, the first ones, are climbed in a search before the
    /// others: quick starts whose plans the island should hold before the slower ones
    /// are done (0: every own start in the second search).
    fn own_first(&self) -> usize {
        0
    }

    /// The genome of the plan the method climbs to from its own start `k`
    /// (`k < own_starts()`), or `None` (no feasible plan, or cancelled). Deterministic,
    /// as [`improve`](Self::improve).
    fn improve_own(&self, k: usize, cancel: &AtomicBool) -> Option<Vec<f64>> {
        let _ = (k, cancel);
        None
    }
}

impl<P: Problem + ?Sized> Problem for &P {
    fn dimension(&self) -> usize {
        (**self).dimension()
    }
    fn evaluate(&self, genome: &[f64]) -> Evaluation {
        (**self).evaluate(genome)
    }
    fn repair(&self, genome: &mut [f64]) {
        (**self).repair(genome)
    }
    fn repair_and_evaluate(&self, genome: &mut [f64]) -> Evaluation {
        (**self).repair_and_evaluate(genome)
    }
    fn evaluate_batch(&self, genomes: &mut [&mut [f64]], repair: bool, out: &mut [Evaluation]) {
        (**self).evaluate_batch(genomes, repair, out)
    }
    fn initial(&self, rng: &mut dyn RngCore) -> Vec<f64> {
        (**self).initial(rng)
    }
    fn local_search(&self) -> Option<Arc<dyn LocalSearch>> {
        (**self).local_search()
    }
}

/// A genome together with its evaluation. Migrants are individuals in transit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Individual {
    /// Normalized genes in `[0, 1]`.
    pub genome: Vec<f64>,
    /// The evaluation of `genome`.
    pub evaluation: Evaluation,
}

impl Individual {
    /// Evaluates `genome` on `problem`.
    pub fn evaluated<P: Problem + ?Sized>(problem: &P, genome: Vec<f64>) -> Self {
        let evaluation = problem.evaluate(&genome);
        Self { genome, evaluation }
    }
}

/// The progress measure of a best solution, to minimize lexicographically:
/// every feasible score is better than every infeasible one, then `value` decides.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Score {
    /// Whether `value` is a constraint violation rather than an objective.
    pub infeasible: bool,
    /// The objective (or fitness) when feasible, the violation otherwise.
    pub value: f64,
}

impl Score {
    /// The score of a feasible solution (or of a scalar fitness) `value`.
    pub fn feasible(value: f64) -> Self {
        Self { infeasible: false, value }
    }

    /// Total order, better first: feasible before infeasible, then by value with NaN
    /// last. Use it to find the best of several islands' scores.
    pub fn total_cmp(&self, other: &Self) -> Ordering {
        self.infeasible.cmp(&other.infeasible).then(nan_last(self.value).total_cmp(&nan_last(other.value)))
    }

    /// Whether `self` improves on `reference` by more than `rel_tol × |reference|`
    /// (any feasible score improves on an infeasible one). A non-finite value never
    /// improves.
    pub fn improves_on(self, reference: Self, rel_tol: f64) -> bool {
        self.value.is_finite()
            && match (self.infeasible, reference.infeasible) {
                (false, true) => true,
                (true, false) => false,
                _ => self.value < reference.value - rel_tol * reference.value.abs(),
            }
    }
}

impl From<f64> for Score {
    fn from(value: f64) -> Self {
        Self::feasible(value)
    }
}

/// How candidate solutions are compared when constraints may fail.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ConstraintHandling {
    /// The seed's rule: compare the scalar [`Evaluation::fitness`] (for the UAV
    /// problem −Mbit when feasible, −1 otherwise).
    #[default]
    Paper,
    /// Deb's rules: a feasible solution beats an infeasible one; of two infeasible
    /// ones the smaller violation wins; of two feasible ones the smaller objective.
    Feasibility,
}

/// Maps NaN to +∞ so that NaN always ranks worst.
fn nan_last(v: f64) -> f64 {
    if v.is_nan() { f64::INFINITY } else { v }
}

impl ConstraintHandling {
    /// Orders `a` against `b`: `Less` means `a` is better.
    pub fn compare(self, a: &Evaluation, b: &Evaluation) -> Ordering {
        match self {
            Self::Paper => nan_last(a.fitness).total_cmp(&nan_last(b.fitness)),
            Self::Feasibility => match (a.feasible, b.feasible) {
                (true, false) => Ordering::Less,
                (false, true) => Ordering::Greater,
                (true, true) => nan_last(a.objective).total_cmp(&nan_last(b.objective)),
                (false, false) => nan_last(a.violation)
                    .total_cmp(&nan_last(b.violation))
                    .then(nan_last(a.objective).total_cmp(&nan_last(b.objective))),
            },
        }
    }

    /// Whether `a` is strictly better than `b`.
    pub fn better(self, a: &Evaluation, b: &Evaluation) -> bool {
        self.compare(a, b) == Ordering::Less
    }

    /// What a stop tracker follows for the best solution: under `paper` the
    /// fitness; under `feasibility` the objective of a feasible solution, or the
    /// violation of an infeasible one (which ranks behind every feasible score).
    pub fn score(self, e: &Evaluation) -> Score {
        match self {
            Self::Paper => Score::feasible(nan_last(e.fitness)),
            Self::Feasibility if e.feasible => Score::feasible(nan_last(e.objective)),
            Self::Feasibility => Score { infeasible: true, value: nan_last(e.violation) },
        }
    }

    /// Scalar values, to minimize, consistent with [`ConstraintHandling::compare`], for
    /// fitness-proportional selection. Under `paper` these are the fitnesses. Under
    /// `feasibility` an infeasible member gets the worst feasible objective in the
    /// population plus its violation (Deb 2000, eq. 4), so every feasible member
    /// scores better than every infeasible one.
    pub fn selection_values<'a>(self, evaluations: impl Iterator<Item = &'a Evaluation> + Clone, out: &mut Vec<f64>) {
        out.clear();
        match self {
            Self::Paper => out.extend(evaluations.map(|e| e.fitness)),
            Self::Feasibility => {
                let worst_feasible = evaluations
                    .clone()
                    .filter(|e| e.feasible && e.objective.is_finite())
                    .map(|e| e.objective)
                    .fold(None, |m: Option<f64>, v| Some(m.map_or(v, |m| m.max(v))));
                out.extend(
                    evaluations.map(
                        |e| {
                            if e.feasible { e.objective } else { worst_feasible.unwrap_or(0.0) + e.violation }
                        },
                    ),
                );
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ev(objective: f64, violation: f64) -> Evaluation {
        let feasible = violation == 0.0;
        Evaluation { objective, violation, feasible, fitness: if feasible { objective } else { -1.0 } }
    }

    #[test]
    fn paper_compares_fitness_only() {
        let h = ConstraintHandling::Paper;
        // An infeasible solution has fitness −1, so it beats a feasible one at −0.5.
        assert!(h.better(&ev(-5.0, 0.3), &ev(-0.5, 0.0)));
        assert!(h.better(&ev(-2.0, 0.0), &ev(-5.0, 0.3)));
    }

    #[test]
    fn deb_rules_order_feasible_then_violation_then_objective() {
        let h = ConstraintHandling::Feasibility;
        assert!(h.better(&ev(10.0, 0.0), &ev(-10.0, 0.1)));
        assert!(h.better(&ev(10.0, 0.05), &ev(-10.0, 0.1)));
        assert!(h.better(&ev(-3.0, 0.0), &ev(-2.0, 0.0)));
        assert_eq!(h.compare(&ev(1.0, 0.0), &ev(1.0, 0.0)), Ordering::Equal);
    }

    #[test]
    fn nan_always_ranks_worst() {
        for h in [ConstraintHandling::Paper, ConstraintHandling::Feasibility] {
            let nan = Evaluation::unconstrained(f64::NAN);
            assert!(h.better(&Evaluation::unconstrained(1e300), &nan));
        }
    }

    #[test]
    fn feasibility_selection_values_put_infeasible_behind_feasible() {
        let pop = [ev(-3.0, 0.0), ev(-1.0, 0.0), ev(-9.0, 0.2), ev(-9.0, 0.1)];
        let mut out = Vec::new();
        ConstraintHandling::Feasibility.selection_values(pop.iter(), &mut out);
        assert_eq!(out, vec![-3.0, -1.0, -1.0 + 0.2, -1.0 + 0.1]);
        ConstraintHandling::Paper.selection_values(pop.iter(), &mut out);
        assert_eq!(out, vec![-3.0, -1.0, -1.0, -1.0]);
    }

    #[test]
    fn scores_follow_violation_until_feasible_under_deb() {
        let deb = ConstraintHandling::Feasibility;
        assert_eq!(deb.score(&ev(-9.0, 0.1)), Score { infeasible: true, value: 0.1 });
        assert_eq!(deb.score(&ev(-9.0, 0.0)), Score::feasible(-9.0));
        assert_eq!(ConstraintHandling::Paper.score(&ev(-9.0, 0.1)), Score::feasible(-1.0));
        let tol = 1e-6;
        assert!(deb.score(&ev(-1.0, 0.0)).improves_on(deb.score(&ev(-9.0, 0.01)), tol));
        assert!(deb.score(&ev(-9.0, 0.05)).improves_on(deb.score(&ev(-9.0, 0.1)), tol));
        assert!(!deb.score(&ev(-9.0, 0.1)).improves_on(deb.score(&ev(0.0, 0.0)), tol));
        assert!(!Score::feasible(f64::INFINITY).improves_on(Score { infeasible: true, value: 1.0 }, tol));
        let mut scores = [
            Score { infeasible: true, value: 0.0 },
            Score::feasible(3.0),
            Score::feasible(f64::NAN),
            Score::feasible(-2.0),
        ];
        scores.sort_by(Score::total_cmp);
        assert_eq!(scores[0], Score::feasible(-2.0));
        assert_eq!(scores[1], Score::feasible(3.0));
        assert!(scores[2].value.is_nan() && scores[3].infeasible);
    }
}
