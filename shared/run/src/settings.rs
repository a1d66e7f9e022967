//! [`RunSettings`]: what a run is asked to do, and its one check.
//!
//! As a run config file (TOML; every key optional, keys it does not name keep their
//! defaults; `skyisles run --print-settings` writes the whole of it):
//!
//! ```toml
//! method = "islands"          # or "bcd", "bcd-tran", "multistart"
//! islands = "ga:1,memetic:1"  # default: one island per core, half of them memetic
//! constraints = "feasibility" # Deb's rules, or "paper" (the seed's)
//! repair = true               # the speed repair of every new genome
//! split = "exact"             # each new trajectory's optimal δ, or "genome"
//! max_generations = 6000
//! stagnation = 200
//! seed = 1
//! [scenario]                  # preset = "seed", or file = "my.toml"; set = ["power.p_wpt_w=30 dBW"]
//! [ga]                        # GaConfig: population, elite, crossover_rate, mutation_rate, mutation_u
//! [ipso]                      # IpsoConfig: population, c1, c2, w_max, w_min, horizon, mutation_rate, …
//! [pso]                       # PsoConfig: population, form, chi, inertia, c1, c2, velocity_limit, …
//! [memetic]                   # base = "ga" (its parameters from that algorithm's section), every = 20
//! [init]                      # UavInit: sigma, delta
//! [bcd]                       # BcdOptions (over Tran's for method = "bcd-tran")
//! ```
//!
//! `population` overrides every section's population; an IPSO `horizon` left at its
//! default follows `max_generations` (the seed's t/T spans the budget).
//!
//! Sizes are bounded before anything is built from them: at most
//! [`skyisles_transport::MAX_ISLANDS`] islands (the shared-memory sizing), [`MAX_MIGRANTS_PER_BATCH`]
//! migrants, and the limits of [`skyisles_evolve::limits`] (population, population ×
//! genome length, generations, stagnation, migration interval, time limit).

use std::fmt::Display;
use std::path::PathBuf;
use std::time::Duration;

use serde::{Deserialize, Serialize};
use serde_json::Value;
use skyisles_bcd::BcdOptions;
use skyisles_evolve::{
    AlgorithmConfig, AlgorithmName, ConstraintHandling, GaConfig, IpsoConfig, IslandConfig, MAX_GENERATIONS,
    MAX_TIME_LIMIT, MemeticConfig, Migration, PsoConfig, Replacement, Selection, Split, StopCriteria, Topology,
    UavInit, check_population_genes,
};
use skyisles_transport::{MAX_MIGRANTS_PER_BATCH, RunId};
use thiserror::Error;

use crate::config::{Remote, RunConfig, RunMethod, Runtime};
use crate::islands::{default_island_spec, parse_islands};

/// The multi-start's random starts by default.
pub const DEFAULT_STARTS: usize = 16;

/// The run's stall share: stop once the last quarter of the run brought nothing
/// (measured: deploy/bench/answer_first.py; ARCHITECTURE.md, the run's stop).
pub const DEFAULT_STALL: f64 = 0.25;
/// The most starts a multi-start takes.
pub const MAX_STARTS: usize = 10_000;

/// A setting that cannot be used: its key (as in a run config file, the flag's name
/// with underscores, Python's keyword), the value when there is one, and why.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
#[error("{key}{}: {reason}", value.as_ref().map(|v| format!(" = {v}")).unwrap_or_default())]
pub struct SettingsError {
    /// The key, e.g. `max_generations` or `ga.population`.
    pub key: String,
    /// The value as given.
    pub value: Option<String>,
    /// Why it is refused.
    pub reason: String,
}

fn bad(key: impl Into<String>, value: impl Display, reason: impl Into<String>) -> SettingsError {
    SettingsError { key: key.into(), value: Some(value.to_string()), reason: reason.into() }
}

fn refused(key: impl Into<String>, reason: impl Into<String>) -> SettingsError {
    SettingsError { key: key.into(), value: None, reason: reason.into() }
}

/// Where a run's scenario comes from: a preset or a file, then `KEY=VALUE` overrides
/// (the front end loads it; Python passes its scenario object instead).
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ScenarioRef {
    /// A built-in preset (`seed` when neither it nor a file is given).
    pub preset: Option<String>,
    /// A scenario file (TOML).
    pub file: Option<PathBuf>,
    /// Overrides, e.g. `power.p_wpt_w=30 dBW`.
    pub set: Vec<String>,
}

/// The memetic island's settings: its base algorithm by name (whose parameters are
/// that algorithm's section) and the generations between local searches.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MemeticSection {
    /// The base algorithm.
    pub base: AlgorithmName,
    /// Generations between a local search's start and its collection.
    pub every: u64,
}

impl Default for MemeticSection {
    fn default() -> Self {
        let defaults = MemeticConfig::default();
        Self { base: defaults.base.kind(), every: defaults.every }
    }
}

/// What a run is asked to do. `Default` is `skyisles run` without flags.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RunSettings {
    /// The method.
    pub method: RunMethod,
    /// Where the islands evolve: `processes` (one worker process an island, over shared
    /// memory) or `threads` (one thread an island in this process).
    pub runtime: Runtime,
    /// Islands as `ALGORITHM:COUNT,…` (ga, ipso, pso, memetic); none: one per core, at
    /// least two, half of them memetic, the others GA and IPSO.
    pub islands: Option<String>,
    /// The population of every island, over the algorithms' sections.
    pub population: Option<usize>,
    /// How infeasible plans rank: Deb's rules (`feasibility`) or the seed's (`paper`).
    /// Deb's rules by default: as good as the seed's at 40 dBW and the only one that
    /// finds feasible plans at 30–34 dBW (README).
    pub constraints: ConstraintHandling,
    /// The speed repair of every new genome.
    pub repair: bool,
    /// How the islands choose δ: `exact` (each new trajectory's optimal split, written by
    /// the repair; by default, measured far ahead of evolved δ) or `genome`.
    pub split: Split,
    /// Who sends migrants to whom: ring, bi-ring, full, star, none, or edges `0-1,1-2`.
    pub topology: String,
    /// Generations between migrations.
    pub migration_interval: u64,
    /// Migrants per batch.
    pub migrants: u32,
    /// Emigrant selection: best, random, tournament, tournament:SIZE.
    pub select: String,
    /// Immigrant replacement: worst, random, fair.
    pub replace: String,
    /// Synchronous migration (epoch barrier): a seed gives the same result bit for bit.
    pub sync: bool,
    /// Stop when the slowest live island has done this many generations.
    pub max_generations: u64,
    /// Stop after this many generations without a global improvement; 0 disables.
    pub stagnation: u64,
    /// Stop once the last `stall` share of the run's time (0 to 1) raised the best by
    /// no more than 1e-5 of it; 0 disables. Not before the memetic islands have climbed
    /// BCD's own starts; off in `sync` runs (it depends on timing).
    pub stall: f64,
    /// Stop after this many seconds.
    pub time_limit: Option<f64>,
    /// Stop once a feasible plan delivers at least this many Mbit.
    pub target: Option<f64>,
    /// The run seed; none: drawn from the clock (and recorded).
    pub seed: Option<u64>,
    /// Polish the best with BCD's convex blocks before reporting it.
    pub polish: bool,
    /// Random starts of the multi-start.
    pub starts: usize,
    /// The run id naming its shared memory; none: the UTC time and the process id.
    pub run_id: Option<String>,
    /// The output folder; none: `runs/<run id>`.
    pub out: Option<PathBuf>,
    /// Restart a worker that dies from its island's last checkpoint.
    pub respawn: bool,
    /// Start no workers: wait for workers started by hand or by a service manager.
    pub external_workers: bool,
    /// Seconds an island's worker may take to send its first report.
    pub join_timeout: f64,
    /// The last K islands run on other hosts (`skyisles join`), over zenoh.
    pub remote_islands: Option<u32>,
    /// zenoh endpoints the other hosts connect to.
    pub listen: Vec<String>,
    /// A zenoh configuration file for the link to the other hosts.
    pub zenoh_config: Option<PathBuf>,
    /// The scenario.
    pub scenario: ScenarioRef,
    /// The GA's parameters.
    pub ga: GaConfig,
    /// IPSO's parameters.
    pub ipso: IpsoConfig,
    /// The PSO baseline's parameters.
    pub pso: PsoConfig,
    /// The memetic island's.
    pub memetic: MemeticSection,
    /// The islands' heuristic initialization.
    pub init: UavInit,
    /// BCD's options; none: the method's (Tran's for `bcd-tran`, ours otherwise).
    pub bcd: Option<BcdOptions>,
}

impl Default for RunSettings {
    fn default() -> Self {
        let stop = StopCriteria::default();
        RunSettings {
            method: RunMethod::Islands,
            runtime: Runtime::Processes,
            islands: None,
            population: None,
            constraints: ConstraintHandling::Feasibility,
            repair: true,
            split: Split::Exact,
            topology: "ring".into(),
            migration_interval: 10,
            migrants: 2,
            select: "best".into(),
            replace: "fair".into(),
            sync: false,
            max_generations: stop.max_generations,
            stagnation: stop.stagnation,
            stall: DEFAULT_STALL,
            time_limit: None,
            target: None,
            seed: None,
            polish: true,
            starts: DEFAULT_STARTS,
            run_id: None,
            out: None,
            respawn: false,
            external_workers: false,
            join_timeout: 60.0,
            remote_islands: None,
            listen: Vec::new(),
            zenoh_config: None,
            scenario: ScenarioRef::default(),
            ga: GaConfig::default(),
            ipso: IpsoConfig::default(),
            pso: PsoConfig::default(),
            memetic: MemeticSection::default(),
            init: UavInit::default(),
            bcd: None,
        }
    }
}

/// `a` with `b`'s keys laid over it, tables key by key.
fn merge(a: &mut Value, b: Value) {
    match (a, b) {
        (Value::Object(a), Value::Object(b)) => {
            for (k, v) in b {
                match a.get_mut(&k) {
                    Some(slot) if slot.is_object() && v.is_object() => merge(slot, v),
                    _ => {
                        a.insert(k, v);
                    }
                }
            }
        }
        (a, b) => *a = b,
    }
}

impl RunSettings {
    /// These settings with `patch` (an object of settings keys, e.g. Python's keyword
    /// arguments or an experiment's method) laid over them: keys it names replace
    /// these, a section key by key. A `[bcd]` section for `bcd-tran` applies over
    /// Tran's options. Errors name the key.
    pub fn patched(&self, patch: Value) -> Result<RunSettings, SettingsError> {
        if !patch.is_object() {
            return Err(refused("settings", "must be a table of settings"));
        }
        let mut base = self.clone();
        let method = patch.get("method").and_then(Value::as_str).map_or(Ok(self.method), str::parse);
        if method == Ok(RunMethod::BcdTran) && base.bcd.is_none() && patch.get("bcd").is_some_and(Value::is_object) {
            base.bcd = Some(BcdOptions::tran());
        }
        let mut merged = serde_json::to_value(&base).map_err(|e| refused("settings", e.to_string()))?;
        merge(&mut merged, patch);
        serde_path_to_error::deserialize(merged).map_err(|e| {
            let key = e.path().to_string();
            refused(if key == "." { "settings".to_string() } else { key }, e.into_inner().to_string())
        })
    }

    /// These settings with a run config file's (TOML) laid over them.
    pub fn with_toml(&self, text: &str) -> Result<RunSettings, SettingsError> {
        let table: toml::Table = toml::from_str(text).map_err(|e| refused("settings", e.message().to_string()))?;
        self.patched(serde_json::to_value(table).map_err(|e| refused("settings", e.to_string()))?)
    }

    /// The settings as a run config file (whole: every key).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("settings are TOML: plain values and tables")
    }

    /// Checks every setting, once; `genome_len` is the scenario's genome length, which
    /// bounds the population (see [`skyisles_evolve::limits`]). A run id, an output
    /// folder and a seed not given are chosen here.
    pub fn check(&self, genome_len: usize) -> Result<RunConfig, SettingsError> {
        let stop = self.stop_criteria()?;
        let island_spec = self.islands.clone().unwrap_or_else(default_island_spec);
        let islands = self.island_configs(&island_spec, genome_len)?;
        let migration = self.migration(&islands)?;

        let run_id = self.run_id.clone().unwrap_or_else(skyisles_output::stamp::generated_run_id);
        RunId::new(&run_id).map_err(|e| bad("run_id", &run_id, e.to_string()))?;
        let out = self.out.clone().unwrap_or_else(|| PathBuf::from("runs").join(&run_id));
        let seed = self.seed.unwrap_or_else(|| {
            std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_nanos() as u64).unwrap_or(0)
                & ((1 << 53) - 1)
        });
        if self.runtime == Runtime::Threads {
            let processes_only = [
                ("external_workers", self.external_workers),
                ("respawn", self.respawn),
                ("remote_islands", self.remote_islands.is_some_and(|k| k > 0)),
            ];
            if let Some((key, _)) = processes_only.iter().find(|(_, on)| *on) {
                return Err(refused(*key, "needs worker processes (runtime = \"processes\"), not threads"));
            }
        }
        if self.external_workers && self.respawn {
            return Err(refused(
                "respawn",
                "the coordinator can only restart workers it started (not with external_workers)",
            ));
        }
        let remote = self.remote(islands.len())?;
        let join_timeout = match Duration::try_from_secs_f64(self.join_timeout) {
            Ok(d) if !d.is_zero() => d,
            _ => return Err(bad("join_timeout", self.join_timeout, "must be a positive number of seconds")),
        };
        let bcd = self.bcd.unwrap_or(if self.method == RunMethod::BcdTran {
            BcdOptions::tran()
        } else {
            BcdOptions::default()
        });
        bcd.validate().map_err(|e| match e {
            skyisles_bcd::BcdError::Option { field, reason } => refused(format!("bcd.{field}"), reason),
            e => refused("bcd", e.to_string()),
        })?;
        // Stagnation and stall wait for the memetic islands' climbs of BCD's own starts.
        let climbed = islands.iter().filter_map(|i| i.algorithm.own_starts_climbed_after()).max();
        let stop = StopCriteria { min_generations: climbed.unwrap_or(0), ..stop };
        if !(1..=MAX_STARTS).contains(&self.starts) {
            return Err(bad("starts", self.starts, format!("must be in 1..={MAX_STARTS}")));
        }
        Ok(RunConfig {
            method: self.method,
            runtime: self.runtime,
            island_spec,
            islands,
            init: self.init,
            split: self.split,
            migration,
            stop,
            seed,
            run_id_given: self.run_id.is_some(),
            run_id,
            out,
            respawn: self.respawn,
            polish: self.polish,
            external_workers: self.external_workers,
            join_timeout,
            remote,
            bcd,
            starts: self.starts,
            quiet: false,
            json: false,
        })
    }

    fn stop_criteria(&self) -> Result<StopCriteria, SettingsError> {
        if !(1..=MAX_GENERATIONS).contains(&self.max_generations) {
            return Err(bad(
                "max_generations",
                self.max_generations,
                format!("must be between 1 and {MAX_GENERATIONS}"),
            ));
        }
        if self.stagnation > MAX_GENERATIONS {
            return Err(bad(
                "stagnation",
                self.stagnation,
                format!("must be at most {MAX_GENERATIONS} generations (0 disables it)"),
            ));
        }
        let time_limit = match self.time_limit {
            None => None,
            // A checked conversion: `Duration::from_secs_f64` panics beyond u64 seconds.
            Some(s) => match Duration::try_from_secs_f64(s) {
                Ok(d) if !d.is_zero() && d <= MAX_TIME_LIMIT => Some(d),
                _ => {
                    return Err(bad(
                        "time_limit",
                        s,
                        format!(
                            "must be a positive number of seconds, at most {} (365 days)",
                            MAX_TIME_LIMIT.as_secs()
                        ),
                    ));
                }
            },
        };
        if !(0.0..1.0).contains(&self.stall) {
            return Err(bad("stall", self.stall, "must be a share of the run's time, from 0 (off) to below 1"));
        }
        let target = match self.target {
            None => None,
            Some(t) if t.is_finite() => Some(-t),
            Some(t) => return Err(bad("target", t, "must be a number of Mbit")),
        };
        Ok(StopCriteria {
            max_generations: self.max_generations,
            stagnation: self.stagnation,
            stall: if self.sync { 0.0 } else { self.stall },
            target,
            time_limit,
            ..StopCriteria::default()
        })
    }

    /// The islands of `island_spec` with their parameters (the sections, then
    /// `population`).
    fn island_configs(&self, island_spec: &str, genome_len: usize) -> Result<Vec<IslandConfig>, SettingsError> {
        let kinds = parse_islands(island_spec).map_err(|e| bad("islands", format!("{island_spec:?}"), e))?;
        let mut configured = vec![
            AlgorithmConfig::Ga(self.ga.clone()),
            AlgorithmConfig::Ipso(self.ipso.clone()),
            AlgorithmConfig::Pso(self.pso.clone()),
        ];
        for algorithm in &mut configured {
            // The seed's t/T spans the generation budget unless a horizon is set.
            if algorithm.horizon() == Some(IpsoConfig::DEFAULT_HORIZON) {
                algorithm.set_horizon(self.max_generations);
            }
            if let Some(p) = self.population {
                algorithm.set_population(p);
            }
        }
        let base = configured
            .iter()
            .find(|c| c.kind() == self.memetic.base)
            .cloned()
            .ok_or_else(|| bad("memetic.base", self.memetic.base, "must be ga, ipso or pso"))?;
        configured.push(AlgorithmConfig::Memetic(MemeticConfig { base: Box::new(base), every: self.memetic.every }));
        if self.split == Split::Exact && !self.repair {
            return Err(bad(
                "repair",
                false,
                "the exact split (split = exact, the default) is written by the repair; use split = genome without the repair",
            ));
        }
        let mut islands = Vec::with_capacity(kinds.len());
        for kind in kinds {
            let algorithm = configured.iter().find(|c| c.kind() == kind).expect("every built-in algorithm").clone();
            let population_field = format!("{}.population", algorithm.name());
            algorithm
                .validate()
                .and_then(|()| check_population_genes(&population_field, algorithm.population(), genome_len))
                .map_err(|e| match self.population {
                    Some(p) if e.field.ends_with(".population") => {
                        bad("population", p, format!("as {}: {}", e.field, e.reason))
                    }
                    _ => refused(e.field, e.reason),
                })?;
            islands.push(IslandConfig { algorithm, constraints: self.constraints, repair: self.repair });
        }
        Ok(islands)
    }

    fn migration(&self, islands: &[IslandConfig]) -> Result<Migration, SettingsError> {
        let smallest = islands.iter().map(|c| c.algorithm.population()).min().unwrap_or(1);
        let topology: Topology = self.topology.parse().map_err(|e: skyisles_evolve::TopologyError| {
            bad("topology", format!("{:?}", self.topology), e.to_string())
        })?;
        topology.validate(islands.len()).map_err(|e| bad("topology", format!("{:?}", self.topology), e.to_string()))?;
        let interval = self.migration_interval;
        if interval == 0 {
            return Err(bad(
                "migration_interval",
                0,
                "must be at least 1 generation (topology = none for no migration)",
            ));
        }
        if interval > MAX_GENERATIONS {
            return Err(bad(
                "migration_interval",
                interval,
                format!("must be at most {MAX_GENERATIONS} generations (topology = none for no migration)"),
            ));
        }
        let most = (smallest as u32).min(MAX_MIGRANTS_PER_BATCH);
        if !(1..=most).contains(&self.migrants) {
            return Err(bad(
                "migrants",
                self.migrants,
                format!(
                    "must be between 1 and {most} (the smallest island's population, and at most \
                     {MAX_MIGRANTS_PER_BATCH} per batch)"
                ),
            ));
        }
        let selection: Selection = self
            .select
            .parse()
            .map_err(|e: skyisles_evolve::PolicyParseError| bad("select", &self.select, e.to_string()))?;
        let replacement: Replacement = self
            .replace
            .parse()
            .map_err(|e: skyisles_evolve::PolicyParseError| bad("replace", &self.replace, e.to_string()))?;
        Ok(Migration { topology, interval, migrants: self.migrants, selection, replacement, sync: self.sync })
    }

    fn remote(&self, islands: usize) -> Result<Option<Remote>, SettingsError> {
        let Some(k) = self.remote_islands else {
            if !self.listen.is_empty() || self.zenoh_config.is_some() {
                return Err(refused("listen, zenoh_config", "only with remote_islands"));
            }
            return Ok(None);
        };
        if self.method != RunMethod::Islands {
            return Err(bad("remote_islands", k, "only island runs have islands on other hosts"));
        }
        if k == 0 || k as usize > islands {
            return Err(bad("remote_islands", k, format!("must be in 1..={islands} (the run's islands)")));
        }
        if self.listen.is_empty() && self.zenoh_config.is_none() {
            return Err(bad(
                "remote_islands",
                k,
                "give listen endpoints (e.g. tcp/0.0.0.0:7447) or a zenoh_config file, so the other hosts can reach this one",
            ));
        }
        if self.external_workers {
            return Err(bad("remote_islands", k, "not with external_workers"));
        }
        Ok(Some(Remote { islands: k, listen: self.listen.clone(), zenoh_config: self.zenoh_config.clone() }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    const GENES: usize = 118;

    #[test]
    fn the_default_is_the_documented_run() {
        let d = RunSettings::default();
        let c = d.check(GENES).unwrap();
        assert_eq!(c.method, RunMethod::Islands);
        assert_eq!(c.island_spec, default_island_spec());
        assert_eq!(c.stop.max_generations, 6000);
        assert_eq!(c.stop.stagnation, 200);
        assert_eq!(c.split, Split::Exact);
        assert!(c.islands.iter().all(|i| i.constraints == ConstraintHandling::Feasibility && i.repair));
        assert_eq!((c.migration.interval, c.migration.migrants, c.migration.sync), (10, 2, false));
        assert!(c.polish);
        assert_eq!(c.bcd, BcdOptions::default());
        assert_eq!(c.out, PathBuf::from("runs").join(&c.run_id));
    }

    #[test]
    fn the_stall_rule_waits_for_the_memetic_climbs_and_is_off_in_sync_runs() {
        let islands = |spec: &str, sync: bool| RunSettings { islands: Some(spec.into()), sync, ..Default::default() };
        let c = islands("ga:1,memetic:1", false).check(GENES).unwrap();
        assert_eq!((c.stop.stall, c.stop.min_generations), (DEFAULT_STALL, 2 * 20 + 1), "its two own searches");
        let c = islands("ga:2", false).check(GENES).unwrap();
        assert_eq!((c.stop.stall, c.stop.min_generations), (DEFAULT_STALL, 0));
        let c = islands("ga:1,memetic:1", true).check(GENES).unwrap();
        assert_eq!(c.stop.stall, 0.0, "a reproducible run cannot stop on timing");
        for bad in [1.0, -0.1, f64::NAN] {
            let e = RunSettings { stall: bad, ..Default::default() }.check(GENES).unwrap_err().to_string();
            assert!(e.contains("stall") && e.contains("share"), "{e}");
        }
    }

    #[test]
    fn a_file_is_the_same_type_and_round_trips() {
        let mut s = RunSettings { seed: Some(7), islands: Some("ga:2".into()), ..Default::default() };
        s.ga.population = 30;
        s.bcd = Some(BcdOptions::tran());
        let back = RunSettings::default().with_toml(&s.to_toml()).unwrap();
        assert_eq!(back, s);
        assert_eq!(RunSettings::default().with_toml("").unwrap(), RunSettings::default());
    }

    #[test]
    fn a_patch_replaces_what_it_names_and_a_section_key_by_key() {
        let s = RunSettings::default().patched(json!({"max_generations": 50, "ga": {"population": 12}})).unwrap();
        assert_eq!(s.max_generations, 50);
        assert_eq!(s.ga.population, 12);
        assert_eq!(s.ga.elite, GaConfig::default().elite);
        // A bcd-tran section applies over Tran's options.
        let t = RunSettings::default().patched(json!({"method": "bcd-tran", "bcd": {"max_iterations": 7}})).unwrap();
        assert_eq!(t.bcd, Some(BcdOptions { max_iterations: 7, ..BcdOptions::tran() }));
        assert_eq!(
            RunSettings::default().patched(json!({"method": "bcd-tran"})).unwrap().check(GENES).unwrap().bcd,
            BcdOptions::tran()
        );
    }

    #[test]
    fn bad_settings_name_their_key() {
        let key =
            |patch: Value| RunSettings::default().patched(patch).and_then(|s| s.check(GENES).map(|_| ())).unwrap_err();
        let e = key(json!({"max_generations": 0}));
        assert_eq!(e.to_string(), "max_generations = 0: must be between 1 and 1000000");
        assert_eq!(key(json!({"max_generations": "many"})).key, "max_generations");
        assert_eq!(key(json!({"ga": {"populaton": 3}})).key, "ga.populaton");
        assert!(key(json!({"ga": {"populaton": 3}})).reason.contains("unknown field `populaton`"));
        assert_eq!(key(json!({"generations": 3})).key, "generations");
        assert_eq!(key(json!({"islands": "de:2"})).key, "islands");
        assert_eq!(key(json!({"migrants": 500})).key, "migrants");
        assert_eq!(key(json!({"population": 0})).key, "population");
        assert_eq!(key(json!({"ga": {"population": 0}})).key, "ga.population");
        assert_eq!(key(json!({"repair": false})).key, "repair");
        assert_eq!(key(json!({"time_limit": 1e20})).key, "time_limit");
        assert_eq!(key(json!({"topology": "mesh"})).key, "topology");
        assert_eq!(key(json!({"run_id": "a/b"})).key, "run_id");
        assert_eq!(key(json!({"starts": 0})).key, "starts");
        assert_eq!(key(json!({"join_timeout": -1.0})).key, "join_timeout");
        assert_eq!(key(json!({"bcd": {"max_iterations": 0}})).key, "bcd.max_iterations");
        assert_eq!(key(json!({"listen": ["tcp/1.2.3.4:5"]})).key, "listen, zenoh_config");
        assert_eq!(key(json!({"method": "simplex"})).key, "method");
        assert_eq!(key(json!([1])).key, "settings");
    }

    #[test]
    fn the_ipso_horizon_follows_the_budget_unless_set() {
        let horizon = |patch: Value| {
            let c = RunSettings::default().patched(patch).unwrap().check(GENES).unwrap();
            c.islands[0].algorithm.horizon()
        };
        assert_eq!(horizon(json!({"islands": "ipso", "max_generations": 120})), Some(120));
        assert_eq!(horizon(json!({"islands": "ipso", "max_generations": 120, "ipso": {"horizon": 50}})), Some(50));
    }
}
