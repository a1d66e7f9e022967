//! The start points of a BCD run. BCD is a local method: the trajectory it returns
//! keeps the topology of its start (which ground node it visits first, where it
//! harvests), so [`crate::solve`] runs from a few structurally different paths and
//! keeps the best (option `multi_start`).
//!
//! - [`v_shape`]: Tran's start, the V through the midpoint of ψ_s and ψ_d.
//! - [`visit_path`]: fly to one ground node, hover there, fly to the other, hover, fly
//!   to γ_F — the "visit" structure that a harvest-then-transmit schedule suggests
//!   (harvest near ψ_s, transmit near ψ_d). Tran's V passes between the nodes, and
//!   from it BCD settles on a path that reaches ψ_d first and doubles back to ψ_s to
//!   harvest (71.6 Mbit at 40 dBW); from the GBS-first path it reaches 73.05. The hover time at ψ_s is set by an energy
//!   balance read off the model: k slots harvesting above ψ_s pay for the N − k slots
//!   transmitting above ψ_d, k h_s = (N − k) c_d, with h_s the net energy of a hovering
//!   harvest slot above ψ_s and c_d the energy a hovering transmit slot above ψ_d uses.
//!   The optimization moves every waypoint afterwards, so this only picks the basin.

use skyisles_model::{Model, Solution};

/// Tran's start: the V-shaped path γ_I → midpoint of ψ_s and ψ_d (clamped to the area)
/// → γ_F, waypoints equally spaced along it, every δ = `delta`. Falls back to the
/// straight path when the V is longer than N V_max σ_t.
pub fn v_shape(model: &Model, delta: f64) -> Solution {
    let g = &model.scenario().geometry;
    let n = model.slots();
    let mid = [
        (0.5 * (g.gbs[0] + g.user[0])).clamp(g.area_x[0], g.area_x[1]),
        (0.5 * (g.gbs[1] + g.user[1])).clamp(g.area_y[0], g.area_y[1]),
    ];
    let len = |a: [f64; 2], b: [f64; 2]| ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt();
    let (l1, l2) = (len(g.start, mid), len(mid, g.end));
    let total = l1 + l2;
    if total > n as f64 * model.step_max() || total == 0.0 {
        return model.straight_solution(delta);
    }
    let lerp = |a: [f64; 2], b: [f64; 2], t: f64| [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])];
    let mut waypoints: Vec<[f64; 2]> = (0..=n)
        .map(|j| {
            let s = total * j as f64 / n as f64;
            if s <= l1 {
                lerp(g.start, mid, if l1 > 0.0 { s / l1 } else { 0.0 })
            } else {
                lerp(mid, g.end, (s - l1) / l2)
            }
        })
        .collect();
    waypoints[0] = g.start;
    waypoints[n] = g.end;
    Solution { waypoints, delta: vec![delta; n] }
}

/// Which ground node a [`visit_path`] visits first.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum VisitOrder {
    /// ψ_s (GBS, charger) first, then ψ_d (user).
    GbsFirst,
    /// ψ_d first, then ψ_s.
    UserFirst,
}

/// γ_I → above the first node (hover) → above the second (hover) → γ_F, the legs flown
/// at half the speed limit, the hover time split by the energy balance of the module
/// docs; every δ = `delta`. `None` when the legs alone take more than N slots.
pub fn visit_path(model: &Model, order: VisitOrder, delta: f64) -> Option<Solution> {
    let g = &model.scenario().geometry;
    let n = model.slots();
    let clamp = |p: [f64; 3]| [p[0].clamp(g.area_x[0], g.area_x[1]), p[1].clamp(g.area_y[0], g.area_y[1])];
    let (gbs, user) = (clamp(g.gbs), clamp(g.user));
    let (first, second) = match order {
        VisitOrder::GbsFirst => (gbs, user),
        VisitOrder::UserFirst => (user, gbs),
    };
    let len = |a: [f64; 2], b: [f64; 2]| (a[0] - b[0]).hypot(a[1] - b[1]);
    let cruise = 0.5 * model.step_max();
    let legs = [(g.start, first), (first, second), (second, g.end)];
    let slots: Vec<usize> = legs.iter().map(|&(a, b)| (len(a, b) / cruise).ceil() as usize).collect();
    let hover = n.checked_sub(slots.iter().sum())?;
    // Energy balance: hovering harvest slots above ψ_s against transmit slots above ψ_d.
    let harvest = model.slot(gbs, gbs, 0.0);
    let h_s = harvest.e_harvest - harvest.e_consumed();
    let transmit = model.slot(user, user, 1.0);
    let c_d = transmit.e_consumed() - transmit.e_harvest;
    let at_gbs = if h_s > 0.0 { (n as f64 * c_d / (h_s + c_d)).round() as usize } else { hover };
    let at_gbs = at_gbs.clamp(1.min(hover), hover);
    let (hover_first, hover_second) = match order {
        VisitOrder::GbsFirst => (at_gbs, hover - at_gbs),
        VisitOrder::UserFirst => (hover - at_gbs, at_gbs),
    };
    let mut waypoints = vec![g.start];
    let leg = |(a, b): ([f64; 2], [f64; 2]), m: usize, waypoints: &mut Vec<[f64; 2]>| {
        for j in 1..=m {
            let t = j as f64 / m as f64;
            waypoints.push([a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]);
        }
    };
    leg(legs[0], slots[0], &mut waypoints);
    waypoints.extend(std::iter::repeat_n(first, hover_first));
    leg(legs[1], slots[1], &mut waypoints);
    waypoints.extend(std::iter::repeat_n(second, hover_second));
    leg(legs[2], slots[2], &mut waypoints);
    debug_assert_eq!(waypoints.len(), n + 1);
    waypoints[n] = g.end;
    Some(Solution { waypoints, delta: vec![delta; n] })
}

/// The starts of a multi-start run: Tran's V, then the GBS-first visit path (when its
/// legs fit in the flight time). The user-first path is not among them: on the `seed`
/// preset (30, 34, 40 dBW at T = 20 s; T = 40, 70 s at 40 dBW) it never beat the other
/// two (by 1.5–4 % below the better of them) and would cost a third of the run time.
pub fn starts(model: &Model, delta: f64) -> Vec<Solution> {
    let mut all = vec![v_shape(model, delta)];
    all.extend(visit_path(model, VisitOrder::GbsFirst, delta));
    all
}

/// The starts [`crate::solve`] runs from with `options`: every one of [`starts`] with
/// `multi_start`, Tran's V alone without.
pub fn own_starts(model: &Model, options: &crate::BcdOptions) -> Vec<Solution> {
    let mut all = starts(model, options.start_delta);
    all.truncate(if options.multi_start { all.len() } else { 1 });
    all
}
