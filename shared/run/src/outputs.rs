//! The output folder of `skyisles run` (format: [`skyisles_output::dir`]): the rows
//! merged from the islands' record files, the final writes, and the summary printed at
//! the end.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use serde::Serialize;
use skyisles_output::dir::{Outputs, SOLUTION};
use skyisles_output::records::HistoryRow;
use skyisles_output::{
    HistoryRecord, IslandSummary, MigrationRecord, OutputDir, RunResult, WriteFailure, read_history, read_records,
};
use skyisles_worker::WorkerPlan;

use crate::config::{RunConfig, RunMethod};

/// What a run produced, for printing.
#[derive(Debug, Clone)]
pub struct Summary {
    /// The result as written.
    pub result: RunResult,
    /// The output directory.
    pub out: PathBuf,
    /// Islands lost (dead and not brought back).
    pub lost: Vec<u32>,
    /// Every island was lost: the run failed (exit code 1), though its files hold the
    /// best the islands reported.
    pub all_lost: bool,
    /// The outputs that could not be written, if any.
    pub failure: Option<WriteFailure>,
}

/// The machine-readable summary (`--json`).
#[derive(Debug, Serialize)]
struct JsonSummary<'a> {
    out: &'a Path,
    method: &'a str,
    seed: u64,
    delivered_mbit: f64,
    feasible: bool,
    stop_reason: &'a str,
    generations: u64,
    evaluations: u64,
    wall_time_s: f64,
    interrupted: bool,
    lost_islands: &'a [u32],
    islands: &'a [IslandSummary],
}

impl Summary {
    /// Prints the summary on stdout (`--json`: as JSON; `--quiet`: the directory only).
    /// A stdout that cannot be written to is an error (the files are written already).
    pub fn print(&self, config: &RunConfig) -> std::io::Result<()> {
        use std::fmt::Write;
        let r = &self.result;
        let mut text = String::new();
        if config.json {
            let json = JsonSummary {
                out: &self.out,
                method: &r.method,
                seed: r.seed,
                delivered_mbit: r.delivered_mbit,
                feasible: r.feasible,
                stop_reason: &r.stop_reason,
                generations: r.generations,
                evaluations: r.evaluations,
                wall_time_s: r.wall_time_s,
                interrupted: r.interrupted,
                lost_islands: &self.lost,
                islands: &r.islands,
            };
            let _ = writeln!(text, "{}", serde_json::to_string_pretty(&json).unwrap_or_default());
        } else if config.quiet {
            let _ = writeln!(text, "{}", self.out.display());
        } else {
            let _ = if r.feasible {
                writeln!(text, "best: {:.6} Mbit (feasible), seed {}", r.delivered_mbit, r.seed)
            } else {
                // An infeasible plan counts as 0 Mbit; say what it would deliver and by how much it fails.
                writeln!(
                    text,
                    "best: INFEASIBLE (violation {:.3e}; it would deliver {:.6} Mbit), seed {}",
                    r.report.violation, r.report.delivered_mbit, r.seed
                )
            };
            // What a "generation" and an "evaluation" are for each method.
            let (steps, work) = match config.method {
                RunMethod::Islands => ("generations", "evaluations"),
                RunMethod::Bcd | RunMethod::BcdTran => ("iterations", "convex solves"),
                RunMethod::Multistart => ("starts", "convex solves"),
            };
            let _ = writeln!(
                text,
                "stop: {}{} after {} {steps}, {} {work}, {:.2} s",
                r.stop_reason,
                if r.interrupted { " (interrupted)" } else { "" },
                r.generations,
                r.evaluations,
                r.wall_time_s
            );
            if let Some(p) = &r.polish {
                let islands =
                    if p.islands_feasible { format!("{:.6} Mbit", p.islands_mbit) } else { "infeasible".into() };
                let refined = match (p.refined, p.retimed) {
                    (false, _) => String::new(),
                    (true, 0) => ", refined".to_string(),
                    (true, 1) => ", refined with 1 re-timing move".to_string(),
                    (true, m) => format!(", refined with {m} re-timing moves"),
                };
                let _ = match (&p.note, p.applied) {
                    (_, true) => writeln!(
                        text,
                        "polish: islands' best {islands} → {:.6} Mbit ({} plan{} polished{}, {:.2} s{})",
                        r.delivered_mbit,
                        p.starts,
                        if p.starts == 1 { "" } else { "s" },
                        refined,
                        p.wall_time_s,
                        if p.from_bcd_start { "; from one of BCD's own starts" } else { "" }
                    ),
                    (Some(note), false) => writeln!(text, "polish: not applied ({note}); islands' best {islands}"),
                    (None, false) => writeln!(text, "polish: not applied; islands' best {islands}"),
                };
            }
            if !self.lost.is_empty() {
                let _ = writeln!(text, "lost islands: {:?}", self.lost);
            }
            let _ = writeln!(text, "results: {}", self.out.display());
        }
        crate::console::to_stdout(&text)
    }

    /// Says on stderr which outputs could not be written (and, when solution.json is
    /// one of them, prints the best solution there, so that it is not lost).
    pub fn report_failure(&self) {
        let Some(failure) = &self.failure else { return };
        crate::console::to_stderr(&format!("error: {failure}\n"));
        if failure.lost(SOLUTION) {
            let file = skyisles_model::SolutionFile::new(&self.result.solution, &self.result.scenario);
            let json = serde_json::to_string(&file).unwrap_or_default();
            crate::console::to_stderr(&format!("the best solution, which {SOLUTION} should hold: {json}\n"));
        }
    }

    /// 1 when outputs could not be written or every island was lost, 130 for an
    /// interrupted run, else 0.
    pub fn exit_code(&self) -> ExitCode {
        if self.failure.is_some() || self.all_lost {
            ExitCode::from(1)
        } else if self.result.interrupted {
            ExitCode::from(130)
        } else {
            ExitCode::SUCCESS
        }
    }
}

/// Merges the islands' history files: every island's generations up to
/// `up_to_generation` (all when `None`), island by island.
pub fn history_rows(plan: &WorkerPlan, up_to_generation: Option<u64>) -> anyhow::Result<Vec<HistoryRecord>> {
    let mut rows = Vec::new();
    for island in 0..plan.island_count() {
        for r in read_history(&plan.history_path(island))? {
            if up_to_generation.is_some_and(|g| r.generation > g) {
                continue;
            }
            rows.push(r);
        }
    }
    Ok(rows)
}

/// Merges the islands' migration files in time order (batches sent at generations up
/// to `up_to_generation` only, when given).
pub fn migration_rows(plan: &WorkerPlan, up_to_generation: Option<u64>) -> anyhow::Result<Vec<MigrationRecord>> {
    let mut rows = Vec::new();
    for island in 0..plan.island_count() {
        for r in read_records::<MigrationRecord>(&plan.migrations_path(island))? {
            if up_to_generation.is_some_and(|g| r.generation > g) {
                continue;
            }
            rows.push(r);
        }
    }
    rows.sort_by(|a, b| a.time_s.total_cmp(&b.time_s).then(a.to.cmp(&b.to)));
    Ok(rows)
}

/// The islands' records as `history.csv` rows.
pub fn rows(records: &[HistoryRecord], algorithm_of: impl Fn(u32) -> String) -> Vec<HistoryRow> {
    records.iter().map(|r| HistoryRow::new(r, &algorithm_of(r.island))).collect()
}

/// Writes every file of the output folder (solution and result first) and returns
/// what could not be written. Rows that could not be gathered (`Err`) are reported as
/// their file not written; the best solution is never held back by them.
pub fn write(
    out: &OutputDir,
    result: &RunResult,
    history: anyhow::Result<Vec<HistoryRow>>,
    migrations: Option<anyhow::Result<Vec<MigrationRecord>>>,
) -> Option<WriteFailure> {
    let history = history.map_err(|e| format!("{e:#}"));
    let migrations = migrations.map(|m| m.map_err(|e| format!("{e:#}")));
    let outputs = Outputs {
        result,
        history: history.as_ref().map(Vec::as_slice).map_err(Clone::clone),
        migrations: migrations.as_ref().map(|m| m.as_ref().map(Vec::as_slice).map_err(Clone::clone)),
    };
    out.write(outputs).err()
}
