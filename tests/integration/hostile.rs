//! A host shared with other users: what another user (`nobody`) can prepare or hold
//! must neither redirect a run's writes and removals, nor block a run, nor break its
//! shared memory; input files that never end are refused. Tests that need a second user
//! run only as root (they say so and pass otherwise: CI runs them as root).

use std::os::unix::fs::{MetadataExt, PermissionsExt, symlink};
use std::os::unix::process::CommandExt;
use std::path::Path;
use std::process::Command;
use std::time::Duration;

use crate::support::{Sandbox, Spawned, run, run_id, send_signal, shared_memory_of, wait_until};

/// The other user.
const NOBODY: u32 = 65534;

fn is_root() -> bool {
    std::fs::metadata("/proc/self").map(|m| m.uid() == 0).unwrap_or(false)
}

/// A shell command run as `nobody`.
fn as_nobody(script: &str) -> Command {
    let mut c = Command::new("sh");
    c.arg("-c").arg(script).uid(NOBODY).gid(NOBODY);
    c
}

/// A sandbox that `nobody` can walk into, with a shared folder `share` (mode 1777, as
/// /tmp or a lab's /srv/share).
fn shared_sandbox() -> Sandbox {
    let sb = Sandbox::new();
    std::fs::set_permissions(sb.path(), std::fs::Permissions::from_mode(0o755)).unwrap();
    let share = sb.path().join("share");
    std::fs::create_dir(&share).unwrap();
    std::fs::set_permissions(&share, std::fs::Permissions::from_mode(0o1777)).unwrap();
    sb
}

/// A folder of root's with a file in it, and its mode: what a run must never touch.
fn victim(sb: &Sandbox) -> (std::path::PathBuf, u32) {
    let victim = sb.path().join("victim");
    std::fs::create_dir(&victim).unwrap();
    std::fs::write(victim.join("keep.txt"), "x").unwrap();
    let mode = std::fs::metadata(&victim).unwrap().permissions().mode();
    (victim, mode)
}

fn assert_untouched(victim: &Path, mode: u32) {
    assert_eq!(std::fs::read_to_string(victim.join("keep.txt")).unwrap(), "x", "keep.txt removed or changed");
    assert_eq!(std::fs::metadata(victim).unwrap().permissions().mode(), mode, "the victim's mode changed");
    let names: Vec<_> = std::fs::read_dir(victim).unwrap().flatten().map(|e| e.file_name()).collect();
    assert_eq!(names.len(), 1, "something was written into the victim: {names:?}");
}

const SHORT: [&str; 7] = ["--islands", "ga:1", "--population", "8", "--max-generations", "20", "--quiet"];

/// Another user's folder, its `islands` a link to a victim and its manifest listing the
/// victim's file as the run's scratch: the run refuses the folder (exit 2, naming the
/// owner) and touches nothing behind the link. The same trap in a folder of the user's
/// own (a link planted by a group member, say) is not followed either.
#[test]
fn a_folder_prepared_by_another_user_is_refused_and_its_links_are_never_followed() {
    if !is_root() {
        eprintln!("not root: no second user to prepare the folder");
        return;
    }
    let sb = shared_sandbox();
    let (victim, mode) = victim(&sb);
    let manifest =
        r#"{"format":"skyisles-output/1","complete":true,"outputs":[],"pending":[],"scratch":["islands/keep.txt"]}"#;
    run(as_nobody(&format!(
        "mkdir share/run && ln -s {} share/run/islands && printf '%s' '{manifest}' > share/run/manifest.json",
        victim.display()
    ))
    .current_dir(sb.path()))
    .expect_code(0);
    let id = run_id("prepared");
    let refused = run(sb.skyisles().args(["run", "--run-id", &id, "--out", "share/run"]).args(SHORT)).expect_code(2);
    assert!(refused.stderr.contains("belongs to user 65534"), "{}", refused.stderr);
    assert_untouched(&victim, mode);

    // The user's own folder with the same link and manifest inside.
    let own = sb.path().join("own");
    std::fs::create_dir(&own).unwrap();
    symlink(&victim, own.join("islands")).unwrap();
    std::fs::write(own.join("manifest.json"), manifest).unwrap();
    let out = run(sb.skyisles().args(["run", "--run-id", &id, "--out", "own"]).args(SHORT));
    assert_ne!(out.code, Some(0), "a run wrote its islands through a link:\n{}", out.stderr);
    assert!(out.stderr.contains("islands"), "{}", out.stderr);
    assert_untouched(&victim, mode);
    assert!(shared_memory_of(&id).is_empty());
}

/// `--out` a link to nothing is an input error (exit 2) that says so; a link another
/// user made is refused even when it points to a folder.
#[test]
fn a_dangling_or_foreign_link_as_out_is_an_input_error() {
    let sb = Sandbox::new();
    symlink(sb.path().join("nothing"), sb.path().join("dangling")).unwrap();
    let id = run_id("dangling");
    let out = run(sb.skyisles().args(["run", "--run-id", &id, "--out", "dangling"]).args(SHORT)).expect_code(2);
    assert!(out.stderr.contains("a symbolic link to nothing"), "{}", out.stderr);
    assert!(!sb.path().join("nothing").exists());
    if !is_root() {
        eprintln!("not root: the link of another user is not tried");
        return;
    }
    let sb = shared_sandbox();
    let (victim, mode) = victim(&sb);
    run(as_nobody(&format!("ln -s {} share/link", victim.display())).current_dir(sb.path())).expect_code(0);
    let out =
        run(sb.skyisles().args(["run", "--run-id", &id, "--out", "share/link", "--force"]).args(SHORT)).expect_code(2);
    assert!(out.stderr.contains("a symbolic link made by user 65534"), "{}", out.stderr);
    assert_untouched(&victim, mode);
}

/// Links planted under the temporary names a writer would once have used (its pid and a
/// counter: the next few thousand pids) do not make `skyisles plot` write through them.
#[test]
fn planted_links_do_not_redirect_the_writes_of_plot() {
    let sb = Sandbox::new();
    let dir = sb.tiny_run("planted");
    let (victim, _) = victim(&sb);
    let target = victim.join("keep.txt");
    let out = sb.path().join("figures");
    std::fs::create_dir(&out).unwrap();
    let last: u32 = std::fs::read_to_string("/proc/sys/kernel/ns_last_pid")
        .ok()
        .and_then(|t| t.trim().parse().ok())
        .unwrap_or(1000);
    for pid in last + 1..last + 3000 {
        for name in [format!(".trajectory.svg.{pid}-0.tmp"), format!(".trajectory.png.{pid}-1.tmp.png")] {
            symlink(&target, out.join(name)).unwrap();
        }
    }
    run(sb.skyisles().arg("plot").arg(&dir).arg("--out").arg(&out)).expect_code(0);
    assert_eq!(std::fs::read_to_string(&target).unwrap(), "x", "the plot was written through a planted link");
    assert!(out.join("trajectory.png").is_file() && out.join("trajectory.svg").is_file());
}

/// The node counter iceoryx2 keeps in /dev/shm for a run is the run's user's alone:
/// another user can neither truncate it nor fill it while the run goes on, and the run
/// ends well.
#[test]
fn another_user_cannot_break_a_running_runs_shared_memory() {
    if !is_root() {
        eprintln!("not root: no second user to attack the run");
        return;
    }
    let sb = Sandbox::new();
    let id = run_id("counter");
    let flags = ["--islands", "ga:1,ga:1", "--population", "8", "--max-generations", "1000000", "--stagnation", "0"];
    let coordinator = Spawned::start(
        sb.skyisles().args(["run", "--run-id", &id, "--out", "out", "--time-limit", "120", "--quiet"]).args(flags),
        sb.path(),
        "run",
    );
    let counter = || shared_memory_of(&id).into_iter().find(|n| n.ends_with(".global_mgmt"));
    assert!(wait_until(Duration::from_secs(30), || counter().is_some()), "no node counter of the run appeared");
    let path = Path::new("/dev/shm").join(counter().unwrap());
    assert_eq!(std::fs::metadata(&path).unwrap().permissions().mode() & 0o777, 0o600);
    let attack = run(&mut as_nobody(&format!(
        "truncate -s 0 {0} || exit 1; printf '\\377\\377\\377\\377' > {0}",
        path.display()
    )));
    assert_ne!(attack.code, Some(0), "another user wrote the run's node counter");
    assert_eq!(std::fs::metadata(&path).unwrap().len(), 16, "the counter was changed");
    // The run goes on unharmed; stopped by Ctrl-C, it writes its results.
    send_signal(coordinator.pid(), libc::SIGINT);
    coordinator.wait(Duration::from_secs(90)).expect_code(130);
    assert!(sb.path().join("out/result.json").is_file());
}

/// Another user holding a lock file under the name a run id's claim once had
/// (`/dev/shm/skyisles-run-<id>.lock`) blocks nothing: a run's claim is the user's own.
#[test]
fn another_user_cannot_squat_a_run_id() {
    if !is_root() {
        eprintln!("not root: no second user to squat the id");
        return;
    }
    let sb = Sandbox::new();
    let id = run_id("squat");
    let squatted = format!("/dev/shm/skyisles-run-{id}.lock");
    let holder = Spawned::start(&mut as_nobody(&format!("exec flock {squatted} sleep 60")), sb.path(), "squatter");
    assert!(wait_until(Duration::from_secs(10), || Path::new(&squatted).exists()), "the squatter never held it");
    let out = run(sb.skyisles().args(["run", "--run-id", &id, "--out", "out"]).args(SHORT));
    let mut holder = holder;
    holder.kill9();
    let _ = std::fs::remove_file(&squatted);
    assert_eq!(out.code, Some(0), "a squatted id blocked the run:\n{}", out.stderr);
}

/// Input files that never end (`/dev/zero`) are refused at a stated size, exit 2 naming
/// the file, in bounded memory, whichever command reads them.
#[test]
fn endless_input_files_are_refused_at_a_stated_size() {
    let sb = Sandbox::new();
    let experiment = sb.write("e.toml", "include = [\"/dev/zero\"]\n");
    let cases: [&[&str]; 5] = [
        &["scenario", "check", "--scenario", "/dev/zero"],
        &["run", "--config", "/dev/zero", "--quiet"],
        &["evaluate", "--solution", "/dev/zero"],
        &["worker", "--plan", "/dev/zero", "--island", "0"],
        &["experiment", experiment.to_str().unwrap(), "--list"],
    ];
    for args in cases {
        let out = sb.run_bounded(sb.skyisles().args(args));
        assert_eq!(out.code, Some(2), "{args:?}: {}", out.stderr);
        assert!(out.stderr.contains("/dev/zero") && out.stderr.contains("larger than"), "{args:?}: {}", out.stderr);
    }
}

/// A temporary folder too long for iceoryx2's paths gets one clear message, whether the
/// sockets' 108 bytes or any path's 255 are exceeded first, never a panic; the run ends
/// with exit 1, leaving no shared memory.
#[test]
fn a_long_temporary_folder_gets_one_clean_message() {
    let sb = Sandbox::new();
    for len in [60, 240] {
        let tmp = sb.path().join("t".repeat(len));
        std::fs::create_dir(&tmp).unwrap();
        let id = run_id(&format!("tmp{len}"));
        let out = run(sb.skyisles().env("TMPDIR", &tmp).args(["run", "--run-id", &id, "--out", &id]).args(SHORT));
        assert_eq!(out.code, Some(1), "TMPDIR of {len}: {}", out.stderr);
        assert!(out.stderr.contains("set TMPDIR to a shorter folder"), "TMPDIR of {len}: {}", out.stderr);
        assert!(!out.stderr.contains("panicked"), "TMPDIR of {len}: {}", out.stderr);
        assert!(shared_memory_of(&id).is_empty(), "TMPDIR of {len}: {:?}", shared_memory_of(&id));
    }
}

/// One island, one process: a second worker for an island of a live run (the run's own
/// plan, by hand) is refused, exit 2 naming the run and the holder, and the island's
/// history keeps one row per generation.
#[test]
fn a_second_worker_for_an_island_is_refused() {
    let sb = Sandbox::new();
    let id = run_id("twice");
    let flags = ["--islands", "ga:1,ga:1", "--population", "8", "--max-generations", "1000000", "--stagnation", "0"];
    let coordinator = Spawned::start(
        sb.skyisles()
            .args(["run", "--run-id", &id, "--out", "out", "--quiet", "--no-polish", "--time-limit", "120"])
            .args(flags),
        sb.path(),
        "run",
    );
    let history = sb.path().join("out/islands/island-1/history.csv");
    assert!(
        wait_until(Duration::from_secs(30), || std::fs::read_to_string(&history).is_ok_and(|h| h.lines().count() > 5)),
        "island 1 never ran"
    );
    let second = run(sb.skyisles().args(["worker", "--plan", "out/islands/plan.json", "--island", "1"]));
    assert_eq!(second.code, Some(2), "{}", second.stderr);
    assert!(
        second.stderr.contains(&format!("run {id} has a worker for this island already (pid ")),
        "{}",
        second.stderr
    );
    send_signal(coordinator.pid(), libc::SIGINT);
    let done = coordinator.wait(Duration::from_secs(90)).expect_code(130);
    assert!(done.stderr.contains("a second worker for island 1 was refused"), "{}", done.stderr);
    let result: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(sb.path().join("out/result.json")).unwrap()).unwrap();
    assert_eq!(result["islands"][1]["duplicate_workers_refused"], 1, "{}", result["islands"]);
    assert_eq!(result["islands"][0]["duplicate_workers_refused"], 0, "{}", result["islands"]);
    let text = std::fs::read_to_string(sb.path().join("out/history.csv")).unwrap();
    let generations: Vec<&str> =
        text.lines().skip(1).filter(|l| l.starts_with("1,")).map(|l| l.split(',').nth(2).unwrap()).collect();
    let distinct: std::collections::BTreeSet<&str> = generations.iter().copied().collect();
    assert_eq!(distinct.len(), generations.len(), "island 1 has rows of two workers");
    let last: usize = generations.iter().map(|g| g.parse::<usize>().unwrap()).max().unwrap();
    assert_eq!(generations.len(), last + 1, "one row per generation 0..={last}");
}
