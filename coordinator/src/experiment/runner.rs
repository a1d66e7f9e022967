//! Running the experiment's runs: one [`RunSpec`] per point × method × seed, each
//! stored in a directory of its own (the common output format of `results.rs`, plus
//! `spec.json`, written last, which marks the run finished), scheduled on a pool of
//! worker threads that never holds more cores than the machine has.
//!
//! - ga, ipso, pso: one island in-process through the evolve driver (one core);
//! - bcd, bcd-tran: in-process through skyisles-bcd (one core), with our options or
//!   Tran's ([`BcdOptions::tran`]). BCD is deterministic, so it runs once per point
//!   (seed 0) rather than once per seed;
//! - hybrid, islands: the island runtime itself, `skyisles run` as a child process
//!   reading the run's settings ([`run_settings`]) with its own worker processes; it
//!   holds one core per island.
//!
//! A run directory's name is a hash of its spec, so a re-run finds what is finished,
//! a changed setting makes a new run, and experiments that ask for the same run
//! (Fig. 3a and Fig. 4 sweep the same T) share it.
//!
//! A run is written in `runs/.work/<key>/` under the lock `runs/.work/<key>.lock` and
//! renamed to `runs/<key>/` once finished ([`execute_atomic`]), so processes sharing
//! an output folder (shards of one experiment, on one host or several over a shared
//! file system) never see a part of a run, never run one at the same time, and skip
//! what another has finished. A failed run's folder stays in `runs/.work/` until the
//! run is tried again.

use anyhow::Context;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::sync::{Condvar, Mutex};

use skyisles_bcd::BcdOptions;
use skyisles_evolve::{
    AlgorithmConfig, ConstraintHandling, IpsoConfig, IslandConfig, MutationTarget, PersonalBest, Split, StopCriteria,
    UavProblem,
};
use skyisles_model::{Model, Scenario, ScenarioBuilder};
use skyisles_run::{RunSettings, ScenarioRef};

use super::definition::{Experiment, Method, Start};
use skyisles_output::dir::{Layout, Outputs};
use skyisles_output::lock::LockFile;
use skyisles_output::records::HistoryRow;
use skyisles_output::{HistoryRecord, OutputDir, RunFacts, RunResult, write_json};
use skyisles_run::process::{SelfCommand, die_with_parent};

/// Everything that determines a run's result.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunSpec {
    /// The method.
    pub method: Method,
    /// The base preset.
    pub preset: String,
    /// The scenario overrides, fixed ones then the swept one.
    pub set: Vec<String>,
    /// The run seed (0 for BCD).
    pub seed: u64,
    /// Generation budget (0 for BCD, which uses its own defaults).
    pub generations: u64,
    /// Stagnation limit (0 for BCD).
    pub stagnation: u64,
    /// Population of every island (0 for BCD).
    pub population: usize,
    /// Constraint handling of every island (none for BCD).
    pub constraints: Option<ConstraintHandling>,
    /// The islands of `hybrid` (the profile's) and `islands` (`skyisles run`'s default on
    /// two cores); empty otherwise.
    pub islands: String,
    /// Where the island methods start; absent (and out of the key) for the seed's start,
    /// so the runs stored before the option keep their keys.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub init: Option<Start>,
    /// The revision of the methods' settings ([`METHODS_REVISION`]); a run stored under
    /// another (or none, 0) is run again.
    #[serde(default)]
    pub revision: u32,
}

/// The revision of what the methods run, beyond the spec's fields: 1 is the standard
/// PSO with pagmo2's ring and the experiments' IPSO reading ([`experiment_ipso`]); 2
/// the standard global-best PSO (docs/model.md R7); 3 the default islands' memetic
/// island climbing BCD's own starts first, and their stall rule; 4 SLSQP on the
/// reduced problem at N ≤ 48 (a third own start of the memetic island, the polish's
/// refinement); 5 the re-timing moves in the refinement of every climbed plan, SLSQP's
/// start climbed in a search of its own before BCD's, and BCD's feasibility phase
/// giving up once it stalls (`feasibility_patience`).
pub const METHODS_REVISION: u32 = 5;

/// The experiments' IPSO: the seed's Algorithm 2 with the readings that reproduce its
/// low-power result under its own fitness (docs/model.md §7 R18): the Gaussian
/// mutation applies to an evaluated copy of the global best, and a personal best moves
/// to a position that is not worse.
pub fn experiment_ipso() -> IpsoConfig {
    IpsoConfig { mutation: MutationTarget::GlobalBest, personal_best: PersonalBest::NotWorse, ..IpsoConfig::default() }
}

impl RunSpec {
    /// The spec of one run of `experiment`.
    pub fn new(experiment: &Experiment, point: usize, method: Method, seed: u64) -> RunSpec {
        let p = &experiment.profile;
        let preset = experiment.scenario.preset.clone().unwrap_or_else(|| "seed".to_string());
        let set = experiment.assignments(point);
        match method {
            Method::Bcd | Method::BcdTran => RunSpec {
                method,
                preset,
                set,
                seed: 0,
                generations: 0,
                stagnation: 0,
                population: 0,
                constraints: None,
                islands: String::new(),
                init: None,
                revision: METHODS_REVISION,
            },
            _ => RunSpec {
                method,
                preset,
                set,
                seed,
                generations: p.generations,
                stagnation: p.stagnation,
                population: p.population,
                // The default island model ranks by its own (Deb's) rules.
                constraints: (method != Method::Islands).then_some(p.constraints),
                // `islands` is `skyisles run`'s default model on two cores, whatever the
                // machine (a run's key must not depend on it); `hybrid` the profile's.
                islands: match method {
                    Method::Islands => skyisles_run::island_spec_for(2),
                    Method::Hybrid => p.islands.clone(),
                    _ => String::new(),
                },
                init: (p.init != Start::Seed).then_some(p.init),
                revision: METHODS_REVISION,
            },
        }
    }

    /// The run directory's name: method, a hash of the spec, seed.
    pub fn key(&self) -> String {
        let json = serde_json::to_string(self).expect("a spec serializes");
        format!("{}-{:016x}-s{}", self.method.name(), fnv1a(json.as_bytes()), self.seed)
    }

    /// The scenario the spec names.
    pub fn scenario(&self) -> anyhow::Result<Scenario> {
        let mut builder = ScenarioBuilder::new(Scenario::preset(&self.preset).map_err(|e| anyhow::anyhow!("{e}"))?);
        for a in &self.set {
            builder.set(a).map_err(|e| anyhow::anyhow!("{a}: {e}"))?;
        }
        builder.build().map_err(|e| anyhow::anyhow!("{e}"))
    }

    /// The run's expected work, for the experiment's progress and ETA, in evaluations
    /// of one slot: an evaluation of an N-slot genome costs N. An island run counts its
    /// budget, generations × population × islands (an upper bound: stagnation may stop
    /// it early). A BCD run counts [`BCD_EXPECTED_ITERATIONS`] outer iterations per
    /// start (Tran's one start, our two), each worth [`BCD_ITERATION_EVALUATIONS`]
    /// evaluations.
    pub fn work(&self) -> u64 {
        let slots = self.scenario().map_or(1, |s| s.slots()).max(1) as u64;
        let evaluations = match self.method {
            Method::Bcd => 2 * BCD_EXPECTED_ITERATIONS * BCD_ITERATION_EVALUATIONS,
            Method::BcdTran => BCD_EXPECTED_ITERATIONS * BCD_ITERATION_EVALUATIONS,
            _ => {
                let islands =
                    if self.method.is_run() { super::definition::hybrid_cores(&self.islands) as u64 } else { 1 };
                self.generations.saturating_mul(self.population as u64).saturating_mul(islands)
            }
        };
        evaluations.saturating_mul(slots).max(1)
    }

    /// Cores the run holds while it runs, at most `cores`.
    pub fn cores(&self, cores: usize) -> usize {
        let own = if self.method.is_run() { super::definition::hybrid_cores(&self.islands) } else { 1 };
        own.clamp(1, cores.max(1))
    }
}

/// Outer iterations a BCD start is expected to take, for [`RunSpec::work`] (measured on
/// the `seed` preset at T = 20–70 s: 2–5, and a few feasibility rounds at low power).
pub const BCD_EXPECTED_ITERATIONS: u64 = 5;

/// One BCD outer iteration (an LP and an SCA block) in evaluations of a genome of the
/// same N, for [`RunSpec::work`] (measured: about 0.2 s at N = 40 and 0.6 s at N = 140,
/// the time of some 25000 evaluations at either N).
pub const BCD_ITERATION_EVALUATIONS: u64 = 25_000;

/// FNV-1a, 64 bits: a stable hash for directory names (std's hasher may change).
fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &b| (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3))
}

/// Whether `dir` holds the finished run of `spec`.
pub fn is_finished(dir: &Path, spec: &RunSpec) -> bool {
    let Ok(text) = std::fs::read_to_string(dir.join("spec.json")) else { return false };
    serde_json::from_str::<RunSpec>(&text).is_ok_and(|s| &s == spec) && OutputDir::read_result(dir).is_ok()
}

/// Runs `spec` into `dir` (emptied first) and marks it finished. `exe` starts this
/// program again, for the hybrid's `skyisles run`.
pub fn execute(spec: &RunSpec, dir: &Path, exe: &SelfCommand) -> anyhow::Result<RunResult> {
    if dir.exists() {
        std::fs::remove_dir_all(dir).with_context(|| format!("cannot clear {}", dir.display()))?;
    }
    let source = format!("preset {} with {}", spec.preset, spec.set.join(", "));
    let result = match spec.method {
        Method::Ga | Method::Ipso | Method::Pso => {
            run_island(spec, &OutputDir::claim(dir, Layout::Single, false)?, source)?
        }
        Method::Bcd | Method::BcdTran => run_bcd(spec, &OutputDir::claim(dir, Layout::Single, false)?, source)?,
        Method::Multistart => run_multistart(spec, &OutputDir::claim(dir, Layout::Single, false)?, source)?,
        // `skyisles run` claims the folder itself (beside the config file put there).
        Method::Hybrid | Method::Islands => {
            std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
            run_hybrid(spec, dir, exe)?
        }
    };
    write_json(&dir.join("spec.json"), spec)?;
    Ok(result)
}

/// The folder of `runs/` where runs are written until they are finished, and where
/// their locks are.
pub const WORK: &str = ".work";

/// Runs `spec` so that its directory `dir` (`runs/<key>`) appears only once finished,
/// whole: the run is written in `runs/.work/<key>/` while this process holds
/// `runs/.work/<key>.lock`, then renamed into place. A run another process is doing is
/// waited for; one finished (meanwhile) is not run again, its stored result is
/// returned.
pub fn execute_atomic(spec: &RunSpec, dir: &Path, exe: &SelfCommand) -> anyhow::Result<RunResult> {
    let (Some(runs), Some(key)) = (dir.parent(), dir.file_name()) else {
        anyhow::bail!("{}: not a run directory", dir.display());
    };
    let work = runs.join(WORK);
    std::fs::create_dir_all(&work).with_context(|| format!("cannot create {}", work.display()))?;
    let mut lock_name = key.to_os_string();
    lock_name.push(".lock");
    let _lock = LockFile::acquire_waiting(&work.join(lock_name))?;
    if is_finished(dir, spec) {
        return Ok(OutputDir::read_result(dir)?);
    }
    let partial = work.join(key);
    // The `skyisles run` of an experiment killed meanwhile may still be writing its
    // results there (it stops on its parent's death): let it finish first.
    if partial.is_dir() {
        drop(LockFile::acquire_waiting(&partial.join(skyisles_output::dir::LOCK))?);
    }
    let result = execute(spec, &partial, exe)
        .map_err(|e| anyhow::anyhow!("{e:#} (the unfinished run is in {})", partial.display()))?;
    // What `dir` may hold is not a finished run of `spec` (checked under the lock): an
    // interrupted run of a skyisles that wrote runs in place.
    skyisles_output::replace_dir(&partial, dir)?;
    Ok(result)
}

/// One island of GA, IPSO or PSO, in this thread.
fn run_island(spec: &RunSpec, out: &OutputDir, source: String) -> anyhow::Result<RunResult> {
    let model = Model::new(&spec.scenario()?).map_err(|e| anyhow::anyhow!("{e}"))?;
    let mut algorithm = match spec.method {
        Method::Ipso => AlgorithmConfig::Ipso(experiment_ipso()),
        _ => AlgorithmConfig::by_name(spec.method.name()).context("an island method")?,
    };
    algorithm.set_population(spec.population);
    // The inertia schedule spans the generation budget, as the seed's t/T.
    algorithm.set_horizon(spec.generations);
    let config =
        IslandConfig { constraints: spec.constraints.unwrap_or_default(), ..IslandConfig::with_algorithm(algorithm) };
    let stop = StopCriteria { max_generations: spec.generations, stagnation: spec.stagnation, ..Default::default() };
    let init = spec.init.unwrap_or_default().init();
    let problem = UavProblem::from_model(model.clone(), init);
    let outcome = skyisles_evolve::run(&problem, &config, &stop, spec.seed)?;
    let last = outcome.history.last().copied();
    let to_best = last
        .and_then(|l| {
            outcome.history.iter().find(|r| r.best_objective == l.best_objective && r.best_feasible == l.best_feasible)
        })
        .map_or(0, |r| r.generation);
    let history: Vec<HistoryRow> = outcome
        .history
        .iter()
        .map(|r| HistoryRecord {
            island: 0,
            generation: r.generation,
            time_s: r.time_s,
            best_mbit: UavProblem::delivered_mbit_or_zero(r.best_feasible, r.best_objective),
            best_feasible: r.best_feasible,
            mean_fitness: r.mean_fitness,
            feasible_fraction: r.feasible_fraction,
            evaluations: r.evaluations,
        })
        .map(|r| HistoryRow::new(&r, spec.method.name()))
        .collect();
    let run_config = serde_json::json!({ "island": config, "stop": stop, "init": init });
    let mut result = RunResult::evaluated(
        &model,
        model.decode(&outcome.best.genome),
        RunFacts {
            method: spec.method.name(),
            scenario_source: source,
            run_config,
            seed: spec.seed,
            stop_reason: outcome.stop.of_maximization(),
            generations: outcome.generations,
            generations_to_best: to_best,
            evaluations: outcome.evaluations,
            wall_time_s: outcome.elapsed.as_secs_f64(),
        },
    );
    result.time_from(&history);
    out.write(Outputs { result: &result, history: Ok(history.as_slice()), migrations: None })?;
    Ok(result)
}

/// Our BCD or Tran's, in this thread (see [`skyisles_run::bcd::solve_to_result`]).
fn run_bcd(spec: &RunSpec, out: &OutputDir, source: String) -> anyhow::Result<RunResult> {
    let model = Model::new(&spec.scenario()?).map_err(|e| anyhow::anyhow!("{e}"))?;
    let options = if spec.method == Method::BcdTran { BcdOptions::tran() } else { BcdOptions::default() };
    let name = spec.method.name();
    let (result, history) = skyisles_run::bcd::solve_to_result(&model, &options, name, source, 0)?;
    let history: Vec<HistoryRow> = history.iter().map(|r| HistoryRow::new(r, name)).collect();
    out.write(Outputs { result: &result, history: Ok(history.as_slice()), migrations: None })?;
    Ok(result)
}

/// The multi-start from the run's seed, in this thread and its helpers (see
/// [`skyisles_run::bcd::multistart_to_result`]): `skyisles run --algorithm multistart`'s
/// defaults on the point's scenario.
fn run_multistart(spec: &RunSpec, out: &OutputDir, source: String) -> anyhow::Result<RunResult> {
    let model = Model::new(&spec.scenario()?).map_err(|e| anyhow::anyhow!("{e}"))?;
    let settings = RunSettings {
        method: skyisles_run::RunMethod::Multistart,
        seed: Some(spec.seed),
        scenario: ScenarioRef { preset: Some(spec.preset.clone()), file: None, set: spec.set.clone() },
        ..RunSettings::default()
    };
    let config = settings.check(model.genome_len()).map_err(|e| anyhow::anyhow!("{e}"))?;
    let never = std::sync::atomic::AtomicBool::new(false);
    let (result, history) = skyisles_run::bcd::multistart_to_result(&model, &config, source, &never)?;
    let history: Vec<HistoryRow> = history.iter().map(|r| HistoryRow::new(r, "multistart")).collect();
    out.write(Outputs { result: &result, history: Ok(history.as_slice()), migrations: None })?;
    Ok(result)
}

/// The run settings of an island-runtime method: `skyisles run`'s defaults with the
/// experiment's profile and point laid over them. `hybrid` is the seed's algorithms as
/// islands (δ as genes, no polish); `islands` is `skyisles run`'s default model.
pub fn run_settings(spec: &RunSpec, dir: &Path) -> RunSettings {
    let mut settings = RunSettings {
        islands: Some(spec.islands.clone()),
        seed: Some(spec.seed),
        max_generations: spec.generations,
        stagnation: spec.stagnation,
        population: Some(spec.population),
        out: Some(dir.to_path_buf()),
        scenario: ScenarioRef { preset: Some(spec.preset.clone()), file: None, set: spec.set.clone() },
        ..RunSettings::default()
    };
    if let Some(c) = spec.constraints {
        settings.constraints = c;
        if spec.method == Method::Hybrid {
            let ipso = experiment_ipso();
            settings.split = Split::Genome;
            settings.ipso.mutation = ipso.mutation;
            settings.ipso.personal_best = ipso.personal_best;
        }
    }
    if spec.method == Method::Hybrid {
        // The seed's algorithms under the seed's stop criteria.
        settings.polish = false;
        settings.stall = 0.0;
    }
    if let Some(start) = spec.init {
        settings.init = start.init();
    }
    settings
}

/// The island runtime as a child process; it writes its own output directory. Its
/// settings go in a run settings file, `run-settings.toml`, kept in the run's directory.
fn run_hybrid(spec: &RunSpec, dir: &Path, exe: &SelfCommand) -> anyhow::Result<RunResult> {
    let config = dir.join("run-settings.toml");
    skyisles_output::write_atomic(&config, run_settings(spec, dir).to_toml().as_bytes())?;
    let mut cmd = exe.command("run");
    cmd.arg("--config")
        .arg(&config)
        // The folder holds run-settings.toml, which `skyisles run` leaves alone.
        .arg("--force")
        .args(["--quiet", "--json"]);
    // A killed experiment (even `kill -9`) takes its runs along: the child gets SIGTERM,
    // stops its workers and removes its shared memory. This pool thread waits for the
    // child, so it outlives it (the signal follows the spawning thread).
    die_with_parent(&mut cmd);
    let output = cmd.output().with_context(|| format!("cannot start {}", exe.display()))?;
    if !output.status.success() {
        let stderr = String::from_utf8_lossy(&output.stderr);
        let tail: Vec<&str> = stderr.lines().rev().take(6).collect::<Vec<_>>().into_iter().rev().collect();
        anyhow::bail!("skyisles run exited with {}: {}", output.status, tail.join(" | "));
    }
    Ok(OutputDir::read_result(dir)?)
}

/// One run to do.
#[derive(Debug, Clone)]
pub struct Task {
    /// What to run.
    pub spec: RunSpec,
    /// Where.
    pub dir: PathBuf,
    /// A short description for progress lines.
    pub label: String,
    /// Its expected work ([`RunSpec::work`]).
    pub work: u64,
}

/// What became of a task.
#[derive(Debug)]
pub struct Done {
    /// The task.
    pub task: Task,
    /// Its result, or why it failed.
    pub result: anyhow::Result<RunResult>,
}

/// Runs `tasks` on up to `cores` cores; `on_done` is called (from the worker threads,
/// one at a time) as each finishes. Tasks that need more cores start first, so that
/// wide runs are not left for the end.
pub fn run_all(mut tasks: Vec<Task>, cores: usize, exe: &SelfCommand, on_done: impl Fn(&Done) + Sync) -> Vec<Done> {
    let cores = cores.max(1);
    tasks.sort_by_key(|t| std::cmp::Reverse(t.spec.cores(cores)));
    struct Pool {
        queue: VecDeque<Task>,
        free: usize,
        done: Vec<Done>,
    }
    let pool = Mutex::new(Pool { queue: tasks.into(), free: cores, done: Vec::new() });
    let wake = Condvar::new();
    let report = Mutex::new(());
    std::thread::scope(|scope| {
        for _ in 0..cores {
            scope.spawn(|| {
                loop {
                    let (task, need) = {
                        let mut p = pool.lock().expect("pool lock");
                        loop {
                            if p.queue.is_empty() {
                                return;
                            }
                            let free = p.free;
                            if let Some(i) = p.queue.iter().position(|t| t.spec.cores(cores) <= free) {
                                let task = p.queue.remove(i).expect("index found");
                                let need = task.spec.cores(cores);
                                p.free -= need;
                                break (task, need);
                            }
                            p = wake.wait(p).expect("pool lock");
                        }
                    };
                    let result = execute_atomic(&task.spec, &task.dir, exe);
                    let done = Done { task, result };
                    {
                        let _one_at_a_time = report.lock().expect("report lock");
                        on_done(&done);
                    }
                    let mut p = pool.lock().expect("pool lock");
                    p.free += need;
                    p.done.push(done);
                    wake.notify_all();
                }
            });
        }
    });
    pool.into_inner().expect("pool lock").done
}

#[cfg(test)]
mod tests {
    use super::*;
    use skyisles_evolve::UavInit;

    #[test]
    fn a_methods_settings_are_the_default_with_the_profile_laid_over() {
        let dir = Path::new("/tmp/x");
        let islands = run_settings(&spec(Method::Islands), dir);
        let expect = RunSettings {
            islands: Some(spec(Method::Islands).islands),
            seed: Some(1),
            max_generations: 10,
            stagnation: spec(Method::Islands).stagnation,
            population: Some(spec(Method::Islands).population),
            out: Some(dir.to_path_buf()),
            scenario: ScenarioRef { preset: Some("seed".into()), file: None, set: spec(Method::Islands).set },
            ..RunSettings::default()
        };
        assert_eq!(islands, expect);
        let mut paper = spec(Method::Hybrid);
        paper.constraints = Some(ConstraintHandling::Paper);
        let hybrid = run_settings(&paper, dir);
        assert_eq!(
            (hybrid.split, hybrid.polish, hybrid.constraints),
            (Split::Genome, false, ConstraintHandling::Paper)
        );
        assert_eq!(hybrid.ipso.mutation, experiment_ipso().mutation);
        // What the child reads is what was meant.
        assert_eq!(RunSettings::default().with_toml(&hybrid.to_toml()).unwrap(), hybrid);
    }

    /// Runs that start no process are given a program that does not exist.
    fn unused() -> SelfCommand {
        SelfCommand { program: PathBuf::from("unused"), leading: Vec::new() }
    }

    fn spec(method: Method) -> RunSpec {
        RunSpec {
            method,
            preset: "seed".into(),
            set: vec!["power.p_wpt_w=\"30 dBW\"".into()],
            seed: 1,
            generations: 10,
            stagnation: 0,
            population: 8,
            constraints: Some(ConstraintHandling::Feasibility),
            islands: String::new(),
            init: None,
            revision: METHODS_REVISION,
        }
    }

    #[test]
    fn the_start_is_part_of_the_key_only_when_it_is_not_the_seeds() {
        let seed = spec(Method::Ga);
        let json = serde_json::to_string(&seed).unwrap();
        assert!(!json.contains("init"), "the seed's start leaves the spec as before: {json}");
        let mixed = RunSpec { init: Some(Start::Mixed), ..seed.clone() };
        assert_ne!(mixed.key(), seed.key());
        assert!(serde_json::to_string(&mixed).unwrap().contains(r#""init":"mixed""#));
        assert_eq!(serde_json::from_str::<RunSpec>(&json).unwrap(), seed, "a stored spec without it reads back");
    }

    #[test]
    fn a_mixed_start_reaches_a_single_island() {
        let dir = tempfile_dir();
        let spec = RunSpec { init: Some(Start::Mixed), population: 8, generations: 3, ..spec(Method::Ga) };
        let out = OutputDir::claim(&dir.join("ga"), Layout::Single, false).unwrap();
        let result = run_island(&spec, &out, "test".into()).unwrap();
        drop(out);
        std::fs::remove_dir_all(&dir).unwrap();
        let init: UavInit = serde_json::from_value(result.run_config["init"].clone()).unwrap();
        assert_eq!(init, UavInit::mixed());
    }

    #[test]
    fn work_counts_the_budget_and_the_slots() {
        let island = spec(Method::Ga);
        // 10 generations × 8 members × N = 40 slots.
        assert_eq!(island.work(), 10 * 8 * 40);
        let mut long = island.clone();
        long.set.push("time.flight_s=70".into());
        assert_eq!(long.work(), 10 * 8 * 140);
        let mut hybrid = spec(Method::Hybrid);
        hybrid.islands = "ga:2,ipso:1".into();
        assert_eq!(hybrid.work(), 3 * island.work());
        let tran = spec(Method::BcdTran).work();
        assert_eq!(tran, BCD_EXPECTED_ITERATIONS * BCD_ITERATION_EVALUATIONS * 40);
        assert_eq!(spec(Method::Bcd).work(), 2 * tran, "our BCD runs two starts");
    }

    #[test]
    fn a_spec_of_another_revision_is_run_again() {
        let dir = tempfile_dir();
        let s = spec(Method::Ga);
        execute(&s, &dir, &unused()).unwrap();
        assert!(is_finished(&dir, &s));
        // A spec.json written before the revision existed has none: 0.
        let mut old: serde_json::Value = serde_json::to_value(&s).unwrap();
        old.as_object_mut().unwrap().remove("revision");
        std::fs::write(dir.join("spec.json"), old.to_string()).unwrap();
        assert!(!is_finished(&dir, &s));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn keys_are_stable_and_change_with_the_spec() {
        let a = spec(Method::Ga);
        assert_eq!(a.key(), spec(Method::Ga).key());
        assert!(a.key().starts_with("ga-") && a.key().ends_with("-s1"));
        let mut b = a.clone();
        b.generations = 11;
        assert_ne!(a.key(), b.key());
        assert_eq!(fnv1a(b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(fnv1a(b"a"), 0xaf63_dc4c_8601_ec8c);
    }

    #[test]
    fn an_island_run_is_stored_and_recognized_as_finished() {
        let dir = tempfile_dir();
        let s = spec(Method::Pso);
        assert!(!is_finished(&dir, &s));
        let r = execute(&s, &dir, &unused()).unwrap();
        assert_eq!(r.method, "pso");
        assert_eq!(r.generations, 10);
        assert!(is_finished(&dir, &s));
        let mut other = s.clone();
        other.seed = 2;
        assert!(!is_finished(&dir, &other));
        for f in ["result.json", "solution.json", "history.csv", "spec.json"] {
            assert!(dir.join(f).exists(), "{f}");
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn the_pool_runs_every_task_once_and_reports_each() {
        let dir = tempfile_dir();
        let mut tasks = Vec::new();
        for seed in 0..4 {
            let mut s = spec(Method::Ga);
            s.seed = seed;
            s.generations = 2;
            tasks.push(Task { dir: dir.join(s.key()), work: s.work(), spec: s, label: String::new() });
        }
        let count = std::sync::atomic::AtomicUsize::new(0);
        let done = run_all(tasks, 2, &unused(), |d| {
            assert!(d.result.is_ok());
            count.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
        });
        assert_eq!(done.len(), 4);
        assert_eq!(count.into_inner(), 4);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_run_appears_whole_once_finished_and_is_never_run_twice() {
        let runs = tempfile_dir();
        let s = spec(Method::Ga);
        let dir = runs.join(s.key());
        // What an interrupted run of the older in-place layout left.
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("history.csv"), "half").unwrap();
        let first = execute_atomic(&s, &dir, &unused()).unwrap();
        assert!(is_finished(&dir, &s));
        assert!(std::fs::read_to_string(dir.join("history.csv")).unwrap().starts_with("island,"));
        let work: Vec<_> = std::fs::read_dir(runs.join(WORK)).unwrap().flatten().map(|e| e.file_name()).collect();
        assert!(work.is_empty(), "left in {WORK}: {work:?}");
        // Finished: the stored result (its wall time is the first run's to the bit).
        let again = execute_atomic(&s, &dir, &unused()).unwrap();
        assert_eq!(again.wall_time_s.to_bits(), first.wall_time_s.to_bits());
        // Two at once: one runs it, the other waits and takes its result.
        let mut t = s.clone();
        t.seed = 5;
        t.generations = 200;
        let dir = runs.join(t.key());
        let (a, b) = std::thread::scope(|scope| {
            let a = scope.spawn(|| execute_atomic(&t, &dir, &unused()).unwrap());
            let b = scope.spawn(|| execute_atomic(&t, &dir, &unused()).unwrap());
            (a.join().unwrap(), b.join().unwrap())
        });
        assert_eq!(a.wall_time_s.to_bits(), b.wall_time_s.to_bits(), "the run ran twice");
        assert_eq!(OutputDir::read_result(&dir).unwrap().wall_time_s.to_bits(), a.wall_time_s.to_bits());
        std::fs::remove_dir_all(&runs).unwrap();
    }

    #[test]
    fn a_run_still_written_by_an_orphaned_process_is_waited_for() {
        let runs = tempfile_dir();
        let s = spec(Method::Ga);
        let dir = runs.join(s.key());
        let partial = runs.join(WORK).join(s.key());
        std::fs::create_dir_all(&partial).unwrap();
        // What a `skyisles run` still writing there holds.
        let orphan = LockFile::acquire(&partial.join(skyisles_output::dir::LOCK)).unwrap();
        std::thread::scope(|scope| {
            let waiting = scope.spawn(|| execute_atomic(&s, &dir, &unused()).unwrap());
            std::thread::sleep(std::time::Duration::from_millis(100));
            assert!(!dir.exists() && !waiting.is_finished(), "ran beside the orphaned writer");
            drop(orphan);
            waiting.join().unwrap();
        });
        assert!(is_finished(&dir, &s));
        std::fs::remove_dir_all(&runs).unwrap();
    }

    #[test]
    fn a_failed_run_stays_in_the_work_folder_and_is_named() {
        let runs = tempfile_dir();
        let mut s = spec(Method::Ga);
        s.preset = "no-such-preset".into();
        let dir = runs.join(s.key());
        let e = format!("{:#}", execute_atomic(&s, &dir, &unused()).unwrap_err());
        let partial = runs.join(WORK).join(s.key());
        assert!(e.contains(&partial.display().to_string()), "{e}");
        assert!(!dir.exists());
        std::fs::remove_dir_all(&runs).unwrap();
    }

    fn tempfile_dir() -> PathBuf {
        let n = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().as_nanos();
        std::env::temp_dir().join(format!("skyisles-runner-{}-{n}", std::process::id()))
    }
}
