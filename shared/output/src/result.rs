//! `result.json`: what a run found and how, the same for every method (island runs,
//! single algorithms, BCD), so that `skyisles evaluate`, `skyisles plot` and the
//! experiment tables read every run the same way.

use serde::{Deserialize, Serialize};

use skyisles_model::{Model, Report, Scenario, Simd, Solution};

use crate::records::HistoryRow;

/// What `result.json` holds.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RunResult {
    /// The program's version.
    pub version: String,
    /// `islands`, `bcd`, or a single algorithm's name.
    pub method: String,
    /// Where the scenario came from (preset, file, overrides).
    pub scenario_source: String,
    /// The scenario, complete.
    pub scenario: Scenario,
    /// The run's configuration, as the method defines it.
    pub run_config: serde_json::Value,
    /// The run seed.
    pub seed: u64,
    /// The best solution found.
    pub solution: Solution,
    /// Its exact evaluation.
    pub report: Report,
    /// Σ D_d of the best solution [Mbit] (the report's, repeated for tables).
    pub delivered_mbit: f64,
    /// Whether the best solution is feasible.
    pub feasible: bool,
    /// Why the run stopped, in words.
    pub stop_reason: String,
    /// Generations (or outer iterations for BCD) until the stop.
    pub generations: u64,
    /// The generation at which the final best was first reached.
    pub generations_to_best: u64,
    /// Objective evaluations made (or convex solves for BCD).
    pub evaluations: u64,
    /// Wall time of the run [s], from its start to its answer (the polish included).
    pub wall_time_s: f64,
    /// Seconds from the run's start until its best first reached the final value (by
    /// `history.csv`'s rows; none for an infeasible answer). Absent in older results.
    #[serde(default)]
    pub time_to_best_s: Option<f64>,
    /// Seconds until the run's best first reached 99 %, 99.9 % and 99.99 % of the
    /// final value (by `history.csv`'s rows).
    #[serde(default)]
    pub time_to_s: TimeTo,
    /// Per-island summaries (empty for BCD).
    pub islands: Vec<IslandSummary>,
    /// Whether the run was interrupted (Ctrl-C / SIGTERM).
    pub interrupted: bool,
    /// The local polish of the islands' best (islands runs; absent for BCD and older
    /// results).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub polish: Option<PolishSummary>,
    /// The build of the evaluation kernel that evaluated the result (`avx512`, `avx2`,
    /// `portable`; docs/model.md §4.10): runs are bit-reproducible on the same build.
    /// Absent in older results.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kernel: Option<Simd>,
}

/// When a run's best first reached a share of its final value [s since the start];
/// none when it never did (an infeasible answer).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct TimeTo {
    /// 99 % of the final value.
    #[serde(rename = "99%")]
    pub p99: Option<f64>,
    /// 99.9 %.
    #[serde(rename = "99.9%")]
    pub p99_9: Option<f64>,
    /// 99.99 %.
    #[serde(rename = "99.99%")]
    pub p99_99: Option<f64>,
}

/// Relative tolerance under which a row's value counts as the final one (the rows hold
/// an algorithm's own evaluation of its best, the result the exact evaluation of the
/// decoded plan).
const SAME_VALUE: f64 = 1e-9;

/// The first time at which one of `points` (feasible values: seconds, Mbit) reaches
/// `goal`.
fn first_reaching(points: &[(f64, f64)], goal: f64) -> Option<f64> {
    points.iter().filter(|(_, mbit)| *mbit >= goal).map(|(t, _)| *t).min_by(f64::total_cmp)
}

/// What the final polish (BCD from the islands' best) did.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PolishSummary {
    /// Σ D_d of the islands' best before the polish [Mbit] (0 when infeasible).
    pub islands_mbit: f64,
    /// Whether the islands' best was feasible.
    pub islands_feasible: bool,
    /// Whether the polished solution replaced it (feasible, and better or newly
    /// feasible); otherwise the result is the islands' best.
    pub applied: bool,
    /// Plans polished: the global best, each island's own best and BCD's own starts,
    /// once each.
    #[serde(default)]
    pub starts: u64,
    /// Whether the result came from one of BCD's own starts (its V, its visit path)
    /// rather than from a plan of the islands.
    #[serde(default)]
    pub from_bcd_start: bool,
    /// Outer BCD iterations of the polish (all starts).
    pub iterations: u64,
    /// Whether the refinement improved the best polished plan further: re-timing moves
    /// (`skyisles_bcd::retime`), then SLSQP on the exact split's reduced problem (small
    /// N, `skyisles_bcd::sqp`) or BCD's climb again.
    #[serde(default)]
    pub refined: bool,
    /// Re-timing moves the refinement took.
    #[serde(default)]
    pub retimed: u64,
    /// Wall time of the polish [s].
    pub wall_time_s: f64,
    /// Why it was not applied, when it was not.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub note: Option<String>,
}

/// The end state of one island.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct IslandSummary {
    /// Island id.
    pub id: u32,
    /// `ga`, `ipso` or `pso`.
    pub algorithm: String,
    /// Generations completed.
    pub generations: u64,
    /// Evaluations made.
    pub evaluations: u64,
    /// Σ D_d of the island's best [Mbit].
    pub best_mbit: f64,
    /// Whether its best is feasible.
    pub best_feasible: bool,
    /// Migrants accepted.
    pub migrants_in: u64,
    /// Migrants sent.
    pub migrants_out: u64,
    /// Migrants rejected as malformed.
    pub migrants_rejected: u64,
    /// `finished`, `died`, `respawned` …
    pub status: String,
    /// Second workers for the island that were refused while one ran (one island, one
    /// process), whoever started them.
    #[serde(default)]
    pub duplicate_workers_refused: u64,
}

/// How a run went, as [`RunResult::evaluated`] records it.
#[derive(Debug, Clone)]
pub struct RunFacts<'a> {
    /// `islands`, `bcd`, or a single algorithm's name.
    pub method: &'a str,
    /// Where the scenario came from.
    pub scenario_source: String,
    /// The run's configuration.
    pub run_config: serde_json::Value,
    /// The run seed.
    pub seed: u64,
    /// Why it stopped, in words.
    pub stop_reason: String,
    /// Generations (outer iterations) until the stop.
    pub generations: u64,
    /// The generation at which the final best was first reached.
    pub generations_to_best: u64,
    /// Evaluations (convex solves) made.
    pub evaluations: u64,
    /// Wall time \[s\].
    pub wall_time_s: f64,
}

impl RunResult {
    /// A result whose report, totals and feasibility come from the exact evaluation of
    /// `solution` (never from what an algorithm believed about it). The version is the
    /// workspace's, which every skyisles crate shares.
    pub fn evaluated(model: &Model, solution: Solution, facts: RunFacts<'_>) -> Self {
        let report = model.evaluate(&solution);
        RunResult {
            version: env!("CARGO_PKG_VERSION").to_string(),
            method: facts.method.to_string(),
            scenario_source: facts.scenario_source,
            scenario: model.scenario().clone(),
            run_config: facts.run_config,
            seed: facts.seed,
            delivered_mbit: report.delivered_mbit,
            feasible: report.feasible,
            solution,
            report,
            stop_reason: facts.stop_reason,
            generations: facts.generations,
            generations_to_best: facts.generations_to_best,
            evaluations: facts.evaluations,
            wall_time_s: facts.wall_time_s,
            time_to_best_s: None,
            time_to_s: TimeTo::default(),
            islands: Vec::new(),
            interrupted: false,
            polish: None,
            kernel: Some(model.simd()),
        }
    }

    /// Sets the times to the best and to its shares from the run's `history.csv` rows.
    /// A feasible answer that no row reaches (a row lost) was known at the end, at
    /// `wall_time_s`.
    pub fn time_from(&mut self, rows: &[HistoryRow]) {
        let points: Vec<(f64, f64)> =
            rows.iter().filter(|r| r.best_feasible).map(|r| (r.time_s, r.best_mbit)).collect();
        self.time_from_points(&points);
    }

    /// [`RunResult::time_from`] over the feasible bests of a run's progress (seconds
    /// since its start, Mbit), in any order.
    pub fn time_from_points(&mut self, points: &[(f64, f64)]) {
        if !self.feasible {
            (self.time_to_best_s, self.time_to_s) = (None, TimeTo::default());
            return;
        }
        let at = |share: f64| {
            let goal = self.delivered_mbit * share * (1.0 - SAME_VALUE);
            Some(first_reaching(points, goal).unwrap_or(self.wall_time_s))
        };
        self.time_to_best_s = at(1.0);
        self.time_to_s = TimeTo { p99: at(0.99), p99_9: at(0.999), p99_99: at(0.9999) };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(time_s: f64, best_mbit: f64, best_feasible: bool) -> HistoryRow {
        HistoryRow {
            island: Some(0),
            algorithm: "ga".into(),
            generation: 0,
            time_s,
            best_mbit,
            best_feasible,
            mean_fitness: f64::NAN,
            feasible_fraction: 1.0,
            evaluations: 0,
        }
    }

    #[test]
    fn times_to_the_best_follow_the_rows_in_time_order() {
        let model = Model::seed_with(&[]).unwrap();
        let solution = model.straight_solution(0.5);
        let facts = RunFacts {
            method: "islands",
            scenario_source: "preset seed".into(),
            run_config: serde_json::Value::Null,
            seed: 1,
            stop_reason: String::new(),
            generations: 0,
            generations_to_best: 0,
            evaluations: 0,
            wall_time_s: 9.0,
        };
        let mut result = RunResult::evaluated(&model, solution, facts);
        assert!(result.feasible);
        let v = result.delivered_mbit;
        // Out of order on purpose (islands' rows are merged island by island); an
        // infeasible row never counts, whatever its value.
        let rows = [
            row(3.0, v, true),
            row(1.0, v * 0.995, true),
            row(0.5, v * 2.0, false),
            row(2.0, v * 0.9995, true),
            row(4.0, v, true),
        ];
        result.time_from(&rows);
        assert_eq!(result.time_to_best_s, Some(3.0));
        assert_eq!(result.time_to_s, TimeTo { p99: Some(1.0), p99_9: Some(2.0), p99_99: Some(3.0) });
        // A best no row holds was known at the end.
        result.time_from(&rows[1..3]);
        assert_eq!(result.time_to_best_s, Some(9.0));
        assert_eq!(result.time_to_s.p99, Some(1.0));
        let json = serde_json::to_value(&result).unwrap();
        assert_eq!(json["time_to_s"]["99%"], 1.0);
        assert_eq!(json["time_to_s"]["99.99%"], 9.0);
        result.feasible = false;
        result.time_from(&rows);
        assert_eq!((result.time_to_best_s, result.time_to_s), (None, TimeTo::default()));
    }
}
