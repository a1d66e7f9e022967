//! The time-splitting block: with the trajectory fixed, the best ratios δ solve a linear
//! program (Tran et al., IEEE TVT 2022, doi 10.1109/TVT.2022.3155190, sub-problem in δ).
//!
//! With the waypoints fixed every step length, hence every speed and every ζ_i, is fixed,
//! so every per-slot rate is a constant, and each slot's bits and energy are affine in
//! δ_i. The coefficients are the model's own ([`Model::split_terms`]: a_i = D_d^i(1),
//! u_i = D_u^i(1), the harvest h_i at δ = 0, the flight energy f_i and the circuit energy
//! c at δ = 1), so no formula is written here. The LP is
//!
//! maximize Σ δ_i a_i
//! s.t. relay:  τξ + Σ δ_i (u_i − a_i) ≥ m ξ
//!      demand: Σ δ_i a_i − ξ ≥ m ξ
//!      energy: Σ_i (h_i − f_i) − δ_i (h_i + c) ≥ m E   (or each prefix sum, `causal`)
//!      0 ≤ δ_i ≤ 1,
//!
//! with a small relative margin m (an interior-point solution meets its constraints only
//! to the solver's tolerance; the margin keeps the result feasible for the model's exact
//! check); E = Σ (f_i + c) is the energy at δ = 1.
//!
//! The feasibility goal maximizes θ, the smallest of the normalized slacks, instead
//! (capped at `FEASIBILITY_CAP`), which always has a solution.

use skyisles_model::{EnergyForm, Model, Solution, SplitTerms};

use crate::conic::{Aff, Conic};

/// What a block maximizes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Goal {
    /// The delivered bits.
    Bits,
    /// The smallest normalized constraint slack.
    Feasibility,
}

/// The feasibility goal stops pushing the normalized slacks beyond this value.
pub(crate) const FEASIBILITY_CAP: f64 = 1e-2;

/// The constants of the LP for one trajectory.
#[derive(Debug, Clone)]
pub(crate) struct SplitLp {
    /// The model's coefficients.
    pub terms: SplitTerms,
    /// The normalization of the bit constraints, max(ξ, 1) [bit].
    pub bit_scale: f64,
    /// The normalization of the energy constraint: Σ E_con at δ = 1 [J].
    pub energy_scale: f64,
}

impl SplitLp {
    /// The LP of the trajectory `waypoints`.
    pub fn new(model: &Model, waypoints: &[[f64; 2]]) -> SplitLp {
        let terms = model.split_terms(waypoints);
        let energy_scale = terms.fly.iter().map(|f| f + terms.circuit).sum::<f64>().max(f64::MIN_POSITIVE);
        SplitLp { bit_scale: terms.demand.max(1.0), energy_scale, terms }
    }

    /// n_0^i: slot i's net energy at δ = 0 [J].
    pub fn net0(&self, i: usize) -> f64 {
        self.terms.harvest[i] - self.terms.fly[i]
    }

    /// n_1^i − n_0^i: what δ_i = 1 changes in slot i's net energy [J].
    pub fn dnet(&self, i: usize) -> f64 {
        -(self.terms.harvest[i] + self.terms.circuit)
    }

    /// The normalized constraint rows `slack(δ) / scale`, affine in the δ variables
    /// `delta_vars`: relay, demand, then one (total) or N (causal) energy rows.
    #[allow(clippy::needless_range_loop)] // several arrays indexed by slot
    fn rows(&self, delta_vars: &[usize]) -> Vec<Aff> {
        let t = &self.terms;
        let n = t.slots();
        let mut relay = Aff::constant(t.relay_base / self.bit_scale);
        let mut demand = Aff::constant(-t.demand / self.bit_scale);
        for i in 0..n {
            relay = relay.add(delta_vars[i], (t.bits_u[i] - t.bits_d[i]) / self.bit_scale);
            demand = demand.add(delta_vars[i], t.bits_d[i] / self.bit_scale);
        }
        let mut rows = vec![relay, demand];
        let mut prefix = Aff::default();
        for i in 0..n {
            prefix = prefix.plus(self.net0(i) / self.energy_scale).add(delta_vars[i], self.dnet(i) / self.energy_scale);
            if t.energy == EnergyForm::Causal {
                rows.push(prefix.clone());
            }
        }
        if t.energy == EnergyForm::Total {
            rows.push(prefix);
        }
        rows
    }

    /// Solves the LP for `goal` with relative margin `margin`; the ratios, clamped to
    /// [0, 1]. `None` when the bits goal has no feasible point (or the solver fails).
    pub fn solve(&self, goal: Goal, margin: f64) -> Option<Vec<f64>> {
        self.solve_to(goal, margin, Conic::DEFAULT_TOLERANCE)
    }

    /// [`SplitLp::solve`] with the solver's feasibility and gap tolerance `tolerance`.
    pub fn solve_to(&self, goal: Goal, margin: f64, tolerance: f64) -> Option<Vec<f64>> {
        let n = self.terms.slots();
        let mut c = Conic::with_tolerance(tolerance);
        let delta: Vec<usize> = (0..n).map(|_| c.var()).collect();
        let theta = match goal {
            Goal::Bits => {
                for (i, &d) in delta.iter().enumerate() {
                    // Objective in units of the demand scale, for conditioning.
                    c.minimize(d, -self.terms.bits_d[i] / self.bit_scale);
                }
                None
            }
            Goal::Feasibility => {
                let t = c.var();
                c.minimize(t, -1.0);
                c.nonneg(Aff::constant(FEASIBILITY_CAP).add(t, -1.0));
                Some(t)
            }
        };
        for row in self.rows(&delta) {
            let row = row.plus(-margin);
            c.nonneg(match theta {
                Some(t) => row.add(t, -1.0),
                None => row,
            });
        }
        for &d in &delta {
            c.nonneg(Aff::var(d, 1.0));
            c.nonneg(Aff::constant(1.0).add(d, -1.0));
        }
        let x = c.solve().ok()?;
        Some(delta.iter().map(|&d| x[d].clamp(0.0, 1.0)).collect())
    }
}

/// The LP-optimal δ for `waypoints` that the model's exact check finds feasible: the
/// LP with relative margin `margin`, retried with a tenfold margin (up to twice) when
/// solver round-off leaves the result infeasible. `None` when no such δ was found.
pub(crate) fn best_split(model: &Model, waypoints: &[[f64; 2]], margin: f64) -> Option<Vec<f64>> {
    let lp = SplitLp::new(model, waypoints);
    let mut m = margin;
    for _ in 0..3 {
        let delta = lp.solve(Goal::Bits, m)?;
        if model.fitness_of(&Solution { waypoints: waypoints.to_vec(), delta: delta.clone() }).feasible {
            return Some(delta);
        }
        m *= 10.0;
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scenario(sets: &[&str]) -> Model {
        Model::seed_with(sets).unwrap()
    }

    /// N = 4 one-second slots along a path that passes near the GBS and the user, demand
    /// low enough to be met; energy binds.
    fn small(form: &str) -> (Model, Vec<[f64; 2]>) {
        let m = scenario(&[
            "time.flight_s=4.0",
            "time.slot_s=1.0",
            "link.demand_bits=1.5e6",
            &format!("link.energy=\"{form}\""),
        ]);
        let w = vec![[0.0, 10.0], [5.0, 4.0], [10.0, 2.0], [15.0, 3.0], [20.0, 10.0]];
        (m, w)
    }

    fn value(m: &Model, w: &[[f64; 2]], delta: &[f64]) -> (f64, bool) {
        let f = m.fitness_of(&Solution { waypoints: w.to_vec(), delta: delta.to_vec() });
        (f.delivered_bits, f.feasible)
    }

    /// The exact optimum by enumerating the vertices of the 4-dimensional polytope:
    /// every choice of 4 active constraints among the rows and the bounds.
    fn vertex_optimum(lp: &SplitLp) -> f64 {
        let n = lp.terms.slots();
        let vars: Vec<usize> = (0..n).collect();
        // Each constraint as (a, b): a·δ + b ≥ 0.
        let mut cons: Vec<(Vec<f64>, f64)> = lp
            .rows(&vars)
            .into_iter()
            .map(|r| {
                let mut a = vec![0.0; n];
                for (v, c) in r.terms {
                    a[v] += c;
                }
                (a, r.constant)
            })
            .collect();
        for i in 0..n {
            let mut a = vec![0.0; n];
            a[i] = 1.0;
            cons.push((a.clone(), 0.0));
            a[i] = -1.0;
            cons.push((a, 1.0));
        }
        let k = cons.len();
        let mut best = f64::NEG_INFINITY;
        let mut pick = vec![0usize; n];
        fn rec(start: usize, depth: usize, k: usize, pick: &mut Vec<usize>, f: &mut dyn FnMut(&[usize])) {
            if depth == pick.len() {
                f(pick);
                return;
            }
            for j in start..k {
                pick[depth] = j;
                rec(j + 1, depth + 1, k, pick, f);
            }
        }
        rec(0, 0, k, &mut pick, &mut |set| {
            // Solve the n×n system a·δ = −b by Gaussian elimination with pivoting.
            let mut m: Vec<Vec<f64>> = set
                .iter()
                .map(|&j| {
                    let mut row = cons[j].0.clone();
                    row.push(-cons[j].1);
                    row
                })
                .collect();
            for col in 0..n {
                let p = (col..n).max_by(|&a, &b| m[a][col].abs().total_cmp(&m[b][col].abs())).unwrap();
                if m[p][col].abs() < 1e-12 {
                    return;
                }
                m.swap(col, p);
                #[allow(clippy::needless_range_loop)]
                for r in 0..n {
                    if r != col {
                        let f = m[r][col] / m[col][col];
                        for c2 in col..=n {
                            m[r][c2] -= f * m[col][c2];
                        }
                    }
                }
            }
            let x: Vec<f64> = (0..n).map(|i| m[i][n] / m[i][i]).collect();
            if cons.iter().all(|(a, b)| a.iter().zip(&x).map(|(p, q)| p * q).sum::<f64>() + b >= -1e-12) {
                best = best.max(x.iter().zip(&lp.terms.bits_d).map(|(d, b)| d * b).sum());
            }
        });
        best
    }

    #[test]
    fn lp_matches_brute_force_on_four_slots() {
        for form in ["total", "causal"] {
            let (m, w) = small(form);
            let lp = SplitLp::new(&m, &w);
            let delta = lp.solve(Goal::Bits, 1e-9).expect("the small LP is feasible");
            let (got, feasible) = value(&m, &w, &delta);
            assert!(feasible, "{form}: LP result infeasible: {delta:?}");

            // Grid search with the model's exact check.
            let steps = 20;
            let mut grid_best = f64::NEG_INFINITY;
            let mut d = [0.0; 4];
            for a in 0..=steps {
                for b in 0..=steps {
                    for c in 0..=steps {
                        for e in 0..=steps {
                            d = [a, b, c, e].map(|k| k as f64 / steps as f64);
                            let (v, ok) = value(&m, &w, &d);
                            if ok {
                                grid_best = grid_best.max(v);
                            }
                        }
                    }
                }
            }
            let _ = d;
            // The LP is at least as good as every grid point, and a grid point is
            // within one grid step of each coordinate of the optimum.
            let total: f64 = lp.terms.bits_d.iter().sum();
            assert!(got >= grid_best - 1e-6 * total, "{form}: LP {got} < grid {grid_best}");
            assert!(got <= grid_best + total / steps as f64, "{form}: LP {got} ≫ grid {grid_best}");
            // And it matches the exact vertex enumeration (margin 1e-9 costs ~nothing).
            let exact = vertex_optimum(&lp);
            assert!((got - exact).abs() <= 1e-6 * total, "{form}: LP {got} vs vertices {exact}");
            // Energy binds in this scenario, so the answer is not the trivial δ = 1.
            assert!(delta.iter().any(|&x| x < 0.99), "{form}: {delta:?}");
        }
    }

    /// With only the (total) energy constraint active the LP is a fractional knapsack:
    /// slots sorted by bits gained per joule, δ = 1 above a threshold ratio, δ = 0 below,
    /// at most one fractional slot at the threshold.
    #[test]
    fn energy_only_gives_a_threshold_rule() {
        let m = scenario(&["link.demand_bits=1e3", "power.p_wpt_w=\"30 dBW\""]);
        let w = m.straight_solution(0.5).waypoints;
        let lp = SplitLp::new(&m, &w);
        let delta = lp.solve(Goal::Bits, 1e-9).unwrap();
        let f = m.fitness_of(&Solution { waypoints: w.clone(), delta: delta.clone() });
        assert!(f.feasible);
        assert!(
            f.slack.relay > 0.1 * lp.bit_scale && f.slack.demand > 0.0,
            "relay/demand should be slack: {:?}",
            f.slack
        );
        // Cost per unit δ is −dnet (harvest lost plus circuit energy).
        let ratio: Vec<f64> = (0..delta.len()).map(|i| lp.terms.bits_d[i] / -lp.dnet(i)).collect();
        let fractional: Vec<usize> = (0..delta.len()).filter(|&i| delta[i] > 1e-6 && delta[i] < 1.0 - 1e-6).collect();
        assert!(fractional.len() <= 1, "more than one fractional slot: {fractional:?} {delta:?}");
        let on_min = (0..delta.len()).filter(|&i| delta[i] > 1e-6).map(|i| ratio[i]).fold(f64::INFINITY, f64::min);
        let off_max =
            (0..delta.len()).filter(|&i| delta[i] < 1.0 - 1e-6).map(|i| ratio[i]).fold(f64::NEG_INFINITY, f64::max);
        assert!(on_min >= off_max * (1.0 - 1e-9), "not a threshold rule: on {on_min} < off {off_max}");
        assert!(delta.iter().any(|&x| x > 0.5) && delta.iter().any(|&x| x < 0.5), "degenerate: {delta:?}");

        // The greedy knapsack reaches the same value.
        let mut order: Vec<usize> = (0..delta.len()).collect();
        order.sort_by(|&a, &b| ratio[b].total_cmp(&ratio[a]));
        let mut budget: f64 = (0..delta.len()).map(|i| lp.net0(i)).sum();
        let mut greedy = 0.0;
        for i in order {
            let take = (budget / -lp.dnet(i)).clamp(0.0, 1.0);
            greedy += take * lp.terms.bits_d[i];
            budget -= take * -lp.dnet(i);
        }
        assert!((f.delivered_bits - greedy).abs() < 1e-6 * greedy, "LP {} vs greedy {greedy}", f.delivered_bits);
    }

    #[test]
    fn feasibility_goal_finds_a_point_when_one_exists() {
        let (m, w) = small("total");
        let lp = SplitLp::new(&m, &w);
        let delta = lp.solve(Goal::Feasibility, 0.0).unwrap();
        assert!(value(&m, &w, &delta).1);
        // A demand beyond reach: the bits goal fails, the feasibility goal still answers.
        let m = scenario(&["time.flight_s=4.0", "time.slot_s=1.0", "link.demand_bits=1e9"]);
        let lp = SplitLp::new(&m, &w);
        assert!(lp.solve(Goal::Bits, 1e-9).is_none());
        assert!(lp.solve(Goal::Feasibility, 0.0).is_some());
    }

    /// The model's exact split (`skyisles_model::split`, a bounded simplex method) against
    /// clarabel's interior-point optimum of the same LP, on 1000 random trajectories and
    /// scenarios: feasible and infeasible ones, both energy forms, every constraint
    /// binding somewhere.
    #[test]
    fn exact_split_equals_clarabel_on_random_trajectories() {
        use rand::{Rng, SeedableRng};
        use skyisles_model::SplitStatus;
        let mut rng = rand_pcg::Pcg64::seed_from_u64(20261215);
        let mut seen = std::collections::BTreeMap::<String, usize>::new();
        for case in 0..1000 {
            let dbw = rng.random_range(26.0..46.0);
            let demand = 10f64.powf(rng.random_range(5.5..8.0));
            let cache = rng.random_range(0.0..0.6);
            let form = if case % 4 == 3 { "causal" } else { "total" };
            let flight = [10.0, 20.0, 30.0][case % 3];
            // Every fourth case a weak GBS and a strong cache transmitter, so that the
            // relay row binds too.
            let (p_s, p_u) = if case % 4 == 1 {
                (10f64.powf(rng.random_range(-6.0..-3.0)), 10f64.powf(rng.random_range(-2.0..0.5)))
            } else {
                (0.0398107, 5e-3)
            };
            let m = scenario(&[
                &format!("power.p_s_w={p_s}"),
                &format!("power.p_u_w={p_u}"),
                &format!("power.p_wpt_w=\"{dbw} dBW\""),
                &format!("link.demand_bits={demand}"),
                &format!("link.cache_fraction={cache}"),
                &format!("link.energy=\"{form}\""),
                &format!("time.flight_s={flight}"),
            ]);
            // The straight path with noise of a random spread, half of them repaired to
            // the speed limit.
            let spread = rng.random_range(0.0..0.3);
            let mut genome = m.straight_genome(0.5);
            for g in &mut genome {
                *g = (*g + spread * (rng.random::<f64>() - 0.5)).clamp(0.0, 1.0);
            }
            if case % 2 == 0 {
                m.repair_genome(&mut genome);
            }
            let w = m.decode(&genome).waypoints;
            let terms = m.split_terms(&w);
            let mut delta = vec![0.5; m.slots()];
            let status = terms.solve(&mut delta);
            *seen.entry(format!("{status:?}")).or_default() += 1;

            let lp = SplitLp::new(&m, &w);
            let clarabel = |lp: &SplitLp| {
                lp.solve_to(Goal::Bits, 0.0, 1e-12)
                    .map(|x| x.iter().zip(&lp.terms.bits_d).map(|(d, b)| d * b).sum::<f64>())
            };
            match status {
                SplitStatus::Optimal | SplitStatus::DemandUnmet => {
                    let ours = terms.delivered(&delta);
                    // Without the demand row the LP is feasible; its optimum is ours.
                    let reference =
                        clarabel(&SplitLp { terms: SplitTerms { demand: 0.0, ..lp.terms.clone() }, ..lp.clone() })
                            .unwrap_or_else(|| panic!("case {case}: clarabel found no optimum"));
                    let scale = reference.abs().max(1.0);
                    assert!(
                        (ours - reference).abs() <= 1e-9 * scale,
                        "case {case} ({status:?}): exact {ours} vs clarabel {reference} ({:e} relative)",
                        (ours - reference) / scale
                    );
                    // Feasible when it says so, by the model's own check (the speed slack
                    // aside: a random path may be too fast, which no δ changes).
                    let r = m.evaluate(&Solution { waypoints: w.clone(), delta: delta.clone() });
                    let met = |s: f64, sc: f64| s >= -skyisles_model::FEASIBILITY_TOLERANCE * sc;
                    assert!(met(r.slack.relay, r.slack_scale.relay), "case {case}: relay {:?}", r.slack);
                    assert!(met(r.slack.energy, r.slack_scale.energy), "case {case}: energy {:?}", r.slack);
                    assert_eq!(
                        met(r.slack.demand, r.slack_scale.demand),
                        status == SplitStatus::Optimal,
                        "case {case}: demand {:?}",
                        r.slack
                    );
                    // Away from the demand's edge clarabel agrees whether it is met.
                    if (ours - lp.terms.demand).abs() > 1e-6 * lp.bit_scale {
                        assert_eq!(clarabel(&lp).is_some(), status == SplitStatus::Optimal, "case {case}");
                    }
                }
                SplitStatus::EnergyUnmet => {
                    assert!(delta.iter().all(|&d| d == 0.5), "case {case}: δ written");
                    assert!(lp.solve_to(Goal::Bits, 0.0, 1e-12).is_none(), "case {case}: clarabel found a point");
                    assert!(
                        (0..m.slots()).map(|i| lp.net0(i)).sum::<f64>() < 0.0 || lp.terms.energy == EnergyForm::Causal,
                        "case {case}"
                    );
                }
                SplitStatus::Unsolved => panic!("case {case}: the simplex method hit its bound"),
            }
        }
        // Every outcome occurred.
        for status in ["Optimal", "DemandUnmet", "EnergyUnmet"] {
            assert!(seen.get(status).copied().unwrap_or(0) >= 20, "too few {status}: {seen:?}");
        }
    }
}
