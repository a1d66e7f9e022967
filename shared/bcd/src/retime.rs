//! Re-timing moves: a plan's waypoints shifted along its slots, which no gradient step
//! makes.
//!
//! Near a node a plan flies a zig-zag between two points (flying slowly costs less
//! energy than hovering, docs/model.md §4), one step a slot. Where the zig-zag's parity
//! does not fit the slots left, a local method (BCD's SCA steps, SLSQP) settles on a
//! *detour*: two slots where the zig-zag has one (the seed preset's default answer had
//! five, 73.0569 Mbit; pygmo's `sade` found the plan with none, 73.0600). Each detour
//! is a local optimum of its own: removing it moves every later waypoint by one slot.
//!
//! A move here deletes two waypoints and repeats one step of the plan where it comes
//! back on itself (`q_k, q_{k+1}` again after `q_{k+1}`), so the slot count stays N;
//! a single move deletes one waypoint and splits a step in two. Every candidate is
//! scored exactly (the exact δ of its trajectory, [`Model::best_split`], then
//! [`Model::fitness_of`]); the best improving one is taken and the search goes on until
//! none improves. The candidates are few: the single moves (N − 1), then pairs among
//! the [`PAIRED`] deletions that single moves rank best, at the [`SPOTS`] places where
//! the plan comes back closest to itself.

use skyisles_model::{Model, Solution};

use crate::BcdOptions;

/// Deletions paired (the best-ranked by their single move).
const PAIRED: usize = 8;
/// Places where a step is repeated (those where the plan comes back closest to itself).
const SPOTS: usize = 2;
/// The relative gain a move must make to be taken.
const MIN_GAIN: f64 = 1e-10;
/// Plans a round of moves in [`refine`] may score.
pub const MAX_EVALUATIONS: u64 = 50_000;
/// Rounds of moves and a climb after them in [`refine`].
const ROUNDS: usize = 3;

/// What [`retime`] did.
#[derive(Debug, Clone, PartialEq)]
pub struct RetimeOutcome {
    /// The best plan found, with its exact δ (the start when no move improved).
    pub solution: Solution,
    /// Moves taken.
    pub moves: usize,
    /// Plans scored.
    pub evaluations: u64,
}

/// The exact-split plan of `waypoints` and its Σ D_d, if it is feasible.
fn score(model: &Model, waypoints: Vec<[f64; 2]>) -> Option<(Solution, f64)> {
    let (delta, status) = model.best_split(&waypoints);
    if !status.wrote() {
        return None;
    }
    let solution = Solution { waypoints, delta };
    let fitness = model.fitness_of(&solution);
    fitness.feasible.then_some((solution, fitness.delivered_bits))
}

fn distance(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

/// The waypoints without those at `deleted` (ascending, interior).
fn without(waypoints: &[[f64; 2]], deleted: &[usize]) -> Vec<[f64; 2]> {
    waypoints.iter().enumerate().filter(|(j, _)| !deleted.contains(j)).map(|(_, w)| *w).collect()
}

/// Re-timing moves from `start` (a feasible plan that passed [`Model::check_solution`];
/// an infeasible one is returned as it is) until none improves, `max_evaluations` plans
/// were scored or `give_up` says so.
pub fn retime(model: &Model, start: &Solution, max_evaluations: u64, give_up: &dyn Fn() -> bool) -> RetimeOutcome {
    let n = model.slots();
    let before = model.fitness_of(start);
    let (mut current, mut bits) = (start.clone(), before.delivered_bits);
    let (mut moves, mut evaluations) = (0, 0u64);
    let out_of_budget = |evaluations: u64| give_up() || evaluations >= max_evaluations;
    while before.feasible && n >= 4 && !out_of_budget(evaluations) {
        let w = &current.waypoints;
        // Where the plan comes back closest to itself: a step there can be flown twice.
        let mut spots: Vec<usize> = (0..n - 1).collect();
        spots.sort_by(|&a, &b| distance(w[a], w[a + 2]).total_cmp(&distance(w[b], w[b + 2])));
        spots.truncate(SPOTS);
        let mut best: Option<(Solution, f64)> = None;
        let mut consider = |candidate: Vec<[f64; 2]>| -> f64 {
            let Some((solution, b)) = score(model, candidate) else { return f64::NEG_INFINITY };
            if best.as_ref().is_none_or(|(_, top)| b > *top) {
                best = Some((solution, b));
            }
            b
        };
        // Single moves: delete waypoint i, split the step after the first spot in two.
        let mut singles: Vec<(usize, f64)> = Vec::new();
        for i in 1..n {
            if out_of_budget(evaluations) {
                break;
            }
            let mut v = without(w, &[i]);
            let k = spots[0] - usize::from(spots[0] >= i);
            v.insert(k + 1, [(v[k][0] + v[k + 1][0]) / 2.0, (v[k][1] + v[k + 1][1]) / 2.0]);
            evaluations += 1;
            singles.push((i, consider(v)));
        }
        singles.sort_by(|a, b| b.1.total_cmp(&a.1));
        let paired: Vec<usize> = singles.iter().take(PAIRED).map(|&(i, _)| i).collect();
        // Pair moves: delete waypoints i < j, fly a spot's step twice.
        'pairs: for (a, &first) in paired.iter().enumerate() {
            for &second in &paired[a + 1..] {
                let (i, j) = (first.min(second), first.max(second));
                for &spot in &spots {
                    if out_of_budget(evaluations) {
                        break 'pairs;
                    }
                    let mut v = without(w, &[i, j]);
                    let k = (spot - usize::from(spot >= i) - usize::from(spot >= j)).min(v.len() - 2);
                    let step = [v[k], v[k + 1]];
                    v.splice(k + 2..k + 2, step);
                    evaluations += 1;
                    consider(v);
                }
            }
        }
        match best {
            Some((solution, b)) if b > bits * (1.0 + MIN_GAIN) => {
                current = solution;
                bits = b;
                moves += 1;
            }
            _ => break,
        }
    }
    RetimeOutcome { solution: current, moves, evaluations }
}

/// What [`refine`] did.
#[derive(Debug, Clone, PartialEq)]
pub struct Refined {
    /// The refined plan (the start when nothing improved it).
    pub solution: Solution,
    /// Whether it is better than the start.
    pub improved: bool,
    /// Re-timing moves taken.
    pub moves: usize,
    /// BCD outer iterations made.
    pub iterations: u64,
}

/// A climbed plan refined: re-timing moves, then a smooth climb from what they made
/// (SLSQP where N ≤ [`crate::sqp::MAX_SLOTS`], else BCD's with `options`, and only when
/// the moves changed the plan), while the moves pay, at most [`ROUNDS`] times, until
/// `give_up` says so. `start` must be feasible for anything to happen.
pub fn refine(model: &Model, start: &Solution, options: &BcdOptions, give_up: &dyn Fn() -> bool) -> Refined {
    let bits = |s: &Solution| model.fitness_of(s).delivered_bits;
    let small = model.slots() <= crate::sqp::MAX_SLOTS;
    let mut out = Refined { solution: start.clone(), improved: false, moves: 0, iterations: 0 };
    for round in 0..ROUNDS {
        if give_up() {
            break;
        }
        let retimed = retime(model, &out.solution, MAX_EVALUATIONS, give_up);
        let moved = retimed.moves > 0;
        out.moves += retimed.moves;
        out.improved |= moved;
        out.solution = retimed.solution;
        if small && (moved || round == 0) {
            let climbed = crate::sqp_polish(model, &out.solution, crate::sqp::MAX_EVALUATIONS, give_up);
            out.improved |= climbed.improved;
            out.solution = climbed.solution;
        } else if moved && let Ok(Some(o)) = crate::polish_within(model, &out.solution, options, give_up) {
            out.iterations += (o.feasibility_iterations + o.iterations) as u64;
            if o.report.feasible && o.report.delivered_bits > bits(&out.solution) {
                out.solution = o.solution;
            }
        }
        if !moved {
            break;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// SLSQP's answer from BCD's: a local optimum of the smooth methods, with detours
    /// in its zig-zag that re-timing removes.
    #[test]
    fn a_plan_slsqp_cannot_improve_is_improved_by_re_timing() {
        let model = Model::seed_with(&[]).unwrap();
        let bcd = crate::solve(&model, &crate::BcdOptions::default()).unwrap().solution;
        let climbed = crate::sqp_polish(&model, &bcd, crate::sqp::MAX_EVALUATIONS, &|| false).solution;
        let before = model.fitness_of(&climbed);
        let out = retime(&model, &climbed, 100_000, &|| false);
        let after = model.evaluate(&out.solution);
        assert!(model.check_solution(&out.solution).is_ok());
        assert!(after.feasible, "{:?}", after.slack);
        assert!(out.moves > 0, "{out:?}");
        assert!(after.delivered_bits > before.delivered_bits, "{} ≤ {}", after.delivered_mbit, before.delivered_bits);
        assert_eq!(out.solution.waypoints.len(), climbed.waypoints.len());
        assert_eq!(out.solution.waypoints[0], climbed.waypoints[0]);
        assert_eq!(out.solution.waypoints.last(), climbed.waypoints.last());
        // The move's own δ is the exact split of its trajectory.
        assert_eq!(out.solution.delta, model.best_split(&out.solution.waypoints).0);
    }

    #[test]
    fn its_budget_binds_and_an_infeasible_start_is_returned_as_it_is() {
        let model = Model::seed_with(&[]).unwrap();
        let start = crate::solve(&model, &crate::BcdOptions::default()).unwrap().solution;
        let out = retime(&model, &start, 10, &|| false);
        assert!(out.evaluations <= 10, "{}", out.evaluations);
        let stopped = retime(&model, &start, 1_000_000, &|| true);
        assert_eq!((stopped.evaluations, stopped.moves), (0, 0));
        let hot = Model::seed_with(&["power.p_wpt_w=\"20 dBW\""]).unwrap();
        let straight = hot.straight_solution(0.5);
        assert!(!hot.fitness_of(&straight).feasible);
        assert_eq!(retime(&hot, &straight, 1_000, &|| false).solution, straight);
    }
}
