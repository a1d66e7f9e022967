//! The scenario: every parameter of the system model, its TOML form, the presets, and
//! validation.
//!
//! A scenario file names only what it changes; every other key keeps the value of the
//! base preset (`seed` for files). `--set KEY=VALUE` overrides go through the very same
//! path ([`ScenarioBuilder`]), so a key means the same thing wherever it is written.

use serde::{Deserialize, Serialize};
use std::fmt;

use crate::units;

/// Time discretization.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Time {
    /// Flight time T [s].
    pub flight_s: f64,
    /// Slot length σ_t [s].
    pub slot_s: f64,
}

/// A keep-out zone: a disc on the ground, an infinite-height cylinder at the flight
/// altitude, which no segment of the trajectory may enter (docs/model.md §14).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct KeepOut {
    /// c_k, the centre [x, y] [m].
    pub center: [f64; 2],
    /// r_k, the radius [m] (0: the zone is a point).
    pub radius_m: f64,
}

impl KeepOut {
    /// ‖p − c_k‖ − r_k: how far the point is outside the zone [m] (negative inside).
    pub fn clearance_of_point(&self, p: [f64; 2]) -> f64 {
        (p[0] - self.center[0]).hypot(p[1] - self.center[1]) - self.radius_m
    }

    /// clear_{n,k}: the distance from the centre to the closest point of the straight
    /// segment from `a` to `b`, less the radius [m] (negative when the segment enters).
    pub fn clearance(&self, a: [f64; 2], b: [f64; 2]) -> f64 {
        self.clearance_of_point(self.closest(a, b))
    }

    /// The point of segment [a, b] closest to the centre: a + t* (b − a), t* the
    /// projection clamped to [0, 1] (a for a point segment).
    fn closest(&self, a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
        let d = [b[0] - a[0], b[1] - a[1]];
        let len2 = d[0] * d[0] + d[1] * d[1];
        let t = if len2 > 0.0 {
            (((self.center[0] - a[0]) * d[0] + (self.center[1] - a[1]) * d[1]) / len2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        [a[0] + t * d[0], a[1] + t * d[1]]
    }

    /// The direction to move segment [a, b] out of the zone by, within the box
    /// [lo, hi]: [`KeepOut::away`] when the segment is clear (so a clear segment's
    /// half-plane holds it) or when that half-plane meets the box; otherwise its opposite,
    /// when that half-plane (x − c_k)·u ≥ r_k meets the box: a zone on the area's edge is
    /// passed on its inner side. (Not the directions in between: the segments on either
    /// side of a waypoint would ask for half-planes that exclude each other.)
    pub fn escape(&self, a: [f64; 2], b: [f64; 2], lo: [f64; 2], hi: [f64; 2]) -> [f64; 2] {
        let u = self.away(a, b);
        if self.clearance(a, b) >= 0.0 {
            return u;
        }
        let reach = |u: [f64; 2]| {
            // The box's farthest extent along u, from the centre.
            let x = if u[0] >= 0.0 { hi[0] } else { lo[0] };
            let y = if u[1] >= 0.0 { hi[1] } else { lo[1] };
            (x - self.center[0]) * u[0] + (y - self.center[1]) * u[1]
        };
        let opposite = [-u[0], -u[1]];
        if reach(u) <= self.radius_m && reach(opposite) > self.radius_m { opposite } else { u }
    }

    /// The unit direction from the centre to the closest point of segment [a, b]:
    /// every point x of the segment has (x − c_k)·u ≥ ‖closest − c_k‖, so the half-plane
    /// (x − c_k)·u ≥ r_k holding both ends keeps the whole segment clear (the SCA
    /// restriction and the repair's push). Perpendicular to the segment when the centre
    /// lies on it, +x for a point segment on the centre.
    pub fn away(&self, a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
        let p = self.closest(a, b);
        let away = [p[0] - self.center[0], p[1] - self.center[1]];
        let norm = away[0].hypot(away[1]);
        let d = [b[0] - a[0], b[1] - a[1]];
        let len = d[0].hypot(d[1]);
        if norm > 1e-12 * (1.0 + self.radius_m) {
            [away[0] / norm, away[1] / norm]
        } else if len > 0.0 {
            [-d[1] / len, d[0] / len]
        } else {
            [1.0, 0.0]
        }
    }
}

/// The most keep-out zones a scenario may have (every evaluation checks each segment
/// against each zone).
pub const MAX_KEEP_OUT: usize = 64;

/// Positions, altitude, speed limit and area.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Geometry {
    /// Flight altitude H [m].
    pub altitude_m: f64,
    /// Maximum speed V_max [m/s].
    pub v_max_mps: f64,
    /// Ground base station ψ_s [m].
    pub gbs: [f64; 3],
    /// End user ψ_d [m].
    pub user: [f64; 3],
    /// Start γ_I (at altitude H) [m].
    pub start: [f64; 2],
    /// End γ_F (at altitude H) [m].
    pub end: [f64; 2],
    /// [min, max] x of the free waypoints [m].
    pub area_x: [f64; 2],
    /// [min, max] y of the free waypoints [m].
    pub area_y: [f64; 2],
    /// Keep-out zones (none in the seed's model).
    pub keep_out: Vec<KeepOut>,
}

/// Which Doppler correlation factor ζ the channel uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Doppler {
    /// ζ = J0(x)², as the seed writes it.
    #[serde(rename = "j0-squared")]
    J0Squared,
    /// ζ = J0(x), the Jakes correlation itself.
    #[serde(rename = "j0")]
    J0,
    /// ζ = 1: no Doppler degradation.
    #[serde(rename = "none")]
    None,
}

/// Channel and noise.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Channel {
    /// Channel power gain at 1 m, ω0.
    pub omega0: f64,
    /// Path-loss exponent α.
    pub alpha: f64,
    /// Bandwidth B [Hz].
    pub bandwidth_hz: f64,
    /// Carrier frequency f_0 [Hz].
    pub carrier_hz: f64,
    /// Sampling period T_b [s].
    pub sampling_s: f64,
    /// Form of the Doppler factor ζ.
    pub doppler: Doppler,
    /// σ_u² [W].
    #[serde(deserialize_with = "units::power")]
    pub noise_u_w: f64,
    /// σ_d² [W].
    #[serde(deserialize_with = "units::power")]
    pub noise_d_w: f64,
    /// σ_n² [W].
    #[serde(deserialize_with = "units::power")]
    pub noise_n_w: f64,
}

/// Transmit, charging and circuit powers.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Power {
    /// P_WPT, the GBS's charging power [W].
    #[serde(deserialize_with = "units::power")]
    pub p_wpt_w: f64,
    /// P_s, the GBS's transmit power [W].
    #[serde(deserialize_with = "units::power")]
    pub p_s_w: f64,
    /// P_u, the UAV's cache transmit power [W].
    #[serde(deserialize_with = "units::power")]
    pub p_u_w: f64,
    /// P_b, the backscatter circuit power [W].
    #[serde(deserialize_with = "units::power")]
    pub p_b_w: f64,
    /// Energy harvesting efficiency μ.
    pub harvest_efficiency: f64,
}

/// Which energy constraint applies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum EnergyForm {
    /// Σ E_h ≥ Σ E_con over the whole flight, as the seed.
    #[serde(rename = "total")]
    Total,
    /// Σ_{i≤n} (E_h − E_con) ≥ 0 for every n, Tran's causal form.
    #[serde(rename = "causal")]
    Causal,
}

/// Backscatter, cache and demand.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Link {
    /// Backscatter coefficient η.
    pub backscatter_coeff: f64,
    /// Cached fraction τ of the demanded content.
    pub cache_fraction: f64,
    /// Demand ξ [bit].
    pub demand_bits: f64,
    /// Form of the energy constraint.
    pub energy: EnergyForm,
}

/// How λ1 (the blade-profile speed term) is written.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Lambda1 {
    /// 3 / U_tip², Zeng's eq. 12.
    #[serde(rename = "zeng")]
    Zeng,
    /// 3 σ_t / U_tip², as the seed prints it.
    #[serde(rename = "seed")]
    Seed,
}

/// Rotary-wing propulsion parameters (Zeng, Xu, Zhang, IEEE TWC 2019, Table I names).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Propulsion {
    /// Aircraft weight W [N].
    pub weight_n: f64,
    /// Air density ρ [kg/m³].
    pub air_density: f64,
    /// Rotor radius R [m].
    pub rotor_radius_m: f64,
    /// Rotor disc area A [m²].
    pub disc_area_m2: f64,
    /// Blade angular velocity Ω [rad/s].
    pub blade_angular_velocity: f64,
    /// Rotor solidity s.
    pub solidity: f64,
    /// Fuselage drag ratio d0.
    pub fuselage_drag_ratio: f64,
    /// Incremental correction factor to induced power k.
    pub induced_correction: f64,
    /// Profile drag coefficient δ_p.
    pub profile_drag: f64,
    /// κ: the factor applied to propulsion energy (see docs/model.md §7 R1).
    pub energy_scale: f64,
    /// Form of λ1.
    pub lambda1: Lambda1,
}

/// Every parameter of the system model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct Scenario {
    /// Time discretization.
    pub time: Time,
    /// Positions and limits.
    pub geometry: Geometry,
    /// Channel and noise.
    pub channel: Channel,
    /// Powers.
    pub power: Power,
    /// Backscatter, cache and demand.
    pub link: Link,
    /// Propulsion.
    pub propulsion: Propulsion,
}

impl Default for Time {
    fn default() -> Self {
        Time { flight_s: 20.0, slot_s: 0.5 }
    }
}

impl Default for Geometry {
    fn default() -> Self {
        Geometry {
            altitude_m: 10.0,
            v_max_mps: 20.0,
            gbs: [5.0, 0.0, 0.0],
            user: [15.0, 0.0, 0.0],
            start: [0.0, 10.0],
            end: [20.0, 10.0],
            area_x: [0.0, 20.0],
            area_y: [0.0, 10.0],
            keep_out: Vec::new(),
        }
    }
}

impl Default for Channel {
    fn default() -> Self {
        Channel {
            omega0: 1e-3,
            alpha: 2.2,
            bandwidth_hz: 1e6,
            carrier_hz: 2e9,
            sampling_s: 1e-3,
            doppler: Doppler::J0Squared,
            noise_u_w: 1e-9,
            noise_d_w: 1e-9,
            noise_n_w: 1e-9,
        }
    }
}

impl Default for Power {
    fn default() -> Self {
        Power {
            p_wpt_w: 1e4,
            // 16 dBm
            p_s_w: 10f64.powf(1.6) * 1e-3,
            p_u_w: 5e-3,
            p_b_w: 1e-6,
            harvest_efficiency: 0.84,
        }
    }
}

impl Default for Link {
    fn default() -> Self {
        Link { backscatter_coeff: 0.5, cache_fraction: 0.5, demand_bits: 20e6, energy: EnergyForm::Total }
    }
}

impl Default for Propulsion {
    fn default() -> Self {
        Propulsion {
            weight_n: 0.5,
            air_density: 1.225,
            rotor_radius_m: 0.08,
            disc_area_m2: 0.8,
            blade_angular_velocity: 100.0,
            solidity: 0.05,
            fuselage_drag_ratio: 0.3775,
            induced_correction: 0.1,
            profile_drag: 0.012,
            energy_scale: 1e-3,
            lambda1: Lambda1::Zeng,
        }
    }
}

/// The names of the built-in presets.
pub const PRESETS: [&str; 2] = ["seed", "zeng-physical"];

/// Speed of light c [m/s].
pub const SPEED_OF_LIGHT: f64 = 299_792_458.0;

impl Channel {
    /// x per unit of speed, 2π f_0 T_b / c [s/m]: the Doppler argument x_i = 2π f_D^i T_b
    /// is this times V_i (M8, M9).
    pub fn doppler_x_per_speed(&self) -> f64 {
        2.0 * std::f64::consts::PI * self.carrier_hz / SPEED_OF_LIGHT * self.sampling_s
    }
}

impl Scenario {
    /// A built-in preset by name: `seed` (the default) or `zeng-physical`.
    pub fn preset(name: &str) -> Result<Scenario, ScenarioErrors> {
        match name {
            "seed" => Ok(Scenario::default()),
            "zeng-physical" => Ok(Scenario {
                propulsion: Propulsion {
                    weight_n: 20.0,
                    air_density: 1.225,
                    rotor_radius_m: 0.4,
                    disc_area_m2: 0.503,
                    blade_angular_velocity: 300.0,
                    solidity: 0.05,
                    fuselage_drag_ratio: 0.6,
                    induced_correction: 0.1,
                    profile_drag: 0.012,
                    energy_scale: 1.0,
                    lambda1: Lambda1::Zeng,
                },
                ..Scenario::default()
            }),
            other => {
                Err(ScenarioErrors::one("preset", format!("unknown preset `{other}` (known: {})", PRESETS.join(", "))))
            }
        }
    }

    /// Parses a scenario file over the `seed` preset and validates it.
    pub fn from_toml_str(text: &str) -> Result<Scenario, ScenarioErrors> {
        let mut b = ScenarioBuilder::new(Scenario::default());
        b.merge_toml_str(text)?;
        b.build()
    }

    /// Number of slots N = round(T / σ_t).
    pub fn slots(&self) -> usize {
        let n = (self.time.flight_s / self.time.slot_s).round();
        if n.is_finite() && n >= 0.0 { n as usize } else { 0 }
    }

    /// Every problem with the values, each naming its key and the reason. Empty when valid.
    pub fn problems(&self) -> Vec<ScenarioError> {
        let mut p = Problems::default();
        let t = &self.time;
        let g = &self.geometry;
        let c = &self.channel;
        let w = &self.power;
        let l = &self.link;
        let r = &self.propulsion;
        p.positive("time.flight_s", t.flight_s);
        p.positive("time.slot_s", t.slot_s);
        if t.flight_s.is_finite() && t.slot_s.is_finite() && t.slot_s > t.flight_s && t.flight_s > 0.0 {
            p.push("time.slot_s", format!("the slot ({} s) is longer than the flight ({} s)", t.slot_s, t.flight_s));
        } else if t.flight_s > 0.0 && t.slot_s > 0.0 && !(t.flight_s / t.slot_s).is_finite() {
            p.push("time.slot_s", "N = T / slot is beyond any number: at most 100000 slots are supported".to_string());
        } else if t.flight_s > 0.0 && t.slot_s > 0.0 && self.slots() == 0 {
            p.push("time.slot_s", "N = round(T / slot) is 0: no slot to plan".to_string());
        }
        let ratio = t.flight_s / t.slot_s;
        if ratio.is_finite() && self.slots() > 0 && (ratio - ratio.round()).abs() > 1e-9 * ratio {
            let (lo, hi) = (ratio.floor() * t.slot_s, ratio.ceil() * t.slot_s);
            p.push(
                "time.flight_s",
                format!(
                    "{} s is not a whole number of {} s slots (T / σ_t = {ratio}): use {lo} or {hi}",
                    t.flight_s, t.slot_s
                ),
            );
        }
        if self.slots() > 100_000 {
            p.push("time.slot_s", format!("N = {} slots is more than the supported 100000", self.slots()));
        }
        p.positive("geometry.altitude_m", g.altitude_m);
        p.positive("geometry.v_max_mps", g.v_max_mps);
        p.finite_all("geometry.gbs", &g.gbs);
        p.finite_all("geometry.user", &g.user);
        p.finite_all("geometry.start", &g.start);
        p.finite_all("geometry.end", &g.end);
        for (key, range) in [("geometry.area_x", g.area_x), ("geometry.area_y", g.area_y)] {
            if p.finite_all(key, &range) && range[0] > range[1] {
                p.push(key, format!("min {} is larger than max {}", range[0], range[1]));
            }
        }
        for (key, pt) in [("geometry.start", g.start), ("geometry.end", g.end)] {
            let inside = g.area_x[0] <= pt[0] && pt[0] <= g.area_x[1] && g.area_y[0] <= pt[1] && pt[1] <= g.area_y[1];
            if pt.iter().all(|v| v.is_finite()) && !inside {
                p.push(
                    key,
                    format!(
                        "({}, {}) lies outside the area x ∈ [{}, {}], y ∈ [{}, {}]",
                        pt[0], pt[1], g.area_x[0], g.area_x[1], g.area_y[0], g.area_y[1]
                    ),
                );
            }
        }
        if g.keep_out.len() > MAX_KEEP_OUT {
            p.push("geometry.keep_out", format!("{} zones, more than the supported {MAX_KEEP_OUT}", g.keep_out.len()));
        }
        for (k, zone) in g.keep_out.iter().enumerate().take(MAX_KEEP_OUT) {
            let key = format!("geometry.keep_out[{k}]");
            if !zone.center.iter().all(|v| v.is_finite()) {
                p.push(&key, format!("center {:?} is not finite", zone.center));
                continue;
            }
            if !(zone.radius_m.is_finite() && zone.radius_m >= 0.0) {
                p.push(&key, format!("radius_m {} must be a finite number ≥ 0", zone.radius_m));
                continue;
            }
            for (which, pt) in [("start", g.start), ("end", g.end)] {
                let clear = zone.clearance_of_point(pt);
                if pt.iter().all(|v| v.is_finite()) && clear < 0.0 {
                    p.push(
                        &key,
                        format!(
                            "the {which} ({}, {}) lies inside the zone (centre ({:?}, {:?}), radius {:?} m; {:.3} m inside)",
                            pt[0], pt[1], zone.center[0], zone.center[1], zone.radius_m, -clear
                        ),
                    );
                }
            }
        }
        for (key, node) in [("geometry.gbs", g.gbs), ("geometry.user", g.user)] {
            if node[2].is_finite() && g.altitude_m.is_finite() && node[2] >= g.altitude_m {
                p.push(key, format!("height {} m is not below the flight altitude {} m", node[2], g.altitude_m));
            }
        }
        p.positive("channel.omega0", c.omega0);
        p.positive("channel.alpha", c.alpha);
        p.positive("channel.bandwidth_hz", c.bandwidth_hz);
        p.non_negative("channel.carrier_hz", c.carrier_hz);
        p.non_negative("channel.sampling_s", c.sampling_s);
        // Finite inputs can still overflow the product (then a hovering slot's x would be
        // ∞ · 0, NaN).
        if c.carrier_hz.is_finite() && c.sampling_s.is_finite() && !c.doppler_x_per_speed().is_finite() {
            p.push(
                "channel.sampling_s",
                format!(
                    "{:?} s with carrier_hz = {:?} Hz overflows the Doppler argument 2π f_0 T_b V / c",
                    c.sampling_s, c.carrier_hz
                ),
            );
        }
        p.non_negative("channel.noise_u_w", c.noise_u_w);
        p.non_negative("channel.noise_d_w", c.noise_d_w);
        p.non_negative("channel.noise_n_w", c.noise_n_w);
        if c.noise_u_w == 0.0 && c.noise_n_w == 0.0 {
            p.push("channel.noise_u_w", "noise_u_w and noise_n_w are both 0: the uplink SNR would be infinite".into());
        }
        if c.noise_d_w == 0.0 && c.noise_n_w == 0.0 {
            p.push(
                "channel.noise_d_w",
                "noise_d_w and noise_n_w are both 0: the downlink SNR would be infinite".into(),
            );
        }
        p.non_negative("power.p_wpt_w", w.p_wpt_w);
        p.non_negative("power.p_s_w", w.p_s_w);
        p.non_negative("power.p_u_w", w.p_u_w);
        p.non_negative("power.p_b_w", w.p_b_w);
        p.fraction("power.harvest_efficiency", w.harvest_efficiency);
        p.fraction("link.backscatter_coeff", l.backscatter_coeff);
        p.fraction("link.cache_fraction", l.cache_fraction);
        p.non_negative("link.demand_bits", l.demand_bits);
        p.positive("propulsion.weight_n", r.weight_n);
        p.positive("propulsion.air_density", r.air_density);
        p.positive("propulsion.rotor_radius_m", r.rotor_radius_m);
        p.positive("propulsion.disc_area_m2", r.disc_area_m2);
        p.positive("propulsion.blade_angular_velocity", r.blade_angular_velocity);
        p.non_negative("propulsion.solidity", r.solidity);
        p.non_negative("propulsion.fuselage_drag_ratio", r.fuselage_drag_ratio);
        p.non_negative("propulsion.induced_correction", r.induced_correction);
        p.non_negative("propulsion.profile_drag", r.profile_drag);
        p.non_negative("propulsion.energy_scale", r.energy_scale);
        p.0
    }

    /// `Ok(())` when valid, otherwise every problem found.
    pub fn validate(&self) -> Result<(), ScenarioErrors> {
        let problems = self.problems();
        if problems.is_empty() { Ok(()) } else { Err(ScenarioErrors(problems)) }
    }

    /// This scenario as a TOML table (every key present).
    pub fn to_table(&self) -> toml::Table {
        toml::Table::try_from(self).expect("a scenario always serializes to a TOML table")
    }

    /// A complete TOML file of this scenario, each key preceded by a comment saying what
    /// it means.
    pub fn to_commented_toml(&self) -> String {
        let table = self.to_table();
        let mut out = String::from(
            "# skyisles scenario. Every key is optional: a missing key keeps the `seed` preset's value.\n\
             # Powers may be written in watts or as strings with a unit: \"40 dBW\", \"16 dBm\", \"5 mW\"\n\
             # (\"40 dB\" is read as dBW, as the paper writes it: docs/model.md R6).\n",
        );
        for (section, keys) in &table {
            out.push_str(&format!("\n[{section}]\n"));
            let keys = keys.as_table().expect("scenario sections are tables");
            for (key, value) in keys {
                let full = format!("{section}.{key}");
                if let Some(doc) = key_doc(&full) {
                    out.push_str(&format!("# {doc}\n"));
                }
                out.push_str(&format!("{key} = {value}\n"));
            }
        }
        out
    }

    /// Every key of the scenario, in `section.key` form.
    pub fn keys() -> Vec<String> {
        let table = Scenario::default().to_table();
        let mut keys = Vec::new();
        for (section, inner) in &table {
            for key in inner.as_table().expect("scenario sections are tables").keys() {
                keys.push(format!("{section}.{key}"));
            }
        }
        keys
    }
}

/// What each key means, for the commented TOML output.
fn key_doc(key: &str) -> Option<&'static str> {
    Some(match key {
        "time.flight_s" => "T, flight time [s]",
        "time.slot_s" => "σ_t, slot length [s]; N = round(T / σ_t)",
        "geometry.altitude_m" => "H, flight altitude [m]",
        "geometry.v_max_mps" => "V_max, maximum speed [m/s]",
        "geometry.gbs" => "ψ_s, ground base station (source and charger) [x, y, z] [m]",
        "geometry.user" => "ψ_d, end user [x, y, z] [m]",
        "geometry.start" => "γ_I, start [x, y] at altitude H [m]",
        "geometry.end" => "γ_F, end [x, y] at altitude H [m]",
        "geometry.area_x" => "[min, max] x of the free waypoints [m]",
        "geometry.area_y" => "[min, max] y of the free waypoints [m]",
        "geometry.keep_out" => {
            "keep-out zones, no segment may enter: [{ center = [x, y], radius_m = r }, …] or [[geometry.keep_out]] tables"
        }
        "channel.omega0" => "ω0, channel power gain at 1 m",
        "channel.alpha" => "α, path-loss exponent",
        "channel.bandwidth_hz" => "B, bandwidth [Hz]",
        "channel.carrier_hz" => "f_0, carrier frequency [Hz]",
        "channel.sampling_s" => "T_b, sampling period [s]",
        "channel.doppler" => "ζ form: \"j0-squared\" (ζ = J0(x)², the seed), \"j0\" (ζ = J0(x)), \"none\" (ζ = 1)",
        "channel.noise_u_w" => "σ_u², UAV receiver noise [W]",
        "channel.noise_d_w" => "σ_d², user receiver noise [W]",
        "channel.noise_n_w" => "σ_n², Doppler-induced noise power [W]",
        "power.p_wpt_w" => "P_WPT, charging power of the GBS [W]",
        "power.p_s_w" => "P_s, transmit power of the GBS [W]",
        "power.p_u_w" => "P_u, transmit power of the UAV's cache [W]",
        "power.p_b_w" => "P_b, backscatter circuit power [W]",
        "power.harvest_efficiency" => "μ, energy harvesting efficiency",
        "link.backscatter_coeff" => "η, backscatter coefficient",
        "link.cache_fraction" => "τ, cached fraction of the content",
        "link.demand_bits" => "ξ, demand [bit]",
        "link.energy" => {
            "energy constraint: \"total\" (Σ E_h ≥ Σ E_con, the seed) or \"causal\" (per-slot prefix sums)"
        }
        "propulsion.weight_n" => "W, aircraft weight [N]",
        "propulsion.air_density" => "ρ, air density [kg/m³]",
        "propulsion.rotor_radius_m" => "R, rotor radius [m]",
        "propulsion.disc_area_m2" => "A, rotor disc area [m²]",
        "propulsion.blade_angular_velocity" => "Ω, blade angular velocity [rad/s]",
        "propulsion.solidity" => "s, rotor solidity",
        "propulsion.fuselage_drag_ratio" => "d0, fuselage drag ratio",
        "propulsion.induced_correction" => "k, incremental correction factor to induced power",
        "propulsion.profile_drag" => "δ_p, profile drag coefficient",
        "propulsion.energy_scale" => {
            "κ, factor on propulsion energy (1e-3 reproduces the seed; see docs/model.md §7 R1)"
        }
        "propulsion.lambda1" => "λ1 form: \"zeng\" (3/U_tip²) or \"seed\" (3σ_t/U_tip²)",
        _ => return None,
    })
}

/// Builds a scenario from a base and layers of TOML (a file, then `--set` overrides),
/// so that every layer is parsed and validated the same way.
#[derive(Debug, Clone)]
pub struct ScenarioBuilder {
    base: toml::Table,
    table: toml::Table,
}

impl ScenarioBuilder {
    /// Starts from a base scenario (a preset).
    pub fn new(base: Scenario) -> Self {
        let base = base.to_table();
        ScenarioBuilder { table: base.clone(), base }
    }

    /// Merges a TOML document over the current values.
    pub fn merge_toml_str(&mut self, text: &str) -> Result<(), ScenarioErrors> {
        let layer: toml::Table = text
            .parse()
            .map_err(|e: toml::de::Error| ScenarioErrors::one("(file)", format!("not valid TOML: {}", e.message())))?;
        let mut unknown = Vec::new();
        merge(&mut self.table, layer, "", &mut unknown);
        if unknown.is_empty() { Ok(()) } else { Err(ScenarioErrors(unknown)) }
    }

    /// Applies one `KEY=VALUE` override. VALUE is read as a TOML value; text that is not
    /// one (e.g. `none`) is taken as a string.
    pub fn set(&mut self, assignment: &str) -> Result<(), ScenarioErrors> {
        let Some((key, value)) = assignment.split_once('=') else {
            return Err(ScenarioErrors::one(assignment, "expected KEY=VALUE, e.g. power.p_wpt_w=\"30 dBW\"".into()));
        };
        let key = key.trim();
        let value = value.trim();
        let parsed = match format!("v = {value}").parse::<toml::Table>() {
            Ok(mut t) => t.remove("v").expect("the key was just written"),
            Err(_) => toml::Value::String(value.trim_matches('"').to_string()),
        };
        let Some((section, name)) = key.split_once('.') else {
            return Err(ScenarioErrors::one(key, "unknown key: expected section.key, e.g. time.flight_s".into()));
        };
        if let Some((array, rest)) = name.split_once('[') {
            return self.set_element(key, section, array, rest, parsed);
        }
        let mut layer = toml::Table::new();
        let mut inner = toml::Table::new();
        inner.insert(name.to_string(), parsed);
        layer.insert(section.to_string(), toml::Value::Table(inner));
        let mut unknown = Vec::new();
        merge(&mut self.table, layer, "", &mut unknown);
        if unknown.is_empty() { Ok(()) } else { Err(ScenarioErrors(unknown)) }
    }

    /// `section.array[k].field = value`: one field of an element the array already has
    /// (a keep-out zone's radius, `geometry.keep_out[0].radius_m=3`).
    fn set_element(
        &mut self,
        key: &str,
        section: &str,
        array: &str,
        rest: &str,
        value: toml::Value,
    ) -> Result<(), ScenarioErrors> {
        let bad = |reason: String| Err(ScenarioErrors::one(key, reason));
        let Some((index, field)) = rest.split_once("].") else {
            return bad(format!("expected {section}.{array}[K].FIELD, e.g. geometry.keep_out[0].radius_m"));
        };
        let Ok(index) = index.parse::<usize>() else {
            return bad(format!("[{index}] is not an index (0, 1, …)"));
        };
        let Some(toml::Value::Array(elements)) = self.table.get_mut(section).and_then(|s| s.get_mut(array)) else {
            return bad(format!("unknown key: {section}.{array} is not a list"));
        };
        let count = elements.len();
        let Some(toml::Value::Table(element)) = elements.get_mut(index) else {
            return bad(format!("{section}.{array} has {count} entries, so [{index}] is none of them"));
        };
        if !element.contains_key(field) {
            return bad(format!(
                "unknown key `{field}` (known: {})",
                element.keys().cloned().collect::<Vec<_>>().join(", ")
            ));
        }
        element.insert(field.to_string(), value);
        Ok(())
    }

    /// The scenario, with every type and value problem reported.
    pub fn build(mut self) -> Result<Scenario, ScenarioErrors> {
        let mut errors = Vec::new();
        // Check key by key so that one bad key does not hide the others; a key of the
        // wrong type falls back to the base's value so the values can still be checked.
        let sections: Vec<String> = self.table.keys().cloned().collect();
        for section in sections {
            let keys: Vec<String> =
                self.table[&section].as_table().map(|t| t.keys().cloned().collect()).unwrap_or_default();
            for key in keys {
                let mut probe = self.base.clone();
                probe[section.as_str()][key.as_str()] = self.table[section.as_str()][key.as_str()].clone();
                if let Err(e) = probe.try_into::<Scenario>() {
                    errors.push(ScenarioError {
                        key: format!("{section}.{key}"),
                        reason: clean_serde_message(&e.to_string()),
                    });
                    self.table[section.as_str()][key.as_str()] = self.base[section.as_str()][key.as_str()].clone();
                }
            }
        }
        let scenario: Scenario = self
            .table
            .try_into()
            .map_err(|e: toml::de::Error| ScenarioErrors::one("(scenario)", clean_serde_message(&e.to_string())))?;
        errors.extend(scenario.problems());
        if errors.is_empty() { Ok(scenario) } else { Err(ScenarioErrors(errors)) }
    }
}

fn clean_serde_message(message: &str) -> String {
    let first = message.lines().find(|l| !l.trim().is_empty()).unwrap_or(message).trim();
    first.trim_start_matches("TOML parse error: ").to_string()
}

/// Merges `layer` into `base`, collecting keys that `base` does not have.
fn merge(base: &mut toml::Table, layer: toml::Table, prefix: &str, unknown: &mut Vec<ScenarioError>) {
    for (key, value) in layer {
        let full = if prefix.is_empty() { key.clone() } else { format!("{prefix}.{key}") };
        match (base.get_mut(&key), value) {
            (Some(toml::Value::Table(inner)), toml::Value::Table(layer_inner)) => {
                merge(inner, layer_inner, &full, unknown);
            }
            (Some(toml::Value::Table(_)), _) => {
                unknown.push(ScenarioError { key: full, reason: "is a section, not a value".into() });
            }
            (Some(slot), value) => *slot = value,
            (None, _) => {
                let reason = if prefix.is_empty() {
                    "unknown section (known: time, geometry, channel, power, link, propulsion)".to_string()
                } else {
                    "unknown key".to_string()
                };
                unknown.push(ScenarioError { key: full, reason });
            }
        }
    }
}

/// One problem with a scenario: the key and the reason.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ScenarioError {
    /// The key, `section.key`.
    pub key: String,
    /// Why it is wrong.
    pub reason: String,
}

/// Every problem found in a scenario.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ScenarioErrors(pub Vec<ScenarioError>);

impl ScenarioErrors {
    pub(crate) fn one(key: &str, reason: String) -> Self {
        ScenarioErrors(vec![ScenarioError { key: key.to_string(), reason }])
    }
}

impl fmt::Display for ScenarioErrors {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, e) in self.0.iter().enumerate() {
            if i > 0 {
                writeln!(f)?;
            }
            write!(f, "{}: {}", e.key, e.reason)?;
        }
        Ok(())
    }
}

impl std::error::Error for ScenarioErrors {}

#[derive(Default)]
struct Problems(Vec<ScenarioError>);

impl Problems {
    fn push(&mut self, key: &str, reason: String) {
        self.0.push(ScenarioError { key: key.to_string(), reason });
    }
    fn finite(&mut self, key: &str, v: f64) -> bool {
        if v.is_finite() {
            true
        } else {
            self.push(key, format!("{v} is not a finite number"));
            false
        }
    }
    fn finite_all(&mut self, key: &str, vs: &[f64]) -> bool {
        vs.iter().all(|&v| self.finite(key, v))
    }
    fn positive(&mut self, key: &str, v: f64) {
        if self.finite(key, v) && v <= 0.0 {
            self.push(key, format!("must be positive, got {v}"));
        }
    }
    fn non_negative(&mut self, key: &str, v: f64) {
        if self.finite(key, v) && v < 0.0 {
            self.push(key, format!("must not be negative, got {v}"));
        }
    }
    fn fraction(&mut self, key: &str, v: f64) {
        if self.finite(key, v) && !(0.0..=1.0).contains(&v) {
            self.push(key, format!("must lie in [0, 1], got {v}"));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_validate_and_seed_is_default() {
        for name in PRESETS {
            Scenario::preset(name).unwrap().validate().unwrap();
        }
        assert_eq!(Scenario::preset("seed").unwrap(), Scenario::default());
        assert_eq!(Scenario::default().slots(), 40);
        assert!(Scenario::preset("nope").is_err());
    }

    #[test]
    fn file_overrides_only_what_it_names_and_accepts_units() {
        let s = Scenario::from_toml_str("[power]\np_wpt_w = \"30 dBW\"\n[time]\nflight_s = 40").unwrap();
        assert!((s.power.p_wpt_w - 1e3).abs() < 1e-9);
        assert_eq!(s.slots(), 80);
        assert_eq!(s.geometry, Geometry::default());
    }

    #[test]
    fn every_problem_is_reported_with_its_key() {
        let text = "[power]\np_s_w = -1\n[time]\nflight_s = 1\nslot_s = 2\n[geometry]\nstart = [50, 0]\n";
        let err = Scenario::from_toml_str(text).unwrap_err();
        let keys: Vec<&str> = err.0.iter().map(|e| e.key.as_str()).collect();
        assert!(keys.contains(&"power.p_s_w"), "{err}");
        assert!(keys.contains(&"time.slot_s"), "{err}");
        assert!(keys.contains(&"geometry.start"), "{err}");
    }

    #[test]
    fn a_flight_beyond_any_slot_count_is_named_as_such() {
        let err = Scenario::from_toml_str("[time]\nflight_s = 1e308\nslot_s = 0.5\n").unwrap_err();
        assert_eq!(err.0.len(), 1, "{err}");
        assert_eq!(err.0[0].key, "time.slot_s");
        assert!(err.0[0].reason.contains("at most 100000 slots"), "{err}");
    }

    #[test]
    fn unknown_keys_and_bad_enums_are_named() {
        let err = Scenario::from_toml_str("[power]\np_wpt = 3\n[radio]\nx = 1").unwrap_err();
        assert_eq!(err.0.len(), 2, "{err}");
        assert_eq!(err.0[0].key, "power.p_wpt");
        assert_eq!(err.0[1].key, "radio");
        let err = Scenario::from_toml_str("[channel]\nsampling_s = 1e308").unwrap_err();
        assert_eq!(err.0[0].key, "channel.sampling_s");
        assert!(err.0[0].reason.contains("overflows"), "{}", err.0[0].reason);
        Scenario::from_toml_str("[channel]\nsampling_s = 1e290").unwrap();
        let err = Scenario::from_toml_str("[channel]\ndoppler = \"bessel\"").unwrap_err();
        assert_eq!(err.0[0].key, "channel.doppler");
        assert!(err.to_string().contains("j0-squared"), "{err}");
        let err = Scenario::from_toml_str("[power]\np_u_w = \"5 mV\"").unwrap_err();
        assert!(err.to_string().contains("unknown power unit"), "{err}");
        let err = Scenario::from_toml_str("[time]\nflight_s = nan").unwrap_err();
        assert_eq!(err.0[0].key, "time.flight_s", "{err}");
    }

    #[test]
    fn set_parses_like_the_file() {
        let mut b = ScenarioBuilder::new(Scenario::default());
        b.set("power.p_wpt_w=\"30 dBW\"").unwrap();
        b.set("channel.doppler=none").unwrap();
        b.set("geometry.gbs=[1, 2, 0]").unwrap();
        let s = b.build().unwrap();
        assert!((s.power.p_wpt_w - 1e3).abs() < 1e-9);
        assert_eq!(s.channel.doppler, Doppler::None);
        assert_eq!(s.geometry.gbs, [1.0, 2.0, 0.0]);
        let mut b = ScenarioBuilder::new(Scenario::default());
        assert_eq!(b.set("power.nope=3").unwrap_err().0[0].key, "power.nope");
        assert!(b.set("no-equals").is_err());
    }

    #[test]
    fn commented_toml_round_trips() {
        for name in PRESETS {
            let s = Scenario::preset(name).unwrap();
            let text = s.to_commented_toml();
            assert!(text.contains("# P_WPT"));
            let mut b = ScenarioBuilder::new(Scenario::default());
            b.merge_toml_str(&text).unwrap();
            assert_eq!(b.build().unwrap(), s);
        }
        assert_eq!(Scenario::keys().len(), 40);
        assert!(Scenario::keys().iter().all(|k| key_doc(k).is_some()));
    }

    #[test]
    fn keep_out_zones_are_read_from_tables_and_overrides_and_checked() {
        let file = "[[geometry.keep_out]]\ncenter = [10, 3]\nradius_m = 2.5\n\n[[geometry.keep_out]]\ncenter = [4.0, 6.0]\nradius_m = 1\n";
        let s = Scenario::from_toml_str(file).unwrap();
        let zones = [KeepOut { center: [10.0, 3.0], radius_m: 2.5 }, KeepOut { center: [4.0, 6.0], radius_m: 1.0 }];
        assert_eq!(s.geometry.keep_out, zones);
        // The commented file of a scenario with zones reads back as the scenario.
        let mut b = ScenarioBuilder::new(Scenario::default());
        b.merge_toml_str(&s.to_commented_toml()).unwrap();
        assert_eq!(b.build().unwrap(), s);
        let mut b = ScenarioBuilder::new(Scenario::default());
        b.set("geometry.keep_out=[{center = [10, 3], radius_m = 2.5}]").unwrap();
        assert_eq!(b.build().unwrap().geometry.keep_out, zones[..1]);
        // A start inside a zone, a bad radius and an unknown key are refused, each naming
        // the zone.
        for (set, key, reason) in [
            (
                "geometry.keep_out=[{center = [1, 9], radius_m = 2}]",
                "geometry.keep_out[0]",
                "the start (0, 10) lies inside",
            ),
            (
                "geometry.keep_out=[{center = [5, 5], radius_m = 1}, {center = [20, 9], radius_m = 1.5}]",
                "geometry.keep_out[1]",
                "the end (20, 10) lies inside",
            ),
            ("geometry.keep_out=[{center = [5, 5], radius_m = -1}]", "geometry.keep_out[0]", "finite number ≥ 0"),
            ("geometry.keep_out=[{center = [5, 5], r = 1}]", "geometry.keep_out", "unknown field"),
        ] {
            let mut b = ScenarioBuilder::new(Scenario::default());
            b.set(set).unwrap();
            let e = b.build().unwrap_err();
            assert!(e.0.iter().any(|e| e.key == key && e.reason.contains(reason)), "{set}: {e}");
        }
        // One field of a zone, as an experiment sweeps it.
        let mut b = ScenarioBuilder::new(Scenario::default());
        b.set("geometry.keep_out=[{center = [10, 3], radius_m = 2.5}, {center = [4, 6], radius_m = 1}]").unwrap();
        b.set("geometry.keep_out[1].radius_m=0.5").unwrap();
        assert_eq!(b.build().unwrap().geometry.keep_out[1], KeepOut { center: [4.0, 6.0], radius_m: 0.5 });
        for (set, reason) in [
            ("geometry.keep_out[2].radius_m=1", "has 0 entries"),
            ("geometry.keep_out[x].radius_m=1", "not an index"),
            ("geometry.area_x[0].radius_m=1", "has 2 entries, so [0] is none"),
            ("geometry.keep_out[0]=1", "expected geometry.keep_out[K].FIELD"),
        ] {
            let e = ScenarioBuilder::new(Scenario::default()).set(set).unwrap_err();
            assert!(e.0[0].reason.contains(reason), "{set}: {e}");
        }
        // A flight time that is not a whole number of slots is refused, naming both neighbours.
        let mut b = ScenarioBuilder::new(Scenario::default());
        b.set("time.flight_s=21.3").unwrap();
        let e = b.build().unwrap_err();
        assert!(e.0.iter().any(|e| e.key == "time.flight_s" && e.reason.contains("use 21 or 21.5")), "{e}");
        // On the boundary is allowed.
        let mut b = ScenarioBuilder::new(Scenario::default());
        b.set("geometry.keep_out=[{center = [0, 8], radius_m = 2}]").unwrap();
        assert!(b.build().is_ok());
    }
}
