//! `skyisles evaluate`: the exact evaluation of a solution file.

use clap::Args;
use std::path::PathBuf;
use std::process::ExitCode;

use skyisles_model::Report;

use crate::inputs::{ScenarioArgs, input_error, read_solution};

/// Evaluate a solution file against a scenario.
#[derive(Debug, Args)]
pub struct EvaluateArgs {
    #[command(flatten)]
    scenario: ScenarioArgs,
    /// Solution file (JSON): {"waypoints": [[x, y], …], "delta": [δ_1, …]}.
    #[arg(long, value_name = "FILE")]
    solution: PathBuf,
    /// Print the full JSON report instead of the summary.
    #[arg(long)]
    json: bool,
}

/// Runs the subcommand.
pub fn run(args: EvaluateArgs) -> anyhow::Result<ExitCode> {
    let model = args.scenario.model()?;
    // A solution.json of a run that did not finish (or was changed since) is refused.
    skyisles_output::dir::check_file(&args.solution).map_err(|e| input_error(format!("--solution: {e}")))?;
    let solution = read_solution(&args.solution, &model)?;
    let report = model.evaluate(&solution);
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print!("{}", summary(&report));
    }
    Ok(ExitCode::SUCCESS)
}

/// The readable summary: totals, slacks and a per-slot table.
pub fn summary(r: &Report) -> String {
    let mut out = String::new();
    let verdict = if r.feasible { "feasible" } else { "INFEASIBLE" };
    out.push_str(&format!("delivered: {:.6} Mbit ({verdict}, violation {:.3e})\n", r.delivered_mbit, r.violation));
    out.push_str(&format!(
        "totals: D_u {:.6} Mbit, E_h {:.6e} J, E_con {:.6e} J (E_fly {:.6e} J)\n",
        r.totals.bits_u * 1e-6,
        r.totals.e_harvest_j,
        r.totals.e_consumed_j,
        r.totals.e_fly_j
    ));
    out.push_str("slack (≥ 0 holds):\n");
    for (name, value, scale, unit) in [
        ("relay", r.slack.relay, r.slack_scale.relay, "bit"),
        ("demand", r.slack.demand, r.slack_scale.demand, "bit"),
        ("energy", r.slack.energy, r.slack_scale.energy, "J"),
        ("speed", r.slack.speed, r.slack_scale.speed, "m"),
    ] {
        let mark = if value >= -skyisles_model::FEASIBILITY_TOLERANCE * scale { "ok" } else { "VIOLATED" };
        out.push_str(&format!("  {name:<7} {value:>+14.6e} {unit:<3} {mark}\n"));
    }
    out.push_str(&format!(
        "{:>4} {:>6} {:>8} {:>8} {:>8} {:>10} {:>10} {:>10} {:>11} {:>11}\n",
        "slot", "delta", "V m/s", "d_su m", "d_du m", "zeta", "R_d Mb/s", "D_d Mbit", "E_h J", "E_con J"
    ));
    let t = &r.slots;
    for i in 0..t.delta.len() {
        out.push_str(&format!(
            "{:>4} {:>6.3} {:>8.3} {:>8.3} {:>8.3} {:>10.7} {:>10.4} {:>10.5} {:>11.4e} {:>11.4e}\n",
            i + 1,
            t.delta[i],
            t.speed_mps[i],
            t.d_su_m[i],
            t.d_du_m[i],
            t.zeta[i],
            t.rate_d_bps[i] * 1e-6,
            t.bits_d[i] * 1e-6,
            t.e_harvest_j[i],
            t.e_fly_j[i] + t.e_back_j[i] + t.e_cache_j[i],
        ));
    }
    out
}
