//! The final polish of an islands run: BCD's convex blocks (`skyisles_bcd::polish`,
//! the exact time split and the SCA trajectory step) started from the islands' best,
//! from each island's own best (islands that settled in other basins) and from BCD's
//! own starts (its V and visit path, so the answer is never worse than `--algorithm
//! bcd`'s). The islands find the basin; the convex method climbs to its top; the
//! refinement (`skyisles_bcd::refine`: re-timing moves, which shift waypoints by a slot
//! where no gradient step goes, and SLSQP on the exact split's reduced problem at small
//! N) goes on from the best polished plan where BCD's SCA steps stall. The result
//! is the polished plan only when it is feasible and at least as good, so a polish
//! never makes a run's answer worse. A polish with a deadline (the run's time limit)
//! stops there and keeps what it reached.

use std::time::Instant;

use skyisles_bcd::BcdOptions;
use skyisles_model::{Model, Solution};
use skyisles_output::records::HistoryRow;
use skyisles_output::result::PolishSummary;

/// What a polish produced.
#[derive(Debug, Clone)]
pub struct Polished {
    /// The run's answer: the polished plan, or the islands' best when no polished plan
    /// is feasible and at least as good.
    pub solution: Solution,
    /// What the polish did.
    pub summary: PolishSummary,
    /// The best so far after each plan polished.
    pub steps: Vec<PolishStep>,
}

/// The polish's best after one more plan polished.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PolishStep {
    /// Seconds since the polish started.
    pub time_s: f64,
    /// Σ D_d of the best so far, the islands' best included [Mbit] (0 while infeasible).
    pub best_mbit: f64,
    /// Whether the best so far is feasible.
    pub feasible: bool,
    /// Outer iterations so far.
    pub iterations: u64,
}

impl Polished {
    /// The steps as `history.csv` rows, the polish having started `offset_s` seconds
    /// after the run.
    pub fn rows(&self, offset_s: f64) -> Vec<HistoryRow> {
        self.steps
            .iter()
            .enumerate()
            .map(|(k, step)| HistoryRow {
                island: None,
                algorithm: "polish".to_string(),
                generation: k as u64 + 1,
                time_s: offset_s + step.time_s,
                best_mbit: step.best_mbit,
                best_feasible: step.feasible,
                mean_fitness: f64::NAN,
                feasible_fraction: f64::NAN,
                evaluations: step.iterations,
            })
            .collect()
    }
}

/// The final polish of a run: [`polish`] of its best, of the islands' own bests
/// (`island_bests`: their genomes; any that does not decode to a valid plan is left
/// out) and, unless a memetic island climbed them already (`bcd_starts_climbed`), of
/// BCD's own starts (its multi-start's, or its V alone when `options` has no
/// multi-start), until `deadline` if there is one. When the islands found nothing
/// feasible, only their best is polished (each feasibility phase costs as much as
/// BCD's giving up).
pub fn final_polish(
    model: &Model,
    best: Solution,
    island_bests: &[Vec<f64>],
    options: &BcdOptions,
    bcd_starts_climbed: bool,
    deadline: Option<Instant>,
) -> Polished {
    let feasible = model.fitness_of(&best).feasible;
    let others: Vec<Solution> = island_bests
        .iter()
        .filter(|_| feasible)
        .map(|g| model.decode(g))
        .filter(|s| model.check_solution(s).is_ok())
        .collect();
    let bcd_starts = if bcd_starts_climbed { Vec::new() } else { skyisles_bcd::own_starts(model, options) };
    polish(model, best, &others, &bcd_starts, options, deadline)
}

/// The best of `best` and the polishes of `best`, of every other start in `others`
/// (the islands' own bests) and of `bcd_starts` (duplicates are polished once), and
/// what the polish did. Ties keep the earlier start (the islands' first), so the result
/// does not depend on timing. At `deadline` the climb under way stops where it is and no
/// other start begins.
pub fn polish(
    model: &Model,
    best: Solution,
    others: &[Solution],
    bcd_starts: &[Solution],
    options: &BcdOptions,
    deadline: Option<Instant>,
) -> Polished {
    let before = model.fitness_of(&best);
    let started = Instant::now();
    let past_deadline = || deadline.is_some_and(|d| Instant::now() >= d);
    let mut summary = PolishSummary {
        islands_mbit: if before.feasible { before.delivered_bits * 1e-6 } else { 0.0 },
        islands_feasible: before.feasible,
        applied: false,
        starts: 0,
        from_bcd_start: false,
        iterations: 0,
        refined: false,
        retimed: 0,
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
    let islands_bits = before.feasible.then_some(before.delivered_bits);
    let mut winner: Option<(Solution, f64, bool)> = None;
    let mut notes = Vec::new();
    let mut steps = Vec::new();
    for (start, bcd) in starts {
        if past_deadline() {
            notes.push("the time limit ended it".to_string());
            break;
        }
        summary.starts += 1;
        match skyisles_bcd::polish_within(model, start, options, &past_deadline) {
            Ok(Some(o)) => {
                summary.iterations += (o.feasibility_iterations + o.iterations) as u64;
                let bits = o.report.delivered_bits;
                if !o.report.feasible {
                    notes.push(format!("a polished plan is infeasible ({:.6} Mbit)", o.report.delivered_mbit));
                } else if winner.as_ref().is_none_or(|(_, b, _)| bits > *b) {
                    winner = Some((o.solution, bits, bcd));
                }
            }
            Ok(None) => notes.push("the time limit ended it before a feasible point".to_string()),
            Err(e) => notes.push(e.to_string()),
        }
        let best_bits = winner.as_ref().map(|(_, b, _)| *b).into_iter().chain(islands_bits).reduce(f64::max);
        steps.push(PolishStep {
            time_s: started.elapsed().as_secs_f64(),
            best_mbit: best_bits.map_or(0.0, |b| b * 1e-6),
            feasible: best_bits.is_some(),
            iterations: summary.iterations,
        });
    }
    // The best so far, the islands' included, refined (`skyisles_bcd::refine`).
    let refine = match &winner {
        Some((s, bits, bcd)) if islands_bits.is_none_or(|b| *bits >= b) => Some((s.clone(), *bcd)),
        _ => islands_bits.map(|_| (best.clone(), false)),
    };
    if let Some((start, bcd)) = refine.filter(|_| !past_deadline()) {
        let refined = skyisles_bcd::refine(model, &start, options, &past_deadline);
        summary.iterations += refined.iterations;
        summary.retimed = refined.moves as u64;
        if refined.improved {
            summary.refined = true;
            let bits = model.fitness_of(&refined.solution).delivered_bits;
            winner = Some((refined.solution, bits, bcd));
            steps.push(PolishStep {
                time_s: started.elapsed().as_secs_f64(),
                best_mbit: bits * 1e-6,
                feasible: true,
                iterations: summary.iterations,
            });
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
    Polished { solution, summary, steps }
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
        let Polished { solution: after, summary, .. } = polish(&m, start, &[], &[], &BcdOptions::default(), None);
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
        let Polished { solution: after, summary, .. } = polish(&m, start, &[], &[], &BcdOptions::default(), None);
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
        let Polished { solution: after, summary, .. } =
            polish(&m, optimum.clone(), &[], &[], &BcdOptions { max_iterations: 1, ..options }, None);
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
        let single =
            |s: &Solution| m.fitness_of(&polish(&m, s.clone(), &[], &[], &options, None).solution).delivered_bits;
        let Polished { solution: both, summary, steps } =
            polish(&m, straight.clone(), &[v.clone(), straight.clone(), v.clone()], &[], &options, None);
        assert_eq!(steps.len(), 2 + usize::from(summary.refined), "one step a start, one for the refinement");
        assert!(steps[0].time_s <= steps[1].time_s && steps[0].best_mbit <= steps[1].best_mbit, "{steps:?}");
        assert_eq!(summary.starts, 2, "duplicates are polished once: {summary:?}");
        // (Each refinement ends on the same optimum up to its convergence tolerance.)
        let value = m.fitness_of(&both).delivered_bits;
        let better = single(&straight).max(single(&v));
        assert!(value >= better * (1.0 - 1e-9), "{value} vs {better}");
    }

    #[test]
    fn with_bcds_starts_the_answer_is_never_below_bcd() {
        // At T = 40 s BCD's multi-start beats a polished straight path; with BCD's starts
        // among the polish's, the answer reaches BCD's and says where it came from.
        let m = model(&["time.flight_s=40"]);
        let options = BcdOptions::default();
        let bcd = skyisles_bcd::solve(&m, &options).unwrap().report.delivered_bits;
        let straight = m.straight_solution(0.5);
        let alone = m.fitness_of(&polish(&m, straight.clone(), &[], &[], &options, None).solution).delivered_bits;
        let starts = skyisles_bcd::starts(&m, options.start_delta);
        let Polished { solution: with, summary, .. } = polish(&m, straight, &[], &starts, &options, None);
        let with = m.fitness_of(&with).delivered_bits;
        assert!(with >= bcd && with >= alone, "{with} vs BCD {bcd}, straight alone {alone}");
        assert_eq!(summary.starts as usize, 1 + starts.len());
        assert_eq!(summary.from_bcd_start, alone < with, "{summary:?}");
    }

    #[test]
    fn bcds_starts_are_polished_unless_a_memetic_island_climbed_them() {
        let m = model(&[]);
        let options = BcdOptions::default();
        let start = m.straight_solution(0.5);
        let count = |climbed| final_polish(&m, start.clone(), &[], &options, climbed, None).summary.starts;
        assert_eq!(count(false) as usize, 1 + skyisles_bcd::own_starts(&m, &options).len());
        assert_eq!(count(true), 1, "the islands' best alone");
    }

    #[test]
    fn a_polish_past_its_deadline_keeps_the_islands_plan() {
        let m = model(&[]);
        let start = m.straight_solution(0.5);
        let v = skyisles_bcd::v_shape(&m, 0.5);
        let Polished { solution, summary, steps } =
            polish(&m, start.clone(), &[], &[v], &BcdOptions::default(), Some(Instant::now()));
        assert_eq!(solution, start);
        assert!(steps.is_empty() && summary.starts == 0 && !summary.applied, "{summary:?}");
        assert!(summary.note.as_deref().is_some_and(|n| n.contains("time limit")), "{summary:?}");
    }
}
