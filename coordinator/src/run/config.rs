//! The checked configuration of `skyisles run`: every flag and the run config file are
//! validated here, in one place; an [`InputError`](crate::inputs::InputError) names the
//! flag (or file key) and the reason. The rest of the runtime receives a [`RunConfig`].
//!
//! The run config file (`--config FILE`, TOML) holds what flags do not cover:
//!
//! ```toml
//! constraints = "feasibility"  # default (Deb's rules), or "paper" (the seed's)
//! repair = true              # the speed repair of every new genome
//! split = "exact"            # default: each new trajectory's optimal δ (docs/model.md §13), or "genome"
//! [ga]                       # GaConfig: population, elite, crossover_rate, mutation_rate, mutation_u
//! [ipso]                     # IpsoConfig: population, c1, c2, w_max, w_min, horizon, mutation_rate, …
//! [pso]                      # PsoConfig: population, form, chi, inertia, c1, c2, velocity_limit, neighbourhood, …
//! [memetic]                  # base = "ga" (its parameters from that algorithm's section), every = 20
//! [init]                     # UavInit: sigma, delta
//! [bcd]                      # BcdOptions (for --algorithm bcd; over Tran's for bcd-tran)
//! ```
//!
//! `--population` overrides every section's population; IPSO's inertia `horizon`
//! follows `--max-generations` unless the file sets it.
//!
//! Sizes are bounded before anything is built from them: at most
//! [`MAX_ISLANDS`] islands (the shared-memory sizing), [`MAX_MIGRANTS_PER_BATCH`]
//! migrants, and the limits of [`skyisles_evolve::limits`] (population, population ×
//! genome length, generations, stagnation, migration interval, time limit).

use std::path::PathBuf;
use std::time::Duration;

use serde::{Deserialize, Serialize};
use skyisles_bcd::BcdOptions;
use skyisles_evolve::{
    AlgorithmConfig, AlgorithmName, ConstraintHandling, GaConfig, IpsoConfig, IslandConfig, MAX_GENERATIONS,
    MAX_TIME_LIMIT, MemeticConfig, PsoConfig, Replacement, Selection, Split, StopCriteria, Topology, UavInit,
    check_population_genes,
};
use skyisles_transport::{MAX_ISLANDS, MAX_MIGRANTS_PER_BATCH, RunId};
use skyisles_worker::Migration;

use super::RunArgs;
use crate::inputs::{input_error, read_text};

/// Which method `skyisles run` uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// GA/IPSO/PSO islands in worker processes.
    Islands,
    /// The BCD baseline, in process (ours: joint δ step, LP re-scoring, two starts).
    Bcd,
    /// Tran et al.'s BCD as published ([`BcdOptions::tran`]), in process.
    BcdTran,
    /// A multi-start local optimizer: BCD's convex blocks from `starts` random starts
    /// drawn like the islands' initial members, in process, one thread per core.
    Multistart,
}

impl Method {
    /// The name in `--algorithm` and in `result.json`.
    pub fn name(self) -> &'static str {
        match self {
            Method::Islands => "islands",
            Method::Bcd => "bcd",
            Method::BcdTran => "bcd-tran",
            Method::Multistart => "multistart",
        }
    }
}

/// Everything a run needs, checked.
#[derive(Debug, Clone, Serialize)]
pub struct RunConfig {
    /// The method.
    pub method: Method,
    /// The islands as given, e.g. `ga:2,ipso:2`.
    pub island_spec: String,
    /// Island `i`'s configuration.
    pub islands: Vec<IslandConfig>,
    /// Heuristic initialization.
    pub init: UavInit,
    /// How the islands choose the time splits.
    pub split: Split,
    /// How the islands exchange migrants.
    pub migration: Migration,
    /// Global stop criteria (target in the objective's units, −Mbit).
    pub stop: StopCriteria,
    /// The run seed.
    pub seed: u64,
    /// The run id.
    pub run_id: String,
    /// The output directory.
    pub out: PathBuf,
    /// Restart dead islands from their checkpoints.
    pub respawn: bool,
    /// Polish the islands' best with BCD before reporting it.
    pub polish: bool,
    /// Wait for workers started by hand instead of starting them.
    pub external_workers: bool,
    /// How long an island's worker may take to send its first report (from its start,
    /// or from the coordinator's with `--external-workers`) before the island is lost.
    pub join_timeout: Duration,
    /// Islands run by other hosts (`--remote-islands`), and how to reach them.
    pub remote: Option<Remote>,
    /// BCD settings (for `--algorithm bcd`), validated.
    pub bcd: BcdOptions,
    /// Random starts of `--algorithm multistart`.
    pub starts: usize,
    /// No progress display or logs below warnings; print only the output directory.
    #[serde(skip)]
    pub quiet: bool,
    /// Print a JSON summary on stdout.
    #[serde(skip)]
    pub json: bool,
}

/// The `[memetic]` section: the base algorithm by name (its parameters are its own
/// section's) and the generations between local searches.
#[derive(Debug, Deserialize)]
#[serde(default, deny_unknown_fields)]
struct MemeticSection {
    base: AlgorithmName,
    every: u64,
}

impl Default for MemeticSection {
    fn default() -> Self {
        let defaults = MemeticConfig::default();
        Self { base: defaults.base.kind(), every: defaults.every }
    }
}

/// The run config file.
#[derive(Debug, Default, Deserialize)]
#[serde(default, deny_unknown_fields)]
struct ConfigFile {
    constraints: Option<ConstraintHandling>,
    repair: Option<bool>,
    split: Option<Split>,
    ga: Option<toml::Table>,
    ipso: Option<toml::Table>,
    pso: Option<toml::Table>,
    memetic: Option<toml::Table>,
    init: Option<UavInit>,
    bcd: Option<toml::Table>,
}

/// The islands of `skyisles run` without `--islands`: one per core (at least two, at
/// most [`MAX_ISLANDS`]); half of them memetic, the others GA and IPSO alternating
/// (`ga:1,memetic:1` on two cores).
pub fn default_island_spec() -> String {
    let cores = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(2);
    island_spec_for(cores)
}

/// The default islands on a machine of `cores` cores.
pub(crate) fn island_spec_for(cores: usize) -> String {
    let cores = cores.clamp(2, MAX_ISLANDS as usize);
    let memetic = cores / 2;
    let others = cores - memetic;
    let counts = [("ga", others.div_ceil(2)), ("ipso", others / 2), ("memetic", memetic)];
    counts.iter().filter(|(_, n)| *n > 0).map(|(name, n)| format!("{name}:{n}")).collect::<Vec<_>>().join(",")
}

/// Parses `ga:2,ipso:2` (a bare name counts one) into algorithm names, in island order.
/// The counts are added up first: more than [`MAX_ISLANDS`] islands (the size of the
/// shared-memory services, see `skyisles_transport::Sizing`) is refused before any list
/// is built.
pub(crate) fn parse_islands(spec: &str) -> anyhow::Result<Vec<AlgorithmName>> {
    let bad = |reason: String| input_error(format!("--islands {spec:?}: {reason}"));
    let too_many = |islands: String| {
        bad(format!("{islands} islands; a run has at most {MAX_ISLANDS} (the size of its shared-memory services)"))
    };
    let mut parts = Vec::new();
    let mut total: u64 = 0;
    for part in spec.split(',') {
        let part = part.trim();
        let (name, count) = match part.split_once(':') {
            Some((n, c)) => (n.trim(), c.trim()),
            None => (part, "1"),
        };
        let algorithm: AlgorithmName = name.parse().map_err(|e| bad(format!("{e}, as ALGORITHM:COUNT")))?;
        let whole = !count.is_empty() && count.bytes().all(|b| b.is_ascii_digit());
        let count = match count.parse::<u64>() {
            Ok(c) if c >= 1 => c,
            // A whole number too large for u64 is still a count, just far too many.
            Err(_) if whole => return Err(too_many(format!("more than {}", u64::MAX))),
            _ => return Err(bad(format!("{part:?}: the count must be a whole number of at least 1"))),
        };
        total = total.checked_add(count).ok_or_else(|| too_many(format!("more than {}", u64::MAX)))?;
        if total > u64::from(MAX_ISLANDS) {
            return Err(too_many(total.to_string()));
        }
        parts.push((algorithm, count as usize));
    }
    Ok(parts.into_iter().flat_map(|(name, count)| std::iter::repeat_n(name, count)).collect())
}

fn section<T: serde::de::DeserializeOwned + Default>(
    file: &str,
    name: &str,
    table: &Option<toml::Table>,
) -> anyhow::Result<T> {
    match table {
        None => Ok(T::default()),
        Some(t) => {
            toml::Value::Table(t.clone()).try_into().map_err(|e| input_error(format!("--config {file}: [{name}]: {e}")))
        }
    }
}

/// A section read over `base`: the keys the file names replace `base`'s values.
fn section_over<T: serde::de::DeserializeOwned + Serialize>(
    file: &str,
    name: &str,
    table: &Option<toml::Table>,
    base: T,
) -> anyhow::Result<T> {
    let Some(t) = table else { return Ok(base) };
    let mut merged = toml::Table::try_from(&base).map_err(|e| input_error(format!("[{name}]: {e}")))?;
    merged.extend(t.clone());
    toml::Value::Table(merged).try_into().map_err(|e| input_error(format!("--config {file}: [{name}]: {e}")))
}

/// `--algorithm multistart`'s starts when `--starts` is not given.
pub const DEFAULT_STARTS: usize = 16;
/// The most starts `--starts` takes.
pub const MAX_STARTS: usize = 10_000;

/// A generated run id: UTC date and time, and the process id.
fn generated_run_id() -> String {
    skyisles_output::stamp::generated_run_id()
}

impl RunConfig {
    /// Checks every flag and the config file; `genome_len` is the scenario's genome
    /// length, which bounds the population (see [`skyisles_evolve::limits`]).
    pub fn from_args(args: &RunArgs, genome_len: usize) -> anyhow::Result<Self> {
        let method = match args.algorithm.as_deref().unwrap_or("islands") {
            "islands" => Method::Islands,
            "bcd" => Method::Bcd,
            "bcd-tran" => Method::BcdTran,
            "multistart" => Method::Multistart,
            other => {
                return Err(input_error(format!(
                    "--algorithm {other:?}: expected islands, bcd, bcd-tran or multistart"
                )));
            }
        };

        let file = match &args.config {
            None => ConfigFile::default(),
            Some(path) => {
                let text = read_text(path)?;
                toml::from_str(&text).map_err(|e| input_error(format!("--config {}: {e}", path.display())))?
            }
        };
        let file_name = args.config.as_ref().map(|p| p.display().to_string()).unwrap_or_default();

        let stop = stop_criteria(args)?;

        let island_spec = args.islands.clone().unwrap_or_else(default_island_spec);
        let (islands, split) = island_configs(args, &file, &file_name, stop.max_generations, &island_spec, genome_len)?;
        let migration = migration(args, &islands)?;

        let run_id = args.run_id.clone().unwrap_or_else(generated_run_id);
        RunId::new(&run_id).map_err(|e| input_error(format!("--run-id: {e}")))?;
        let out = args.out.clone().unwrap_or_else(|| PathBuf::from("runs").join(&run_id));
        let seed = args.seed.unwrap_or_else(|| {
            std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_nanos() as u64).unwrap_or(0)
                & ((1 << 53) - 1)
        });
        if args.sync && stop.time_limit.is_some() && !args.quiet {
            tracing::warn!(
                "--time-limit makes a --sync run depend on timing: the result is reproducible only when another criterion stops it first"
            );
        }
        if args.external_workers && args.respawn {
            return Err(input_error(
                "--respawn: the coordinator can only restart workers it started (not with --external-workers)",
            ));
        }
        let remote = remote(args, islands.len(), method)?;
        let join_timeout = match Duration::try_from_secs_f64(args.join_timeout) {
            Ok(d) if !d.is_zero() => d,
            _ => {
                return Err(input_error(format!(
                    "--join-timeout {}: must be a positive number of seconds",
                    args.join_timeout
                )));
            }
        };
        // `bcd-tran` starts from Tran's settings; the file's keys apply over them.
        let bcd: BcdOptions = match method {
            Method::BcdTran => section_over(&file_name, "bcd", &file.bcd, BcdOptions::tran())?,
            _ => section(&file_name, "bcd", &file.bcd)?,
        };
        bcd.validate().map_err(|e| input_error(format!("--config {file_name}: [bcd]: {e}")))?;
        let starts = match args.starts {
            None => DEFAULT_STARTS,
            Some(k) if (1..=MAX_STARTS).contains(&k) => k,
            Some(k) => return Err(input_error(format!("--starts {k}: must be in 1..={MAX_STARTS}"))),
        };
        if args.starts.is_some() && method != Method::Multistart {
            return Err(input_error("--starts: only --algorithm multistart takes it"));
        }
        Ok(RunConfig {
            method,
            island_spec,
            islands,
            init: file.init.unwrap_or_default(),
            split,
            migration,
            stop,
            seed,
            run_id,
            out,
            respawn: args.respawn,
            polish: !args.no_polish,
            external_workers: args.external_workers,
            join_timeout,
            remote,
            bcd,
            starts,
            quiet: args.quiet,
            json: args.json,
        })
    }

    /// The islands whose workers run on this host.
    pub fn local_islands(&self) -> std::ops::Range<u32> {
        0..self.islands.len() as u32 - self.remote.as_ref().map_or(0, |r| r.islands)
    }

    /// Each island's algorithm name (`?` for an island the run does not have).
    pub fn algorithm_of(&self, island: u32) -> &'static str {
        self.islands.get(island as usize).map_or("?", |c| c.algorithm.name())
    }
}

/// The stop criteria of `--max-generations`, `--stagnation`, `--time-limit` and `--target`.
fn stop_criteria(args: &RunArgs) -> anyhow::Result<StopCriteria> {
    let defaults = StopCriteria::default();
    let max_generations = args.max_generations.unwrap_or(defaults.max_generations);
    if !(1..=MAX_GENERATIONS).contains(&max_generations) {
        return Err(input_error(format!(
            "--max-generations {max_generations}: must be between 1 and {MAX_GENERATIONS}"
        )));
    }
    let stagnation = args.stagnation.unwrap_or(defaults.stagnation);
    if stagnation > MAX_GENERATIONS {
        return Err(input_error(format!(
            "--stagnation {stagnation}: must be at most {MAX_GENERATIONS} generations (0 disables it)"
        )));
    }
    let time_limit = match args.time_limit {
        None => None,
        // A checked conversion: `Duration::from_secs_f64` panics beyond u64 seconds.
        Some(s) => match Duration::try_from_secs_f64(s) {
            Ok(d) if !d.is_zero() && d <= MAX_TIME_LIMIT => Some(d),
            _ => {
                return Err(input_error(format!(
                    "--time-limit {s}: must be a positive number of seconds, at most {} (365 days)",
                    MAX_TIME_LIMIT.as_secs()
                )));
            }
        },
    };
    let target = match args.target {
        None => None,
        Some(t) if t.is_finite() => Some(-t),
        Some(t) => return Err(input_error(format!("--target {t}: must be a number of Mbit"))),
    };
    Ok(StopCriteria { max_generations, stagnation, target, time_limit, ..defaults })
}

/// The islands of `island_spec` with their parameters (the file's sections, then the
/// flags) and the way they split time.
fn island_configs(
    args: &RunArgs,
    file: &ConfigFile,
    file_name: &str,
    max_generations: u64,
    island_spec: &str,
    genome_len: usize,
) -> anyhow::Result<(Vec<IslandConfig>, Split)> {
    let kinds = parse_islands(island_spec)?;
    let ga: GaConfig = section(file_name, "ga", &file.ga)?;
    let ipso: IpsoConfig = section(file_name, "ipso", &file.ipso)?;
    let pso: PsoConfig = section(file_name, "pso", &file.pso)?;
    // The horizon of the seed's t/T runs over the generation budget unless the file says.
    let horizon_set = file.ipso.as_ref().is_some_and(|t| t.contains_key("horizon"));
    let mut configured = vec![AlgorithmConfig::Ga(ga), AlgorithmConfig::Ipso(ipso), AlgorithmConfig::Pso(pso)];
    for algorithm in &mut configured {
        if !horizon_set {
            algorithm.set_horizon(max_generations);
        }
        if let Some(p) = args.population {
            algorithm.set_population(p);
        }
    }
    let memetic: MemeticSection = section(file_name, "memetic", &file.memetic)?;
    let base = configured.iter().find(|c| c.kind() == memetic.base).cloned().ok_or_else(|| {
        input_error(format!("--config {file_name}: [memetic]: base must be ga, ipso or pso, not {}", memetic.base))
    })?;
    configured.push(AlgorithmConfig::Memetic(MemeticConfig { base: Box::new(base), every: memetic.every }));
    let base = IslandConfig::default();
    // The flags override the file; clap has checked their values.
    let constraints = match args.constraints.as_deref() {
        Some("feasibility") => ConstraintHandling::Feasibility,
        Some(_) => ConstraintHandling::Paper,
        // Deb's rules by default: measured as good as the seed's handling at 40 dBW
        // and the only one that finds feasible plans at 30–34 dBW (README).
        None => file.constraints.unwrap_or(ConstraintHandling::Feasibility),
    };
    let repair = args.repair.as_deref().map_or(file.repair.unwrap_or(base.repair), |r| r == "on");
    let split = match args.split.as_deref() {
        Some(s) => s.parse::<Split>().map_err(input_error)?,
        // The exact split by default: measured far ahead of evolved δ genes at every
        // power tried (README).
        None => file.split.unwrap_or(Split::Exact),
    };
    if split == Split::Exact && !repair {
        return Err(input_error(
            "--repair off: the exact split (the default, --split exact) is written by the repair; \
             use --split genome with --repair off",
        ));
    }
    let mut islands = Vec::with_capacity(kinds.len());
    for kind in kinds {
        let algorithm = configured.iter().find(|c| c.kind() == kind).expect("every built-in algorithm").clone();
        let population_field = format!("{}.population", algorithm.name());
        algorithm
            .validate()
            .and_then(|()| check_population_genes(&population_field, algorithm.population(), genome_len))
            .map_err(|e| {
                let source = if args.population.is_some() && e.field.ends_with(".population") {
                    format!("--population {}", args.population.unwrap_or_default())
                } else if args.config.is_some() {
                    format!("--config {file_name}")
                } else {
                    "defaults".to_string()
                };
                input_error(format!("{source}: {}: {}", e.field, e.reason))
            })?;
        islands.push(IslandConfig { algorithm, constraints, repair });
    }
    Ok((islands, split))
}

/// The migration settings of `--topology`, `--migration-interval`, `--migrants`,
/// `--select`, `--replace` and `--sync` for `islands`.
fn migration(args: &RunArgs, islands: &[IslandConfig]) -> anyhow::Result<Migration> {
    let smallest = islands.iter().map(|c| c.algorithm.population()).min().unwrap_or(1);

    let topology: Topology =
        args.topology.as_deref().unwrap_or("ring").parse().map_err(|e| input_error(format!("--topology: {e}")))?;
    topology.validate(islands.len()).map_err(|e| input_error(format!("--topology: {e}")))?;
    let migration_interval = args.migration_interval.unwrap_or(10);
    if migration_interval == 0 {
        return Err(input_error(
            "--migration-interval 0: must be at least 1 generation (use --topology none for no migration)",
        ));
    }
    if migration_interval > MAX_GENERATIONS {
        return Err(input_error(format!(
            "--migration-interval {migration_interval}: must be at most {MAX_GENERATIONS} generations \
             (use --topology none for no migration)"
        )));
    }
    let migrants = args.migrants.unwrap_or(2);
    let most = (smallest as u32).min(MAX_MIGRANTS_PER_BATCH);
    if !(1..=most).contains(&migrants) {
        return Err(input_error(format!(
            "--migrants {migrants}: must be between 1 and {most} (the smallest island's population, \
             and at most {MAX_MIGRANTS_PER_BATCH} per batch)"
        )));
    }
    let selection: Selection =
        args.select.as_deref().unwrap_or("best").parse().map_err(|e| input_error(format!("--select: {e}")))?;
    let replacement: Replacement =
        args.replace.as_deref().unwrap_or("fair").parse().map_err(|e| input_error(format!("--replace: {e}")))?;

    Ok(Migration { topology, interval: migration_interval, migrants, selection, replacement, sync: args.sync })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn island_specs_parse_in_order_and_bad_ones_name_the_flag() {
        use AlgorithmName::{Ga, Ipso, Pso};
        assert_eq!(parse_islands("ga:2,ipso:1").unwrap(), vec![Ga, Ga, Ipso]);
        assert_eq!(parse_islands("pso").unwrap(), vec![Pso]);
        let e = parse_islands("de:2").unwrap_err().to_string();
        assert!(e.contains("--islands") && e.contains("unknown algorithm"), "{e}");
        assert!(parse_islands("ga:0").is_err());
        assert!(parse_islands("ga:x").is_err());
        assert_eq!(parse_islands("ga:128,ipso:128").unwrap().len(), MAX_ISLANDS as usize);
        let e = parse_islands("ga:128,ipso:129").unwrap_err().to_string();
        assert!(e.contains("257 islands") && e.contains("at most 256"), "{e}");
        let e = parse_islands("ga:1000000000000").unwrap_err().to_string();
        assert!(e.contains("1000000000000 islands"), "{e}");
        let e = parse_islands("ga:1,pso:99999999999999999999").unwrap_err().to_string();
        assert!(e.contains("more than 18446744073709551615 islands"), "{e}");
        assert!(default_island_spec().starts_with("ga:"));
        assert_eq!(island_spec_for(1), "ga:1,memetic:1");
        assert_eq!(island_spec_for(2), "ga:1,memetic:1");
        assert_eq!(island_spec_for(3), "ga:1,ipso:1,memetic:1");
        assert_eq!(island_spec_for(8), "ga:2,ipso:2,memetic:4");
        assert_eq!(parse_islands(&island_spec_for(10_000)).unwrap().len(), MAX_ISLANDS as usize);
    }

    #[test]
    fn generated_run_ids_are_valid() {
        let id = generated_run_id();
        assert!(RunId::new(&id).is_ok(), "{id}");
        assert!(id.starts_with("20"), "{id}");
    }
}

/// Islands on other hosts: the last `islands` of the run, joined over zenoh.
#[derive(Debug, Clone, Serialize)]
pub struct Remote {
    /// How many.
    pub islands: u32,
    /// Endpoints the other hosts connect to.
    pub listen: Vec<String>,
    /// A zenoh configuration file.
    pub zenoh_config: Option<PathBuf>,
}

#[cfg(feature = "hosts")]
impl Remote {
    /// The bridge's zenoh options.
    pub fn options(&self) -> skyisles_bridge::ZenohOptions {
        skyisles_bridge::ZenohOptions {
            listen: self.listen.clone(),
            connect: Vec::new(),
            config_file: self.zenoh_config.clone(),
        }
    }
}

fn remote(args: &RunArgs, islands: usize, method: Method) -> anyhow::Result<Option<Remote>> {
    let Some(k) = args.remote_islands else {
        if !args.listen.is_empty() || args.zenoh_config.is_some() {
            return Err(input_error("--listen, --zenoh-config: only with --remote-islands K"));
        }
        return Ok(None);
    };
    if method != Method::Islands {
        return Err(input_error("--remote-islands: only island runs have islands on other hosts"));
    }
    if k == 0 || k as usize > islands {
        return Err(input_error(format!("--remote-islands {k}: must be in 1..={islands} (the run's islands)")));
    }
    if args.listen.is_empty() && args.zenoh_config.is_none() {
        return Err(input_error(
            "--remote-islands: give --listen ENDPOINT (e.g. tcp/0.0.0.0:7447) or --zenoh-config FILE, so the other hosts can reach this one",
        ));
    }
    if args.external_workers {
        return Err(input_error("--remote-islands: not with --external-workers"));
    }
    let remote = Remote { islands: k, listen: args.listen.clone(), zenoh_config: args.zenoh_config.clone() };
    #[cfg(feature = "hosts")]
    {
        remote.options().config().map_err(|e| input_error(e.to_string()))?;
        Ok(Some(remote))
    }
    #[cfg(not(feature = "hosts"))]
    {
        drop(remote);
        Err(input_error("--remote-islands: this build of skyisles has no cross-host support (the `hosts` feature)"))
    }
}
