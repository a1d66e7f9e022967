//! `skyisles run`: the island runtime's coordinator (and the BCD baseline).
//!
//! - [`config`]: every flag and the run config file, checked in one place;
//! - [`supervise`]: the coordinator proper — starts one `skyisles worker` process per island,
//!   keeps the global best it is sent, applies the global stop criteria, handles dead
//!   workers and signals (tokio: child processes, signals, timers);
//! - [`display`]: the live progress display on a terminal;
//! - [`outputs`]: the output directory (result.json, solution.json, history.csv,
//!   migrations.csv) from what the coordinator and the workers recorded;
//! - [`bcd`]: `--algorithm bcd`, `bcd-tran` and `multistart`, in process, writing the same files.
//!
//! Without `--out`, results go to `runs/<run id>`, the run id being the UTC start time
//! and the process id (`20261213-123501-4242`).
//!
//! Before any work the run claims its output folder (a lock for the run's life; a path
//! that is not a folder, or a non-empty folder no skyisles run wrote, is refused unless
//! `--force`) and, for island runs, its run id (a lock per id, so a live run's shared
//! memory is never taken over): see [`skyisles_output::dir`].

pub mod bcd;
pub(crate) mod config;
pub(crate) mod display;
mod outputs;
pub(crate) mod polish;
pub(crate) mod remote;
pub(crate) mod supervise;

pub use supervise::die_with_parent;

use clap::Args;
use std::path::PathBuf;
use std::process::ExitCode;

use skyisles_output::dir::Layout;
use skyisles_output::lock::LockFile;
use skyisles_output::{OutputDir, OutputError};
use skyisles_transport::RunId;

use crate::inputs::{ScenarioArgs, input_error};
pub(crate) use config::parse_islands;
use config::{Method, RunConfig};

/// Optimize a scenario: GA/IPSO/PSO islands in worker processes exchanging migrants
/// over shared memory, or the BCD baseline. Without arguments: the `seed` preset on one
/// island per core, half of them memetic (BCD climbs beside a GA), the others GA and
/// IPSO.
#[derive(Debug, Args)]
pub struct RunArgs {
    #[command(flatten)]
    scenario: ScenarioArgs,
    /// `islands` (default), `bcd` (the convex baseline, in process), `bcd-tran`
    /// (Tran et al.'s BCD as published: V-shaped start, δ fixed in the SCA step) or
    /// `multistart` (BCD's convex blocks from --starts random starts drawn like the
    /// islands' initial members, one thread per core).
    #[arg(long, value_name = "METHOD")]
    algorithm: Option<String>,
    /// Random starts of `--algorithm multistart` [default: 16].
    #[arg(long, value_name = "K")]
    starts: Option<usize>,
    /// Islands as ALGORITHM:COUNT,… with algorithms ga, ipso, pso, memetic [default:
    /// one per core, at least 2, half memetic, the others GA and IPSO, e.g.
    /// ga:1,memetic:1].
    #[arg(long, value_name = "SPEC")]
    islands: Option<String>,
    /// Population (swarm size) of every island [default: 100, or the config file's].
    #[arg(long, value_name = "N")]
    population: Option<usize>,
    /// How infeasible solutions rank: `feasibility` (Deb's rules) or `paper` (the
    /// seed's fitness of −1 for any infeasible plan) [default: feasibility, or the
    /// config file's].
    #[arg(long, value_name = "HANDLING", value_parser = ["paper", "feasibility"])]
    constraints: Option<String>,
    /// The speed repair of every new genome, `on` or `off` [default: on, or the config
    /// file's].
    #[arg(long, value_name = "ON|OFF", value_parser = ["on", "off"])]
    repair: Option<String>,
    /// How the islands choose the time splits δ: `exact` (each new trajectory's optimal
    /// δ, written into its genes; needs the repair on) or `genome` (evolved as genes, the
    /// seed's encoding) [default: exact, or the config file's].
    #[arg(long, value_name = "SPLIT", value_parser = ["genome", "exact"])]
    split: Option<String>,
    /// Run config file (TOML): [ga], [ipso], [pso], [init], [bcd] sections and
    /// `constraints`/`repair`/`split` (the flags override them).
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// ring, bi-ring, full, star, none, or edges like 0-1,1-2 [default: ring].
    #[arg(long, value_name = "TOPOLOGY")]
    topology: Option<String>,
    /// Generations between migrations [default: 10].
    #[arg(long, value_name = "GENERATIONS")]
    migration_interval: Option<u64>,
    /// Migrants per batch, k [default: 2].
    #[arg(long, value_name = "K")]
    migrants: Option<u32>,
    /// Emigrant selection: best, random, tournament, tournament:SIZE [default: best].
    #[arg(long, value_name = "POLICY")]
    select: Option<String>,
    /// Immigrant replacement: worst, random, fair [default: fair].
    #[arg(long, value_name = "POLICY")]
    replace: Option<String>,
    /// Synchronous migration: islands exchange at epoch boundaries and wait for their
    /// neighbours, so a seed gives the same result bit for bit.
    #[arg(long)]
    sync: bool,
    /// Stop when the slowest live island has done this many generations [default: 6000].
    #[arg(long, value_name = "N")]
    max_generations: Option<u64>,
    /// Stop after this many generations without a global improvement; 0 disables
    /// [default: 200].
    #[arg(long, value_name = "N")]
    stagnation: Option<u64>,
    /// Stop after this many seconds.
    #[arg(long, value_name = "SECONDS")]
    time_limit: Option<f64>,
    /// Stop once a feasible solution delivers at least this many Mbit.
    #[arg(long, value_name = "MBIT")]
    target: Option<f64>,
    /// Run seed [default: drawn from the clock, recorded in result.json].
    #[arg(long)]
    seed: Option<u64>,
    /// Output directory [default: runs/<run id>]. It must be empty, new, or an earlier
    /// skyisles run's (whose files are replaced; files of your own stay).
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Write into a non-empty --out folder that no skyisles run wrote: files of the
    /// names skyisles writes are replaced, nothing else is touched.
    #[arg(long)]
    force: bool,
    /// No progress display; print only the output directory.
    #[arg(long)]
    quiet: bool,
    /// Print a machine-readable summary (JSON) on stdout.
    #[arg(long)]
    json: bool,
    /// Restart a worker that dies from its island's last checkpoint.
    #[arg(long)]
    respawn: bool,
    /// Report the islands' best as they found it, without the final polish (BCD's
    /// convex blocks from that plan; the result is the polished plan only when it is
    /// better).
    #[arg(long)]
    no_polish: bool,
    /// Run id naming the run's shared memory [default: UTC time and process id].
    #[arg(long, value_name = "ID")]
    run_id: Option<String>,
    /// Start no workers: wait for one `skyisles worker --plan <out>/islands/plan.json
    /// --island I` per island, started by hand or by a service manager.
    #[arg(long)]
    external_workers: bool,
    /// Seconds an island's worker may take to send its first report (from its start, or
    /// from the coordinator's with --external-workers). An island that never joins is
    /// lost; when no island joins, the run fails naming them.
    #[arg(long, value_name = "SECONDS", default_value_t = 60.0)]
    join_timeout: f64,
    /// Let the last K islands run on other hosts: their workers are started there by
    /// `skyisles join` (the command to give them is printed), over zenoh. Needs
    /// --listen or --zenoh-config.
    #[arg(long, value_name = "K")]
    remote_islands: Option<u32>,
    /// A zenoh endpoint the other hosts connect to, e.g. tcp/0.0.0.0:7447 (repeatable).
    #[arg(long, value_name = "ENDPOINT")]
    listen: Vec<String>,
    /// A zenoh configuration file (JSON5) for the link to the other hosts: TLS, other
    /// endpoints, scouting. --listen adds to its listen endpoints.
    #[arg(long, value_name = "FILE")]
    zenoh_config: Option<PathBuf>,
}

/// Runs the subcommand.
pub fn run(args: RunArgs) -> anyhow::Result<ExitCode> {
    let display = display::Display::new(args.quiet);
    display.init_logging(args.quiet);
    let model = args.scenario.model()?;
    let config = RunConfig::from_args(&args, model.genome_len())?;
    let source = args.scenario.source();
    warn_if_impossible(&model);
    let summary = match config.method {
        Method::Islands => {
            let _run_id = claim_run_id(&config.run_id, args.run_id.is_some())?;
            let mut out = claim_out(&config, Layout::Islands, args.force)?;
            supervise::run(&config, &model, source, display, &mut out)?
        }
        Method::Bcd | Method::BcdTran | Method::Multistart => {
            let out = claim_out(&config, Layout::Single, args.force)?;
            bcd::run(&config, &model, source, &out)?
        }
    };
    if let Err(e) = summary.print(&config) {
        // Every file is written already; only the summary on stdout is missing.
        crate::output::to_stderr(&format!(
            "error: cannot print the summary ({e}); the results are in {}\n",
            summary.out.display()
        ));
        return Ok(ExitCode::from(1));
    }
    summary.report_failure();
    if summary.all_lost {
        crate::output::to_stderr(&format!(
            "error: every island was lost; {} holds the best they reported\n",
            summary.out.display()
        ));
    }
    Ok(summary.exit_code())
}

/// Runs the feasibility diagnosis before any search and says what it proves: the
/// search of a scenario its bounds prove impossible can only find the least violating
/// plan, and takes its whole budget to do so (a run goes on: that plan, and its
/// violation, is what some studies want).
pub(crate) fn warn_if_impossible(model: &skyisles_model::Model) {
    for reason in model.diagnose() {
        tracing::warn!(
            "the scenario is impossible, proved before any search (as `skyisles scenario check` shows): {reason}; \
             the run can only find the least violating plan"
        );
    }
}

/// The output folder, claimed for this run; a wrong or busy folder is an input error
/// naming --out.
fn claim_out(config: &RunConfig, layout: Layout, force: bool) -> anyhow::Result<OutputDir> {
    OutputDir::claim(&config.out, layout, force).map_err(|e| match e {
        OutputError::Locked { holder, .. } => input_error(format!(
            "--out {}: another skyisles run is writing into this folder{}",
            config.out.display(),
            holder.map(|p| format!(" (pid {p})")).unwrap_or_default()
        )),
        e if e.is_usage() => input_error(format!("--out: {e}")),
        e => anyhow::Error::new(e).context(format!("--out {}", config.out.display())),
    })
}

/// The exclusive use of the run id for this user, for as long as the run lives.
/// `given`: the id came from --run-id (otherwise it was generated).
fn claim_run_id(id: &str, given: bool) -> anyhow::Result<LockFile> {
    let path = RunId::new(id)
        .map_err(|e| input_error(format!("--run-id: {e}")))?
        .claim_path()
        .map_err(|e| anyhow::Error::new(e).context(format!("run id {id}: cannot claim the id")))?;
    let claim = LockFile::acquire(&path).map_err(|e| match e {
        OutputError::Locked { holder, .. } => {
            let holder = holder.map(|p| format!(" (pid {p})")).unwrap_or_default();
            input_error(if given {
                format!("--run-id {id}: a live run of yours has this id{holder}; give another --run-id (or none)")
            } else {
                format!(
                    "the generated run id {id} is taken by a live run of yours{holder}; start again, or give --run-id"
                )
            })
        }
        e => anyhow::Error::new(e).context(format!("run id {id}: cannot claim the id")),
    })?;
    // The claims killed runs left (the kernel released their locks, not their files).
    if let Some(dir) = path.parent() {
        skyisles_output::lock::remove_unheld(dir, RunId::CLAIM_PREFIX);
    }
    Ok(claim)
}
