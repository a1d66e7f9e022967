//! `skyisles experiment`: the sweeps, tables, figures and report of the seed's
//! numerical section (Figs. 2–5), from experiment definitions in TOML
//! (`deploy/experiments/`).
//!
//! Output directory layout (`--out`, default `results/<profile>`):
//! - `runs/<method>-<spec hash>-s<seed>/`: one run each, in the common output format
//!   (`result.json`, `solution.json`, `history.csv`, …) plus `spec.json`, written last;
//!   a re-run skips every run whose `spec.json` matches. Runs are written in
//!   `runs/.work/` and renamed into place once finished (see [`runner`]);
//! - `<id>/runs.csv`, `<id>/summary.csv`, `<id>/<plot>.svg|png`, `<id>/section.md` per
//!   experiment (Fig. 5 adds `<id>/trajectory-<point>-<method>.svg|png`);
//! - `REPORT.md`: every experiment's section.
//!
//! Sharding: `--list` numbers the runs; `--task I --tasks N` (or a cluster's array
//! variables, see [`shard`]) does only the runs whose number is I modulo N, into the
//! same `--out` as the other shards, and writes no table; an invocation without a
//! shard (or with `--no-run`) writes the tables, figures and report from whatever is
//! finished, naming the runs that are missing.
//!
//! Modules: [`definition`] (the files), [`runner`] (runs and the core-bounded pool),
//! [`shard`] (the run list and shards), [`stats`], [`tables`], [`claims`], [`report`].

pub mod claims;
pub mod definition;
pub mod report;
pub mod runner;
pub mod shard;
pub mod stats;
pub mod tables;

use anyhow::Context;
use clap::Args;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use definition::{Experiment, Kind, Method};
use runner::{RunSpec, Task};
use shard::Planned;
use tables::{RunRow, SummaryTable};

use crate::inputs::input_error;
use crate::plot::charts::{self, Series};
use skyisles_output::{OutputDir, RunResult};

/// Most cores `--jobs` may name (the pool starts one thread per core).
const MAX_JOBS: usize = 1024;

/// Run experiment files.
#[derive(Debug, Args)]
pub struct ExperimentArgs {
    /// Experiment definition files (TOML), e.g. deploy/experiments/all.toml.
    #[arg(required = true)]
    files: Vec<PathBuf>,
    /// Which profile of each file: `quick` (minutes on 2 cores) or `full` (the seed's budgets).
    #[arg(long, default_value = "quick", value_name = "NAME")]
    profile: String,
    /// Output directory (default: results/<profile>).
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Cores to use, at most 1024 (default: all). An island hybrid run holds one per
    /// island.
    #[arg(long, value_name = "N")]
    jobs: Option<usize>,
    /// Only redraw tables, figures and the report from the finished runs, naming the
    /// missing ones (the merge of shards; SLURM_ARRAY_TASK_ID and JOB_COMPLETION_INDEX
    /// are ignored).
    #[arg(long)]
    no_run: bool,
    /// No progress output.
    #[arg(long)]
    quiet: bool,
    /// Start even when more than 2000 runs are to do (at most 100000 are ever planned).
    #[arg(long)]
    yes: bool,
    /// Print the runs, one line each: index, experiments, point, method, seed and run
    /// directory, separated by tabs (only a shard's, with --task or the environment's).
    #[arg(long)]
    list: bool,
    /// Do only the runs whose index (see --list) is I modulo --tasks, writing no table
    /// (an invocation without --task merges). Without it, SLURM_ARRAY_TASK_ID or
    /// JOB_COMPLETION_INDEX select the shard.
    #[arg(long, value_name = "I", conflicts_with = "no_run")]
    task: Option<usize>,
    /// How many shards the runs are split into (with --task, SLURM_ARRAY_TASK_ID or
    /// JOB_COMPLETION_INDEX; default with Slurm: SLURM_ARRAY_TASK_COUNT).
    #[arg(long, value_name = "N", conflicts_with = "no_run")]
    tasks: Option<usize>,
}

/// Runs the subcommand.
pub fn run(args: ExperimentArgs) -> anyhow::Result<ExitCode> {
    let experiments = definition::load(&args.files, &args.profile)?;
    if experiments.is_empty() {
        return Err(input_error("the files define no experiment"));
    }
    let cores = match args.jobs {
        Some(0) => return Err(input_error("--jobs must be at least 1")),
        // One thread each: beyond a machine's cores they only wait.
        Some(n) if n > MAX_JOBS => return Err(input_error(format!("--jobs {n}: at most {MAX_JOBS}"))),
        Some(n) => n,
        None => std::thread::available_parallelism().map_or(1, |n| n.get()),
    };
    // Counted before any run is built, so that a definition asking for billions of
    // runs costs nothing.
    let planned = definition::planned_runs(&experiments);
    if planned.is_none_or(|n| n > definition::MAX_RUNS) {
        return Err(input_error(format!(
            "the experiments ask for {} runs (points × methods × seeds); at most {} per invocation: \
             use fewer sweep values, methods or seeds, or several invocations",
            planned.map_or_else(|| format!("more than {}", u64::MAX), |n| n.to_string()),
            definition::MAX_RUNS
        )));
    }
    let out = args.out.clone().unwrap_or_else(|| PathBuf::from("results").join(&args.profile));
    let runs_dir = out.join("runs");

    // Every run of every experiment, once (experiments may share runs), numbered.
    let plan = shard::plan(&experiments, &runs_dir);
    // A merge (--no-run) inside a cluster job is no shard.
    let shard = if args.no_run {
        None
    } else {
        shard::resolve(args.task, args.tasks, |k| std::env::var_os(k).map(|v| v.to_string_lossy().into_owned()))?
            // The one shard of one is the whole experiment, tables and all.
            .filter(|s| s.count > 1)
    };
    let mine: Vec<&Planned> = plan.iter().filter(|p| shard.as_ref().is_none_or(|s| s.selects(p.index))).collect();
    if args.list {
        let text: String = mine.iter().map(|p| p.line() + "\n").collect();
        return match skyisles_run::console::to_stdout(&text) {
            // `--list | head`: the reader has what it wanted.
            Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(ExitCode::SUCCESS),
            other => other.context("cannot print the run list").map(|()| ExitCode::SUCCESS),
        };
    }
    let total = mine.len();
    let todo: Vec<Task> =
        mine.iter().filter(|p| !runner::is_finished(&p.task.dir, &p.task.spec)).map(|p| p.task.clone()).collect();
    if !args.no_run && !args.yes && todo.len() > definition::CONFIRM_RUNS {
        return Err(input_error(format!(
            "{} runs to do ({total} in all, {} finished before): more than {}; pass --yes to start them all",
            todo.len(),
            total - todo.len(),
            definition::CONFIRM_RUNS
        )));
    }
    std::fs::create_dir_all(&runs_dir).with_context(|| format!("cannot create {}", runs_dir.display()))?;
    let started = Instant::now();
    let mut failures = Vec::new();
    if !args.quiet {
        let of = match &shard {
            Some(s) => format!("shard {} of {} ({}): {total} of {} runs", s.index, s.count, s.source, plan.len()),
            None => format!("{total} runs"),
        };
        skyisles_run::console::to_stderr(&format!(
            "{} experiments, {of}: {} finished before, {} to do on {cores} cores → {}\n",
            experiments.len(),
            total - todo.len(),
            if args.no_run { 0 } else { todo.len() },
            out.display()
        ));
    }
    if !args.no_run && !todo.is_empty() {
        let exe = skyisles_run::process::SelfCommand::current()?;
        // The bar and its ETA count work (RunSpec::work), not runs: a BCD run or a
        // short island run is a small part of an experiment with long ones.
        let work: u64 = todo.iter().map(|t| t.work).sum();
        let runs = todo.len();
        let bar = if args.quiet {
            ProgressBar::hidden()
        } else {
            ProgressBar::with_draw_target(Some(work.max(1)), ProgressDrawTarget::stderr())
        };
        bar.set_style(
            ProgressStyle::with_template("{elapsed_precise} [{bar:30}] {percent}% of the work, {eta} left, {wide_msg}")
                .expect("a valid template")
                .progress_chars("=> "),
        );
        let quiet = args.quiet;
        let finished = std::sync::atomic::AtomicUsize::new(0);
        let done = runner::run_all(todo, cores, &exe, |d| {
            bar.inc(d.task.work);
            let n = finished.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
            let line = match &d.result {
                Ok(r) => format!(
                    "{}: {:.2} Mbit{} in {}",
                    d.task.label,
                    r.delivered_mbit,
                    if r.feasible { "" } else { " (infeasible)" },
                    duration(r.wall_time_s)
                ),
                Err(e) => format!("{}: FAILED: {e:#}", d.task.label),
            };
            bar.set_message(format!("{n}/{runs} runs: {}", d.task.label));
            if bar.is_hidden() && !quiet {
                skyisles_run::console::to_stderr(&format!("[{n}/{runs}] {line}\n"));
            } else if d.result.is_err() {
                bar.println(line);
            }
        });
        bar.finish_and_clear();
        for d in done {
            if let Err(e) = d.result {
                failures.push(format!("{}: {e:#}", d.task.label));
            }
        }
    }

    if let Some(s) = &shard {
        return Ok(shard_done(s, &failures, args.quiet));
    }
    let indices: BTreeMap<String, &Planned> = plan.iter().map(|p| (p.task.spec.key(), p)).collect();
    for e in &experiments {
        let missing = tabulate(e, &runs_dir, &out, &indices)?;
        if !missing.is_empty() && failures.is_empty() && !args.no_run {
            failures.push(format!("{}: {} runs missing", e.id, missing.len()));
        }
        if !missing.is_empty() && !args.quiet {
            skyisles_run::console::to_stderr(&format!(
                "{}: {} runs missing from the tables: {}\n",
                e.id,
                missing.len(),
                name_some(&missing, 10)
            ));
        }
    }
    let ran: Vec<definition::Method> = experiments.iter().flat_map(|e| e.methods.iter().copied()).collect();
    report::write_report(&out, &ran)?;
    if !args.quiet {
        skyisles_run::console::to_stderr(&format!(
            "done in {:.1} s: {}\n",
            started.elapsed().as_secs_f64(),
            out.join("REPORT.md").display()
        ));
    }
    if failures.is_empty() {
        Ok(ExitCode::SUCCESS)
    } else {
        let mut text = format!("{} runs failed:\n", failures.len());
        for f in &failures {
            text += &format!("  {f}\n");
        }
        skyisles_run::console::to_stderr(&text);
        Ok(ExitCode::from(1))
    }
}

/// The end of a shard: its runs are done (or failed); the tables are the merge's.
fn shard_done(s: &shard::Shard, failures: &[String], quiet: bool) -> ExitCode {
    if failures.is_empty() {
        if !quiet {
            skyisles_run::console::to_stderr(&format!(
                "shard {} of {} done; once every shard is, an invocation without --task (or with --no-run) \
                 writes the tables and the report\n",
                s.index, s.count
            ));
        }
        return ExitCode::SUCCESS;
    }
    let mut text = format!("shard {} of {}: {} runs failed:\n", s.index, s.count, failures.len());
    for f in failures {
        text += &format!("  {f}\n");
    }
    skyisles_run::console::to_stderr(&text);
    ExitCode::from(1)
}

/// The first `most` of `names`, joined, and how many more there are.
fn name_some(names: &[String], most: usize) -> String {
    let mut text = names.iter().take(most).cloned().collect::<Vec<_>>().join(", ");
    if names.len() > most {
        text += &format!(" and {} more", names.len() - most);
    }
    text
}

/// Reads the finished runs of `e`, writes its tables, figures and report section.
/// Returns the runs missing, named by their place in the run list (`plan`, by key).
fn tabulate(
    e: &Experiment,
    runs_dir: &Path,
    out: &Path,
    plan: &BTreeMap<String, &Planned>,
) -> anyhow::Result<Vec<String>> {
    let dir = out.join(&e.id);
    std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let mut rows = Vec::new();
    let mut best: BTreeMap<(usize, Method), RunResult> = BTreeMap::new();
    let mut missing = Vec::new();
    for (point, &x) in e.sweep.values.iter().enumerate() {
        for &method in &e.methods {
            for seed in method.seeds(e.profile.seeds) {
                let spec = RunSpec::new(e, point, method, seed);
                let run_dir = runs_dir.join(spec.key());
                if !runner::is_finished(&run_dir, &spec) {
                    missing.push(plan.get(&spec.key()).map_or_else(
                        || format!("{} {} seed {seed}", e.sweep.point_label(x), method.name()),
                        |p| p.short(),
                    ));
                    continue;
                }
                let r = OutputDir::read_result(&run_dir)?;
                rows.push(RunRow {
                    point,
                    x,
                    method,
                    seed,
                    delivered_mbit: r.delivered_mbit,
                    feasible: r.feasible,
                    generations: r.generations,
                    generations_to_best: r.generations_to_best,
                    evaluations: r.evaluations,
                    wall_time_s: r.wall_time_s,
                    run: spec.key(),
                });
                let better = |old: &RunResult| (r.feasible, r.delivered_mbit) > (old.feasible, old.delivered_mbit);
                if best.get(&(point, method)).is_none_or(better) {
                    best.insert((point, method), r);
                }
            }
        }
    }
    let table = SummaryTable::of(&rows);
    tables::write_runs(&dir.join("runs.csv"), e, &rows)?;
    tables::write_summary(&dir.join("summary.csv"), e, &table)?;

    let mut figures = Vec::new();
    for plot in &e.plots {
        let series: Vec<Series> = e
            .plot_methods(plot)
            .into_iter()
            .map(|m| Series {
                label: m.label().to_string(),
                style: Method::ALL.iter().position(|&a| a == m).unwrap_or(0),
                points: (0..e.sweep.values.len())
                    .filter_map(|p| {
                        table.get(plot.metric, p, m).map(|s| (e.sweep.values[p], s.mean, s.ci_low(), s.ci_high()))
                    })
                    .collect(),
            })
            .filter(|s| !s.points.is_empty())
            .collect();
        charts::line_chart(
            &dir.join(&plot.id),
            &plot.title,
            &e.sweep.label,
            plot.metric.axis_label(),
            &series,
            plot.log_y,
        )?;
        figures.push((plot.title.clone(), format!("{}/{}.png", e.id, plot.id)));
    }
    let best: claims::BestRuns = best.into_iter().filter(|(_, r)| r.feasible).map(|((p, m), r)| (p, m, r)).collect();
    if e.kind == Kind::Trajectory {
        for (point, method, r) in &best {
            let name = format!("trajectory-{}-{}", slug(&e.sweep.point_label(e.sweep.values[*point])), method.name());
            crate::plot::draw_run(r, &dir.join(&name))?;
            figures.push((
                format!(
                    "{} at {}: best of {} seeds",
                    method.label(),
                    e.sweep.point_label(e.sweep.values[*point]),
                    e.profile.seeds
                ),
                format!("{}/{name}.png", e.id),
            ));
        }
    }
    let verdicts: Vec<_> = e.claims.iter().map(|c| claims::check(e, c, &table, &best)).collect();
    let text = report::section(e, &table, &figures, &verdicts, &missing);
    skyisles_output::write_atomic(&dir.join("section.md"), text.as_bytes())?;
    Ok(missing)
}

/// A file-name-safe form of a point label: `30 dBW` → `30dBW`.
fn slug(s: &str) -> String {
    s.chars().filter(|c| c.is_ascii_alphanumeric() || *c == '.' || *c == '-').collect()
}

/// A run's wall time as a progress line shows it: milliseconds below 0.1 s (a fast BCD
/// run is no "0.0 s"), two decimals below 10 s, one above.
fn duration(seconds: f64) -> String {
    if seconds < 0.1 {
        format!("{:.0} ms", seconds * 1e3)
    } else if seconds < 10.0 {
        format!("{seconds:.2} s")
    } else {
        format!("{seconds:.1} s")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_shipped_definition_loads_in_both_profiles() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/experiments");
        let files: Vec<PathBuf> = ["fig2a", "fig2b", "fig3a", "fig3b", "fig4", "fig5"]
            .iter()
            .map(|f| dir.join(format!("{f}.toml")))
            .collect();
        for profile in ["quick", "full"] {
            let each = definition::load(&files, profile).unwrap();
            let all = definition::load(&[dir.join("all.toml")], profile).unwrap();
            assert_eq!(each.len(), 6);
            assert_eq!(all.iter().map(|e| &e.id).collect::<Vec<_>>(), each.iter().map(|e| &e.id).collect::<Vec<_>>());
            for e in &each {
                assert!(!e.claims.is_empty(), "{} checks no claim", e.id);
            }
            // The shipped experiments start without --yes.
            let planned = definition::planned_runs(&all).unwrap();
            assert!(planned <= definition::CONFIRM_RUNS as u64, "{profile}: {planned} runs planned");
        }
        let full = definition::load(&files, "full").unwrap();
        for e in &full {
            let p = &e.profile;
            assert_eq!(
                (p.seeds, p.generations, p.stagnation, p.population),
                (10, 6000, 200, 100),
                "{}: the seed's budgets",
                e.id
            );
        }
    }

    #[test]
    fn the_keep_out_experiments_load_and_sweep_a_zones_radius() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/experiments");
        for profile in ["quick", "full"] {
            let all = definition::load(&[dir.join("keepout/all.toml")], profile).unwrap();
            let ids: Vec<&str> = all.iter().map(|e| e.id.as_str()).collect();
            assert_eq!(ids, ["keepout", "keepout-plans", "keepout-two", "keepout-classes", "keepout-wall"]);
            for e in &all {
                assert!(e.methods.contains(&Method::Multistart) && e.methods.contains(&Method::Islands), "{}", e.id);
                // Every point's scenario has its zone of the swept radius.
                for (point, &radius) in e.sweep.values.iter().enumerate() {
                    let spec = runner::RunSpec::new(e, point, Method::Bcd, 0);
                    assert_eq!(spec.scenario().unwrap().geometry.keep_out[0].radius_m, radius, "{}", e.id);
                }
            }
            let planned = definition::planned_runs(&all).unwrap();
            assert!(planned <= definition::CONFIRM_RUNS as u64, "{profile}: {planned} runs planned");
        }
    }

    #[test]
    fn short_durations_keep_their_digits() {
        assert_eq!(duration(0.0432), "43 ms");
        assert_eq!(duration(0.0004), "0 ms");
        assert_eq!(duration(2.345), "2.35 s");
        assert_eq!(duration(71.26), "71.3 s");
    }

    #[test]
    fn slugs_are_file_names() {
        assert_eq!(slug("30 dBW"), "30dBW");
        assert_eq!(slug("2.5 mW"), "2.5mW");
    }
}
