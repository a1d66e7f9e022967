//! A skyisles run as data.
//!
//! [`RunSettings`] is what a run is asked to do, as every front end states it: the
//! `skyisles run` flags lay over it, a run config file (`--config FILE`, TOML) is the
//! same type, Python's keyword arguments become it, an experiment's method is a patch
//! of it. Its `Default` is what `skyisles run` does with no flags, stated once.
//! [`RunSettings::check`] checks it, once, into a [`RunConfig`] of typed pieces; a bad
//! setting is a [`SettingsError`] naming its key in the same words from every front end.

mod config;
mod islands;
mod settings;

pub use config::{Remote, RunConfig, RunMethod};
pub use islands::{default_island_spec, island_spec_for, parse_islands};
pub use settings::{DEFAULT_STARTS, MAX_STARTS, MemeticSection, RunSettings, ScenarioRef, SettingsError};
