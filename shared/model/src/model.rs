//! The exact evaluation of a solution: per-slot quantities, the objective (delivered
//! bits) and the four constraint slacks of problem P1 (docs/model.md §4, §5).
//!
//! [`Model`] holds the scenario's constants, combined once; [`Model::slot`] is the only
//! place the per-slot formulas are written. The allocation-free [`Model::fitness`] (the
//! algorithms' hot path) and the full [`Model::evaluate`] report both go through it.

use serde::{Deserialize, Serialize};

use crate::bessel::{self, j0};
use crate::fastmath;
use crate::propulsion::RotorPower;
use crate::scenario::{Doppler, EnergyForm, Scenario, ScenarioErrors};
use crate::solution::{ENDPOINT_TOLERANCE_M, Solution, SolutionError};

/// Euler–Mascheroni constant E of the SNR expressions.
pub const EULER_GAMMA: f64 = 0.577_215_664_9;
/// Speed of light c [m/s].
pub const SPEED_OF_LIGHT: f64 = 299_792_458.0;
/// Below this SNR the bits use ln_1p instead of ln(1 + SNR).
const LN1P_BELOW: f64 = 1e-3;
/// Relative tolerance on each slack for feasibility.
pub const FEASIBILITY_TOLERANCE: f64 = 1e-9;

/// The quantities of one slot (docs/model.md §4).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Slot {
    /// V_i [m/s].
    pub speed: f64,
    /// Δ_i [m].
    pub step: f64,
    /// d_su^i [m].
    pub d_su: f64,
    /// d_du^i [m].
    pub d_du: f64,
    /// ζ_i.
    pub zeta: f64,
    /// R_u^i [bit/s].
    pub rate_u: f64,
    /// R_d^i [bit/s].
    pub rate_d: f64,
    /// D_u^i [bit].
    pub bits_u: f64,
    /// D_d^i [bit].
    pub bits_d: f64,
    /// E_h^i [J].
    pub e_harvest: f64,
    /// E_fly^i [J].
    pub e_fly: f64,
    /// E_back^i [J].
    pub e_back: f64,
    /// E_cach^i [J].
    pub e_cache: f64,
}

impl Slot {
    /// E_con^i = E_fly^i + E_back^i + E_cach^i [J].
    #[inline]
    pub fn e_consumed(&self) -> f64 {
        self.e_fly + self.e_back + self.e_cache
    }
}

/// The four slacks of P1; each must be ≥ 0 (up to the tolerance) for feasibility.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Slacks {
    /// τξ + Σ D_u − Σ D_d [bit] (eq. 20).
    pub relay: f64,
    /// Σ D_d − ξ [bit] (eq. 21).
    pub demand: f64,
    /// Σ E_h − Σ E_con, or its causal form [J] (eq. 22).
    pub energy: f64,
    /// min_i (V_max σ_t − Δ_i) [m] (eq. 23).
    pub speed: f64,
}

/// What the algorithms need of one evaluation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fitness {
    /// Σ D_d [bit].
    pub delivered_bits: f64,
    /// The slacks.
    pub slack: Slacks,
    /// Σ over the slacks of max(0, −slack / scale): 0 when every constraint holds.
    pub violation: f64,
    /// Every slack ≥ −tolerance × scale.
    pub feasible: bool,
}

impl Fitness {
    /// The seed's fitness, to minimize: −Mbit when feasible, −1 otherwise.
    #[inline]
    pub fn paper(&self) -> f64 {
        if self.feasible { -self.delivered_bits * 1e-6 } else { -1.0 }
    }
}

/// Per-slot arrays of a report, each of length N.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct SlotTable {
    /// V_i [m/s].
    pub speed_mps: Vec<f64>,
    /// d_su^i [m].
    pub d_su_m: Vec<f64>,
    /// d_du^i [m].
    pub d_du_m: Vec<f64>,
    /// ζ_i.
    pub zeta: Vec<f64>,
    /// δ_i.
    pub delta: Vec<f64>,
    /// R_u^i [bit/s].
    pub rate_u_bps: Vec<f64>,
    /// R_d^i [bit/s].
    pub rate_d_bps: Vec<f64>,
    /// D_u^i [bit].
    pub bits_u: Vec<f64>,
    /// D_d^i [bit].
    pub bits_d: Vec<f64>,
    /// E_h^i [J].
    pub e_harvest_j: Vec<f64>,
    /// E_fly^i [J].
    pub e_fly_j: Vec<f64>,
    /// E_back^i [J].
    pub e_back_j: Vec<f64>,
    /// E_cach^i [J].
    pub e_cache_j: Vec<f64>,
}

/// Totals over the flight.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct Totals {
    /// Σ D_u [bit].
    pub bits_u: f64,
    /// Σ D_d [bit].
    pub bits_d: f64,
    /// Σ E_h [J].
    pub e_harvest_j: f64,
    /// Σ E_con [J].
    pub e_consumed_j: f64,
    /// Σ E_fly [J].
    pub e_fly_j: f64,
}

/// The evaluation report of a solution (`skyisles evaluate --json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Report {
    /// Σ D_d [bit], the objective.
    pub delivered_bits: f64,
    /// Σ D_d [Mbit].
    pub delivered_mbit: f64,
    /// Every slack within tolerance.
    pub feasible: bool,
    /// Total normalized constraint violation (0 when feasible).
    pub violation: f64,
    /// The slacks.
    pub slack: Slacks,
    /// The scale each slack's tolerance is relative to.
    pub slack_scale: Slacks,
    /// Totals.
    pub totals: Totals,
    /// Per-slot arrays.
    pub slots: SlotTable,
}

/// Running sums over the slots.
#[derive(Debug, Clone, Copy)]
struct Acc {
    totals: Totals,
    min_step_slack: f64,
    energy_balance: f64,
    min_energy_prefix: f64,
}

impl Acc {
    fn new() -> Self {
        Acc {
            totals: Totals::default(),
            min_step_slack: f64::INFINITY,
            energy_balance: 0.0,
            min_energy_prefix: f64::INFINITY,
        }
    }

    #[inline(always)]
    fn add(&mut self, s: &Slot, step_max: f64) {
        self.add_parts(&Lanes::of(s), 0, step_max);
    }

    /// Adds lane `k` of a batch; the order of the additions is that of [`Acc::add`], so
    /// the batched and the per-slot paths give the same bits.
    #[inline(always)]
    fn add_parts(&mut self, l: &Lanes, k: usize, step_max: f64) {
        self.totals.bits_u += l.bits_u[k];
        self.totals.bits_d += l.bits_d[k];
        self.totals.e_harvest_j += l.e_harvest[k];
        self.totals.e_consumed_j += l.e_consumed[k];
        self.totals.e_fly_j += l.e_fly[k];
        self.min_step_slack = self.min_step_slack.min(step_max - l.step[k]);
        self.energy_balance += l.e_harvest[k] - l.e_consumed[k];
        self.min_energy_prefix = self.min_energy_prefix.min(self.energy_balance);
    }
}

/// What the exact split needs of slot i ([`Model::slots_extremes`]): its bits and flight
/// energy at δ = 1, and its harvest at δ = 0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Extremes {
    /// D_u^i at δ = 1 [bit].
    pub bits_u: f64,
    /// D_d^i at δ = 1 [bit].
    pub bits_d: f64,
    /// E_f^i [J].
    pub e_fly: f64,
    /// E_h^i at δ = 0 [J].
    pub harvest: f64,
}

/// Slots evaluated together by [`Model::fitness`]: short enough to live on the stack,
/// long enough for the compiler to vectorize the per-slot arithmetic across them.
const LANES: usize = 8;

/// The per-slot values the totals need, for a batch of slots (structure of arrays).
#[derive(Debug, Clone, Copy, Default)]
struct Lanes {
    step: [f64; LANES],
    bits_u: [f64; LANES],
    bits_d: [f64; LANES],
    e_harvest: [f64; LANES],
    e_fly: [f64; LANES],
    e_consumed: [f64; LANES],
    /// Non-zero where the batch's fast forms do not apply (see [`Model::slot_with`]).
    exact: [f64; LANES],
}

impl Lanes {
    #[inline(always)]
    fn of(s: &Slot) -> Self {
        let mut l = Lanes::default();
        l.set(0, s);
        l
    }

    #[inline(always)]
    fn set(&mut self, k: usize, s: &Slot) {
        self.step[k] = s.step;
        self.bits_u[k] = s.bits_u;
        self.bits_d[k] = s.bits_d;
        self.e_harvest[k] = s.e_harvest;
        self.e_fly[k] = s.e_fly;
        self.e_consumed[k] = s.e_consumed();
    }
}

/// A validated scenario with its constants combined for fast evaluation.
#[derive(Debug, Clone)]
pub struct Model {
    scenario: Scenario,
    n: usize,
    slot_s: f64,
    step_max: f64,
    start: [f64; 2],
    end: [f64; 2],
    area_lo: [f64; 2],
    area_width: [f64; 2],
    gbs: [f64; 3],
    user: [f64; 3],
    altitude: f64,
    half_alpha: f64,
    snr_u: f64,
    snr_d_backscatter: f64,
    snr_d_cache: f64,
    doppler_x_per_speed: f64,
    doppler: Doppler,
    noise_u: f64,
    noise_d: f64,
    noise_n: f64,
    noise_n_sq: f64,
    bits_per_rate: f64,
    harvest: f64,
    fly: f64,
    rotor: RotorPower,
    e_back: f64,
    e_cache: f64,
    relay_base: f64,
    demand: f64,
    demand_scale: f64,
    energy: EnergyForm,
}

impl Model {
    /// Validates the scenario and combines its constants.
    pub fn new(scenario: &Scenario) -> Result<Model, ScenarioErrors> {
        scenario.validate()?;
        let s = scenario;
        let g = &s.geometry;
        let c = &s.channel;
        let p = &s.power;
        let l = &s.link;
        let slot_s = s.time.slot_s;
        let gain = (-EULER_GAMMA).exp() * c.omega0;
        let cached_power = if l.cache_fraction > 0.0 { p.p_u_w } else { 0.0 };
        Ok(Model {
            scenario: *s,
            n: s.slots(),
            slot_s,
            step_max: g.v_max_mps * slot_s,
            start: g.start,
            end: g.end,
            area_lo: [g.area_x[0], g.area_y[0]],
            area_width: [g.area_x[1] - g.area_x[0], g.area_y[1] - g.area_y[0]],
            gbs: g.gbs,
            user: g.user,
            altitude: g.altitude_m,
            half_alpha: 0.5 * c.alpha,
            snr_u: gain * p.p_s_w,
            snr_d_backscatter: gain * l.backscatter_coeff * c.omega0 * p.p_s_w,
            snr_d_cache: gain * cached_power,
            doppler_x_per_speed: 2.0 * std::f64::consts::PI * c.carrier_hz / SPEED_OF_LIGHT * c.sampling_s,
            doppler: c.doppler,
            noise_u: c.noise_u_w,
            noise_d: c.noise_d_w,
            noise_n: c.noise_n_w,
            noise_n_sq: c.noise_n_w * c.noise_n_w,
            bits_per_rate: slot_s * c.bandwidth_hz * std::f64::consts::LOG2_E,
            harvest: c.omega0 * p.harvest_efficiency * slot_s * p.p_wpt_w,
            fly: s.propulsion.energy_scale * slot_s,
            rotor: RotorPower::new(&s.propulsion, slot_s),
            e_back: slot_s * p.p_b_w,
            e_cache: slot_s * p.p_u_w,
            relay_base: l.cache_fraction * l.demand_bits,
            demand: l.demand_bits,
            demand_scale: l.demand_bits.max(1.0),
            energy: l.energy,
        })
    }

    /// The `seed` preset with `--set`-style assignments (`power.p_wpt_w="30 dBW"`)
    /// layered over it, as the command line reads them.
    pub fn seed_with(sets: &[&str]) -> Result<Model, ScenarioErrors> {
        let mut builder = crate::ScenarioBuilder::new(Scenario::default());
        for s in sets {
            builder.set(s)?;
        }
        Model::new(&builder.build()?)
    }

    /// The scenario this model evaluates.
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// Number of slots N.
    pub fn slots(&self) -> usize {
        self.n
    }

    /// The largest step V_max σ_t [m].
    pub fn step_max(&self) -> f64 {
        self.step_max
    }

    /// The propulsion constants.
    pub fn rotor(&self) -> &RotorPower {
        &self.rotor
    }

    /// ζ at speed `v`.
    #[inline(always)]
    pub fn zeta(&self, speed: f64) -> f64 {
        self.zeta_with(self.doppler_x_per_speed * speed, j0)
    }

    /// ζ at Doppler argument x = 2π f_D T_b, with the J0 function passed in.
    #[inline(always)]
    fn zeta_with(&self, x: f64, j0: impl Fn(f64) -> f64) -> f64 {
        // Selects rather than a `match`, so that the batch loop stays vectorizable.
        let j = j0(x);
        let zeta = if self.doppler == Doppler::J0Squared { j * j } else { j };
        if self.doppler == Doppler::None { 1.0 } else { zeta }
    }

    /// Squared distance from a waypoint at altitude H to a ground node [m²].
    #[inline(always)]
    pub fn dist_sq(&self, at: [f64; 2], node: [f64; 3]) -> f64 {
        let dz = self.altitude - node[2];
        sq(at[0] - node[0]) + sq(at[1] - node[1]) + dz * dz
    }

    /// d^{−α} from d², computed as exp(−α/2 · ln d²). d² ≥ (H − z)² > 0 always.
    #[inline(always)]
    pub fn path_gain(&self, d_sq: f64) -> f64 {
        fastmath::exp(-self.half_alpha * fastmath::ln(d_sq))
    }

    /// (SNR_u, SNR_d) from the path gains d_su^{−α}, d_du^{−α} and ζ.
    #[inline(always)]
    pub fn snrs(&self, gain_su: f64, gain_du: f64, zeta: f64) -> (f64, f64) {
        let z2 = zeta * zeta;
        let decor = 1.0 - z2;
        let noise_u = self.noise_u + decor * self.noise_n;
        let noise_d = self.noise_d + decor * self.noise_n + decor * decor * self.noise_n_sq;
        let snr_u = self.snr_u * z2 * gain_su / noise_u;
        let snr_d = (self.snr_d_backscatter * z2 * z2 * gain_su + self.snr_d_cache * z2) * gain_du / noise_d;
        (snr_u, snr_d)
    }

    /// σ_t B log2(1 + SNR): the bits of a slot spent wholly transmitting.
    ///
    /// Above SNR 1e-3, ln(1 + SNR) loses at most 1.2e-13 relative to ln_1p, which costs
    /// far more; below it, ln_1p keeps full accuracy.
    #[inline(always)]
    pub fn bits_per_slot(&self, snr: f64) -> f64 {
        self.bits_per_rate * if snr > LN1P_BELOW { fastmath::ln(1.0 + snr) } else { snr.ln_1p() }
    }

    /// The quantities of the slot that starts at waypoint `from`, ends at `to`, and
    /// transmits a fraction `delta` of its time.
    #[inline(always)]
    pub fn slot(&self, from: [f64; 2], to: [f64; 2], delta: f64) -> Slot {
        self.slot_with(from, to, delta, j0, |snr| self.bits_per_slot(snr)).0
    }

    /// [`Model::slot`] with the J0 and the bits-per-slot functions passed in, whether
    /// the argument ranges of the batch's branch-free forms (J0's series for x ≤ 3,
    /// ln(1 + SNR) for SNR > 1e-3) were left, and the path gain d_su^{−α} (the exact
    /// split's harvest at δ = 0 needs it). Where the ranges were not left, the
    /// branch-free forms compute exactly what the general ones do, so both paths give
    /// the same bits.
    #[inline(always)]
    fn slot_with(
        &self,
        from: [f64; 2],
        to: [f64; 2],
        delta: f64,
        j0: impl Fn(f64) -> f64,
        bits_per_slot: impl Fn(f64) -> f64,
    ) -> (Slot, bool, f64) {
        let (dx, dy) = (to[0] - from[0], to[1] - from[1]);
        let step = (dx * dx + dy * dy).sqrt();
        let speed = step / self.slot_s;
        let d_su_sq = self.dist_sq(from, self.gbs);
        let d_du_sq = self.dist_sq(from, self.user);
        let gain_su = self.path_gain(d_su_sq);
        let gain_du = self.path_gain(d_du_sq);
        let x = self.doppler_x_per_speed * speed;
        let zeta = self.zeta_with(x, j0);
        let (snr_u, snr_d) = self.snrs(gain_su, gain_du, zeta);
        let bits_u_full = bits_per_slot(snr_u);
        let bits_d_full = bits_per_slot(snr_d);
        let outside = (x > bessel::SERIES_MAX) | (snr_u <= LN1P_BELOW) | (snr_d <= LN1P_BELOW);
        let slot = Slot {
            speed,
            step,
            d_su: d_su_sq.sqrt(),
            d_du: d_du_sq.sqrt(),
            zeta,
            rate_u: bits_u_full / self.slot_s,
            rate_d: bits_d_full / self.slot_s,
            bits_u: delta * bits_u_full,
            bits_d: delta * bits_d_full,
            e_harvest: self.harvest_with(gain_su, delta),
            e_fly: self.fly * self.rotor.power(speed),
            e_back: delta * self.e_back,
            e_cache: delta * self.e_cache,
        };
        (slot, outside, gain_su)
    }

    /// E_h^i (M18) from the path gain d_su^{−α} and δ_i.
    #[inline(always)]
    fn harvest_with(&self, gain_su: f64, delta: f64) -> f64 {
        self.harvest * (1.0 - delta) * gain_su
    }

    /// Slot i's [`Extremes`] one slot at a time: what [`Model::slots_extremes`] must
    /// equal bit for bit (a test holds it to it).
    #[cfg(test)]
    pub(crate) fn slot_extremes(&self, from: [f64; 2], to: [f64; 2]) -> Extremes {
        let (mut s, outside, _) =
            self.slot_with(from, to, 1.0, bessel::j0_series, |snr| self.bits_per_rate * fastmath::ln(1.0 + snr));
        if outside {
            s = self.slot(from, to, 1.0);
        }
        let harvest = self.harvest_with(self.path_gain(self.dist_sq(from, self.gbs)), 0.0);
        Extremes { bits_u: s.bits_u, bits_d: s.bits_d, e_fly: s.e_fly, harvest }
    }

    /// E_b + E_c at δ = 1 [J]: the circuit energy of a slot spent backscattering.
    pub(crate) fn circuit_at_one(&self) -> f64 {
        self.e_back + self.e_cache
    }

    /// Each slot `i` of `0..N` along `waypoint(0..=N)` at δ = 1 and its harvest E_h^i at
    /// δ = 0 (for [`crate::split`]), with the fast forms where they apply, batched and
    /// vectorized as [`Model::fitness`] is: `each(i, extremes)` in slot order.
    pub(crate) fn slots_extremes<W, E>(&self, waypoint: W, mut each: E)
    where
        W: Fn(usize) -> [f64; 2],
        E: FnMut(usize, &Extremes),
    {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU supports AVX2, checked just above.
            #[allow(unsafe_code)]
            unsafe {
                self.slots_extremes_avx2(&waypoint, &mut each)
            };
            return;
        }
        self.slots_extremes_batched(&waypoint, &mut each);
    }

    /// [`Model::slots_extremes_batched`] compiled for AVX2 (no fused multiply-adds).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn slots_extremes_avx2<W, E>(&self, waypoint: &W, each: &mut E)
    where
        W: Fn(usize) -> [f64; 2],
        E: FnMut(usize, &Extremes),
    {
        self.slots_extremes_batched(waypoint, each);
    }

    #[inline(always)]
    fn slots_extremes_batched<W, E>(&self, waypoint: &W, each: &mut E)
    where
        W: Fn(usize) -> [f64; 2],
        E: FnMut(usize, &Extremes),
    {
        let mut first = 0;
        while first < self.n {
            let len = LANES.min(self.n - first);
            // Lanes past the end repeat the last slot.
            let from: [[f64; 2]; LANES] = std::array::from_fn(|k| waypoint(first + k.min(len - 1)));
            let to: [[f64; 2]; LANES] = std::array::from_fn(|k| waypoint(first + k.min(len - 1) + 1));
            let mut lanes = Lanes::default();
            let mut harvest = [0.0; LANES];
            // Branch-free per-slot arithmetic, vectorizable across the lanes.
            for k in 0..LANES {
                let (s, outside, gain_su) = self.slot_with(from[k], to[k], 1.0, bessel::j0_series, |snr| {
                    self.bits_per_rate * fastmath::ln(1.0 + snr)
                });
                lanes.set(k, &s);
                lanes.exact[k] = if outside { 1.0 } else { 0.0 };
                harvest[k] = self.harvest_with(gain_su, 0.0);
            }
            for k in 0..len {
                let at_one = if lanes.exact[k] != 0.0 {
                    let s = self.slot(from[k], to[k], 1.0);
                    Extremes { bits_u: s.bits_u, bits_d: s.bits_d, e_fly: s.e_fly, harvest: harvest[k] }
                } else {
                    Extremes {
                        bits_u: lanes.bits_u[k],
                        bits_d: lanes.bits_d[k],
                        e_fly: lanes.e_fly[k],
                        harvest: harvest[k],
                    }
                };
                each(first + k, &at_one);
            }
            first += len;
        }
    }

    /// τξ, the relay slack at δ = 0 [bit].
    pub(crate) fn relay_base(&self) -> f64 {
        self.relay_base
    }

    /// ξ [bit].
    pub(crate) fn demand(&self) -> f64 {
        self.demand
    }

    /// Waypoint `j` (0 = γ_I, N = γ_F) of a genome.
    #[inline(always)]
    pub(crate) fn genome_waypoint(&self, genome: &[f64], j: usize) -> [f64; 2] {
        if j == 0 {
            self.start
        } else if j == self.n {
            self.end
        } else {
            let m = self.n - 1;
            [
                self.area_lo[0] + genome[j - 1] * self.area_width[0],
                self.area_lo[1] + genome[m + j - 1] * self.area_width[1],
            ]
        }
    }

    fn finish(&self, acc: &Acc) -> (Fitness, Slacks) {
        let t = &acc.totals;
        let slack = Slacks {
            relay: self.relay_base + t.bits_u - t.bits_d,
            demand: t.bits_d - self.demand,
            energy: match self.energy {
                EnergyForm::Total => t.e_harvest_j - t.e_consumed_j,
                EnergyForm::Causal => acc.min_energy_prefix,
            },
            speed: acc.min_step_slack,
        };
        let scale = Slacks {
            relay: self.demand_scale,
            demand: self.demand_scale,
            energy: t.e_consumed_j.max(f64::MIN_POSITIVE),
            speed: self.step_max,
        };
        let pairs = [
            (slack.relay, scale.relay),
            (slack.demand, scale.demand),
            (slack.energy, scale.energy),
            (slack.speed, scale.speed),
        ];
        let mut violation = 0.0;
        let mut feasible = true;
        for (s, sc) in pairs {
            // NaN slacks (a degenerate genome) count as infeasible.
            if s.is_nan() || s < -FEASIBILITY_TOLERANCE * sc {
                feasible = false;
            }
            let shortfall = (-s / sc).max(0.0);
            violation += if shortfall.is_nan() { f64::INFINITY } else { shortfall };
        }
        (Fitness { delivered_bits: t.bits_d, slack, violation, feasible }, scale)
    }

    /// The fitness of a genome (see [`crate::genome`]): allocation-free, the hot path.
    ///
    /// The genome must have [`Model::genome_len`] values in [0, 1].
    /// A genome with a NaN or infinite value is infeasible with infinite violation.
    /// The result is bit for bit that of [`Model::fitness_of`] on the decoded solution.
    pub fn fitness(&self, genome: &[f64]) -> Fitness {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU supports AVX2, checked just above.
            #[allow(unsafe_code)]
            return unsafe { self.fitness_avx2(genome) };
        }
        self.fitness_batched(genome)
    }

    /// [`Model::fitness`] as a CPU without AVX2 runs it (the portable build of the same
    /// kernel), for the tests that hold the two builds to the same bits on any machine.
    #[doc(hidden)]
    pub fn fitness_portable(&self, genome: &[f64]) -> Fitness {
        self.fitness_batched(genome)
    }

    /// [`Model::fitness_batched`] compiled for AVX2's four-wide vectors. Without fused
    /// multiply-adds (Rust never contracts `a * b + c`) the results are the same bits.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn fitness_avx2(&self, genome: &[f64]) -> Fitness {
        self.fitness_batched(genome)
    }

    #[inline(always)]
    fn fitness_batched(&self, genome: &[f64]) -> Fitness {
        debug_assert_eq!(genome.len(), self.genome_len());
        if !genome.iter().fold(true, |ok, g| ok & g.is_finite()) {
            return Fitness {
                delivered_bits: 0.0,
                slack: Slacks { relay: f64::NAN, demand: f64::NAN, energy: f64::NAN, speed: f64::NAN },
                violation: f64::INFINITY,
                feasible: false,
            };
        }
        let deltas = &genome[2 * (self.n - 1)..];
        let mut acc = Acc::new();
        let mut first = 0;
        while first < self.n {
            let len = LANES.min(self.n - first);
            // Gather the batch's waypoints; lanes past the end repeat the last slot.
            let mut from = [[0.0; 2]; LANES];
            let mut to = [[0.0; 2]; LANES];
            let mut delta = [0.0; LANES];
            for k in 0..LANES {
                let i = first + k.min(len - 1);
                from[k] = self.genome_waypoint(genome, i);
                to[k] = self.genome_waypoint(genome, i + 1);
                delta[k] = deltas[i];
            }
            // Branch-free per-slot arithmetic, vectorizable across the lanes.
            let mut lanes = Lanes::default();
            for k in 0..LANES {
                let (s, outside, _) = self.slot_with(from[k], to[k], delta[k], bessel::j0_series, |snr| {
                    self.bits_per_rate * fastmath::ln(1.0 + snr)
                });
                lanes.set(k, &s);
                lanes.exact[k] = if outside { 1.0 } else { 0.0 };
            }
            for k in 0..len {
                if lanes.exact[k] != 0.0 {
                    let s = self.slot(from[k], to[k], delta[k]);
                    lanes.set(k, &s);
                }
                acc.add_parts(&lanes, k, self.step_max);
            }
            first += len;
        }
        self.finish(&acc).0
    }

    /// The fitness of a solution; it must have passed [`Model::check_solution`].
    pub fn fitness_of(&self, solution: &Solution) -> Fitness {
        let mut acc = Acc::new();
        for (i, &delta) in solution.delta.iter().enumerate() {
            acc.add(&self.slot(solution.waypoints[i], solution.waypoints[i + 1], delta), self.step_max);
        }
        self.finish(&acc).0
    }

    /// The full report of a solution; it must have passed [`Model::check_solution`].
    pub fn evaluate(&self, solution: &Solution) -> Report {
        let mut acc = Acc::new();
        let mut t = SlotTable::default();
        for (i, &delta) in solution.delta.iter().enumerate() {
            let s = self.slot(solution.waypoints[i], solution.waypoints[i + 1], delta);
            acc.add(&s, self.step_max);
            t.speed_mps.push(s.speed);
            t.d_su_m.push(s.d_su);
            t.d_du_m.push(s.d_du);
            t.zeta.push(s.zeta);
            t.delta.push(delta);
            t.rate_u_bps.push(s.rate_u);
            t.rate_d_bps.push(s.rate_d);
            t.bits_u.push(s.bits_u);
            t.bits_d.push(s.bits_d);
            t.e_harvest_j.push(s.e_harvest);
            t.e_fly_j.push(s.e_fly);
            t.e_back_j.push(s.e_back);
            t.e_cache_j.push(s.e_cache);
        }
        let (fitness, slack_scale) = self.finish(&acc);
        Report {
            delivered_bits: fitness.delivered_bits,
            delivered_mbit: fitness.delivered_bits * 1e-6,
            feasible: fitness.feasible,
            violation: fitness.violation,
            slack: fitness.slack,
            slack_scale,
            totals: acc.totals,
            slots: t,
        }
    }

    pub(crate) fn area_lo(&self) -> [f64; 2] {
        self.area_lo
    }

    pub(crate) fn area_width(&self) -> [f64; 2] {
        self.area_width
    }

    pub(crate) fn start(&self) -> [f64; 2] {
        self.start
    }

    pub(crate) fn end(&self) -> [f64; 2] {
        self.end
    }
}

#[inline(always)]
fn sq(x: f64) -> f64 {
    x * x
}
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

#[cfg(test)]
mod tests {
    use super::*;

    /// The portable build of the split's coefficients equals the AVX2 build (the one
    /// this machine runs when it has AVX2) bit for bit, at every Doppler form, for a
    /// slot count that is not a multiple of the batch.
    #[test]
    fn the_split_coefficients_of_both_builds_are_the_same_bits() {
        for doppler in ["j0-squared", "j0", "none"] {
            let m = Model::seed_with(&["time.flight_s=6.5", &format!("channel.doppler={doppler}")]).unwrap();
            let n = m.slots();
            let wiggle = |i: usize| -> [f64; 2] {
                let t = i as f64 / n as f64;
                [10.0 + 40.0 * t + (7.0 * t).sin(), 15.0 + 10.0 * (3.0 * t).cos()]
            };
            let mut fast = Vec::new();
            m.slots_extremes(wiggle, |i, x| fast.push((i, *x)));
            let mut portable = Vec::new();
            m.slots_extremes_batched(&wiggle, &mut |i, x: &Extremes| portable.push((i, *x)));
            assert_eq!(fast.len(), n);
            for ((i, a), (k, b)) in fast.iter().zip(&portable) {
                assert_eq!(i, k);
                let bits = |x: &Extremes| [x.bits_u, x.bits_d, x.e_fly, x.harvest].map(f64::to_bits);
                assert_eq!(bits(a), bits(b), "{doppler}, slot {i}");
            }
        }
    }
}
