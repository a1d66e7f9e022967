//! A `skyisles` command as a child process the caller holds: `skyisles.start` and
//! `skyisles.run`. A keeper thread starts the child and waits for it, so the child's
//! parent-death signal (which Linux ties to the thread that started it) fires only if
//! this process dies; a handle that is dropped (garbage-collected) sends it SIGTERM,
//! which a run takes as a stop: its workers stop and it ends.

use std::os::unix::process::ExitStatusExt;
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

use pyo3::exceptions::{PyKeyboardInterrupt, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use skyisles_run::embed;

use crate::POLL;

/// The child's exit code once it has ended (128 + the signal when a signal ended it).
type Ended = Arc<(Mutex<Option<i32>>, Condvar)>;

/// A child process running a `skyisles` command line.
#[pyclass(module = "skyisles._skyisles")]
pub struct Process {
    pid: i32,
    ended: Ended,
}

#[allow(unsafe_code)]
fn signal(pid: i32, signal: i32) {
    // SAFETY: kill(2) on our own child's pid, which stays ours until the keeper thread
    // has reaped it; callers check `ended` first, and a signal to a reaped pid that was
    // reused is the only (narrow) race, as with any kill of a child.
    unsafe {
        libc::kill(pid, signal);
    }
}

impl Process {
    fn code(&self) -> Option<i32> {
        *self.ended.0.lock().unwrap_or_else(|p| p.into_inner())
    }
}

#[pymethods]
impl Process {
    /// Starts `argv` (program and arguments) with stdin and stdout closed; its messages
    /// go to the file `stderr` (created or truncated), or to this process's stderr.
    #[new]
    #[pyo3(signature = (argv, stderr=None))]
    fn new(argv: Vec<String>, stderr: Option<std::path::PathBuf>) -> PyResult<Self> {
        let Some((program, args)) = argv.split_first() else {
            return Err(PyValueError::new_err("argv: the program is missing"));
        };
        let mut cmd = std::process::Command::new(program);
        cmd.args(args).stdin(std::process::Stdio::null()).stdout(std::process::Stdio::null());
        if let Some(path) = stderr {
            let file = std::fs::File::create(&path)
                .map_err(|e| PyRuntimeError::new_err(format!("cannot create {}: {e}", path.display())))?;
            cmd.stderr(file);
        }
        embed::die_with_parent(&mut cmd);
        let ended: Ended = Arc::new((Mutex::new(None), Condvar::new()));
        let (started_tx, started_rx) = std::sync::mpsc::channel();
        let keeper_ended = Arc::clone(&ended);
        std::thread::Builder::new()
            .name("skyisles-child".into())
            .spawn(move || {
                let mut child = match cmd.spawn() {
                    Ok(child) => child,
                    Err(e) => {
                        let _ = started_tx.send(Err(e));
                        return;
                    }
                };
                let _ = started_tx.send(Ok(child.id() as i32));
                let code = match child.wait() {
                    Ok(status) => status.code().unwrap_or_else(|| 128 + status.signal().unwrap_or(0)),
                    Err(_) => -1,
                };
                let (lock, ready) = &*keeper_ended;
                *lock.lock().unwrap_or_else(|p| p.into_inner()) = Some(code);
                ready.notify_all();
            })
            .map_err(|e| PyRuntimeError::new_err(format!("cannot start a thread for {program}: {e}")))?;
        let pid = started_rx
            .recv()
            .map_err(|_| PyRuntimeError::new_err(format!("cannot start {program}")))?
            .map_err(|e| PyRuntimeError::new_err(format!("cannot start {program}: {e}")))?;
        Ok(Process { pid, ended })
    }

    /// The child's process id.
    #[getter]
    fn pid(&self) -> i32 {
        self.pid
    }

    /// Its exit code once it has ended, else None.
    fn poll(&self) -> Option<i32> {
        self.code()
    }

    /// Waits (without the GIL) until it ends or `timeout` seconds pass; returns its exit
    /// code, or None on timeout. Ctrl-C meanwhile sends it SIGINT, as a terminal would (a
    /// run stops its workers and writes its results), and the wait goes on; a second
    /// Ctrl-C kills it.
    #[pyo3(signature = (timeout=None))]
    fn wait(&self, py: Python<'_>, timeout: Option<f64>) -> PyResult<Option<i32>> {
        let deadline = match timeout {
            None => None,
            Some(t) if t.is_finite() && t >= 0.0 => Some(Instant::now() + Duration::from_secs_f64(t.min(1e9))),
            Some(t) => return Err(PyValueError::new_err(format!("timeout: {t} must be a number of seconds ≥ 0"))),
        };
        let mut interrupts = 0;
        loop {
            let step = deadline.map_or(POLL, |d| d.saturating_duration_since(Instant::now()).min(POLL));
            let code = py.detach(|| {
                let (lock, ready) = &*self.ended;
                let guard = lock.lock().unwrap_or_else(|p| p.into_inner());
                let (guard, _) =
                    ready.wait_timeout_while(guard, step, |c| c.is_none()).unwrap_or_else(|p| p.into_inner());
                *guard
            });
            if code.is_some() {
                return Ok(code);
            }
            if deadline.is_some_and(|d| Instant::now() >= d) {
                return Ok(None);
            }
            if let Err(e) = py.check_signals() {
                if !e.is_instance_of::<PyKeyboardInterrupt>(py) {
                    return Err(e);
                }
                interrupts += 1;
                signal(self.pid, if interrupts == 1 { libc::SIGINT } else { libc::SIGKILL });
            }
        }
    }

    /// Sends it `signum` (SIGINT by default: a run stops and writes its results) unless
    /// it has ended.
    #[pyo3(signature = (signum=libc::SIGINT))]
    fn send_signal(&self, signum: i32) {
        if self.code().is_none() {
            signal(self.pid, signum);
        }
    }
}

impl Drop for Process {
    /// A dropped handle stops its child: SIGTERM, which a run takes as a stop.
    fn drop(&mut self) {
        if self.code().is_none() {
            signal(self.pid, libc::SIGTERM);
        }
    }
}
