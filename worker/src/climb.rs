//! The UAV problem's local search for the memetic island: BCD's convex blocks (the
//! exact time split and the SCA trajectory step, `skyisles_bcd`) from a genome's plan,
//! with the run's `[bcd]` options. Its own starts are BCD's (its V and visit path) and,
//! at small N and climbed first, SLSQP on the exact split's reduced problem from the
//! straight path (`skyisles_bcd::sqp`), which reaches a better basin than BCD's starts on the seed's
//! scenarios (at 30 dBW 37.4095 Mbit against BCD's 37.4005, in 0.16 s). SLSQP's plan and
//! every plan climbed from a genome are refined (`skyisles_bcd::refine`: re-timing
//! moves, then SLSQP or BCD again).
//! It lives here, not in the evolve crate, so that the population methods need nothing
//! from the BCD crate.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use skyisles_bcd::BcdOptions;
use skyisles_evolve::{LocalSearch, UavProblem};
use skyisles_model::{Model, Solution};

/// BCD from a genome's plan, as a [`LocalSearch`].
#[derive(Debug)]
pub struct BcdClimb {
    model: Model,
    options: BcdOptions,
    /// BCD's own starts with `options` (`skyisles_bcd::own_starts`).
    starts: Vec<Solution>,
    /// SLSQP's start, the straight path, where N is small enough for it.
    sqp_start: Option<Solution>,
}

impl BcdClimb {
    /// The climb on `model` with `options`.
    pub fn new(model: Model, options: BcdOptions) -> Self {
        let starts = skyisles_bcd::own_starts(&model, &options);
        let small = model.slots() <= skyisles_bcd::sqp::MAX_SLOTS;
        let sqp_start = small.then(|| model.straight_solution(options.start_delta));
        Self { model, options, starts, sqp_start }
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
        better.then(|| self.refined(&outcome.solution, cancel))
    }

    fn own_starts(&self) -> usize {
        self.own_first() + self.starts.len()
    }

    /// SLSQP's start (where N is small) is climbed before BCD's: its plan is the best
    /// of the three on the seed's scenarios and comes in 0.2 s.
    fn own_first(&self) -> usize {
        usize::from(self.sqp_start.is_some())
    }

    /// Start 0, where N is small: SLSQP's best feasible plan from the straight path,
    /// refined. Then the plan `--algorithm bcd` reaches from each of its starts, when
    /// feasible (climbed as BCD climbs them: the climbs of the island's best refine what
    /// they gave).
    fn improve_own(&self, k: usize, cancel: &AtomicBool) -> Option<Vec<f64>> {
        let first = self.own_first();
        if k >= first {
            let start = self.starts.get(k - first)?;
            let outcome = skyisles_bcd::polish_until(&self.model, start, &self.options, cancel).ok()??;
            return outcome.report.feasible.then(|| self.model.encode(&outcome.solution));
        }
        let start = self.sqp_start.as_ref()?;
        let give_up = || cancel.load(Ordering::Relaxed);
        let outcome = skyisles_bcd::sqp_polish(&self.model, start, skyisles_bcd::sqp::FIRST_EVALUATIONS, &give_up);
        (outcome.improved && !give_up()).then(|| self.refined(&outcome.solution, cancel))
    }
}

impl BcdClimb {
    /// The genome of a feasible climbed plan after `skyisles_bcd::refine` (re-timing
    /// moves and a climb after them; a cancel keeps what it reached).
    fn refined(&self, plan: &Solution, cancel: &AtomicBool) -> Vec<f64> {
        let give_up = || cancel.load(Ordering::Relaxed);
        self.model.encode(&skyisles_bcd::refine(&self.model, plan, &self.options, &give_up).solution)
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

    #[test]
    fn its_own_starts_reach_what_bcd_reaches() {
        // The memetic island climbs these first: together they hold BCD's answer.
        let model = Model::seed_with(&["time.flight_s=40"]).unwrap();
        let problem =
            UavProblem::from_model(model.clone(), Default::default()).with_split(skyisles_evolve::Split::Exact);
        let options = BcdOptions::default();
        let climb = BcdClimb::new(model.clone(), options);
        assert_eq!(climb.own_starts(), skyisles_bcd::own_starts(&model, &options).len());
        assert_eq!((climb.own_starts(), climb.own_first()), (2, 0), "N = 80: no SLSQP start");
        let never = AtomicBool::new(false);
        let best = (0..climb.own_starts())
            .map(|k| {
                let mut genome = climb.improve_own(k, &never).expect("feasible");
                problem.repair_and_evaluate(&mut genome)
            })
            .inspect(|e| assert!(e.feasible, "{e:?}"))
            .map(|e| -e.objective)
            .fold(f64::NEG_INFINITY, f64::max);
        let bcd = skyisles_bcd::solve(&model, &options).unwrap().report.delivered_mbit;
        assert!(best >= bcd * (1.0 - 1e-12), "the island's copy {best} vs BCD's {bcd}");
        assert_eq!(climb.improve_own(2, &never), None, "no third start");
        assert_eq!(climb.improve_own(0, &AtomicBool::new(true)), None, "cancelled");
    }

    #[test]
    fn at_small_n_slsqp_from_the_straight_path_is_one_more_own_start() {
        let model = Model::seed_with(&["power.p_wpt_w=\"30 dBW\""]).unwrap();
        let options = BcdOptions::default();
        let climb = BcdClimb::new(model.clone(), options);
        assert_eq!(climb.own_starts(), 3, "BCD's two and SLSQP's");
        assert_eq!(climb.own_first(), 1, "SLSQP's first, in a search of its own");
        let genome = climb.improve_own(0, &AtomicBool::new(false)).expect("a feasible plan");
        let plan = model.evaluate(&model.decode(&genome));
        let bcd = skyisles_bcd::solve(&model, &options).unwrap().report;
        assert!(
            plan.feasible && plan.delivered_bits > bcd.delivered_bits,
            "{} vs BCD's {}",
            plan.delivered_mbit,
            bcd.delivered_mbit
        );
        assert_eq!(climb.improve_own(0, &AtomicBool::new(true)), None, "cancelled");
        assert_eq!(climb.improve_own(3, &AtomicBool::new(false)), None, "no fourth start");
    }
}
