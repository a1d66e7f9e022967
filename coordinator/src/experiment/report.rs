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
        "Profile `{}`: {} seeds (BCD is deterministic: one run per point), at most {} generations, stop after {} without improvement, population {}, constraint handling `{}`, start `{}`{}. Swept `{}` over {}. Methods: {}.\n",
        experiment.profile_name,
        p.seeds,
        p.generations,
        p.stagnation,
        p.population,
        serde_json::to_value(p.constraints).ok().and_then(|v| v.as_str().map(str::to_string)).unwrap_or_default(),
        serde_json::to_value(p.init).ok().and_then(|v| v.as_str().map(str::to_string)).unwrap_or_default(),
        if experiment.methods.contains(&Method::Hybrid) {
            format!("; island hybrid `{}`", p.islands)
        } else {
            String::new()
        },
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
    if let Some(line) = what_islands_add(experiment, table) {
        let _ = writeln!(s, "{line}\n");
    }
    if !verdicts.is_empty() {
        let _ = writeln!(s, "{}\n", if experiment.of_seed { "Claims of the seed:" } else { "Claims:" });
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

/// The island model's delivered data against the others', as means over the points
/// where every method compared has results; None when the experiment has no `islands`.
fn what_islands_add(experiment: &Experiment, table: &SummaryTable) -> Option<String> {
    let methods = &experiment.methods;
    if !methods.contains(&Method::Islands) {
        return None;
    }
    let points = experiment.sweep.values.len();
    let mean_of = |m: Method| -> Option<f64> {
        let means: Vec<f64> =
            (0..points).map(|p| table.get(Metric::DeliveredMbit, p, m).map(|s| s.mean)).collect::<Option<_>>()?;
        Some(means.iter().sum::<f64>() / points as f64)
    };
    let islands = mean_of(Method::Islands)?;
    let versus =
        |m: Method| mean_of(m).map(|v| format!("{:+.2} % over {} ({v:.3})", 100.0 * (islands / v - 1.0), m.label()));
    let seed_best = [Method::Ga, Method::Ipso, Method::Pso]
        .into_iter()
        .filter(|m| methods.contains(m))
        .filter_map(|m| mean_of(m).map(|v| (m, v)))
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(m, _)| m);
    let parts: Vec<String> = seed_best
        .into_iter()
        .chain([Method::BcdTran, Method::Bcd, Method::Multistart].into_iter().filter(|m| methods.contains(m)))
        .filter_map(versus)
        .collect();
    Some(format!(
        "**What the island model adds** (`islands`, the default `skyisles run`; delivered data, mean over the {points} \
         points): {islands:.3} Mbit, {} (the best of the seed's metaheuristics first).",
        parts.join(", ")
    ))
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

/// What each method in `ran` runs, with the parameters the runner gives it, in the order
/// of [`Method`]. The population is left out of them: each section's profile sets it
/// (with the generation budget and the constraint handling).
fn methods(ran: &[Method]) -> String {
    let json = |mut v: serde_json::Value| {
        if let Some(o) = v.as_object_mut() {
            o.remove("population");
        }
        v.to_string()
    };
    let mut ran = ran.to_vec();
    ran.sort();
    ran.dedup();
    let entry = |m: Method| -> String {
        let what = match m {
            Method::Ga => {
                format!(
                    "the seed's Algorithm 1, one island: `{}`.",
                    json(serde_json::json!(skyisles_evolve::GaConfig::default()))
                )
            }
            Method::Ipso => format!(
                "the seed's Algorithm 2, one island, with the readings that reproduce its low-power result under its \
                 own fitness (R18): the Gaussian mutation applies to an evaluated copy of the global best, and a \
                 personal best moves to a position that is not worse: `{}`.",
                json(serde_json::json!(super::runner::experiment_ipso()))
            ),
            Method::Pso => format!(
                "the standard global-best PSO as the literature runs it (R7: inertia w = 0.7298, Clerc and \
                 Kennedy's χ; c1 = c2 = 1.5; each velocity bounded by half its gene's range; Bratton and Kennedy \
                 2007), one island: `{}`. pygmo's own `pso` on the same model is measured by `deploy/peers/` (R7 \
                 gives its value).",
                json(serde_json::json!(skyisles_evolve::PsoConfig::default()))
            ),
            Method::Bcd => format!(
                "block coordinate descent over the exact δ LP and the SCA trajectory block, with the joint δ step \
                 and multi-start: `{}`.",
                json(serde_json::json!(skyisles_bcd::BcdOptions::default()))
            ),
            Method::BcdTran => format!(
                "Tran et al.'s BCD as published (V-shaped start, the δ LP alternating with the SCA block, no joint \
                 step, one start); the claims that name BCD are judged against it, and against ours beside: `{}`.",
                json(serde_json::json!(skyisles_bcd::BcdOptions::tran()))
            ),
            Method::Hybrid => "the seed's GA and IPSO as two islands exchanging migrants (`skyisles run --islands \
                 ga:1,ipso:1` with the seed's δ genes and no polish)."
                .to_string(),
            Method::Islands => format!(
                "`skyisles run` as a user runs it on two cores (`--islands {}`: a GA island and a memetic island \
                 whose climbs of BCD's own starts (and at N ≤ 48 SLSQP's from the straight path), then of its \
                 best and of fresh starts join its population, docs/model.md §9.6), the exact split (§13), Deb's \
                 feasibility rules, the stall rule (the run stops once the last quarter of its time brought \
                 nothing) and the final polish from the islands' bests (BCD, then re-timing moves and at N ≤ 48 SLSQP; not in the \
                 seed).",
                skyisles_run::island_spec_for(2)
            ),
            Method::Multistart => "`skyisles run --algorithm multistart`, our BCD's blocks from 16 random starts \
                 drawn as the islands draw their initial members, the best feasible one kept (not in the seed)."
                .to_string(),
        };
        format!("- **{}**: {what}\n", m.label())
    };
    let mut text = format!(
        "## Methods\n\nReadings (R1–R18) are those of docs/model.md §7; methods revision {}. The population, \
         the generation budget and the constraint handling are each section's profile's.\n\n",
        super::runner::METHODS_REVISION
    );
    text.extend(ran.into_iter().map(entry));
    text.push('\n');
    text
}

/// Writes `REPORT.md` in `out` from every `*/section.md` there, in name order, with the
/// description of the methods in `ran`.
pub fn write_report(out: &Path, ran: &[Method]) -> anyhow::Result<()> {
    let mut sections: Vec<_> = std::fs::read_dir(out)?
        .filter_map(Result::ok)
        .map(|e| e.path().join("section.md"))
        .filter(|p| p.is_file())
        .collect();
    sections.sort();
    let sections: Vec<String> = sections.iter().map(std::fs::read_to_string).collect::<Result<_, _>>()?;
    let of_seed = sections.iter().any(|s| s.contains("Claims of the seed:"));
    let mut text = String::from(if of_seed {
        "# Reproduction of the seed's numerical section\n\n"
    } else {
        "# Experiments beyond the seed's numerical section\n\nThe seed: "
    });
    text.push_str(
        "Chien, Quan, Shin, Nguyen, \"Metaheuristic Optimization of Trajectory and Dynamic Time Splitting for \
         UAV Communication Systems\", arXiv 2504.20425. Generated by `skyisles experiment`; every number and \
         verdict below is computed from the runs in `runs/` (tables: each figure's `runs.csv` and `summary.csv`). \
         An infeasible result counts as 0 Mbit delivered. A verdict compares means; \"within the 95 % CIs\" marks a \
         difference smaller than the intervals' combined half-width, which more seeds may overturn.\n\n",
    );
    text.push_str(&methods(ran));
    for section in sections {
        text.push_str(&section);
    }
    Ok(write_atomic(&out.join("REPORT.md"), text.as_bytes())?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_method_list_describes_the_methods_run_and_no_other() {
        let text = methods(&[Method::Multistart, Method::Ga, Method::Islands, Method::Ga]);
        let entries: Vec<&str> = text.lines().filter(|l| l.trim_start().starts_with("- **")).collect();
        assert_eq!(entries.len(), 3, "{text}");
        assert!(entries.iter().all(|l| l.starts_with("- **")), "no entry indented: {text}");
        for (entry, label) in entries.iter().zip(["GA", "Islands (default)", "Multi-start BCD"]) {
            assert!(entry.starts_with(&format!("- **{label}**: ")), "{entry}");
        }
        assert!(!text.contains("IPSO") && !text.contains("Tran"), "{text}");
        assert!(text.contains(&format!("methods revision {}", super::super::runner::METHODS_REVISION)));
        assert!(!text.contains("\"population\""), "the profile's population, not a default one: {text}");
    }
}
