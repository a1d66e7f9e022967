//! What other front ends reach (the Python package): a run's settings checked by the
//! same code as `skyisles run`'s, with the same messages; its islands in this process (the
//! archipelago of threads, with the run's final polish); and BCD. Each gives the
//! [`RunResult`] that `skyisles run` writes to `result.json`.

use std::sync::Arc;

use anyhow::Context;
use skyisles_evolve::{ArchipelagoConfig, Glimpse, Score, StopReason, UavProblem, Watch, evolve_watched};
use skyisles_model::Model;
use skyisles_output::records::HistoryRow;
use skyisles_output::{IslandSummary, RunFacts, RunResult};

pub use crate::config::{RunConfig, RunMethod, Runtime};
pub use crate::input::InputError;
use crate::input::input_error;
pub use crate::process::die_with_parent;
pub use crate::settings::RunSettings;

/// How the Python package's runs differ from `skyisles run`'s defaults
/// ([`RunSettings::default`]), stated here alone: `sync`, so that a seed gives the same
/// result bit for bit (the same as `skyisles run --sync` with that seed), and the
/// islands as threads of the caller's process (`runtime`).
pub fn python_defaults() -> RunSettings {
    RunSettings { sync: true, runtime: Runtime::Threads, ..RunSettings::default() }
}

/// Python's settings: a run settings file (`config`, TOML) over [`python_defaults`],
/// then `patch`, a JSON object of settings keys (its keyword arguments). Errors are
/// [`InputError`]s naming the key.
pub fn settings(config: Option<&std::path::Path>, patch: &str) -> anyhow::Result<RunSettings> {
    let patch: serde_json::Value =
        serde_json::from_str(patch).map_err(|e| input_error(format!("settings: not a table of settings: {e}")))?;
    let mut base = python_defaults();
    if let Some(path) = config {
        // The method first, so that a file's [bcd] applies over bcd-tran's options.
        if let Some(method) = patch.get("method").and_then(|m| m.as_str()).and_then(|m| m.parse().ok()) {
            base.method = method;
        }
        base = base.with_toml(&read_input(path)?).map_err(|e| input_error(format!("{}: {e}", path.display())))?;
    }
    base.patched(patch).map_err(crate::launch::settings_error)
}

/// The settings checked as `skyisles run` checks them (the same check, the same
/// messages); `genome_len` is the scenario's genome length (it bounds the population).
/// Errors are [`InputError`]s.
pub fn run_config(settings: &RunSettings, genome_len: usize) -> anyhow::Result<RunConfig> {
    crate::launch::checked(settings, genome_len)
}

/// One point of a run's progress.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProgressPoint {
    /// Generations (BCD: outer iterations).
    pub generation: u64,
    /// Seconds since the run started.
    pub time_s: f64,
    /// Σ D_d of the best so far [Mbit] (0 while infeasible).
    pub best_mbit: f64,
    /// Whether the best so far is feasible.
    pub feasible: bool,
    /// Evaluations (BCD: convex solves) so far.
    pub evaluations: u64,
}

impl ProgressPoint {
    /// The archipelago's state in the model's units.
    pub fn of(glimpse: &Glimpse) -> Self {
        let score = glimpse.best.unwrap_or(Score { infeasible: true, value: f64::INFINITY });
        ProgressPoint {
            generation: glimpse.generation,
            time_s: glimpse.time_s,
            best_mbit: UavProblem::delivered_mbit_or_zero(!score.infeasible, score.value),
            feasible: !score.infeasible,
            evaluations: glimpse.evaluations,
        }
    }
}

/// A finished run: its result and its progress.
#[derive(Debug, Clone)]
pub struct Finished {
    /// What `result.json` would hold.
    pub result: RunResult,
    /// The best after each generation (BCD: iteration) at which the run's generation
    /// advanced, then the final polish's steps (one per row of `polish_rows`).
    pub history: Vec<ProgressPoint>,
    /// The final polish's steps as `history.csv` rows (the same rows a worker-process
    /// run writes; empty without a polish).
    pub polish_rows: Vec<HistoryRow>,
}

/// Reads an input file as the command does: at most 64 MiB of UTF-8, an input error
/// naming the file otherwise.
pub fn read_input(path: &std::path::Path) -> anyhow::Result<String> {
    crate::input::read_text(path)
}

/// Runs `config`'s islands in this process: one thread per island, the same islands,
/// migration and stop criteria as the worker processes of `skyisles run` (a `--sync` run
/// gives the same islands' best for the same seed), then the run's final polish unless
/// `config.polish` is off or the run was interrupted. `watch` shows the progress and
/// stops the run on request; the answer is then the best so far, marked interrupted.
pub fn optimize(model: &Model, config: &RunConfig, source: String, watch: &Arc<Watch>) -> anyhow::Result<Finished> {
    crate::launch::warn_if_impossible(model);
    let problem = UavProblem::from_model(model.clone(), config.init).with_split(config.split);
    let problem = skyisles_worker::climb::BcdClimb::attach(problem, config.bcd);
    let archipelago = ArchipelagoConfig {
        islands: config.islands.clone(),
        migration: config.migration.clone(),
        stop: config.islands_stop(),
        seed: config.seed,
    };
    let started = std::time::Instant::now();
    let outcome = evolve_watched(&problem, &archipelago, watch)?;
    let interrupted = outcome.stop == StopReason::Interrupted;
    let best = model.decode(&outcome.best.genome);
    let mut history: Vec<ProgressPoint> = outcome.trace.iter().map(ProgressPoint::of).collect();
    let mut polish_rows = Vec::new();
    let (solution, polish) = if config.polish && !interrupted {
        let others: Vec<Vec<f64>> = outcome.islands.iter().map(|i| i.best.genome.clone()).collect();
        let deadline = config.deadline(started);
        let offset_s = started.elapsed().as_secs_f64();
        let climbed = outcome
            .islands
            .iter()
            .zip(&config.islands)
            .any(|(i, island)| island.algorithm.own_starts_climbed_after().is_some_and(|g| i.generations >= g));
        let polished = crate::polish::final_polish(model, best, &others, &config.bcd, climbed, deadline);
        // The polish's steps continue the progress at the run's last generation.
        let generation = history.last().map_or(0, |p| p.generation);
        let evaluations = history.last().map_or(0, |p| p.evaluations);
        history.extend(polished.steps.iter().map(|s| ProgressPoint {
            generation,
            time_s: offset_s + s.time_s,
            best_mbit: s.best_mbit,
            feasible: s.feasible,
            evaluations,
        }));
        polish_rows = polished.rows(offset_s);
        (polished.solution, Some(polished.summary))
    } else {
        (best, None)
    };
    let final_best = outcome.trace.last().and_then(|g| g.best);
    let generations_to_best = outcome.trace.iter().find(|g| g.best == final_best).map_or(0, |g| g.generation);
    let generations = outcome.trace.last().map_or(0, |g| g.generation);
    let mut result = RunResult::evaluated(
        model,
        solution,
        RunFacts {
            method: RunMethod::Islands.name(),
            scenario_source: source,
            run_config: serde_json::to_value(config).context("serializing the run config")?,
            seed: config.seed,
            stop_reason: outcome.stop.of_maximization(),
            generations,
            generations_to_best,
            evaluations: outcome.islands.iter().map(|i| i.evaluations).sum(),
            wall_time_s: started.elapsed().as_secs_f64(),
        },
    );
    let points: Vec<(f64, f64)> = history.iter().filter(|p| p.feasible).map(|p| (p.time_s, p.best_mbit)).collect();
    result.time_from_points(&points);
    result.islands = outcome
        .islands
        .iter()
        .enumerate()
        .map(|(id, island)| IslandSummary {
            id: id as u32,
            algorithm: config.algorithm_of(id as u32).to_string(),
            generations: island.generations,
            evaluations: island.evaluations,
            best_mbit: UavProblem::delivered_mbit_or_zero(
                island.best.evaluation.feasible,
                island.best.evaluation.objective,
            ),
            best_feasible: island.best.evaluation.feasible,
            migrants_in: island.migration.migrants_in,
            migrants_out: island.migration.migrants_out,
            migrants_rejected: island.migration.migrants_rejected,
            status: "finished".to_string(),
            duplicate_workers_refused: 0,
        })
        .collect();
    result.interrupted = interrupted;
    result.polish = polish;
    Ok(Finished { result, history, polish_rows })
}

/// Runs a convex method as `skyisles run --algorithm bcd|bcd-tran|multistart` does
/// (`config.method` says which; islands runs are refused).
pub fn bcd(model: &Model, config: &RunConfig, source: String) -> anyhow::Result<Finished> {
    crate::launch::warn_if_impossible(model);
    if config.method == RunMethod::Islands {
        return Err(input_error("--algorithm: bcd, bcd-tran or multistart is needed here"));
    }
    let never = std::sync::atomic::AtomicBool::new(false);
    let (result, rows) = crate::bcd::to_result(model, config, source, &never)?;
    let history = rows
        .iter()
        .map(|r| ProgressPoint {
            generation: r.generation,
            time_s: r.time_s,
            best_mbit: r.best_mbit,
            feasible: r.best_feasible,
            evaluations: r.evaluations,
        })
        .collect();
    Ok(Finished { result, history, polish_rows: Vec::new() })
}
