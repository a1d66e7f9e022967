//! The final polish of an islands run: BCD's convex blocks (`skyisles_bcd::polish`,
//! the exact time split and the SCA trajectory step) started from the islands' best,
//! from each island's own best (islands that settled in other basins) and from BCD's
//! own starts (its V and visit path, so the answer is never worse than `--algorithm
//! bcd`'s). The islands find the basin; the convex method climbs to its top. The result
//! is the polished plan only when it is feasible and at least as good, so a polish
//! never makes a run's answer worse.

use std::time::Instant;

use skyisles_bcd::BcdOptions;
use skyisles_model::{Model, Solution};
use skyisles_output::result::PolishSummary;

/// The final polish of a run: [`polish`] of its best, of the islands' own bests
/// (`island_bests`: their genomes; any that does not decode to a valid plan is left
/// out) and of BCD's own starts (its multi-start's, or its V alone when `options` has
/// no multi-start).
pub fn final_polish(
    model: &Model,
    best: Solution,
    island_bests: &[Vec<f64>],
    options: &BcdOptions,
) -> (Solution, PolishSummary) {
    let others: Vec<Solution> =
        island_bests.iter().map(|g| model.decode(g)).filter(|s| model.check_solution(s).is_ok()).collect();
    let bcd_starts = if options.multi_start {
        skyisles_bcd::starts(model, options.start_delta)
    } else {
        vec![skyisles_bcd::v_shape(model, options.start_delta)]
    };
    polish(model, best, &others, &bcd_starts, options)
}

/// The best of `best` and the polishes of `best`, of every other start in `others`
/// (the islands' own bests) and of `bcd_starts` (duplicates are polished once), and
/// what the polish did. Ties keep the earlier start (the islands' first), so the result
/// does not depend on timing.
pub fn polish(
    model: &Model,
    best: Solution,
    others: &[Solution],
    bcd_starts: &[Solution],
    options: &BcdOptions,
) -> (Solution, PolishSummary) {
    let before = model.fitness_of(&best);
    let started = Instant::now();
    let mut summary = PolishSummary {
        islands_mbit: if before.feasible { before.delivered_bits * 1e-6 } else { 0.0 },
        islands_feasible: before.feasible,
        applied: false,
        starts: 0,
        from_bcd_start: false,
        iterations: 0,
        wall_time_s: 0.0,
        note: None,
    };
    let mut starts: Vec<(&Solution, bool)> = vec![(&best, false)];
    let tagged = others.iter().map(|s| (s, false)).chain(bcd_starts.iter().map(|s| (s, true)));
    for (start, bcd) in tagged {
        if !starts.iter().any(|(s, _)| *s == start) {
            starts.push((start, bcd));
        }
    }
    let mut winner: Option<(Solution, f64, bool)> = None;
    let mut notes = Vec::new();
    for (start, bcd) in starts {
        summary.starts += 1;
        match skyisles_bcd::polish(model, start, options) {
            Ok(o) => {
                summary.iterations += (o.feasibility_iterations + o.iterations) as u64;
                let bits = o.report.delivered_bits;
                if !o.report.feasible {
                    notes.push(format!("a polished plan is infeasible ({:.6} Mbit)", o.report.delivered_mbit));
                } else if winner.as_ref().is_none_or(|(_, b, _)| bits > *b) {
                    winner = Some((o.solution, bits, bcd));
                }
            }
            Err(e) => notes.push(e.to_string()),
        }
    }
    let solution = match winner {
        Some((solution, bits, bcd)) if !before.feasible || bits >= before.delivered_bits => {
            summary.applied = true;
            summary.from_bcd_start = bcd;
            solution
        }
        Some((_, bits, _)) => {
            notes.push(format!("the best polished plan ({:.6} Mbit) is not better", bits * 1e-6));
            best
        }
        None => best,
    };
    if !summary.applied {
        summary.note = Some(notes.join("; "));
    }
    summary.wall_time_s = started.elapsed().as_secs_f64();
    (solution, summary)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model(sets: &[&str]) -> Model {
        Model::seed_with(sets).unwrap()
    }

    #[test]
    fn a_feasible_plan_only_gets_better() {
        let m = model(&[]);
        let start = m.straight_solution(0.5);
        let before = m.fitness_of(&start);
        let (after, summary) = polish(&m, start, &[], &[], &BcdOptions::default());
        let after = m.fitness_of(&after);
        assert!(summary.applied && after.feasible, "{summary:?}");
        assert!(
            after.delivered_bits > before.delivered_bits * 1.01,
            "{} → {}",
            before.delivered_bits,
            after.delivered_bits
        );
        assert_eq!(summary.islands_mbit, before.delivered_bits * 1e-6);
    }

    #[test]
    fn an_infeasible_plan_is_made_feasible() {
        // At 30 dBW no straight path is feasible; the polish's feasibility phase fixes it.
        let m = model(&["power.p_wpt_w=\"30 dBW\""]);
        let start = m.straight_solution(0.5);
        assert!(!m.fitness_of(&start).feasible);
        let (after, summary) = polish(&m, start, &[], &[], &BcdOptions::default());
        assert!(m.fitness_of(&after).feasible && summary.applied && !summary.islands_feasible, "{summary:?}");
    }

    #[test]
    fn a_polish_that_cannot_help_keeps_the_plan() {
        // One outer iteration from a plan BCD has already converged on cannot beat it by
        // much, and whatever it returns is never worse.
        let m = model(&[]);
        let options = BcdOptions { multi_start: false, ..BcdOptions::default() };
        let optimum = skyisles_bcd::solve(&m, &options).unwrap().solution;
        let value = m.fitness_of(&optimum).delivered_bits;
        let (after, summary) = polish(&m, optimum.clone(), &[], &[], &BcdOptions { max_iterations: 1, ..options });
        assert!(m.fitness_of(&after).delivered_bits >= value, "{summary:?}");
        if !summary.applied {
            assert_eq!(after, optimum);
            assert!(summary.note.is_some());
        }
    }

    #[test]
    fn every_start_is_polished_once_and_the_best_wins() {
        // The straight path and the V: two basins; the result is at least as good as the
        // better of their single polishes.
        let m = model(&[]);
        let options = BcdOptions::default();
        let straight = m.straight_solution(0.5);
        let v = skyisles_bcd::v_shape(&m, 0.5);
        let single = |s: &Solution| m.fitness_of(&polish(&m, s.clone(), &[], &[], &options).0).delivered_bits;
        let (both, summary) = polish(&m, straight.clone(), &[v.clone(), straight.clone(), v.clone()], &[], &options);
        assert_eq!(summary.starts, 2, "duplicates are polished once: {summary:?}");
        let value = m.fitness_of(&both).delivered_bits;
        assert!(value >= single(&straight).max(single(&v)), "{value}");
    }

    #[test]
    fn with_bcds_starts_the_answer_is_never_below_bcd() {
        // At T = 40 s BCD's multi-start beats a polished straight path; with BCD's starts
        // among the polish's, the answer reaches BCD's and says where it came from.
        let m = model(&["time.flight_s=40"]);
        let options = BcdOptions::default();
        let bcd = skyisles_bcd::solve(&m, &options).unwrap().report.delivered_bits;
        let straight = m.straight_solution(0.5);
        let alone = m.fitness_of(&polish(&m, straight.clone(), &[], &[], &options).0).delivered_bits;
        let starts = skyisles_bcd::starts(&m, options.start_delta);
        let (with, summary) = polish(&m, straight, &[], &starts, &options);
        let with = m.fitness_of(&with).delivered_bits;
        assert!(with >= bcd && with >= alone, "{with} vs BCD {bcd}, straight alone {alone}");
        assert_eq!(summary.starts as usize, 1 + starts.len());
        assert_eq!(summary.from_bcd_start, alone < with, "{summary:?}");
    }
}
