//! The feasibility diagnosis: cheap bounds that prove a scenario impossible before any
//! search, each with the numbers that show it.

use serde::Serialize;

use crate::model::Model;

/// How much longer than the shortest way around the keep-out zones the way found can be
/// (their polygons' excess over the circles; see [`Model::shortest_path_around_zones`]).
pub const AROUND_TOLERANCE: f64 = 0.0025;

/// One reason a scenario cannot be satisfied.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum Impossibility {
    /// ‖γ_F − γ_I‖ > N V_max σ_t.
    Unreachable {
        /// ‖γ_F − γ_I‖ [m].
        distance_m: f64,
        /// N V_max σ_t [m].
        max_travel_m: f64,
    },
    /// The keep-out zones leave no way from the start to the end within N V_max σ_t.
    KeepOut {
        /// The shortest way around the zones [m] (docs/model.md §14); `None` when the
        /// zones wall the end off.
        around_m: Option<f64>,
        /// N V_max σ_t [m].
        max_travel_m: f64,
    },
    /// Even at the most economical speed, flying costs more than the most that can be
    /// harvested.
    Energy {
        /// N σ_t κ min_V P_fly(V) [J].
        min_consumed_j: f64,
        /// N ω0 μ σ_t P_WPT / d_min^α [J].
        max_harvest_j: f64,
        /// The P_WPT at which the two bounds meet [W].
        p_wpt_needed_w: f64,
        /// The speed of least power [m/s].
        min_power_speed_mps: f64,
        /// The power at that speed [W].
        min_power_w: f64,
    },
    /// The demand exceeds an upper bound on the delivered bits.
    Demand {
        /// ξ [bit].
        demand_bits: f64,
        /// min(N σ_t R_d,max, τξ + N σ_t R_u,max) [bit].
        max_delivered_bits: f64,
    },
}

impl std::fmt::Display for Impossibility {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Impossibility::Unreachable { distance_m, max_travel_m } => write!(
                f,
                "the end is unreachable: it lies {distance_m:.3} m from the start, but N V_max σ_t allows only {max_travel_m:.3} m"
            ),
            Impossibility::KeepOut { around_m: None, max_travel_m } => write!(
                f,
                "the keep-out zones wall the end off: no path from the start reaches it (N V_max σ_t = {max_travel_m:.3} m)"
            ),
            Impossibility::KeepOut { around_m: Some(around), max_travel_m } => write!(
                f,
                "the end is out of reach around the keep-out zones: the shortest way around them is {around:.3} m \
                 (to within {:.2} %), but N V_max σ_t allows only {max_travel_m:.3} m",
                100.0 * AROUND_TOLERANCE
            ),
            Impossibility::Energy {
                min_consumed_j,
                max_harvest_j,
                p_wpt_needed_w,
                min_power_speed_mps,
                min_power_w,
            } => write!(
                f,
                "energy can never balance: flying needs at least {min_consumed_j:.6e} J (propulsion {min_power_w:.3} W at its most economical speed {min_power_speed_mps:.2} m/s, times κ), \
                 but at most {max_harvest_j:.6e} J can be harvested (every slot charging at the closest possible distance); \
                 power.p_wpt_w would have to be at least {p_wpt_needed_w:.6e} W ({:.2} dBW)",
                10.0 * p_wpt_needed_w.log10()
            ),
            Impossibility::Demand { demand_bits, max_delivered_bits } => write!(
                f,
                "the demand of {demand_bits:.6e} bit is out of reach: at most {max_delivered_bits:.6e} bit can be delivered"
            ),
        }
    }
}

impl Model {
    /// Every impossibility the bounds prove; empty when none is found (which does not
    /// prove the scenario feasible).
    pub fn diagnose(&self) -> Vec<Impossibility> {
        let s = self.scenario();
        let g = &s.geometry;
        let n = self.slots() as f64;
        let slot = s.time.slot_s;
        let mut found = Vec::new();

        let distance_m = ((g.end[0] - g.start[0]).powi(2) + (g.end[1] - g.start[1]).powi(2)).sqrt();
        let max_travel_m = n * self.step_max();
        if distance_m > max_travel_m {
            found.push(Impossibility::Unreachable { distance_m, max_travel_m });
        } else if !self.keep_out().is_empty() {
            match self.shortest_path_around_zones() {
                None => found.push(Impossibility::KeepOut { around_m: None, max_travel_m }),
                // The way found is at most AROUND_TOLERANCE longer than the shortest.
                Some(around) if around > max_travel_m * (1.0 + AROUND_TOLERANCE) => {
                    found.push(Impossibility::KeepOut { around_m: Some(around), max_travel_m })
                }
                Some(_) => {}
            }
        }

        // The closest the UAV can come to a ground node: its projection clamped to the area.
        let closest = |node: [f64; 3]| {
            let x = node[0].clamp(g.area_x[0], g.area_x[1]);
            let y = node[1].clamp(g.area_y[0], g.area_y[1]);
            [x, y]
        };
        let (min_power_speed_mps, min_power_w) = self.rotor().min_power(g.v_max_mps);
        let min_consumed_j = n * slot * s.propulsion.energy_scale * min_power_w;
        let at_gbs = self.slot(closest(g.gbs), closest(g.gbs), 0.0);
        let max_harvest_j = n * at_gbs.e_harvest;
        if min_consumed_j > max_harvest_j {
            found.push(Impossibility::Energy {
                min_consumed_j,
                max_harvest_j,
                p_wpt_needed_w: s.power.p_wpt_w * min_consumed_j / max_harvest_j,
                min_power_speed_mps,
                min_power_w,
            });
        }

        // Rates are largest at ζ = 1 (hovering) and at the closest distances; the two
        // distances of R_d are bounded independently.
        let gain_su = self.path_gain(self.dist_sq(closest(g.gbs), g.gbs));
        let gain_du = self.path_gain(self.dist_sq(closest(g.user), g.user));
        let (snr_u, snr_d) = self.snrs(gain_su, gain_du, 1.0);
        let max_delivered_bits = (n * self.bits_per_slot(snr_d))
            .min(s.link.cache_fraction * s.link.demand_bits + n * self.bits_per_slot(snr_u));
        if s.link.demand_bits > max_delivered_bits * (1.0 + 1e-12) {
            found.push(Impossibility::Demand { demand_bits: s.link.demand_bits, max_delivered_bits });
        }
        found
    }
}
