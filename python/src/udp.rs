//! A user-defined problem (pygmo's UDP convention) on the same islands: a Python object
//! with `fitness(x)` and `get_bounds()`, and optionally `get_nec()`/`get_nic()` (the
//! fitness vector is then `[f, ec…, ic…]`, equality constraints `ec = 0`, inequality
//! constraints `ic ≤ 0`) and `c_tol` (the constraints' tolerance, 0 by default: one
//! number for all, or one per constraint as pygmo's). The islands evolve genomes in
//! `[0, 1]^d`; each call maps them onto the bounds and takes the GIL only around
//! `fitness`. What the islands cannot do is refused by name: integer variables
//! (`get_nix() > 0`) and several objectives (`get_nobj() > 1`). A NaN anywhere in the
//! fitness vector makes the point infeasible (infinite violation), never feasible.
//! A problem with pygmo's `batch_fitness(dvs)` (and no `has_batch_fitness()` saying
//! False) gets each generation's new points in one call: one flat array of n·d numbers
//! in, n fitness vectors out (flat, or one row each).
//!
//! Unless the settings say `polish = false`, the islands' best is then polished as a
//! model run's is: SLSQP with forward differences (`skyisles_bcd::slsqp`) on the
//! problem as given, each equality constraint as the pair `ec ≤ tol`, `−ec ≤ tol`; the
//! polished point replaces the islands' best only when it is better by the islands' own
//! ranking (feasible first). Equality constraints are what the islands alone solve
//! worst (their random moves leave the constraint's surface); the polish walks along it.

use std::sync::{Arc, Mutex};

use pyo3::exceptions::{PyKeyboardInterrupt, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use skyisles_evolve::{
    ArchipelagoConfig, ConstraintHandling, Evaluation, Glimpse, Problem, StopReason, Watch, evolve_watched,
};
use skyisles_run::embed::{self, RunMethod};

use crate::{run_error, watched};

/// The Python problem and what its calls need.
struct PyProblem {
    udp: Py<PyAny>,
    lower: Vec<f64>,
    width: Vec<f64>,
    equalities: usize,
    inequalities: usize,
    /// Each constraint's tolerance (equalities first).
    tolerance: Vec<f64>,
    /// The problem evaluates many points in one call (pygmo's `batch_fitness`).
    batch: bool,
    /// numpy.asarray, so `fitness` gets an array as pygmo's UDPs do.
    asarray: Py<PyAny>,
    /// The first exception `fitness` raised (the run is interrupted then).
    failure: Mutex<Option<PyErr>>,
    watch: Arc<Watch>,
}

fn count(udp: &Bound<'_, PyAny>, method: &str) -> PyResult<usize> {
    if !udp.hasattr(method)? {
        return Ok(0);
    }
    udp.call_method0(method)?
        .extract::<usize>()
        .map_err(|_| PyValueError::new_err(format!("{method}(): must return a count")))
}

impl PyProblem {
    fn new(py: Python<'_>, udp: Py<PyAny>, watch: Arc<Watch>) -> PyResult<Self> {
        let bound = udp.bind(py);
        if !bound.hasattr("fitness")? {
            return Err(PyValueError::new_err("problem: a user-defined problem needs a fitness(x) method"));
        }
        let bounds = if bound.hasattr("get_bounds")? {
            bound.call_method0("get_bounds")?
        } else if bound.hasattr("bounds")? {
            let b = bound.getattr("bounds")?;
            if b.is_callable() { b.call0()? } else { b }
        } else {
            return Err(PyValueError::new_err("problem: a user-defined problem needs get_bounds() (or bounds)"));
        };
        let (lower, upper): (Vec<f64>, Vec<f64>) = bounds
            .extract()
            .map_err(|_| PyValueError::new_err("get_bounds(): must return (lower, upper), two sequences of numbers"))?;
        if lower.is_empty() || lower.len() != upper.len() {
            return Err(PyValueError::new_err(format!(
                "get_bounds(): lower has {} entries, upper {}; they must be as many, at least one",
                lower.len(),
                upper.len()
            )));
        }
        if let Some(i) =
            (0..lower.len()).find(|&i| !(lower[i].is_finite() && upper[i].is_finite() && lower[i] <= upper[i]))
        {
            return Err(PyValueError::new_err(format!(
                "get_bounds(): bound {i} is [{}, {}]; bounds must be finite with lower ≤ upper",
                lower[i], upper[i]
            )));
        }
        for (method, most) in [("get_nix", 0), ("get_nobj", 1)] {
            let n = count(bound, method)?;
            if n > most {
                let what = if most == 0 { "integer variables are" } else { "several objectives are" };
                return Err(PyValueError::new_err(format!(
                    "{method}() = {n}: {what} not supported by the islands (pygmo's own algorithms handle them)"
                )));
            }
        }
        let (equalities, inequalities) = (count(bound, "get_nec")?, count(bound, "get_nic")?);
        let constraints = equalities + inequalities;
        let tolerance = if bound.hasattr("c_tol")? {
            let c_tol = bound.getattr("c_tol")?;
            let tolerance: Vec<f64> = match c_tol.extract::<f64>() {
                Ok(t) => vec![t; constraints],
                Err(_) => c_tol.extract().map_err(|_| {
                    PyValueError::new_err("c_tol: must be a number or a sequence of numbers, one per constraint")
                })?,
            };
            if tolerance.len() != constraints {
                return Err(PyValueError::new_err(format!(
                    "c_tol: {} values for {constraints} constraints ({equalities} equality, {inequalities} inequality)",
                    tolerance.len()
                )));
            }
            if let Some((i, t)) = tolerance.iter().enumerate().find(|(_, t)| !(t.is_finite() && **t >= 0.0)) {
                return Err(PyValueError::new_err(format!("c_tol[{i}]: {t} must be a finite number ≥ 0")));
            }
            tolerance
        } else {
            vec![0.0; constraints]
        };
        let width = lower.iter().zip(&upper).map(|(l, u)| u - l).collect();
        let batch = bound.hasattr("batch_fitness")?
            && (!bound.hasattr("has_batch_fitness")? || bound.call_method0("has_batch_fitness")?.is_truthy()?);
        Ok(Self {
            batch,
            equalities,
            inequalities,
            asarray: py.import("numpy")?.getattr("asarray")?.unbind(),
            udp,
            lower,
            width,
            tolerance,
            failure: Mutex::new(None),
            watch,
        })
    }

    fn point(&self, genome: &[f64]) -> Vec<f64> {
        genome.iter().zip(self.lower.iter().zip(&self.width)).map(|(g, (l, w))| l + g * w).collect()
    }

    /// The fitness vector at `genome`: the objective, the equality and then the
    /// inequality constraints.
    fn values(&self, py: Python<'_>, genome: &[f64]) -> PyResult<Vec<f64>> {
        let x = self.asarray.call1(py, (self.point(genome),))?;
        let answer = self.udp.call_method1(py, "fitness", (x,))?;
        let answer = answer.bind(py);
        let values: Vec<f64> = match answer.extract::<f64>() {
            Ok(f) => vec![f],
            Err(_) => answer
                .extract()
                .map_err(|_| PyValueError::new_err("fitness(x): must return a number or a sequence of numbers"))?,
        };
        let want = 1 + self.equalities + self.inequalities;
        if values.len() != want {
            return Err(PyValueError::new_err(format!(
                "fitness(x): returned {} values, expected {want} (1 objective, {} equality and {} inequality constraints)",
                values.len(),
                self.equalities,
                self.inequalities
            )));
        }
        Ok(values)
    }

    /// The islands' evaluation of a fitness vector.
    fn evaluation(&self, values: &[f64]) -> Evaluation {
        let (ec, ic) = values[1..].split_at(self.equalities);
        let (ec_tol, ic_tol) = self.tolerance.split_at(self.equalities);
        let excess = |c: f64, tol: f64| if c.is_nan() { f64::INFINITY } else { (c - tol).max(0.0) };
        let violation: f64 = ec.iter().zip(ec_tol).map(|(c, t)| excess(c.abs(), *t)).sum::<f64>()
            + ic.iter().zip(ic_tol).map(|(c, t)| excess(*c, *t)).sum::<f64>();
        let objective = values[0];
        // A NaN objective is no measure of anything: infeasible, ranked last.
        let (objective, violation) =
            if objective.is_nan() { (f64::INFINITY, f64::INFINITY) } else { (objective, violation) };
        let feasible = violation == 0.0;
        Evaluation { objective, violation, feasible, fitness: if feasible { objective } else { objective + violation } }
    }

    fn call(&self, py: Python<'_>, genome: &[f64]) -> PyResult<Evaluation> {
        Ok(self.evaluation(&self.values(py, genome)?))
    }

    /// The evaluations of `genomes` from one `batch_fitness` call.
    fn call_batch(&self, py: Python<'_>, genomes: &[&mut [f64]], out: &mut [Evaluation]) -> PyResult<()> {
        let flat: Vec<f64> = genomes.iter().flat_map(|g| self.point(g)).collect();
        let x = self.asarray.call1(py, (flat,))?;
        let answer = self.udp.call_method1(py, "batch_fitness", (x,))?;
        let answer = self.asarray.call1(py, (answer,))?.call_method0(py, "ravel")?;
        let values: Vec<f64> = answer.extract(py).map_err(|_| {
            PyValueError::new_err("batch_fitness(dvs): must return numbers, the fitness vectors one after the other")
        })?;
        let want = 1 + self.equalities + self.inequalities;
        if values.len() != want * genomes.len() {
            return Err(PyValueError::new_err(format!(
                "batch_fitness(dvs): returned {} values for {} points, expected {} ({want} each)",
                values.len(),
                genomes.len(),
                want * genomes.len()
            )));
        }
        for (evaluation, vector) in out.iter_mut().zip(values.chunks_exact(want)) {
            *evaluation = self.evaluation(vector);
        }
        Ok(())
    }

    /// A call that raised interrupts the run; its exception (the first) is kept for the
    /// caller, unless it is Ctrl-C's: a KeyboardInterrupt inside `fitness` stops the run
    /// as one anywhere else does, with the best so far.
    fn fail(&self, py: Python<'_>, e: PyErr) {
        if !e.is_instance_of::<PyKeyboardInterrupt>(py) {
            let mut failure = self.failure.lock().unwrap_or_else(|p| p.into_inner());
            failure.get_or_insert(e);
        }
        self.watch.interrupt();
    }
}

/// The problem for SLSQP: genomes in [0, 1]^d, the constraints as `value − tol ≤ 0`
/// (each equality twice, with both signs), the best point by the islands' ranking.
struct Polish<'a> {
    problem: &'a PyProblem,
    calls: std::cell::Cell<u64>,
    best: std::cell::RefCell<Option<(Vec<f64>, Evaluation)>>,
}

impl skyisles_bcd::Smooth for Polish<'_> {
    fn constraints(&self) -> usize {
        2 * self.problem.equalities + self.problem.inequalities
    }

    fn values(&self, x: &[f64], out: &mut Vec<f64>) {
        out.clear();
        let genome: Vec<f64> = x.iter().map(|g| g.clamp(0.0, 1.0)).collect();
        self.calls.set(self.calls.get() + 1);
        let values = match Python::attach(|py| self.problem.values(py, &genome).map_err(|e| self.problem.fail(py, e))) {
            Ok(values) => values,
            Err(()) => {
                out.resize(1 + self.constraints(), f64::INFINITY);
                return;
            }
        };
        let evaluation = self.problem.evaluation(&values);
        let mut best = self.best.borrow_mut();
        if best.as_ref().is_none_or(|(_, b)| ConstraintHandling::Feasibility.better(&evaluation, b)) {
            *best = Some((genome, evaluation));
        }
        let p = self.problem;
        let (ec, ic) = values[1..].split_at(p.equalities);
        let (ec_tol, ic_tol) = p.tolerance.split_at(p.equalities);
        out.push(values[0]);
        out.extend(ec.iter().zip(ec_tol).flat_map(|(c, t)| [c - t, -c - t]));
        out.extend(ic.iter().zip(ic_tol).map(|(c, t)| c - t));
    }

    fn best(&self) -> Option<(Vec<f64>, f64)> {
        self.best.borrow().as_ref().filter(|(_, e)| e.feasible).map(|(g, e)| (g.clone(), e.objective))
    }
}

/// Calls of the problem the polish of a user-defined problem may make: this many per
/// variable and one, at most [`POLISH_MAX_CALLS`].
const POLISH_CALLS_PER_VARIABLE: u64 = 200;
const POLISH_MAX_CALLS: u64 = 50_000;

impl Problem for PyProblem {
    fn dimension(&self) -> usize {
        self.lower.len()
    }

    fn evaluate(&self, genome: &[f64]) -> Evaluation {
        Python::attach(|py| {
            self.call(py, genome).unwrap_or_else(|e| {
                self.fail(py, e);
                FAILED
            })
        })
    }

    /// A generation's points under one attachment to the interpreter (attaching a
    /// thread that Python did not start costs more than a small `fitness` call): in one
    /// `batch_fitness` call where the problem has one, else `fitness` after `fitness`.
    /// No repair of its own: the genes are in [0, 1] already.
    fn evaluate_batch(&self, genomes: &mut [&mut [f64]], _repair: bool, out: &mut [Evaluation]) {
        Python::attach(|py| {
            if self.batch && genomes.len() > 1 {
                if let Err(e) = self.call_batch(py, genomes, out) {
                    self.fail(py, e);
                    out.fill(FAILED);
                }
                return;
            }
            // After a call that raised, the run is interrupted: no more calls.
            let mut failed = false;
            for (genome, evaluation) in genomes.iter().zip(out) {
                *evaluation = if failed {
                    FAILED
                } else {
                    self.call(py, genome).unwrap_or_else(|e| {
                        failed = true;
                        self.fail(py, e);
                        FAILED
                    })
                };
            }
        });
    }
}

/// What a call that raised counts as: infeasible, ranked last (the run is interrupted).
const FAILED: Evaluation =
    Evaluation { objective: f64::INFINITY, violation: f64::INFINITY, feasible: false, fitness: f64::INFINITY };

/// A point of the run's progress: generation, best objective (NaN while none is
/// feasible), feasible, evaluations.
fn progress(g: &Glimpse) -> (u64, f64, bool, u64) {
    let feasible = g.best.is_some_and(|s| !s.infeasible);
    (g.generation, g.best.filter(|_| feasible).map_or(f64::NAN, |s| s.value), feasible, g.evaluations)
}

/// Optimizes a user-defined problem with the islands of a run's settings (`target` is
/// the objective value to reach). Returns the result as JSON and the progress rows
/// (generation, best objective, feasible, evaluations).
#[pyfunction]
#[pyo3(signature = (problem, settings, config=None, callback=None))]
pub fn optimize_problem(
    py: Python<'_>,
    problem: Py<PyAny>,
    settings: &str,
    config: Option<std::path::PathBuf>,
    callback: Option<Py<PyAny>>,
) -> PyResult<crate::Handed> {
    let watch = Arc::new(Watch::default());
    let problem = Arc::new(PyProblem::new(py, problem, Arc::clone(&watch))?);
    let settings = embed::settings(config.as_deref(), settings).map_err(run_error)?;
    let config = embed::run_config(&settings, problem.dimension()).map_err(run_error)?;
    if config.method != RunMethod::Islands {
        return Err(PyValueError::new_err(format!(
            "method = {}: a user-defined problem runs on islands",
            config.method
        )));
    }
    if config.runtime != embed::Runtime::Threads {
        return Err(PyValueError::new_err("runtime = \"processes\": a user-defined problem runs on threads"));
    }
    let started = std::time::Instant::now();
    let mut stop = config.islands_stop();
    // The flag is in Mbit delivered (maximized); here it is the objective (minimized).
    stop.target = stop.target.map(|t| -t);
    let archipelago = ArchipelagoConfig {
        islands: config.islands.clone(),
        migration: config.migration.clone(),
        stop,
        seed: config.seed,
    };
    let job = {
        let (problem, watch) = (Arc::clone(&problem), Arc::clone(&watch));
        move || evolve_watched(problem.as_ref(), &archipelago, &watch)
    };
    let outcome = watched(py, &watch, callback, progress, job)?;
    if let Some(e) = problem.failure.lock().unwrap_or_else(|p| p.into_inner()).take() {
        return Err(e);
    }
    let outcome = outcome.map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    let islands_best = outcome.best.clone();
    let mut best = islands_best.clone();
    let mut polish = serde_json::Value::Null;
    let mut polish_calls = 0;
    if config.polish && outcome.stop != StopReason::Interrupted {
        let polished = Polish { problem: &problem, calls: Default::default(), best: Default::default() };
        let deadline = config.deadline(started);
        // Ctrl-C stops the polish as it stops the islands: the best so far, marked
        // interrupted.
        let give_up = || {
            if Python::attach(|py| py.check_signals()).is_err() {
                watch.interrupt();
            }
            watch.interrupted() || deadline.is_some_and(|d| std::time::Instant::now() >= d)
        };
        let budget = (POLISH_CALLS_PER_VARIABLE * (problem.dimension() as u64 + 1)).min(POLISH_MAX_CALLS);
        let bounds = vec![(0.0, 1.0); problem.dimension()];
        let polish_started = std::time::Instant::now();
        skyisles_bcd::slsqp(&polished, &best.genome, &bounds, budget, &give_up);
        if let Some(e) = problem.failure.lock().unwrap_or_else(|p| p.into_inner()).take() {
            return Err(e);
        }
        polish_calls = polished.calls.get();
        let found = polished.best.into_inner();
        let applied = found.as_ref().is_some_and(|(_, e)| ConstraintHandling::Feasibility.better(e, &best.evaluation));
        if let Some((genome, evaluation)) = found.filter(|_| applied) {
            best = skyisles_evolve::Individual { genome, evaluation };
        }
        polish = serde_json::json!({
            "applied": applied,
            "islands_f": islands_best.evaluation.objective,
            "islands_feasible": islands_best.evaluation.feasible,
            "evaluations": polish_calls,
            "wall_time_s": polish_started.elapsed().as_secs_f64(),
            "interrupted": watch.interrupted(),
        });
    }
    let best = &best;
    let result = serde_json::json!({
        "x": problem.point(&best.genome),
        "f": best.evaluation.objective,
        "feasible": best.evaluation.feasible,
        "violation": best.evaluation.violation,
        "stop_reason": outcome.stop.to_string(),
        "interrupted": outcome.stop == StopReason::Interrupted || watch.interrupted(),
        "seed": config.seed,
        "generations": outcome.trace.last().map_or(0, |g| g.generation),
        "evaluations": outcome.islands.iter().map(|i| i.evaluations).sum::<u64>() + polish_calls,
        "wall_time_s": started.elapsed().as_secs_f64(),
        "polish": polish,
        "islands": outcome.islands.iter().enumerate().map(|(id, i)| serde_json::json!({
            "id": id,
            "algorithm": config.algorithm_of(id as u32),
            "generations": i.generations,
            "evaluations": i.evaluations,
            "f": i.best.evaluation.objective,
            "feasible": i.best.evaluation.feasible,
        })).collect::<Vec<_>>(),
    });
    let mut rows: Vec<_> = outcome
        .trace
        .iter()
        .map(|g| {
            let (generation, best, feasible, evaluations) = progress(g);
            (generation, best, feasible, evaluations, g.time_s)
        })
        .collect();
    if polish["applied"] == true {
        // The polish's answer as the last row (the islands' last generation, all
        // evaluations, the run's time).
        let (generation, evaluations) = rows.last().map_or((0, 0), |r| (r.0, r.3));
        let e = &best.evaluation;
        let f = if e.feasible { e.objective } else { f64::NAN };
        rows.push((generation, f, e.feasible, evaluations + polish_calls, started.elapsed().as_secs_f64()));
    }
    Ok((result.to_string(), rows))
}
