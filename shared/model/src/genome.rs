//! The genome view of a solution: the 3N − 2 free values normalized to [0, 1] by their
//! bounds (the seed's υ_normalize), laid out as x_2..x_N, y_2..y_N, δ_1..δ_N.

use crate::model::Model;
use crate::solution::Solution;

impl Model {
    /// Length of a genome, 3N − 2.
    pub fn genome_len(&self) -> usize {
        3 * self.slots() - 2
    }

    /// The genome of a solution (which must fit the scenario).
    pub fn encode(&self, s: &Solution) -> Vec<f64> {
        let mut g = Vec::with_capacity(self.genome_len());
        self.extend_with_coordinates(&self.free_coordinates(s), &mut g);
        g.extend(s.delta.iter().copied());
        g
    }

    /// The free waypoints' coordinates of a solution, x_2..x_N then y_2..y_N [m]: the
    /// genome's first 2(N − 1) genes in metres (the variables of docs/model.md §9.6's
    /// reduced problem and of `skyisles.Problem`).
    pub fn free_coordinates(&self, s: &Solution) -> Vec<f64> {
        let inner = &s.waypoints[1..self.slots()];
        inner.iter().map(|p| p[0]).chain(inner.iter().map(|p| p[1])).collect()
    }

    /// The bounds of [`Model::free_coordinates`]: the flight area along x, then along y.
    pub fn free_coordinate_bounds(&self) -> Vec<(f64, f64)> {
        let (m, lo, w) = (self.slots() - 1, self.area_lo(), self.area_width());
        (0..2 * m).map(|i| (lo[i / m], lo[i / m] + w[i / m])).collect()
    }

    /// Appends the genes of free coordinates laid out as [`Model::free_coordinates`]
    /// gives them: each one's place in the area, projected into [0, 1] (NaN stays NaN; 0
    /// along an axis the area has no extent in).
    pub fn extend_with_coordinates(&self, coordinates: &[f64], genome: &mut Vec<f64>) {
        let (lo, w) = (self.area_lo(), self.area_width());
        for (k, axis) in coordinates.chunks(self.slots() - 1).enumerate() {
            genome.extend(axis.iter().map(|&v| if w[k] > 0.0 { ((v - lo[k]) / w[k]).clamp(0.0, 1.0) } else { 0.0 }));
        }
    }

    /// The solution of a genome of [`Model::genome_len`] values in [0, 1].
    pub fn decode(&self, genome: &[f64]) -> Solution {
        let n = self.slots();
        let m = n - 1;
        let (lo, w) = (self.area_lo(), self.area_width());
        let mut waypoints = Vec::with_capacity(n + 1);
        waypoints.push(self.start());
        for j in 0..m {
            waypoints.push([lo[0] + genome[j] * w[0], lo[1] + genome[m + j] * w[1]]);
        }
        waypoints.push(self.end());
        Solution { waypoints, delta: genome[2 * m..].to_vec() }
    }

    /// The straight start-to-end path at constant speed with every δ = `delta`.
    pub fn straight_solution(&self, delta: f64) -> Solution {
        let n = self.slots();
        let (a, b) = (self.start(), self.end());
        let waypoints = (0..=n)
            .map(|j| {
                let t = j as f64 / n as f64;
                [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]
            })
            .collect();
        Solution { waypoints, delta: vec![delta; n] }
    }

    /// The genome of [`Model::straight_solution`].
    pub fn straight_genome(&self, delta: f64) -> Vec<f64> {
        self.encode(&self.straight_solution(delta))
    }
}
