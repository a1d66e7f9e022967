//! `skyisles run --algorithm bcd|bcd-tran|multistart`: the BCD baseline (shared/bcd),
//! ours or Tran's as published ([`BcdOptions::tran`] under the run config's `[bcd]`
//! keys), and the multi-start local optimizer (BCD's blocks from random starts), in
//! process, writing the same output directory as an island run (history.csv: one row
//! per outer iteration, or per start; no migrations.csv).

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use skyisles_bcd::{BcdError, BcdOptions, solve, v_shape};
use skyisles_evolve::{StepContext, UavProblem, island_rng};
use skyisles_model::{Model, Solution};

use skyisles_output::{HistoryRecord, OutputDir, RunFacts, RunResult};

use crate::config::{RunConfig, RunMethod};
use crate::outputs::{self, Summary};

/// Runs `config.method` (BCD, Tran's BCD or the multi-start) and writes the results
/// into `out`.
pub fn run(config: &RunConfig, model: &Model, source: String, out: &OutputDir) -> anyhow::Result<Summary> {
    tracing::info!("running the convex baseline ({})", config.method.name());
    let interrupted = Arc::new(AtomicBool::new(false));
    if config.method == RunMethod::Multistart {
        crate::process::on_interrupt(Arc::clone(&interrupted), "finishing with the starts climbed so far")?;
    }
    let (result, history) = to_result(model, config, source, &interrupted)?;
    let rows = outputs::rows(&history, |_| config.method.name().to_string());
    let failure = outputs::write(out, &result, Ok(rows), None);
    Ok(Summary { result, out: config.out.clone(), lost: Vec::new(), all_lost: false, failure })
}

/// The result and history of `config.method`, a convex method (not `islands`). A
/// multi-start ends early once `interrupted` is set (BCD runs to its end).
pub fn to_result(
    model: &Model,
    config: &RunConfig,
    source: String,
    interrupted: &AtomicBool,
) -> anyhow::Result<(RunResult, Vec<HistoryRecord>)> {
    match config.method {
        RunMethod::Multistart => multistart_to_result(model, config, source, interrupted),
        method => solve_to_result(model, &config.bcd, method.name(), source, config.seed),
    }
}

/// Sets `result`'s times to the best from its history.
fn time_from(result: &mut RunResult, history: &[HistoryRecord]) {
    let points: Vec<(f64, f64)> = history.iter().filter(|r| r.best_feasible).map(|r| (r.time_s, r.best_mbit)).collect();
    result.time_from_points(&points);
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
            let solves = convex_solves(&o);
            let history: Vec<HistoryRecord> = o
                .history
                .iter()
                .map(|r| HistoryRecord {
                    island: 0,
                    generation: r.iteration as u64,
                    time_s: r.time_s,
                    best_mbit: if r.feasible { r.objective_bits * 1e-6 } else { 0.0 },
                    best_feasible: r.feasible,
                    mean_fitness: f64::NAN,
                    feasible_fraction: if r.feasible { 1.0 } else { 0.0 },
                    evaluations: r.iteration as u64,
                })
                .collect();
            let generations = o.history.last().map_or(0, |r| r.iteration as u64);
            let mut result = RunResult::evaluated(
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
            time_from(&mut result, &history);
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

/// The convex solves of a BCD run, its "evaluations": one LP per iteration plus every
/// SCA candidate checked.
fn convex_solves(o: &skyisles_bcd::BcdOutcome) -> u64 {
    o.history.iter().map(|r| 1 + (r.sca_accepted + r.sca_rejected) as u64).sum()
}

/// One start of the multi-start: its index, BCD's outcome (or why it found no feasible
/// point) and when it ended [s since the multi-start began].
type StartOutcome = (usize, Result<skyisles_bcd::BcdOutcome, BcdError>, f64);

/// The multi-start local optimizer: `config.starts` random starts drawn as the islands
/// draw their initial members (the run's `[init]` and split, the repair; start `k` from
/// the stream of island `k` of the run seed), each climbed by BCD's blocks
/// ([`skyisles_bcd::polish_until`], the run's `[bcd]` options), on one thread per
/// core. The
/// best feasible plan wins; ties keep the lower start, so the result does not depend on
/// the thread count. History: one row per start, the best so far. Once `interrupted` is
/// set no start begins and the climbs under way give up; the result is the best of the
/// finished starts, marked interrupted.
pub fn multistart_to_result(
    model: &Model,
    config: &RunConfig,
    source: String,
    interrupted: &AtomicBool,
) -> anyhow::Result<(RunResult, Vec<HistoryRecord>)> {
    let started = Instant::now();
    let problem = UavProblem::from_model(model.clone(), config.init).with_split(config.split);
    let draw = |k: usize| -> Solution {
        let ctx = StepContext::new(skyisles_evolve::ConstraintHandling::Feasibility, true, 0);
        let mut rng = island_rng(config.seed, k as u64);
        model.decode(&ctx.start(&problem, &mut rng).genome)
    };
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get()).min(config.starts);
    let mut outcomes: Vec<StartOutcome> = std::thread::scope(|scope| {
        let workers: Vec<_> = (0..threads)
            .map(|t| {
                let draw = &draw;
                scope.spawn(move || {
                    (t..config.starts)
                        .step_by(threads)
                        .map_while(|k| {
                            let climbed = skyisles_bcd::polish_until(model, &draw(k), &config.bcd, interrupted);
                            Some((k, climbed.transpose()?, started.elapsed().as_secs_f64()))
                        })
                        .collect::<Vec<StartOutcome>>()
                })
            })
            .collect();
        workers.into_iter().flat_map(|w| w.join().expect("a multi-start thread panicked")).collect()
    });
    outcomes.sort_by_key(|(k, ..)| *k);

    let mut best: Option<(usize, skyisles_bcd::BcdOutcome)> = None;
    let mut first_error = None;
    let (mut history, mut solves) = (Vec::with_capacity(outcomes.len()), 0u64);
    // Row k is the best of starts 0..=k, known once the last of them ended.
    let mut known_at = 0.0f64;
    for (k, outcome, ended) in outcomes {
        known_at = known_at.max(ended);
        match outcome {
            Ok(o) => {
                solves += convex_solves(&o);
                if best.as_ref().is_none_or(|(_, b)| o.report.delivered_bits > b.report.delivered_bits) {
                    best = Some((k, o));
                }
            }
            Err(e) => {
                first_error.get_or_insert(e);
            }
        }
        let best_bits = best.as_ref().map(|(_, b)| b.report.delivered_bits);
        history.push(HistoryRecord {
            island: 0,
            generation: k as u64 + 1,
            time_s: known_at,
            best_mbit: best_bits.map_or(0.0, |b| b * 1e-6),
            best_feasible: best_bits.is_some(),
            mean_fitness: f64::NAN,
            feasible_fraction: f64::NAN,
            evaluations: solves,
        });
    }
    let run_config = serde_json::json!({ "method": "multistart", "starts": config.starts, "bcd": config.bcd, "init": config.init, "split": config.split });
    let climbed = history.len();
    let facts = |stop_reason: String, generations_to_best: u64| RunFacts {
        method: "multistart",
        scenario_source: source.clone(),
        run_config: run_config.clone(),
        seed: config.seed,
        stop_reason,
        generations: climbed as u64,
        generations_to_best,
        evaluations: solves,
        wall_time_s: started.elapsed().as_secs_f64(),
    };
    let stopped = interrupted.load(Ordering::Relaxed);
    let mut result = match (best, first_error) {
        (Some((k, o)), _) => {
            let reason = if stopped {
                format!("interrupted after {climbed} of {} starts; the best came from start {k}", config.starts)
            } else {
                format!("every start climbed; the best came from start {k}")
            };
            RunResult::evaluated(model, o.solution, facts(reason, k as u64 + 1))
        }
        (None, Some(BcdError::Infeasible { rounds, violation, diagnosis })) => {
            let reason = BcdError::Infeasible { rounds, violation, diagnosis }.to_string();
            tracing::warn!("no start reached a feasible point: {reason}");
            RunResult::evaluated(model, draw(0), facts(format!("no start reached a feasible point: {reason}"), 0))
        }
        (None, Some(e)) => return Err(anyhow::anyhow!("multi-start failed: {e}")),
        // Interrupted before any start finished: the first start, unclimbed.
        (None, None) => {
            RunResult::evaluated(model, draw(0), facts("interrupted before any start was climbed".into(), 0))
        }
    };
    result.interrupted = stopped;
    time_from(&mut result, &history);
    Ok((result, history))
}
