//! `skyisles run`: the island runtime end to end — real coordinator, real workers,
//! shared memory. Each test has its own sandbox and run id; small populations and
//! generation limits keep them fast on two cores.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

use crate::support::{
    Sandbox, Spawned, dev_full, processes_with, run, run_id, send_signal, shared_memory_of, tree, wait_until,
};
use serde_json::Value;

/// Longest any run of these tests may take.
const RUN_TIMEOUT: Duration = Duration::from_secs(90);

fn read_json(path: &Path) -> Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// `(from, to)` of every row of a migrations.csv.
fn migration_edges(out: &Path) -> Vec<(u32, u32)> {
    let text = std::fs::read_to_string(out.join("migrations.csv")).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("time_s,from,to,generation,objective,accepted"));
    lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (f[1].parse().unwrap(), f[2].parse().unwrap())
        })
        .collect()
}

/// The largest feasible best of any island at any generation of a history.csv.
fn best_in_history(out: &Path) -> f64 {
    let text = std::fs::read_to_string(out.join("history.csv")).unwrap();
    text.lines()
        .skip(1)
        .filter_map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (f[5] == "true").then(|| f[4].parse::<f64>().unwrap())
        })
        .fold(f64::NEG_INFINITY, f64::max)
}

/// A history.csv without its time column (what two `--sync` runs share).
fn history_without_times(out: &Path) -> String {
    let text = std::fs::read_to_string(out.join("history.csv")).unwrap();
    assert!(text.starts_with("island,algorithm,generation,time_s,"), "{text:.80}");
    text.lines()
        .map(|l| {
            let mut f: Vec<&str> = l.split(',').collect();
            f.remove(3);
            f.join(",") + "\n"
        })
        .collect()
}

/// Checks a run's time column: ascending per island (and for the polish's rows) and
/// agreeing with result.json's times to the best: the first row at the final value
/// (within 1e-9 relative) is at `time_to_best_s`, and no row reaches it earlier.
fn assert_times_agree(out: &Path) {
    let result = read_json(&out.join("result.json"));
    let text = std::fs::read_to_string(out.join("history.csv")).unwrap();
    let mut last: std::collections::BTreeMap<String, f64> = Default::default();
    let mut first_at_best = f64::INFINITY;
    let best = result["delivered_mbit"].as_f64().unwrap();
    for line in text.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        let t: f64 = f[3].parse().unwrap();
        let previous = last.insert(f[0].to_string(), t).unwrap_or(0.0);
        assert!(t >= previous, "time goes back for island {:?}: {previous} then {t}", f[0]);
        if f[5] == "true" && f[4].parse::<f64>().unwrap() >= best * (1.0 - 1e-9) {
            first_at_best = first_at_best.min(t);
        }
    }
    let wall = result["wall_time_s"].as_f64().unwrap();
    let to_best = result["time_to_best_s"].as_f64().expect("a feasible run has a time to its best");
    assert!(to_best <= wall, "time to best {to_best} after the wall time {wall}");
    if first_at_best.is_finite() {
        // The rows print six decimals.
        assert!((to_best - first_at_best).abs() <= 1e-6, "time_to_best_s {to_best}, history {first_at_best}");
    } else {
        assert_eq!(to_best, wall);
    }
    let p99 = result["time_to_s"]["99%"].as_f64().unwrap();
    let p9999 = result["time_to_s"]["99.99%"].as_f64().unwrap();
    assert!(p99 <= p9999 && p9999 <= to_best, "{}", result["time_to_s"]);
}

/// Lines of island `island`'s own history file (the run is under way once it grows).
fn island_generations(out: &Path, island: u32) -> usize {
    std::fs::read_to_string(out.join(format!("islands/island-{island}/history.csv")))
        .map(|t| t.lines().count())
        .unwrap_or(0)
}

fn skyisles_run(sb: &Sandbox, id: &str, out: &str, extra: &[&str]) -> std::process::Command {
    let mut cmd = sb.skyisles();
    cmd.args(["run", "--run-id", id, "--out", out]).args(extra);
    cmd
}

fn assert_clean(id: &str) {
    assert!(
        wait_until(Duration::from_secs(5), || processes_with(&[id]).is_empty()),
        "processes of run {id} remain: {:?}",
        processes_with(&[id])
    );
    assert!(shared_memory_of(id).is_empty(), "shared memory of run {id} remains: {:?}", shared_memory_of(id));
}

#[test]
fn two_workers_finish_and_the_best_is_what_evaluate_computes() {
    let sb = Sandbox::new();
    let id = run_id("two");
    let done = run(&mut skyisles_run(
        &sb,
        &id,
        "out",
        &[
            "--islands",
            "ga:1,ipso:1",
            "--population",
            "20",
            "--max-generations",
            "400",
            "--stagnation",
            "150",
            "--seed",
            "5",
            "--json",
        ],
    ))
    .expect_code(0);
    let summary: Value = serde_json::from_str(&done.stdout).expect("--json prints JSON");
    let stop = summary["stop_reason"].as_str().unwrap();
    assert!(stop.contains("generations"), "stopped by stagnation or the generation limit: {stop}");
    let out = sb.path().join("out");
    for file in ["result.json", "solution.json", "history.csv", "migrations.csv"] {
        assert!(out.join(file).is_file(), "{file} missing");
    }
    let result = read_json(&out.join("result.json"));
    assert_eq!(result["method"], "islands");
    assert_eq!(result["seed"], 5);
    assert_eq!(result["feasible"], true);
    assert_eq!(result["islands"].as_array().unwrap().len(), 2);
    assert!(result["generations"].as_u64().unwrap() <= 400);
    let mbit = result["delivered_mbit"].as_f64().unwrap();
    assert_eq!(summary["delivered_mbit"].as_f64().unwrap(), mbit);

    let evaluated = run(sb.skyisles().args(["evaluate", "--json", "--solution", "out/solution.json"])).expect_code(0);
    let report: Value = serde_json::from_str(&evaluated.stdout).unwrap();
    assert_eq!(report["feasible"], true);
    let again = report["delivered_mbit"].as_f64().unwrap();
    assert!((again - mbit).abs() <= 1e-9 * mbit, "evaluate says {again}, the run {mbit}");
    assert_eq!(result["report"]["delivered_mbit"].as_f64().unwrap(), mbit);
    // The history holds both islands from generation 0.
    let history = std::fs::read_to_string(out.join("history.csv")).unwrap();
    assert!(history.starts_with("island,algorithm,generation,"));
    assert!(history.contains("\n0,ga,0,") && history.contains("\n1,ipso,0,"));
    assert!(best_in_history(&out) <= mbit + 1e-9);
    assert_times_agree(&out);
    assert_clean(&id);
}

/// A run's solution.json names its scenario: `evaluate` of the folder (or of the file)
/// scores it against the run's scenario without being told, flags that give another
/// scenario are refused naming the key, and a solution written by hand is still scored
/// against the flags' scenario. The run stops on its target, which its stop reason writes
/// in Mbit, as the user gave it.
#[test]
fn evaluate_scores_a_runs_solution_against_the_runs_scenario() {
    let sb = Sandbox::new();
    let id = run_id("own");
    let done = run(&mut skyisles_run(
        &sb,
        &id,
        "out",
        &[
            "--set",
            "power.p_wpt_w=30 dBW",
            "--islands",
            "ga:1",
            "--population",
            "16",
            "--target",
            "1",
            "--no-polish",
            "--seed",
            "3",
            "--json",
        ],
    ))
    .expect_code(0);
    let summary: Value = serde_json::from_str(&done.stdout).unwrap();
    let stop = summary["stop_reason"].as_str().unwrap();
    assert!(stop.starts_with("target 1 reached (best ") && !stop.contains('-'), "{stop}");
    let result = read_json(&sb.path().join("out/result.json"));
    let mbit = result["report"]["delivered_mbit"].as_f64().unwrap();
    for path in ["out", "out/solution.json"] {
        let evaluated = run(sb.skyisles().args(["evaluate", "--json", "--solution", path])).expect_code(0);
        let report: Value = serde_json::from_str(&evaluated.stdout).unwrap();
        assert_eq!(report["delivered_mbit"].as_f64().unwrap(), mbit, "{path}");
        assert_eq!(report["slack"], result["report"]["slack"], "{path}");
    }
    // The same flags as the run are accepted; others are refused, naming the key.
    run(sb.skyisles().args(["evaluate", "--solution", "out", "--set", "power.p_wpt_w=30 dBW"])).expect_code(0);
    run(sb.skyisles().args(["evaluate", "--solution", "out", "--preset", "seed"]))
        .expect_code(2)
        .stderr_has(&["made for another scenario", "power.p_wpt_w"]);
    // A solution without a scenario is scored against the flags' (here the seed preset).
    let hand = sb.write("hand.json", &crate::support::straight_solution_json(40, 0.5));
    run(sb.skyisles().arg("evaluate").arg("--solution").arg(&hand)).expect_code(0);
    assert_clean(&id);
}

/// `--time-limit` covers the whole run, the final polish included: a run that would go
/// on for minutes ends within the limit plus a margin, polished and feasible, and its
/// history says so. GA islands, which stop within a generation: a memetic island
/// finishes the climb it waits for first, which under this suite's load can take the
/// polish's whole share (seen once: the polish then gives way, "the time limit ended
/// it"). The margin is what comes after the limit (the polish's last outer iteration,
/// the writes) on a 2-core machine that runs the rest of this suite beside it.
#[test]
fn a_time_limit_covers_the_polish_and_the_answer_is_feasible() {
    const LIMIT: f64 = 3.0;
    const MARGIN: f64 = 1.5;
    let sb = Sandbox::new();
    let id = run_id("limit");
    let started = std::time::Instant::now();
    run(&mut skyisles_run(
        &sb,
        &id,
        "out",
        &[
            "--set",
            "time.flight_s=40",
            "--islands",
            "ga:2",
            "--max-generations",
            "1000000",
            "--stagnation",
            "0",
            "--time-limit",
            "3",
        ],
    ))
    .expect_code(0);
    let process = started.elapsed().as_secs_f64();
    let out = sb.path().join("out");
    let result = read_json(&out.join("result.json"));
    let wall = result["wall_time_s"].as_f64().unwrap();
    assert!(wall <= LIMIT + MARGIN && process <= LIMIT + MARGIN + 1.0, "wall {wall} s, process {process} s");
    assert_eq!(result["feasible"], true);
    assert!(result["stop_reason"].as_str().unwrap().contains("time limit"), "{}", result["stop_reason"]);
    let polish = &result["polish"];
    assert!(polish["starts"].as_u64().unwrap() >= 1, "{polish}");
    let history = std::fs::read_to_string(out.join("history.csv")).unwrap();
    let polish_rows: Vec<f64> = history
        .lines()
        .filter(|l| l.starts_with(",polish,"))
        .map(|l| l.split(',').nth(3).unwrap().parse().unwrap())
        .collect();
    assert!(!polish_rows.is_empty() && polish_rows.iter().all(|t| *t <= wall), "{polish_rows:?} past {wall}");
    assert_times_agree(&out);
    assert_clean(&id);
}

#[test]
fn a_ring_of_three_migrates_along_its_edges_only() {
    let sb = Sandbox::new();
    let id = run_id("ring");
    run(&mut skyisles_run(
        &sb,
        &id,
        "out",
        &[
            "--islands",
            "ga:2,ipso:1",
            "--topology",
            "ring",
            "--population",
            "16",
            "--max-generations",
            "1500",
            "--stagnation",
            "0",
            "--quiet",
        ],
    ))
    .expect_code(0)
    .stdout_has(&["out"]);
    let edges = migration_edges(&sb.path().join("out"));
    let seen: BTreeSet<(u32, u32)> = edges.iter().copied().collect();
    let ring: BTreeSet<(u32, u32)> = [(0, 1), (1, 2), (2, 0)].into_iter().collect();
    assert_eq!(seen, ring, "{} migration rows", edges.len());
    let result = read_json(&sb.path().join("out/result.json"));
    for island in result["islands"].as_array().unwrap() {
        assert!(island["migrants_out"].as_u64().unwrap() > 0, "{island}");
        assert_eq!(island["migrants_rejected"], 0, "{island}");
    }
    assert_clean(&id);
}

#[test]
fn synchronous_runs_with_the_same_seed_are_identical() {
    let sb = Sandbox::new();
    let ids = [run_id("sync-a"), run_id("sync-b")];
    let flags = [
        "--sync",
        "--islands",
        "ga:2,ipso:1",
        "--population",
        "16",
        "--max-generations",
        "600",
        "--stagnation",
        "60",
        "--migration-interval",
        "5",
        "--seed",
        "11",
        "--quiet",
    ];
    // Both at once, so the two runs are scheduled differently.
    let runs: Vec<Spawned> = ids
        .iter()
        .zip(["a", "b"])
        .map(|(id, out)| Spawned::start(&mut skyisles_run(&sb, id, out, &flags), sb.path(), out))
        .collect();
    for r in runs {
        r.wait(RUN_TIMEOUT).expect_code(0);
    }
    let read = |f: &str| std::fs::read(sb.path().join(f)).unwrap();
    assert_eq!(read("a/solution.json"), read("b/solution.json"), "solutions differ");
    let history = |out: &str| history_without_times(&sb.path().join(out));
    assert_eq!(history("a"), history("b"), "histories differ");
    assert_times_agree(&sb.path().join("a"));
    let (a, b) = (read_json(&sb.path().join("a/result.json")), read_json(&sb.path().join("b/result.json")));
    for key in ["stop_reason", "generations", "generations_to_best", "evaluations", "delivered_mbit"] {
        assert_eq!(a[key], b[key], "{key}");
    }
    for id in &ids {
        assert_clean(id);
    }
}

/// Starts a run of three islands, waits until island 1 is under way, kills its worker.
/// The runtime is a setting: the same synchronous run as threads of one process gives
/// the worker processes' solution, stop and counts, in a folder of its own layout
/// (history.csv holds the run's best, no migrations.csv, no islands/), and leaves no
/// shared memory.
#[test]
fn a_run_on_threads_finds_what_the_same_run_on_worker_processes_finds() {
    let sb = Sandbox::new();
    let id = run_id("runtime");
    let flags = [
        "--sync",
        "--islands",
        "ga:1,ipso:1",
        "--population",
        "16",
        "--max-generations",
        "200",
        "--migration-interval",
        "5",
        "--seed",
        "5",
        "--quiet",
    ];
    crate::support::run(&mut skyisles_run(&sb, &id, "processes", &flags)).expect_code(0);
    let threads_id = run_id("runtime-threads");
    let mut threads = skyisles_run(&sb, &threads_id, "threads", &flags);
    threads.args(["--setting", "runtime=\"threads\""]);
    crate::support::run(&mut threads).expect_code(0);
    let read = |f: &str| std::fs::read(sb.path().join(f)).unwrap();
    assert_eq!(read("threads/solution.json"), read("processes/solution.json"), "solutions differ");
    let (p, t) =
        (read_json(&sb.path().join("processes/result.json")), read_json(&sb.path().join("threads/result.json")));
    for key in ["stop_reason", "generations", "evaluations", "delivered_mbit", "feasible"] {
        assert_eq!(p[key], t[key], "{key}");
    }
    assert_eq!(t["run_config"]["runtime"], "threads");
    let files = crate::support::tree(&sb.path().join("threads"));
    assert!(files.iter().any(|f| f == "history.csv") && !files.iter().any(|f| f.starts_with("islands")), "{files:?}");
    assert!(!files.iter().any(|f| f == "migrations.csv"), "{files:?}");
    assert_times_agree(&sb.path().join("threads"));
    assert!(shared_memory_of(&threads_id).is_empty());
    // Worker-process settings are refused on threads, naming the key.
    let mut refused = skyisles_run(&sb, &run_id("runtime-refused"), "refused", &["--respawn"]);
    refused.args(["--setting", "runtime=\"threads\""]);
    crate::support::run(&mut refused).expect_code(2).stderr_has(&["respawn", "needs worker processes"]);
    assert_clean(&id);
}

fn run_and_kill_island_1(sb: &Sandbox, id: &str, extra: &[&str]) -> crate::support::Finished {
    run_and_signal_island_1(sb, id, extra, libc::SIGKILL)
}

/// Starts a run of three islands, waits until island 1 is under way, sends its worker
/// `signal`.
fn run_and_signal_island_1(sb: &Sandbox, id: &str, extra: &[&str], signal: libc::c_int) -> crate::support::Finished {
    let mut flags =
        vec!["--islands", "ga:2,ipso:1", "--population", "24", "--max-generations", "3000", "--stagnation", "0"];
    flags.extend_from_slice(extra);
    let coordinator = Spawned::start(&mut skyisles_run(sb, id, "out", &flags), sb.path(), "run");
    let out = sb.path().join("out");
    assert!(wait_until(RUN_TIMEOUT, || island_generations(&out, 1) > 300), "island 1 never got going");
    let plan = out.join("islands/plan.json");
    let plan = plan.to_string_lossy();
    let workers = processes_with(&[&plan, "--island 1"]);
    assert_eq!(workers.len(), 1, "one worker for island 1: {workers:?}");
    send_signal(workers[0], signal);
    coordinator.wait(RUN_TIMEOUT)
}

#[test]
fn a_killed_worker_is_reported_and_the_run_completes_with_its_best() {
    let sb = Sandbox::new();
    let id = run_id("kill");
    let done = run_and_kill_island_1(&sb, &id, &[]).expect_code(0);
    assert!(done.stdout.contains("lost islands: [1]"), "{}", done.stdout);
    assert!(done.stderr.contains("island 1 lost"), "{}", done.stderr);
    let out = sb.path().join("out");
    let result = read_json(&out.join("result.json"));
    let islands = result["islands"].as_array().unwrap();
    assert_eq!(islands[1]["status"], "died");
    assert!(islands[1]["generations"].as_u64().unwrap() < 3000);
    for i in [0, 2] {
        assert_eq!(islands[i]["status"], "finished");
        assert_eq!(islands[i]["generations"], 3000);
    }
    // Nothing any island ever held (the dead one included) beats the result.
    let mbit = result["delivered_mbit"].as_f64().unwrap();
    assert!(best_in_history(&out) <= mbit + 1e-9, "history {} > result {mbit}", best_in_history(&out));
    assert_eq!(result["feasible"], true);
    assert_clean(&id);
}

#[test]
fn respawn_brings_a_killed_island_back_from_its_checkpoint() {
    let sb = Sandbox::new();
    let id = run_id("respawn");
    let done = run_and_kill_island_1(&sb, &id, &["--respawn", "--sync"]).expect_code(0);
    assert!(done.stderr.contains("respawning island 1"), "{}", done.stderr);
    let out = sb.path().join("out");
    let result = read_json(&out.join("result.json"));
    let island = &result["islands"][1];
    assert!(island["status"].as_str().unwrap().starts_with("respawned"), "{island}");
    assert_eq!(island["generations"], 3000, "the respawned island ran to the end: {island}");
    let log = std::fs::read_to_string(out.join("islands/island-1/worker.log")).unwrap();
    assert!(log.contains("resuming from the checkpoint"), "{log}");
    assert!(best_in_history(&out) <= result["delivered_mbit"].as_f64().unwrap() + 1e-9);
    assert_clean(&id);
}

#[test]
fn a_killed_coordinator_takes_its_workers_along_and_the_place_is_reusable() {
    let sb = Sandbox::new();
    let id = run_id("orphan");
    let mut coordinator = Spawned::start(
        &mut skyisles_run(
            &sb,
            &id,
            "out",
            &["--islands", "ga:1,ipso:1", "--population", "16", "--max-generations", "1000000", "--stagnation", "0"],
        ),
        sb.path(),
        "first",
    );
    let out = sb.path().join("out");
    assert!(wait_until(RUN_TIMEOUT, || island_generations(&out, 0) > 50 && island_generations(&out, 1) > 50));
    let plan = out.join("islands/plan.json").to_string_lossy().into_owned();
    assert_eq!(processes_with(&[&plan]).len(), 2, "two workers");
    coordinator.kill9();
    assert!(
        wait_until(Duration::from_secs(3), || processes_with(&[&plan]).is_empty()),
        "workers outlived their coordinator: {:?}",
        processes_with(&[&plan])
    );
    // The workers clean up their dead coordinator's node and the last one out removes
    // the run's node counter; whatever may remain, the same run id and directory work
    // again and the run's shared memory is gone at its end.
    run(&mut skyisles_run(
        &sb,
        &id,
        "out",
        &["--islands", "ga:1,ipso:1", "--population", "16", "--max-generations", "200"],
    ))
    .expect_code(0);
    assert_eq!(read_json(&out.join("result.json"))["feasible"], true);
    assert_clean(&id);
}

#[test]
fn two_runs_at_once_do_not_interfere() {
    let sb = Sandbox::new();
    let (id_a, id_b) = (run_id("pair-a"), run_id("pair-b"));
    let a = Spawned::start(
        &mut skyisles_run(
            &sb,
            &id_a,
            "a",
            &["--islands", "ga:2", "--population", "16", "--max-generations", "1200", "--stagnation", "0"],
        ),
        sb.path(),
        "a",
    );
    let b = Spawned::start(
        &mut skyisles_run(
            &sb,
            &id_b,
            "b",
            &[
                "--islands",
                "ipso:3",
                "--topology",
                "full",
                "--population",
                "16",
                "--max-generations",
                "1200",
                "--stagnation",
                "0",
            ],
        ),
        sb.path(),
        "b",
    );
    a.wait(RUN_TIMEOUT).expect_code(0);
    b.wait(RUN_TIMEOUT).expect_code(0);
    let edges_a: BTreeSet<(u32, u32)> = migration_edges(&sb.path().join("a")).into_iter().collect();
    assert_eq!(edges_a, [(0, 1), (1, 0)].into_iter().collect());
    let edges_b: BTreeSet<(u32, u32)> = migration_edges(&sb.path().join("b")).into_iter().collect();
    assert!(edges_b.iter().all(|&(f, t)| f < 3 && t < 3 && f != t));
    for (dir, algorithm, n) in [("a", "ga", 2), ("b", "ipso", 3)] {
        let result = read_json(&sb.path().join(dir).join("result.json"));
        let islands = result["islands"].as_array().unwrap();
        assert_eq!(islands.len(), n);
        for island in islands {
            assert_eq!(island["algorithm"], algorithm);
            assert_eq!(island["migrants_rejected"], 0, "{dir}: {island}");
            assert_eq!(island["generations"], 1200);
        }
    }
    assert_clean(&id_a);
    assert_clean(&id_b);
}

#[test]
fn bad_flags_and_settings_exit_2_naming_the_key() {
    let sb = Sandbox::new();
    let bad_rate = sb.write("rate.toml", "[ga]\nmutation_rate = 2.0\n");
    let unknown = sb.write("unknown.toml", "[gaa]\npopulation = 10\n");
    let bad_value = sb.write("value.toml", "[ipso]\npopulation = \"many\"\n");
    let cases: Vec<(Vec<String>, Vec<&str>)> = vec![
        (vec!["--islands".into(), "de:2".into()], vec!["islands = ", "unknown algorithm"]),
        (vec!["--islands".into(), "ga:0".into()], vec!["islands = ", "at least 1"]),
        (vec!["--migration-interval".into(), "0".into()], vec!["migration_interval = 0", "at least 1"]),
        (vec!["--islands".into(), "ga:2".into(), "--topology".into(), "0-5".into()], vec!["topology = ", "island 5"]),
        (vec!["--topology".into(), "mesh".into()], vec!["topology = ", "unknown topology"]),
        (vec!["--migrants".into(), "0".into()], vec!["migrants = 0", "between 1 and"]),
        (vec!["--select".into(), "worst".into()], vec!["select = worst", "emigrant selection"]),
        (vec!["--replace".into(), "best".into()], vec!["replace = best", "immigrant replacement"]),
        (vec!["--population".into(), "1".into()], vec!["population = 1", "at least 2"]),
        (vec!["--time-limit=-1".into()], vec!["time_limit = -1", "positive"]),
        (vec!["--max-generations".into(), "0".into()], vec!["max_generations = 0"]),
        (vec!["--run-id".into(), "a_b".into()], vec!["run_id = a_b"]),
        (vec!["--algorithm".into(), "de".into()], vec!["--algorithm", "islands, bcd, bcd-tran, multistart"]),
        (vec!["--migrants".into(), "two".into()], vec!["--migrants", "invalid"]),
        (vec!["--config".into(), bad_rate.display().to_string()], vec!["ga.mutation_rate", "probability"]),
        (vec!["--config".into(), unknown.display().to_string()], vec!["unknown.toml", "gaa"]),
        (vec!["--config".into(), bad_value.display().to_string()], vec!["value.toml", "ipso.population"]),
        (vec!["--config".into(), "missing.toml".into()], vec!["missing.toml", "cannot read"]),
        (vec!["--set".into(), "power.bogus=1".into()], vec!["power.bogus", "unknown key"]),
    ];
    for (args, fragments) in cases {
        let mut cmd = sb.skyisles();
        cmd.arg("run").args(&args);
        let done = run(&mut cmd);
        assert_eq!(done.code, Some(2), "{args:?}: stderr:\n{}", done.stderr);
        for f in fragments {
            assert!(done.stderr.contains(f), "{args:?}: stderr lacks {f:?}:\n{}", done.stderr);
        }
    }
    assert!(!sb.path().join("runs").exists(), "a refused run writes nothing");
}

/// What `cargo run --bin skyisles` and `cargo install` give a user is the `skyisles`
/// executable alone: copied into an empty folder, with no other program on PATH, it must
/// run its islands (the workers are the same executable).
#[test]
fn the_skyisles_executable_alone_runs_islands() {
    let sb = Sandbox::new();
    let bin = sb.path().join("bin");
    std::fs::create_dir(&bin).unwrap();
    let lone = bin.join("skyisles");
    std::fs::copy(crate::support::skyisles_bin(), &lone).unwrap();
    let id = run_id("lone");
    let done = run(std::process::Command::new(&lone)
        .current_dir(sb.path())
        .env("PATH", &bin)
        .env_remove("RUST_LOG")
        .args(["run", "--run-id", &id, "--out", "out", "--islands", "ga:1,ipso:1", "--population", "12"])
        .args(["--max-generations", "30", "--seed", "3", "--json"]))
    .expect_code(0);
    let summary: Value = serde_json::from_str(&done.stdout).expect("--json prints JSON");
    assert_eq!(summary["islands"].as_array().map(Vec::len), Some(2), "{summary}");
    assert_eq!(summary["lost_islands"].as_array().map(Vec::len), Some(0), "{summary}");
    assert!(sb.path().join("out/result.json").is_file());
    assert_clean(&id);
}

/// Island counts are added up and checked against the shared-memory sizing's limit
/// before any list is built: `ga:1000000000000` once asked for 16 TB, `ga:200000000`
/// held 3.1 GB for seconds before refusing. Under a memory limit, so a regression fails
/// here rather than on the machine.
#[test]
fn island_counts_beyond_the_shared_memory_limit_are_refused_at_once() {
    let sb = Sandbox::new();
    for spec in ["ga:1000000000000", "ga:200000000", "ga:200,ipso:57", "ipso:99999999999999999999999"] {
        let started = std::time::Instant::now();
        let done = sb.run_bounded(sb.skyisles().args(["run", "--islands", spec]));
        assert_eq!(done.code, Some(2), "{spec}: stderr:\n{}", done.stderr);
        for f in ["islands = ", spec, "at most 256"] {
            assert!(done.stderr.contains(f), "{spec}: stderr lacks {f:?}:\n{}", done.stderr);
        }
        assert!(started.elapsed() < Duration::from_secs(5), "{spec}: refused only after {:?}", started.elapsed());
    }
    // The largest run the transport can size is still accepted (refused here only for
    // its topology, after the island list was built).
    sb.run_bounded(sb.skyisles().args(["run", "--islands", "ga:128,ipso:128", "--topology", "0-300"]))
        .expect_code(2)
        .stderr_has(&["topology = ", "island 300"]);
    assert!(!sb.path().join("runs").exists(), "a refused run writes nothing");
}

/// `--population 100000000` once started workers that asked for 5.6–13.6 GB each: the
/// population, and population × genome length, are bounded before any worker starts,
/// naming the flag (or the config file) and the limit.
#[test]
fn populations_beyond_the_limits_are_refused_naming_the_flag() {
    let sb = Sandbox::new();
    let big_ipso = sb.write("ipso.toml", "[ipso]\npopulation = 200000\n");
    let cases: Vec<(Vec<String>, Vec<&str>)> = vec![
        (
            vec!["--population".into(), "100000000".into()],
            vec!["population = 100000000", "ga.population", "at most 100000"],
        ),
        (
            // N = 400 slots: 50000 × 1198 genes is beyond the per-island bound.
            vec!["--population".into(), "50000".into(), "--set".into(), "time.slot_s=0.05".into()],
            vec!["population = 50000", "50000 members × 1198 genes", "at most 10000000 genes per island"],
        ),
        (
            vec!["--islands".into(), "ipso:1".into(), "--config".into(), big_ipso.display().to_string()],
            vec!["ipso.population", "at most 100000"],
        ),
    ];
    for (args, fragments) in cases {
        expect_refused_run(&sb, &args, &fragments);
    }
    assert!(!sb.path().join("runs").exists(), "a refused run writes nothing");
}

/// `skyisles run ARGS` under the memory bound exits 2 and says every fragment.
fn expect_refused_run<S: AsRef<std::ffi::OsStr> + std::fmt::Debug>(sb: &Sandbox, args: &[S], fragments: &[&str]) {
    let done = sb.run_bounded(sb.skyisles().arg("run").args(args));
    assert_eq!(done.code, Some(2), "{args:?}: stderr:\n{}", done.stderr);
    for f in fragments {
        assert!(done.stderr.contains(f), "{args:?}: stderr lacks {f:?}:\n{}", done.stderr);
    }
}

/// Generation counts and migration settings at their type's limit are refused like
/// any other bad value, with the bound in the message.
#[test]
fn generation_counts_and_migration_settings_are_bounded() {
    let sb = Sandbox::new();
    let max = u64::MAX.to_string();
    let cases: Vec<(Vec<&str>, Vec<&str>)> = vec![
        (vec!["--max-generations", &max], vec!["max_generations = ", "between 1 and 1000000"]),
        (vec!["--stagnation", &max], vec!["stagnation = ", "at most 1000000"]),
        (vec!["--migration-interval", &max], vec!["migration_interval = ", "at most 1000000"]),
        (vec!["--migrants", "4294967295"], vec!["migrants = 4294967295", "between 1 and 100"]),
        (vec!["--migrants", "2000", "--population", "5000"], vec!["migrants = 2000", "at most 1024 per batch"]),
    ];
    for (args, fragments) in cases {
        expect_refused_run(&sb, &args, &fragments);
    }
    assert!(!sb.path().join("runs").exists(), "a refused run writes nothing");
}

/// `--time-limit 1e20` once panicked (exit 101) converting to a Duration; every
/// duration is converted with a checked conversion and a range.
#[test]
fn durations_at_their_type_limit_are_refused_not_panicked_on() {
    let sb = Sandbox::new();
    for value in ["1e20", "1e12", "inf", "NaN", "0"] {
        let done = sb.run_bounded(sb.skyisles().args(["run", "--time-limit", value]));
        assert_eq!(done.code, Some(2), "--time-limit {value}: stderr:\n{}", done.stderr);
        for f in ["time_limit = ", "positive number of seconds", "at most 31536000"] {
            assert!(done.stderr.contains(f), "--time-limit {value}: stderr lacks {f:?}:\n{}", done.stderr);
        }
    }
    let plan = sb.tiny_run("plan-source").join("islands/plan.json");
    for value in ["1e20", "-1"] {
        sb.run_bounded(
            sb.skyisles()
                .arg("worker")
                .arg("--plan")
                .arg(&plan)
                .args(["--island", "0"])
                .arg(format!("--join-timeout={value}")),
        )
        .expect_code(2)
        .stderr_has(&["--join-timeout", "from 0 to 31536000"]);
    }
}

/// A worker plan whose sizes do not fit (islands, populations against the scenario's
/// genome length, migration settings, budget) is a bad plan, exit 2 naming the field,
/// before the worker allocates or opens anything; it used to fail later (exit 1) or
/// allocate what the plan asked for.
#[test]
fn a_worker_plan_with_bad_sizes_exits_2_naming_the_field() {
    let sb = Sandbox::new();
    let source = sb.tiny_run("plan-source");
    let good = read_json(&source.join("islands/plan.json"));
    let edit = |f: &dyn Fn(&mut Value)| {
        let mut plan = good.clone();
        f(&mut plan);
        plan
    };
    let cases: Vec<(&str, Value, Vec<&str>)> = vec![
        (
            "islands",
            edit(&|p| {
                let one = p["islands"][0].clone();
                p["islands"] = Value::Array(vec![one; 300]);
            }),
            vec!["islands: 300 islands", "at most 256"],
        ),
        (
            "population",
            edit(&|p| p["islands"][0]["algorithm"]["ga"]["population"] = 100_000_000.into()),
            vec!["islands[0].ga.population", "at most 100000"],
        ),
        (
            "genes",
            edit(&|p| {
                // N = 100000 slots, a genome of 299998 genes: 100 members are too many.
                let toml = p["scenario_toml"].as_str().unwrap().replace("slot_s = 0.5", "slot_s = 0.0002");
                p["scenario_toml"] = toml.into();
                p["islands"][0]["algorithm"]["ga"]["population"] = 100.into();
            }),
            vec!["islands[0].ga.population", "× 299998 genes", "at most 10000000"],
        ),
        ("migrants", edit(&|p| p["migration"]["migrants"] = 5000.into()), vec!["migration.migrants", "5000"]),
        ("no-migrants", edit(&|p| p["migration"]["migrants"] = 0.into()), vec!["migration.migrants", "1..=1024"]),
        (
            "interval",
            edit(&|p| p["migration"]["interval"] = u64::MAX.into()),
            vec!["migration.interval", "1..=1000000"],
        ),
        ("budget", edit(&|p| p["max_generations"] = 0.into()), vec!["max_generations", "1..=1000000"]),
        ("run-id", edit(&|p| p["run_id"] = "a/b".into()), vec!["run_id", "a/b"]),
    ];
    for (name, plan, fragments) in cases {
        let file = sb.write(&format!("{name}.json"), &plan.to_string());
        let done = sb.run_bounded(sb.skyisles().arg("worker").arg("--plan").arg(&file).args(["--island", "0"]));
        assert_eq!(done.code, Some(2), "{name}: stderr:\n{}", done.stderr);
        for f in fragments.iter().chain(&[name, "not a valid worker plan"]) {
            assert!(done.stderr.contains(f), "{name}: stderr lacks {f:?}:\n{}", done.stderr);
        }
    }
}

/// A rebuild or reinstall replaces the executable under a running coordinator; the
/// workers it starts later (here: a respawn) still run the coordinator's own image.
#[test]
fn a_respawn_works_after_the_executable_was_replaced_on_disk() {
    let sb = Sandbox::new();
    let lone = sb.path().join("skyisles-copy");
    std::fs::copy(crate::support::skyisles_bin(), &lone).unwrap();
    let id = run_id("replaced");
    let mut cmd = std::process::Command::new(&lone);
    cmd.current_dir(sb.path()).env_remove("RUST_LOG").args(["run", "--run-id", &id, "--out", "out"]).args([
        "--islands",
        "ga:2",
        "--population",
        "24",
        "--max-generations",
        "3000",
        "--stagnation",
        "0",
        "--respawn",
    ]);
    let coordinator = Spawned::start(&mut cmd, sb.path(), "run");
    let out = sb.path().join("out");
    assert!(wait_until(RUN_TIMEOUT, || island_generations(&out, 1) > 300), "island 1 never got going");
    std::fs::remove_file(&lone).unwrap();
    let plan = out.join("islands/plan.json");
    let workers = processes_with(&[&plan.to_string_lossy(), "--island 1"]);
    assert_eq!(workers.len(), 1, "one worker for island 1: {workers:?}");
    crate::support::kill9(workers[0]);
    let done = coordinator.wait(RUN_TIMEOUT).expect_code(0);
    assert!(done.stderr.contains("respawning island 1"), "{}", done.stderr);
    let island = &read_json(&out.join("result.json"))["islands"][1];
    assert!(island["status"].as_str().unwrap().starts_with("respawned"), "{island}");
    assert_eq!(island["generations"], 3000, "{island}");
    assert_clean(&id);
}

/// A checkpoint names its run, island and algorithm and carries a checksum: another
/// island's checkpoint, or a damaged one, is refused (the island starts afresh, never
/// as the other island's algorithm).
#[test]
fn a_foreign_or_damaged_checkpoint_is_refused() {
    let sb = Sandbox::new();
    let id = run_id("ckpt");
    run(&mut skyisles_run(
        &sb,
        &id,
        "out",
        &["--islands", "ga:1,ipso:1", "--population", "8", "--max-generations", "5", "--quiet", "--seed", "2"],
    ))
    .expect_code(0);
    let islands = sb.path().join("out/islands");
    let plan = islands.join("plan.json").to_string_lossy().into_owned();
    let resume_island_1 = |sb: &Sandbox| {
        run(sb.skyisles().args(["worker", "--plan", &plan, "--island", "1", "--resume", "--join-timeout", "0.3"]))
    };
    std::fs::copy(islands.join("island-0/checkpoint.bin"), islands.join("island-1/checkpoint.bin")).unwrap();
    resume_island_1(&sb).expect_code(3).stderr_has(&[
        "checkpoint refused",
        "belongs to island 0 (ga)",
        "not to island 1 (ipso)",
        "starting the island afresh",
    ]);
    // Its own checkpoint (the refused worker wrote a fresh one) with 8 bytes overwritten.
    let own = islands.join("island-1/checkpoint.bin");
    let mut bytes = std::fs::read(&own).unwrap();
    let middle = bytes.len() / 2;
    bytes[middle..middle + 8].copy_from_slice(&[0x5A; 8]);
    std::fs::write(&own, bytes).unwrap();
    resume_island_1(&sb).expect_code(3).stderr_has(&["checkpoint refused", "checksum does not match"]);
    // The hand-started workers found no coordinator; a run with the same id cleans up after them.
    run(&mut skyisles_run(&sb, &id, "last", &["--islands", "ga:1", "--population", "4", "--max-generations", "1"]))
        .expect_code(0);
    assert_clean(&id);
}

/// The path of a run's worker plan, as the workers' command lines carry it.
fn plan_of(out: &Path) -> String {
    out.join("islands/plan.json").to_string_lossy().into_owned()
}

/// The only running worker of island `island` of the run in `out`.
fn worker_pid(out: &Path, island: u32) -> u32 {
    let plan = plan_of(out);
    let island = format!("--island {island}");
    let mut found = Vec::new();
    assert!(
        wait_until(Duration::from_secs(10), || {
            found = processes_with(&[&plan, &island]);
            found.len() == 1
        }),
        "one worker for {island}: {found:?}"
    );
    found[0]
}

/// A dropped ssh session sends SIGHUP: the coordinator ends the run like SIGTERM
/// (results written, exit 130, shared memory removed) and a worker leaves with its
/// final report, like on SIGTERM, its island lost.
#[test]
fn sighup_ends_a_run_like_sigterm_and_a_hung_up_worker_leaves_cleanly() {
    let sb = Sandbox::new();
    let id = run_id("hup");
    let flags = ["--islands", "ga:1,ipso:1", "--population", "16", "--max-generations", "1000000", "--stagnation", "0"];
    let coordinator = Spawned::start(&mut skyisles_run(&sb, &id, "out", &flags), sb.path(), "run");
    let out = sb.path().join("out");
    assert!(wait_until(RUN_TIMEOUT, || island_generations(&out, 0) > 50 && island_generations(&out, 1) > 50));
    send_signal(worker_pid(&out, 1), libc::SIGHUP);
    assert!(
        wait_until(RUN_TIMEOUT, || coordinator.stderr_so_far().contains("island 1 lost")),
        "{}",
        coordinator.stderr_so_far()
    );
    send_signal(coordinator.pid(), libc::SIGHUP);
    let done = coordinator.wait(RUN_TIMEOUT).expect_code(130);
    assert!(done.stderr.contains("interrupted (SIGHUP)"), "{}", done.stderr);
    assert!(done.stdout.contains("lost islands: [1]"), "{}", done.stdout);
    let result = read_json(&out.join("result.json"));
    assert_eq!(result["interrupted"], true);
    assert_eq!(result["islands"][0]["status"], "finished");
    assert_eq!(result["islands"][1]["status"], "died");
    let log = std::fs::read_to_string(out.join("islands/island-1/worker.log")).unwrap();
    assert!(log.contains("termination requested"), "the worker caught SIGHUP: {log}");
    assert_clean(&id);
}

/// A worker that leaves before the run ends (here SIGTERM, by someone else than the
/// coordinator) is lost, not "finished", and `--respawn` brings it back.
#[test]
fn a_worker_ended_by_sigterm_is_lost_and_respawned() {
    let sb = Sandbox::new();
    let id = run_id("term");
    let done = run_and_signal_island_1(&sb, &id, &["--respawn"], libc::SIGTERM).expect_code(0);
    assert!(done.stderr.contains("island 1 lost: its worker left before the run ended"), "{}", done.stderr);
    assert!(done.stderr.contains("respawning island 1"), "{}", done.stderr);
    let out = sb.path().join("out");
    let result = read_json(&out.join("result.json"));
    let island = &result["islands"][1];
    assert!(island["status"].as_str().unwrap().starts_with("respawned"), "{island}");
    assert_eq!(island["generations"], 3000, "the respawned island ran to the end: {island}");
    let log = std::fs::read_to_string(out.join("islands/island-1/worker.log")).unwrap();
    assert!(log.contains("termination requested"), "{log}");
    assert!(log.contains("resuming from the checkpoint"), "{log}");
    assert_clean(&id);
}

/// `--external-workers` waits no longer than `--time-limit` or `--join-timeout`: with
/// nobody joining the run fails naming the islands; with some joined the others are
/// lost and the run completes with what it has.
#[test]
fn external_workers_that_never_join_end_the_wait() {
    let sb = Sandbox::new();
    let (id_a, id_b, id_c) = (run_id("join-a"), run_id("join-b"), run_id("join-c"));
    let common = ["--external-workers", "--population", "12", "--quiet"];
    let mut a_flags = vec!["--islands", "ga:2", "--time-limit", "2"];
    a_flags.extend(common);
    let a = Spawned::start(&mut skyisles_run(&sb, &id_a, "a", &a_flags), sb.path(), "a");
    let mut c_flags = vec!["--islands", "ga:1,pso:1", "--join-timeout", "2"];
    c_flags.extend(common);
    let c = Spawned::start(&mut skyisles_run(&sb, &id_c, "c", &c_flags), sb.path(), "c");
    // 20 s: the hand-started worker's first report follows its first checkpoint (an
    // fsync), which a loaded 2-core machine running the other tests can delay for
    // seconds; island 1 never starts and is lost at the timeout either way.
    let mut b_flags = vec!["--islands", "ga:1,ipso:1", "--max-generations", "40", "--join-timeout", "20", "--json"];
    b_flags.extend(common);
    let b = Spawned::start(&mut skyisles_run(&sb, &id_b, "b", &b_flags), sb.path(), "b");
    assert!(wait_until(RUN_TIMEOUT, || sb.path().join("b/islands/plan.json").is_file()));
    let worker = Spawned::start(
        sb.skyisles().args(["worker", "--plan", "b/islands/plan.json", "--island", "0"]),
        sb.path(),
        "w",
    );

    a.wait(RUN_TIMEOUT).expect_code(1).stderr_has(&["islands 0, 1 never joined", "skyisles worker --plan"]);
    c.wait(RUN_TIMEOUT).expect_code(1).stderr_has(&["islands 0, 1 never joined"]);
    let done = b.wait(RUN_TIMEOUT).expect_code(0);
    assert!(done.stderr.contains("island 1 lost: its worker never joined"), "{}", done.stderr);
    let summary: Value = serde_json::from_str(&done.stdout).expect("--json prints JSON");
    assert_eq!(summary["lost_islands"], serde_json::json!([1]), "{summary}");
    let result = read_json(&sb.path().join("b/result.json"));
    assert_eq!(result["islands"][0]["status"], "finished");
    assert_eq!(result["islands"][0]["generations"], 40);
    assert_eq!(result["islands"][1]["status"], "never joined");
    worker.wait(RUN_TIMEOUT).expect_code(0);
    for id in [&id_a, &id_b, &id_c] {
        assert_clean(id);
    }
}

/// Removes a file when dropped (also when the test fails).
struct RemoveOnDrop(std::path::PathBuf);

impl Drop for RemoveOnDrop {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

/// What a killed run leaves in shared memory (its ids are not reused) is removed by
/// the next run of any id; a live run's files and another user's are left alone.
#[test]
fn stale_shared_memory_of_other_runs_is_removed_at_start() {
    let sb = Sandbox::new();
    let (stale, live, fresh) = (run_id("stale"), run_id("live"), run_id("fresh"));
    let waiting = ["--external-workers", "--islands", "ga:1", "--population", "12", "--quiet"];
    // Coordinators waiting for workers that never come: each has a live node.
    let mut killed = Spawned::start(&mut skyisles_run(&sb, &stale, "stale", &waiting), sb.path(), "stale");
    let alive = Spawned::start(&mut skyisles_run(&sb, &live, "live", &waiting), sb.path(), "live");
    // Up once it asks for workers (a process killed while creating its node leaves one
    // that cannot be told from a live one, never removed).
    let up = |s: &Spawned| s.stderr_so_far().contains("waiting for 1 workers");
    assert!(wait_until(RUN_TIMEOUT, || up(&killed) && up(&alive)));
    assert!(!shared_memory_of(&stale).is_empty() && !shared_memory_of(&live).is_empty());
    // The node counter's name, for another user's copy (another coordinator starting
    // at the same moment may have removed a starting run's counter: then iceoryx2
    // 0.10's name).
    let counter = [&live, &stale]
        .into_iter()
        .flat_map(|id| shared_memory_of(id).into_iter().map(move |f| (format!("sky_{id}"), f)))
        .find(|(_, f)| f.ends_with(".global_mgmt"))
        .and_then(|(prefix, f)| f.strip_prefix(&prefix).map(str::to_string))
        .unwrap_or_else(|| "_9204dd183d1c4d8e1ff592a30766ffa6765aa8b5_node.0_10_0.global_mgmt".to_string());
    killed.kill9();
    // A node counter of another user's run with no node: not ours to remove.
    let foreign_file = Path::new("/dev/shm").join(format!("sky_t{}-foreign{counter}", std::process::id()));
    std::fs::write(&foreign_file, [0u8; 16]).unwrap();
    let _remove = RemoveOnDrop(foreign_file.clone());
    let c_path = std::ffi::CString::new(foreign_file.to_string_lossy().as_bytes()).unwrap();
    // SAFETY: chown(2) on a NUL-terminated path.
    #[allow(unsafe_code)]
    let chowned = unsafe { libc::chown(c_path.as_ptr(), 65534, 65534) } == 0;

    run(&mut skyisles_run(
        &sb,
        &fresh,
        "fresh",
        &["--islands", "ga:1", "--population", "12", "--max-generations", "20"],
    ))
    .expect_code(0);
    assert!(shared_memory_of(&stale).is_empty(), "the killed run's residue remains: {:?}", shared_memory_of(&stale));
    assert!(!shared_memory_of(&live).is_empty(), "the live run's shared memory was removed");
    if chowned {
        assert!(foreign_file.exists(), "another user's file was removed");
    }
    send_signal(alive.pid(), libc::SIGINT);
    alive.wait(RUN_TIMEOUT).expect_code(1).stderr_has(&["never joined"]);
    assert_clean(&live);
    assert_clean(&fresh);
}

/// Whether process `pid` is blocked opening a FIFO (its main thread's wait channel).
fn blocked_on_fifo(pid: u32) -> bool {
    let wchan = std::fs::read_to_string(format!("/proc/{pid}/wchan")).unwrap_or_default();
    let syscall = std::fs::read_to_string(format!("/proc/{pid}/syscall")).unwrap_or_default();
    wchan.contains("wait_for_partner") || wchan.contains("fifo_open") || syscall.starts_with("257 ")
}

/// A checkpoint that takes long (a large island's) is under way when the run stops: the
/// coordinator waits for it instead of killing the island as dead. The checkpoint is
/// made slow by a FIFO in place of its temporary file, which holds the write until the
/// test reads it, well after the stop's usual grace.
#[test]
fn a_slow_checkpoint_under_way_at_the_stop_is_waited_for() {
    use std::io::Read;
    let sb = Sandbox::new();
    let id = run_id("slowckpt");
    let flags = ["--islands", "ga:1,ipso:1", "--population", "16", "--max-generations", "1000000", "--stagnation", "0"];
    let coordinator = Spawned::start(&mut skyisles_run(&sb, &id, "out", &flags), sb.path(), "run");
    let out = sb.path().join("out");
    assert!(wait_until(RUN_TIMEOUT, || island_generations(&out, 0) > 50 && island_generations(&out, 1) > 50));
    let worker = worker_pid(&out, 1);
    let fifo = out.join("islands/island-1/checkpoint.bin.tmp");
    let c_fifo = std::ffi::CString::new(fifo.to_string_lossy().as_bytes()).unwrap();
    // EEXIST while the worker's own temporary file exists: try again.
    assert!(
        wait_until(RUN_TIMEOUT, || {
            // SAFETY: mkfifo(3) on a NUL-terminated path.
            #[allow(unsafe_code)]
            let made = unsafe { libc::mkfifo(c_fifo.as_ptr(), 0o600) } == 0;
            made
        }),
        "cannot make the FIFO"
    );
    assert!(wait_until(RUN_TIMEOUT, || blocked_on_fifo(worker)), "island 1 never started its next checkpoint");
    send_signal(coordinator.pid(), libc::SIGINT);
    // Longer than the 5 s every worker has to stop at the least.
    std::thread::sleep(Duration::from_secs(8));
    assert!(processes_with(&[&id]).contains(&coordinator.pid()), "the coordinator gave up on the checkpoint");
    // Opened without waiting for a writer (a killed worker would never come), then read
    // to the end of the checkpoint the worker is blocked on.
    let mut reader = {
        use std::os::unix::fs::OpenOptionsExt;
        use std::os::unix::io::AsRawFd;
        let f = std::fs::OpenOptions::new().read(true).custom_flags(libc::O_NONBLOCK).open(&fifo).unwrap();
        // SAFETY: fcntl(2) on an open descriptor, clearing O_NONBLOCK.
        #[allow(unsafe_code)]
        unsafe {
            libc::fcntl(f.as_raw_fd(), libc::F_SETFL, 0);
        }
        f
    };
    let mut bytes = Vec::new();
    reader.read_to_end(&mut bytes).unwrap();
    assert!(!bytes.is_empty(), "the checkpoint went through the FIFO");
    let done = coordinator.wait(RUN_TIMEOUT).expect_code(130);
    assert!(!done.stdout.contains("lost islands"), "{}\n{}", done.stdout, done.stderr);
    let result = read_json(&out.join("result.json"));
    for island in result["islands"].as_array().unwrap() {
        assert_eq!(island["status"], "finished", "{island}");
    }
    assert_clean(&id);
}

/// A full stderr or stdout is no reason to panic: `skyisles worker` and `skyisles run`
/// lose the text, a failed summary on stdout is exit 1 with every file written.
#[test]
fn a_full_stdout_or_stderr_never_panics() {
    let sb = Sandbox::new();
    // Exit 101 is a panic; the messages themselves cannot be seen.
    run(sb.skyisles().args(["worker", "--plan", "missing.json", "--island", "0"]).stderr(dev_full())).expect_code(2);
    run(sb.skyisles().args(["run", "--islands", "de:2"]).stderr(dev_full())).expect_code(2);

    // A run and its worker, both logging into a full stderr.
    let id = run_id("full-err");
    let flags = ["--external-workers", "--islands", "ga:1", "--population", "12", "--max-generations", "30"];
    let coordinator =
        Spawned::start_with(&mut skyisles_run(&sb, &id, "a", &flags), sb.path(), "a", None, Some(dev_full()));
    assert!(wait_until(RUN_TIMEOUT, || sb.path().join("a/islands/plan.json").is_file()));
    let worker = Spawned::start_with(
        sb.skyisles().args(["worker", "--plan", "a/islands/plan.json", "--island", "0"]),
        sb.path(),
        "w",
        None,
        Some(dev_full()),
    );
    worker.wait(RUN_TIMEOUT).expect_code(0);
    coordinator.wait(RUN_TIMEOUT).expect_code(0).stdout_has(&["results: a"]);
    assert!(sb.path().join("a/result.json").is_file());
    assert_clean(&id);

    // The summary cannot be printed: exit 1, and the results are all there.
    let id = run_id("full-out");
    let done =
        run(skyisles_run(&sb, &id, "b", &["--islands", "ga:1", "--population", "12", "--max-generations", "20"])
            .stdout(dev_full()))
        .expect_code(1);
    assert!(done.stderr.contains("cannot print the summary"), "{}", done.stderr);
    for file in ["result.json", "solution.json", "history.csv", "migrations.csv"] {
        assert!(sb.path().join("b").join(file).is_file(), "{file} missing");
    }
    assert_clean(&id);
}

/// Asynchronous islands start together: the first to join waits at its starting
/// population until every island is there, so no migrants are sent to nobody (a fast
/// island once finished its run before a late neighbour had subscribed).
#[test]
fn asynchronous_islands_start_only_when_every_island_has_joined() {
    let sb = Sandbox::new();
    let id = run_id("together");
    let flags = ["--external-workers", "--islands", "ga:2", "--population", "12", "--max-generations", "300"];
    let coordinator = Spawned::start(&mut skyisles_run(&sb, &id, "out", &flags), sb.path(), "run");
    let out = sb.path().join("out");
    assert!(wait_until(RUN_TIMEOUT, || out.join("islands/plan.json").is_file()));
    let plan = plan_of(&out);
    let worker = |i: &str| Spawned::start(sb.skyisles().args(["worker", "--plan", &plan, "--island", i]), sb.path(), i);
    let first = worker("0");
    assert!(wait_until(RUN_TIMEOUT, || island_generations(&out, 0) >= 1), "island 0 never reported");
    std::thread::sleep(Duration::from_millis(700));
    assert_eq!(island_generations(&out, 0), 1, "island 0 ran ahead of its neighbour");
    let second = worker("1");
    coordinator.wait(RUN_TIMEOUT).expect_code(0);
    first.wait(RUN_TIMEOUT).expect_code(0);
    second.wait(RUN_TIMEOUT).expect_code(0);
    let edges: BTreeSet<(u32, u32)> = migration_edges(&out).into_iter().collect();
    assert_eq!(edges, [(0, 1), (1, 0)].into_iter().collect());
    assert_clean(&id);
}

/// Another local user cannot block a run: the shared-memory names derive from the
/// run's secret (a counter planted under the old, predictable name changes nothing),
/// and iceoryx2's own files live under a private per-user root, so a `/tmp/iceoryx2`
/// that root made unusable for others does not matter either.
#[test]
fn another_user_can_neither_block_a_run_nor_share_its_root() {
    use std::os::unix::fs::PermissionsExt;
    use std::os::unix::process::CommandExt;
    const NOBODY: u32 = 65534;
    let sb = Sandbox::new();
    let id = run_id("planted");
    // Planted by "another user": mode 0666, 16 bytes of 0xff, under the name a run with
    // this id once used.
    let planted = Path::new("/dev/shm")
        .join(format!("sky_{id}_9204dd183d1c4d8e1ff592a30766ffa6765aa8b5_node.0_10_0.global_mgmt"));
    std::fs::write(&planted, [0xffu8; 16]).unwrap();
    let remove = RemoveOnDrop(planted.clone());
    std::fs::set_permissions(&planted, std::fs::Permissions::from_mode(0o666)).unwrap();
    run(&mut skyisles_run(&sb, &id, "out", &["--islands", "ga:2", "--population", "8", "--max-generations", "20"]))
        .expect_code(0);
    assert!(planted.exists(), "a file that is not the run's own was removed");

    // Root's /tmp/iceoryx2, closed to others, and a run by an unprivileged user.
    let shared_root = Path::new("/tmp/iceoryx2");
    let made = std::fs::create_dir(shared_root).is_ok();
    if made {
        std::fs::set_permissions(shared_root, std::fs::Permissions::from_mode(0o750)).unwrap();
    }
    let is_root =
        std::fs::metadata("/proc/self").map(|m| std::os::unix::fs::MetadataExt::uid(&m) == 0).unwrap_or(false);
    if is_root {
        let home = sb.path().join("nobody");
        std::fs::create_dir(&home).unwrap();
        let c_path = std::ffi::CString::new(home.to_string_lossy().as_bytes()).unwrap();
        // SAFETY: chown(2) on a NUL-terminated path.
        #[allow(unsafe_code)]
        let chowned = unsafe { libc::chown(c_path.as_ptr(), NOBODY, NOBODY) } == 0;
        std::fs::set_permissions(sb.path(), std::fs::Permissions::from_mode(0o755)).unwrap();
        let id = run_id("nobody");
        let mut cmd = sb.skyisles();
        cmd.current_dir(&home).args(["run", "--run-id", &id, "--out", "out", "--islands", "ga:2"]);
        cmd.args(["--population", "8", "--max-generations", "20"]).uid(NOBODY).gid(NOBODY);
        assert!(chowned, "chown to nobody failed");
        {
            run(&mut cmd).expect_code(0);
            assert!(home.join("out/result.json").is_file());
            assert_clean(&id);
        }
    } else {
        eprintln!("not root: the run by another user is not tried");
    }
    if made {
        let _ = std::fs::remove_dir(shared_root);
    }
    drop(remove);
    assert_clean(&id);
}

/// A worker started with a copied and edited plan (same run, same secret, other
/// settings) is not part of the run: its messages carry another tag, so the
/// coordinator rejects and counts its reports, and it never hears the coordinator's
/// start signal either; the run's own island 0 is the one reported.
#[test]
fn a_worker_with_an_edited_plan_is_rejected_and_counted() {
    let sb = Sandbox::new();
    let id = run_id("rogue");
    let flags = ["--islands", "ga:1,ipso:1", "--population", "12", "--max-generations", "1000000"];
    let coordinator = Spawned::start(
        &mut skyisles_run(&sb, &id, "out", &[&flags[..], &["--stagnation", "0", "--time-limit", "4"]].concat()),
        sb.path(),
        "run",
    );
    let out = sb.path().join("out");
    assert!(wait_until(RUN_TIMEOUT, || island_generations(&out, 1) > 20), "the run never got going");
    let plan = std::fs::read_to_string(out.join("islands/plan.json")).unwrap();
    let edited = plan.replacen("\"population\": 12", "\"population\": 30", 1);
    assert_ne!(edited, plan, "the plan names the population");
    // Its own folder (in the run's, the island's lock would refuse it before it sends
    // anything: one island, one process).
    let islands = std::fs::canonicalize(out.join("islands")).unwrap().display().to_string();
    let elsewhere = sb.path().join("rogue");
    std::fs::create_dir_all(elsewhere.join("island-0")).unwrap();
    let edited = edited.replace(&format!("\"{islands}\""), &format!("\"{}\"", elsewhere.display()));
    assert!(edited.contains(&elsewhere.display().to_string()), "the plan names its folder");
    let rogue_plan = sb.write("rogue-plan.json", &edited);
    let rogue = Spawned::start(
        sb.skyisles().args(["worker", "--plan"]).arg(&rogue_plan).args(["--island", "0", "--join-timeout", "1"]),
        sb.path(),
        "rogue",
    );
    let done = coordinator.wait(RUN_TIMEOUT).expect_code(0);
    assert!(done.stderr.contains("progress reports rejected"), "{}", done.stderr);
    let result = read_json(&out.join("result.json"));
    let island = &result["islands"][0];
    assert_eq!(island["status"], "finished", "{island}");
    // The honest island (population 12) ran all along: far more than a start of 30.
    assert!(island["evaluations"].as_u64().unwrap() > 12 * 1000, "{island}");
    let rogue = rogue.wait(RUN_TIMEOUT);
    assert_eq!(rogue.code, Some(3), "the rogue leaves when the coordinator is gone: {}", rogue.stderr);
    assert_clean(&id);
}

// Output folders: one run at a time per folder and per run id, nothing of the user's
// removed, a set of outputs that is whole or says it is not, and the best solution
// written before anything else.

/// Island flags of a run that goes on until it is stopped.
const ENDLESS: [&str; 8] =
    ["--islands", "ga:1,ipso:1", "--population", "12", "--max-generations", "1000000", "--stagnation", "0"];
/// Island flags of a run of a second or so.
const QUICK: [&str; 8] = ["--islands", "ga:1,ipso:1", "--population", "12", "--max-generations", "60", "--seed", "3"];

fn read_text(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

#[test]
fn a_second_run_into_a_live_runs_folder_or_with_its_run_id_is_refused() {
    let sb = Sandbox::new();
    let id = run_id("busy");
    let first = Spawned::start(&mut skyisles_run(&sb, &id, "out", &ENDLESS), sb.path(), "first");
    let pid = first.pid();
    let out = sb.path().join("out");
    assert!(
        wait_until(RUN_TIMEOUT, || island_generations(&out, 0) > 10 && island_generations(&out, 1) > 10),
        "the first run never got going"
    );
    let other = run_id("busy-other");
    run(&mut skyisles_run(&sb, &other, "out", &QUICK)).expect_code(2).stderr_has(&[
        "--out out",
        "another skyisles run is writing into this folder",
        &format!("(pid {pid})"),
    ]);
    run(&mut skyisles_run(&sb, &id, "elsewhere", &QUICK)).expect_code(2).stderr_has(&[
        &format!("--run-id {id}"),
        "a live run of yours has this id",
        &format!("(pid {pid})"),
    ]);
    assert!(!sb.path().join("elsewhere").exists(), "a refused run writes nothing");
    // The first run was not disturbed: stopped by Ctrl-C, it writes its own results.
    send_signal(pid, libc::SIGINT);
    first.wait(RUN_TIMEOUT).expect_code(130);
    let result = read_json(&out.join("result.json"));
    assert_eq!(result["interrupted"], true);
    assert_eq!(result["islands"].as_array().unwrap().len(), 2);
    let history = read_text(&out.join("history.csv"));
    assert!(history.lines().skip(1).all(|l| l.starts_with("0,ga,") || l.starts_with("1,ipso,")), "mixed history");
    assert_clean(&id);
    assert_clean(&other);
}

#[test]
fn a_folder_of_ones_own_is_refused_unless_forced_and_its_files_are_never_removed() {
    let sb = Sandbox::new();
    let id = run_id("mine");
    let mine = sb.path().join("mine");
    std::fs::create_dir_all(mine.join("islands")).unwrap();
    sb.write("mine/notes.txt", "my notes");
    sb.write("mine/islands/data.txt", "my data");
    let before = tree(&mine);
    run(&mut skyisles_run(&sb, &id, "mine", &QUICK)).expect_code(2).stderr_has(&[
        "--out: mine",
        "not empty",
        "--force",
    ]);
    assert_eq!(tree(&mine), before, "a refused run writes nothing");
    run(&mut skyisles_run(&sb, &id, "mine", &[&QUICK[..], &["--force"]].concat())).expect_code(0);
    assert!(mine.join("result.json").is_file() && mine.join("islands/plan.json").is_file());
    // It holds a finished run now: the next run needs no --force and replaces that
    // run's files, only those.
    run(&mut skyisles_run(&sb, &id, "mine", &QUICK)).expect_code(0);
    assert!(mine.join("islands/island-1/history.csv").is_file());
    // BCD into the island run's folder: the island run's migrations and island files go.
    run(sb.skyisles().args(["run", "--algorithm", "bcd", "--out", "mine", "--quiet"])).expect_code(0);
    assert_eq!(read_json(&mine.join("result.json"))["method"], "bcd");
    let expected = ["history.csv", "islands", "islands/data.txt", "manifest.json", "notes.txt", "result.json"];
    assert_eq!(tree(&mine), [&expected[..], &["solution.json"]].concat());
    assert_eq!(read_text(&mine.join("notes.txt")), "my notes");
    assert_eq!(read_text(&mine.join("islands/data.txt")), "my data");
    // Without files of the user's, nothing of the island run is left at all.
    run(&mut skyisles_run(&sb, &id, "mix", &QUICK)).expect_code(0);
    run(sb.skyisles().args(["run", "--algorithm", "bcd", "--out", "mix", "--quiet"])).expect_code(0);
    assert_eq!(tree(&sb.path().join("mix")), ["history.csv", "manifest.json", "result.json", "solution.json"]);
    assert_clean(&id);
}

#[test]
fn a_run_folder_that_was_killed_or_changed_is_recognised_as_incomplete() {
    let sb = Sandbox::new();
    let id = run_id("torn");
    let out = sb.path().join("out");
    run(&mut skyisles_run(&sb, &id, "out", &QUICK)).expect_code(0);
    run(sb.skyisles().args(["plot", "out"])).expect_code(0);
    // A history.csv that is not the one this result.json was written with (what a kill
    // between the final writes left before).
    let history = read_text(&out.join("history.csv"));
    std::fs::write(out.join("history.csv"), format!("{history}0,ga,100000,99,true,NaN,1,1\n")).unwrap();
    run(sb.skyisles().args(["plot", "out"])).expect_code(2).stderr_has(&["incomplete run output", "history.csv"]);
    run(sb.skyisles().args(["evaluate", "--solution", "out/solution.json"])).expect_code(0);
    std::fs::write(out.join("solution.json"), crate::support::straight_solution_json(40, 0.5)).unwrap();
    run(sb.skyisles().args(["evaluate", "--solution", "out/solution.json"]))
        .expect_code(2)
        .stderr_has(&["--solution", "solution.json is not the file the run wrote"]);
    // Killed mid-run: the earlier run's outputs are not left beside the new run's files.
    let mut second = Spawned::start(&mut skyisles_run(&sb, &id, "out", &ENDLESS), sb.path(), "second");
    let plan = out.join("islands/plan.json").to_string_lossy().into_owned();
    // Its workers run (so it has claimed the folder) and have written generations.
    assert!(
        wait_until(RUN_TIMEOUT, || processes_with(&[&plan]).len() == 2 && island_generations(&out, 0) > 10),
        "the second run never got going"
    );
    second.kill9();
    assert!(wait_until(Duration::from_secs(5), || processes_with(&[&plan]).is_empty()), "workers outlived the kill");
    for f in ["result.json", "solution.json", "history.csv", "migrations.csv"] {
        assert!(!out.join(f).exists(), "{f} of the earlier run is still there");
    }
    assert_eq!(read_json(&out.join("manifest.json"))["complete"], false);
    run(sb.skyisles().args(["plot", "out"])).expect_code(2);
    // The folder is reusable, and whole again (a run long enough to reap the killed
    // run's dead nodes, as in the killed-coordinator test above).
    run(&mut skyisles_run(
        &sb,
        &id,
        "out",
        &["--islands", "ga:1,ipso:1", "--population", "16", "--max-generations", "200"],
    ))
    .expect_code(0);
    run(sb.skyisles().args(["plot", "out"])).expect_code(0);
    assert_eq!(read_json(&out.join("manifest.json"))["complete"], true);
    assert_clean(&id);
}

/// A disk too small for a worker's first checkpoint: the worker ends on its error, and
/// the coordinator says that error, not only that the island never joined.
#[test]
fn a_worker_that_ends_on_an_error_has_it_told_by_the_coordinator() {
    let sb = Sandbox::new();
    let Some(disk) = tmpfs_mount_point(&sb) else { return };
    let id = run_id("tiny");
    // 32 KiB hold the plan and the island's first files, not its checkpoint (about
    // 190 KiB at population 100).
    let script = r#"mount -t tmpfs -o size=32k tmpfs "$1" || exit 99
exec "$2" run --run-id "$3" --out "$1/out" --islands ga:1 --max-generations 100 --stagnation 0 --seed 1 --no-polish --quiet"#;
    let mut cmd = Command::new("unshare");
    cmd.args(["-m", "--propagation", "private", "sh", "-c", script, "sh"])
        .arg(&disk)
        .arg(crate::support::skyisles_bin())
        .arg(&id);
    Spawned::start(&mut cmd, sb.path(), "tiny").wait(RUN_TIMEOUT).expect_code(1).stderr_has(&[
        "island 0 lost: its worker died: cannot write",
        "checkpoint.bin: No space left on device",
        "never joined",
        "; island 0: cannot write",
    ]);
    assert_clean(&id);
}

/// A folder of `sb` to mount a small tmpfs on, or `None` (the test is skipped, and says
/// so) where none can be mounted.
fn tmpfs_mount_point(sb: &Sandbox) -> Option<PathBuf> {
    let disk = sb.path().join("disk");
    std::fs::create_dir(&disk).unwrap();
    if can_mount_tmpfs(&disk) {
        Some(disk)
    } else {
        eprintln!("skipped: no tmpfs can be mounted in a private mount namespace here (needs root and unshare -m)");
        None
    }
}

/// Whether a tmpfs can be mounted in a private mount namespace here (root, util-linux's
/// unshare, and a kernel and container that allow it).
fn can_mount_tmpfs(dir: &Path) -> bool {
    Command::new("unshare")
        .args(["-m", "--propagation", "private", "sh", "-c", "mount -t tmpfs -o size=64k tmpfs \"$0\""])
        .arg(dir)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

#[test]
fn a_full_disk_keeps_the_solution_and_the_result_and_names_what_it_could_not_write() {
    let sb = Sandbox::new();
    let Some(disk) = tmpfs_mount_point(&sb) else { return };
    let id = run_id("full");
    let copy = sb.path().join("copy");
    // The island's own files fit in 400 KiB (a 4001-line history of ~240 KiB and its
    // checkpoint); the run's merged history.csv, as large again, does not fit beside
    // them. The folder is copied out of the namespace for the checks.
    let script = r#"mount -t tmpfs -o size=400k tmpfs "$1" || exit 99
"$2" run --run-id "$3" --out "$1/out" --islands ga:1 --population 12 --max-generations 4000 --stagnation 0 --seed 1 --quiet
rc=$?
cp -a "$1/out" "$4" || exit 98
exit $rc"#;
    let mut cmd = Command::new("unshare");
    cmd.args(["-m", "--propagation", "private", "sh", "-c", script, "sh"])
        .arg(&disk)
        .arg(crate::support::skyisles_bin())
        .arg(&id)
        .arg(&copy);
    let done = Spawned::start(&mut cmd, sb.path(), "full").wait(RUN_TIMEOUT).expect_code(1);
    let done = done.stderr_has(&["could not write", "history.csv (No space left on device"]);
    assert!(!done.stderr.contains("solution.json (") && !done.stderr.contains("result.json ("), "{}", done.stderr);
    // The best solution and the result are there, whole, and agree.
    let result = read_json(&copy.join("result.json"));
    let solution = read_json(&copy.join("solution.json"));
    for key in ["waypoints", "delta"] {
        assert_eq!(result["solution"][key], solution[key], "{key}");
    }
    assert_eq!(result["scenario"], solution["scenario"]);
    assert_eq!(result["feasible"], true);
    // No temporary is left behind, and the folder says what is missing.
    let files = tree(&copy);
    assert!(files.iter().all(|f| !f.contains(".tmp")), "{files:?}");
    assert!(!copy.join("history.csv").exists());
    let manifest = read_json(&copy.join("manifest.json"));
    assert_eq!(manifest["complete"], false);
    assert_eq!(manifest["pending"], serde_json::json!(["history.csv"]));
    run(sb.skyisles().arg("plot").arg(&copy)).expect_code(2).stderr_has(&["incomplete", "history.csv"]);
    run(sb.skyisles().arg("evaluate").arg("--solution").arg(copy.join("solution.json"))).expect_code(0);
    assert_clean(&id);
}

#[test]
fn an_out_path_that_is_a_file_is_refused_before_any_work() {
    let sb = Sandbox::new();
    let file = sb.write("taken", "my file");
    let done = run(sb.skyisles().args(["run", "--algorithm", "bcd", "--out", "taken"]))
        .expect_code(2)
        .stderr_has(&["--out: taken", "is not a folder"]);
    assert!(!done.stderr.contains("running the BCD baseline") && !done.stdout.contains("best:"), "{}", done.stderr);
    let id = run_id("file-out");
    run(&mut skyisles_run(&sb, &id, "taken", &QUICK)).expect_code(2).stderr_has(&["--out: taken", "is not a folder"]);
    assert_eq!(read_text(&file), "my file");
    assert_clean(&id);
}

/// `--constraints` and `--repair` choose the islands' constraint handling and repair
/// (over a config file's), and refuse other values naming the flag.
#[test]
fn constraint_handling_and_repair_are_flags() {
    let sb = Sandbox::new();
    let config = sb.write("paper.toml", "constraints = \"paper\"\nrepair = true\n");
    let id = run_id("flags");
    let flags = ["--islands", "ga:1,pso:1", "--population", "8", "--max-generations", "5", "--quiet"];
    let with = [&flags[..], &["--constraints", "feasibility", "--repair", "off", "--config", "paper.toml"]].concat();
    // The default exact split is written by the repair: without it, say so.
    run(&mut skyisles_run(&sb, &id, "out", &with)).expect_code(2).stderr_has(&["repair = false", "split = genome"]);
    let with = [&with[..], &["--split", "genome"]].concat();
    run(&mut skyisles_run(&sb, &id, "out", &with)).expect_code(0);
    let result = read_json(&sb.path().join("out/result.json"));
    assert_eq!(result["run_config"]["split"], "genome");
    for island in result["run_config"]["islands"].as_array().unwrap() {
        assert_eq!(island["constraints"], "feasibility", "{island}");
        assert_eq!(island["repair"], false, "{island}");
    }
    run(&mut skyisles_run(&sb, &id, "file", &[&flags[..], &["--config", config.to_str().unwrap()]].concat()))
        .expect_code(0);
    let result = read_json(&sb.path().join("file/result.json"));
    assert_eq!(result["run_config"]["islands"][0]["constraints"], "paper");
    assert_eq!(result["run_config"]["split"], "exact", "the default split");
    for (flag, value) in [("--constraints", "deb"), ("--repair", "yes"), ("--split", "lp")] {
        run(sb.skyisles().args(["run", flag, value])).expect_code(2).stderr_has(&[flag, value]);
    }
    assert_clean(&id);
}

/// The default run finds a feasible plan at 30 dBW, where the seed's GA and IPSO under
/// the seed's handling (without the final polish, which would repair it) find none.
/// With this short budget (300 generations) the islands' best, polished, is within
/// 0.5 % of BCD's value, and so are the islands alone (`--no-polish`), thanks to the
/// memetic island's climbs (37.409 against 37.400 Mbit measured; GA and IPSO alone
/// reached 24.56).
#[test]
fn a_default_run_at_30_dbw_is_feasible_and_near_bcd() {
    let sb = Sandbox::new();
    let power = ["--set", "power.p_wpt_w=30 dBW"];
    let summary = |done: crate::support::Finished| -> Value { serde_json::from_str(&done.stdout).expect("JSON") };
    let bcd = summary(
        run(sb.skyisles().args(["run", "--algorithm", "bcd", "--json", "--out", "bcd"]).args(power)).expect_code(0),
    );
    let id = run_id("default30");
    let flags = [&power[..], &["--max-generations", "300", "--seed", "1", "--json"]].concat();
    let islands = summary(run(&mut skyisles_run(&sb, &id, "islands", &flags)).expect_code(0));
    assert_eq!(islands["feasible"], true, "{islands}");
    let (ours, theirs) = (islands["delivered_mbit"].as_f64().unwrap(), bcd["delivered_mbit"].as_f64().unwrap());
    assert!(ours >= 0.995 * theirs, "{ours} Mbit against BCD's {theirs}");
    let result = read_json(&sb.path().join("islands/result.json"));
    let polish = &result["polish"];
    assert_eq!(polish["applied"], true, "{polish}");
    assert!(polish["islands_mbit"].as_f64().unwrap() <= ours, "the polish made it worse: {polish}");
    let raw = [&flags[..], &["--no-polish"]].concat();
    let alone = summary(run(&mut skyisles_run(&sb, &id, "alone", &raw)).expect_code(0));
    let alone_mbit = alone["delivered_mbit"].as_f64().unwrap();
    assert!(alone["feasible"] == true && alone_mbit >= 0.995 * theirs, "{alone_mbit} against BCD's {theirs}");
    assert!(alone_mbit <= ours, "the polished run ({ours}) is below the islands alone ({alone_mbit})");
    assert!(read_json(&sb.path().join("alone/result.json")).get("polish").is_none());
    // The seed's algorithms (a memetic island's BCD climbs would find a feasible plan).
    let paper = [&raw[..], &["--constraints", "paper", "--split", "genome", "--islands", "ga:1,ipso:1"]].concat();
    let seeds = summary(run(&mut skyisles_run(&sb, &id, "paper", &paper)).expect_code(0));
    assert_eq!(seeds["feasible"], false, "the seed's handling finds nothing here: {seeds}");
    assert_clean(&id);
}

/// `--algorithm bcd-tran` is Tran's BCD as published: its result names it, is feasible
/// and delivers less than our BCD on the same scenario (71.29 against 73.05 Mbit at
/// 40 dBW measured); a `[bcd]` key of the run config applies over Tran's settings.
#[test]
fn bcd_tran_is_tran_s_scheme_below_ours() {
    let sb = Sandbox::new();
    let summary = |done: crate::support::Finished| -> Value { serde_json::from_str(&done.stdout).expect("JSON") };
    let ours =
        summary(run(sb.skyisles().args(["run", "--algorithm", "bcd", "--json", "--out", "ours"])).expect_code(0));
    let tran =
        summary(run(sb.skyisles().args(["run", "--algorithm", "bcd-tran", "--json", "--out", "tran"])).expect_code(0));
    let result = read_json(&sb.path().join("tran/result.json"));
    assert_eq!(result["method"], "bcd-tran");
    assert_eq!(result["run_config"]["bcd"]["joint_delta"], false, "{}", result["run_config"]);
    assert_eq!(result["run_config"]["bcd"]["multi_start"], false);
    assert_eq!(tran["feasible"], true, "{tran}");
    let (t, o) = (tran["delivered_mbit"].as_f64().unwrap(), ours["delivered_mbit"].as_f64().unwrap());
    assert!(t < o, "Tran's {t} Mbit is not below ours {o}");
    // A [bcd] key applies over Tran's settings: with the joint step back on it is ours
    // from the V alone (a different value from Tran's).
    let config = sb.write("joint.toml", "[bcd]\njoint_delta = true\n");
    run(sb.skyisles().args(["run", "--algorithm", "bcd-tran", "--quiet", "--out", "joint", "--config"]).arg(&config))
        .expect_code(0);
    let joint = read_json(&sb.path().join("joint/result.json"));
    assert_eq!(
        (&joint["run_config"]["bcd"]["joint_delta"], &joint["run_config"]["bcd"]["multi_start"]),
        (&serde_json::json!(true), &serde_json::json!(false))
    );
}

/// `--algorithm multistart` climbs `--starts` random starts with BCD's blocks: the same
/// seed gives the same plan (whatever the thread count), its history has a row per
/// start with the best so far never falling, SIGINT ends it with the best so far, and
/// bad `--starts` are named.
#[test]
fn multistart_is_reproducible_and_keeps_its_best_start() {
    let sb = Sandbox::new();
    let summary = |done: crate::support::Finished| -> Value { serde_json::from_str(&done.stdout).expect("JSON") };
    let flags = ["run", "--algorithm", "multistart", "--starts", "3", "--seed", "4", "--json", "--out"];
    let a = summary(run(sb.skyisles().args(flags).arg("a")).expect_code(0));
    let b = summary(run(sb.skyisles().args(flags).arg("b")).expect_code(0));
    assert_eq!(a["feasible"], true, "{a}");
    assert_eq!(a["delivered_mbit"], b["delivered_mbit"]);
    let solution = |d: &str| std::fs::read_to_string(sb.path().join(d).join("solution.json")).unwrap();
    assert_eq!(solution("a"), solution("b"));
    let result = read_json(&sb.path().join("a/result.json"));
    assert_eq!(result["method"], "multistart");
    assert_eq!(result["run_config"]["starts"], 3);
    let history = std::fs::read_to_string(sb.path().join("a/history.csv")).unwrap();
    let best: Vec<f64> = history.lines().skip(1).map(|l| l.split(',').nth(4).unwrap().parse().unwrap()).collect();
    assert_eq!(best.len(), 3, "{history}");
    assert!(best.windows(2).all(|w| w[0] <= w[1]), "{history}");
    assert_eq!(best[2], a["delivered_mbit"].as_f64().unwrap());
    assert_times_agree(&sb.path().join("a"));
    // SIGINT ends it with the best of the starts climbed so far (exit 130).
    let long = ["run", "--algorithm", "multistart", "--starts", "10000", "--seed", "4", "--json", "--out", "long"];
    let spawned = Spawned::start(sb.skyisles().args(long), sb.path(), "multistart");
    std::thread::sleep(Duration::from_millis(1500));
    send_signal(spawned.pid(), libc::SIGINT);
    let done = spawned.wait(RUN_TIMEOUT).expect_code(130);
    let interrupted = summary(done);
    assert_eq!(interrupted["interrupted"], true, "{interrupted}");
    assert!(interrupted["stop_reason"].as_str().unwrap().starts_with("interrupted"), "{interrupted}");
    assert!(read_json(&sb.path().join("long/result.json"))["interrupted"] == true, "result.json says so too");
    for (args, needle) in [
        (&["--algorithm", "multistart", "--starts", "0"][..], "starts = 0"),
        (&["--algorithm", "multistart", "--starts", "10001"][..], "starts = 10001"),
        (&["--starts", "3"][..], "--starts"),
    ] {
        run(sb.skyisles().args(["run", "--out", "bad"]).args(args)).expect_code(2).stderr_has(&[needle]);
    }
}

/// A memetic island in a `--sync` run: the same seed gives the same plan, generations
/// and evaluations (its searches enter at fixed generations, however long they take),
/// and its best is at least BCD's on the same scenario before the final polish. A
/// `[memetic]` base that is itself memetic is refused.
#[test]
fn a_sync_memetic_run_is_reproducible_and_climbs_to_bcd_s_level() {
    let sb = Sandbox::new();
    let summary = |done: crate::support::Finished| -> Value { serde_json::from_str(&done.stdout).expect("JSON") };
    let bcd = summary(run(sb.skyisles().args(["run", "--algorithm", "bcd", "--json", "--out", "bcd"])).expect_code(0));
    let id = run_id("memetic");
    let flags =
        ["--islands", "ga:1,memetic:1", "--sync", "--seed", "2", "--max-generations", "300", "--no-polish", "--json"];
    let a = summary(run(&mut skyisles_run(&sb, &id, "a", &flags)).expect_code(0));
    let b = summary(run(&mut skyisles_run(&sb, &id, "b", &flags)).expect_code(0));
    for key in ["delivered_mbit", "generations", "evaluations", "stop_reason"] {
        assert_eq!(a[key], b[key], "{key}: {a} against {b}");
    }
    let solution = |d: &str| std::fs::read_to_string(sb.path().join(d).join("solution.json")).unwrap();
    assert_eq!(solution("a"), solution("b"));
    let (ours, theirs) = (a["delivered_mbit"].as_f64().unwrap(), bcd["delivered_mbit"].as_f64().unwrap());
    assert!(a["feasible"] == true && ours >= theirs * (1.0 - 1e-4), "{ours} Mbit against BCD's {theirs}");
    let result = read_json(&sb.path().join("a/result.json"));
    assert_eq!(result["run_config"]["islands"][1]["algorithm"]["memetic"]["every"], 20, "{}", result["run_config"]);
    // The example config of deploy/examples: its base and interval reach the island.
    let example = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/examples/memetic.toml");
    let short = ["--islands", "ga:1,memetic:1", "--max-generations", "50", "--no-polish", "--quiet", "--config"];
    run(skyisles_run(&sb, &id, "example", &short).arg(&example)).expect_code(0);
    let memetic =
        &read_json(&sb.path().join("example/result.json"))["run_config"]["islands"][1]["algorithm"]["memetic"];
    assert_eq!(memetic["every"], 40, "{memetic}");
    assert_eq!(memetic["base"]["ipso"]["population"], 60, "{memetic}");
    let config = sb.write("nested.toml", "[memetic]\nbase = \"memetic\"\n");
    run(sb.skyisles().args(["run", "--islands", "memetic:1", "--out", "bad", "--config"]).arg(&config))
        .expect_code(2)
        .stderr_has(&["memetic.base = memetic", "must be ga, ipso or pso"]);
    assert_clean(&id);
}

/// A `--sync` run interrupted before its first epoch was decided (here the first
/// migration is 100000 generations away) still ends with a result: the islands' final
/// reports, the best of them, marked interrupted (it used to say "no island reported a
/// solution").
#[test]
fn a_sync_run_interrupted_in_its_first_epoch_keeps_its_islands_best() {
    let sb = Sandbox::new();
    let id = run_id("firstepoch");
    let flags = [
        "--islands",
        "ga:1,ipso:1",
        "--sync",
        "--migration-interval",
        "100000",
        "--max-generations",
        "1000000",
        "--stagnation",
        "0",
        "--json",
    ];
    let coordinator = Spawned::start(&mut skyisles_run(&sb, &id, "out", &flags), sb.path(), "run");
    let out = sb.path().join("out");
    assert!(wait_until(RUN_TIMEOUT, || island_generations(&out, 0) > 50 && island_generations(&out, 1) > 50));
    send_signal(coordinator.pid(), libc::SIGINT);
    let done = coordinator.wait(RUN_TIMEOUT).expect_code(130);
    let summary: Value = serde_json::from_str(&done.stdout).unwrap_or_else(|e| panic!("{e}: {}", done.stderr));
    assert_eq!(summary["interrupted"], true, "{summary}");
    assert!(summary["delivered_mbit"].as_f64().unwrap() > 0.0, "{summary}");
    let result = read_json(&out.join("result.json"));
    let best =
        result["islands"].as_array().unwrap().iter().map(|i| i["best_mbit"].as_f64().unwrap()).fold(0.0, f64::max);
    assert_eq!(result["delivered_mbit"].as_f64().unwrap(), best, "the best of the islands' final reports");
    assert!(result["generations"].as_u64().unwrap() > 50, "{}", result["generations"]);
    assert_clean(&id);
}

/// A worker killed right after each of its checkpoints (the moment its last history
/// rows may still be in its buffer) and resumed from it with `--respawn` loses no row:
/// island 1's merged history has every generation from 0 to its last, once.
#[test]
fn a_worker_killed_after_its_checkpoints_loses_no_history_row() {
    use std::os::unix::fs::MetadataExt;
    let sb = Sandbox::new();
    let id = run_id("rows");
    let flags = [
        "--islands",
        "ga:1,ipso:1",
        "--population",
        "1000",
        "--max-generations",
        "1000000",
        "--stagnation",
        "0",
        "--time-limit",
        "8",
        "--respawn",
        "--no-polish",
    ];
    let coordinator = Spawned::start(&mut skyisles_run(&sb, &id, "out", &flags), sb.path(), "run");
    let out = sb.path().join("out");
    let checkpoint = out.join("islands/island-1/checkpoint.bin");
    let plan = out.join("islands/plan.json").to_string_lossy().into_owned();
    let stamp = || std::fs::metadata(&checkpoint).map(|m| (m.ino(), m.mtime_nsec())).ok();
    let mut kills = 0;
    for _ in 0..4 {
        // The worker first, so the kill follows the checkpoint within a fraction of a
        // millisecond: well before its next flush of history rows (every 10 generations).
        if !wait_until(Duration::from_secs(5), || processes_with(&[&plan, "--island 1"]).len() == 1) {
            break;
        }
        let worker = processes_with(&[&plan, "--island 1"])[0];
        let before = stamp();
        let deadline = std::time::Instant::now() + Duration::from_secs(5);
        while stamp().is_none() || stamp() == before {
            if std::time::Instant::now() > deadline {
                break;
            }
            std::thread::sleep(Duration::from_micros(100));
        }
        send_signal(worker, libc::SIGKILL);
        kills += 1;
        std::thread::sleep(Duration::from_millis(300));
    }
    assert!(kills >= 2, "island 1 was killed {kills} times");
    coordinator.wait(RUN_TIMEOUT).expect_code(0);
    let text = std::fs::read_to_string(out.join("history.csv")).unwrap();
    let generations: Vec<u64> = text
        .lines()
        .skip(1)
        .filter(|l| l.starts_with("1,"))
        .map(|l| l.split(',').nth(2).unwrap().parse().unwrap())
        .collect();
    let last = *generations.iter().max().unwrap();
    let missing: Vec<u64> = (0..=last).filter(|g| !generations.contains(g)).collect();
    assert!(missing.is_empty(), "generations missing from island 1's history: {missing:?}");
    assert_clean(&id);
}

/// What a run whose workers died while they were starting leaves under the user root
/// (node and service records of its prefix, and nothing in /dev/shm) is removed by the
/// next run once it is a minute old (a starting run's are younger); a file of another
/// prefix, and a fresh record, are left alone.
#[test]
fn stale_records_under_the_user_root_are_removed_at_start() {
    use std::os::unix::fs::MetadataExt;
    let sb = Sandbox::new();
    let uid = std::fs::metadata("/proc/self").unwrap().uid();
    let root = std::env::temp_dir().join(format!("skyisles-{uid}"));
    let stale = run_id("records");
    let prefix = format!("sky_{stale}_0badcafe_");
    let planted = [
        root.join("services").join(format!("{prefix}02e46d6caa5428253bc846c607c5dd5192fd39cf.service")),
        root.join("nodes").join(format!("{prefix}950738023093639550072883514155.node_monitor_context")),
    ];
    let other = root.join("services").join("not-a-run.service");
    let fresh = root.join("services").join(format!("sky_{}_0badcafe_00.service", run_id("fresh")));
    let an_hour_ago = std::time::SystemTime::now() - Duration::from_secs(3600);
    for file in planted.iter().chain([&other, &fresh]) {
        std::fs::create_dir_all(file.parent().unwrap()).unwrap();
        std::fs::write(file, "x").unwrap();
    }
    for file in &planted {
        std::fs::File::options().write(true).open(file).unwrap().set_modified(an_hour_ago).unwrap();
    }
    let remove = (RemoveOnDrop(other.clone()), RemoveOnDrop(fresh.clone()));
    let id = run_id("sweeper");
    run(&mut skyisles_run(&sb, &id, "out", &["--islands", "ga:1", "--population", "8", "--max-generations", "5"]))
        .expect_code(0);
    for file in &planted {
        assert!(!file.exists(), "{} remains", file.display());
    }
    assert!(other.exists(), "a file of no run was removed");
    assert!(fresh.exists(), "a record of a run that may be starting was removed");
    drop(remove);
    assert_clean(&id);
}

/// A run's settings are data: `--print-settings` writes them as a file, `--config`
/// reads it back as it was, and the run it makes is the run of the flags that made it
/// (bit for bit, `--sync`). `--setting` reaches a key that has no flag of its own.
#[test]
fn printed_settings_run_the_same_run_as_the_flags() {
    let sb = Sandbox::new();
    let flags =
        ["--islands", "ga:1,memetic:1", "--population", "10", "--max-generations", "30", "--sync", "--seed", "5"];
    let printed = run(sb.skyisles().arg("run").args(flags).args(["--setting", "memetic.every=7", "--print-settings"]))
        .expect_code(0)
        .stdout;
    assert!(printed.contains("max_generations = 30") && printed.contains("every = 7"), "{printed}");
    let file = sb.write("settings.toml", &printed);
    let again = run(sb.skyisles().args(["run", "--print-settings", "--config"]).arg(&file)).expect_code(0).stdout;
    assert_eq!(again, printed, "a settings file reads back as it was written");
    let (a, b) = (run_id("settings-a"), run_id("settings-b"));
    let with_flags = [&flags[..], &["--setting", "memetic.every=7", "--quiet"]].concat();
    run(&mut skyisles_run(&sb, &a, "a", &with_flags)).expect_code(0);
    run(skyisles_run(&sb, &b, "b", &["--quiet", "--config"]).arg(&file)).expect_code(0);
    let solution = |dir: &str| std::fs::read_to_string(sb.path().join(dir).join("solution.json")).unwrap();
    assert_eq!(solution("a"), solution("b"));
    let result = read_json(&sb.path().join("b/result.json"));
    assert_eq!(result["run_config"]["islands"][1]["algorithm"]["memetic"]["every"], 7, "{}", result["run_config"]);
    assert_clean(&a);
    assert_clean(&b);
}
