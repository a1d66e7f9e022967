//! `result.json`: what a run found and how, the same for every method (island runs,
//! single algorithms, BCD), so that `skyisles evaluate`, `skyisles plot` and the
//! experiment tables read every run the same way.

use serde::{Deserialize, Serialize};

use skyisles_model::{Model, Report, Scenario, Simd, Solution};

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
    /// Wall time of the run [s].
    pub wall_time_s: f64,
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
            scenario: *model.scenario(),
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
            islands: Vec::new(),
            interrupted: false,
            polish: None,
            kernel: Some(model.simd()),
        }
    }
}
