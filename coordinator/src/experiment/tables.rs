//! The tables of an experiment: one row per run (`runs.csv`) and the summary per
//! metric, point and method (`summary.csv`), and the lookups the claims and plots use.

use std::collections::BTreeMap;
use std::path::Path;

use serde::Serialize;
use skyisles_output::table::{display, finite_or_empty, write_csv};

use super::definition::{Experiment, Method, Metric};
use super::stats::Summary;

/// One finished run, as `runs.csv` lists it.
#[derive(Debug, Clone, PartialEq)]
pub struct RunRow {
    /// Index of the swept value.
    pub point: usize,
    /// The swept value, in the sweep's unit.
    pub x: f64,
    /// The method.
    pub method: Method,
    /// The run seed.
    pub seed: u64,
    /// Σ D_d of the best solution [Mbit], feasible or not.
    pub delivered_mbit: f64,
    /// Whether it is feasible.
    pub feasible: bool,
    /// Generations (BCD: outer iterations).
    pub generations: u64,
    /// Generation at which the final best was reached.
    pub generations_to_best: u64,
    /// Evaluations (BCD: convex solves).
    pub evaluations: u64,
    /// Wall time [s].
    pub wall_time_s: f64,
    /// The run's directory name under `runs/`.
    pub run: String,
}

impl RunRow {
    /// The run's value of a metric. An infeasible plan cannot be flown, so it
    /// delivers nothing: 0 Mbit.
    pub fn metric(&self, m: Metric) -> f64 {
        let delivered = if self.feasible { self.delivered_mbit } else { 0.0 };
        match m {
            Metric::DeliveredMbit => delivered,
            Metric::WallTimeS => self.wall_time_s,
            Metric::MbitPerGeneration => delivered / self.generations_to_best.max(1) as f64,
        }
    }
}

/// The metrics every summary covers.
pub const METRICS: [Metric; 3] = [Metric::DeliveredMbit, Metric::WallTimeS, Metric::MbitPerGeneration];

/// Summaries by (metric, point, method), with the feasible count.
#[derive(Debug, Clone, Default)]
pub struct SummaryTable {
    cells: BTreeMap<(&'static str, usize, Method), (Summary, usize)>,
}

impl SummaryTable {
    /// The summaries of `rows`.
    pub fn of(rows: &[RunRow]) -> SummaryTable {
        let mut groups: BTreeMap<(usize, Method), Vec<&RunRow>> = BTreeMap::new();
        for r in rows {
            groups.entry((r.point, r.method)).or_default().push(r);
        }
        let mut cells = BTreeMap::new();
        for ((point, method), rs) in groups {
            let feasible = rs.iter().filter(|r| r.feasible).count();
            for m in METRICS {
                let values: Vec<f64> = rs.iter().map(|r| r.metric(m)).collect();
                cells.insert((m.name(), point, method), (Summary::of(&values), feasible));
            }
        }
        SummaryTable { cells }
    }

    /// The summary of a cell, if it has runs.
    pub fn get(&self, metric: Metric, point: usize, method: Method) -> Option<&Summary> {
        self.cells.get(&(metric.name(), point, method)).map(|c| &c.0).filter(|s| s.n > 0)
    }

    /// The mean of a cell, if it has runs.
    pub fn mean(&self, metric: Metric, point: usize, method: Method) -> Option<f64> {
        self.get(metric, point, method).map(|s| s.mean)
    }

    /// Feasible runs of a cell.
    pub fn feasible(&self, point: usize, method: Method) -> usize {
        self.cells.get(&(Metric::DeliveredMbit.name(), point, method)).map_or(0, |c| c.1)
    }
}

/// `runs.csv`'s header.
pub const RUNS_HEADER: [&str; 11] = [
    "point",
    "x",
    "method",
    "seed",
    "delivered_mbit",
    "feasible",
    "generations",
    "generations_to_best",
    "evaluations",
    "wall_time_s",
    "run",
];
/// `summary.csv`'s header.
pub const SUMMARY_HEADER: [&str; 13] = [
    "metric",
    "point",
    "x",
    "method",
    "n",
    "n_feasible",
    "mean",
    "std",
    "min",
    "max",
    "ci95_half",
    "ci95_low",
    "ci95_high",
];

/// A line of `runs.csv`.
#[derive(Serialize)]
struct RunsLine<'a> {
    point: String,
    #[serde(serialize_with = "display")]
    x: f64,
    method: &'a str,
    seed: u64,
    #[serde(serialize_with = "display")]
    delivered_mbit: f64,
    feasible: bool,
    generations: u64,
    generations_to_best: u64,
    evaluations: u64,
    #[serde(serialize_with = "display")]
    wall_time_s: f64,
    run: &'a str,
}

/// A line of `summary.csv`; non-finite statistics are empty fields.
#[derive(Serialize)]
struct SummaryLine<'a> {
    metric: &'a str,
    point: String,
    #[serde(serialize_with = "display")]
    x: f64,
    method: &'a str,
    n: usize,
    n_feasible: usize,
    #[serde(serialize_with = "finite_or_empty")]
    mean: f64,
    #[serde(serialize_with = "finite_or_empty")]
    std: f64,
    #[serde(serialize_with = "finite_or_empty")]
    min: f64,
    #[serde(serialize_with = "finite_or_empty")]
    max: f64,
    #[serde(serialize_with = "finite_or_empty")]
    ci95_half: f64,
    #[serde(serialize_with = "finite_or_empty")]
    ci95_low: f64,
    #[serde(serialize_with = "finite_or_empty")]
    ci95_high: f64,
}

/// Writes `runs.csv`.
pub fn write_runs(path: &Path, experiment: &Experiment, rows: &[RunRow]) -> anyhow::Result<()> {
    let lines = rows.iter().map(|r| RunsLine {
        point: experiment.sweep.point_label(r.x),
        x: r.x,
        method: r.method.name(),
        seed: r.seed,
        delivered_mbit: r.delivered_mbit,
        feasible: r.feasible,
        generations: r.generations,
        generations_to_best: r.generations_to_best,
        evaluations: r.evaluations,
        wall_time_s: r.wall_time_s,
        run: &r.run,
    });
    Ok(write_csv(path, &RUNS_HEADER, lines)?)
}

/// Writes `summary.csv`: every metric, point and method that has runs.
pub fn write_summary(path: &Path, experiment: &Experiment, table: &SummaryTable) -> anyhow::Result<()> {
    let mut lines = Vec::new();
    for m in METRICS {
        for (point, &x) in experiment.sweep.values.iter().enumerate() {
            for &method in &experiment.methods {
                let Some(s) = table.get(m, point, method) else { continue };
                lines.push(SummaryLine {
                    metric: m.name(),
                    point: experiment.sweep.point_label(x),
                    x,
                    method: method.name(),
                    n: s.n,
                    n_feasible: table.feasible(point, method),
                    mean: s.mean,
                    std: s.std,
                    min: s.min,
                    max: s.max,
                    ci95_half: s.ci95,
                    ci95_low: s.ci_low(),
                    ci95_high: s.ci_high(),
                });
            }
        }
    }
    Ok(write_csv(path, &SUMMARY_HEADER, lines)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(point: usize, method: Method, seed: u64, mbit: f64, feasible: bool, to_best: u64) -> RunRow {
        RunRow {
            point,
            x: point as f64,
            method,
            seed,
            delivered_mbit: mbit,
            feasible,
            generations: 10,
            generations_to_best: to_best,
            evaluations: 100,
            wall_time_s: 0.5 + seed as f64,
            run: String::new(),
        }
    }

    #[test]
    fn infeasible_runs_count_as_nothing_delivered() {
        let rows = [
            row(0, Method::Ga, 0, 30.0, true, 5),
            row(0, Method::Ga, 1, 40.0, false, 0),
            row(0, Method::Ga, 2, 24.0, true, 0),
        ];
        let t = SummaryTable::of(&rows);
        let s = t.get(Metric::DeliveredMbit, 0, Method::Ga).unwrap();
        assert_eq!((s.n, s.mean, s.min, s.max), (3, 18.0, 0.0, 30.0));
        assert_eq!(t.feasible(0, Method::Ga), 2);
        // 30/5, 0, 24/max(0, 1).
        assert_eq!(t.mean(Metric::MbitPerGeneration, 0, Method::Ga), Some(10.0));
        assert_eq!(t.mean(Metric::WallTimeS, 0, Method::Ga), Some(1.5));
        assert_eq!(t.mean(Metric::DeliveredMbit, 0, Method::Pso), None);
    }

    #[test]
    fn the_written_headers_are_the_row_types_field_names() {
        let runs = RunsLine {
            point: "36 dBW".into(),
            x: 36.0,
            method: "ga",
            seed: 0,
            delivered_mbit: 1.0,
            feasible: true,
            generations: 1,
            generations_to_best: 1,
            evaluations: 1,
            wall_time_s: 1.0,
            run: "r",
        };
        assert_eq!(skyisles_output::table::header_of(&runs).unwrap(), RUNS_HEADER.join(","));
        let summary = SummaryLine {
            metric: "delivered_mbit",
            point: "36 dBW".into(),
            x: 36.0,
            method: "ga",
            n: 1,
            n_feasible: 1,
            mean: 1.0,
            std: f64::NAN,
            min: 1.0,
            max: 1.0,
            ci95_half: f64::NAN,
            ci95_low: f64::NAN,
            ci95_high: f64::NAN,
        };
        assert_eq!(skyisles_output::table::header_of(&summary).unwrap(), SUMMARY_HEADER.join(","));
    }
}
