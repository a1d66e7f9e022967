//! `skyisles experiment` split into shards: `--list`, `--task I --tasks N` and the
//! cluster variables select the same runs; shards run one after the other or at once
//! into one folder give the unsharded tables; the merge names what is missing; bad
//! shard values exit 2.

use crate::experiment::{TINY, csv_rows, read};
use crate::support::{Sandbox, Spawned, run};
use std::collections::BTreeSet;
use std::path::Path;
use std::time::Duration;

/// How long one tiny experiment invocation may take before the test fails.
const TIMEOUT: Duration = Duration::from_secs(300);

/// The `--list` lines of `file` with `flags` and the environment `env`.
fn list(sb: &Sandbox, file: &Path, flags: &[&str], env: &[(&str, &str)]) -> Vec<String> {
    let mut cmd = sb.skyisles();
    cmd.arg("experiment").arg(file).arg("--list").args(flags).envs(env.iter().copied());
    run(&mut cmd).expect_code(0).stdout.lines().map(str::to_string).collect()
}

/// The fields of a `--list` line: index, experiments, point, method, seed, run.
fn fields(line: &str) -> Vec<&str> {
    line.split('\t').collect()
}

/// The run directories finished under `out/runs` (not the work folder).
fn finished(out: &Path) -> BTreeSet<String> {
    std::fs::read_dir(out.join("runs"))
        .map(|d| {
            d.flatten()
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .filter(|n| !n.starts_with('.'))
                .filter(|n| out.join("runs").join(n).join("spec.json").is_file())
                .collect()
        })
        .unwrap_or_default()
}

/// What the work folder holds (nothing once every run has finished).
fn work_left(out: &Path) -> Vec<String> {
    std::fs::read_dir(out.join("runs/.work"))
        .map(|d| d.flatten().map(|e| e.file_name().to_string_lossy().into_owned()).collect())
        .unwrap_or_default()
}

/// `runs.csv`'s rows without the wall-time column, sorted.
fn rows_without_wall_time(runs_csv: &Path) -> Vec<Vec<String>> {
    let header: Vec<String> =
        read(runs_csv).lines().next().unwrap_or_default().split(',').map(str::to_string).collect();
    let wall = header.iter().position(|h| h == "wall_time_s").expect("a wall_time_s column");
    let mut rows: Vec<Vec<String>> = csv_rows(runs_csv)
        .into_iter()
        .map(|mut r| {
            r.remove(wall);
            r
        })
        .collect();
    rows.sort();
    rows
}

/// Runs `skyisles experiment file --out out` with `flags` and `env`, expecting `code`.
fn experiment(sb: &Sandbox, file: &Path, out: &str, flags: &[&str], env: &[(&str, &str)], code: i32) -> String {
    let mut cmd = sb.skyisles();
    cmd.arg("experiment").arg(file).args(["--out", out]).args(flags).envs(env.iter().copied());
    let name = format!("experiment-{}", out.replace('/', "_"));
    Spawned::start(&mut cmd, sb.path(), &name).wait(TIMEOUT).expect_code(code).stderr
}

/// Two shards, one after the other, then the merge: the same `runs.csv` rows as the
/// unsharded experiment (but for the wall times). Between the shards the merge names
/// the second shard's runs as missing; a shard run again finds its runs finished.
#[test]
fn two_shards_then_a_merge_give_the_unsharded_runs() {
    let sb = Sandbox::new();
    let file = sb.write("tiny.toml", TINY);
    experiment(&sb, &file, "whole", &["--jobs", "1"], &[], 0);
    let whole = rows_without_wall_time(&sb.path().join("whole/tiny/runs.csv"));
    assert_eq!(whole.len(), 8);

    let all = list(&sb, &file, &[], &[]);
    let first = experiment(&sb, &file, "parts", &["--task", "0", "--tasks", "2", "--jobs", "1"], &[], 0);
    assert!(first.contains("shard 0 of 2 (--task 0 --tasks 2): 4 of 8 runs: 0 finished before, 4 to do"), "{first}");
    let parts = sb.path().join("parts");
    assert!(!parts.join("tiny").exists(), "a shard wrote tables");
    assert!(!parts.join("REPORT.md").exists(), "a shard wrote the report");

    // The merge with half the runs: it names the other half, by --list's numbers.
    let merged = experiment(&sb, &file, "parts", &["--no-run"], &[], 0);
    let report = read(&parts.join("REPORT.md"));
    assert!(report.contains("**4 runs are missing**"), "{report}");
    for line in all.iter().filter(|l| fields(l)[0].parse::<usize>().unwrap() % 2 == 1) {
        let f = fields(line);
        let name = format!("#{} ({}, {}, seed {})", f[0], f[2], f[3], f[4]);
        assert!(merged.contains(&name), "the merge does not name {name}:\n{merged}");
        assert!(report.contains(&name), "REPORT.md does not name {name}:\n{report}");
    }
    assert_eq!(csv_rows(&parts.join("tiny/runs.csv")).len(), 4);

    // Shard 0 again: nothing to do.
    let again = experiment(&sb, &file, "parts", &["--task", "0", "--tasks", "2"], &[], 0);
    assert!(again.contains("4 of 8 runs: 4 finished before, 0 to do"), "{again}");
    experiment(&sb, &file, "parts", &["--task", "1", "--tasks", "2", "--jobs", "1"], &[], 0);

    // The merge without flags runs nothing and misses nothing.
    let merged = experiment(&sb, &file, "parts", &[], &[], 0);
    assert!(merged.contains("8 runs: 8 finished before, 0 to do"), "{merged}");
    assert!(!merged.contains("missing"), "{merged}");
    assert!(!read(&parts.join("REPORT.md")).contains("missing"));
    assert_eq!(rows_without_wall_time(&parts.join("tiny/runs.csv")), whole);
    assert!(work_left(&parts).is_empty(), "{:?}", work_left(&parts));
}

/// `--list` is the same before and after runs, each shard's list is the full list's
/// lines with index I mod N, and a shard runs exactly the runs its list names, whether
/// chosen by flags or by Slurm's variables (offset by the array's first index).
#[test]
fn the_list_is_stable_and_names_what_each_task_runs() {
    let sb = Sandbox::new();
    let file = sb.write("tiny.toml", TINY);
    let all = list(&sb, &file, &[], &[]);
    assert_eq!(all.len(), 8);
    for (i, line) in all.iter().enumerate() {
        let f = fields(line);
        assert_eq!(f.len(), 6, "{line}");
        assert_eq!(f[0], i.to_string(), "{line}");
        assert_eq!(f[1], "tiny", "{line}");
    }
    // Definition order: points, then methods, then seeds.
    let order: Vec<String> = all.iter().map(|l| fields(l)[2..5].join(" ")).collect();
    assert_eq!(&order[..3], ["36 dBW ga 0", "36 dBW ga 1", "36 dBW pso 0"]);
    assert_eq!(order[7], "40 dBW pso 1");

    let out = sb.path().join("three");
    let mut done = BTreeSet::new();
    for task in 0..3usize {
        let flags = ["--task", &task.to_string(), "--tasks", "3"];
        let expected: Vec<String> =
            all.iter().filter(|l| fields(l)[0].parse::<usize>().unwrap() % 3 == task).cloned().collect();
        assert_eq!(list(&sb, &file, &flags, &[]), expected, "shard {task}");
        let mut with_jobs = flags.to_vec();
        with_jobs.extend(["--jobs", "1"]);
        experiment(&sb, &file, "three", &with_jobs, &[], 0);
        let now = finished(&out);
        let new: BTreeSet<String> = now.difference(&done).cloned().collect();
        let listed: BTreeSet<String> = expected.iter().map(|l| fields(l)[5].to_string()).collect();
        assert_eq!(new, listed, "shard {task} ran other runs than its list names");
        done = now;
    }
    assert_eq!(list(&sb, &file, &[], &[]), all, "the list changed once runs were finished");
    // A filter that stops reading ends it quietly (4000 lines: more than a pipe holds).
    sb.write("many.toml", &TINY.replace("seeds = 2", "seeds = 1000"));
    let mut cmd = std::process::Command::new("bash");
    cmd.arg("-c").arg("set -o pipefail; \"$0\" experiment many.toml --list | head -n 1");
    cmd.arg(crate::support::skyisles_bin()).current_dir(sb.path());
    let head = run(&mut cmd);
    assert_eq!(head.code, Some(0), "{}", head.stderr);
    assert_eq!(head.stdout, format!("{}\n", all[0]));
    assert!(head.stderr.is_empty(), "{}", head.stderr);

    // Slurm: --array=10-13 → task 12 is shard 2 of 4.
    let slurm = [
        ("SLURM_ARRAY_TASK_ID", "12"),
        ("SLURM_ARRAY_TASK_MIN", "10"),
        ("SLURM_ARRAY_TASK_MAX", "13"),
        ("SLURM_ARRAY_TASK_STEP", "1"),
        ("SLURM_ARRAY_TASK_COUNT", "4"),
    ];
    let shard2: Vec<String> = all.iter().filter(|l| fields(l)[0].parse::<usize>().unwrap() % 4 == 2).cloned().collect();
    assert_eq!(list(&sb, &file, &[], &slurm), shard2);
    let ran = experiment(&sb, &file, "slurm", &["--jobs", "1"], &slurm, 0);
    assert!(ran.contains("shard 2 of 4 (SLURM_ARRAY_TASK_ID=12"), "{ran}");
    let listed: BTreeSet<String> = shard2.iter().map(|l| fields(l)[5].to_string()).collect();
    assert_eq!(finished(&sb.path().join("slurm")), listed);
    // Explicit flags win over the environment; so does Kubernetes' index with --tasks.
    let shard1: Vec<String> = all.iter().filter(|l| fields(l)[0].parse::<usize>().unwrap() % 2 == 1).cloned().collect();
    assert_eq!(list(&sb, &file, &["--task", "1", "--tasks", "2"], &slurm), shard1);
    assert_eq!(list(&sb, &file, &["--tasks", "2"], &[("JOB_COMPLETION_INDEX", "1")]), shard1);
    // One shard of one is the whole experiment, tables and all.
    let whole = experiment(&sb, &file, "one", &["--task", "0", "--tasks", "1", "--jobs", "1"], &[], 0);
    assert!(whole.contains("8 runs: 0 finished before, 8 to do") && !whole.contains("shard"), "{whole}");
    assert_eq!(csv_rows(&sb.path().join("one/tiny/runs.csv")).len(), 8);
    // A merge inside a cluster job is no shard.
    let merged = experiment(&sb, &file, "three", &["--no-run"], &slurm, 0);
    assert!(merged.contains("8 runs: 8 finished before"), "{merged}");
}

/// Out-of-range and malformed shards are input errors (exit 2) naming the flag or the
/// variable, and nothing runs.
#[test]
fn bad_shards_exit_2_naming_the_flag_or_variable() {
    let sb = Sandbox::new();
    let file = sb.write("tiny.toml", TINY);
    type Case<'a> = (Vec<&'a str>, Vec<(&'a str, &'a str)>, &'a str);
    let cases: Vec<Case> = vec![
        (vec!["--task", "2", "--tasks", "2"], vec![], "--task 2: not below --tasks 2"),
        (vec!["--task", "0", "--tasks", "0"], vec![], "--tasks 0"),
        (vec!["--tasks", "0"], vec![], "--tasks 0"),
        (vec!["--task", "1"], vec![], "--task 1 needs --tasks"),
        (vec!["--tasks", "3"], vec![], "--tasks 3 needs --task I"),
        (vec!["--task", "-1", "--tasks", "2"], vec![], "'-1'"),
        (vec!["--task", "1", "--no-run"], vec![], "--no-run"),
        (vec![], vec![("SLURM_ARRAY_TASK_ID", "one"), ("SLURM_ARRAY_TASK_COUNT", "2")], "SLURM_ARRAY_TASK_ID=\"one\""),
        (vec![], vec![("SLURM_ARRAY_TASK_ID", "1"), ("SLURM_ARRAY_TASK_COUNT", "2x")], "SLURM_ARRAY_TASK_COUNT=\"2x\""),
        (vec![], vec![("SLURM_ARRAY_TASK_ID", "1"), ("SLURM_ARRAY_TASK_MIN", "z")], "SLURM_ARRAY_TASK_MIN=\"z\""),
        (vec![], vec![("SLURM_ARRAY_TASK_ID", "5"), ("SLURM_ARRAY_TASK_COUNT", "2")], "SLURM_ARRAY_TASK_ID=5"),
        (vec![], vec![("JOB_COMPLETION_INDEX", "0")], "JOB_COMPLETION_INDEX=0 is set"),
        (vec!["--tasks", "2"], vec![("JOB_COMPLETION_INDEX", "2")], "JOB_COMPLETION_INDEX=2: not below --tasks 2"),
    ];
    for (flags, env, fragment) in cases {
        for listing in [false, true] {
            let mut cmd = sb.skyisles();
            cmd.arg("experiment").arg(&file).args(["--out", "out"]).args(&flags).envs(env.iter().copied());
            if listing {
                cmd.arg("--list");
            }
            let done = run(&mut cmd);
            assert_eq!(done.code, Some(2), "{flags:?} {env:?} (--list: {listing}): stderr:\n{}", done.stderr);
            assert!(done.stderr.contains(fragment), "{flags:?} {env:?}: stderr lacks {fragment:?}:\n{}", done.stderr);
            assert!(done.stdout.is_empty(), "{flags:?} {env:?}: {}", done.stdout);
        }
    }
    assert!(!sb.path().join("out").exists(), "a refused shard started something");
}

/// Two shards started at once into one folder, and an unsharded invocation beside
/// them: every process ends well, each run is finished once in its place, nothing is
/// left in the work folder, and the tables are the unsharded experiment's.
#[test]
fn shards_started_at_once_share_one_folder() {
    let sb = Sandbox::new();
    // Longer runs, so that the processes overlap.
    let file = sb.write("tiny.toml", &TINY.replace("generations = 15", "generations = 400"));
    experiment(&sb, &file, "whole", &["--jobs", "1"], &[], 0);
    let whole = rows_without_wall_time(&sb.path().join("whole/tiny/runs.csv"));

    let start = |name: &str, env: &[(&str, &str)], flags: &[&str]| {
        let mut cmd = sb.skyisles();
        cmd.arg("experiment").arg(&file).args(["--out", "shared", "--jobs", "1"]).args(flags);
        Spawned::start(cmd.envs(env.iter().copied()), sb.path(), name)
    };
    let slurm = |id: &'static str| [("SLURM_ARRAY_TASK_ID", id), ("SLURM_ARRAY_TASK_COUNT", "2")];
    let shards = [start("shard0", &slurm("0"), &[]), start("shard1", &slurm("1"), &[])];
    let everything = start("everything", &[], &[]);
    for (i, shard) in shards.into_iter().enumerate() {
        let done = shard.wait(TIMEOUT).expect_code(0);
        assert!(done.stderr.contains(&format!("shard {i} of 2")), "{}", done.stderr);
        assert!(done.stderr.contains(&format!("shard {i} of 2 done")), "{}", done.stderr);
    }
    // It ran what the shards had not taken, and waited for the others' runs.
    let done = everything.wait(TIMEOUT).expect_code(0);
    assert!(!done.stderr.contains("missing"), "{}", done.stderr);

    let out = sb.path().join("shared");
    assert_eq!(finished(&out).len(), 8);
    assert!(work_left(&out).is_empty(), "left in the work folder: {:?}", work_left(&out));
    assert_eq!(rows_without_wall_time(&out.join("tiny/runs.csv")), whole);
    let merged = experiment(&sb, &file, "shared", &["--no-run"], &[], 0);
    assert!(merged.contains("8 finished before") && !merged.contains("missing"), "{merged}");
    assert_eq!(rows_without_wall_time(&out.join("tiny/runs.csv")), whole);
}
