//! The worker's command line, shared by the `skyisles worker` subcommand (what the
//! coordinator starts) and the `skyisles-worker` binary: both parse [`WorkerArgs`] and
//! call [`main`].
//!
//! Exit codes: 0 stopped by the coordinator (or by SIGINT/SIGTERM, after a final
//! report); 1 a failure; 2 bad arguments or plan, or the island has a worker already;
//! 3 the coordinator is gone.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use skyisles_evolve::MAX_TIME_LIMIT;

use crate::WorkerPlan;
use crate::island::{self, Exit};

/// Evolve one island of a skyisles run (started by `skyisles run`, or by hand to join
/// a coordinator started with `--external-workers`).
#[derive(Debug, Clone, clap::Args)]
pub struct WorkerArgs {
    /// The run's worker plan, `<out>/islands/plan.json`.
    #[arg(long, value_name = "FILE")]
    pub plan: PathBuf,
    /// The island this worker evolves (0-based).
    #[arg(long, value_name = "I")]
    pub island: u32,
    /// Resume the island from its last checkpoint, if it has one (used by the
    /// coordinator's --respawn). In synchronous runs a resumed island migrates
    /// asynchronously: its neighbours no longer wait for it.
    #[arg(long)]
    pub resume: bool,
    /// Give up when no coordinator shows up within this many seconds.
    #[arg(long, value_name = "SECONDS", default_value_t = 10.0)]
    pub join_timeout: f64,
}

/// Prints an error line on stderr; a closed or full stderr is not a reason to panic.
fn report(message: std::fmt::Arguments<'_>) {
    let _ = writeln!(std::io::stderr(), "error: {message}");
}

/// Leaves this refused worker's line for the coordinator to count (appended, never
/// through a link; best effort: the refusal itself is what matters).
fn count_refusal(plan: &WorkerPlan, island: u32) {
    use std::os::unix::fs::OpenOptionsExt;
    let line = format!("pid {} refused\n", std::process::id());
    let _ = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .custom_flags(libc::O_NOFOLLOW)
        .open(plan.refused_workers_path(island))
        .and_then(|mut f| f.write_all(line.as_bytes()));
}

/// Runs one island as `args` say, with logs on stderr, and returns the exit code.
pub fn main(args: &WorkerArgs) -> ExitCode {
    // A second initialization (a host program that has its own subscriber) is harmless.
    let _ = tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info")),
        )
        .with_writer(std::io::stderr)
        .with_ansi(false)
        // A full or closed stderr: the line is lost, and nothing panics (by default the
        // subscriber reports its own write errors with eprintln!, which panics then).
        .log_internal_errors(false)
        .try_init();
    let plan = match WorkerPlan::read(&args.plan) {
        Ok(plan) => plan,
        Err(e) => {
            report(format_args!("{e}"));
            return ExitCode::from(2);
        }
    };
    if args.island >= plan.island_count() {
        report(format_args!("--island {}: the plan has islands 0..{}", args.island, plan.island_count()));
        return ExitCode::from(2);
    }
    let join_timeout = match Duration::try_from_secs_f64(args.join_timeout) {
        Ok(d) if d <= MAX_TIME_LIMIT => d,
        _ => {
            report(format_args!(
                "--join-timeout {}: must be a number of seconds from 0 to {}",
                args.join_timeout,
                MAX_TIME_LIMIT.as_secs()
            ));
            return ExitCode::from(2);
        }
    };
    // One island, one process: a second worker of the island (started by hand, or a
    // second `--island I` beside the run's own) would race the first on the island's
    // files and double its history. The lock goes with the holder, however it ends, so
    // a respawn after a death takes it at once.
    let _island_lock = match skyisles_output::lock::LockFile::acquire(&plan.worker_lock_path(args.island)) {
        Ok(lock) => lock,
        Err(skyisles_output::OutputError::Locked { holder, .. }) => {
            count_refusal(&plan, args.island);
            report(format_args!(
                "--island {}: run {} has a worker for this island already{}; one island, one process",
                args.island,
                plan.run_id,
                holder.map(|p| format!(" (pid {p})")).unwrap_or_default()
            ));
            return ExitCode::from(2);
        }
        Err(e) => {
            report(format_args!("--island {}: {e}", args.island));
            return ExitCode::from(1);
        }
    };
    let outcome = island::run(&plan, args.island, args.resume, join_timeout);
    // The last process of a run to leave removes the node counter iceoryx2 keeps per
    // run (it does nothing while any node of the run, alive or dead, remains).
    if let Ok(space) = plan.space() {
        match space.remove_residue() {
            Ok(gone) => tracing::trace!(gone, "shared memory residue of the run"),
            Err(e) => tracing::debug!("removing the run's shared memory: {e}"),
        }
    }
    match outcome {
        Ok(Exit::Stopped) => ExitCode::SUCCESS,
        Ok(Exit::CoordinatorGone) => {
            tracing::warn!(island = args.island, "the coordinator is gone; exiting");
            ExitCode::from(3)
        }
        Err(e) => {
            tracing::error!(island = args.island, "{e:#}");
            report(format_args!("{e:#}"));
            ExitCode::from(1)
        }
    }
}
