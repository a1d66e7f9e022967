//! `skyisles._skyisles`: the native half of the Python package. It holds no formula and
//! no check of its own: scenarios are built by `skyisles-model`'s builder, settings are
//! checked by `skyisles run`'s own code (`skyisles_run::embed`), and results are the
//! `result.json` the command writes, handed over as JSON. The Python half
//! (`skyisles/__init__.py`) turns keyword arguments into a settings patch (JSON) and the
//! results into numpy arrays.

use std::sync::Arc;
use std::sync::mpsc;
use std::time::Duration;

use pyo3::exceptions::{PyKeyboardInterrupt, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use skyisles_evolve::{Glimpse, Watch};
use skyisles_model::{Model, Scenario as ModelScenario, ScenarioBuilder, ScenarioErrors, Solution};
use skyisles_run::embed::{self, Finished, InputError, ProgressPoint, RunMethod, Runtime};

mod problem;
mod process;
mod udp;

/// How often a running optimization looks at signals and calls the callback.
pub(crate) const POLL: Duration = Duration::from_millis(50);

/// A scenario's problems as one `ValueError`, each line `key: reason`.
fn scenario_error(source: &str, errors: &ScenarioErrors) -> PyErr {
    let lines: Vec<String> = errors.0.iter().map(|e| format!("{source}: {}: {}", e.key, e.reason)).collect();
    PyValueError::new_err(format!("invalid scenario: {}", lines.join("; ")))
}

/// Input errors (the command's exit code 2) are `ValueError`s, others `RuntimeError`s;
/// the message is the command's.
pub(crate) fn run_error(e: anyhow::Error) -> PyErr {
    let message = format!("{e:#}");
    if e.downcast_ref::<InputError>().is_some() {
        PyValueError::new_err(message)
    } else {
        PyRuntimeError::new_err(message)
    }
}

/// A validated scenario (docs/model.md §6) and where it came from.
#[pyclass(frozen, module = "skyisles._skyisles", name = "Scenario")]
#[derive(Clone)]
struct PyScenario {
    scenario: ModelScenario,
    source: String,
}

#[pymethods]
impl PyScenario {
    /// A built-in preset: `seed` or `zeng-physical`.
    #[staticmethod]
    fn preset(name: &str) -> PyResult<Self> {
        let scenario = ModelScenario::preset(name).map_err(|e| scenario_error("preset", &e))?;
        Ok(Self { scenario, source: format!("preset {name}") })
    }

    /// A scenario from TOML text; keys it does not name keep the `seed` preset's values.
    /// `source` names the text in messages and results.
    #[staticmethod]
    fn from_toml_text(text: &str, source: &str) -> PyResult<Self> {
        let scenario = ModelScenario::from_toml_str(text).map_err(|e| scenario_error(source, &e))?;
        Ok(Self { scenario, source: source.to_string() })
    }

    /// A scenario file, read as the command reads one (bounded; the message names it).
    #[staticmethod]
    fn from_toml_file(path: std::path::PathBuf) -> PyResult<Self> {
        let text = skyisles_run::embed::read_input(&path).map_err(run_error)?;
        Self::from_toml_text(&text, &path.display().to_string())
    }

    /// This scenario with `KEY=VALUE` overrides (the CLI's `--set`), all checked at once.
    fn with_sets(&self, assignments: Vec<String>) -> PyResult<Self> {
        let mut builder = ScenarioBuilder::new(self.scenario.clone());
        let mut problems = Vec::new();
        for assignment in &assignments {
            if let Err(e) = builder.set(assignment) {
                problems.extend(e.0);
            }
        }
        let scenario = match builder.build() {
            Ok(scenario) if problems.is_empty() => scenario,
            Ok(_) => return Err(scenario_error("with_", &ScenarioErrors(problems))),
            Err(e) => {
                problems.extend(e.0);
                return Err(scenario_error("with_", &ScenarioErrors(problems)));
            }
        };
        let source = if self.source.ends_with(" with --set") {
            self.source.clone()
        } else {
            format!("{} with --set", self.source)
        };
        Ok(Self { scenario, source })
    }

    /// Every key and value, as JSON text.
    fn to_json(&self) -> PyResult<String> {
        serde_json::to_string(&self.scenario).map_err(|e| PyRuntimeError::new_err(e.to_string()))
    }

    /// The scenario as a commented TOML file (what `skyisles scenario show` prints).
    fn to_toml(&self) -> String {
        self.scenario.to_commented_toml()
    }

    /// The impossibilities the diagnosis proves (empty when none is found).
    fn check(&self) -> PyResult<Vec<String>> {
        Ok(self.model()?.diagnose().iter().map(|i| i.to_string()).collect())
    }

    /// Where the scenario came from.
    #[getter]
    fn source(&self) -> String {
        self.source.clone()
    }

    /// Slots N.
    #[getter]
    fn slots(&self) -> usize {
        self.scenario.slots()
    }

    fn __eq__(&self, other: &Self) -> bool {
        self.scenario == other.scenario
    }

    fn __repr__(&self) -> String {
        format!("Scenario({}, N = {})", self.source, self.scenario.slots())
    }
}

impl PyScenario {
    fn model(&self) -> PyResult<Model> {
        Model::new(&self.scenario).map_err(|e| scenario_error(&self.source, &e))
    }
}

/// The exact evaluation of a plan: the report's JSON (`skyisles evaluate`'s).
#[pyfunction]
fn evaluate(scenario: &PyScenario, waypoints: Vec<[f64; 2]>, delta: Vec<f64>) -> PyResult<String> {
    let model = scenario.model()?;
    let solution = Solution { waypoints, delta };
    model.check_solution(&solution).map_err(|e| PyValueError::new_err(e.to_string()))?;
    serde_json::to_string(&model.evaluate(&solution)).map_err(|e| PyRuntimeError::new_err(e.to_string()))
}

/// What a run hands back: the result's JSON and the progress rows
/// (generation, best Mbit, feasible, evaluations, seconds since the start).
pub(crate) type Handed = (String, Vec<(u64, f64, bool, u64, f64)>);

fn hand_over(finished: Finished) -> PyResult<Handed> {
    let json = serde_json::to_string(&finished.result).map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    let rows =
        finished.history.iter().map(|p| (p.generation, p.best_mbit, p.feasible, p.evaluations, p.time_s)).collect();
    Ok((json, rows))
}

/// Runs `job` on its own thread while this one looks at Python's signals (every
/// [`POLL`] at least) and calls `callback(*progress(glimpse))` for every state of the
/// run's trace, in order, as it comes (one per new generation of the run). Ctrl-C (also while the callback runs) and a callback that returns True
/// interrupt the run through `watch`: the job then returns its best so far. A callback
/// that raises interrupts it too, and its exception is raised once the job has ended.
pub(crate) fn watched<T: Send + 'static>(
    py: Python<'_>,
    watch: &Arc<Watch>,
    callback: Option<Py<PyAny>>,
    progress: impl Fn(&Glimpse) -> (u64, f64, bool, u64),
    job: impl FnOnce() -> T + Send + 'static,
) -> PyResult<T> {
    let (tx, rx) = mpsc::channel();
    let closing = Arc::clone(watch);
    let worker = std::thread::Builder::new()
        .name("skyisles-optimize".into())
        .spawn(move || {
            let _ = tx.send(job());
            closing.close();
        })
        .map_err(|e| PyRuntimeError::new_err(format!("cannot start the run's thread: {e}")))?;
    let mut raised: Option<PyErr> = None;
    let done = loop {
        let news = py.detach(|| watch.wait_new(POLL));
        let ended = match rx.try_recv() {
            Ok(done) => Some(Ok(done)),
            Err(mpsc::TryRecvError::Disconnected) => {
                Some(Err(PyRuntimeError::new_err("the run's thread ended without a result")))
            }
            Err(mpsc::TryRecvError::Empty) => None,
        };
        let mut stop = |e: Option<PyErr>| {
            watch.interrupt();
            // Ctrl-C is Ctrl-C wherever it was raised.
            if let Some(e) = e.filter(|e| !e.is_instance_of::<PyKeyboardInterrupt>(py)) {
                raised = Some(e);
            }
        };
        if !watch.interrupted() {
            if let Err(e) = py.check_signals() {
                stop(Some(e));
            }
        }
        if let Some(callback) = &callback {
            // The states that came before the end, too; none after a stop.
            for glimpse in news.iter().filter(|g| g.best.is_some()) {
                if watch.interrupted() {
                    break;
                }
                match callback.call1(py, progress(glimpse)).and_then(|answer| answer.bind(py).is_truthy()) {
                    Ok(true) => stop(None),
                    Ok(false) => {}
                    Err(e) => stop(Some(e)),
                }
            }
        }
        if let Some(done) = ended {
            break done;
        }
    };
    let _ = worker.join();
    match raised {
        Some(e) => Err(e),
        None => done,
    }
}

/// The islands of a run's settings in this process (threads), without the GIL, as
/// [`watched`] runs them; the callback gets (generation, best Mbit, feasible,
/// evaluations).
#[pyfunction]
#[pyo3(signature = (scenario, settings, config=None, callback=None))]
fn optimize(
    py: Python<'_>,
    scenario: &PyScenario,
    settings: &str,
    config: Option<std::path::PathBuf>,
    callback: Option<Py<PyAny>>,
) -> PyResult<Handed> {
    let model = scenario.model()?;
    let settings = embed::settings(config.as_deref(), settings).map_err(run_error)?;
    let config = embed::run_config(&settings, model.genome_len()).map_err(run_error)?;
    if config.method != RunMethod::Islands {
        return Err(PyValueError::new_err(format!(
            "method = {}: use skyisles.bcd() or skyisles.multistart()",
            config.method
        )));
    }
    if config.runtime != Runtime::Threads {
        return Err(PyValueError::new_err(
            "runtime = \"processes\": optimize() runs the islands as threads; skyisles.run() runs them as worker processes",
        ));
    }
    let watch = Arc::new(Watch::default());
    let source = scenario.source.clone();
    let job = {
        let watch = Arc::clone(&watch);
        move || embed::optimize(&model, &config, source, &watch)
    };
    let progress = |g: &Glimpse| {
        let p = ProgressPoint::of(g);
        (p.generation, p.best_mbit, p.feasible, p.evaluations)
    };
    let finished = watched(py, &watch, callback, progress, job)?;
    hand_over(finished.map_err(run_error)?)
}

/// BCD or the multi-start as `skyisles run` with `method` = bcd, bcd-tran or
/// multistart runs them, without the GIL.
#[pyfunction]
#[pyo3(signature = (scenario, settings, config=None))]
fn bcd(py: Python<'_>, scenario: &PyScenario, settings: &str, config: Option<std::path::PathBuf>) -> PyResult<Handed> {
    let model = scenario.model()?;
    let settings = embed::settings(config.as_deref(), settings).map_err(run_error)?;
    let config = embed::run_config(&settings, model.genome_len()).map_err(run_error)?;
    let source = scenario.source.clone();
    let finished = py.detach(|| embed::bcd(&model, &config, source)).map_err(run_error)?;
    hand_over(finished)
}

/// Python's settings (a settings file, then the keyword arguments as a JSON object)
/// as a whole run settings file: what `skyisles run --config` reads.
#[pyfunction]
#[pyo3(signature = (settings, config=None))]
fn settings_toml(settings: &str, config: Option<std::path::PathBuf>) -> PyResult<String> {
    Ok(embed::settings(config.as_deref(), settings).map_err(run_error)?.to_toml())
}

/// The `skyisles` command in this process (`python -m skyisles ARGS`): it starts its
/// workers and an experiment's runs as `launcher… SUBCOMMAND …`. Returns the command's
/// exit code.
#[pyfunction]
fn main(py: Python<'_>, args: Vec<String>, launcher: Vec<String>) -> PyResult<u8> {
    let Some((program, leading)) = launcher.split_first() else {
        return Err(PyValueError::new_err("launcher: the program is missing"));
    };
    skyisles_run::process::set(program.into(), leading.iter().map(Into::into).collect());
    let argv: Vec<std::ffi::OsString> = std::iter::once("skyisles".to_string()).chain(args).map(Into::into).collect();
    let code = py.detach(|| skyisles::main_with(argv));
    // `ExitCode` shows its number only by comparison.
    Ok((0..=u8::MAX).find(|&n| std::process::ExitCode::from(n) == code).unwrap_or(1))
}

/// The native module.
#[pymodule]
mod _skyisles {
    #[pymodule_export]
    use super::{
        PyScenario, bcd, evaluate, main, optimize, problem::ModelProblem, process::Process, settings_toml,
        udp::optimize_problem,
    };

    #[pymodule_init]
    fn init(m: &pyo3::Bound<'_, pyo3::types::PyModule>) -> pyo3::PyResult<()> {
        use pyo3::types::PyModuleMethods;
        m.add("__version__", env!("CARGO_PKG_VERSION"))
    }
}
