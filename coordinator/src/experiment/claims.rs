//! Checking the seed's claims against our summaries. Each claim of an experiment file
//! names a check (definition.rs, [`Check`]); the verdict and the numbers behind it are
//! computed here from the summary table, never written by hand.
//!
//! A comparison of means (`greater`) agrees or disagrees only when every pair it
//! compares differs by more than the pair's combined 95 % CI half-width
//! (√(h_a² + h_b²)); when a pair that decides the verdict lies within it, the verdict
//! is "within the CIs": more seeds may go either way.
//!
//! The seed's BCD is Tran's as published, so the claims name `bcd-tran`; a claim that
//! does is also checked with our `bcd` in its place when the experiment runs it, and the
//! report states both verdicts.

use super::definition::{Check, Claim, Direction, Experiment, Method, Metric, Points};
use super::stats::linear_fit;
use super::tables::SummaryTable;
use skyisles_output::RunResult;

/// The outcome of a check.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    /// Our numbers show what the seed says.
    Agrees,
    /// They do not.
    Disagrees,
    /// The means lean one way, but by less than the 95 % confidence intervals.
    WithinCi,
    /// There are no numbers to check it with (a method was not run or failed).
    NotTested,
}

impl Status {
    /// The word in the report.
    pub fn word(self) -> &'static str {
        match self {
            Status::Agrees => "agrees",
            Status::Disagrees => "disagrees",
            Status::WithinCi => "within the CIs",
            Status::NotTested => "not tested",
        }
    }
}

/// A claim's verdict.
#[derive(Debug, Clone)]
pub struct Verdict {
    /// The claim, as the seed makes it.
    pub text: String,
    /// The outcome.
    pub status: Status,
    /// The numbers behind it.
    pub evidence: String,
    /// For a claim naming Tran's BCD (`bcd-tran`) in an experiment that also runs ours
    /// (`bcd`): the outcome and numbers with ours in its place.
    pub against_ours: Option<(Status, String)>,
}

/// The best run of each point and method (for trajectory checks).
pub type BestRuns = Vec<(usize, Method, RunResult)>;

/// Checks one claim.
pub fn check(experiment: &Experiment, claim: &Claim, table: &SummaryTable, best: &BestRuns) -> Verdict {
    let (status, evidence) = outcome(experiment, claim, &claim.check, table, best);
    let against_ours = (claim.check.methods().contains(&Method::BcdTran) && experiment.methods.contains(&Method::Bcd))
        .then(|| outcome(experiment, claim, &claim.check.replacing(Method::BcdTran, Method::Bcd), table, best));
    Verdict { text: claim.text.clone(), status, evidence, against_ours }
}

fn outcome(
    experiment: &Experiment,
    claim: &Claim,
    check: &Check,
    table: &SummaryTable,
    best: &BestRuns,
) -> (Status, String) {
    let plot = experiment.plot(claim.plot.as_deref());
    let metric = plot.metric;
    match check {
        Check::Trend { methods, direction, linear } => trend(experiment, table, metric, methods, *direction, *linear),
        Check::Greater { a, b, points } => greater(experiment, table, metric, a, b, *points),
        Check::Highest { method, among } => {
            let among = if among.is_empty() { experiment.plot_methods(plot) } else { among.clone() };
            highest(experiment, table, metric, *method, &among)
        }
        Check::TransmitsNearUser { methods } => transmits_near_user(experiment, best, methods),
    }
}

fn fmt(v: f64) -> String {
    if v == 0.0 {
        "0".to_string()
    } else if v.abs() >= 100.0 {
        format!("{v:.1}")
    } else if v.abs() >= 0.1 {
        format!("{v:.3}")
    } else {
        format!("{v:.3e}")
    }
}

/// The means of a method at every point, if it has runs at all of them.
fn means(experiment: &Experiment, table: &SummaryTable, metric: Metric, method: Method) -> Option<Vec<f64>> {
    (0..experiment.sweep.values.len()).map(|p| table.mean(metric, p, method)).collect()
}

fn trend(
    experiment: &Experiment,
    table: &SummaryTable,
    metric: Metric,
    methods: &[Method],
    direction: Direction,
    linear: bool,
) -> (Status, String) {
    let x = &experiment.sweep.values;
    let mut parts = Vec::new();
    let mut missing = Vec::new();
    let mut all_ok = true;
    let mut tested = 0;
    for &m in methods {
        let Some(y) = means(experiment, table, metric, m) else {
            missing.push(m.label());
            continue;
        };
        tested += 1;
        let sign = if direction == Direction::Rising { 1.0 } else { -1.0 };
        let steps = y.windows(2).filter(|w| sign * (w[1] - w[0]) > 0.0).count();
        let need = (2 * (y.len() - 1)).div_ceil(3);
        let (slope, r2) = linear_fit(x, &y);
        let ok = sign * (y[y.len() - 1] - y[0]) > 0.0 && steps >= need && (!linear || r2 >= 0.9);
        all_ok &= ok;
        parts.push(format!(
            "{} {} → {} ({}/{} steps {}, slope {}/unit, R² {:.2}){}",
            m.label(),
            fmt(y[0]),
            fmt(y[y.len() - 1]),
            steps,
            y.len() - 1,
            if direction == Direction::Rising { "up" } else { "down" },
            fmt(slope),
            r2,
            if ok { "" } else { " ✗" }
        ));
    }
    if !missing.is_empty() {
        parts.push(format!("no results for {}", missing.join(", ")));
    }
    let status = if tested == 0 {
        Status::NotTested
    } else if all_ok {
        Status::Agrees
    } else {
        Status::Disagrees
    };
    (status, parts.join("; "))
}

/// The indices of the selected points, by swept value.
fn select(experiment: &Experiment, points: Points) -> Vec<usize> {
    let v = &experiment.sweep.values;
    let mut idx: Vec<usize> = (0..v.len()).collect();
    idx.sort_by(|&a, &b| v[a].total_cmp(&v[b]));
    let third = v.len().div_ceil(3).max(1);
    match points {
        Points::All => idx,
        Points::Low => idx[..third].to_vec(),
        Points::High => idx[idx.len() - third..].to_vec(),
    }
}

fn greater(
    experiment: &Experiment,
    table: &SummaryTable,
    metric: Metric,
    a: &[Method],
    b: &[Method],
    points: Points,
) -> (Status, String) {
    let sel = select(experiment, points);
    let at: Vec<String> = sel.iter().map(|&p| experiment.sweep.point_label(experiment.sweep.values[p])).collect();
    // Mean over the selected points, and the mean CI half-width there.
    let avg = |m: Method| -> Option<(f64, f64)> {
        let cells: Option<Vec<_>> = sel.iter().map(|&p| table.get(metric, p, m)).collect();
        let cells = cells?;
        let mean = cells.iter().map(|s| s.mean).sum::<f64>() / cells.len() as f64;
        let ci = cells.iter().map(|s| if s.ci95.is_finite() { s.ci95 } else { 0.0 }).sum::<f64>() / cells.len() as f64;
        Some((mean, ci))
    };
    let mut parts = Vec::new();
    let mut missing = Vec::new();
    let (mut clearly_wrong, mut unclear) = (false, false);
    let mut tested = 0;
    for &x in a {
        for &y in b {
            match (avg(x), avg(y)) {
                (Some((ma, ca)), Some((mb, cb))) => {
                    tested += 1;
                    let ok = ma > mb;
                    let clear = (ma - mb).abs() > (ca * ca + cb * cb).sqrt();
                    clearly_wrong |= !ok && clear;
                    unclear |= !clear;
                    parts.push(format!(
                        "{} {} {} {} {}{}",
                        x.label(),
                        fmt(ma),
                        if ok { ">" } else { "≤" },
                        y.label(),
                        fmt(mb),
                        if clear { "" } else { " (within the 95 % CIs)" }
                    ));
                }
                (ra, rb) => {
                    for (r, m) in [(ra, x), (rb, y)] {
                        if r.is_none() && !missing.contains(&m.label()) {
                            missing.push(m.label());
                        }
                    }
                }
            }
        }
    }
    let mut evidence = format!("{}, mean over {}", parts.join("; "), at.join(", "));
    if !missing.is_empty() {
        evidence.push_str(&format!("; no results for {}", missing.join(", ")));
    }
    // One clear counter-example decides; otherwise any pair within its CIs leaves the
    // claim open.
    let status = if tested == 0 {
        Status::NotTested
    } else if clearly_wrong {
        Status::Disagrees
    } else if unclear {
        Status::WithinCi
    } else {
        Status::Agrees
    };
    (status, evidence)
}

fn highest(
    experiment: &Experiment,
    table: &SummaryTable,
    metric: Metric,
    method: Method,
    among: &[Method],
) -> (Status, String) {
    let n = experiment.sweep.values.len();
    let mut wins = 0;
    let mut tested = 0;
    let mut leaders = Vec::new();
    for p in 0..n {
        let best =
            among.iter().filter_map(|&m| table.mean(metric, p, m).map(|v| (m, v))).max_by(|a, b| a.1.total_cmp(&b.1));
        let Some((leader, v)) = best else { continue };
        if table.mean(metric, p, method).is_none() {
            continue;
        }
        tested += 1;
        wins += (leader == method) as usize;
        leaders.push(format!(
            "{}: {} {}",
            experiment.sweep.point_label(experiment.sweep.values[p]),
            leader.label(),
            fmt(v)
        ));
    }
    if tested == 0 {
        return (Status::NotTested, format!("no results for {}", method.label()));
    }
    let status = if 2 * wins >= tested { Status::Agrees } else { Status::Disagrees };
    (status, format!("{} highest at {wins} of {tested} points (leaders: {})", method.label(), leaders.join("; ")))
}

fn transmits_near_user(experiment: &Experiment, best: &BestRuns, methods: &[Method]) -> (Status, String) {
    let mut parts = Vec::new();
    let mut all_ok = true;
    let mut tested = 0;
    for (point, method, r) in best {
        if !methods.is_empty() && !methods.contains(method) {
            continue;
        }
        let s = &r.report.slots;
        let (mut near_user, mut near_gbs) = (Vec::new(), Vec::new());
        for i in 0..s.delta.len() {
            if s.d_du_m[i] < s.d_su_m[i] { near_user.push(s.delta[i]) } else { near_gbs.push(s.delta[i]) }
        }
        let mean = |v: &[f64]| if v.is_empty() { f64::NAN } else { v.iter().sum::<f64>() / v.len() as f64 };
        let (u, g) = (mean(&near_user), mean(&near_gbs));
        if !(u.is_finite() && g.is_finite()) {
            continue;
        }
        tested += 1;
        let ok = u > g;
        all_ok &= ok;
        parts.push(format!(
            "{} {}: mean δ {:.2} over {} slots nearer the user vs {:.2} over {} nearer the GBS{}",
            experiment.sweep.point_label(experiment.sweep.values[*point]),
            method.label(),
            u,
            near_user.len(),
            g,
            near_gbs.len(),
            if ok { "" } else { " ✗" }
        ));
    }
    let status = if tested == 0 {
        Status::NotTested
    } else if all_ok {
        Status::Agrees
    } else {
        Status::Disagrees
    };
    (status, if parts.is_empty() { "no feasible best runs".into() } else { parts.join("; ") })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiment::definition;
    use crate::experiment::tables::RunRow;

    const FILE: &str = r#"
id = "t"
methods = ["ga", "ipso", "bcd", "bcd-tran"]
[sweep]
key = "power.p_wpt_w"
unit = "dBW"
values = [30, 35, 40]
label = "P"
[profile.quick]
seeds = 2
generations = 1
stagnation = 0
population = 2
constraints = "feasibility"
[[claim]]
text = "rising"
check = "trend"
methods = ["ga", "ipso"]
direction = "rising"
linear = true
[[claim]]
text = "ipso above ga at low power"
check = "greater"
a = ["ipso"]
b = ["ga"]
points = "low"
[[claim]]
text = "ga above ipso at high power"
check = "greater"
a = ["ga"]
b = ["ipso"]
points = "high"
[[claim]]
text = "ga highest"
check = "highest"
method = "ga"
[[claim]]
text = "pso below ga"
check = "greater"
a = ["ga"]
b = ["pso"]
[[claim]]
text = "ga above bcd"
check = "greater"
a = ["ga"]
b = ["bcd-tran"]
"#;

    fn experiment() -> Experiment {
        let path = std::env::temp_dir().join(format!(
            "skyisles-claims-{}-{:?}.toml",
            std::process::id(),
            std::thread::current().id()
        ));
        std::fs::write(&path, FILE).unwrap();
        let e = definition::load(std::slice::from_ref(&path), "quick").unwrap().remove(0);
        std::fs::remove_file(path).unwrap();
        e
    }

    fn rows(means: &[(Method, [f64; 3])]) -> Vec<RunRow> {
        rows_spread(means, 0.5)
    }

    /// Two seeds per point, `spread` below and above the mean: with two runs the 95 %
    /// CI half-width is t_{0.975, 1} × spread = 12.7 × spread.
    fn rows_spread(means: &[(Method, [f64; 3])], spread: f64) -> Vec<RunRow> {
        let mut out = Vec::new();
        for &(method, m) in means {
            for (point, &v) in m.iter().enumerate() {
                for (seed, d) in [(0, -spread), (1, spread)] {
                    out.push(RunRow {
                        point,
                        x: 30.0 + 5.0 * point as f64,
                        method,
                        seed,
                        delivered_mbit: v + d,
                        feasible: true,
                        generations: 1,
                        generations_to_best: 1,
                        evaluations: 1,
                        wall_time_s: 1.0,
                        run: String::new(),
                    });
                }
            }
        }
        out
    }

    fn verdicts(means: &[(Method, [f64; 3])], spread: f64) -> Vec<Status> {
        let e = experiment();
        let table = SummaryTable::of(&rows_spread(means, spread));
        e.claims.iter().map(|c| check(&e, c, &table, &Vec::new()).status).collect()
    }

    #[test]
    fn verdicts_follow_the_numbers() {
        use Status::*;
        // GA 10, 20, 30 (linear); IPSO 12, 18, 25: IPSO ahead at 30 dBW, GA at 40 dBW,
        // GA highest at 2 of 3 points; no PSO or BCD runs. Spread 0.05: CIs of ±0.64.
        let v = verdicts(&[(Method::Ga, [10.0, 20.0, 30.0]), (Method::Ipso, [12.0, 18.0, 25.0])], 0.05);
        assert_eq!(v, [Agrees, Agrees, Agrees, Agrees, NotTested, NotTested]);
        // The opposite ordering, and a non-monotone IPSO.
        let v = verdicts(&[(Method::Ga, [12.0, 20.0, 24.0]), (Method::Ipso, [10.0, 30.0, 25.0])], 0.05);
        assert_eq!(v, [Disagrees, Disagrees, Disagrees, Disagrees, NotTested, NotTested]);
        // The first means with spread 0.5 (CIs of ±6.4): the differences of 2 and 5 lie
        // within them, so the comparisons are open; the trend and the ranking are not
        // comparisons of intervals and stay as they were.
        let v = verdicts(&[(Method::Ga, [10.0, 20.0, 30.0]), (Method::Ipso, [12.0, 18.0, 25.0])], 0.5);
        assert_eq!(v, [Agrees, WithinCi, WithinCi, Agrees, NotTested, NotTested]);
        // A clear counter-example decides even beside a pair within its CIs.
        let v = verdicts(
            &[(Method::Ga, [10.0, 20.0, 30.0]), (Method::Ipso, [12.0, 18.0, 25.0]), (Method::BcdTran, [50.0; 3])],
            0.5,
        );
        assert_eq!(v[5], Disagrees);
    }

    #[test]
    fn a_claim_naming_tran_s_bcd_is_also_judged_against_ours() {
        let e = experiment();
        let table = SummaryTable::of(&rows_spread(
            &[(Method::Ga, [10.0, 20.0, 30.0]), (Method::BcdTran, [5.0; 3]), (Method::Bcd, [40.0; 3])],
            0.05,
        ));
        let v = check(&e, &e.claims[5], &table, &Vec::new());
        assert_eq!(v.status, Status::Agrees, "{}", v.evidence);
        assert!(v.evidence.contains("BCD (Tran) 5.000"), "{}", v.evidence);
        let (ours, evidence) = v.against_ours.clone().expect("the experiment runs our BCD too");
        assert_eq!(ours, Status::Disagrees, "{evidence}");
        assert!(evidence.contains("GA 20.000 ≤ BCD (ours) 40.000"), "{evidence}");
        // A claim that names neither has no second verdict.
        assert!(check(&e, &e.claims[1], &table, &Vec::new()).against_ours.is_none());
        // The report states both.
        let text = crate::experiment::report::section(&e, &table, &[], &[v], &[]);
        assert!(text.contains("- **agrees** — ga above bcd: GA 20.000 > BCD (Tran) 5.000"), "{text}");
        assert!(text.contains("Against our BCD (`bcd`) in its place: **disagrees** — GA 20.000 ≤ BCD (ours) 40.000"));
    }

    #[test]
    fn the_report_says_what_the_island_model_adds() {
        let mut e = experiment();
        let table = SummaryTable::of(&rows(&[
            (Method::Ga, [10.0, 20.0, 30.0]),
            (Method::Ipso, [12.0, 18.0, 24.0]),
            (Method::BcdTran, [19.0; 3]),
            (Method::Bcd, [21.0; 3]),
            (Method::Islands, [21.0, 21.0, 21.0]),
        ]));
        let text = crate::experiment::report::section(&e, &table, &[], &[], &[]);
        assert!(!text.contains("What the island model adds"), "not without the method: {text}");
        e.methods.push(Method::Islands);
        let text = crate::experiment::report::section(&e, &table, &[], &[], &[]);
        // GA's mean (20) is the seed's best; 21 is +5 % over it, +10.53 % over Tran's, +0 % over ours.
        assert!(
            text.contains(
                "21.000 Mbit, +5.00 % over GA (20.000), +10.53 % over BCD (Tran) (19.000), +0.00 % over BCD (ours) (21.000)"
            ),
            "{text}"
        );
    }

    #[test]
    fn evidence_names_the_numbers_and_the_points() {
        let e = experiment();
        let table = SummaryTable::of(&rows(&[(Method::Ga, [10.0, 20.0, 30.0]), (Method::Ipso, [12.0, 18.0, 25.0])]));
        let v = check(&e, &e.claims[1], &table, &Vec::new());
        assert_eq!(v.evidence, "IPSO 12.000 > GA 10.000 (within the 95 % CIs), mean over 30 dBW");
        let v = check(&e, &e.claims[0], &table, &Vec::new());
        assert!(
            v.evidence.starts_with("GA 10.000 → 30.000 (2/2 steps up, slope 2.000/unit, R² 1.00)"),
            "{}",
            v.evidence
        );
        let v = check(&e, &e.claims[4], &table, &Vec::new());
        assert!(v.evidence.contains("no results for PSO"), "{}", v.evidence);
    }
}
