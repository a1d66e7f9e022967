//! `skyisles evaluate`: the exact evaluation of a solution file, and a batch mode that
//! evaluates genomes read line by line (a co-process for other optimizers).

use clap::{ArgGroup, Args};
use std::io::{BufRead, Write};
use std::path::PathBuf;
use std::process::ExitCode;

use skyisles_model::{Model, Report};

use crate::inputs::{GeneFormat, GenomeLine, ScenarioArgs, input_error, read_solution};

/// Evaluate a solution file, or genomes read line by line, against a scenario.
#[derive(Debug, Args)]
#[command(group(ArgGroup::new("what").required(true).args(["solution", "genomes", "genome_info"])))]
pub struct EvaluateArgs {
    #[command(flatten)]
    scenario: ScenarioArgs,
    /// Solution file (JSON): {"waypoints": [[x, y], …], "delta": [δ_1, …]}, or a run's
    /// folder (its solution.json). A run's solution names its scenario, which is used when
    /// no scenario flag is given; flags that give another scenario are refused.
    #[arg(long, value_name = "FILE|DIR")]
    solution: Option<PathBuf>,
    /// Print the full JSON report instead of the summary (with --solution).
    #[arg(long, conflicts_with_all = ["genomes", "genome_info"])]
    json: bool,
    /// Evaluate genomes, one per line: 3N − 2 whitespace-separated numbers in [0, 1]
    /// (docs/model.md §8). Each line's answer, `<delivered Mbit> <violation> <feasible 0|1>`,
    /// is the fitness the islands use, written and flushed before the next line is read.
    /// `-` reads standard input. A bad line is refused naming its number (exit 2); the
    /// end of the input ends the command (exit 0).
    #[arg(long, value_name = "FILE|-")]
    genomes: Option<PathBuf>,
    /// With --genomes: apply the model's speed repair to each genome first, and append
    /// the repaired genome's 3N − 2 values to its answer (in --gene-format).
    #[arg(long, conflicts_with_all = ["solution", "genome_info"])]
    repair: bool,
    /// With --genomes: how the genes are written; `bits` is each value's 16-hex-digit
    /// IEEE-754 bit pattern (what `f64::to_bits` gives), exact and much cheaper for the
    /// writer than decimal text. The answers' three values are decimal either way.
    #[arg(long, value_enum, value_name = "FORMAT", default_value = "decimal", conflicts_with_all = ["solution", "genome_info"])]
    gene_format: GeneFormat,
    /// Print the scenario's genome shape as one line of JSON: `slots` (N), `genome_len`
    /// (3N − 2) and `straight_genome` (the straight path with every δ = 0.5).
    #[arg(long)]
    genome_info: bool,
}

/// Runs the subcommand.
pub fn run(args: EvaluateArgs) -> anyhow::Result<ExitCode> {
    if let Some(path) = &args.solution {
        let (solution, model) = read_solution(path, &args.scenario)?;
        let report = model.evaluate(&solution);
        if args.json {
            println!("{}", serde_json::to_string_pretty(&report)?);
        } else {
            print!("{}", summary(&report));
        }
        return Ok(ExitCode::SUCCESS);
    }
    let model = args.scenario.model()?;
    if args.genome_info {
        let info = serde_json::json!({
            "slots": model.slots(),
            "genome_len": model.genome_len(),
            "straight_genome": model.straight_genome(0.5),
        });
        println!("{info}");
        return Ok(ExitCode::SUCCESS);
    }
    let Some(source) = &args.genomes else {
        return Err(input_error("one of --solution, --genomes and --genome-info is needed"));
    };
    let out = std::io::stdout().lock();
    if source.as_os_str() == "-" {
        batch(&model, std::io::stdin().lock(), out, "stdin", args.gene_format, args.repair)?;
    } else {
        let file = std::fs::File::open(source)
            .map_err(|e| input_error(format!("--genomes {}: cannot read: {e}", source.display())))?;
        let source = source.display().to_string();
        batch(&model, std::io::BufReader::new(file), out, &source, args.gene_format, args.repair)?;
    }
    Ok(ExitCode::SUCCESS)
}

/// Evaluates every genome line of `input` with [`Model::fitness`] (after
/// [`Model::repair_genome`] when `repair`), answering each line on `out` before reading
/// the next. A bad line is an input error naming `source`, the line and the reason; the
/// lines before it have been answered.
fn batch(
    model: &Model,
    mut input: impl BufRead,
    mut out: impl Write,
    source: &str,
    format: GeneFormat,
    repair: bool,
) -> anyhow::Result<()> {
    let mut reader = GenomeLine::new(model.genome_len(), format);
    let mut answer = String::new();
    let mut line = 0usize;
    loop {
        line += 1;
        let Some(genome) =
            reader.next(&mut input).map_err(|e| input_error(format!("--genomes {source}: line {line}: {e}")))?
        else {
            return Ok(());
        };
        if repair {
            model.repair_genome(genome);
        }
        let f = model.fitness(genome);
        answer.clear();
        GeneFormat::Decimal.write(&mut answer, f.delivered_bits * 1e-6);
        answer.push(' ');
        GeneFormat::Decimal.write(&mut answer, f.violation);
        answer.push_str(if f.feasible { " 1" } else { " 0" });
        if repair {
            for &g in genome.iter() {
                answer.push(' ');
                format.write(&mut answer, g);
            }
        }
        answer.push('\n');
        out.write_all(answer.as_bytes()).and_then(|()| out.flush())?;
    }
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
        ("keep-out", r.slack.keep_out, r.slack_scale.keep_out, "m"),
    ] {
        if value == f64::INFINITY {
            continue; // no keep-out zone
        }
        let mark = if value >= -skyisles_model::FEASIBILITY_TOLERANCE * scale { "ok" } else { "VIOLATED" };
        out.push_str(&format!("  {name:<8} {value:>+14.6e} {unit:<3} {mark}\n"));
    }
    for (k, clear) in r.keep_out_clearance_m.iter().enumerate() {
        out.push_str(&format!("  keep-out zone {k}: smallest clearance {clear:+.6} m\n"));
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
