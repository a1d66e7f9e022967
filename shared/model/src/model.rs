//! The exact evaluation of a solution: per-slot quantities, the objective (delivered
//! bits) and the four constraint slacks of problem P1 (docs/model.md §4, §5).
//!
//! [`Model`] holds the scenario's constants, combined once. The per-slot formulas are
//! written once, in `Model::extremes_with`: what a slot yields at δ = 1 (bits, flight
//! energy) and δ = 0 (harvest), from which every total of the slot is affine in δ. The
//! kernel runs them on a batch of slots at a time in one of the [`Simd`] builds; the
//! allocation-free [`Model::fitness`] (the algorithms' hot path), [`Model::fitness_of`],
//! the full [`Model::evaluate`] report and the exact split all go through it, so the
//! number an island believes is the number a report prints.

use serde::{Deserialize, Serialize};

use crate::bessel::{self, j0};
use crate::fastmath::{self, Fused, MulAdd, Separate};
use crate::propulsion::RotorPower;
use crate::scenario::{Doppler, EnergyForm, Scenario, ScenarioErrors};
use crate::simd::{Simd, Unsupported};
use crate::solution::{ENDPOINT_TOLERANCE_M, Solution, SolutionError};

/// Euler–Mascheroni constant E of the SNR expressions.
pub const EULER_GAMMA: f64 = 0.577_215_664_9;
pub use crate::scenario::SPEED_OF_LIGHT;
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
    /// min over segments and keep-out zones of the clearance [m] (docs/model.md §14);
    /// +∞ without zones, and then absent from the JSON.
    #[serde(default = "unbounded", skip_serializing_if = "is_unbounded")]
    pub keep_out: f64,
}

impl Slacks {
    /// Each slack beside its scale (`scale`, as [`Report::slack_scale`]), in the order
    /// relay, demand, energy, speed, keep-out.
    pub fn with_scales(&self, scale: &Slacks) -> [(f64, f64); 5] {
        [
            (self.relay, scale.relay),
            (self.demand, scale.demand),
            (self.energy, scale.energy),
            (self.speed, scale.speed),
            (self.keep_out, scale.keep_out),
        ]
    }

    /// The constraint values a general-purpose optimizer sees, −slack / scale in the
    /// order of [`Slacks::with_scales`]: feasible at ≤ [`FEASIBILITY_TOLERANCE`] (NaN for
    /// a degenerate plan, and for keep-out without zones).
    pub fn constraint_values(&self, scale: &Slacks) -> [f64; 5] {
        self.with_scales(scale).map(|(slack, scale)| -slack / scale)
    }
}

fn unbounded() -> f64 {
    f64::INFINITY
}

fn is_unbounded(v: &f64) -> bool {
    *v == f64::INFINITY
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
    /// Each keep-out zone's smallest clearance over the segments [m] (negative when a
    /// segment enters it), in the scenario's order; absent without zones.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub keep_out_clearance_m: Vec<f64>,
}

/// Running sums over the slots, in four lanes: slot i goes to lane i mod 4, in slot
/// order, and a total is (lane 0 + lane 1) + (lane 2 + lane 3) — [`sum4`]'s order, so
/// that a batch adds a vector of four slots at a time. The causal energy form's running
/// balance is one chain in slot order.
#[derive(Debug, Clone, Copy)]
struct Acc {
    bits_u: [f64; SUM_LANES],
    bits_d: [f64; SUM_LANES],
    e_harvest: [f64; SUM_LANES],
    e_consumed: [f64; SUM_LANES],
    e_fly: [f64; SUM_LANES],
    min_step_slack: [f64; SUM_LANES],
    energy_balance: f64,
    min_energy_prefix: f64,
}

/// The lanes of [`Acc`] and [`sum4`].
const SUM_LANES: usize = 4;

impl Acc {
    fn new() -> Self {
        let zero = [0.0; SUM_LANES];
        Acc {
            bits_u: zero,
            bits_d: zero,
            e_harvest: zero,
            e_consumed: zero,
            e_fly: zero,
            min_step_slack: [f64::INFINITY; SUM_LANES],
            energy_balance: 0.0,
            min_energy_prefix: f64::INFINITY,
        }
    }

    /// Adds slots (a batch, see [`Sink::batch`], or a multiple of four slots after the
    /// last added) at their ratios `delta`, one each: lane k's shares into sum lane
    /// k mod 4, four lanes a vector.
    #[inline(always)]
    fn add_batch(&mut self, m: &Model, c: &Columns<'_>, delta: &[f64]) {
        let len = delta.len();
        let whole = len / SUM_LANES * SUM_LANES;
        // One bounds check a column and group, not one a lane.
        let four = |column: &[f64], k: usize| -> [f64; SUM_LANES] {
            column[k..k + SUM_LANES].try_into().expect("a group of four lanes")
        };
        for k in (0..whole).step_by(SUM_LANES) {
            let (step, bits_u, bits_d) = (four(c.step, k), four(c.bits_u, k), four(c.bits_d, k));
            let (e_fly, harvest) = (four(c.e_fly, k), four(c.harvest, k));
            let x = std::array::from_fn(|r| Extremes {
                step: step[r],
                bits_u: bits_u[r],
                bits_d: bits_d[r],
                e_fly: e_fly[r],
                harvest: harvest[r],
            });
            self.add_group(m, &x, four(delta, k), [true; SUM_LANES]);
        }
        if whole < len {
            // The last lanes, the rest of the vector adding nothing.
            let real: [bool; SUM_LANES] = std::array::from_fn(|r| whole + r < len);
            let x = std::array::from_fn(|r| if real[r] { c.extremes(whole + r) } else { Extremes::default() });
            let d = std::array::from_fn(|r| if real[r] { delta[whole + r] } else { 0.0 });
            self.add_group(m, &x, d, real);
        }
        if m.energy == EnergyForm::Causal {
            for (k, &d) in delta.iter().enumerate() {
                let s = m.shares(&c.extremes(k), d);
                self.energy_balance += s.e_harvest - s.e_consumed();
                self.min_energy_prefix = self.min_energy_prefix.min(self.energy_balance);
            }
        }
    }

    /// Four lanes at `delta`; a lane not `real` adds exactly nothing (its values are
    /// selected away, not multiplied by zero).
    #[inline(always)]
    fn add_group(&mut self, m: &Model, x: &[Extremes; SUM_LANES], delta: [f64; SUM_LANES], real: [bool; SUM_LANES]) {
        let s: [Shares; SUM_LANES] = std::array::from_fn(|r| m.shares(&x[r], delta[r]));
        let add = |lanes: &mut [f64; SUM_LANES], term: &dyn Fn(&Shares) -> f64| {
            for r in 0..SUM_LANES {
                lanes[r] += if real[r] { term(&s[r]) } else { 0.0 };
            }
        };
        add(&mut self.bits_u, &|s| s.bits_u);
        add(&mut self.bits_d, &|s| s.bits_d);
        add(&mut self.e_harvest, &|s| s.e_harvest);
        add(&mut self.e_consumed, &|s| s.e_consumed());
        add(&mut self.e_fly, &|s| s.e_fly);
        for r in 0..SUM_LANES {
            // Never NaN (the steps of finite genes are finite): a select is the minimum.
            let slack = if real[r] { m.step_max - s[r].step } else { f64::INFINITY };
            let lane = &mut self.min_step_slack[r];
            *lane = if slack < *lane { slack } else { *lane };
        }
    }

    /// The totals: each one's lanes added in [`sum4`]'s order.
    fn totals(&self) -> Totals {
        let total = |l: &[f64; SUM_LANES]| (l[0] + l[1]) + (l[2] + l[3]);
        Totals {
            bits_u: total(&self.bits_u),
            bits_d: total(&self.bits_d),
            e_harvest_j: total(&self.e_harvest),
            e_consumed_j: total(&self.e_consumed),
            e_fly_j: total(&self.e_fly),
        }
    }

    /// The smallest speed slack.
    fn min_step_slack(&self) -> f64 {
        self.min_step_slack.iter().fold(f64::INFINITY, |m, &s| m.min(s))
    }
}

/// Σ x for x in `terms`, added in four interleaved partial sums (lane k takes the items
/// ≡ k mod 4, in order), then (lane 0 + lane 1) + (lane 2 + lane 3): the order of every
/// total the model reports. The additions of the lanes do not wait on each other.
pub fn sum4(terms: &[f64]) -> f64 {
    sum4_by(terms.len(), |i| terms[i])
}

/// Σ term(i) for i in 0..n, in [`sum4`]'s order.
#[inline(always)]
pub(crate) fn sum4_by(n: usize, term: impl Fn(usize) -> f64) -> f64 {
    let mut lanes = [0.0; SUM_LANES];
    let whole = n - n % SUM_LANES;
    for i in (0..whole).step_by(SUM_LANES) {
        for (k, lane) in lanes.iter_mut().enumerate() {
            *lane += term(i + k);
        }
    }
    for (k, lane) in lanes.iter_mut().enumerate().take(n - whole) {
        *lane += term(whole + k);
    }
    (lanes[0] + lanes[1]) + (lanes[2] + lanes[3])
}

/// What a slot yields before its split is known: its step, its bits and flight energy
/// at δ = 1, and its harvest at δ = 0. Every total of the slot is affine in δ from these
/// ([`Model::shares`]), which is what makes the exact split (crate::split) a linear
/// program, and what lets a split trajectory's fitness reuse them.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct Extremes {
    /// Δ_i [m].
    pub step: f64,
    /// D_u^i at δ = 1 [bit].
    pub bits_u: f64,
    /// D_d^i at δ = 1 [bit].
    pub bits_d: f64,
    /// E_fly^i [J].
    pub e_fly: f64,
    /// E_h^i at δ = 0 [J].
    pub harvest: f64,
}

/// A slot's totals at its δ (from its [`Extremes`]).
#[derive(Debug, Clone, Copy)]
struct Shares {
    step: f64,
    bits_u: f64,
    bits_d: f64,
    e_harvest: f64,
    e_fly: f64,
    e_back: f64,
    e_cache: f64,
}

impl Shares {
    #[inline(always)]
    fn e_consumed(&self) -> f64 {
        self.e_fly + self.e_back + self.e_cache
    }
}

/// Where the kernel puts each batch of slots' [`Extremes`], in slot order (a closure
/// `FnMut(usize, &Extremes)`, given one slot at a time, is one).
pub(crate) trait Sink {
    /// Slots from `first` on, slot `first + k` in lane `k` of `b`'s columns.
    fn batch(&mut self, first: usize, b: &Columns<'_>);
}

impl<F: FnMut(usize, &Extremes)> Sink for F {
    #[inline(always)]
    fn batch(&mut self, first: usize, b: &Columns<'_>) {
        for k in 0..b.len() {
            self(first + k, &b.extremes(k));
        }
    }
}

/// Slots' [`Extremes`] as columns of one length, lane k in element k.
pub(crate) struct Columns<'a> {
    step: &'a [f64],
    bits_u: &'a [f64],
    bits_d: &'a [f64],
    e_fly: &'a [f64],
    harvest: &'a [f64],
}

impl Columns<'_> {
    /// The number of slots.
    fn len(&self) -> usize {
        self.step.len()
    }

    /// Lane `k`.
    #[inline(always)]
    fn extremes(&self, k: usize) -> Extremes {
        Extremes {
            step: self.step[k],
            bits_u: self.bits_u[k],
            bits_d: self.bits_d[k],
            e_fly: self.e_fly[k],
            harvest: self.harvest[k],
        }
    }
}

/// Where the kernel reads a trajectory's waypoints `0..=N` (a closure
/// `Fn(usize) -> [f64; 2]` is one).
pub(crate) trait Waypoints {
    /// Waypoint `j`.
    fn waypoint(&self, j: usize) -> [f64; 2];

    /// A batch's waypoints: `out[k]` = waypoint `first + min(k, len)` for every `k` of
    /// `out` (the lanes past the batch hover at its last waypoint).
    #[inline(always)]
    fn fill(&self, first: usize, len: usize, out: &mut [[f64; 2]]) {
        for (k, a) in out.iter_mut().enumerate() {
            *a = self.waypoint(first + k.min(len));
        }
    }
}

impl<F: Fn(usize) -> [f64; 2]> Waypoints for F {
    #[inline(always)]
    fn waypoint(&self, j: usize) -> [f64; 2] {
        self(j)
    }
}

/// A genome's waypoints (see [`crate::genome`]).
#[derive(Debug, Clone, Copy)]
pub(crate) struct GenomePath<'a> {
    pub(crate) model: &'a Model,
    pub(crate) genome: &'a [f64],
}

impl Waypoints for GenomePath<'_> {
    #[inline(always)]
    fn waypoint(&self, j: usize) -> [f64; 2] {
        self.model.genome_waypoint(self.genome, j)
    }

    /// The endpoints set apart, the free waypoints decoded in one loop without branches.
    #[inline(always)]
    fn fill(&self, first: usize, len: usize, out: &mut [[f64; 2]]) {
        let model = self.model;
        let m = model.n - 1;
        let (xs, ys) = (&self.genome[..m], &self.genome[m..2 * m]);
        if first == 0 {
            out[0] = model.start;
        }
        // The free waypoints j ∈ [lo, hi] of the batch, at out[j − first].
        let (lo, hi) = (first.max(1), (first + len).min(m));
        if lo <= hi {
            let genes = xs[lo - 1..hi].iter().zip(&ys[lo - 1..hi]);
            for (a, (&x, &y)) in out[lo - first..=hi - first].iter_mut().zip(genes) {
                *a = model.free_waypoint(x, y);
            }
        }
        if first + len == model.n {
            out[len] = model.end;
        }
        let last = out[len];
        for a in &mut out[len + 1..] {
            *a = last;
        }
    }
}

/// The fitness's sink: each slot's shares at its δ (`delta[i]`), added up.
struct Sum<'a> {
    model: &'a Model,
    delta: &'a [f64],
    acc: Acc,
}

impl Sink for Sum<'_> {
    #[inline(always)]
    fn batch(&mut self, first: usize, b: &Columns<'_>) {
        self.acc.add_batch(self.model, b, &self.delta[first..first + b.len()]);
    }
}

/// Slots evaluated together by the kernel, at most: four AVX-512 vectors of f64 (64 measured
/// no faster at N ≥ 40 and slower below, its buffers being twice as large to clear).
const LANES: usize = 32;

/// The lanes of one AVX-512 vector of f64 (two of AVX2).
const VECTOR: usize = 8;

/// A batch's values between the kernel's stages (structure of arrays, on the stack).
/// A stage overwrites the values it was the last to read: `su` and `du` hold ln d² and
/// then the path gains, `u` and `d` the SNRs and then the bits per slot.
#[derive(Debug, Clone, Copy)]
struct Batch {
    step: [f64; LANES],
    su: [f64; LANES],
    du: [f64; LANES],
    u: [f64; LANES],
    d: [f64; LANES],
    /// Non-zero where the branch-free forms do not apply (see [`Model::extremes_with`]).
    exact: [f64; LANES],
    e_fly: [f64; LANES],
    harvest: [f64; LANES],
}

impl Default for Batch {
    fn default() -> Self {
        let zero = [0.0; LANES];
        Batch { step: zero, su: zero, du: zero, u: zero, d: zero, exact: zero, e_fly: zero, harvest: zero }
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
    /// Whether x stays within the short J0 series' range at every speed up to V_max.
    short_j0: bool,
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
    inv_slot_s: f64,
    dz_sq_gbs: f64,
    dz_sq_user: f64,
    simd: Simd,
    /// The build that disagreed with the portable one when the model was made.
    kernel_fallback: Option<Simd>,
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
        let doppler_x_per_speed = c.doppler_x_per_speed();
        let mut model = Model {
            scenario: s.clone(),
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
            doppler_x_per_speed,
            doppler: c.doppler,
            short_j0: doppler_x_per_speed * g.v_max_mps <= bessel::SHORT_MAX,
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
            inv_slot_s: 1.0 / slot_s,
            dz_sq_gbs: sq(g.altitude_m - g.gbs[2]),
            dz_sq_user: sq(g.altitude_m - g.user[2]),
            simd: Simd::Portable,
            kernel_fallback: None,
        };
        model.check_finite()?;
        match Simd::requested().map_err(|reason| ScenarioErrors::one(crate::simd::KERNEL_VARIABLE, reason))? {
            // Forced: run as asked (the check below is what a forced build skips).
            Some(simd) => model.simd = simd,
            None => {
                let portable = model.clone();
                model.simd = Simd::detected();
                model.settle_kernel(&portable);
            }
        }
        Ok(model)
    }

    /// Keeps this model's kernel build only if it agrees with `reference` (the portable
    /// build) on a few fixed plans within the documented bound, else falls back to the
    /// next narrower build, and so on: a build no test machine could run (AVX-512 on
    /// AVX2 machines) is checked where it runs before it is trusted.
    fn settle_kernel(&mut self, reference: &Model) {
        while self.simd != Simd::Portable && !self.agrees_with(reference) {
            self.kernel_fallback.get_or_insert(self.simd);
            self.simd = self.simd.narrower().unwrap_or(Simd::Portable);
        }
    }

    /// Whether this model's kernel gives `reference`'s objective and slacks on the
    /// straight path (δ = 1/4 and 3/4) and on four fixed scattered genomes, within
    /// 10⁻¹¹ of each quantity's scale (the documented bound is 10⁻¹² per build).
    fn agrees_with(&self, reference: &Model) -> bool {
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let mut genome = vec![0.0; self.genome_len()];
        let mut plans = vec![self.straight_solution(0.25), self.straight_solution(0.75)];
        for _ in 0..4 {
            for g in genome.iter_mut() {
                // splitmix64: reproducible, no generator needed here.
                state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
                let mut z = state;
                z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
                z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
                *g = ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64;
            }
            plans.push(self.decode(&genome));
        }
        plans.iter().all(|plan| {
            let (a, b) = (self.evaluate(plan), reference.evaluate(plan));
            let close = |x: f64, y: f64, scale: f64| (x - y).abs() <= 1e-11 * scale.abs().max(x.abs()).max(1e-300);
            close(a.delivered_bits, b.delivered_bits, b.totals.bits_d)
                && close(a.slack.relay, b.slack.relay, b.slack_scale.relay)
                && close(a.slack.demand, b.slack.demand, b.slack_scale.demand)
                && close(a.slack.energy, b.slack.energy, b.slack_scale.energy)
                && close(a.slack.speed, b.slack.speed, b.slack_scale.speed)
        })
    }

    /// The build that was chosen first and disagreed with the portable one at start, if
    /// one did ([`Model::simd`] is then a narrower one).
    pub fn kernel_fallback(&self) -> Option<Simd> {
        self.kernel_fallback
    }

    /// Refuses a scenario of finite values whose quantities overflow (a bandwidth of
    /// 1e308 Hz makes every rate ∞ and a slot's data NaN): the straight path at δ = 1/2
    /// and at the extremes must have finite totals and slacks, or the key that scales
    /// the quantity that is not is named.
    fn check_finite(&self) -> Result<(), ScenarioErrors> {
        for delta in [0.0, 0.5, 1.0] {
            let report = self.evaluate(&self.straight_solution(delta));
            let (t, k) = (&report.totals, &report.slack);
            let checks = [
                ("channel.bandwidth_hz", "the data rates (bits per slot)", [t.bits_u, t.bits_d, k.relay, k.demand]),
                ("power", "the energy harvested and consumed", [t.e_harvest_j, t.e_consumed_j, t.e_fly_j, k.energy]),
            ];
            for (key, what, values) in checks {
                if let Some(v) = values.iter().find(|v| !v.is_finite()) {
                    return Err(ScenarioErrors::one(
                        key,
                        format!(
                            "{what} overflow: on the straight path at δ = {delta} a total is {v}; \
                             the scenario's values are too large to compute with"
                        ),
                    ));
                }
            }
        }
        Ok(())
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
        self.dist_sq_with::<Separate>(at, node, dz * dz)
    }

    /// The squared distance with (H − z)² given.
    #[inline(always)]
    fn dist_sq_with<A: MulAdd>(&self, at: [f64; 2], node: [f64; 3], dz_sq: f64) -> f64 {
        let (dx, dy) = (at[0] - node[0], at[1] - node[1]);
        A::mul_add(dx, dx, A::mul_add(dy, dy, dz_sq))
    }

    /// d^{−α} from d², computed as exp(−α/2 · ln d²). d² ≥ (H − z)² > 0 always.
    #[inline(always)]
    pub fn path_gain(&self, d_sq: f64) -> f64 {
        fastmath::exp(-self.half_alpha * fastmath::ln(d_sq))
    }

    /// (SNR_u, SNR_d) from the path gains d_su^{−α}, d_du^{−α} and ζ.
    #[inline(always)]
    pub fn snrs(&self, gain_su: f64, gain_du: f64, zeta: f64) -> (f64, f64) {
        self.snrs_with::<Separate>(gain_su, gain_du, zeta)
    }

    #[inline(always)]
    fn snrs_with<A: MulAdd>(&self, gain_su: f64, gain_du: f64, zeta: f64) -> (f64, f64) {
        let z2 = zeta * zeta;
        let decor = 1.0 - z2;
        let noise_u = A::mul_add(decor, self.noise_n, self.noise_u);
        let noise_d = A::mul_add(decor * decor, self.noise_n_sq, A::mul_add(decor, self.noise_n, self.noise_d));
        let snr_u = self.snr_u * z2 * gain_su / noise_u;
        let snr_d = A::mul_add(self.snr_d_backscatter * z2 * z2, gain_su, self.snr_d_cache * z2) * gain_du / noise_d;
        (snr_u, snr_d)
    }

    /// σ_t B log2(1 + SNR): the bits of a slot spent wholly transmitting.
    ///
    /// Above SNR 1e-3, ln(1 + SNR) loses at most 1.2e-13 relative to ln_1p, which costs
    /// far more; below it, ln_1p keeps full accuracy.
    #[inline(always)]
    pub fn bits_per_slot(&self, snr: f64) -> f64 {
        self.bits_per_slot_with::<Separate>(snr)
    }

    #[inline(always)]
    fn bits_per_slot_with<A: MulAdd>(&self, snr: f64) -> f64 {
        self.bits_per_rate * if snr > LN1P_BELOW { fastmath::ln_with::<A>(1.0 + snr) } else { snr.ln_1p() }
    }

    /// The bits per slot of (SNR_u, SNR_d) by the kernel's branch-free form, right for
    /// SNRs above 1e-3.
    #[inline(always)]
    fn bits_pair_fast<A: MulAdd>(&self, snr_u: f64, snr_d: f64) -> (f64, f64) {
        let (u, d) = fastmath::ln_pair_with::<A>(1.0 + snr_u, 1.0 + snr_d);
        (self.bits_per_rate * u, self.bits_per_rate * d)
    }

    /// [`Model::bits_pair_fast`] where it is right, [`Model::bits_per_slot`] elsewhere.
    #[inline(always)]
    fn bits_pair_exact<A: MulAdd>(&self, snr_u: f64, snr_d: f64) -> (f64, f64) {
        if snr_u > LN1P_BELOW && snr_d > LN1P_BELOW {
            self.bits_pair_fast::<A>(snr_u, snr_d)
        } else {
            (self.bits_per_slot_with::<A>(snr_u), self.bits_per_slot_with::<A>(snr_d))
        }
    }

    /// The quantities of the slot that starts at waypoint `from`, ends at `to`, and
    /// transmits a fraction `delta` of its time, one slot alone (the portable build of
    /// the formulas, with the exact J0 and logarithm).
    pub fn slot(&self, from: [f64; 2], to: [f64; 2], delta: f64) -> Slot {
        self.slot_from(from, &self.extremes_exact::<Separate>(from, to), delta)
    }

    /// A slot's report row from its [`Extremes`] and δ; the geometry the kernel does not
    /// need (the distances, ζ) is computed here.
    fn slot_from(&self, from: [f64; 2], x: &Extremes, delta: f64) -> Slot {
        let s = self.shares(x, delta);
        // The speed as the kernel computes it, so ζ here is the kernel's.
        let speed = x.step * self.inv_slot_s;
        Slot {
            speed,
            step: x.step,
            d_su: self.dist_sq(from, self.gbs).sqrt(),
            d_du: self.dist_sq(from, self.user).sqrt(),
            zeta: self.zeta(speed),
            rate_u: x.bits_u / self.slot_s,
            rate_d: x.bits_d / self.slot_s,
            bits_u: s.bits_u,
            bits_d: s.bits_d,
            e_harvest: s.e_harvest,
            e_fly: s.e_fly,
            e_back: s.e_back,
            e_cache: s.e_cache,
        }
    }

    /// The per-slot formulas (docs/model.md §4), the only copy: the [`Extremes`] of the
    /// slot from `from` to `to`, with the J0 function (and the x up to which it is right)
    /// and the bits-per-slot function passed in, and whether the ranges of the kernel's
    /// branch-free forms (J0's series, ln(1 + SNR) for SNR > 1e-3) were left. The
    /// formulas are written as five stages, which the batch runs one at a time over all
    /// its slots (short independent loop bodies keep the vector units busy; one long chain
    /// per slot would wait on its own latencies).
    #[inline(always)]
    fn extremes_with<A: MulAdd>(
        &self,
        from: [f64; 2],
        to: [f64; 2],
        j0: (impl Fn(f64) -> f64, f64),
        bits_per_slot: impl Fn(f64, f64) -> (f64, f64),
    ) -> (Extremes, bool) {
        let (step, ln_su, ln_du) = self.stage_geometry::<A>(from, to);
        let (gain_su, gain_du) = self.stage_gains::<A>(ln_su, ln_du);
        let (snr_u, snr_d, outside) = self.stage_snrs::<A>(step, gain_su, gain_du, j0);
        let (bits_u, bits_d) = bits_per_slot(snr_u, snr_d);
        let (e_fly, harvest) = self.stage_energy(step, gain_su);
        (Extremes { step, bits_u, bits_d, e_fly, harvest }, outside)
    }

    /// Stage 1: the step Δ_i (M5) and ln d², to the GBS and to the user (M7).
    #[inline(always)]
    fn stage_geometry<A: MulAdd>(&self, from: [f64; 2], to: [f64; 2]) -> (f64, f64, f64) {
        let (dx, dy) = (to[0] - from[0], to[1] - from[1]);
        let step = A::mul_add(dx, dx, dy * dy).sqrt();
        let (ln_su, ln_du) = fastmath::ln_pair_with::<A>(
            self.dist_sq_with::<A>(from, self.gbs, self.dz_sq_gbs),
            self.dist_sq_with::<A>(from, self.user, self.dz_sq_user),
        );
        (step, ln_su, ln_du)
    }

    /// Stage 2: the path gains d^{−α} = exp(−α/2 · ln d²).
    #[inline(always)]
    fn stage_gains<A: MulAdd>(&self, ln_su: f64, ln_du: f64) -> (f64, f64) {
        (fastmath::exp_with::<A>(-self.half_alpha * ln_su), fastmath::exp_with::<A>(-self.half_alpha * ln_du))
    }

    /// Stage 3: ζ at the slot's speed (M6, M8–M10), the SNRs (M11–M14), and whether the
    /// fast forms' ranges were left.
    #[inline(always)]
    fn stage_snrs<A: MulAdd>(
        &self,
        step: f64,
        gain_su: f64,
        gain_du: f64,
        (j0, j0_max): (impl Fn(f64) -> f64, f64),
    ) -> (f64, f64, bool) {
        let x = self.doppler_x_per_speed * (step * self.inv_slot_s);
        let zeta = self.zeta_with(x, j0);
        let (snr_u, snr_d) = self.snrs_with::<A>(gain_su, gain_du, zeta);
        let outside = (x > j0_max) | (snr_u <= LN1P_BELOW) | (snr_d <= LN1P_BELOW);
        (snr_u, snr_d, outside)
    }

    /// Stage 5 (stage 4 is the bits per slot, M16–M17 at δ = 1): E_fly^i (M19, M24) and
    /// E_h^i at δ = 0 (M18).
    #[inline(always)]
    fn stage_energy(&self, step: f64, gain_su: f64) -> (f64, f64) {
        (self.fly * self.rotor.power(step * self.inv_slot_s), self.harvest * gain_su)
    }

    /// [`Model::extremes_with`] with the general J0 and logarithm: right everywhere.
    #[inline(always)]
    pub(crate) fn extremes_exact<A: MulAdd>(&self, from: [f64; 2], to: [f64; 2]) -> Extremes {
        self.extremes_with::<A>(from, to, (bessel::j0_with::<A>, f64::INFINITY), |u, d| self.bits_pair_exact::<A>(u, d))
            .0
    }

    /// A slot's totals at δ from its [`Extremes`] (M17, M18, M25).
    #[inline(always)]
    fn shares(&self, x: &Extremes, delta: f64) -> Shares {
        Shares {
            step: x.step,
            bits_u: delta * x.bits_u,
            bits_d: delta * x.bits_d,
            e_harvest: (1.0 - delta) * x.harvest,
            e_fly: x.e_fly,
            e_back: delta * self.e_back,
            e_cache: delta * self.e_cache,
        }
    }

    /// E_b + E_c at δ = 1 [J]: the circuit energy of a slot spent backscattering.
    pub(crate) fn circuit_at_one(&self) -> f64 {
        self.e_back + self.e_cache
    }

    /// The build of the evaluation kernel this model runs.
    pub fn simd(&self) -> Simd {
        self.simd
    }

    /// This model with another build of its kernel, for comparing builds on one machine
    /// (tests, benchmarks). [`Model::new`] picks the widest build the CPU runs.
    pub fn with_simd(mut self, simd: Simd) -> Result<Model, Unsupported> {
        if !simd.supported() {
            return Err(Unsupported(simd));
        }
        self.simd = simd;
        Ok(self)
    }

    /// The kernel: the [`Extremes`] of each slot `i` of `0..N` along the waypoints `0..=N`,
    /// given to `sink` in slot order, on this model's [`Simd`] build. The sink is moved in
    /// and handed back, so that what it holds (a fitness's running sums) lives in the
    /// kernel's registers, not behind a reference.
    #[inline]
    pub(crate) fn extremes<W, S>(&self, waypoint: W, sink: S) -> S
    where
        W: Waypoints,
        S: Sink,
    {
        match self.simd {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: `simd` is only ever a build the CPU runs (Model::new, Model::with_simd).
            #[allow(unsafe_code)]
            Simd::Avx512 => unsafe { self.extremes_avx512(&waypoint, sink) },
            #[cfg(target_arch = "x86_64")]
            // SAFETY: as above.
            #[allow(unsafe_code)]
            Simd::Avx2 => unsafe { self.extremes_avx2(&waypoint, sink) },
            _ => self.extremes_batched::<Separate, W, S>(&waypoint, sink),
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,fma")]
    fn extremes_avx512<W, S>(&self, waypoint: &W, sink: S) -> S
    where
        W: Waypoints,
        S: Sink,
    {
        self.extremes_batched::<Fused, W, S>(waypoint, sink)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn extremes_avx2<W, S>(&self, waypoint: &W, sink: S) -> S
    where
        W: Waypoints,
        S: Sink,
    {
        self.extremes_batched::<Fused, W, S>(waypoint, sink)
    }

    #[inline(always)]
    fn extremes_batched<A: MulAdd, W, S>(&self, waypoint: &W, sink: S) -> S
    where
        W: Waypoints,
        S: Sink,
    {
        let mut sink = sink;
        let mut first = 0;
        // One buffer for every batch: each stage writes the lanes the next reads.
        let mut at = [[0.0; 2]; LANES + 1];
        let mut b = Batch::default();
        while first < self.n {
            let len = LANES.min(self.n - first);
            // Whole vectors of eight; lanes past the end hover at the last waypoint (and
            // are not reported).
            let vectors = len.div_ceil(VECTOR);
            waypoint.fill(first, len, &mut at[..=vectors * VECTOR]);
            // The five stages of `extremes_with`, each over the whole batch, a vector of
            // eight lanes at a time (a fixed trip count: no scalar remainder).
            for v in 0..vectors {
                for k in v * VECTOR..(v + 1) * VECTOR {
                    (b.step[k], b.su[k], b.du[k]) = self.stage_geometry::<A>(at[k], at[k + 1]);
                }
            }
            for v in 0..vectors {
                for k in v * VECTOR..(v + 1) * VECTOR {
                    (b.su[k], b.du[k]) = self.stage_gains::<A>(b.su[k], b.du[k]);
                }
            }
            // The J0 series as short as the scenario's speeds allow (a faster slot takes
            // the general form below).
            if self.short_j0 {
                self.stage_snrs_batch::<A>(&mut b, vectors, (bessel::j0_short_with::<A>, bessel::SHORT_MAX));
            } else {
                self.stage_snrs_batch::<A>(&mut b, vectors, (bessel::j0_series_with::<A>, bessel::SERIES_MAX));
            }
            for v in 0..vectors {
                for k in v * VECTOR..(v + 1) * VECTOR {
                    (b.u[k], b.d[k]) = self.bits_pair_fast::<A>(b.u[k], b.d[k]);
                }
            }
            for v in 0..vectors {
                for k in v * VECTOR..(v + 1) * VECTOR {
                    (b.e_fly[k], b.harvest[k]) = self.stage_energy(b.step[k], b.su[k]);
                }
            }
            // The slots outside the fast forms' ranges, again with the general forms.
            for k in 0..len {
                if b.exact[k] != 0.0 {
                    let x = self.extremes_exact::<A>(at[k], at[k + 1]);
                    (b.step[k], b.u[k], b.d[k], b.e_fly[k], b.harvest[k]) =
                        (x.step, x.bits_u, x.bits_d, x.e_fly, x.harvest);
                }
            }
            let columns = Columns {
                step: &b.step[..len],
                bits_u: &b.u[..len],
                bits_d: &b.d[..len],
                e_fly: &b.e_fly[..len],
                harvest: &b.harvest[..len],
            };
            sink.batch(first, &columns);
            first += len;
        }
        sink
    }

    /// Stage 3 over a batch's vectors, with the given J0 series and its range.
    #[inline(always)]
    fn stage_snrs_batch<A: MulAdd>(&self, b: &mut Batch, vectors: usize, j0: (impl Fn(f64) -> f64 + Copy, f64)) {
        for v in 0..vectors {
            for k in v * VECTOR..(v + 1) * VECTOR {
                let (u, d, outside) = self.stage_snrs::<A>(b.step[k], b.su[k], b.du[k], j0);
                (b.u[k], b.d[k], b.exact[k]) = (u, d, if outside { 1.0 } else { 0.0 });
            }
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
            self.free_waypoint(genome[j - 1], genome[m + j - 1])
        }
    }

    /// The free waypoint whose x and y genes are `x`, `y`.
    #[inline(always)]
    pub(crate) fn free_waypoint(&self, x: f64, y: f64) -> [f64; 2] {
        [self.area_lo[0] + x * self.area_width[0], self.area_lo[1] + y * self.area_width[1]]
    }

    /// The fitness from the kernel's sums and the trajectory's clearance from the
    /// keep-out zones ([`Model::clearance_along`]).
    fn finish(&self, acc: &Acc, keep_out: f64) -> (Fitness, Slacks) {
        let t = &acc.totals();
        let slack = Slacks {
            relay: self.relay_base + t.bits_u - t.bits_d,
            demand: t.bits_d - self.demand,
            energy: match self.energy {
                EnergyForm::Total => t.e_harvest_j - t.e_consumed_j,
                EnergyForm::Causal => acc.min_energy_prefix,
            },
            speed: acc.min_step_slack(),
            keep_out,
        };
        let scale = Slacks {
            relay: self.demand_scale,
            demand: self.demand_scale,
            energy: t.e_consumed_j.max(f64::MIN_POSITIVE),
            speed: self.step_max,
            keep_out: if keep_out.is_finite() { self.step_max } else { f64::INFINITY },
        };
        let mut violation = 0.0;
        let mut feasible = true;
        for (s, sc) in slack.with_scales(&scale) {
            // NaN slacks (a degenerate genome) count as infeasible.
            if s.is_nan() || s < -FEASIBILITY_TOLERANCE * sc {
                feasible = false;
            }
            // Without keep-out zones that slack and its scale are +∞: −∞/∞ is NaN, and
            // f64::max gives the 0.0 (no shortfall).
            let shortfall = (-s / sc).max(0.0);
            violation += if shortfall.is_nan() { f64::INFINITY } else { shortfall };
        }
        (Fitness { delivered_bits: t.bits_d, slack, violation, feasible }, scale)
    }

    /// The fitness of slots given by the columns of their [`Extremes`] (step, bits_u,
    /// bits_d, e_fly, harvest) and their ratios δ: the kernel's sums.
    pub(crate) fn fitness_of_columns(
        &self,
        [step, bits_u, bits_d, e_fly, harvest]: [&[f64]; 5],
        delta: &[f64],
        keep_out: f64,
    ) -> Fitness {
        let n = delta.len();
        let columns = Columns {
            step: &step[..n],
            bits_u: &bits_u[..n],
            bits_d: &bits_d[..n],
            e_fly: &e_fly[..n],
            harvest: &harvest[..n],
        };
        let mut acc = Acc::new();
        match self.simd {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: `simd` is only ever a build the CPU runs (Model::new, Model::with_simd).
            #[allow(unsafe_code)]
            Simd::Avx512 | Simd::Avx2 => unsafe { self.add_avx2(&mut acc, &columns, delta) },
            _ => acc.add_batch(self, &columns, delta),
        }
        self.finish(&acc, keep_out).0
    }

    /// [`Acc::add_batch`] on AVX2 vectors. The sums have no multiply-add to fuse, so every
    /// build gives the same bits; this one only adds four lanes at a time.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn add_avx2(&self, acc: &mut Acc, columns: &Columns<'_>, delta: &[f64]) {
        acc.add_batch(self, columns, delta);
    }

    /// What a genome with a NaN or infinite gene evaluates to.
    fn degenerate() -> Fitness {
        Fitness {
            delivered_bits: 0.0,
            slack: Slacks { relay: f64::NAN, demand: f64::NAN, energy: f64::NAN, speed: f64::NAN, keep_out: f64::NAN },
            violation: f64::INFINITY,
            feasible: false,
        }
    }

    /// Whether every gene is finite (else the genome is [`Model::degenerate`]), on AVX2
    /// when this model's build is AVX2 or AVX-512.
    pub(crate) fn all_finite(&self, genome: &[f64]) -> bool {
        match self.simd {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: `simd` is only ever a build the CPU runs (Model::new, Model::with_simd).
            #[allow(unsafe_code)]
            Simd::Avx512 | Simd::Avx2 => unsafe { all_finite_avx2(genome) },
            _ => all_finite_on(genome),
        }
    }

    /// The fitness of a genome (see [`crate::genome`]): allocation-free, the hot path.
    ///
    /// The genome must have [`Model::genome_len`] values in [0, 1].
    /// A genome with a NaN or infinite value is infeasible with infinite violation.
    /// The result is bit for bit that of [`Model::fitness_of`] on the decoded solution
    /// and of [`Model::evaluate`]'s totals (one kernel, this model's [`Simd`] build).
    pub fn fitness(&self, genome: &[f64]) -> Fitness {
        debug_assert_eq!(genome.len(), self.genome_len());
        if !self.all_finite(genome) {
            return Model::degenerate();
        }
        self.fitness_along(GenomePath { model: self, genome }, &genome[2 * (self.n - 1)..]).0
    }

    /// [`Model::fitness`] and the scale each slack's tolerance is relative to (as
    /// [`Report::slack_scale`]): slack / scale is the constraint value a general-purpose
    /// optimizer sees, feasible at ≥ −[`FEASIBILITY_TOLERANCE`]. A genome with a NaN or
    /// infinite value has NaN slacks and unit scales.
    pub fn fitness_scaled(&self, genome: &[f64]) -> (Fitness, Slacks) {
        debug_assert_eq!(genome.len(), self.genome_len());
        if !self.all_finite(genome) {
            let one = Slacks { relay: 1.0, demand: 1.0, energy: 1.0, speed: 1.0, keep_out: 1.0 };
            return (Model::degenerate(), one);
        }
        self.fitness_along(GenomePath { model: self, genome }, &genome[2 * (self.n - 1)..])
    }

    #[inline(always)]
    fn fitness_along(&self, waypoint: impl Waypoints, delta: &[f64]) -> (Fitness, Slacks) {
        let keep_out = self.clearance_along(&waypoint);
        let sum = self.extremes(waypoint, Sum { model: self, delta, acc: Acc::new() });
        self.finish(&sum.acc, keep_out)
    }

    /// The fitness of a solution; it must have passed [`Model::check_solution`].
    pub fn fitness_of(&self, solution: &Solution) -> Fitness {
        self.fitness_along(|j| solution.waypoints[j], &solution.delta).0
    }

    /// The full report of a solution; it must have passed [`Model::check_solution`].
    /// Its objective, slacks and totals are [`Model::fitness_of`]'s, and its per-slot
    /// bits and energies sum to its totals in [`sum4`]'s order.
    pub fn evaluate(&self, solution: &Solution) -> Report {
        /// The fitness's sums, and each slot's row.
        struct Rows<'a> {
            sum: Sum<'a>,
            waypoints: &'a [[f64; 2]],
            t: SlotTable,
        }
        impl Sink for Rows<'_> {
            fn batch(&mut self, first: usize, b: &Columns<'_>) {
                self.sum.batch(first, b);
                let t = &mut self.t;
                for k in 0..b.len() {
                    let (i, delta) = (first + k, self.sum.delta[first + k]);
                    let s = self.sum.model.slot_from(self.waypoints[i], &b.extremes(k), delta);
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
            }
        }
        let w = &solution.waypoints;
        let sum = Sum { model: self, delta: &solution.delta, acc: Acc::new() };
        let Rows { sum: Sum { acc, .. }, t, .. } =
            self.extremes(|j| w[j], Rows { sum, waypoints: w, t: SlotTable::default() });
        let (fitness, slack_scale) = self.finish(&acc, self.clearance_along(&|j: usize| w[j]));
        Report {
            delivered_bits: fitness.delivered_bits,
            delivered_mbit: fitness.delivered_bits * 1e-6,
            feasible: fitness.feasible,
            violation: fitness.violation,
            slack: fitness.slack,
            slack_scale,
            totals: acc.totals(),
            slots: t,
            keep_out_clearance_m: self.clearance_per_zone(w),
        }
    }

    /// The flight area's lower corner [m].
    pub fn area_lo(&self) -> [f64; 2] {
        self.area_lo
    }

    /// The flight area's extent along x and y [m].
    pub fn area_width(&self) -> [f64; 2] {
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

/// [`Model::all_finite`]'s test, for each build.
#[inline(always)]
fn all_finite_on(genome: &[f64]) -> bool {
    genome.iter().fold(true, |ok, g| ok & g.is_finite())
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn all_finite_avx2(genome: &[f64]) -> bool {
    all_finite_on(genome)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn wiggle(n: usize) -> Solution {
        let waypoints = (0..=n)
            .map(|i| {
                let t = i as f64 / n as f64;
                [10.0 + 40.0 * t + (7.0 * t).sin(), 15.0 + 10.0 * (3.0 * t).cos()]
            })
            .collect();
        let delta = (0..n).map(|i| 0.5 + 0.4 * (i as f64 * 0.37).sin()).collect();
        Solution { waypoints, delta }
    }

    /// The AVX2 and AVX-512 builds run the same operations (with fused multiply-adds) on
    /// vectors of different widths, so they give the same bits, at every Doppler form,
    /// for a slot count that is not a multiple of the lanes.
    #[test]
    fn both_fma_builds_give_the_same_bits() {
        let fma: Vec<Simd> = Simd::available().into_iter().filter(|s| *s != Simd::Portable).collect();
        for doppler in ["j0-squared", "j0", "none"] {
            let m = Model::seed_with(&["time.flight_s=6.5", &format!("channel.doppler={doppler}")]).unwrap();
            let s = wiggle(m.slots());
            let all: Vec<Fitness> = fma.iter().map(|&b| m.clone().with_simd(b).unwrap().fitness_of(&s)).collect();
            for f in &all[1..] {
                assert_eq!(f, &all[0], "{doppler}");
            }
        }
    }

    /// Every build finds a non-finite gene wherever it is (the vectors' remainder too),
    /// and passes a finite genome, however large its genes.
    #[test]
    fn every_build_finds_a_non_finite_gene() {
        for simd in Simd::available() {
            let m = Model::seed_with(&["time.flight_s=6.5"]).unwrap().with_simd(simd).unwrap();
            let len = m.genome_len();
            assert!(m.all_finite(&vec![f64::MAX; len]), "{simd}");
            for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                for at in 0..len {
                    let mut g = vec![0.5; len];
                    g[at] = bad;
                    assert!(!m.all_finite(&g), "{simd}: {bad} at {at}");
                    let f = m.fitness(&g);
                    assert!(!f.feasible && f.violation == f64::INFINITY, "{simd}: {bad} at {at}: {f:?}");
                }
            }
        }
    }

    /// On every build, the report's objective and slacks are the fitness's, and its
    /// per-slot bits and energies add up to its totals (in sum4's order).
    #[test]
    fn the_report_agrees_with_the_fitness_exactly() {
        for simd in Simd::available() {
            let m = Model::seed_with(&["time.flight_s=6.5"]).unwrap().with_simd(simd).unwrap();
            let s = wiggle(m.slots());
            let f = m.fitness_of(&s);
            let r = m.evaluate(&s);
            assert_eq!(
                (r.delivered_bits, r.slack, r.feasible, r.violation),
                (f.delivered_bits, f.slack, f.feasible, f.violation)
            );
            // In the documented order (sum4), written out here.
            let sum = |v: &[f64]| {
                let lane = |r: usize| v.iter().skip(r).step_by(4).fold(0.0, |a, b| a + b);
                (lane(0) + lane(1)) + (lane(2) + lane(3))
            };
            assert_eq!(sum(&r.slots.bits_d), r.totals.bits_d, "{simd}");
            assert_eq!(sum(&r.slots.bits_u), r.totals.bits_u, "{simd}");
            assert_eq!(sum(&r.slots.e_harvest_j), r.totals.e_harvest_j, "{simd}");
            assert_eq!(sum(&r.slots.e_fly_j), r.totals.e_fly_j, "{simd}");
            let consumed: Vec<f64> =
                (0..m.slots()).map(|i| r.slots.e_fly_j[i] + r.slots.e_back_j[i] + r.slots.e_cache_j[i]).collect();
            assert_eq!(sum(&consumed), r.totals.e_consumed_j, "{simd}");
        }
    }

    /// A genome's batch of waypoints is its waypoints one at a time, at every batch
    /// position and padding, for slot counts below, at and around the batch length.
    #[test]
    fn a_genomes_batch_fill_is_its_waypoints_one_by_one() {
        struct OneByOne<'a>(GenomePath<'a>);
        impl Waypoints for OneByOne<'_> {
            fn waypoint(&self, j: usize) -> [f64; 2] {
                self.0.waypoint(j)
            }
        }
        for n in [1, 2, 3, 31, 32, 33, 40, 65] {
            let m = Model::seed_with(&[&format!("time.flight_s={}", n as f64 * 0.5)]).unwrap();
            assert_eq!(m.slots(), n);
            let genome: Vec<f64> = (0..m.genome_len()).map(|g| (g as f64 * 0.618).fract()).collect();
            let path = GenomePath { model: &m, genome: &genome };
            let mut first = 0;
            while first < n {
                let len = LANES.min(n - first);
                for pad in 0..VECTOR {
                    let (mut fast, mut plain) =
                        (vec![[f64::NAN; 2]; len + 1 + pad], vec![[f64::NAN; 2]; len + 1 + pad]);
                    path.fill(first, len, &mut fast);
                    OneByOne(path).fill(first, len, &mut plain);
                    assert_eq!(fast, plain, "N = {n}, batch from {first}, {pad} padding");
                }
                first += len;
            }
        }
    }

    #[test]
    fn a_build_the_cpu_lacks_is_refused() {
        let m = Model::seed_with(&[]).unwrap();
        assert_eq!(m.simd(), Simd::detected());
        for simd in Simd::ALL {
            assert_eq!(m.clone().with_simd(simd).is_ok(), simd.supported(), "{simd}");
        }
    }

    #[test]
    fn a_scenario_whose_quantities_overflow_is_refused_naming_the_key() {
        let e = Model::seed_with(&["channel.bandwidth_hz=1e308"]).unwrap_err();
        assert_eq!(e.0[0].key, "channel.bandwidth_hz", "{e}");
        assert!(e.0[0].reason.contains("overflow"), "{e}");
        // Large but computable values pass.
        Model::seed_with(&["channel.bandwidth_hz=1e200"]).unwrap();
        Model::seed_with(&["power.p_wpt_w=1e308"]).unwrap();
    }

    #[test]
    fn a_kernel_that_disagrees_with_the_portable_one_is_replaced() {
        let m = Model::seed_with(&[]).unwrap();
        assert_eq!(m.kernel_fallback(), None, "the builds here agree");
        let portable = m.clone().with_simd(Simd::Portable).unwrap();
        assert!(m.agrees_with(&portable));
        // A reference whose numbers differ by far more than the bound: every wider
        // build is refused in turn, down to the portable one.
        let off = Model::seed_with(&["channel.bandwidth_hz=1000000.01"]).unwrap();
        let mut wide = m.clone();
        wide.settle_kernel(&off);
        assert_eq!(wide.simd(), Simd::Portable);
        assert_eq!(wide.kernel_fallback(), (Simd::detected() != Simd::Portable).then_some(Simd::detected()));
        // Within the bound (a relative 1e-14) is agreement.
        let near = Model::seed_with(&["channel.bandwidth_hz=1000000.00000001"]).unwrap();
        assert!(m.agrees_with(&near));
    }
}
