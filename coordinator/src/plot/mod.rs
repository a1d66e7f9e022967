//! `skyisles plot`: the trajectory and time-splitting figure of one run's output
//! directory (any method: it reads `result.json`, the common format), written as
//! `trajectory.svg` and `trajectory.png` into that directory or `--out`, and the
//! best so far against wall time from its `history.csv` (`convergence.svg` / `.png`:
//! the run and each of its islands, or the run beside the runs of `--against`, e.g.
//! the same scenario with `--algorithm bcd`). The file's solution is checked against
//! its scenario first, as `skyisles evaluate` checks a solution file (exit 2 naming
//! the field).

pub mod charts;

use clap::Args;
use std::path::PathBuf;
use std::process::ExitCode;

use skyisles_model::Model;
use skyisles_output::{OutputDir, RunResult};

use crate::inputs::{check_solution, input_error};

/// Draw the trajectory and time-splitting figure of a run.
#[derive(Debug, Args)]
pub struct PlotArgs {
    /// A run's output directory (with result.json).
    dir: PathBuf,
    /// Where to write the figures (default: the run's directory).
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Other runs' output directories to draw beside this one in convergence.svg
    /// (repeatable), e.g. `--algorithm bcd` on the same scenario.
    #[arg(long, value_name = "DIR")]
    against: Vec<PathBuf>,
}

/// Runs the subcommand.
pub fn run(args: PlotArgs) -> anyhow::Result<ExitCode> {
    if !args.dir.join("result.json").is_file() {
        return Err(input_error(format!("{}: no result.json (not a run's output directory)", args.dir.display())));
    }
    let result = OutputDir::read_result_if_intact(&args.dir).map_err(|e| input_error(format!("{e:#}")))?;
    // The file is input like any other: its solution must fit its scenario, as for
    // `skyisles evaluate`, before anything is drawn from it.
    let file = args.dir.join("result.json").display().to_string();
    let model = Model::new(&result.scenario).map_err(|e| input_error(format!("{file}: scenario: {e}")))?;
    check_solution(&model, &result.solution, &format!("{file}: solution"))?;
    let out = args.out.unwrap_or_else(|| args.dir.clone());
    std::fs::create_dir_all(&out).map_err(|e| anyhow::anyhow!("cannot create {}: {e}", out.display()))?;
    // A folder without a history (an experiment's run keeps only its result) gets the
    // trajectory figure alone.
    let has_history = args.dir.join(skyisles_output::dir::HISTORY).is_file();
    if !has_history && !args.against.is_empty() {
        return Err(input_error(format!("{}: no history.csv to draw against", args.dir.display())));
    }
    let mut runs = if has_history { vec![Curves::read(&args.dir, &result)?] } else { Vec::new() };
    for dir in &args.against {
        let other = OutputDir::read_result_if_intact(dir).map_err(|e| input_error(format!("{e:#}")))?;
        if other.scenario != result.scenario {
            return Err(input_error(format!(
                "--against {}: a run of another scenario than {}'s",
                dir.display(),
                args.dir.display()
            )));
        }
        runs.push(Curves::read(dir, &other)?);
    }
    let mut figures = vec![draw_run(&result, &out.join("trajectory"))?];
    if has_history {
        figures.push(draw_convergence(&runs, &out.join("convergence"))?);
    }
    for written in figures {
        println!("{}", written.svg.display());
        println!("{}", written.png.display());
    }
    Ok(ExitCode::SUCCESS)
}

/// A run's best so far against wall time: the run's, and each island's.
#[derive(Debug, Clone, PartialEq)]
pub struct Curves {
    /// The run's label: its method and seed.
    pub label: String,
    /// (seconds, Mbit) where the run's best rose (feasible rows only), then its last
    /// row's time.
    pub run: Vec<(f64, f64)>,
    /// Per island (`island ALGORITHM`) and for the final polish, the same.
    pub parts: Vec<(String, Vec<(f64, f64)>)>,
}

/// A `history.csv` row as the figure reads it.
#[derive(Debug, serde::Deserialize)]
struct Row {
    island: String,
    algorithm: String,
    time_s: f64,
    best_mbit: f64,
    best_feasible: bool,
}

impl Curves {
    /// The curves of the run in `dir` (whose result is `result`).
    pub fn read(dir: &std::path::Path, result: &RunResult) -> anyhow::Result<Self> {
        let path = dir.join(skyisles_output::dir::HISTORY);
        let text = crate::inputs::read_text(&path)?;
        let mut reader = csv::Reader::from_reader(text.as_bytes());
        let mut rows = Vec::new();
        for (line, row) in reader.deserialize::<Row>().enumerate() {
            let row = row.map_err(|e| input_error(format!("{}: row {}: {e}", path.display(), line + 2)))?;
            if !row.time_s.is_finite() || !row.best_mbit.is_finite() {
                return Err(input_error(format!("{}: row {}: not a number", path.display(), line + 2)));
            }
            rows.push(row);
        }
        rows.sort_by(|a, b| a.time_s.total_cmp(&b.time_s));
        // The rows where the best rose, and the last row's time with the best then.
        let rising = |rows: &mut dyn Iterator<Item = &Row>| {
            let mut points: Vec<(f64, f64)> = Vec::new();
            let mut end = None;
            for r in rows {
                end = Some(r.time_s);
                if r.best_feasible && points.last().is_none_or(|&(_, b)| r.best_mbit > b) {
                    points.push((r.time_s, r.best_mbit));
                }
            }
            if let (Some(&(t, b)), Some(end)) = (points.last(), end)
                && end > t
            {
                points.push((end, b));
            }
            points
        };
        let mut names: Vec<(String, String)> = Vec::new();
        for r in &rows {
            let key = (r.island.clone(), r.algorithm.clone());
            if !names.contains(&key) {
                names.push(key);
            }
        }
        let parts = names
            .iter()
            .map(|(island, algorithm)| {
                let label = if island.is_empty() { algorithm.clone() } else { format!("island {island} {algorithm}") };
                let mut own = rows.iter().filter(|r| &r.island == island && &r.algorithm == algorithm);
                (label, rising(&mut own))
            })
            .collect();
        Ok(Curves { label: run_label(result), run: rising(&mut rows.iter()), parts })
    }
}

/// The smallest gap the log axis shows: a curve at the figure's best is drawn there.
const GAP_FLOOR_PERCENT: f64 = 1e-5;

/// Best so far against wall time at `stem`.svg / `stem`.png, as the gap to the best
/// value any of `runs` reached (percent, log axis): one run and its islands, or several
/// runs side by side.
pub fn draw_convergence(runs: &[Curves], stem: &std::path::Path) -> anyhow::Result<charts::Written> {
    let best = runs.iter().flat_map(|c| c.run.last().map(|p| p.1)).fold(f64::NEG_INFINITY, f64::max);
    // A staircase: the best so far holds until the next rise.
    let gap = |points: &[(f64, f64)]| -> Vec<(f64, f64, f64, f64)> {
        let percent = |b: f64| (100.0 * (best - b) / best).max(GAP_FLOOR_PERCENT);
        let mut steps = Vec::with_capacity(2 * points.len());
        for (k, &(t, b)) in points.iter().enumerate() {
            if k > 0 {
                steps.push((t, percent(points[k - 1].1), f64::NAN, f64::NAN));
            }
            steps.push((t, percent(b), f64::NAN, f64::NAN));
        }
        steps
    };
    let mut series = Vec::new();
    for (i, curves) in runs.iter().enumerate() {
        series.push(charts::Series { label: curves.label.clone(), style: i, points: gap(&curves.run) });
    }
    if let [only] = runs {
        for (j, (label, points)) in only.parts.iter().enumerate() {
            series.push(charts::Series { label: label.clone(), style: j + 1, points: gap(points) });
        }
    }
    series.retain(|s| !s.points.is_empty());
    let title = if best.is_finite() {
        format!("best so far: gap to {best:.6} Mbit (at most {GAP_FLOOR_PERCENT:e} % drawn as that)")
    } else {
        "best so far: nothing feasible".to_string()
    };
    charts::line_chart(stem, &title, "wall time [s]", "gap to the best [%]", &series, true)
}

/// A seed as a figure's title names it: whole when short, else its first digits (a
/// drawn seed has 16 or more; `result.json` holds it whole).
fn seed_label(seed: u64) -> String {
    let digits = seed.to_string();
    if digits.len() <= 6 { format!("seed {digits}") } else { format!("seed {}…", &digits[..4]) }
}

/// A run as a figure names it: its method and seed, or the method alone where the
/// seed plays no part (BCD is deterministic; its result still records the run's seed).
fn run_label(result: &RunResult) -> String {
    match result.method.as_str() {
        "bcd" | "bcd-tran" => result.method.clone(),
        method => format!("{method} {}", seed_label(result.seed)),
    }
}

/// The trajectory figure of a run, at `stem`.svg / `stem`.png.
pub fn draw_run(result: &RunResult, stem: &std::path::Path) -> anyhow::Result<charts::Written> {
    let p_wpt_dbw = 10.0 * result.scenario.power.p_wpt_w.log10();
    let title = format!(
        "{}: {:.2} Mbit{} (P_WPT = {:.1} dBW, T = {} s, H = {} m)",
        run_label(result),
        result.delivered_mbit,
        if result.feasible { "" } else { ", infeasible" },
        p_wpt_dbw,
        result.scenario.time.flight_s,
        result.scenario.geometry.altitude_m,
    );
    charts::trajectory_figure(stem, &title, &result.scenario, &result.solution, &result.report)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_titles_seed_is_short() {
        assert_eq!(seed_label(7), "seed 7");
        assert_eq!(seed_label(123_456), "seed 123456");
        assert_eq!(seed_label(5_648_082_276_754_896), "seed 5648…");
        assert_eq!(seed_label(u64::MAX), "seed 1844…");
        assert_eq!(run_label(&result("islands")), "islands seed 1");
        assert_eq!(run_label(&result("bcd")), "bcd", "BCD's seed plays no part");
    }

    fn result(method: &str) -> RunResult {
        let model = Model::seed_with(&[]).unwrap();
        let facts = skyisles_output::result::RunFacts {
            method,
            scenario_source: "preset seed".into(),
            run_config: serde_json::Value::Null,
            seed: 1,
            stop_reason: String::new(),
            generations: 0,
            generations_to_best: 0,
            evaluations: 0,
            wall_time_s: 0.0,
        };
        RunResult::evaluated(&model, model.straight_solution(0.5), facts)
    }

    #[test]
    fn the_curves_rise_where_the_history_does_and_end_at_its_last_row() {
        let dir = std::env::temp_dir().join(format!("skyisles-convergence-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let history = "island,algorithm,generation,time_s,best_mbit,best_feasible,mean_fitness,feasible_fraction,evaluations\n\
            0,ga,0,0.1,10,false,,,1\n\
            0,ga,1,0.2,50,true,,,2\n\
            1,memetic,1,0.3,60,true,,,2\n\
            0,ga,2,0.4,55,true,,,3\n\
            ,polish,1,0.9,61,true,,,4\n\
            1,memetic,2,0.5,60,true,,,3\n";
        std::fs::write(dir.join("history.csv"), history).unwrap();
        let curves = Curves::read(&dir, &result("islands")).unwrap();
        assert_eq!(curves.run, vec![(0.2, 50.0), (0.3, 60.0), (0.9, 61.0)]);
        let part = |name: &str| curves.parts.iter().find(|(l, _)| l == name).map(|(_, p)| p.clone());
        assert_eq!(part("island 0 ga"), Some(vec![(0.2, 50.0), (0.4, 55.0)]));
        assert_eq!(part("island 1 memetic"), Some(vec![(0.3, 60.0), (0.5, 60.0)]), "held to its last row");
        assert_eq!(part("polish"), Some(vec![(0.9, 61.0)]));
        let w = draw_convergence(std::slice::from_ref(&curves), &dir.join("convergence")).unwrap();
        let svg = std::fs::read_to_string(&w.svg).unwrap();
        for text in ["island 1 memetic", "islands seed 1", "61.000000 Mbit", "wall time [s]"] {
            assert!(svg.contains(text), "svg lacks {text}");
        }
        // A row that is not a number is an input error naming the file and the row.
        std::fs::write(dir.join("history.csv"), history.replace("0.4,55", "0.4,x")).unwrap();
        let e = format!("{:#}", Curves::read(&dir, &result("islands")).unwrap_err());
        assert!(e.contains("history.csv") && e.contains("row 5"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
