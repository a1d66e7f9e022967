//! A run's settings, checked: the typed pieces every runtime receives.

use std::path::PathBuf;
use std::time::Duration;

use serde::{Deserialize, Serialize};
use skyisles_bcd::BcdOptions;
use skyisles_evolve::{IslandConfig, Migration, Split, StopCriteria, UavInit};

/// Which method a run uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RunMethod {
    /// GA/IPSO/PSO/memetic islands in worker processes.
    #[default]
    Islands,
    /// The BCD baseline, in process (ours: joint δ step, LP re-scoring, two starts).
    Bcd,
    /// Tran et al.'s BCD as published ([`BcdOptions::tran`]), in process.
    BcdTran,
    /// A multi-start local optimizer: BCD's convex blocks from `starts` random starts
    /// drawn like the islands' initial members, in process, one thread per core.
    Multistart,
}

impl RunMethod {
    /// Every method, in the order help texts list them.
    pub const ALL: [RunMethod; 4] = [RunMethod::Islands, RunMethod::Bcd, RunMethod::BcdTran, RunMethod::Multistart];

    /// The name in settings, in `--algorithm` and in `result.json`.
    pub fn name(self) -> &'static str {
        match self {
            RunMethod::Islands => "islands",
            RunMethod::Bcd => "bcd",
            RunMethod::BcdTran => "bcd-tran",
            RunMethod::Multistart => "multistart",
        }
    }
}

impl std::fmt::Display for RunMethod {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for RunMethod {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        RunMethod::ALL.into_iter().find(|m| m.name() == s).ok_or_else(|| {
            let names: Vec<&str> = RunMethod::ALL.iter().map(|m| m.name()).collect();
            format!("{s:?}: expected {}", names.join(", "))
        })
    }
}

/// Where a run's islands evolve.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Runtime {
    /// One worker process per island, migrants over iceoryx2 shared memory, a
    /// coordinator supervising them (and other hosts' islands over zenoh).
    #[default]
    Processes,
    /// One thread per island in this process, migrants over channels: no shared
    /// memory, no output of the islands' own (history.csv holds the run's best).
    Threads,
}

/// Everything a run needs, checked ([`crate::RunSettings::check`]).
#[derive(Debug, Clone, Serialize)]
pub struct RunConfig {
    /// The method.
    pub method: RunMethod,
    /// Where the islands evolve.
    pub runtime: Runtime,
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
    /// The run id (a valid `skyisles_transport::RunId`).
    pub run_id: String,
    /// Whether the run id was given (otherwise it was generated), for messages.
    #[serde(skip)]
    pub run_id_given: bool,
    /// The output directory.
    pub out: PathBuf,
    /// Restart dead islands from their checkpoints.
    pub respawn: bool,
    /// Polish the islands' best with BCD before reporting it.
    pub polish: bool,
    /// Wait for workers started by hand instead of starting them.
    pub external_workers: bool,
    /// How long an island's worker may take to send its first report (from its start,
    /// or from the coordinator's with external workers) before the island is lost.
    pub join_timeout: Duration,
    /// Islands run by other hosts, and how to reach them.
    pub remote: Option<Remote>,
    /// BCD settings (for the convex methods and the memetic climb), validated.
    pub bcd: BcdOptions,
    /// Random starts of the multi-start.
    pub starts: usize,
    /// No progress display or logs below warnings (a front end's choice, not a setting).
    #[serde(skip)]
    pub quiet: bool,
    /// Print a JSON summary on stdout (a front end's choice, not a setting).
    #[serde(skip)]
    pub json: bool,
}

/// The share of a run's time limit the final polish keeps for itself: the islands stop
/// at the rest, the polish at the limit.
pub const POLISH_SHARE: f64 = 0.2;

impl RunConfig {
    /// The stop criteria of the islands: the run's, with the time limit shortened by
    /// the polish's share when the run polishes.
    pub fn islands_stop(&self) -> StopCriteria {
        StopCriteria { time_limit: self.islands_time_limit(), ..self.stop.clone() }
    }

    /// When a run that started at `started` must have its answer: the time limit's end,
    /// where the polish stops.
    pub fn deadline(&self, started: std::time::Instant) -> Option<std::time::Instant> {
        self.stop.time_limit.map(|limit| started + limit)
    }

    /// The islands' time limit (see [`RunConfig::islands_stop`]).
    pub fn islands_time_limit(&self) -> Option<Duration> {
        let share = if self.polish { 1.0 - POLISH_SHARE } else { 1.0 };
        self.stop.time_limit.map(|t| t.mul_f64(share))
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
