//! A solution in the JSON form of docs/model.md §11: all N + 1 waypoints (endpoints included) and the
//! N time-splitting ratios — and its checks against a scenario.

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::model::Model;

/// Waypoints γ_1 … γ_{N+1} as [x, y] (altitude H implied) and ratios δ_1 … δ_N.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Solution {
    /// γ_1 … γ_{N+1} [m].
    pub waypoints: Vec<[f64; 2]>,
    /// δ_1 … δ_N.
    pub delta: Vec<f64>,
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

impl Model {
    /// Checks that a solution fits this scenario; the first problem found is returned.
    pub fn check_solution(&self, s: &Solution) -> Result<(), SolutionError> {
        let n = self.slots();
        if s.waypoints.len() != n + 1 {
            return Err(SolutionError::Length { field: "waypoints", got: s.waypoints.len(), want: n + 1, n });
        }
        if s.delta.len() != n {
            return Err(SolutionError::Length { field: "delta", got: s.delta.len(), want: n, n });
        }
        for (index, w) in s.waypoints.iter().enumerate() {
            for &value in w {
                if !value.is_finite() {
                    return Err(SolutionError::NotFinite { field: "waypoints", index, value });
                }
            }
        }
        for (index, &value) in s.delta.iter().enumerate() {
            if !value.is_finite() {
                return Err(SolutionError::NotFinite { field: "delta", index, value });
            }
            if !(0.0..=1.0).contains(&value) {
                return Err(SolutionError::DeltaRange { index, value });
            }
        }
        for (index, which, want) in [(0, "start", self.start()), (n, "end", self.end())] {
            let w = s.waypoints[index];
            if (w[0] - want[0]).abs() > ENDPOINT_TOLERANCE_M || (w[1] - want[1]).abs() > ENDPOINT_TOLERANCE_M {
                return Err(SolutionError::Endpoint { index, which, x: w[0], y: w[1], wx: want[0], wy: want[1] });
            }
        }
        let g = &self.scenario().geometry;
        for (index, w) in s.waypoints.iter().enumerate().take(n).skip(1) {
            let inside = g.area_x[0] <= w[0] && w[0] <= g.area_x[1] && g.area_y[0] <= w[1] && w[1] <= g.area_y[1];
            if !inside {
                return Err(SolutionError::OutsideArea {
                    index,
                    x: w[0],
                    y: w[1],
                    x0: g.area_x[0],
                    x1: g.area_x[1],
                    y0: g.area_y[0],
                    y1: g.area_y[1],
                });
            }
        }
        Ok(())
    }
}
