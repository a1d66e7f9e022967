//! `skyisles run`: the island runtime's coordinator (and the BCD baseline).
//!
//! - [`RunArgs`]: the flags, laid over the run's settings (`skyisles_run::RunSettings`,
//!   checked there, once);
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
pub(crate) mod display;
mod outputs;
pub(crate) mod polish;
pub(crate) mod remote;
pub(crate) mod supervise;

use clap::Args;
use std::path::PathBuf;
use std::process::ExitCode;

use skyisles_output::dir::Layout;
use skyisles_output::lock::LockFile;
use skyisles_output::{OutputDir, OutputError};
use skyisles_transport::RunId;

use skyisles_evolve::{ConstraintHandling, Split};
use skyisles_run::{RunConfig, RunMethod, RunSettings, SettingsError};

use crate::inputs::{ScenarioArgs, input_error, read_text};

/// Optimize a scenario: GA/IPSO/PSO islands in worker processes exchanging migrants
/// over shared memory, or the BCD baseline. Without arguments: the `seed` preset on one
/// island per core, half of them memetic (BCD climbs beside a GA), the others GA and
/// IPSO. Every flag is a key of the run's settings (`--print-settings` shows them all),
/// and lays over the settings file of `--config`.
#[derive(Debug, Args)]
pub struct RunArgs {
    #[command(flatten)]
    scenario: ScenarioArgs,
    /// `islands` (default), `bcd` (the convex baseline, in process), `bcd-tran`
    /// (Tran et al.'s BCD as published: V-shaped start, δ fixed in the SCA step) or
    /// `multistart` (BCD's convex blocks from --starts random starts drawn like the
    /// islands' initial members, one thread per core).
    #[arg(long, value_name = "METHOD")]
    algorithm: Option<RunMethod>,
    #[arg(long, value_name = "K", help = with_default("Random starts of `--algorithm multistart`", D.starts))]
    starts: Option<usize>,
    /// Islands as ALGORITHM:COUNT,… with algorithms ga, ipso, pso, memetic [default:
    /// one per core, at least 2, half memetic, the others GA and IPSO, e.g.
    /// ga:1,memetic:1].
    #[arg(long, value_name = "SPEC")]
    islands: Option<String>,
    #[arg(long, value_name = "N",
          help = with_default("Population (swarm size) of every island, over the algorithms' sections", D.ga.population))]
    population: Option<usize>,
    #[arg(long, value_name = "HANDLING", value_parser = named::<ConstraintHandling>,
          help = with_default("How infeasible solutions rank: `feasibility` (Deb's rules) or `paper` (the seed's \
                               fitness of −1 for any infeasible plan)", name_of(&D.constraints)))]
    constraints: Option<ConstraintHandling>,
    #[arg(long, value_name = "ON|OFF", value_parser = on_off,
          help = with_default("The speed repair of every new genome, `on` or `off`", if D.repair { "on" } else { "off" }))]
    repair: Option<bool>,
    #[arg(long, value_name = "SPLIT",
          help = with_default("How the islands choose the time splits δ: `exact` (each new trajectory's optimal δ, \
                               written into its genes; needs the repair on) or `genome` (evolved as genes, the seed's \
                               encoding)", name_of(&D.split)))]
    split: Option<Split>,
    /// Run settings file (TOML): any key of `--print-settings`' output ([ga], [ipso],
    /// [pso], [memetic], [init], [bcd], [scenario] sections, …); the flags override it.
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Set any key of the run's settings, over --config and under the other flags, e.g.
    /// --setting memetic.every=10 or --setting 'bcd.max_iterations=40' (repeatable; the
    /// value is TOML, or else text).
    #[arg(long = "setting", value_name = "KEY=VALUE")]
    setting: Vec<String>,
    /// Print the run's settings (defaults, --config file and flags) as a settings file,
    /// and exit without running.
    #[arg(long)]
    print_settings: bool,
    #[arg(long, value_name = "TOPOLOGY",
          help = with_default("ring, bi-ring, full, star, none, or edges like 0-1,1-2", &D.topology))]
    topology: Option<String>,
    #[arg(long, value_name = "GENERATIONS", help = with_default("Generations between migrations", D.migration_interval))]
    migration_interval: Option<u64>,
    #[arg(long, value_name = "K", help = with_default("Migrants per batch, k", D.migrants))]
    migrants: Option<u32>,
    #[arg(long, value_name = "POLICY",
          help = with_default("Emigrant selection: best, random, tournament, tournament:SIZE", &D.select))]
    select: Option<String>,
    #[arg(long, value_name = "POLICY", help = with_default("Immigrant replacement: worst, random, fair", &D.replace))]
    replace: Option<String>,
    /// Synchronous migration: islands exchange at epoch boundaries and wait for their
    /// neighbours, so a seed gives the same result bit for bit.
    #[arg(long)]
    sync: bool,
    #[arg(long, value_name = "N",
          help = with_default("Stop when the slowest live island has done this many generations", D.max_generations))]
    max_generations: Option<u64>,
    #[arg(long, value_name = "N",
          help = with_default("Stop after this many generations without a global improvement; 0 disables", D.stagnation))]
    stagnation: Option<u64>,
    #[arg(long, value_name = "SHARE",
          help = with_default("Stop once the last SHARE of the run's time (0 to 1) brought no improvement of more than 1e-5 of the best; 0 disables", D.stall))]
    stall: Option<f64>,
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
    #[arg(long, value_name = "SECONDS",
          help = with_default("Seconds an island's worker may take to send its first report (from its start, or from \
                               the coordinator's with --external-workers). An island that never joins is lost; when \
                               no island joins, the run fails naming them", D.join_timeout))]
    join_timeout: Option<f64>,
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

/// The settings' defaults, which the help texts show.
static D: std::sync::LazyLock<RunSettings> = std::sync::LazyLock::new(RunSettings::default);

fn with_default(text: &str, default: impl std::fmt::Display) -> String {
    format!("{text} [default: {default}]")
}

/// A value's name in settings files (its serde name).
fn name_of<T: serde::Serialize>(value: &T) -> String {
    serde_json::to_value(value).ok().and_then(|v| v.as_str().map(str::to_string)).unwrap_or_default()
}

/// A flag's value by its name in settings files.
fn named<T: serde::de::DeserializeOwned>(text: &str) -> Result<T, String> {
    serde_json::from_value(serde_json::Value::String(text.to_string())).map_err(|e| e.to_string())
}

fn on_off(text: &str) -> Result<bool, String> {
    match text {
        "on" => Ok(true),
        "off" => Ok(false),
        _ => Err("expected on or off".to_string()),
    }
}

/// `--setting KEY=VALUE` as a settings file's line: the value as TOML, or as text
/// when it is not TOML (`islands=ga:2`).
fn setting_toml(assignment: &str) -> anyhow::Result<String> {
    let Some((key, value)) = assignment.split_once('=') else {
        return Err(input_error(format!("--setting {assignment:?}: expected KEY=VALUE")));
    };
    let (key, value) = (key.trim(), value.trim());
    // A key is a settings key (dotted for a section's), never TOML of its own.
    if key.is_empty() || !key.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'.') {
        return Err(input_error(format!("--setting {assignment:?}: {key:?} is not a settings key")));
    }
    // The value is one TOML value, or else text (never more lines of settings).
    if toml::from_str::<toml::Table>(&format!("v = {value}")).is_ok_and(|t| t.len() == 1) {
        return Ok(format!("{key} = {value}"));
    }
    Ok(format!("{key} = {}", toml::Value::String(value.to_string())))
}

/// A settings error as an input error (exit 2), in the settings' words.
pub(crate) fn settings_error(e: SettingsError) -> anyhow::Error {
    input_error(e.to_string())
}

impl RunArgs {
    /// The run's settings: the defaults, the `--config` file over them, the flags over
    /// that.
    pub(crate) fn settings(&self) -> anyhow::Result<RunSettings> {
        let mut s = RunSettings::default();
        // The method first, so that a file's [bcd] applies over bcd-tran's options.
        if let Some(m) = self.algorithm {
            s.method = m;
        }
        if let Some(path) = &self.config {
            s = s.with_toml(&read_text(path)?).map_err(|e| input_error(format!("{}: {e}", path.display())))?;
        }
        for assignment in &self.setting {
            s = s.with_toml(&setting_toml(assignment)?).map_err(settings_error)?;
        }
        self.scenario.lay_over(&mut s.scenario);
        macro_rules! given {
            ($($field:ident),*) => { $( if let Some(v) = &self.$field { s.$field = v.clone(); } )* };
        }
        macro_rules! optional {
            ($($field:ident),*) => { $( if self.$field.is_some() { s.$field = self.$field.clone(); } )* };
        }
        given!(starts, constraints, repair, split, topology, migration_interval, migrants, select, replace);
        given!(max_generations, stagnation, stall, join_timeout);
        optional!(islands, population, time_limit, target, seed, out, run_id, remote_islands, zenoh_config);
        if let Some(m) = self.algorithm {
            s.method = m;
        }
        if self.starts.is_some() && s.method != RunMethod::Multistart {
            return Err(input_error("--starts: only --algorithm multistart takes it"));
        }
        s.sync |= self.sync;
        s.respawn |= self.respawn;
        s.external_workers |= self.external_workers;
        s.polish &= !self.no_polish;
        s.listen.extend(self.listen.iter().cloned());
        Ok(s)
    }
}

/// Runs the subcommand.
pub fn run(args: RunArgs) -> anyhow::Result<ExitCode> {
    let settings = args.settings()?;
    if args.print_settings {
        crate::console::to_stdout(&settings.to_toml())?;
        return Ok(ExitCode::SUCCESS);
    }
    let display = display::Display::new(args.quiet);
    display.init_logging(args.quiet);
    let scenario = ScenarioArgs::of(&settings.scenario);
    let model = scenario.model()?;
    let source = scenario.source();
    let mut config = checked(&settings, model.genome_len())?;
    config.quiet = args.quiet;
    config.json = args.json;
    warn_if_impossible(&model);
    let summary = match config.method {
        RunMethod::Islands => {
            let _run_id = claim_run_id(&config.run_id, settings.run_id.is_some())?;
            let mut out = claim_out(&config, Layout::Islands, args.force)?;
            supervise::run(&config, &model, source, display, &mut out)?
        }
        RunMethod::Bcd | RunMethod::BcdTran | RunMethod::Multistart => {
            let out = claim_out(&config, Layout::Single, args.force)?;
            bcd::run(&config, &model, source, &out)?
        }
    };
    if let Err(e) = summary.print(&config) {
        // Every file is written already; only the summary on stdout is missing.
        crate::console::to_stderr(&format!(
            "error: cannot print the summary ({e}); the results are in {}\n",
            summary.out.display()
        ));
        return Ok(ExitCode::from(1));
    }
    summary.report_failure();
    if summary.all_lost {
        crate::console::to_stderr(&format!(
            "error: every island was lost; {} holds the best they reported\n",
            summary.out.display()
        ));
    }
    Ok(summary.exit_code())
}

/// `settings` checked for a scenario of `genome_len` genes, with what only this host
/// can check (the zenoh endpoints of islands on other hosts): every front end's one
/// check.
pub(crate) fn checked(settings: &RunSettings, genome_len: usize) -> anyhow::Result<RunConfig> {
    let config = settings.check(genome_len).map_err(settings_error)?;
    if config.stop.time_limit.is_some() && config.migration.sync {
        tracing::warn!(
            "time_limit makes a sync run depend on timing: the result is reproducible only when another criterion stops it first"
        );
    }
    if let Some(remote) = &config.remote {
        remote::check_endpoints(remote)?;
    }
    Ok(config)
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

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Run {
        #[command(flatten)]
        args: RunArgs,
    }

    fn settings(flags: &[&str]) -> anyhow::Result<RunSettings> {
        Run::try_parse_from(std::iter::once("run").chain(flags.iter().copied()))?.args.settings()
    }

    #[test]
    fn no_flags_are_the_default_settings() {
        assert_eq!(settings(&[]).unwrap(), RunSettings::default());
    }

    #[test]
    fn flags_and_settings_lay_over_the_defaults() {
        let s =
            settings(&["--max-generations", "50", "--split", "genome", "--constraints", "paper", "--repair", "off"])
                .unwrap();
        assert_eq!(
            (s.max_generations, s.split, s.constraints, s.repair),
            (50, Split::Genome, ConstraintHandling::Paper, false)
        );
        let s =
            settings(&["--setting", "memetic.every=5", "--setting", "islands=ga:2", "--setting", "ga.population = 30"])
                .unwrap();
        assert_eq!((s.memetic.every, s.islands.as_deref(), s.ga.population), (5, Some("ga:2"), 30));
        // A dedicated flag wins over --setting.
        assert_eq!(settings(&["--setting", "seed=1", "--seed", "2"]).unwrap().seed, Some(2));
        let e = settings(&["--setting", "memetic.evry=5"]).unwrap_err().to_string();
        assert!(e.contains("memetic.evry") && e.contains("unknown field"), "{e}");
        assert!(settings(&["--setting", "seed"]).unwrap_err().to_string().contains("expected KEY=VALUE"));
        let e = settings(&["--setting", "seed\nmethod=\"bcd\""]).unwrap_err().to_string();
        assert!(e.contains("is not a settings key"), "{e}");
        let e = settings(&["--setting", "seed=1\nmethod=\"bcd\""]).unwrap_err().to_string();
        assert!(e.starts_with("seed: invalid type: string"), "{e}");
    }
}
