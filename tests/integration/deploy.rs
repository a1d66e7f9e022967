//! The recipes of `deploy/`, each run as far as this machine allows: the Slurm array
//! script and the Kubernetes Indexed Job run their shards against a tiny experiment
//! (the script itself; the Job's container arguments), the systemd units pass
//! `systemd-analyze verify` and their commands run a run with two external workers,
//! the container recipe builds where a Docker daemon answers, and the GNU parallel
//! line of the docs runs where `parallel` is installed. A tool that is missing skips
//! its part, saying so.

use crate::experiment::{TINY, csv_rows, read};
use crate::support::{SHARD_VARIABLES, Sandbox, Spawned, bin_dir, run, run_id, skyisles_bin};
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

/// How long one step may take before the test fails.
const TIMEOUT: Duration = Duration::from_secs(300);

/// The repository's root.
fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().expect("the workspace").to_path_buf()
}

/// Whether `tool` is on PATH.
fn have(tool: &str) -> bool {
    std::env::var_os("PATH").is_some_and(|p| std::env::split_paths(&p).any(|d| d.join(tool).is_file()))
}

/// Says why a part of a test is skipped.
fn skip(what: &str, why: &str) {
    println!("skipped: {what}: {why}");
}

/// A PATH with the built binaries first.
fn path_with_binaries() -> std::ffi::OsString {
    let mut dirs = vec![bin_dir()];
    if let Some(p) = std::env::var_os("PATH") {
        dirs.extend(std::env::split_paths(&p));
    }
    std::env::join_paths(dirs).expect("a PATH")
}

/// A command run in the sandbox without any shard variable of the test's own
/// environment.
fn command(sb: &Sandbox, program: impl AsRef<std::ffi::OsStr>) -> Command {
    let mut c = Command::new(program);
    c.current_dir(sb.path()).env("NO_COLOR", "1").env("PATH", path_with_binaries());
    for v in SHARD_VARIABLES {
        c.env_remove(v);
    }
    c
}

/// The run directories of a shard's runs (`--list`'s last column) among `lines`.
fn runs_of(lines: &[String], task: usize, tasks: usize) -> BTreeSet<String> {
    lines
        .iter()
        .filter(|l| l.split('\t').next().and_then(|i| i.parse::<usize>().ok()).is_some_and(|i| i % tasks == task))
        .map(|l| l.rsplit('\t').next().unwrap_or_default().to_string())
        .collect()
}

/// The finished run directories under `out/runs`.
fn finished(out: &Path) -> BTreeSet<String> {
    std::fs::read_dir(out.join("runs"))
        .map(|d| {
            d.flatten()
                .filter(|e| e.path().join("spec.json").is_file())
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .collect()
        })
        .unwrap_or_default()
}

/// The tiny experiment's `--list`.
fn tiny_list(sb: &Sandbox, file: &Path) -> Vec<String> {
    run(sb.skyisles().arg("experiment").arg(file).arg("--list"))
        .expect_code(0)
        .stdout
        .lines()
        .map(String::from)
        .collect()
}

#[test]
fn the_slurm_script_runs_the_shard_its_array_task_names() {
    let script = root().join("deploy/slurm/experiment.sbatch");
    let text = read(&script);
    // sbatch reads #SBATCH lines up to the first command.
    let first_command = text.lines().position(|l| !l.trim().is_empty() && !l.starts_with('#')).unwrap();
    let directives: Vec<&str> = text.lines().filter(|l| l.starts_with("#SBATCH")).collect();
    assert!(directives.iter().any(|l| l.starts_with("#SBATCH --array=")), "{directives:?}");
    assert!(text.lines().take(first_command).filter(|l| l.starts_with("#SBATCH")).count() == directives.len());
    run(Command::new("bash").arg("-n").arg(&script)).expect_code(0);

    let sb = Sandbox::new();
    let file = sb.write("tiny.toml", TINY);
    let all = tiny_list(&sb, &file);
    // --array=1-2: task 2 is shard 1 of 2.
    let array = [
        ("SLURM_ARRAY_TASK_ID", "2"),
        ("SLURM_ARRAY_TASK_MIN", "1"),
        ("SLURM_ARRAY_TASK_MAX", "2"),
        ("SLURM_ARRAY_TASK_STEP", "1"),
        ("SLURM_ARRAY_TASK_COUNT", "2"),
        ("SLURM_CPUS_PER_TASK", "1"),
    ];
    let mut cmd = command(&sb, "bash");
    cmd.arg(&script).envs(array).env("SKYISLES", skyisles_bin()).env("EXPERIMENTS", &file).env("OUT", "out");
    let done = Spawned::start(&mut cmd, sb.path(), "sbatch").wait(TIMEOUT).expect_code(0);
    assert!(done.stderr.contains("shard 1 of 2") && done.stderr.contains("on 1 cores"), "{}", done.stderr);
    assert_eq!(finished(&sb.path().join("out")), runs_of(&all, 1, 2));

    // The defaults: skyisles on PATH, deploy/experiments/all.toml, results/quick.
    std::fs::create_dir_all(sb.path().join("deploy/experiments")).unwrap();
    sb.write("deploy/experiments/all.toml", TINY);
    let mut cmd = command(&sb, "bash");
    cmd.arg(&script).envs(array).env("SLURM_ARRAY_TASK_ID", "1");
    Spawned::start(&mut cmd, sb.path(), "sbatch-defaults").wait(TIMEOUT).expect_code(0);
    assert_eq!(finished(&sb.path().join("results/quick")), runs_of(&all, 0, 2));

    // A malformed variable is skyisles' exit 2, naming it.
    let mut cmd = command(&sb, "bash");
    cmd.arg(&script).envs(array).env("SLURM_ARRAY_TASK_ID", "2a");
    run(&mut cmd).expect_code(2).stderr_has(&["SLURM_ARRAY_TASK_ID=\"2a\""]);
}

/// The value after `key:` on a line of `text` (the first such line).
fn yaml_value<'a>(text: &'a str, key: &str) -> Option<&'a str> {
    text.lines().find_map(|l| l.trim().strip_prefix(key).and_then(|v| v.strip_prefix(':')).map(str::trim))
}

/// A container's `args: [...]`, a flow sequence of quoted strings (JSON).
fn yaml_args(text: &str) -> Vec<String> {
    let value = yaml_value(text, "args").expect("an args line");
    serde_json::from_str(value).unwrap_or_else(|e| panic!("args {value}: {e}"))
}

/// The container's arguments with the image's paths mapped into the sandbox.
fn local_args(args: &[String], sb: &Sandbox, file: &Path) -> Vec<std::ffi::OsString> {
    args.iter()
        .map(|a| {
            if a.starts_with("/opt/skyisles/experiments/") {
                file.as_os_str().to_owned()
            } else if let Some(rest) = a.strip_prefix("/results/") {
                sb.path().join("results").join(rest).into_os_string()
            } else {
                a.into()
            }
        })
        .collect()
}

#[test]
fn the_kubernetes_indexed_job_splits_the_runs_by_completion_index() {
    let dir = root().join("deploy/kubernetes");
    let job = read(&dir.join("experiment-job.yaml"));
    let merge = read(&dir.join("merge-job.yaml"));
    assert_eq!(yaml_value(&job, "completionMode"), Some("Indexed"));
    let completions: usize = yaml_value(&job, "completions").and_then(|v| v.parse().ok()).expect("completions");
    let args = yaml_args(&job);
    let tasks = args.iter().position(|a| a == "--tasks").and_then(|i| args.get(i + 1)).expect("--tasks N");
    assert_eq!(tasks, &completions.to_string(), "--tasks must equal completions");
    // The merge reads what the shards wrote: the same files, profile and folder.
    let merge_args = yaml_args(&merge);
    assert!(merge_args.contains(&"--no-run".to_string()), "{merge_args:?}");
    let without = |args: &[String], drop: &[&str]| {
        let mut kept = Vec::new();
        let mut it = args.iter();
        while let Some(a) = it.next() {
            if drop.contains(&a.as_str()) {
                it.next();
            } else if a != "--no-run" {
                kept.push(a.clone());
            }
        }
        kept
    };
    assert_eq!(without(&args, &["--tasks", "--jobs"]), without(&merge_args, &["--jobs"]));

    // Every pod's command, then the merge's, against the tiny experiment.
    let sb = Sandbox::new();
    let file = sb.write("tiny.toml", TINY);
    let all = tiny_list(&sb, &file);
    let out = sb.path().join("results").join(
        args.iter().position(|a| a == "--out").and_then(|i| args.get(i + 1)).unwrap().trim_start_matches("/results/"),
    );
    let mut seen = BTreeSet::new();
    for index in 0..completions {
        let mut cmd = sb.skyisles();
        cmd.args(local_args(&args, &sb, &file)).env("JOB_COMPLETION_INDEX", index.to_string());
        Spawned::start(&mut cmd, sb.path(), &format!("pod-{index}")).wait(TIMEOUT).expect_code(0);
        let now = finished(&out);
        assert_eq!(now.difference(&seen).cloned().collect::<BTreeSet<_>>(), runs_of(&all, index, completions));
        seen = now;
    }
    let mut cmd = sb.skyisles();
    cmd.args(local_args(&merge_args, &sb, &file));
    let merged = Spawned::start(&mut cmd, sb.path(), "merge").wait(TIMEOUT).expect_code(0);
    assert!(!merged.stderr.contains("missing"), "{}", merged.stderr);
    assert_eq!(csv_rows(&out.join("tiny/runs.csv")).len(), all.len());

    if !have("kubectl") {
        return skip("kubectl kustomize", "kubectl is not installed");
    }
    let built = run(Command::new("kubectl").arg("kustomize").arg(&dir)).expect_code(0);
    for fragment in
        ["kind: Job", "completionMode: Indexed", "kind: PersistentVolumeClaim", "claimName: skyisles-results"]
    {
        assert!(built.stdout.contains(fragment), "kustomize output lacks {fragment}:\n{}", built.stdout);
    }
    let only_merge = Sandbox::new();
    std::fs::copy(dir.join("merge-job.yaml"), only_merge.path().join("merge-job.yaml")).unwrap();
    only_merge.write("kustomization.yaml", "resources:\n  - merge-job.yaml\n");
    let built = run(Command::new("kubectl").arg("kustomize").arg(only_merge.path())).expect_code(0);
    assert!(built.stdout.contains("--no-run"), "{}", built.stdout);
}

/// The lines of a unit file's `key=` settings.
fn unit_values<'a>(unit: &'a str, key: &str) -> Vec<&'a str> {
    unit.lines().filter_map(|l| l.strip_prefix(key).and_then(|v| v.strip_prefix('='))).collect()
}

#[test]
fn the_systemd_units_verify_and_run_a_run_with_two_external_workers() {
    let dir = root().join("deploy/systemd");
    let coordinator = read(&dir.join("skyisles-coordinator.service"));
    let worker = read(&dir.join("skyisles-worker@.service"));
    for (name, unit) in [("coordinator", &coordinator), ("worker", &worker)] {
        // The islands share /tmp and /dev/shm with their coordinator.
        for key in ["PrivateTmp", "PrivateDevices", "DynamicUser", "PrivateIPC"] {
            assert!(unit_values(unit, key).is_empty(), "{name}: {key}= separates it from the run");
        }
    }
    assert_eq!(unit_values(&coordinator, "User"), unit_values(&worker, "User"), "the same user");

    let sb = Sandbox::new();
    let state = sb.path().join("state");
    let local = |line: &str| {
        line.replace("/usr/local/bin/", &format!("{}/", bin_dir().display()))
            .replace("/var/lib/skyisles", &state.display().to_string())
    };
    if have("systemd-analyze") {
        let units = sb.path().join("units");
        std::fs::create_dir_all(&units).unwrap();
        for (name, text) in [("skyisles-coordinator.service", &coordinator), ("skyisles-worker@0.service", &worker)] {
            std::fs::write(units.join(name), local(text)).unwrap();
        }
        let verified = run(Command::new("systemd-analyze")
            .args(["verify", "--man=no"])
            .arg(units.join("skyisles-coordinator.service"))
            .arg(units.join("skyisles-worker@0.service")));
        assert_eq!(verified.code, Some(0), "{}", verified.stderr);
        assert!(verified.stderr.trim().is_empty(), "systemd-analyze verify warns:\n{}", verified.stderr);
    } else {
        skip("systemd-analyze verify", "systemd-analyze is not installed");
    }

    // The units' commands, as systemd would run them (sh splits and expands the same
    // way for these lines), twice: the second run starts with the first one's plan in
    // place, which no worker may join with.
    assert_eq!(unit_values(&coordinator, "ExecStart").len(), 1);
    let steps = |unit: &str, island: &str| -> Vec<String> {
        let mut lines: Vec<String> = unit_values(unit, "ExecStartPre").into_iter().map(local).collect();
        lines.extend(unit_values(unit, "ExecStart").into_iter().map(|l| local(l).replace("%i", island)));
        lines
    };
    std::fs::create_dir_all(&state).unwrap();
    for round in 0..2 {
        if round > 0 {
            assert!(state.join("run/islands/plan.json").is_file(), "no plan of the first run");
        }
        let id = run_id(&format!("units{round}"));
        let environment = [
            ("SKYISLES_ISLANDS", "ga:1,pso:1".to_string()),
            // A loaded machine may start a hand-started worker late; the join timeout
            // has tests of its own.
            ("SKYISLES_RUN_FLAGS", format!("--population 12 --max-generations 30 --join-timeout 600 --run-id {id}")),
        ];
        let shell = |lines: Vec<String>| {
            let mut c = command(&sb, "sh");
            c.arg("-c").arg(lines.join(" && ")).current_dir(&state).envs(environment.iter().map(|(k, v)| (k, v)));
            c
        };
        let mut pre = steps(&coordinator, "");
        let start = pre.pop().unwrap();
        run(&mut shell(pre)).expect_code(0);
        let running = Spawned::start(&mut shell(vec![start]), sb.path(), &format!("coordinator{round}"));
        let workers: Vec<Spawned> = ["0", "1"]
            .iter()
            .map(|i| Spawned::start(&mut shell(steps(&worker, i)), sb.path(), &format!("w{i}-{round}")))
            .collect();
        let coordinator_ran = running.wait(TIMEOUT).expect_code(0);
        let mut logs = format!("round {round}, the coordinator's stderr:\n{}", coordinator_ran.stderr);
        for (i, w) in workers.into_iter().enumerate() {
            let ran = w.wait(TIMEOUT).expect_code(0);
            logs += &format!("worker {i}'s stderr:\n{}", ran.stderr);
        }
        let result: serde_json::Value = serde_json::from_str(&read(&state.join("run/result.json"))).unwrap();
        let islands = result["islands"].as_array().unwrap();
        assert_eq!(islands.len(), 2, "{result}");
        for island in islands {
            assert_eq!(island["status"], "finished", "{island}\n{logs}");
            assert_eq!(island["generations"], 30, "{island}\n{logs}");
        }
        let plan: serde_json::Value = serde_json::from_str(&read(&state.join("run/islands/plan.json"))).unwrap();
        assert_eq!(plan["run_id"], id.as_str());
    }
}

#[test]
fn the_container_recipe_builds_both_binaries() {
    let recipe_path = root().join("deploy/container/Dockerfile");
    let recipe = read(&recipe_path);
    // Both binaries, by their package names (each package's one binary).
    for manifest in ["coordinator/Cargo.toml", "worker/Cargo.toml"] {
        let text = read(&root().join(manifest));
        assert!(!text.contains("[[bin]]"), "{manifest}: a binary named otherwise");
        let name = text.lines().find_map(|l| l.strip_prefix("name = ")).unwrap().trim_matches('"');
        assert!(recipe.contains(&format!("-p {name} ")) || recipe.contains(&format!("-p {name}\n")), "{name}");
        assert!(recipe.contains(&format!("target/release/{name} ")), "the image lacks {name}");
    }
    // What the recipe copies from the context exists; the build outputs stay out of it.
    for line in recipe.lines().filter(|l| l.starts_with("COPY ") && !l.contains("--from=")) {
        let source = line.split_whitespace().nth(1).unwrap();
        assert!(root().join(source).exists(), "{line}: no {source}");
    }
    let ignored = read(&root().join(".dockerignore"));
    assert!(ignored.lines().any(|l| l.trim_end_matches('/') == "target"), "target/ goes into the context");

    if !have("docker") {
        return skip("docker build", "docker is not installed");
    }
    if run(Command::new("docker").arg("info")).code != Some(0) {
        return skip("docker build", "docker is installed but no Docker daemon answers (docker info fails)");
    }
    let tag = format!("skyisles-test:{}", std::process::id());
    let built = run(Command::new("docker").args(["build", "-f"]).arg(&recipe_path).args(["-t", &tag]).arg(root()));
    assert_eq!(built.code, Some(0), "docker build failed:\n{}", built.stderr);
    let version = run(Command::new("docker").args(["run", "--rm", &tag, "--version"])).expect_code(0);
    assert!(version.stdout.starts_with("skyisles "), "{}", version.stdout);
    run(Command::new("docker").args(["run", "--rm", "--entrypoint", "skyisles-worker", &tag, "--help"])).expect_code(0);
    let listed = run(Command::new("docker").args([
        "run",
        "--rm",
        &tag,
        "experiment",
        "/opt/skyisles/experiments/all.toml",
        "--list",
    ]))
    .expect_code(0);
    assert!(listed.stdout.lines().count() > 100, "{}", listed.stdout);
    let _ = run(Command::new("docker").args(["rmi", &tag]));
}

#[test]
fn the_gnu_parallel_line_of_the_docs_runs_every_shard_then_merges() {
    let docs = read(&root().join("deploy/experiments/README.md"));
    let line = docs.lines().find(|l| l.starts_with("parallel ")).expect("a GNU parallel line in the docs");
    assert!(line.contains("--task {}") && line.contains("--no-run"), "{line}");
    if !have("parallel") {
        return skip("the GNU parallel line", "parallel is not installed");
    }
    // Its paths, in a sandbox: the tiny experiment as deploy/experiments/all.toml.
    let sb = Sandbox::new();
    std::fs::create_dir_all(sb.path().join("deploy/experiments")).unwrap();
    let file = sb.write("deploy/experiments/all.toml", TINY);
    let all = tiny_list(&sb, &file);
    let mut cmd = command(&sb, "bash");
    cmd.arg("-c").arg(line).env("HOME", sb.path());
    let done = Spawned::start(&mut cmd, sb.path(), "parallel").wait(TIMEOUT).expect_code(0);
    let out = sb.path().join("results/quick");
    assert!(!done.stderr.contains("missing"), "{}", done.stderr);
    assert_eq!(finished(&out), runs_of(&all, 0, 1));
    assert_eq!(csv_rows(&out.join("tiny/runs.csv")).len(), all.len());
}

#[test]
fn the_join_unit_verifies_and_its_command_line_is_the_commands() {
    let unit = read(&root().join("deploy/systemd/skyisles-join.service"));
    let sb = Sandbox::new();
    let env =
        sb.write("join.env", "SKYISLES_COORDINATOR=tcp/127.0.0.1:9\nSKYISLES_TOKEN=0123456789abcdef0123456789abcdef\n");
    let local = |text: &str| {
        text.replace("/usr/local/bin/", &format!("{}/", bin_dir().display()))
            .replace("/etc/skyisles/join.env", &env.display().to_string())
            .replace("/var/lib/skyisles", &sb.path().join("state").display().to_string())
    };
    if have("systemd-analyze") {
        let path = sb.path().join("skyisles-join.service");
        std::fs::write(&path, local(&unit)).unwrap();
        let verified = run(Command::new("systemd-analyze").args(["verify", "--man=no"]).arg(&path));
        assert_eq!(verified.code, Some(0), "{}", verified.stderr);
        assert!(verified.stderr.trim().is_empty(), "systemd-analyze verify warns:\n{}", verified.stderr);
    } else {
        skip("systemd-analyze verify", "systemd-analyze is not installed");
    }
    // Its command, as systemd would run it with the environment file's values: every
    // flag is one `join` takes (nobody listens on port 9, so it gives up, exit 1).
    let exec = unit_values(&unit, "ExecStart");
    assert_eq!(exec.len(), 1);
    // The token reaches `join` through the environment, never its command line (ps).
    assert!(!exec[0].contains("--token") && !exec[0].contains("SKYISLES_TOKEN"), "{}", exec[0]);
    std::fs::create_dir_all(sb.path().join("state")).unwrap();
    let out = run(command(&sb, "sh")
        .arg("-c")
        .arg(local(exec[0]))
        .current_dir(sb.path())
        .env("SKYISLES_COORDINATOR", "tcp/127.0.0.1:9")
        .env("SKYISLES_TOKEN", "0123456789abcdef0123456789abcdef")
        .env("SKYISLES_JOIN_FLAGS", "--wait 1 --islands 1"));
    assert_eq!(out.code, Some(1), "{}", out.stderr);
    assert!(out.stderr.contains("no coordinator answered within 1 s"), "{}", out.stderr);
}

/// The soak script's short form: a few runs, each sent a random signal at a random
/// moment, with every check of the long form (exit codes, manifests and checksums,
/// orphans, shared memory).
#[test]
fn the_soak_script_passes_its_short_form() {
    if !have("python3") {
        skip("the soak script", "python3 is not installed");
        return;
    }
    let sb = Sandbox::new();
    let out = run(command(&sb, "python3")
        .arg(root().join("deploy/soak/soak.py"))
        .args(["--runs", "4", "--seed", "11", "--bin"])
        .arg(skyisles_bin()));
    assert_eq!(out.code, Some(0), "{}\n{}", out.stdout, out.stderr);
    assert!(out.stdout.contains("4 runs: ") && out.stdout.contains("failed: 0"), "{}", out.stdout);
}
