//! A solution in the JSON form of docs/model.md §11: all N + 1 waypoints (endpoints included) and the
//! N time-splitting ratios — and its checks against a scenario.

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::Scenario;

/// Waypoints γ_1 … γ_{N+1} as [x, y] (altitude H implied) and ratios δ_1 … δ_N.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Solution {
    /// γ_1 … γ_{N+1} [m].
    pub waypoints: Vec<[f64; 2]>,
    /// δ_1 … δ_N.
    pub delta: Vec<f64>,
}

/// A solution file (`solution.json`): the solution and, in a file a run wrote, the
/// scenario it was made for, so that a reader scores the plan against that scenario
/// rather than against whatever scenario it was given (docs/model.md §11).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SolutionFile {
    /// γ_1 … γ_{N+1} [m].
    pub waypoints: Vec<[f64; 2]>,
    /// δ_1 … δ_N.
    pub delta: Vec<f64>,
    /// The scenario the solution was made for; absent in a file written by hand.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scenario: Option<Scenario>,
}

impl SolutionFile {
    /// The file of `solution`, made for `scenario`.
    pub fn new(solution: &Solution, scenario: &Scenario) -> Self {
        Self { waypoints: solution.waypoints.clone(), delta: solution.delta.clone(), scenario: Some(scenario.clone()) }
    }

    /// The solution, and the scenario the file names.
    pub fn into_parts(self) -> (Solution, Option<Scenario>) {
        (Solution { waypoints: self.waypoints, delta: self.delta }, self.scenario)
    }
}

/// Why a solution does not fit a scenario.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum SolutionError {
    /// Wrong number of waypoints or ratios.
    #[error("{field}: has {got} entries, the scenario needs {want} (N = {n})")]
    Length {
        /// `waypoints` or `delta`.
        field: &'static str,
        /// Entries given.
        got: usize,
        /// Entries needed.
        want: usize,
        /// Slots of the scenario.
        n: usize,
    },
    /// A value is NaN or infinite.
    #[error("{field}[{index}]: {value} is not a finite number")]
    NotFinite {
        /// `waypoints` or `delta`.
        field: &'static str,
        /// Position.
        index: usize,
        /// The value.
        value: f64,
    },
    /// An endpoint differs from γ_I or γ_F.
    #[error("waypoints[{index}]: ({x}, {y}) is not the scenario's {which} ({wx}, {wy})")]
    Endpoint {
        /// Position.
        index: usize,
        /// `start` or `end`.
        which: &'static str,
        /// Given x.
        x: f64,
        /// Given y.
        y: f64,
        /// Scenario's x.
        wx: f64,
        /// Scenario's y.
        wy: f64,
    },
    /// A free waypoint lies outside the area.
    #[error("waypoints[{index}]: ({x}, {y}) lies outside the area x ∈ [{x0}, {x1}], y ∈ [{y0}, {y1}]")]
    OutsideArea {
        /// Position.
        index: usize,
        /// x.
        x: f64,
        /// y.
        y: f64,
        /// Area.
        x0: f64,
        /// Area.
        x1: f64,
        /// Area.
        y0: f64,
        /// Area.
        y1: f64,
    },
    /// A ratio lies outside [0, 1].
    #[error("delta[{index}]: {value} lies outside [0, 1]")]
    DeltaRange {
        /// Position.
        index: usize,
        /// The value.
        value: f64,
    },
}

/// Endpoints may differ from the scenario's by this much [m] (printing round-off).
pub const ENDPOINT_TOLERANCE_M: f64 = 1e-9;
