//! The exact time split: for a fixed trajectory, the ratios δ that deliver the most bits
//! (docs/model.md §13).
//!
//! With the waypoints fixed, every step, speed, ζ_i and rate is fixed, and each slot's
//! bits and energy are affine in its δ_i (M17, M18, M25): with a_i = D_d^i(1),
//! u_i = D_u^i(1), h_i = E_h^i(0), f_i = E_fly^i and c_i = E_back^i(1) + E_cach^i(1),
//!
//! ```text
//! maximize   Σ a_i δ_i
//! subject to Σ (a_i − u_i) δ_i ≤ τξ                         relay (M28)
//!            Σ_{i ∈ P} (h_i + c_i) δ_i ≤ Σ_{i ∈ P} (h_i − f_i) energy (M30: P = all slots;
//!                                                           M31: every prefix 1..n)
//!            0 ≤ δ_i ≤ 1
//! ```
//!
//! and the demand (M29), Σ a_i δ_i ≥ ξ, holds for some δ exactly when it holds at the
//! optimum, so it is checked there instead of being a row. The coefficients are the
//! model's own per-slot values ([`Model::split_terms`]), so no formula is written here.
//!
//! Every energy weight h_i + c_i is ≥ 0 and τξ ≥ 0, so δ = 0 minimizes every row: the
//! program is feasible exactly when the energy rows hold at δ = 0, and then δ = 0 is a
//! feasible vertex. [`SplitTerms::solve`] starts there and runs the primal simplex method
//! with bounded variables (Dantzig's pricing, Bland's rule once pivots stall, so it
//! cannot cycle) on m = 2 rows (total energy) or N + 1 (causal), with a dense basis
//! inverse. At the end the basic values are recomputed from the basis by Gaussian
//! elimination, so the product-form updates leave no drift. Each pivot costs O(m N);
//! with two rows a split of N = 40 slots takes a few microseconds, against milliseconds
//! for an interior-point solver.
//!
//! The rows are scaled by the model's slack scales (ξ for the bits, Σ E_con at δ = 1 for
//! the energy), so the tolerances below are relative ones.

use crate::model::{Extremes, FEASIBILITY_TOLERANCE, Fitness, GenomePath, Model, Waypoints, sum4, sum4_by};
use crate::scenario::EnergyForm;

/// A reduced cost counts as improving above this (scaled units).
const COST_TOLERANCE: f64 = 1e-12;
/// A basic variable limits a step only through a pivot entry above this.
const PIVOT_TOLERANCE: f64 = 1e-11;

/// The linear program of one trajectory's split: the model's per-slot coefficients.
#[derive(Debug, Clone, PartialEq)]
pub struct SplitTerms {
    /// Δ_i, each slot's step \[m\] (not a coefficient: the fitness of a split needs it).
    pub step: Vec<f64>,
    /// a_i = D_d^i at δ_i = 1 \[bit\].
    pub bits_d: Vec<f64>,
    /// u_i = D_u^i at δ_i = 1 \[bit\].
    pub bits_u: Vec<f64>,
    /// h_i = E_h^i at δ_i = 0 \[J\].
    pub harvest: Vec<f64>,
    /// f_i = E_fly^i \[J\].
    pub fly: Vec<f64>,
    /// c_i = E_back^i + E_cach^i at δ_i = 1 \[J\] (the same in every slot).
    pub circuit: f64,
    /// τξ \[bit\].
    pub relay_base: f64,
    /// ξ \[bit\].
    pub demand: f64,
    /// The total (M30) or causal (M31) energy constraint.
    pub energy: EnergyForm,
}

/// What [`SplitTerms::solve`] found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SplitStatus {
    /// The δ written is optimal and meets every constraint.
    Optimal,
    /// The δ written is optimal for the relay and energy rows but delivers less than the
    /// demand ξ: no δ meets the demand on this trajectory (the δ written misses it by the
    /// least).
    DemandUnmet,
    /// The energy constraint fails even at δ = 0: no δ is feasible on this trajectory.
    /// Nothing was written.
    EnergyUnmet,
    /// The simplex method hit its iteration bound (never seen; a guard). Nothing was
    /// written.
    Unsolved,
}

impl SplitStatus {
    /// Whether a δ was written.
    pub fn wrote(self) -> bool {
        matches!(self, SplitStatus::Optimal | SplitStatus::DemandUnmet)
    }
}

impl SplitTerms {
    /// No slots.
    fn empty() -> SplitTerms {
        SplitTerms {
            step: Vec::new(),
            bits_d: Vec::new(),
            bits_u: Vec::new(),
            harvest: Vec::new(),
            fly: Vec::new(),
            circuit: 0.0,
            relay_base: 0.0,
            demand: 0.0,
            energy: EnergyForm::Total,
        }
    }

    /// Number of slots N.
    pub fn slots(&self) -> usize {
        self.bits_d.len()
    }

    /// The bits Σ a_i δ_i a split delivers \[bit\].
    pub fn delivered(&self, delta: &[f64]) -> f64 {
        let n = self.slots().min(delta.len());
        let (a, delta) = (&self.bits_d[..n], &delta[..n]);
        sum4_by(n, |i| a[i] * delta[i])
    }

    /// The best split, written into `delta` (length N) unless the status says otherwise.
    pub fn solve(&self, delta: &mut [f64]) -> SplitStatus {
        self.solve_in(delta, &mut Work::default())
    }

    /// [`SplitTerms::solve`] with its buffers passed in.
    fn solve_in(&self, delta: &mut [f64], work: &mut Work) -> SplitStatus {
        let n = self.slots();
        assert_eq!(delta.len(), n, "one ratio per slot");
        let bit_scale = self.demand.max(1.0);
        // Sliced to N, so that the loops below need no bounds checks.
        let (d, u, h, f) = (&self.bits_d[..n], &self.bits_u[..n], &self.harvest[..n], &self.fly[..n]);
        let energy_scale = (sum4(f) + n as f64 * self.circuit).max(f64::MIN_POSITIVE);
        // With the total form, the energy row alone is a fractional knapsack; when its
        // greedy optimum also meets the relay row, it is the optimum of the whole program
        // (a relaxation's optimum that is feasible), and no matrix is built. Otherwise the
        // simplex method decides.
        let budget = match self.energy {
            EnergyForm::Total => {
                let budget = sum4_by(n, |i| h[i] - f[i]);
                // δ = 0 is where the energy row is loosest; within the model's tolerance it
                // counts as met (and then the row is held at its bound). NaN counts as unmet.
                if budget.is_nan() || budget / energy_scale < -FEASIBILITY_TOLERANCE {
                    return SplitStatus::EnergyUnmet;
                }
                let budget = budget.max(0.0);
                let Work { weight, order, .. } = work;
                weight.clear();
                weight.extend(h.iter().map(|h| h + self.circuit));
                energy_knapsack(d, weight, budget, delta, order);
                if sum4_by(n, |i| (d[i] - u[i]) * delta[i]) <= self.relay_base {
                    return self.demand_status(delta, bit_scale);
                }
                Some(budget)
            }
            EnergyForm::Causal => None,
        };
        let (per_bit, per_joule) = (1.0 / bit_scale, 1.0 / energy_scale);
        let Some(rows) = self.program_rows(work, per_bit, per_joule, budget.map(|b| b * per_joule)) else {
            return SplitStatus::EnergyUnmet;
        };
        let c: Vec<f64> = d.iter().map(|a| a * per_bit).collect();
        if !bounded_simplex(&Lp { rows, cols: n, a: &work.a, b: &work.b, c: &c }, delta) {
            return SplitStatus::Unsolved;
        }
        self.demand_status(delta, bit_scale)
    }

    /// The rows of the whole program, scaled (`per_bit` = 1/ξ, `per_joule` = 1/Σ E_con at
    /// δ = 1), into `work.a` (row-major) and `work.b`: the relay row, then the energy
    /// row (its bound given when the total form's has been computed) or every prefix's.
    /// The number of rows, or `None` when an energy row fails at δ = 0.
    fn program_rows(&self, work: &mut Work, per_bit: f64, per_joule: f64, total_bound: Option<f64>) -> Option<usize> {
        let n = self.slots();
        let rows = match self.energy {
            EnergyForm::Total => 2,
            EnergyForm::Causal => n + 1,
        };
        let Work { a, b, .. } = work;
        a.clear();
        a.resize(rows * n, 0.0);
        b.clear();
        b.resize(rows, 0.0);
        b[0] = self.relay_base * per_bit;
        for (ai, (d, u)) in a[..n].iter_mut().zip(self.bits_d.iter().zip(&self.bits_u)) {
            *ai = (d - u) * per_bit;
        }
        let mut prefix = 0.0;
        for i in 0..n {
            let weight = (self.harvest[i] + self.circuit) * per_joule;
            match self.energy {
                EnergyForm::Total => a[n + i] = weight,
                EnergyForm::Causal => {
                    prefix += (self.harvest[i] - self.fly[i]) * per_joule;
                    for r in (i + 1)..=n {
                        a[r * n + i] = weight;
                    }
                    b[i + 1] = prefix;
                }
            }
        }
        if let Some(bound) = total_bound {
            b[1] = bound;
        }
        // δ = 0 is where every energy row is loosest; within the model's tolerance it
        // counts as met (and then the row is held at its bound).
        for row in &mut b[1..] {
            // NaN counts as unmet.
            if row.is_nan() || *row < -FEASIBILITY_TOLERANCE {
                return None;
            }
            *row = row.max(0.0);
        }
        Some(rows)
    }

    /// Whether the split `delta` meets the demand.
    fn demand_status(&self, delta: &[f64], bit_scale: f64) -> SplitStatus {
        if self.delivered(delta) - self.demand >= -FEASIBILITY_TOLERANCE * bit_scale {
            SplitStatus::Optimal
        } else {
            SplitStatus::DemandUnmet
        }
    }
}

impl Model {
    /// The split program's coefficients along `waypoints` (N + 1 of them).
    pub fn split_terms(&self, waypoints: &[[f64; 2]]) -> SplitTerms {
        assert_eq!(waypoints.len(), self.slots() + 1, "N + 1 waypoints");
        self.split_terms_with(|j| waypoints[j])
    }

    /// The best split of `waypoints`: the ratios (δ = 0 when the status wrote none) and
    /// the status.
    pub fn best_split(&self, waypoints: &[[f64; 2]]) -> (Vec<f64>, SplitStatus) {
        let mut delta = vec![0.0; self.slots()];
        let status = self.split_terms(waypoints).solve(&mut delta);
        (delta, status)
    }

    /// Replaces the δ genes of a genome (see [`crate::genome`]) by the best split of its
    /// trajectory, when the status says one was written.
    pub fn split_genome(&self, genome: &mut [f64]) -> SplitStatus {
        self.split_genome_with(genome, |status, _, _| status)
    }

    /// [`Model::split_genome`], and the genome's fitness after it: bit for bit
    /// [`Model::fitness`] of the split genome, from the split's own coefficients (the
    /// kernel runs once, not twice).
    pub fn split_genome_fitness(&self, genome: &mut [f64]) -> (SplitStatus, Fitness) {
        assert_eq!(genome.len(), self.genome_len(), "a genome of 3N − 2 genes");
        if !self.all_finite(genome) {
            return (SplitStatus::Unsolved, self.fitness(genome));
        }
        let keep_out = self.clearance_along(&GenomePath { model: self, genome });
        self.split_genome_with(genome, |status, t, delta| {
            (status, self.fitness_of_columns([&t.step, &t.bits_u, &t.bits_d, &t.fly, &t.harvest], delta, keep_out))
        })
    }

    /// The split of a genome, then `then(status, terms, δ)`, in this thread's buffers (the
    /// islands split a genome per evaluation; the buffers outlive it).
    fn split_genome_with<T>(&self, genome: &mut [f64], then: impl FnOnce(SplitStatus, &SplitTerms, &[f64]) -> T) -> T {
        assert_eq!(genome.len(), self.genome_len(), "a genome of 3N − 2 genes");
        SCRATCH.with_borrow_mut(|(terms, work)| {
            self.split_terms_into(GenomePath { model: self, genome }, terms);
            let m = self.slots() - 1;
            let status = terms.solve_in(&mut genome[2 * m..], work);
            // A genome's genes stay in [0, 1] exactly.
            for g in &mut genome[2 * m..] {
                *g = g.clamp(0.0, 1.0);
            }
            then(status, terms, &genome[2 * m..])
        })
    }
}

/// The buffers of [`SplitTerms::solve`].
#[derive(Debug, Default)]
struct Work {
    a: Vec<f64>,
    b: Vec<f64>,
    /// The knapsack's weights h_i + c_i.
    weight: Vec<f64>,
    order: Order,
}

/// The knapsack's buffers: each item's rank key, and the sort keys.
#[derive(Debug, Default)]
struct Order {
    rank: Vec<u64>,
    keys: Vec<u64>,
}

thread_local! {
    /// Each thread's buffers for splitting genomes: allocation only, never state (every
    /// use overwrites what it reads).
    static SCRATCH: std::cell::RefCell<(SplitTerms, Work)> = std::cell::RefCell::new((SplitTerms::empty(), Work::default()));
}

impl Model {
    /// The coefficients along the waypoints `waypoint(0..=N)`.
    fn split_terms_with(&self, waypoint: impl Waypoints) -> SplitTerms {
        let mut t = SplitTerms::empty();
        self.split_terms_into(waypoint, &mut t);
        t
    }

    /// [`Model::split_terms_with`] into `t`'s buffers.
    fn split_terms_into(&self, waypoint: impl Waypoints, t: &mut SplitTerms) {
        let n = self.slots();
        for v in [&mut t.step, &mut t.bits_d, &mut t.bits_u, &mut t.harvest, &mut t.fly] {
            v.clear();
            v.resize(n, 0.0);
        }
        t.circuit = self.circuit_at_one();
        t.relay_base = self.relay_base();
        t.demand = self.demand();
        t.energy = self.scenario().link.energy;
        // Stores at the slot's index, not pushes: five pushes a slot would each wait on the
        // length the last one stored.
        let _ = self.extremes(waypoint, |i, x: &Extremes| {
            t.step[i] = x.step;
            t.bits_d[i] = x.bits_d;
            t.bits_u[i] = x.bits_u;
            t.fly[i] = x.e_fly;
            t.harvest[i] = x.harvest;
        });
    }
}

/// `maximize value·x subject to weight·x ≤ budget, 0 ≤ x ≤ 1` with `weight ≥ 0` and
/// `budget ≥ 0`: the items by value per weight, each taken whole while the budget lasts,
/// the first that does not fit in part (Dantzig's greedy rule, optimal for one row).
fn energy_knapsack(value: &[f64], weight: &[f64], budget: f64, x: &mut [f64], work: &mut Order) {
    // Weightless items first (their ratio is infinite), then by falling ratio, ties by
    // index. Each ratio becomes an integer, its IEEE bits in an order-preserving form,
    // reversed so that the largest comes first; the sort compares 64-bit keys that hold
    // such an integer's high bits with the item's index in the low ones (half the cost of
    // sorting both whole), and runs whose high bits tie are then put in the full order.
    let Order { rank, keys } = work;
    let index_bits = usize::BITS - value.len().saturating_sub(1).leading_zeros();
    let low = if index_bits >= 64 { u64::MAX } else { (1u64 << index_bits) - 1 };
    rank.clear();
    rank.extend(value.iter().zip(weight).map(|(&v, &w)| {
        // Divided first and selected after, so the loop has no branch.
        let ratio = v / w;
        let ratio = if w > 0.0 { ratio } else { f64::INFINITY };
        let bits = ratio.to_bits();
        let ascending = if bits >> 63 == 1 { !bits } else { bits | 1 << 63 };
        !ascending
    }));
    keys.clear();
    keys.extend(rank.iter().enumerate().map(|(i, &r)| (r & !low) | i as u64));
    keys.sort_unstable();
    let item = |key: u64| (key & low) as usize;
    // Ties are rare: one pass without branches says whether there are any.
    let tied = keys.windows(2).fold(false, |tied, w| tied | ((w[0] ^ w[1]) & !low == 0));
    if tied {
        let mut start = 0;
        for end in 1..=keys.len() {
            if end == keys.len() || keys[end] & !low != keys[start] & !low {
                if end - start > 1 {
                    keys[start..end].sort_unstable_by_key(|&k| (rank[item(k)], item(k)));
                }
                start = end;
            }
        }
    }
    let mut left = budget;
    let mut taken = keys.len();
    for (k, &key) in keys.iter().enumerate() {
        let i = item(key);
        if weight[i] <= left {
            x[i] = 1.0;
            left -= weight[i];
        } else {
            // The break item takes what is left; every later one nothing.
            x[i] = if left > 0.0 { left / weight[i] } else { 0.0 };
            taken = k + 1;
            break;
        }
    }
    for &key in &keys[taken..] {
        x[item(key)] = 0.0;
    }
}

/// `maximize c·x subject to A x ≤ b, 0 ≤ x ≤ 1`, with `b ≥ 0` (so x = 0 is feasible).
struct Lp<'a> {
    rows: usize,
    cols: usize,
    /// Row-major, `rows × cols`.
    a: &'a [f64],
    b: &'a [f64],
    c: &'a [f64],
}

/// Where a nonbasic variable sits, or that it is basic.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum At {
    Lower,
    Upper,
    Basic,
}

/// The primal simplex method with bounded variables on `lp`, from the slack basis at
/// x = 0. Variables `0..cols` are the x (bounds [0, 1]), `cols..cols + rows` the slacks
/// (bounds [0, ∞)). Writes the optimal x; false if the iteration bound was reached.
fn bounded_simplex(lp: &Lp<'_>, x: &mut [f64]) -> bool {
    let (m, n) = (lp.rows, lp.cols);
    let total = n + m;
    let upper = |j: usize| if j < n { 1.0 } else { f64::INFINITY };
    let cost = |j: usize| if j < n { lp.c[j] } else { 0.0 };
    let mut state = vec![At::Lower; total];
    let mut basis: Vec<usize> = (n..total).collect();
    for s in &mut state[n..] {
        *s = At::Basic;
    }
    let mut value = lp.b.to_vec();
    let mut inverse = vec![0.0; m * m];
    for r in 0..m {
        inverse[r * m + r] = 1.0;
    }
    let (mut dual, mut alpha) = (vec![0.0; m], vec![0.0; m]);
    let mut reduced = vec![0.0; total];
    let mut candidates: Vec<usize> = Vec::with_capacity(total);
    let mut bland = false;
    let mut stalled = 0;
    let mut moves = 0;
    let limit = 50 * total;
    let mut optimal = false;
    'price: while moves < limit {
        // Duals y = c_B B⁻¹ and the reduced costs of the nonbasic variables.
        for (k, y) in dual.iter_mut().enumerate() {
            *y = (0..m).map(|r| cost(basis[r]) * inverse[r * m + k]).sum();
        }
        candidates.clear();
        for j in 0..total {
            if state[j] == At::Basic {
                continue;
            }
            reduced[j] =
                if j < n { lp.c[j] - (0..m).map(|r| dual[r] * lp.a[r * n + j]).sum::<f64>() } else { -dual[j - n] };
            if gain(state[j], reduced[j]) > COST_TOLERANCE {
                candidates.push(j);
            }
        }
        if candidates.is_empty() {
            optimal = true;
            break;
        }
        // Dantzig's order (the largest gain first), or Bland's (the lowest index). A bound
        // flip changes no dual, so the next candidate is tried without pricing again.
        if !bland {
            candidates.sort_unstable_by(|&i, &k| gain(state[k], reduced[k]).total_cmp(&gain(state[i], reduced[i])));
        }
        for &j in &candidates {
            moves += 1;
            // The basic variables move by −t·sign·B⁻¹A_j as x_j moves by t·sign.
            for (r, al) in alpha.iter_mut().enumerate() {
                *al = if j < n {
                    (0..m).map(|k| inverse[r * m + k] * lp.a[k * n + j]).sum()
                } else {
                    inverse[r * m + (j - n)]
                };
            }
            let sign = if state[j] == At::Lower { 1.0 } else { -1.0 };
            // Ratio test; the entering variable's own bound first (a bound flip).
            let mut step = upper(j);
            let mut leave: Option<usize> = None;
            for r in 0..m {
                let g = sign * alpha[r];
                let limit = if g > PIVOT_TOLERANCE {
                    value[r].max(0.0) / g
                } else if g < -PIVOT_TOLERANCE && upper(basis[r]).is_finite() {
                    (upper(basis[r]) - value[r]).max(0.0) / -g
                } else {
                    continue;
                };
                let better = limit < step || (bland && limit == step && leave.is_some_and(|l| basis[r] < basis[l]));
                if better {
                    step = limit;
                    leave = Some(r);
                }
            }
            if !step.is_finite() {
                // Unbounded, impossible with every x bounded; a guard.
                return false;
            }
            for r in 0..m {
                value[r] -= sign * step * alpha[r];
            }
            let Some(r) = leave else {
                state[j] = if state[j] == At::Lower { At::Upper } else { At::Lower };
                continue;
            };
            let out = basis[r];
            state[out] = if sign * alpha[r] > 0.0 { At::Lower } else { At::Upper };
            value[r] = if sign > 0.0 { step } else { upper(j) - step };
            basis[r] = j;
            state[j] = At::Basic;
            let pivot = alpha[r];
            for k in 0..m {
                inverse[r * m + k] /= pivot;
            }
            for i in (0..m).filter(|&i| i != r) {
                let f = alpha[i];
                if f != 0.0 {
                    for k in 0..m {
                        inverse[i * m + k] -= f * inverse[r * m + k];
                    }
                }
            }
            if step == 0.0 {
                stalled += 1;
                bland |= stalled > m + 2;
            } else {
                stalled = 0;
            }
            continue 'price;
        }
        // Every candidate flipped: price again.
    }
    if !optimal {
        return false;
    }
    // x from the final basis: nonbasic x at their bounds, basic ones solved afresh from
    // B x_B = b − Σ_nonbasic A_j x_j.
    for (j, xj) in x.iter_mut().enumerate() {
        *xj = if state[j] == At::Upper { 1.0 } else { 0.0 };
    }
    let column = |j: usize, k: usize| {
        if j < n {
            lp.a[k * n + j]
        } else if j - n == k {
            1.0
        } else {
            0.0
        }
    };
    let mut system = vec![0.0; m * (m + 1)];
    for k in 0..m {
        let rhs = lp.b[k] - (0..n).filter(|&j| state[j] == At::Upper).map(|j| lp.a[k * n + j]).sum::<f64>();
        for (r, &v) in basis.iter().enumerate() {
            system[k * (m + 1) + r] = column(v, k);
        }
        system[k * (m + 1) + m] = rhs;
    }
    match gauss_solve(&mut system, m) {
        Some(solved) => {
            for (r, &v) in basis.iter().enumerate() {
                if v < n {
                    x[v] = solved[r].clamp(0.0, 1.0);
                }
            }
        }
        // A singular basis cannot come out of the pivots above (each pivot entry is
        // above the tolerance); keep the updated values if it ever does.
        None => {
            for (r, &v) in basis.iter().enumerate() {
                if v < n {
                    x[v] = value[r].clamp(0.0, 1.0);
                }
            }
        }
    }
    true
}

/// How much the objective gains per unit move of a nonbasic variable at `at` with
/// reduced cost `reduced` (up from its lower bound, down from its upper one).
fn gain(at: At, reduced: f64) -> f64 {
    if at == At::Lower { reduced } else { -reduced }
}

/// Solves the `m × m` system stored row-major with its right side as column `m`, by
/// Gaussian elimination with partial pivoting; `None` if singular.
fn gauss_solve(s: &mut [f64], m: usize) -> Option<Vec<f64>> {
    let w = m + 1;
    for col in 0..m {
        let p = (col..m).max_by(|&i, &k| s[i * w + col].abs().total_cmp(&s[k * w + col].abs()))?;
        if s[p * w + col] == 0.0 {
            return None;
        }
        if p != col {
            for k in 0..w {
                s.swap(p * w + k, col * w + k);
            }
        }
        for r in (col + 1)..m {
            let f = s[r * w + col] / s[col * w + col];
            if f != 0.0 {
                for k in col..w {
                    s[r * w + k] -= f * s[col * w + k];
                }
            }
        }
    }
    let mut out = vec![0.0; m];
    for r in (0..m).rev() {
        let tail: f64 = ((r + 1)..m).map(|k| s[r * w + k] * out[k]).sum();
        out[r] = (s[r * w + m] - tail) / s[r * w + r];
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Solution;

    fn model(sets: &[&str]) -> Model {
        Model::seed_with(sets).unwrap()
    }

    /// The split's value and feasibility as the model's exact check sees them.
    fn checked(m: &Model, w: &[[f64; 2]], delta: &[f64]) -> (f64, bool) {
        let f = m.fitness_of(&Solution { waypoints: w.to_vec(), delta: delta.to_vec() });
        (f.delivered_bits, f.feasible)
    }

    #[test]
    fn batched_extremes_equal_one_slot_at_a_time_with_every_fallback() {
        // N = 13 (not a multiple of the batch); fast speeds (J0 beyond its series) and
        // tiny powers (SNR below the ln(1 + SNR) range) take the exact forms.
        for sets in [
            &["time.flight_s=6.5"][..],
            &["time.flight_s=6.5", "geometry.v_max_mps=400", "power.p_u_w=1e-12", "power.p_s_w=1e-12"][..],
            &["time.flight_s=6.5", "geometry.v_max_mps=300", "channel.doppler=\"j0\"", "channel.sampling_s=0.05"][..],
        ] {
            let m = model(sets);
            let n = m.slots();
            // A zig-zag that reaches every corner of the area and every speed.
            let w: Vec<[f64; 2]> = (0..=n)
                .map(|j| {
                    let u = (j as f64 * 0.618_033_988_75).fract();
                    let lo = m.genome_waypoint(&vec![0.0; m.genome_len()], 1);
                    let hi = m.genome_waypoint(&vec![1.0; m.genome_len()], 1);
                    [lo[0] + u * (hi[0] - lo[0]), lo[1] + (1.0 - u) * (hi[1] - lo[1])]
                })
                .collect();
            // Each build's batch equals the same build's formulas one slot at a time, with
            // the general J0 and logarithm (the fast forms agree with them in their ranges).
            for simd in crate::Simd::available() {
                let m = m.clone().with_simd(simd).unwrap();
                let mut seen = 0;
                let _ = m.extremes(
                    |j| w[j],
                    |i, x: &Extremes| {
                        assert_eq!(i, seen);
                        let one = if simd == crate::Simd::Portable {
                            m.extremes_exact::<crate::fastmath::Separate>(w[i], w[i + 1])
                        } else {
                            m.extremes_exact::<crate::fastmath::Fused>(w[i], w[i + 1])
                        };
                        assert_eq!(*x, one, "{sets:?}, {simd}, slot {i}");
                        seen += 1;
                    },
                );
                assert_eq!(seen, n);
            }
        }
    }

    /// The coefficients are the slots' own values at δ = 0 and δ = 1 (as the slot report
    /// computes them): bits affine from 0, energy harvested only while not relaying, and
    /// the relay and demand rows' constants the slacks of δ = 0.
    #[test]
    fn the_split_terms_are_the_slots_at_zero_and_one() {
        for sets in [&[][..], &["power.p_wpt_w=\"30 dBW\"", "link.energy=\"causal\"", "time.flight_s=6.5"][..]] {
            let m = model(sets);
            let w = m.straight_solution(0.5).waypoints;
            let w: Vec<[f64; 2]> =
                w.iter().enumerate().map(|(j, p)| [p[0], p[1] + 3.0 * (j as f64 * 0.9).sin()]).collect();
            let t = m.split_terms(&w);
            let close = |a: f64, b: f64, what: &str, i: usize| {
                assert!((a - b).abs() <= 1e-9 * b.abs().max(1.0), "{sets:?} slot {i} {what}: {a} vs {b}")
            };
            for i in 0..m.slots() {
                let (s0, s1) = (m.slot(w[i], w[i + 1], 0.0), m.slot(w[i], w[i + 1], 1.0));
                close(t.bits_d[i], s1.bits_d, "a_i", i);
                close(t.bits_u[i], s1.bits_u, "u_i", i);
                close(t.harvest[i], s0.e_harvest, "h_i", i);
                close(t.fly[i], s0.e_consumed(), "f_i", i);
                close(t.fly[i] + t.circuit, s1.e_consumed(), "f_i + c", i);
                close(0.0, s0.bits_d, "D_d(0)", i);
                close(0.0, s1.e_harvest, "E_h(1)", i);
            }
            let zero = m.fitness_of(&Solution { waypoints: w.clone(), delta: vec![0.0; m.slots()] });
            close(t.relay_base, zero.slack.relay, "τξ", 0);
            close(t.demand, -zero.slack.demand, "ξ", 0);
        }
    }

    /// The fused split and fitness equals the split, then the fitness, bit for bit, on
    /// every build, whether or not the split wrote a δ, with either energy form, and at
    /// slot counts that are not a multiple of the sums' four lanes.
    #[test]
    fn the_fitness_of_a_split_is_the_fitness_of_the_split_genome() {
        for sets in [
            &[][..],
            &["power.p_wpt_w=\"34 dBW\""][..],
            &["power.p_wpt_w=\"10 dBW\""][..],
            &["time.flight_s=6.5"][..],
            &["time.flight_s=17.5", "link.energy=\"causal\"", "power.p_wpt_w=\"34 dBW\""][..],
        ] {
            for simd in crate::Simd::available() {
                let m = model(sets).with_simd(simd).unwrap();
                for k in 0..20 {
                    let mut g: Vec<f64> = (0..m.genome_len())
                        .map(|i| (0.5 + 0.45 * ((i * (k + 3)) as f64 * 0.37).sin()).clamp(0.0, 1.0))
                        .collect();
                    m.repair_genome(&mut g);
                    let mut split = g.clone();
                    let status = m.split_genome(&mut split);
                    let (fused_status, fitness) = m.split_genome_fitness(&mut g);
                    assert_eq!(g, split);
                    assert_eq!(fused_status, status);
                    assert_eq!(fitness, m.fitness(&split), "{sets:?}, {simd}, genome {k}");
                }
            }
        }
    }

    #[test]
    fn straight_path_at_40_dbw_is_feasible_and_beats_constant_splits() {
        let m = model(&[]);
        let w = m.straight_solution(0.5).waypoints;
        let (delta, status) = m.best_split(&w);
        assert_eq!(status, SplitStatus::Optimal);
        let (best, feasible) = checked(&m, &w, &delta);
        assert!(feasible, "{delta:?}");
        for k in 0..=100 {
            let (v, ok) = checked(&m, &w, &vec![k as f64 / 100.0; m.slots()]);
            assert!(!ok || v <= best * (1.0 + 1e-12), "constant δ {k}%: {v} > {best}");
        }
    }

    #[test]
    fn energy_only_is_the_greedy_knapsack() {
        // Demand and relay slack, energy binding: slots by bits per joule of δ.
        let m = model(&["link.demand_bits=1e3", "power.p_wpt_w=\"30 dBW\""]);
        let w = m.straight_solution(0.5).waypoints;
        let t = m.split_terms(&w);
        let (delta, status) = m.best_split(&w);
        assert_eq!(status, SplitStatus::Optimal);
        let n = t.slots();
        let weight: Vec<f64> = (0..n).map(|i| t.harvest[i] + t.circuit).collect();
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by(|&a, &b| (t.bits_d[b] / weight[b]).total_cmp(&(t.bits_d[a] / weight[a])));
        let mut budget: f64 = (0..n).map(|i| t.harvest[i] - t.fly[i]).sum();
        let mut greedy = 0.0;
        for i in order {
            let take = (budget / weight[i]).clamp(0.0, 1.0);
            greedy += take * t.bits_d[i];
            budget -= take * weight[i];
        }
        let got = t.delivered(&delta);
        assert!((got - greedy).abs() <= 1e-12 * greedy, "simplex {got} vs greedy {greedy}");
        assert!(delta.iter().filter(|&&d| d > 0.0 && d < 1.0).count() <= 1, "{delta:?}");
    }

    /// The knapsack reaches the sorted greedy rule's value, within the budget,
    /// with at most one item in part: on random items with ties and weightless ones.
    #[test]
    fn the_knapsack_is_the_greedy_optimum() {
        let mut state = 11u64;
        let mut uniform = || {
            state = state.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        for case in 0..2000 {
            let n = 1 + case % 45;
            let value: Vec<f64> = (0..n).map(|_| (uniform() * 4.0).floor() + 1.0).collect();
            let weight: Vec<f64> =
                (0..n).map(|_| if uniform() < 0.1 { 0.0 } else { (uniform() * 3.0).floor() + 1.0 }).collect();
            let budget = uniform() * weight.iter().sum::<f64>() * 1.2;
            let mut x = vec![f64::NAN; n];
            energy_knapsack(&value, &weight, budget, &mut x, &mut Order::default());
            let mut order: Vec<usize> = (0..n).collect();
            let ratio = |i: usize| if weight[i] > 0.0 { value[i] / weight[i] } else { f64::INFINITY };
            order.sort_by(|&a, &b| ratio(b).total_cmp(&ratio(a)));
            let (mut left, mut greedy) = (budget, 0.0);
            for i in order {
                let take = if weight[i] <= left { 1.0 } else { (left / weight[i]).max(0.0) };
                greedy += take * value[i];
                left = (left - take * weight[i]).max(0.0);
            }
            let got: f64 = value.iter().zip(&x).map(|(v, x)| v * x).sum();
            let used: f64 = weight.iter().zip(&x).map(|(w, x)| w * x).sum();
            assert!((got - greedy).abs() <= 1e-12 * greedy.max(1.0), "case {case}: {got} vs {greedy}");
            assert!(used <= budget * (1.0 + 1e-12), "case {case}: {used} > {budget}");
            assert!(x.iter().all(|v| (0.0..=1.0).contains(v)), "case {case}: {x:?}");
            assert!(x.iter().filter(|&&v| v > 0.0 && v < 1.0).count() <= 1, "case {case}: {x:?}");
        }
    }

    /// The items are taken in the full order (falling ratio, ties by index) when ratios
    /// differ only in their last bits, below the sort keys' resolution: the half-taken
    /// item and the whole ones are exactly those of that order.
    #[test]
    fn ratios_a_few_ulp_apart_are_taken_in_order() {
        let mut state = 5u64;
        let mut next = || {
            state = state.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
            state >> 33
        };
        for case in 0..300 {
            let n = 2 + case;
            // Values 1 + k ulp with k < 2048: many share the keys' high bits, some tie.
            let value: Vec<f64> = (0..n).map(|_| 1.0 + (next() % 2048) as f64 * f64::EPSILON).collect();
            let weight = vec![1.0; n];
            let whole = n / 2;
            let mut x = vec![f64::NAN; n];
            energy_knapsack(&value, &weight, whole as f64 + 0.5, &mut x, &mut Order::default());
            let mut order: Vec<usize> = (0..n).collect();
            order.sort_by(|&a, &b| value[b].total_cmp(&value[a]).then(a.cmp(&b)));
            let mut want = vec![0.0; n];
            for &i in &order[..whole] {
                want[i] = 1.0;
            }
            want[order[whole]] = 0.5;
            assert_eq!(x, want, "case {case}");
        }
    }

    #[test]
    fn impossible_energy_and_demand_are_reported() {
        let m = model(&["power.p_wpt_w=\"10 dBW\""]);
        let w = m.straight_solution(0.5).waypoints;
        let mut delta = vec![0.25; m.slots()];
        assert_eq!(m.split_terms(&w).solve(&mut delta), SplitStatus::EnergyUnmet);
        assert!(delta.iter().all(|&d| d == 0.25), "written although unmet: {delta:?}");
        let m = model(&["link.demand_bits=1e9"]);
        let (delta, status) = m.best_split(&w);
        assert_eq!(status, SplitStatus::DemandUnmet);
        let r = m.evaluate(&Solution { waypoints: w, delta });
        let met = |s: f64, scale: f64| s >= -FEASIBILITY_TOLERANCE * scale;
        assert!(!r.feasible, "{:?}", r.slack);
        assert!(met(r.slack.relay, r.slack_scale.relay) && met(r.slack.energy, r.slack_scale.energy), "{:?}", r.slack);
    }

    #[test]
    fn genome_split_writes_the_delta_genes_only() {
        let m = model(&["power.p_wpt_w=\"34 dBW\""]);
        let mut g = m.straight_genome(0.9);
        let before = g.clone();
        assert_eq!(m.split_genome(&mut g), SplitStatus::Optimal);
        let k = 2 * (m.slots() - 1);
        assert_eq!(g[..k], before[..k]);
        assert_ne!(g[k..], before[k..]);
        assert!(m.fitness(&g).feasible);
        let (delta, _) = m.best_split(&m.decode(&g).waypoints);
        assert_eq!(g[k..], delta[..]);
    }

    #[test]
    fn causal_energy_never_runs_dry() {
        let m = model(&["link.energy=\"causal\"", "power.p_wpt_w=\"34 dBW\""]);
        let w = m.straight_solution(0.5).waypoints;
        let (delta, status) = m.best_split(&w);
        assert_eq!(status, SplitStatus::Optimal);
        let r = m.evaluate(&Solution { waypoints: w.clone(), delta: delta.clone() });
        assert!(r.feasible, "{:?}", r.slack);
        // The causal optimum is at most the total one (one row is the sum of the others).
        let total = model(&["power.p_wpt_w=\"34 dBW\""]);
        let (td, _) = total.best_split(&w);
        assert!(r.delivered_bits <= total.split_terms(&w).delivered(&td) * (1.0 + 1e-12));
    }
}
