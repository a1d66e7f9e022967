//! `skyisles plot`: the trajectory and time-splitting figure of one run's output
//! directory (any method: it reads `result.json`, the common format), written as
//! `trajectory.svg` and `trajectory.png` into that directory or `--out`. The file's
//! solution is checked against its scenario first, as `skyisles evaluate` checks a
//! solution file (exit 2 naming the field).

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
    /// Where to write trajectory.svg and trajectory.png (default: the run's directory).
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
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
    let written = draw_run(&result, &out.join("trajectory"))?;
    println!("{}", written.svg.display());
    println!("{}", written.png.display());
    Ok(ExitCode::SUCCESS)
}

/// The trajectory figure of a run, at `stem`.svg / `stem`.png.
pub fn draw_run(result: &RunResult, stem: &std::path::Path) -> anyhow::Result<charts::Written> {
    let p_wpt_dbw = 10.0 * result.scenario.power.p_wpt_w.log10();
    let title = format!(
        "{} seed {}: {:.2} Mbit{} (P_WPT = {:.1} dBW, T = {} s, H = {} m)",
        result.method,
        result.seed,
        result.delivered_mbit,
        if result.feasible { "" } else { ", infeasible" },
        p_wpt_dbw,
        result.scenario.time.flight_s,
        result.scenario.geometry.altitude_m
    );
    charts::trajectory_figure(stem, &title, &result.scenario, &result.solution, &result.report)
}
