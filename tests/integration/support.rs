//! Support for the end-to-end tests: the real `skyisles` executable, run in a directory
//! of the test's own, and its exit status and output checked.
//!
//! These tests are the `skyisles` package's integration tests (coordinator/Cargo.toml
//! points at this folder), so cargo builds the executable before them and names it in
//! `CARGO_BIN_EXE_skyisles`.

use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Duration;

/// Address space a program run with [`Sandbox::run_bounded`] may map (RLIMIT_AS): ample
/// for refusing an input, far too little for the allocations the size checks exist to
/// prevent, so a regression fails its test instead of exhausting the machine.
pub const MEMORY_LIMIT: u64 = 512 << 20;

/// How long a program run with [`Sandbox::run_bounded`] may take.
pub const BOUNDED_TIMEOUT: Duration = Duration::from_secs(20);

/// The `skyisles` executable of this build.
pub fn skyisles_bin() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_skyisles"))
}

/// The directory holding [`skyisles_bin`] (what a unit file's `/usr/local/bin` becomes).
pub fn bin_dir() -> PathBuf {
    skyisles_bin().parent().expect("the executable's directory").to_path_buf()
}

/// The environment variables `skyisles experiment` takes its shard from (a test run
/// inside a cluster job must not inherit them).
pub const SHARD_VARIABLES: [&str; 6] = [
    "SLURM_ARRAY_TASK_ID",
    "SLURM_ARRAY_TASK_COUNT",
    "SLURM_ARRAY_TASK_MIN",
    "SLURM_ARRAY_TASK_MAX",
    "SLURM_ARRAY_TASK_STEP",
    "JOB_COMPLETION_INDEX",
];

/// A test's own working directory, removed when dropped.
pub struct Sandbox {
    dir: tempfile::TempDir,
}

impl Sandbox {
    /// A fresh directory.
    pub fn new() -> Self {
        Sandbox { dir: tempfile::Builder::new().prefix("skyisles-test-").tempdir().expect("temp dir") }
    }

    /// Its path.
    pub fn path(&self) -> &Path {
        self.dir.path()
    }

    /// Writes a file in the sandbox and returns its path.
    pub fn write(&self, name: &str, contents: &str) -> PathBuf {
        let p = self.path().join(name);
        std::fs::write(&p, contents).expect("write test file");
        p
    }

    /// A `skyisles` command running in the sandbox, with none of the variables that
    /// select an experiment shard (tests that want them set them).
    pub fn skyisles(&self) -> Command {
        let mut c = Command::new(skyisles_bin());
        c.current_dir(self.path()).env("NO_COLOR", "1").env_remove("RUST_LOG");
        for v in SHARD_VARIABLES {
            c.env_remove(v);
        }
        c
    }

    /// Runs `cmd` to completion with its address space limited to [`MEMORY_LIMIT`]
    /// (inherited by any process it starts) and killed after [`BOUNDED_TIMEOUT`]
    /// (failing the test), its output going to files in the sandbox.
    pub fn run_bounded(&self, cmd: &mut Command) -> Finished {
        static CALLS: AtomicUsize = AtomicUsize::new(0);
        limit_memory(cmd, MEMORY_LIMIT);
        let name = format!("bounded-{}", CALLS.fetch_add(1, Ordering::Relaxed));
        Spawned::start(cmd, self.path(), &name).wait(BOUNDED_TIMEOUT)
    }

    /// Runs the smallest island run there is (one GA island of 4, one generation) into
    /// `<sandbox>/<name>` and returns that directory, with its `result.json` and its
    /// `islands/plan.json`.
    pub fn tiny_run(&self, name: &str) -> PathBuf {
        let id = run_id(name);
        run(self.skyisles().args(["run", "--run-id", &id, "--out", name, "--quiet", "--seed", "1"]).args([
            "--islands",
            "ga:1",
            "--population",
            "4",
            "--max-generations",
            "1",
        ]))
        .expect_code(0);
        self.path().join(name)
    }
}

/// Limits the address space of the process `cmd` starts (and of its children) to
/// `bytes`, with setrlimit(RLIMIT_AS) between fork and exec.
pub fn limit_memory(cmd: &mut Command, bytes: u64) -> &mut Command {
    let limit = libc::rlimit { rlim_cur: bytes as libc::rlim_t, rlim_max: bytes as libc::rlim_t };
    // SAFETY: the closure runs in the child between fork and exec; it only calls
    // setrlimit(2), which is async-signal-safe, on a value it owns, and allocates nothing.
    #[allow(unsafe_code)]
    unsafe {
        cmd.pre_exec(move || {
            if libc::setrlimit(libc::RLIMIT_AS, &limit) == 0 { Ok(()) } else { Err(std::io::Error::last_os_error()) }
        });
    }
    cmd
}

impl Default for Sandbox {
    fn default() -> Self {
        Self::new()
    }
}

/// The finished command's output, with helpers for assertions.
pub struct Finished {
    /// Exit code (None when killed by a signal).
    pub code: Option<i32>,
    /// Standard output.
    pub stdout: String,
    /// Standard error.
    pub stderr: String,
}

/// Runs a command to completion.
pub fn run(cmd: &mut Command) -> Finished {
    let Output { status, stdout, stderr } = cmd.output().expect("spawn");
    let f = Finished {
        code: status.code(),
        stdout: String::from_utf8_lossy(&stdout).into_owned(),
        stderr: String::from_utf8_lossy(&stderr).into_owned(),
    };
    assert!(!f.stderr.contains("panicked"), "the program panicked:\n{}", f.stderr);
    f
}

impl Finished {
    /// Asserts the exit code and returns self.
    pub fn expect_code(self, code: i32) -> Self {
        assert_eq!(self.code, Some(code), "exit code; stdout:\n{}\nstderr:\n{}", self.stdout, self.stderr);
        self
    }

    /// Asserts that stderr contains every fragment.
    pub fn stderr_has(self, fragments: &[&str]) -> Self {
        for f in fragments {
            assert!(self.stderr.contains(f), "stderr lacks {f:?}:\n{}", self.stderr);
        }
        self
    }

    /// Asserts that stdout contains every fragment.
    pub fn stdout_has(self, fragments: &[&str]) -> Self {
        for f in fragments {
            assert!(self.stdout.contains(f), "stdout lacks {f:?}:\n{}", self.stdout);
        }
        self
    }
}

/// The solution JSON (docs/model.md §11) for the `seed` preset's straight path with constant δ.
pub fn straight_solution_json(n: usize, delta: f64) -> String {
    let waypoints: Vec<[f64; 2]> = (0..=n).map(|j| [20.0 * j as f64 / n as f64, 10.0]).collect();
    serde_json::json!({ "waypoints": waypoints, "delta": vec![delta; n] }).to_string()
}

/// A program running in the background, its output going to files; killed (SIGKILL)
/// and reaped when dropped, so a failing test leaves no process behind.
pub struct Spawned {
    child: Option<std::process::Child>,
    stdout: PathBuf,
    stderr: PathBuf,
}

impl Spawned {
    /// Starts `cmd` with its output in `<dir>/<name>.stdout` and `.stderr`.
    pub fn start(cmd: &mut Command, dir: &Path, name: &str) -> Self {
        Self::start_with(cmd, dir, name, None, None)
    }

    /// As [`Spawned::start`], with stdout and/or stderr going where given instead
    /// (e.g. [`dev_full`]); what goes elsewhere reads as empty in [`Spawned::wait`].
    pub fn start_with(cmd: &mut Command, dir: &Path, name: &str, stdout: Option<Stdio>, stderr: Option<Stdio>) -> Self {
        let stdout_path = dir.join(format!("{name}.stdout"));
        let stderr_path = dir.join(format!("{name}.stderr"));
        let file = |p: &Path| Stdio::from(std::fs::File::create(p).expect("output file"));
        let child = cmd
            .stdout(stdout.unwrap_or_else(|| file(&stdout_path)))
            .stderr(stderr.unwrap_or_else(|| file(&stderr_path)))
            .spawn()
            .expect("spawn");
        Spawned { child: Some(child), stdout: stdout_path, stderr: stderr_path }
    }

    /// What it has written on stderr so far (when that goes to its file).
    pub fn stderr_so_far(&self) -> String {
        std::fs::read_to_string(&self.stderr).unwrap_or_default()
    }

    /// The process id.
    pub fn pid(&self) -> u32 {
        self.child.as_ref().map_or(0, |c| c.id())
    }

    /// Kills it with SIGKILL.
    pub fn kill9(&mut self) {
        if let Some(c) = self.child.as_mut() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }

    /// Waits for it to end (killing it and failing after `timeout`) and returns its output.
    pub fn wait(mut self, timeout: std::time::Duration) -> Finished {
        let mut child = self.child.take().expect("running");
        let deadline = std::time::Instant::now() + timeout;
        let status = loop {
            if let Some(status) = child.try_wait().expect("wait") {
                break status;
            }
            if std::time::Instant::now() >= deadline {
                let _ = child.kill();
                let _ = child.wait();
                panic!(
                    "still running after {timeout:?}; stderr:\n{}",
                    std::fs::read_to_string(&self.stderr).unwrap_or_default()
                );
            }
            std::thread::sleep(std::time::Duration::from_millis(20));
        };
        let f = Finished {
            code: status.code(),
            stdout: std::fs::read_to_string(&self.stdout).unwrap_or_default(),
            stderr: std::fs::read_to_string(&self.stderr).unwrap_or_default(),
        };
        assert!(!f.stderr.contains("panicked"), "the program panicked:\n{}", f.stderr);
        f
    }
}

impl Drop for Spawned {
    fn drop(&mut self) {
        self.kill9();
    }
}

/// Ids of the running processes whose command line contains every fragment.
pub fn processes_with(fragments: &[&str]) -> Vec<u32> {
    let mut found = Vec::new();
    let Ok(entries) = std::fs::read_dir("/proc") else { return found };
    for entry in entries.flatten() {
        let Some(pid) = entry.file_name().to_str().and_then(|s| s.parse::<u32>().ok()) else { continue };
        let Ok(raw) = std::fs::read(entry.path().join("cmdline")) else { continue };
        let cmdline = String::from_utf8_lossy(&raw).replace('\0', " ");
        if fragments.iter().all(|f| cmdline.contains(f)) {
            // A zombie keeps its command line only until reaped; check it is alive.
            let state = std::fs::read_to_string(entry.path().join("stat")).unwrap_or_default();
            if state.split_whitespace().nth(2) != Some("Z") {
                found.push(pid);
            }
        }
    }
    found
}

/// Sends SIGKILL to `pid`.
pub fn kill9(pid: u32) {
    send_signal(pid, libc::SIGKILL);
}

/// Sends `signal` (e.g. `libc::SIGHUP`) to `pid`.
pub fn send_signal(pid: u32, signal: libc::c_int) {
    // SAFETY: kill(2) with a pid and a signal number has no memory-safety requirements.
    #[allow(unsafe_code)]
    unsafe {
        libc::kill(pid as libc::pid_t, signal);
    }
}

/// `/dev/full` as a child's output: every write fails with "no space left on device".
pub fn dev_full() -> Stdio {
    Stdio::from(std::fs::OpenOptions::new().write(true).open("/dev/full").expect("/dev/full"))
}

/// Every path under `dir`, relative to it, sorted (folders included).
pub fn tree(dir: &Path) -> Vec<String> {
    fn walk(root: &Path, dir: &Path, out: &mut Vec<String>) {
        let Ok(entries) = std::fs::read_dir(dir) else { return };
        for entry in entries.flatten() {
            let path = entry.path();
            out.push(path.strip_prefix(root).expect("under root").to_string_lossy().into_owned());
            if path.is_dir() {
                walk(root, &path, out);
            }
        }
    }
    let mut out = Vec::new();
    walk(dir, dir, &mut out);
    out.sort();
    out
}

/// Polls `condition` every 20 ms until it holds (true) or `timeout` passes (false).
pub fn wait_until(timeout: std::time::Duration, mut condition: impl FnMut() -> bool) -> bool {
    let deadline = std::time::Instant::now() + timeout;
    while std::time::Instant::now() < deadline {
        if condition() {
            return true;
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    condition()
}

/// Shared-memory files of run `run_id` (iceoryx2's files carry the prefix `sky_<id>_`).
pub fn shared_memory_of(run_id: &str) -> Vec<String> {
    let prefix = format!("sky_{run_id}_");
    std::fs::read_dir("/dev/shm")
        .map(|d| {
            d.flatten()
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .filter(|n| n.starts_with(&prefix))
                .collect()
        })
        .unwrap_or_default()
}

/// A run id unique to this test process and `name`.
pub fn run_id(name: &str) -> String {
    format!("t{}-{name}", std::process::id())
}
