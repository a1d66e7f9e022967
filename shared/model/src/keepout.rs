//! Keep-out zones (docs/model.md §14): the segments' clearance from the zones, the
//! repair that pushes a trajectory out of them, and the shortest way around them that the
//! feasibility diagnosis compares with what the flight can travel.
//!
//! A zone is a disc on the ground, an infinite-height cylinder at the flight altitude.
//! The UAV flies the straight segment from waypoint q_n to q_{n+1}; its clearance from
//! zone k is the distance from c_k to the segment's closest point, less r_k
//! ([`KeepOut::clearance`]). With no zone every quantity here is the seed's: the slack is
//! +∞ and the repair writes nothing.

use crate::model::{Model, Waypoints};
use crate::scenario::KeepOut;

/// What the repair adds to the distance it pushes by (relative to the radius, plus an
/// absolute floor), so that a pushed segment passes the exact test despite round-off.
const PUSH_MARGIN: f64 = 1e-9;
/// Passes of the repair over the trajectory (a push can move a neighbouring segment in).
const PUSH_PASSES: usize = 4;
/// Vertices of the polygon that stands for a zone in the shortest-path search.
const POLYGON: usize = 48;

impl Model {
    /// The keep-out zones.
    pub fn keep_out(&self) -> &[KeepOut] {
        &self.scenario().geometry.keep_out
    }

    /// min over segments n and zones k of clear_{n,k} [m]; +∞ without zones.
    pub(crate) fn clearance_along<W: Waypoints + ?Sized>(&self, waypoint: &W) -> f64 {
        let zones = self.keep_out();
        if zones.is_empty() {
            return f64::INFINITY;
        }
        let mut least = f64::INFINITY;
        let mut a = waypoint.waypoint(0);
        for j in 1..=self.slots() {
            let b = waypoint.waypoint(j);
            for zone in zones {
                least = least.min(zone.clearance(a, b));
            }
            a = b;
        }
        least
    }

    /// The smallest clearance of each zone over the segments of `waypoints` [m]
    /// (negative when a segment enters it), in the scenario's order.
    pub fn clearance_per_zone(&self, waypoints: &[[f64; 2]]) -> Vec<f64> {
        self.keep_out()
            .iter()
            .map(|zone| waypoints.windows(2).map(|s| zone.clearance(s[0], s[1])).fold(f64::INFINITY, f64::min))
            .collect()
    }

    /// Pushes the free waypoints of every segment that enters a zone out of it: the
    /// segment is moved along the direction from the zone's centre to its closest point,
    /// by what it lacks (both ends when both are free, so the moved segment is clear; one
    /// end when the other is γ_I or γ_F). A few passes, since a push can move a
    /// neighbouring segment in; the free waypoints stay in the area. Returns whether it
    /// moved anything. What it cannot clear stays as a violation for the constraint
    /// handling.
    pub(crate) fn push_out_of_zones(&self, point: &mut impl FnMut(usize, Option<[f64; 2]>) -> [f64; 2]) -> bool {
        let zones = self.keep_out();
        let n = self.slots();
        if zones.is_empty() || n < 2 {
            return false;
        }
        let g = &self.scenario().geometry;
        let clamp = |p: [f64; 2]| [p[0].clamp(g.area_x[0], g.area_x[1]), p[1].clamp(g.area_y[0], g.area_y[1])];
        let mut moved = false;
        for _ in 0..PUSH_PASSES {
            let mut clear = true;
            for j in 0..n {
                for zone in zones {
                    let (a, b) = (point(j, None), point(j + 1, None));
                    let lack = -zone.clearance(a, b);
                    if lack <= 0.0 {
                        continue;
                    }
                    clear = false;
                    let u = zone.escape(a, b, [g.area_x[0], g.area_y[0]], [g.area_x[1], g.area_y[1]]);
                    let by = lack + PUSH_MARGIN * (1.0 + zone.radius_m);
                    for k in [j, j + 1] {
                        if k != 0 && k != n {
                            let p = point(k, None);
                            point(k, Some(clamp([p[0] + by * u[0], p[1] + by * u[1]])));
                            moved = true;
                        }
                    }
                }
            }
            if clear {
                break;
            }
        }
        moved
    }

    /// The length of the shortest path from γ_I to γ_F that keeps out of the zones and in
    /// the area, to within the polygons' approximation of the circles (each zone stands
    /// for the circumscribed 48-gon, so the length found is at most 0.22 % above the
    /// true one when the polygons leave the passages between zones open); `None` when no
    /// path was found (the zones wall the end off). 0 zones: the straight distance.
    pub fn shortest_path_around_zones(&self) -> Option<f64> {
        let g = &self.scenario().geometry;
        let zones = self.keep_out();
        let (start, end) = (g.start, g.end);
        let clear = |a: [f64; 2], b: [f64; 2]| zones.iter().all(|z| z.clearance(a, b) >= -1e-9 * (1.0 + z.radius_m));
        let in_area =
            |p: [f64; 2]| g.area_x[0] <= p[0] && p[0] <= g.area_x[1] && g.area_y[0] <= p[1] && p[1] <= g.area_y[1];
        // Nodes: start, end, and each zone's polygon vertices that lie in the area and in
        // no other zone. The polygon circumscribes the circle (its edges touch it), so
        // every edge between two neighbouring vertices keeps out of its own zone.
        let mut nodes = vec![start, end];
        let outer = 1.0 / (std::f64::consts::PI / POLYGON as f64).cos() * (1.0 + 1e-9);
        for zone in zones {
            for v in 0..POLYGON {
                let angle = 2.0 * std::f64::consts::PI * v as f64 / POLYGON as f64;
                let r = zone.radius_m * outer + 1e-9;
                let p = [zone.center[0] + r * angle.cos(), zone.center[1] + r * angle.sin()];
                if in_area(p) && zones.iter().all(|z| z.clearance_of_point(p) >= 0.0) {
                    nodes.push(p);
                }
            }
        }
        // Dijkstra over the visibility graph (dense: at most 2 + 48 K nodes).
        let count = nodes.len();
        let mut dist = vec![f64::INFINITY; count];
        let mut done = vec![false; count];
        dist[0] = 0.0;
        loop {
            let i =
                (0..count).filter(|&i| !done[i] && dist[i].is_finite()).min_by(|&a, &b| dist[a].total_cmp(&dist[b]))?;
            if i == 1 {
                return Some(dist[1]);
            }
            done[i] = true;
            for k in 0..count {
                if done[k] {
                    continue;
                }
                let length = (nodes[k][0] - nodes[i][0]).hypot(nodes[k][1] - nodes[i][1]);
                if dist[i] + length < dist[k] && clear(nodes[i], nodes[k]) {
                    dist[k] = dist[i] + length;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The distance from c to segment [a, b], by the plain minimum over a fine sampling
    /// of the segment and its two ends, refined near the best sample.
    fn sampled(c: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
        let at = |t: f64| [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])];
        let dist = |t: f64| {
            let p = at(t);
            (p[0] - c[0]).hypot(p[1] - c[1])
        };
        let (mut lo, mut hi) = (0.0_f64, 1.0_f64);
        for _ in 0..60 {
            // Ternary search: the distance is convex in t.
            let (m1, m2) = (lo + (hi - lo) / 3.0, hi - (hi - lo) / 3.0);
            if dist(m1) <= dist(m2) { hi = m2 } else { lo = m1 }
        }
        dist(0.5 * (lo + hi)).min(dist(0.0)).min(dist(1.0))
    }

    proptest! {
        #[test]
        fn the_clearance_is_the_distance_to_the_segment_less_the_radius(
            a in prop::array::uniform2(-10.0..10.0f64),
            b in prop::array::uniform2(-10.0..10.0f64),
            c in prop::array::uniform2(-10.0..10.0f64),
            r in 0.0..5.0f64,
        ) {
            let zone = KeepOut { center: c, radius_m: r };
            let want = sampled(c, a, b) - r;
            let got = zone.clearance(a, b);
            prop_assert!((got - want).abs() <= 1e-9, "{:?} {:?} {:?}: {} against {}", a, b, c, got, want);
        }
    }

    #[test]
    fn the_clearance_at_the_ends_across_and_through() {
        let zone = KeepOut { center: [0.0, 0.0], radius_m: 1.0 };
        // The perpendicular case: the closest point is inside the segment.
        assert!((zone.clearance([-3.0, 2.0], [3.0, 2.0]) - 1.0).abs() < 1e-15);
        // The end cases: the closest point is an end.
        assert!((zone.clearance([3.0, 4.0], [6.0, 8.0]) - 4.0).abs() < 1e-15);
        assert!((zone.clearance([6.0, 8.0], [3.0, 4.0]) - 4.0).abs() < 1e-15);
        // A point segment.
        assert!((zone.clearance([0.0, 2.0], [0.0, 2.0]) - 1.0).abs() < 1e-15);
        // Both ends outside, the segment through the zone.
        assert!(zone.clearance([-2.0, 0.5], [2.0, 0.5]) < 0.0);
        assert!(zone.clearance_of_point([-2.0, 0.5]) > 0.0 && zone.clearance_of_point([2.0, 0.5]) > 0.0);
    }

    fn with_zones(zones: &[([f64; 2], f64)]) -> Model {
        let mut s = crate::Scenario::default();
        s.geometry.keep_out = zones.iter().map(|&(center, radius_m)| KeepOut { center, radius_m }).collect();
        Model::new(&s).unwrap()
    }

    #[test]
    fn a_segment_through_a_zone_is_infeasible_in_every_evaluation() {
        // N = 2: γ_I = (0, 10), (10, 10), γ_F = (20, 10); the first segment passes 0.5 m
        // from the centre of a 1 m zone whose distance from both its ends is 5.02 m.
        let mut s = crate::Scenario::default();
        s.time.flight_s = 1.0;
        s.geometry.keep_out = vec![KeepOut { center: [5.0, 9.5], radius_m: 1.0 }];
        let m = Model::new(&s).unwrap();
        let plan = m.straight_solution(0.5);
        assert_eq!(plan.waypoints[1], [10.0, 10.0]);
        let report = m.evaluate(&plan);
        assert!(!report.feasible && report.violation > 0.0);
        assert!((report.slack.keep_out + 0.5).abs() < 1e-12, "{}", report.slack.keep_out);
        assert_eq!(report.keep_out_clearance_m.len(), 1);
        assert!((report.keep_out_clearance_m[0] + 0.5).abs() < 1e-12);
        let genome = m.encode(&plan);
        for f in [m.fitness(&genome), m.fitness_of(&plan), m.split_genome_fitness(&mut genome.clone()).1] {
            assert!(!f.feasible && f.slack.keep_out == report.slack.keep_out, "{f:?}");
        }
        // Without the zone the same plan has no keep-out slack at all.
        let seed = Model::new(&crate::Scenario {
            geometry: crate::scenario::Geometry { keep_out: vec![], ..s.geometry },
            ..s.clone()
        })
        .unwrap();
        let r = seed.evaluate(&plan);
        assert_eq!(r.slack.keep_out, f64::INFINITY);
        assert!(r.keep_out_clearance_m.is_empty());
        let json = serde_json::to_value(&r).unwrap();
        assert!(json["slack"].get("keep_out").is_none() && json.get("keep_out_clearance_m").is_none());
    }

    #[test]
    fn the_repair_pushes_a_trajectory_out_of_a_zone() {
        // The straight path runs along the area's top edge y = 10; a zone centred above
        // it reaches 1 m into the area.
        let m = with_zones(&[([10.0, 10.5], 1.5)]);
        let mut genome = m.straight_genome(0.5);
        assert!(m.fitness(&genome).slack.keep_out < -0.99);
        assert!(m.repair_genome(&mut genome));
        let f = m.fitness(&genome);
        assert!(f.slack.keep_out >= 0.0 && f.slack.speed >= 0.0, "{f:?}");
        // Repaired once, it is left alone.
        let again = genome.clone();
        assert!(!m.repair_genome(&mut genome));
        assert_eq!(genome, again);
        // The solution's repair does the same.
        let mut plan = m.straight_solution(0.5);
        m.repair(&mut plan);
        assert!(m.fitness_of(&plan).slack.keep_out >= 0.0);
    }

    #[test]
    fn the_way_around_a_zone_is_longer_than_the_straight_line_and_a_wall_has_none() {
        let free = with_zones(&[]);
        assert_eq!(free.shortest_path_around_zones(), Some(20.0));
        // A zone of radius 3 on the straight line y = 10 at x = 10 (the area's top edge):
        // the way around it passes below, an arc of half the circle's perimeter between
        // tangents from the start and the end.
        let one = with_zones(&[([10.0, 10.0], 3.0)]);
        let around = one.shortest_path_around_zones().unwrap();
        let (d, r) = (10.0_f64, 3.0_f64);
        let tangent = (d * d - r * r).sqrt();
        let arc = r * (std::f64::consts::PI - 2.0 * (r / d).acos());
        let want = 2.0 * tangent + arc;
        assert!(around >= want && around <= want * 1.0025, "{around} against {want}");
        // Zones that close the end off: no way at all.
        // Three overlapping zones from the area's top edge to its right edge close the
        // corner where the end (20, 10) lies; the end itself is outside each of them.
        let wall = with_zones(&[([18.0, 10.0], 1.5), ([20.0, 8.0], 1.5), ([18.5, 8.5], 1.5)]);
        assert_eq!(wall.shortest_path_around_zones(), None);
    }
}
