//! Launching a checked run: the one place every front end's run goes through after its
//! settings are checked. [`checked`] is every front end's one check of a run's settings
//! (with what only this host can check); [`launch`] claims the run's output folder (and,
//! for island runs, its run id) and runs it on its runtime.

use std::sync::Arc;

use skyisles_evolve::Watch;
use skyisles_model::Model;
use skyisles_output::dir::Layout;
use skyisles_output::lock::LockFile;
use skyisles_output::records::HistoryRow;
use skyisles_output::{OutputDir, OutputError};
use skyisles_transport::RunId;

use crate::config::{RunConfig, RunMethod, Runtime};
use crate::display::Display;
use crate::input::input_error;
use crate::outputs::{self, Summary};
use crate::settings::{RunSettings, SettingsError};
use crate::{bcd, remote, supervise};

/// The islands as threads of this process ([`crate::embed::optimize`]), stopped by a
/// signal as a worker-process run is, written into `out`: history.csv holds the run's
/// best at each of its generations (no island of its own), then the polish's rows.
fn threads(config: &RunConfig, model: &Model, source: String, out: &OutputDir) -> anyhow::Result<Summary> {
    let watch = Arc::new(Watch::default());
    let stop = Arc::clone(&watch);
    crate::process::on_interrupt_do(move || stop.interrupt(), "stopping the islands")?;
    let finished = crate::embed::optimize(model, config, source, &watch)?;
    let islands = finished.history.len() - finished.polish_rows.len();
    let row = |p: &crate::embed::ProgressPoint| HistoryRow {
        island: None,
        algorithm: "islands".to_string(),
        generation: p.generation,
        time_s: p.time_s,
        best_mbit: p.best_mbit,
        best_feasible: p.feasible,
        mean_fitness: f64::NAN,
        feasible_fraction: f64::NAN,
        evaluations: p.evaluations,
    };
    let rows = finished.history[..islands].iter().map(row).chain(finished.polish_rows.iter().cloned()).collect();
    let failure = outputs::write(out, &finished.result, Ok(rows), None);
    Ok(Summary { result: finished.result, out: config.out.clone(), lost: Vec::new(), all_lost: false, failure })
}

/// A settings error as an input error (exit code 2), in its own words.
pub fn settings_error(e: SettingsError) -> anyhow::Error {
    input_error(e.to_string())
}

/// Runs `config` on `model` (its scenario read from `source`): islands as worker
/// processes or as threads, or BCD and the multi-start in process. The output folder is claimed first
/// (`force`: take over a folder no skyisles run wrote), and an island run's id for as
/// long as the run lives.
pub fn launch(
    config: &RunConfig,
    model: &Model,
    source: String,
    display: Display,
    force: bool,
) -> anyhow::Result<Summary> {
    if config.method == RunMethod::Islands && config.runtime == Runtime::Threads {
        // The in-process islands say what the diagnosis proves themselves (as Python's).
        let out = claim_out(config, Layout::Single, force)?;
        return threads(config, model, source, &out);
    }
    warn_if_impossible(model);
    match config.method {
        RunMethod::Islands => {
            let _run_id = claim_run_id(&config.run_id, config.run_id_given)?;
            let mut out = claim_out(config, Layout::Islands, force)?;
            supervise::run(config, model, source, display, &mut out)
        }
        RunMethod::Bcd | RunMethod::BcdTran | RunMethod::Multistart => {
            let out = claim_out(config, Layout::Single, force)?;
            bcd::run(config, model, source, &out)
        }
    }
}

/// `settings` checked for a scenario of `genome_len` genes, with what only this host
/// can check (the zenoh endpoints of islands on other hosts): every front end's one
/// check.
pub fn checked(settings: &RunSettings, genome_len: usize) -> anyhow::Result<RunConfig> {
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
pub fn warn_if_impossible(model: &skyisles_model::Model) {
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
