//! The worker plan: everything a worker needs to run its island, written once by the
//! coordinator (`<out>/islands/plan.json`) and read by every worker, whether the
//! coordinator started it or a person did (`skyisles-worker --plan FILE --island I`).
//!
//! The scenario travels as TOML text (its power fields accept units, which only a
//! self-describing format carries; TOML floats round-trip exactly), the rest as JSON.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use skyisles_bcd::BcdOptions;
use skyisles_evolve::{IslandConfig, MAX_GENERATIONS, Split, UavInit, UavProblem, check_population_genes};
use skyisles_model::{Model, Scenario};
use skyisles_transport::{MAX_ISLANDS, RunId, Sizing, TransportError};
use thiserror::Error;

use crate::climb::BcdClimb;

/// Why a plan cannot be used.
#[derive(Debug, Error)]
pub enum PlanError {
    /// The file cannot be read or written.
    #[error("{path}: {reason}")]
    Io {
        /// The plan file.
        path: PathBuf,
        /// What failed.
        reason: String,
    },
    /// The file's content is not a valid plan.
    #[error("{path}: not a valid worker plan: {reason}")]
    Invalid {
        /// The plan file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
}

/// How the islands exchange migrants (the evolve crate's settings, shared with the
/// coordinator's checked configuration and the in-process archipelago).
pub use skyisles_evolve::Migration;

/// One run's plan, the same for every island.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorkerPlan {
    /// The run id (names the run's shared-memory space).
    pub run_id: String,
    /// The run's secret: the run's shared-memory names and message tags derive from it
    /// (this file is private to its user).
    pub secret: skyisles_transport::RunSecret,
    /// The scenario, as TOML.
    pub scenario_toml: String,
    /// Heuristic initialization of the UAV problem.
    pub init: UavInit,
    /// How the islands choose the time splits.
    #[serde(default)]
    pub split: Split,
    /// Every island's configuration; island `i` runs `islands[i]`.
    pub islands: Vec<IslandConfig>,
    /// The run seed; island `i` draws from the stream (seed, i).
    pub seed: u64,
    /// How migrants are exchanged.
    pub migration: Migration,
    /// Islands stop stepping at this generation.
    pub max_generations: u64,
    /// BCD's options, for the memetic islands' local search.
    #[serde(default)]
    pub bcd: BcdOptions,
    /// The run's start as seconds since the Unix epoch (migration times count from it).
    pub started_unix_s: f64,
    /// Directory of the islands' files (checkpoints, history, migrations, logs).
    pub dir: PathBuf,
}

impl WorkerPlan {
    /// The plan file's name inside [`WorkerPlan::dir`].
    pub const FILE: &'static str = "plan.json";

    /// Number of islands.
    pub fn island_count(&self) -> u32 {
        self.islands.len() as u32
    }

    /// The scenario.
    pub fn scenario(&self) -> Result<Scenario, String> {
        Scenario::from_toml_str(&self.scenario_toml).map_err(|e| format!("scenario: {e}"))
    }

    /// The scenario as the plan carries it.
    pub fn scenario_to_toml(scenario: &Scenario) -> Result<String, String> {
        toml::to_string(scenario).map_err(|e| e.to_string())
    }

    /// The optimization problem every island of the run solves.
    pub fn problem(&self) -> Result<UavProblem, String> {
        let model = Model::new(&self.scenario()?).map_err(|e| format!("scenario: {e}"))?;
        if let Some(bad) = model.kernel_fallback() {
            tracing::warn!(
                "the {bad} build of the evaluation kernel disagreed with the portable one; running {}",
                model.simd()
            );
        }
        let problem = UavProblem::from_model(model, self.init).with_split(self.split);
        Ok(BcdClimb::attach(problem, self.bcd))
    }

    /// Islands `island` sends to.
    pub fn targets(&self, island: u32) -> Vec<u32> {
        self.migration.topology.targets(island as usize, self.islands.len()).into_iter().map(|i| i as u32).collect()
    }

    /// Islands that send to `island`.
    pub fn sources(&self, island: u32) -> Vec<u32> {
        self.migration.topology.sources(island as usize, self.islands.len()).into_iter().map(|i| i as u32).collect()
    }

    /// Directory of island `island`'s files.
    pub fn island_dir(&self, island: u32) -> PathBuf {
        self.dir.join(format!("island-{island}"))
    }

    /// Island `island`'s last checkpoint (bincode).
    pub fn checkpoint_path(&self, island: u32) -> PathBuf {
        self.island_dir(island).join("checkpoint.bin")
    }

    /// Where island `island`'s checkpoint is written before it replaces the last one:
    /// it exists while a checkpoint is being written (the coordinator's stop wait
    /// allows for that).
    pub fn checkpoint_tmp_path(&self, island: u32) -> PathBuf {
        crate::checkpoint::temporary(&self.checkpoint_path(island))
    }

    /// The lock the one worker of island `island` holds while it runs.
    pub fn worker_lock_path(&self, island: u32) -> PathBuf {
        self.island_dir(island).join(".worker.lock")
    }

    /// Where a refused second worker of island `island` leaves its line (one each), which
    /// the coordinator counts.
    pub fn refused_workers_path(&self, island: u32) -> PathBuf {
        self.island_dir(island).join("refused-workers")
    }

    /// How many second workers of island `island` were refused.
    pub fn refused_workers(&self, island: u32) -> u64 {
        std::fs::read_to_string(self.refused_workers_path(island)).map_or(0, |t| t.lines().count() as u64)
    }

    /// The run's transport space, as every process of the run builds it.
    pub fn space(&self) -> Result<skyisles_transport::RunSpace, skyisles_transport::TransportError> {
        let sizing = skyisles_transport::Sizing::new(self.island_count(), self.migration.migrants)?;
        let mut space =
            skyisles_transport::RunSpace::new(skyisles_transport::RunId::new(&self.run_id)?, &self.secret, sizing)?;
        // Every process of the run holds the same plan: its digest is part of the tag.
        // The folder is left out: each host of a run keeps the files in its own.
        use sha2::Digest;
        let portable = Self { dir: PathBuf::new(), ..self.clone() };
        space.bind(&sha2::Sha256::digest(serde_json::to_vec(&portable).unwrap_or_default()));
        Ok(space)
    }

    /// Island `island`'s per-generation history.
    pub fn history_path(&self, island: u32) -> PathBuf {
        self.island_dir(island).join("history.csv")
    }

    /// The migrant batches island `island` received.
    pub fn migrations_path(&self, island: u32) -> PathBuf {
        self.island_dir(island).join("migrations.csv")
    }

    /// The log (stderr) of island `island`'s worker processes.
    pub fn log_path(&self, island: u32) -> PathBuf {
        self.island_dir(island).join("worker.log")
    }

    /// Writes the plan to `dir/plan.json` (atomically) and creates the island directories.
    pub fn write(&self) -> Result<PathBuf, PlanError> {
        let path = self.dir.join(Self::FILE);
        let io = |e: std::io::Error| PlanError::Io { path: path.clone(), reason: e.to_string() };
        // The plan holds the run's secret: the folder and the file are the user's alone
        // (the folder first, so the file is never readable by others on the way). A
        // link or another user's folder in their place is refused, never followed.
        use skyisles_output::safety::private_dir;
        private_dir(&self.dir).map_err(io)?;
        for island in 0..self.island_count() {
            private_dir(&self.island_dir(island)).map_err(io)?;
        }
        use std::os::unix::fs::PermissionsExt;
        skyisles_output::write_json(&path, self)
            .map_err(|e| PlanError::Io { path: path.clone(), reason: e.to_string() })?;
        std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o600)).map_err(io)?;
        Ok(path)
    }

    /// Every file the run's workers and their coordinator write under
    /// [`WorkerPlan::dir`]: the plan, and per island its checkpoint, history,
    /// migrations and log.
    pub fn files(&self) -> Vec<PathBuf> {
        let mut files = vec![self.dir.join(Self::FILE)];
        for island in 0..self.island_count() {
            files.extend([
                self.checkpoint_path(island),
                self.checkpoint_tmp_path(island),
                self.worker_lock_path(island),
                self.refused_workers_path(island),
                self.history_path(island),
                self.migrations_path(island),
                self.log_path(island),
            ]);
        }
        files
    }

    /// Reads and checks a plan file.
    pub fn read(path: &Path) -> Result<Self, PlanError> {
        let text = skyisles_output::safety::read_bounded(path, skyisles_output::safety::MAX_INPUT_FILE)
            .map_err(|reason| PlanError::Io { path: path.to_path_buf(), reason })?;
        let invalid = |reason: String| PlanError::Invalid { path: path.to_path_buf(), reason };
        let plan: Self = serde_json::from_str(&text).map_err(|e| invalid(e.to_string()))?;
        plan.check().map_err(invalid)?;
        Ok(plan)
    }

    /// Checks every size of the plan against its scenario and the run's limits, before
    /// anything is allocated from them: the island count and migrants per batch against
    /// the shared-memory [`Sizing`], each island's configuration and population ×
    /// genome length ([`skyisles_evolve::limits`]), the migration settings and the
    /// generation budget. The error names the field.
    pub fn check(&self) -> Result<(), String> {
        RunId::new(&self.run_id).map_err(|e| format!("run_id: {e}"))?;
        let islands = self.islands.len();
        if islands == 0 {
            return Err("islands: no islands".into());
        }
        if islands > MAX_ISLANDS as usize {
            return Err(format!("islands: {islands} islands; a run has at most {MAX_ISLANDS}"));
        }
        let genome_len = Model::new(&self.scenario()?).map_err(|e| format!("scenario: {e}"))?.genome_len();
        for (i, island) in self.islands.iter().enumerate() {
            let population_field = format!("{}.population", island.algorithm.name());
            island
                .algorithm
                .validate()
                .and_then(|()| check_population_genes(&population_field, island.algorithm.population(), genome_len))
                .map_err(|e| format!("islands[{i}].{}: {}", e.field, e.reason))?;
        }
        let m = &self.migration;
        if !(1..=MAX_GENERATIONS).contains(&m.interval) {
            return Err(format!("migration.interval: {} is not in 1..={MAX_GENERATIONS}", m.interval));
        }
        let smallest = self.islands.iter().map(|c| c.algorithm.population()).min().unwrap_or(0);
        if m.migrants as usize > smallest {
            return Err(format!("migration.migrants: {} is more than the smallest population, {smallest}", m.migrants));
        }
        Sizing::new(islands as u32, m.migrants).map_err(|e| match e {
            TransportError::InvalidSizing { field: "migrants_per_batch", reason } => {
                format!("migration.migrants: {reason}")
            }
            TransportError::InvalidSizing { field, reason } => format!("{field}: {reason}"),
            other => other.to_string(),
        })?;
        m.topology.validate(islands).map_err(|e| format!("migration.topology: {e}"))?;
        if !(1..=MAX_GENERATIONS).contains(&self.max_generations) {
            return Err(format!("max_generations: {} is not in 1..={MAX_GENERATIONS}", self.max_generations));
        }
        if !(self.started_unix_s.is_finite() && self.started_unix_s >= 0.0) {
            return Err(format!("started_unix_s: {} is not a time since the Unix epoch", self.started_unix_s));
        }
        Ok(())
    }
}
