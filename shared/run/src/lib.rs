//! A skyisles run: its settings as data, checked once, and the runtimes that run it.
//! The `skyisles` command, the Python package and the experiment runner all call it.
//!
//! [`RunSettings`] is what a run is asked to do, as every front end states it: the
//! `skyisles run` flags lay over it, a run config file (`--config FILE`, TOML) is the
//! same type, Python's keyword arguments become it, an experiment's method is a patch
//! of it. Its `Default` is what `skyisles run` does with no flags, stated once.
//! [`RunSettings::check`] checks it, once, into a [`RunConfig`] of typed pieces; a bad
//! setting is a [`SettingsError`] naming its key in the same words from every front end.
//!
//! [`launch`] runs a checked run and writes its output folder:
//! - islands as worker processes: the coordinator (`supervise.rs`: starts one
//!   `skyisles worker` per island, keeps the global best, applies the global
//!   stop criteria, handles dead workers and signals on a tokio event loop), with
//!   [`remote`] islands on other hosts over zenoh (feature `hosts`) and the live
//!   [`display`];
//! - [`bcd`]: BCD, Tran's BCD and the multi-start, in process;
//! - [`embed`]: the islands as threads of this process (Python's `optimize`);
//! - [`polish`]: the final polish every island runtime applies to its best;
//! - the result writer (result.json, solution.json, history.csv, migrations.csv) shared
//!   by all of them;
//! - [`process`]: how this program starts itself and its children, and its signals;
//! - [`input`]: input errors (exit code 2), bounded file reads, the scenario of a
//!   run's settings.
//!
//! Without an output folder, results go to `runs/<run id>`, the run id being the UTC
//! start time and the process id (`20261213-123501-4242`). Before any work the run
//! claims its output folder (a lock for the run's life; a path that is not a folder, or
//! a non-empty folder no skyisles run wrote, is refused unless forced) and, for island
//! runs, its run id (a lock per id, so a live run's shared memory is never taken over):
//! see [`skyisles_output::dir`].

pub mod bcd;
mod config;
pub mod console;
pub mod display;
pub mod embed;
pub mod input;
mod islands;
pub mod launch;
mod outputs;
pub mod polish;
pub mod process;
pub mod remote;
mod settings;
mod supervise;

pub use config::{Remote, RunConfig, RunMethod, Runtime};
pub use input::InputError;
pub use islands::{default_island_spec, island_spec_for, parse_islands};
pub use launch::{checked, launch};
pub use outputs::Summary;
pub use settings::{DEFAULT_STARTS, MAX_STARTS, MemeticSection, RunSettings, ScenarioRef, SettingsError};
