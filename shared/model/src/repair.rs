//! The speed repair ("individual adjustment" of the seed): a deterministic projection
//! of the free waypoints that makes every step at most L = V_max σ_t, keeps the
//! endpoints, keeps the waypoints in the area, and leaves a trajectory that already
//! satisfies the speed limit untouched.
//!
//! Waypoints are visited in order. Waypoint j (k = N − j steps before γ_F) must lie in
//! A = disc(γ_{j−1}, L), so the step from the (already repaired) previous waypoint is
//! allowed, and in B = disc(γ_F, kL), so the end stays reachable; and in the area box.
//! A point already in A ∩ B ∩ box is kept bit for bit. Otherwise it is projected onto
//! A ∩ B (the closest point: onto A, onto B, or onto one of the two circle
//! intersections); if that leaves the box, the point is pulled along the segment to the
//! "safe point" s = γ_{j−1} moved toward γ_F by min(L, ‖γ_F − γ_{j−1}‖), which lies in
//! all three sets, so the segment's part inside the box is feasible (all three sets are
//! convex). Whenever ‖γ_F − γ_I‖ ≤ N L the previous waypoint always satisfies
//! ‖γ_F − γ_{j−1}‖ ≤ (k + 1) L, so A ∩ B is not empty and the result is feasible.
//! Projections aim at radii shrunk by 1e-12 (relative), so a repaired trajectory passes
//! the exact membership test on a second pass: the repair is idempotent.
//!
//! With keep-out zones the repair then pushes the segments that enter a zone out of it
//! ([`Model::push_out_of_zones`](crate::model::Model)) and, when it moved a waypoint,
//! projects the speeds again; what is still in a zone after that is left to the
//! constraint handling (the zones' slack).

use crate::model::Model;
use crate::simd::Simd;
use crate::solution::Solution;

const SHRINK: f64 = 1.0 - 1e-12;

/// The geometry the repair needs.
#[derive(Debug, Clone, Copy)]
struct Limits {
    step: f64,
    end: [f64; 2],
    lo: [f64; 2],
    hi: [f64; 2],
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    dist_sq(a, b).sqrt()
}

fn dist_sq(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)
}

fn toward(from: [f64; 2], to: [f64; 2], length: f64) -> [f64; 2] {
    let d = dist(from, to);
    if d <= length || d == 0.0 {
        to
    } else {
        let t = length / d;
        [from[0] + t * (to[0] - from[0]), from[1] + t * (to[1] - from[1])]
    }
}

impl Limits {
    #[inline(always)]
    fn in_box(&self, p: [f64; 2]) -> bool {
        (self.lo[0] <= p[0]) & (p[0] <= self.hi[0]) & (self.lo[1] <= p[1]) & (p[1] <= self.hi[1])
    }

    /// Whether waypoint `p` after `prev`, `k` steps before the end, needs no change: in
    /// A ∩ B ∩ box, by squared distances (no square roots: the margins below are 1e-12
    /// relative, far above the round-off either way). Branch-free, so it vectorizes.
    #[inline(always)]
    fn fits(&self, prev: [f64; 2], p: [f64; 2], k: usize) -> bool {
        let reach = k as f64 * self.step;
        (dist_sq(prev, p) <= self.step * self.step) & (dist_sq(self.end, p) <= reach * reach) & self.in_box(p)
    }

    /// The repaired position of a waypoint `p` after `prev`, `k` steps before the end.
    fn project(&self, prev: [f64; 2], p: [f64; 2], k: usize) -> [f64; 2] {
        if self.fits(prev, p, k) {
            return p;
        }
        let reach = k as f64 * self.step;
        let (ra, rb) = (self.step * SHRINK, reach * SHRINK);
        // Aim at the shrunk radii, accept within the true ones.
        let in_a = |q: [f64; 2]| dist(prev, q) <= self.step;
        let in_b = |q: [f64; 2]| dist(self.end, q) <= reach;
        let safe = toward(prev, self.end, ra);
        let qa = toward(prev, p, ra);
        let q = if in_b(qa) {
            qa
        } else {
            let qb = toward(self.end, p, rb);
            if in_a(qb) { qb } else { self.circle_point(prev, ra, rb, p).unwrap_or(safe) }
        };
        let q = if in_a(q) && in_b(q) { q } else { safe };
        if self.in_box(q) { q } else { self.clip_to_box(safe, q) }
    }

    /// The intersection of circle(prev, ra) and circle(end, rb) closest to `p`.
    fn circle_point(&self, prev: [f64; 2], ra: f64, rb: f64, p: [f64; 2]) -> Option<[f64; 2]> {
        let d = dist(prev, self.end);
        if d == 0.0 || d > ra + rb || d < (ra - rb).abs() {
            return None;
        }
        let a = (ra * ra - rb * rb + d * d) / (2.0 * d);
        let h = (ra * ra - a * a).max(0.0).sqrt();
        let ux = (self.end[0] - prev[0]) / d;
        let uy = (self.end[1] - prev[1]) / d;
        let m = [prev[0] + a * ux, prev[1] + a * uy];
        let c1 = [m[0] - h * uy, m[1] + h * ux];
        let c2 = [m[0] + h * uy, m[1] - h * ux];
        // Pull the chosen point a hair toward the lens's middle so that both membership
        // tests pass despite round-off.
        let c = if dist(c1, p) <= dist(c2, p) { c1 } else { c2 };
        Some([c[0] + 1e-12 * (m[0] - c[0]), c[1] + 1e-12 * (m[1] - c[1])])
    }

    /// The point of segment [safe, q] inside the box that is farthest from `safe`.
    fn clip_to_box(&self, safe: [f64; 2], q: [f64; 2]) -> [f64; 2] {
        let mut t: f64 = 1.0;
        for k in 0..2 {
            let d = q[k] - safe[k];
            if d > 0.0 && q[k] > self.hi[k] {
                t = t.min((self.hi[k] - safe[k]) / d);
            } else if d < 0.0 && q[k] < self.lo[k] {
                t = t.min((self.lo[k] - safe[k]) / d);
            }
        }
        let t = t.clamp(0.0, 1.0);
        let r = [safe[0] + t * (q[0] - safe[0]), safe[1] + t * (q[1] - safe[1])];
        [r[0].clamp(self.lo[0], self.hi[0]), r[1].clamp(self.lo[1], self.hi[1])]
    }
}

impl Model {
    fn limits(&self) -> Limits {
        let g = &self.scenario().geometry;
        Limits {
            step: self.step_max(),
            end: self.end(),
            lo: [g.area_x[0], g.area_y[0]],
            hi: [g.area_x[1], g.area_y[1]],
        }
    }

    /// Repairs the free waypoints of a solution in place (see the module docs): the speed
    /// projection; with keep-out zones, the push out of them and the speed projection
    /// again.
    pub fn repair(&self, solution: &mut Solution) {
        let limits = self.limits();
        let n = self.slots();
        let walk = |w: &mut [[f64; 2]]| {
            for j in 1..n {
                w[j] = limits.project(w[j - 1], w[j], n - j);
            }
        };
        walk(&mut solution.waypoints);
        let w = &mut solution.waypoints;
        if self.push_out_of_zones(&mut |k, to| {
            if let Some(q) = to {
                w[k] = q;
            }
            w[k]
        }) {
            walk(w);
        }
    }

    /// Whether every free waypoint of the genes `x`, `y` (and the end) fits its limits.
    #[inline(always)]
    fn all_fit(&self, limits: &Limits, x: &[f64], y: &[f64]) -> bool {
        let m = x.len();
        let mut fit = limits.fits(self.start(), self.free_waypoint(x[0], y[0]), m);
        for g in 1..m {
            let (prev, p) = (self.free_waypoint(x[g - 1], y[g - 1]), self.free_waypoint(x[g], y[g]));
            fit &= limits.fits(prev, p, m - g);
        }
        fit
    }

    /// [`Model::all_fit`] on AVX2 vectors: the same comparisons, four waypoints at a time.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn all_fit_avx2(&self, limits: &Limits, x: &[f64], y: &[f64]) -> bool {
        self.all_fit(limits, x, y)
    }

    /// Repairs a genome in place, allocation-free; genes of waypoints that need no change
    /// keep their exact bits. Returns whether the repair walked the trajectory: `false`
    /// when every waypoint fit as it was and no gene was written.
    pub fn repair_genome(&self, genome: &mut [f64]) -> bool {
        let limits = self.limits();
        let n = self.slots();
        let m = n - 1;
        // Most genomes need no change: one pass over every waypoint, without the walk's
        // dependence of each waypoint on the one before, finds out. Free waypoint g + 1
        // has genes x[g], y[g] and is n − 1 − g steps before the end.
        if m == 0 {
            return false;
        }
        let (x, y) = (&genome[..m], &genome[m..2 * m]);
        let fit = match self.simd() {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: `simd` is only ever a build the CPU runs (Model::new, Model::with_simd).
            #[allow(unsafe_code)]
            Simd::Avx512 | Simd::Avx2 => unsafe { self.all_fit_avx2(&limits, x, y) },
            _ => self.all_fit(&limits, x, y),
        };
        if !fit {
            self.walk_genome(&limits, genome);
        }
        if self.keep_out().is_empty() {
            return !fit;
        }
        let pushed = self.push_out_of_zones(&mut |k, to| {
            if let Some(q) = to {
                self.write_waypoint(genome, k, q);
            }
            self.genome_waypoint(genome, k)
        });
        if pushed {
            self.walk_genome(&limits, genome);
        }
        !fit || pushed
    }

    /// Writes free waypoint `j`'s genes so that the genome decodes to `q` (clamped to the
    /// area).
    fn write_waypoint(&self, genome: &mut [f64], j: usize, q: [f64; 2]) {
        let (m, lo, w) = (self.slots() - 1, self.area_lo(), self.area_width());
        for k in 0..2 {
            genome[k * m + j - 1] = if w[k] > 0.0 { ((q[k] - lo[k]) / w[k]).clamp(0.0, 1.0) } else { 0.0 };
        }
    }

    /// The speed projection of a genome's waypoints, in order (see the module docs).
    fn walk_genome(&self, limits: &Limits, genome: &mut [f64]) {
        let n = self.slots();
        let mut prev = self.start();
        for j in 1..n {
            let p = self.genome_waypoint(genome, j);
            let q = limits.project(prev, p, n - j);
            if q != p {
                self.write_waypoint(genome, j, q);
                // Continue from the point the genome now decodes to.
                prev = self.genome_waypoint(genome, j);
            } else {
                prev = p;
            }
        }
    }
}
