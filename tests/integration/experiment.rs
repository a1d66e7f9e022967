//! `skyisles experiment` and `skyisles plot` end to end: a tiny experiment (2 points ×
//! 2 methods × 2 seeds, a few generations) produces every table, figure and the report;
//! a second invocation runs nothing; the SVGs hold the expected series.

use crate::support::{Sandbox, Spawned, kill9, processes_with, run, shared_memory_of, wait_until};
use std::path::Path;
use std::time::Duration;

/// Two powers, GA and PSO (in-process islands, so the test needs neither the island
/// runtime nor the convex solver), two seeds, 15 generations of 12.
pub(crate) const TINY: &str = r#"
id = "tiny"
title = "Tiny sweep"
methods = ["ga", "pso"]

[sweep]
key = "power.p_wpt_w"
unit = "dBW"
values = [36, 40]
label = "P_WPT [dBW]"

[[plot]]
id = "tiny-rate"
title = "Tiny: delivered data"
metric = "delivered_mbit"

[[plot]]
id = "tiny-time"
title = "Tiny: computation time"
metric = "wall_time_s"

[profile.quick]
seeds = 2
generations = 15
stagnation = 0
population = 12
constraints = "feasibility"

[[claim]]
text = "Rate rises with power"
check = "trend"
methods = ["ga", "pso"]
direction = "rising"

[[claim]]
text = "BCD is below GA"
check = "greater"
a = ["ga"]
b = ["bcd"]
"#;

pub(crate) fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// Checks that `svg` is well-formed XML with an `<svg>` root: every tag closes in
/// order, attributes are quoted. Returns the element names in document order.
fn parse_svg(svg: &str) -> Vec<String> {
    let mut stack: Vec<String> = Vec::new();
    let mut names = Vec::new();
    let mut rest = svg;
    while let Some(open) = rest.find('<') {
        let after = &rest[open + 1..];
        let close = after.find('>').expect("a tag that never closes");
        let tag = &after[..close];
        rest = &after[close + 1..];
        if tag.starts_with('?') || tag.starts_with('!') {
            continue;
        }
        assert_eq!(tag.matches('"').count() % 2, 0, "unbalanced quotes in <{tag}>");
        if let Some(name) = tag.strip_prefix('/') {
            assert_eq!(stack.pop().as_deref(), Some(name.trim()), "mismatched </{name}>");
            continue;
        }
        let name = tag.split_whitespace().next().expect("a tag name").trim_end_matches('/').to_string();
        names.push(name.clone());
        if !tag.ends_with('/') {
            stack.push(name);
        }
    }
    assert!(stack.is_empty(), "unclosed elements {stack:?}");
    assert_eq!(names.first().map(String::as_str), Some("svg"));
    names
}

/// The trimmed contents of every `<text>` element.
fn svg_texts(svg: &str) -> Vec<String> {
    svg.split("<text")
        .skip(1)
        .filter_map(|t| Some(t[t.find('>')? + 1..t.find("</text>")?].trim().to_string()))
        .collect()
}

pub(crate) fn csv_rows(p: &Path) -> Vec<Vec<String>> {
    read(p).lines().skip(1).map(|l| l.split(',').map(str::to_string).collect()).collect()
}

#[test]
fn a_tiny_experiment_runs_end_to_end_and_resumes_without_new_runs() {
    let sb = Sandbox::new();
    let file = sb.write("tiny.toml", TINY);
    let first = run(sb.skyisles().arg("experiment").arg(&file).args(["--out", "out", "--jobs", "2"])).expect_code(0);
    assert!(first.stderr.contains("0 finished before, 8 to do"), "{}", first.stderr);
    let out = sb.path().join("out");

    // runs.csv: one row per point × method × seed, every run feasible at 36–40 dBW.
    let runs = csv_rows(&out.join("tiny/runs.csv"));
    assert_eq!(runs.len(), 8);
    assert!(read(&out.join("tiny/runs.csv")).starts_with(
        "point,x,method,seed,delivered_mbit,feasible,generations,generations_to_best,evaluations,wall_time_s,run\n"
    ));
    for r in &runs {
        assert_eq!(r[5], "true", "{r:?}");
        assert_eq!(r[6], "15", "generation budget: {r:?}");
        assert!(r[4].parse::<f64>().unwrap() > 20.0, "{r:?}");
        assert!(out.join("runs").join(&r[10]).join("result.json").is_file());
    }

    // summary.csv: per metric, point and method; n = 2, and the mean is the runs' mean.
    let summary = csv_rows(&out.join("tiny/summary.csv"));
    assert_eq!(summary.len(), 3 * 2 * 2);
    let ga36: Vec<f64> =
        runs.iter().filter(|r| r[0] == "36 dBW" && r[2] == "ga").map(|r| r[4].parse().unwrap()).collect();
    let row = summary.iter().find(|r| r[0] == "delivered_mbit" && r[1] == "36 dBW" && r[3] == "ga").unwrap();
    assert_eq!(row[4], "2");
    let mean: f64 = row[6].parse().unwrap();
    assert!((mean - (ga36[0] + ga36[1]) / 2.0).abs() < 1e-9, "{mean} vs {ga36:?}");

    // Figures: SVG and PNG of each plot; each SVG parses as XML-ish SVG and holds the
    // legend labels, axis titles, one polyline per method and error bars.
    for id in ["tiny-rate", "tiny-time"] {
        let svg = read(&out.join(format!("tiny/{id}.svg")));
        let elements = parse_svg(&svg);
        let texts = svg_texts(&svg);
        for text in ["GA", "PSO", "P_WPT [dBW]"] {
            assert!(texts.iter().any(|t| t == text), "{id} lacks {text}: {texts:?}");
        }
        // Per method: its line, its legend sample and 3 strokes per error bar at 2 points.
        let lines = elements.iter().filter(|e| *e == "polyline" || *e == "path" || *e == "line").count();
        assert!(lines >= 2 * (2 + 2 * 3), "{id}: {lines} line elements");
        // Point markers, a shape per method (GA circles, PSO triangles).
        let count = |name: &str| elements.iter().filter(|e| *e == name).count();
        assert!(count("circle") >= 2 && count("polygon") >= 2, "{id}: point markers {elements:?}");
        let png = std::fs::read(out.join(format!("tiny/{id}.png"))).unwrap();
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    }
    assert!(svg_texts(&read(&out.join("tiny/tiny-rate.svg"))).contains(&"Delivered data Σ D_d [Mbit]".to_string()));
    assert!(svg_texts(&read(&out.join("tiny/tiny-time.svg"))).contains(&"Computation time [s]".to_string()));

    // The report: the figure, the table and one verdict line per claim.
    let report = read(&out.join("REPORT.md"));
    assert!(report.contains("## tiny: Tiny sweep"));
    assert!(report.contains("![Tiny: delivered data](tiny/tiny-rate.png)"));
    assert!(report.contains("| 36 dBW |") && report.contains("| 40 dBW |"));
    assert!(report.contains("— Rate rises with power: GA "), "{report}");
    assert!(report.contains("- **not tested** — BCD is below GA"), "{report}");

    // Resume: nothing runs again, the tables are rebuilt identically.
    let before = read(&out.join("tiny/runs.csv"));
    let second = run(sb.skyisles().arg("experiment").arg(&file).args(["--out", "out"])).expect_code(0);
    assert!(second.stderr.contains("8 finished before, 0 to do"), "{}", second.stderr);
    assert_eq!(read(&out.join("tiny/runs.csv")), before);

    // A changed setting is a different run.
    let changed = sb.write("tiny2.toml", &TINY.replace("generations = 15", "generations = 16"));
    let third = run(sb.skyisles().arg("experiment").arg(&changed).args(["--out", "out", "--no-run"])).expect_code(0);
    assert!(third.stderr.contains("0 finished before"), "{}", third.stderr);

    // `skyisles plot` draws any run's trajectory figure.
    let dir = out.join("runs").join(&runs[0][10]);
    let plotted = run(sb.skyisles().arg("plot").arg(&dir)).expect_code(0);
    assert!(plotted.stdout.contains("trajectory.svg"));
    let svg = read(&dir.join("trajectory.svg"));
    parse_svg(&svg);
    let texts = svg_texts(&svg);
    for text in ["GBS", "User", "transmit δ_i", "harvest 1 − δ_i", "x [m]", "slot i"] {
        assert!(texts.iter().any(|t| t == text), "trajectory lacks {text}: {texts:?}");
    }
    assert!(dir.join("trajectory.png").is_file());
}

#[test]
fn bad_definitions_are_input_errors() {
    let sb = Sandbox::new();
    let file = sb.write("bad.toml", &TINY.replace("power.p_wpt_w", "power.p_wpt_x"));
    run(sb.skyisles().arg("experiment").arg(&file)).expect_code(2).stderr_has(&["bad.toml", "power.p_wpt_x"]);
    let file = sb.write("bad2.toml", TINY);
    run(sb.skyisles().arg("experiment").arg(&file).args(["--profile", "nope"]))
        .expect_code(2)
        .stderr_has(&["no profile `nope`"]);
    run(sb.skyisles().args(["plot", "nowhere"])).expect_code(2).stderr_has(&["no result.json"]);
}

/// A definition's seeds and points are bounded before anything is expanded
/// (`seeds = 18446744073709551615` once grew to 2 GB and never started), the runs of
/// an invocation are counted before any is built, and beyond 2000 runs to do nothing
/// starts without `--yes`. Under a memory limit, so a regression fails here.
#[test]
fn experiment_sizes_are_bounded_before_anything_is_expanded() {
    let sb = Sandbox::new();
    let points =
        |n: usize| (0..n).map(|i| format!("{}", 30.0 + 10.0 * i as f64 / n as f64)).collect::<Vec<_>>().join(", ");
    let with = |values: &str, seeds: &str, methods: &str| {
        TINY.replace("values = [36, 40]", &format!("values = [{values}]"))
            .replace("seeds = 2", &format!("seeds = {seeds}"))
            .replacen(r#"methods = ["ga", "pso"]"#, &format!("methods = {methods}"), 1)
    };
    let cases: Vec<(&str, String, Vec<&str>, Vec<String>)> = vec![
        (
            "seeds.toml",
            with("36, 40", "18446744073709551615", r#"["ga", "pso"]"#),
            vec!["seeds.toml", "profile.quick.seeds", "18446744073709551615 is not in 1..=1000"],
            vec![],
        ),
        (
            "points.toml",
            with(&points(10_000), "2", r#"["ga", "pso"]"#),
            vec!["points.toml", "sweep.values: 10000 points; at most 1000"],
            vec![],
        ),
        (
            "runs.toml",
            with(&points(1000), "40", r#"["ga", "ipso", "pso"]"#),
            vec!["120000 runs", "at most 100000"],
            vec!["--yes".into()],
        ),
        (
            "confirm.toml",
            with(&points(500), "5", r#"["ga"]"#),
            vec!["2500 runs to do", "more than 2000", "--yes"],
            vec![],
        ),
    ];
    for (name, text, fragments, extra) in cases {
        let file = sb.write(name, &text);
        let out = sb.path().join(format!("out-{name}"));
        let started = std::time::Instant::now();
        let done = sb.run_bounded(sb.skyisles().arg("experiment").arg(&file).arg("--out").arg(&out).args(&extra));
        assert_eq!(done.code, Some(2), "{name}: stderr:\n{}", done.stderr);
        for f in fragments {
            assert!(done.stderr.contains(f), "{name}: stderr lacks {f:?}:\n{}", done.stderr);
        }
        assert!(started.elapsed() < std::time::Duration::from_secs(10), "{name}: took {:?}", started.elapsed());
        assert!(!out.join("runs").exists(), "{name}: a refused experiment starts nothing");
    }
    // One pool thread per job: a million of them is refused, not attempted.
    let file = sb.write("tiny.toml", TINY);
    sb.run_bounded(sb.skyisles().arg("experiment").arg(&file).args(["--jobs", "1000000", "--out", "jobs"]))
        .expect_code(2)
        .stderr_has(&["--jobs 1000000", "at most 1024"]);
}

/// One island hybrid that would run for a long time (stopped by the tests).
const LONG_HYBRID: &str = r#"
id = "long"
title = "A long hybrid"
methods = ["hybrid"]

[sweep]
key = "power.p_wpt_w"
unit = "dBW"
values = [40]
label = "P_WPT [dBW]"

[profile.quick]
seeds = 1
generations = 1000000
stagnation = 0
population = 12
constraints = "feasibility"
islands = "ga:1,ipso:1"
"#;

/// Starts `skyisles experiment` on [`LONG_HYBRID`] with its output under the sandbox
/// (an absolute path, so every process it starts names the sandbox), and waits until
/// both workers of its hybrid run are under way. Returns the experiment and the run's
/// directory.
fn start_long_hybrid(sb: &Sandbox) -> (Spawned, std::path::PathBuf) {
    let file = sb.write("long.toml", LONG_HYBRID);
    let out = sb.path().join("out");
    let experiment = Spawned::start(
        sb.skyisles().arg("experiment").arg(&file).arg("--out").arg(&out).args(["--jobs", "2"]),
        sb.path(),
        "experiment",
    );
    let mut dir = None;
    let ready = wait_until(Duration::from_secs(90), || {
        // Unfinished, the run is in runs/.work/.
        dir = std::fs::read_dir(out.join("runs/.work")).ok().and_then(|d| {
            d.flatten().map(|e| e.path()).find(|p| p.is_dir() && p.to_string_lossy().contains("/hybrid-"))
        });
        dir.as_ref().is_some_and(|d| {
            (0..2).all(|i| {
                std::fs::read_to_string(d.join(format!("islands/island-{i}/history.csv")))
                    .is_ok_and(|t| t.lines().count() > 20)
            })
        })
    });
    assert!(ready, "the hybrid run never got going:\n{}", experiment.stderr_so_far());
    let dir = dir.unwrap();
    let plan = dir.join("islands/plan.json").to_string_lossy().into_owned();
    assert_eq!(processes_with(&[&plan]).len(), 2, "two workers");
    (experiment, dir)
}

/// The run id a hybrid run's coordinator generated (its plan records it).
fn run_id_of(dir: &Path) -> String {
    let plan: serde_json::Value = serde_json::from_str(&read(&dir.join("islands/plan.json"))).unwrap();
    plan["run_id"].as_str().unwrap().to_string()
}

/// A hybrid run whose every island was lost exits 1, so the experiment records it as
/// failed, and a later invocation runs it again.
#[test]
fn a_hybrid_run_that_lost_every_island_is_a_failure_and_retried() {
    let sb = Sandbox::new();
    let (experiment, dir) = start_long_hybrid(&sb);
    let plan = dir.join("islands/plan.json").to_string_lossy().into_owned();
    for pid in processes_with(&[&plan]) {
        kill9(pid);
    }
    let done = experiment.wait(Duration::from_secs(90)).expect_code(1);
    assert!(done.stderr.contains("1 runs failed"), "{}", done.stderr);
    assert!(done.stderr.contains("exited with exit status: 1"), "{}", done.stderr);
    assert!(done.stderr.contains("every island was lost"), "{}", done.stderr);
    assert!(!dir.join("spec.json").exists(), "the failed run is marked finished");
    let again = run(sb
        .skyisles()
        .arg("experiment")
        .arg(sb.path().join("long.toml"))
        .arg("--out")
        .arg(sb.path().join("out"))
        .arg("--no-run"))
    .expect_code(0);
    assert!(again.stderr.contains("0 finished before"), "{}", again.stderr);
    assert!(wait_until(Duration::from_secs(10), || processes_with(&[&sb.path().to_string_lossy()]).is_empty()));
    assert!(shared_memory_of(&run_id_of(&dir)).is_empty());
}

/// `kill -9` of `skyisles experiment` takes its hybrid run (a `skyisles run` child) and
/// that run's workers along; the run still removes its shared memory.
#[test]
fn a_killed_experiment_takes_its_runs_and_their_workers_along() {
    let sb = Sandbox::new();
    let (mut experiment, dir) = start_long_hybrid(&sb);
    let sandbox = sb.path().to_string_lossy().into_owned();
    assert!(processes_with(&[&sandbox, " run "]).len() == 1, "one hybrid run: {:?}", processes_with(&[&sandbox]));
    experiment.kill9();
    assert!(
        wait_until(Duration::from_secs(30), || processes_with(&[&sandbox]).is_empty()),
        "processes outlived the experiment: {:?}",
        processes_with(&[&sandbox])
    );
    assert!(shared_memory_of(&run_id_of(&dir)).is_empty(), "{:?}", shared_memory_of(&run_id_of(&dir)));
    // The orphaned run stopped like on SIGTERM: its results say so.
    let result: serde_json::Value = serde_json::from_str(&read(&dir.join("result.json"))).unwrap();
    assert_eq!(result["interrupted"], true);
}
