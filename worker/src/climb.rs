//! The UAV problem's local search for the memetic island: BCD's convex blocks (the
//! exact time split and the SCA trajectory step, `skyisles_bcd`) from a genome's plan,
//! with the run's `[bcd]` options. It lives here, not in the evolve crate, so that the
//! population methods need nothing from the BCD crate.

use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use skyisles_bcd::BcdOptions;
use skyisles_evolve::{LocalSearch, UavProblem};
use skyisles_model::Model;

/// BCD from a genome's plan, as a [`LocalSearch`].
#[derive(Debug)]
pub struct BcdClimb {
    model: Model,
    options: BcdOptions,
}

impl BcdClimb {
    /// The climb on `model` with `options`.
    pub fn new(model: Model, options: BcdOptions) -> Self {
        Self { model, options }
    }

    /// `problem` with this climb (on its own model) as its local search.
    pub fn attach(problem: UavProblem, options: BcdOptions) -> UavProblem {
        let climb = Arc::new(Self::new(problem.model().clone(), options));
        problem.with_local_search(climb)
    }
}

impl LocalSearch for BcdClimb {
    /// The plan BCD climbs to from `genome`'s (through its feasibility phase when the
    /// plan is infeasible), when it is feasible and delivers more than the start; its
    /// genome. BCD is deterministic, so the same genome gives the same answer.
    fn improve(&self, genome: &[f64], cancel: &AtomicBool) -> Option<Vec<f64>> {
        let start = self.model.decode(genome);
        let before = self.model.fitness_of(&start);
        let outcome = skyisles_bcd::polish_until(&self.model, &start, &self.options, cancel).ok().flatten()?;
        let better =
            outcome.report.feasible && (!before.feasible || outcome.report.delivered_bits > before.delivered_bits);
        better.then(|| self.model.encode(&outcome.solution))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use skyisles_evolve::Problem;

    #[test]
    fn a_climb_from_the_straight_path_is_feasible_and_better_and_can_be_cancelled() {
        let model = Model::seed_with(&[]).unwrap();
        let problem = UavProblem::from_model(model.clone(), Default::default());
        let climb = BcdClimb::new(model.clone(), BcdOptions::default());
        let start = model.straight_genome(0.5);
        let before = problem.evaluate(&start);
        let genome = climb.improve(&start, &AtomicBool::new(false)).expect("BCD improves the straight path");
        let after = problem.evaluate(&genome);
        assert!(after.feasible, "{after:?}");
        assert!(after.objective < before.objective - 1.0, "{before:?} → {after:?}");
        assert_eq!(climb.improve(&start, &AtomicBool::new(false)), Some(genome), "deterministic");
        assert_eq!(climb.improve(&start, &AtomicBool::new(true)), None, "a cancelled climb gives nothing");
    }
}
