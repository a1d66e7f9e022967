//! `skyisles run --algorithm bcd|bcd-tran`: the BCD baseline (shared/bcd), ours or
//! Tran's as published ([`BcdOptions::tran`] under the run config's `[bcd]` keys), in
//! process, writing the same output directory as an island run (history.csv: one row
//! per outer iteration; no migrations.csv).

use std::time::Instant;

use skyisles_bcd::{BcdError, BcdOptions, solve, v_shape};
use skyisles_model::Model;

use skyisles_output::{HistoryRecord, OutputDir, RunFacts, RunResult};

use super::config::RunConfig;
use super::outputs::{self, Summary};

/// Runs BCD and writes the results into `out`; `method` names it in the result (`bcd`
/// or `bcd-tran`).
pub fn run(
    config: &RunConfig,
    model: &Model,
    method: &'static str,
    source: String,
    out: &OutputDir,
) -> anyhow::Result<Summary> {
    tracing::info!("running the BCD baseline ({method})");
    let (result, history) = solve_to_result(model, &config.bcd, method, source, config.seed)?;
    let failure = outputs::write(out, &result, Ok(history), None, |_| method.to_string());
    Ok(Summary { result, out: config.out.clone(), lost: Vec::new(), all_lost: false, failure })
}

/// Solves with BCD and turns the outcome into a run result and its history (one row
/// per outer iteration). A solve that finds no feasible point is a result too: the
/// start path, infeasible, with the reason as its stop reason. Other errors are errors.
pub fn solve_to_result(
    model: &Model,
    options: &BcdOptions,
    method: &str,
    source: String,
    seed: u64,
) -> anyhow::Result<(RunResult, Vec<HistoryRecord>)> {
    let run_config = serde_json::json!({ "method": method, "bcd": options });
    let started = Instant::now();
    match solve(model, options) {
        Ok(o) => {
            let last = o.history.last().map_or(0.0, |r| r.objective_bits);
            let to_best =
                o.history.iter().find(|r| r.feasible && r.objective_bits >= last).map_or(0, |r| r.iteration as u64);
            // One LP per iteration plus every SCA candidate checked.
            let solves: u64 = o.history.iter().map(|r| 1 + (r.sca_accepted + r.sca_rejected) as u64).sum();
            let history = o
                .history
                .iter()
                .map(|r| HistoryRecord {
                    island: 0,
                    generation: r.iteration as u64,
                    best_mbit: if r.feasible { r.objective_bits * 1e-6 } else { 0.0 },
                    best_feasible: r.feasible,
                    mean_fitness: f64::NAN,
                    feasible_fraction: if r.feasible { 1.0 } else { 0.0 },
                    evaluations: r.iteration as u64,
                })
                .collect();
            let generations = o.history.last().map_or(0, |r| r.iteration as u64);
            let result = RunResult::evaluated(
                model,
                o.solution,
                RunFacts {
                    method,
                    scenario_source: source,
                    run_config,
                    seed,
                    stop_reason: o.stop_reason.to_string(),
                    generations,
                    generations_to_best: to_best,
                    evaluations: solves,
                    wall_time_s: o.wall_time_s,
                },
            );
            Ok((result, history))
        }
        Err(BcdError::Infeasible { rounds, violation, diagnosis }) => {
            let reason = BcdError::Infeasible { rounds, violation, diagnosis }.to_string();
            tracing::warn!("BCD found no feasible point: {reason}");
            let result = RunResult::evaluated(
                model,
                v_shape(model, options.start_delta),
                RunFacts {
                    method,
                    scenario_source: source,
                    run_config,
                    seed,
                    stop_reason: reason,
                    generations: rounds as u64,
                    generations_to_best: rounds as u64,
                    evaluations: rounds as u64,
                    wall_time_s: started.elapsed().as_secs_f64(),
                },
            );
            Ok((result, Vec::new()))
        }
        Err(e) => Err(anyhow::anyhow!("BCD failed: {e}")),
    }
}
