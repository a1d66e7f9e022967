//! The model as a problem for other optimizers (`skyisles.Problem`): a plan as a
//! decision vector in metres, and its evaluation by the model's own kernel, one vector
//! or a batch of them with the GIL released. The Python half (`skyisles.Problem`) shapes
//! these rows into pygmo's and scipy's forms; no formula lives here or there.
//!
//! The decision vector: the free waypoints' x coordinates x_2..x_N, their y coordinates
//! y_2..y_N (metres, inside the flight area), then, with the genome split only, the
//! time splits δ_1..δ_N (in [0, 1]). With the exact split the δ of every trajectory are
//! the exact optimum for it (docs/model.md §13). A point outside the bounds is
//! evaluated at its projection onto them (as the islands' genomes are clamped).

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyBytes;
use skyisles_evolve::UavInit;
use skyisles_model::{FEASIBILITY_TOLERANCE, Model, Solution};

use crate::PyScenario;

/// The constraints of a row, in order (`keep_out` only with zones).
const CONSTRAINTS: [&str; 5] = ["relay", "demand", "energy", "speed", "keep_out"];

/// The model of a scenario as rows of numbers for a general-purpose optimizer.
#[pyclass(frozen, module = "skyisles._skyisles", name = "ModelProblem")]
pub struct ModelProblem {
    model: Model,
    exact: bool,
    constraints: usize,
    /// The δ a trajectory keeps when no split is feasible (the islands' start δ).
    delta: f64,
}

impl ModelProblem {
    fn free(&self) -> usize {
        self.model.slots() - 1
    }

    fn dim(&self) -> usize {
        if self.exact { 2 * self.free() } else { self.model.genome_len() }
    }

    /// The genome of decision vector `x` (projected onto the bounds; NaN stays NaN),
    /// split exactly when asked.
    fn genome(&self, x: &[f64], genome: &mut Vec<f64>) {
        let m = self.free();
        genome.clear();
        self.model.extend_with_coordinates(&x[..2 * m], genome);
        if self.exact {
            genome.resize(self.model.genome_len(), self.delta);
            if genome.iter().all(|g| g.is_finite()) {
                self.model.split_genome(genome);
            }
        } else {
            // NaN stays NaN (f64::clamp keeps it), so the plan is degenerate, not clamped.
            genome.extend(x[2 * m..].iter().map(|&d| d.clamp(0.0, 1.0)));
        }
    }

    /// One row: delivered Mbit, violation, feasible (1 or 0), then each constraint's
    /// value (−slack / scale: feasible at ≤ the tolerance; +∞ when undefined).
    fn row(&self, x: &[f64], genome: &mut Vec<f64>, out: &mut Vec<f64>) {
        self.genome(x, genome);
        let (fitness, scale) = self.model.fitness_scaled(genome);
        out.push(fitness.delivered_bits * 1e-6);
        out.push(fitness.violation);
        out.push(if fitness.feasible { 1.0 } else { 0.0 });
        let values = fitness.slack.constraint_values(&scale);
        out.extend(values[..self.constraints].iter().map(|&v| if v.is_nan() { f64::INFINITY } else { v }));
    }

    fn check_len(&self, x: &[f64]) -> PyResult<()> {
        if x.len() == self.dim() {
            return Ok(());
        }
        Err(PyValueError::new_err(format!(
            "x: {} values; this problem has {} (see Problem's doc)",
            x.len(),
            self.dim()
        )))
    }
}

#[pymethods]
impl ModelProblem {
    #[new]
    fn new(scenario: &PyScenario, exact: bool) -> PyResult<Self> {
        let model = scenario.model()?;
        let constraints = if model.scenario().geometry.keep_out.is_empty() { 4 } else { 5 };
        Ok(Self { model, exact, constraints, delta: UavInit::default().delta })
    }

    /// The decision vector's length.
    fn dimension(&self) -> usize {
        self.dim()
    }

    /// (lower, upper): the flight area for the coordinates, [0, 1] for δ.
    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        let mut bounds = self.model.free_coordinate_bounds();
        if !self.exact {
            bounds.resize(self.dim(), (0.0, 1.0));
        }
        bounds.into_iter().unzip()
    }

    /// The constraints' names, in the rows' order.
    fn constraint_names(&self) -> Vec<&'static str> {
        CONSTRAINTS[..self.constraints].to_vec()
    }

    /// The tolerance of every constraint value (the model's feasibility tolerance).
    #[staticmethod]
    fn tolerance() -> f64 {
        FEASIBILITY_TOLERANCE
    }

    /// The rows of `xs` (n × dimension float64 values, native byte order): n × (3 +
    /// constraints) float64 values, computed without the GIL.
    fn rows<'py>(&self, py: Python<'py>, xs: &[u8]) -> PyResult<Bound<'py, PyBytes>> {
        let width = 8 * self.dim();
        if xs.len() % width != 0 {
            return Err(PyValueError::new_err(format!(
                "xs: {} bytes is not a whole number of decision vectors of {} float64 values",
                xs.len(),
                self.dim()
            )));
        }
        let out = py.detach(|| {
            let (mut x, mut genome) = (Vec::with_capacity(self.dim()), Vec::new());
            let mut out = Vec::with_capacity(xs.len() / width * (3 + self.constraints));
            for chunk in xs.chunks_exact(width) {
                x.clear();
                x.extend(chunk.chunks_exact(8).map(|b| f64::from_ne_bytes(b.try_into().expect("8 bytes"))));
                self.row(&x, &mut genome, &mut out);
            }
            out.iter().flat_map(|v| v.to_ne_bytes()).collect::<Vec<u8>>()
        });
        Ok(PyBytes::new(py, &out))
    }

    /// The plan of `x`: waypoints (start and end included) and δ (with the exact split,
    /// the exact optimum for the trajectory).
    fn decode(&self, x: Vec<f64>) -> PyResult<(Vec<[f64; 2]>, Vec<f64>)> {
        self.check_len(&x)?;
        let mut genome = Vec::new();
        self.genome(&x, &mut genome);
        let solution = self.model.decode(&genome);
        Ok((solution.waypoints, solution.delta))
    }

    /// The decision vector of a plan (δ is dropped with the exact split).
    fn encode(&self, waypoints: Vec<[f64; 2]>, delta: Vec<f64>) -> PyResult<Vec<f64>> {
        let solution = Solution { waypoints, delta };
        self.model.check_solution(&solution).map_err(|e| PyValueError::new_err(e.to_string()))?;
        let mut x = self.model.free_coordinates(&solution);
        if !self.exact {
            x.extend(&solution.delta);
        }
        Ok(x)
    }

    /// The straight start-to-end path at constant speed (δ = the islands' start δ).
    fn straight(&self) -> PyResult<Vec<f64>> {
        let s = self.model.straight_solution(self.delta);
        self.encode(s.waypoints, s.delta)
    }
}
