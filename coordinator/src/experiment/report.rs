//! `REPORT.md`: one section per experiment (its figures, its table, one line per claim
//! of the seed with our verdict), stored as `<id>/section.md` next to the figures so
//! that experiments run separately into the same directory end up in one report.

use std::fmt::Write as _;
use std::path::Path;

use super::claims::Verdict;
use super::definition::{Experiment, Method, Metric};
use super::tables::SummaryTable;
use skyisles_output::write_atomic;

/// Most missing runs a section names one by one.
const MISSING_NAMED: usize = 50;

/// The Markdown section of one experiment. `figures` are paths relative to the
/// report's directory.
pub fn section(
    experiment: &Experiment,
    table: &SummaryTable,
    figures: &[(String, String)],
    verdicts: &[Verdict],
    missing: &[String],
) -> String {
    let p = &experiment.profile;
    let mut s = String::new();
    let _ = writeln!(s, "## {}: {}\n", experiment.id, experiment.title);
    let methods: Vec<&str> = experiment.methods.iter().map(|m| m.label()).collect();
    let _ = writeln!(
        s,
        "Profile `{}`: {} seeds (BCD is deterministic: one run per point), at most {} generations, stop after {} without improvement, population {}, constraint handling `{}`, start `{}`; island hybrid `{}`. Swept `{}` over {}. Methods: {}.\n",
        experiment.profile_name,
        p.seeds,
        p.generations,
        p.stagnation,
        p.population,
        serde_json::to_value(p.constraints).ok().and_then(|v| v.as_str().map(str::to_string)).unwrap_or_default(),
        serde_json::to_value(p.init).ok().and_then(|v| v.as_str().map(str::to_string)).unwrap_or_default(),
        p.islands,
        experiment.sweep.key,
        experiment.sweep.values.iter().map(|v| experiment.sweep.point_label(*v)).collect::<Vec<_>>().join(", "),
        methods.join(", ")
    );
    if !missing.is_empty() {
        let _ = writeln!(
            s,
            "**{} runs are missing** from the tables (not run yet, failed — see the command's error output — or \
             still running; numbered as `skyisles experiment … --list` lists them): {}.\n",
            missing.len(),
            super::name_some(missing, MISSING_NAMED)
        );
    }
    for (caption, path) in figures {
        let _ = writeln!(s, "![{caption}]({path})\n");
    }
    let mut metrics: Vec<Metric> = experiment.plots.iter().map(|p| p.metric).collect();
    metrics.dedup();
    if !metrics.contains(&Metric::DeliveredMbit) {
        metrics.insert(0, Metric::DeliveredMbit);
    }
    for metric in metrics {
        let _ = writeln!(
            s,
            "{} ({}) — mean ± 95 % CI half-width (Student t), [min, max], feasible runs / runs:\n",
            metric.axis_label(),
            metric.definition()
        );
        let _ = write!(s, "| {} |", experiment.sweep.label);
        for m in &experiment.methods {
            let _ = write!(s, " {} |", m.label());
        }
        let _ = writeln!(s);
        let _ = writeln!(s, "|---|{}", "---|".repeat(experiment.methods.len()));
        for (point, &x) in experiment.sweep.values.iter().enumerate() {
            let _ = write!(s, "| {} |", experiment.sweep.point_label(x));
            for &m in &experiment.methods {
                let _ = write!(s, " {} |", cell(table, metric, point, m));
            }
            let _ = writeln!(s);
        }
        let _ = writeln!(s);
    }
    if !verdicts.is_empty() {
        let _ = writeln!(s, "Claims of the seed:\n");
        for v in verdicts {
            let _ = write!(s, "- **{}** — {}: {}", v.status.word(), v.text, v.evidence);
            if let Some((status, evidence)) = &v.against_ours {
                let _ = write!(s, ". Against our BCD (`bcd`) in its place: **{}** — {}", status.word(), evidence);
            }
            let _ = writeln!(s);
        }
        let _ = writeln!(s);
    }
    s
}

fn cell(table: &SummaryTable, metric: Metric, point: usize, m: Method) -> String {
    let Some(sm) = table.get(metric, point, m) else { return "—".into() };
    let digits = if metric == Metric::DeliveredMbit { 2 } else { 3 };
    let ci = if sm.ci95.is_finite() { format!(" ± {:.*}", digits, sm.ci95) } else { String::new() };
    format!(
        "{:.*}{ci} [{:.*}, {:.*}] {}/{}",
        digits,
        sm.mean,
        digits,
        sm.min,
        digits,
        sm.max,
        table.feasible(point, m),
        sm.n
    )
}

/// Writes `REPORT.md` in `out` from every `*/section.md` there, in name order.
pub fn write_report(out: &Path) -> anyhow::Result<()> {
    let mut sections: Vec<_> = std::fs::read_dir(out)?
        .filter_map(Result::ok)
        .map(|e| e.path().join("section.md"))
        .filter(|p| p.is_file())
        .collect();
    sections.sort();
    let mut text = String::from(
        "# Reproduction of the seed's numerical section\n\n\
         Chien, Quan, Shin, Nguyen, \"Metaheuristic Optimization of Trajectory and Dynamic Time Splitting for \
         UAV Communication Systems\", arXiv 2504.20425. Generated by `skyisles experiment`; every number and \
         verdict below is computed from the runs in `runs/` (tables: each figure's `runs.csv` and `summary.csv`). \
         An infeasible result counts as 0 Mbit delivered. A verdict compares means; \"within the 95 % CIs\" marks a \
         difference smaller than the intervals' combined half-width, which more seeds may overturn.\n\n",
    );
    for p in sections {
        text.push_str(&std::fs::read_to_string(&p)?);
    }
    Ok(write_atomic(&out.join("REPORT.md"), text.as_bytes())?)
}
