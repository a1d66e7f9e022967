//! `skyisles`: the user-facing command. It is glue: each subcommand turns its flags into a
//! checked configuration (see [`inputs`]) and hands it to the library crates; a run goes
//! to the run library (`skyisles_run`), which the Python package and the experiment
//! runner call too.
//!
//! Exit codes: 0 success; 1 a run failed or a scenario was diagnosed impossible; 2 usage
//! and input errors (bad flags, files, keys or values); 130 interrupted.

mod commands;
mod experiment;
mod inputs;
#[cfg(feature = "hosts")]
mod join;
mod plot;
mod run;

use clap::{Parser, Subcommand};
use std::ffi::OsString;
use std::process::ExitCode;

use skyisles_run::{InputError, console};

/// Trajectory and time-splitting optimizer for a backscatter- and cache-assisted,
/// wirelessly powered UAV relay (GA / IPSO / PSO islands, BCD baseline).
#[derive(Debug, Parser)]
#[command(name = "skyisles", version, about, propagate_version = true)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Print or check a scenario.
    #[command(subcommand)]
    Scenario(commands::scenario::ScenarioCommand),
    /// Evaluate a solution file, or genomes read line by line, against a scenario.
    Evaluate(commands::evaluate::EvaluateArgs),
    /// Optimize a scenario: GA/IPSO/PSO islands in worker processes, or the BCD baseline.
    Run(Box<run::RunArgs>),
    /// Run experiment definitions: sweeps × methods × seeds, tables, figures and a report.
    Experiment(experiment::ExperimentArgs),
    /// Draw the trajectory and time-splitting figure of a run's output directory.
    Plot(plot::PlotArgs),
    /// Run some islands of a run whose coordinator is on another host (over zenoh).
    #[cfg(feature = "hosts")]
    Join(join::JoinArgs),
    /// Evolve one island of a run: what `skyisles run` starts per island, and what to
    /// start by hand for `skyisles run --external-workers`.
    Worker(skyisles_worker::cli::WorkerArgs),
}

/// Restores the default SIGPIPE action, so that `skyisles … | head` ends quietly like
/// any Unix filter instead of failing on a closed stdout.
#[allow(unsafe_code)]
fn default_sigpipe() {
    // SAFETY: called in main before any thread exists; SIG_DFL is a valid disposition
    // for SIGPIPE.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

/// The `skyisles` command on the process's arguments.
pub fn main() -> ExitCode {
    main_with(std::env::args_os())
}

/// The `skyisles` command on `args` (the first is the program's name).
pub fn main_with(args: impl IntoIterator<Item = OsString>) -> ExitCode {
    let cli = Cli::parse_from(args);
    // Runs, experiments and workers keep Rust's SIGPIPE-ignored default: a log line or
    // summary written to a closed pipe (the experiment that read it was killed, a `tee`
    // gone) fails and is lost, and the run still stops its workers and writes its
    // results instead of being killed half-way.
    let long_running = match cli.command {
        Command::Run(_) | Command::Experiment(_) | Command::Worker(_) => true,
        #[cfg(feature = "hosts")]
        Command::Join(_) => true,
        _ => false,
    };
    if !long_running {
        default_sigpipe();
    }
    let result = match cli.command {
        Command::Scenario(cmd) => commands::scenario::run(cmd),
        Command::Evaluate(args) => commands::evaluate::run(args),
        Command::Run(args) => run::run(*args),
        Command::Experiment(args) => experiment::run(args),
        Command::Plot(args) => plot::run(args),
        #[cfg(feature = "hosts")]
        Command::Join(args) => join::run(args),
        Command::Worker(args) => return skyisles_worker::cli::main(&args),
    };
    match result {
        Ok(code) => code,
        Err(err) => {
            console::to_stderr(&format!("error: {err:#}\n"));
            if err.downcast_ref::<InputError>().is_some() { ExitCode::from(2) } else { ExitCode::from(1) }
        }
    }
}
