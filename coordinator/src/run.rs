//! `skyisles run`: its flags ([`RunArgs`]), laid over the run's settings
//! ([`skyisles_run::RunSettings`], checked there, once), handed to
//! [`skyisles_run::launch`], and the summary printed.

use clap::Args;
use std::path::PathBuf;
use std::process::ExitCode;

use skyisles_evolve::{ConstraintHandling, Split};
use skyisles_run::launch::settings_error;
use skyisles_run::{RunMethod, RunSettings};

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
        skyisles_run::console::to_stdout(&settings.to_toml())?;
        return Ok(ExitCode::SUCCESS);
    }
    let display = skyisles_run::display::Display::new(args.quiet);
    display.init_logging(args.quiet);
    let model = settings.scenario.model()?;
    let source = settings.scenario.source();
    let mut config = skyisles_run::checked(&settings, model.genome_len())?;
    config.quiet = args.quiet;
    config.json = args.json;
    let summary = skyisles_run::launch(&config, &model, source, display, args.force)?;
    if let Err(e) = summary.print(&config) {
        // Every file is written already; only the summary on stdout is missing.
        skyisles_run::console::to_stderr(&format!(
            "error: cannot print the summary ({e}); the results are in {}\n",
            summary.out.display()
        ));
        return Ok(ExitCode::from(1));
    }
    summary.report_failure();
    if summary.all_lost {
        skyisles_run::console::to_stderr(&format!(
            "error: every island was lost; {} holds the best they reported\n",
            summary.out.display()
        ));
    }
    Ok(summary.exit_code())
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
