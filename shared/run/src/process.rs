//! Processes, for every front end: how this program starts itself ([`SelfCommand`]:
//! the workers of a run and of `skyisles join` are `skyisles worker`, an experiment's
//! runs `skyisles run`), the worker's command line ([`worker`]), children that die with
//! their parent ([`die_with_parent`]), the termination signals ([`Interrupts`],
//! [`on_interrupt`]) and [`terminate`].
//!
//! Normally this program is this very executable; a front end that hosts the command
//! elsewhere (the Python package's `python -m skyisles`) says how it is started with
//! [`set`], once, before [`crate::main_with`].

use std::ffi::OsString;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, OnceLock};

use anyhow::Context;
use tokio::signal::unix::{Signal, SignalKind, signal};

static HOSTED: OnceLock<SelfCommand> = OnceLock::new();

/// A program and the arguments before its subcommand.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SelfCommand {
    /// The executable.
    pub program: PathBuf,
    /// The arguments before the subcommand (`-m skyisles` for the Python package).
    pub leading: Vec<OsString>,
}

/// Makes this program start itself as `program leading… SUBCOMMAND …`; false if it was
/// set already (the first setting stays).
pub fn set(program: PathBuf, leading: Vec<OsString>) -> bool {
    HOSTED.set(SelfCommand { program, leading }).is_ok()
}

impl SelfCommand {
    /// How this process starts itself: as [`set`], or this executable.
    pub fn current() -> anyhow::Result<Self> {
        if let Some(hosted) = HOSTED.get() {
            return Ok(hosted.clone());
        }
        let program = std::env::current_exe().context("cannot locate the skyisles executable")?;
        Ok(SelfCommand { program, leading: Vec::new() })
    }

    /// The file to execute: for this executable, `/proc/self/exe` where there is one (the
    /// very file this process runs, even if a rebuild or reinstall has replaced it on disk
    /// since); a hosting front end's program as it is given (an interpreter finds its
    /// environment from the path it is started by).
    pub fn image(&self) -> &Path {
        let own_image = Path::new("/proc/self/exe");
        if HOSTED.get().is_none() && own_image.exists() { own_image } else { &self.program }
    }

    /// This program with `subcommand`: its image, its name as `argv[0]`, the leading
    /// arguments, then the subcommand.
    pub fn command(&self, subcommand: &str) -> Command {
        let mut cmd = Command::new(self.image());
        cmd.arg0(&self.program).args(&self.leading).arg(subcommand);
        cmd
    }

    /// The command line as a user would type it, for messages.
    pub fn display(&self) -> String {
        let mut words = vec![self.program.display().to_string()];
        words.extend(self.leading.iter().map(|a| a.to_string_lossy().into_owned()));
        words.join(" ")
    }
}

/// The worker of island `island` of the plan at `plan`, as the coordinator and
/// `skyisles join` start it: its output to `log`, in a process group of its own (a
/// Ctrl-C at the terminal reaches the parent only, which stops the workers in order),
/// dying with its parent.
pub fn worker(program: &SelfCommand, plan: &Path, island: u32, resume: bool, log: &Path) -> anyhow::Result<Command> {
    let log = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(log)
        .with_context(|| format!("cannot open {}", log.display()))?;
    let mut cmd = program.command("worker");
    cmd.arg("--plan").arg(plan).arg("--island").arg(island.to_string());
    if resume {
        cmd.arg("--resume");
    }
    cmd.stdin(Stdio::null()).stdout(Stdio::null()).stderr(Stdio::from(log));
    cmd.process_group(0);
    die_with_parent(&mut cmd);
    Ok(cmd)
}

/// Makes the child `cmd` starts get SIGTERM when its parent dies, however it dies
/// (`kill -9` included), so no child outlives the process that started it. Linux
/// delivers the signal when the *thread* that spawned the child ends: spawn from a
/// thread that outlives the child (the coordinator spawns from its main thread; the
/// experiment's pool threads wait for their child).
pub fn die_with_parent(cmd: &mut Command) {
    let parent = std::process::id();
    // SAFETY: the closure runs in the forked child before exec and only calls the
    // async-signal-safe functions prctl, getppid and _exit; it allocates nothing and
    // takes no locks.
    #[allow(unsafe_code)]
    unsafe {
        cmd.pre_exec(move || {
            if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM as libc::c_ulong) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            // The parent died between fork and prctl: leave at once.
            if libc::getppid() as u32 != parent {
                libc::_exit(3);
            }
            Ok(())
        });
    }
}

/// Sends SIGTERM to the child of process id `pid`, not yet waited for: a worker sends
/// its final report and exits.
pub fn terminate(pid: u32) {
    let Ok(pid) = libc::pid_t::try_from(pid) else { return };
    // SAFETY: kill(2) with the pid of a child this process has not yet waited for (so
    // the pid cannot have been reused) and a valid signal number.
    #[allow(unsafe_code)]
    unsafe {
        libc::kill(pid, libc::SIGTERM);
    }
}

/// The termination signals a run handles (SIGINT, SIGTERM, SIGHUP), in a tokio
/// runtime; installed before any child starts, so none of them can end the process
/// without its clean-up.
pub(crate) struct Interrupts {
    int: Signal,
    term: Signal,
    hup: Signal,
}

impl Interrupts {
    /// The handlers, in place when this returns (inside a tokio runtime).
    pub(crate) fn new() -> anyhow::Result<Self> {
        Ok(Self {
            int: signal(SignalKind::interrupt()).context("SIGINT handler")?,
            term: signal(SignalKind::terminate()).context("SIGTERM handler")?,
            hup: signal(SignalKind::hangup()).context("SIGHUP handler")?,
        })
    }

    /// The name of the next signal to arrive.
    pub(crate) async fn recv(&mut self) -> &'static str {
        tokio::select! {
            _ = self.int.recv() => "SIGINT",
            _ = self.term.recv() => "SIGTERM",
            _ = self.hup.recv() => "SIGHUP",
        }
    }
}

/// Sets `flag` when SIGINT, SIGTERM or SIGHUP arrives (the handlers are in place when
/// this returns), for what runs in process (BCD, the multi-start, join's wait); the
/// watching thread lives as long as the process.
pub fn on_interrupt(flag: Arc<AtomicBool>, what: &'static str) -> anyhow::Result<()> {
    on_interrupt_do(move || flag.store(true, Ordering::Relaxed), what)
}

/// Calls `act` when SIGINT, SIGTERM or SIGHUP arrives, as [`on_interrupt`].
pub fn on_interrupt_do(act: impl FnOnce() + Send + 'static, what: &'static str) -> anyhow::Result<()> {
    let runtime = tokio::runtime::Builder::new_current_thread().enable_all().build().context("a signal runtime")?;
    let mut interrupts = {
        let _inside = runtime.enter();
        Interrupts::new()?
    };
    std::thread::Builder::new()
        .name("signals".into())
        .spawn(move || {
            runtime.block_on(async move {
                let name = interrupts.recv().await;
                tracing::warn!("interrupted ({name}): {what}");
                act();
            })
        })
        .context("the signal thread")?;
    Ok(())
}
