//! The output directory of a run, the same for every method (island runs, single
//! algorithms, BCD), so that `skyisles evaluate`, `skyisles plot` and the experiment
//! tables read every run the same way:
//!
//! - `result.json`: [`RunResult`];
//! - `solution.json`: the best solution in the solution format of docs/model.md §11;
//! - `history.csv`: one row per island and generation (BCD: per outer iteration);
//! - `migrations.csv`: one row per migrant batch delivered (island runs only).
//!
//! Every file is written atomically (temporary file, then rename).

use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

use skyisles_model::{Model, Report, Scenario, Solution};

use crate::output::{write_atomic, write_json};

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
}

/// One row of `history.csv`: the record a worker writes for each generation of its
/// island (for BCD, one per outer iteration).
pub use skyisles_worker::records::HistoryRecord as HistoryRow;
/// One row of `migrations.csv`: the record a receiving worker writes for each batch.
pub use skyisles_worker::records::MigrationRecord as MigrationRow;

/// `history.csv`'s header line.
pub const HISTORY_HEADER: &str =
    "island,algorithm,generation,best_mbit,best_feasible,mean_fitness,feasible_fraction,evaluations";
/// `migrations.csv`'s header line.
pub const MIGRATIONS_HEADER: &str = "time_s,from,to,generation,objective,accepted";

/// The files of one output directory.
#[derive(Debug, Clone)]
pub struct OutputDir {
    dir: PathBuf,
}

impl OutputDir {
    /// Creates the directory (and its parents) if needed.
    pub fn create(dir: &Path) -> anyhow::Result<Self> {
        std::fs::create_dir_all(dir)
            .map_err(|e| anyhow::anyhow!("cannot create output directory {}: {e}", dir.display()))?;
        Ok(OutputDir { dir: dir.to_path_buf() })
    }

    /// Writes `result.json` and `solution.json`.
    pub fn write_result(&self, result: &RunResult) -> anyhow::Result<()> {
        write_json(&self.dir.join("solution.json"), &result.solution)?;
        write_json(&self.dir.join("result.json"), result)
    }

    /// Writes `history.csv`; `algorithm_of(island)` names each island's algorithm.
    pub fn write_history(&self, rows: &[HistoryRow], algorithm_of: impl Fn(u32) -> String) -> anyhow::Result<()> {
        let mut text = String::with_capacity(64 * (rows.len() + 1));
        text.push_str(HISTORY_HEADER);
        text.push('\n');
        for r in rows {
            text.push_str(&format!(
                "{},{},{},{},{},{},{},{}\n",
                r.island,
                algorithm_of(r.island),
                r.generation,
                r.best_mbit,
                r.best_feasible,
                r.mean_fitness,
                r.feasible_fraction,
                r.evaluations
            ));
        }
        write_atomic(&self.dir.join("history.csv"), text.as_bytes())
    }

    /// Writes `migrations.csv`.
    pub fn write_migrations(&self, rows: &[MigrationRow]) -> anyhow::Result<()> {
        let mut text = String::with_capacity(48 * (rows.len() + 1));
        text.push_str(MIGRATIONS_HEADER);
        text.push('\n');
        for r in rows {
            text.push_str(&format!(
                "{:.6},{},{},{},{},{}\n",
                r.time_s, r.from, r.to, r.generation, r.objective, r.accepted
            ));
        }
        write_atomic(&self.dir.join("migrations.csv"), text.as_bytes())
    }

    /// Reads `result.json` back.
    pub fn read_result(dir: &Path) -> anyhow::Result<RunResult> {
        let path = dir.join("result.json");
        let text =
            std::fs::read_to_string(&path).map_err(|e| anyhow::anyhow!("cannot read {}: {e}", path.display()))?;
        serde_json::from_str(&text).map_err(|e| anyhow::anyhow!("{}: not a skyisles result: {e}", path.display()))
    }
}

impl RunResult {
    /// A result whose report, totals and feasibility come from the exact evaluation of
    /// `solution` (never from what an algorithm believed about it).
    #[allow(clippy::too_many_arguments)]
    pub fn evaluated(
        model: &Model,
        method: &str,
        scenario_source: String,
        run_config: serde_json::Value,
        seed: u64,
        solution: Solution,
        stop_reason: String,
        generations: u64,
        generations_to_best: u64,
        evaluations: u64,
        wall_time_s: f64,
    ) -> Self {
        let report = model.evaluate(&solution);
        RunResult {
            version: env!("CARGO_PKG_VERSION").to_string(),
            method: method.to_string(),
            scenario_source,
            scenario: *model.scenario(),
            run_config,
            seed,
            delivered_mbit: report.delivered_mbit,
            feasible: report.feasible,
            solution,
            report,
            stop_reason,
            generations,
            generations_to_best,
            evaluations,
            wall_time_s,
            islands: Vec::new(),
            interrupted: false,
        }
    }
}
