//! `skyisles-worker`: evolves one island of a skyisles run in its own process.
//!
//! The same program as `skyisles worker` (which is what `skyisles run` starts); kept
//! as its own executable for service managers and scripts that start islands by hand:
//!
//! ```text
//! skyisles-worker --plan runs/<id>/islands/plan.json --island 0
//! ```

use std::process::ExitCode;

use clap::Parser;
use skyisles_worker::cli::WorkerArgs;

#[derive(Debug, Parser)]
#[command(name = "skyisles-worker", version, about)]
struct Args {
    #[command(flatten)]
    worker: WorkerArgs,
}

fn main() -> ExitCode {
    skyisles_worker::cli::main(&Args::parse().worker)
}
