//! The trajectory block: with the ratios δ fixed, the free waypoints are improved by
//! successive convex approximation (SCA) inside a trust region (Tran et al., IEEE TVT
//! 2022, doi 10.1109/TVT.2022.3155190; the propulsion restriction follows Zeng, Xu,
//! Zhang, IEEE TWC 2019, doi 10.1109/TWC.2019.2902559).
//!
//! # The surrogate, around the current waypoints q^k
//!
//! Slot i starts at q_i and steps Δq_i = q_{i+1} − q_i. Per slot the program has the
//! variables u_i, w_i (squared distances to ψ_s and ψ_d), t_i (step length), e_i (≥ t_i²),
//! p_i (≥ t_i³) and y_i (Zeng's induced-power slack); a = α/2, so a path gain is u^{−a}.
//!
//! 1. **Distances.** u_i ≥ ‖q_i − ψ_s‖² + (H − z_s)², w_i likewise for ψ_d: convex
//!    quadratic ≤ linear, written as the SOC ‖(2(q_i − ψ), 2(H − z), u_i − 1)‖ ≤ u_i + 1.
//!    Every rate and the harvest decrease in u and w, so a bound in terms of the slacks is
//!    a bound in terms of the true distances.
//! 2. **Rates at fixed ζ.** With ζ frozen, SNR_d = (c_b u^{−a} + c_c) w^{−a} and
//!    ln(1 + SNR_d) = LSE(0, ln c_b − a ln u − a ln w, ln c_c − a ln w): a log-sum-exp
//!    (convex, nondecreasing in each argument) of convex functions of (u, w), hence
//!    convex in (u, w). Its tangent plane at (u^k, w^k) is therefore a global lower bound,
//!    with ∂/∂u = −a SNR_b / (u (1 + SNR_d)) (SNR_b the backscatter part) and
//!    ∂/∂w = −a SNR_d / (w (1 + SNR_d)). The uplink ln(1 + c_u u^{−a}) is convex in u
//!    the same way. The SNR values and their backscatter part come from
//!    [`Model::snrs`], so no channel constant is written here.
//! 3. **Doppler.** ζ depends on the speed only, and the rates fall with ζ. The speed
//!    dependence enters as the first-order term (∂D/∂Δ)(t_i − Δ_i^k), the derivative
//!    taken numerically through [`Model::zeta`] at fixed distances and clipped to ≤ 0,
//!    so the term is concave in q (t_i ≥ ‖Δq_i‖ and a nonpositive coefficient). This
//!    part is accurate to first order only, not a global bound; see "Safeguard".
//! 4. **Harvest.** u^{−a} is convex, so E_h^i ≥ E_h^{i,k} (1 − a (u_i − u^k)/u^k)
//!    globally: a concave (affine) lower bound.
//! 5. **Propulsion.** P(V) = P0 (1 + λ1 V²) + P1 ι(V) + c3 V³ with V = t/σ_t; the
//!    profile and parasite terms are convex increasing in t, epigraphs e_i ≥ t_i²
//!    (rotated SOC) and p_i ≥ t_i³ (power cone p^{1/3} 1^{2/3} ≥ t). The induced term
//!    ι(V) = (√(1 + V⁴/4v0⁴) − V²/2v0²)^{1/2} is not convex; Zeng's slack y ≥ ι(V) is
//!    equivalent to y⁴ + y² V²/v0² ≥ 1, i.e. y^{−2} ≤ y² + V²/v0². The right side is
//!    convex, so replacing it by its tangent 2y^k y − (y^k)² + (2Δq^k·Δq − ‖Δq^k‖²)/(v0²σ_t²)
//!    (a lower bound) restricts the set: any feasible y still satisfies y ≥ ι(V).
//!    y^{−2} ≤ R is the power cone y^{2/3} R^{1/3} ≥ 1. So κσ_t (P0 + P0λ1 e/σ_t² + P1 y +
//!    c3 p/σ_t³) ≥ E_fly: a convex upper bound, and the energy constraint (total or every
//!    causal prefix) built from items 4 and 5 is a convex restriction: it holds for the
//!    true problem whenever it holds in the surrogate (ζ plays no part in energy).
//! 6. **Speed and area.** t_i ≥ ‖Δq_i‖ (SOC), t_i ≤ V_max σ_t; the free waypoints stay
//!    in the area and in the trust box ‖q_j − q_j^k‖_∞ ≤ r.
//! 7. **Relay.** τξ + Σ δ_i (D_u^i − D_d^i) ≥ 0 uses the lower bound of D_u and the same
//!    first-order expansion of D_d (an upper bound of D_d would need exponential cones,
//!    and the relay constraint has wide slack in every preset); first order only.
//! 8. **Keep-out zones.** For each segment and zone within reach of the trust region,
//!    both free ends in the half-plane (q − c_k)·u ≥ r_k, u the unit vector from c_k to
//!    the current segment's closest point (`KeepOut::escape`; docs/model.md (M56)): the
//!    whole segment stays clear, and a clear segment satisfies it.
//!
//! Every bound is tight at q^k (u = u^k, t = Δ^k, e = (Δ^k)², p = (Δ^k)³, y = ι(V^k)),
//! so the surrogate's value at q^k equals the true objective and a feasible q^k stays
//! feasible for the surrogate.
//!
//! # The joint step
//!
//! With δ fixed the block cannot trade energy for bits: the time-splitting LP has
//! already spent all the energy, so moving a harvest slot closer to ψ_s gains nothing
//! until the next LP, and the two blocks stall in a point that is optimal for each
//! block alone but not jointly (71.3 Mbit at 40 dBW from Tran's start, against 71.6
//! with the joint step and 73.05 with the joint step from the GBS-first start). With
//! option `joint_delta` the δ_i are variables of the same program. Each term where
//! δ_i multiplies a function of the waypoints is a product x·y of an affine function of
//! δ_i and an affine minorant of the other factor, and
//!
//! x y = x0 y + y0 x − x0 y0 + (x − x0)(y − y0) ≥ x0 y + y0 x − x0 y0 − (c(x − x0) − (y − y0)/c)²/4
//!
//! for every c > 0, because 4 dx dy = (c dx + dy/c)² − (c dx − dy/c)². The right side
//! is concave (the square goes into an epigraph variable, a rotated SOC), equals x y at
//! (x0, y0) and has the same gradient there, so it is a valid SCA minorant. c² is the
//! ratio of the change of y the trust box allows to the change of x (δ ranges over
//! [0, 1]), which balances the penalty between the two directions (`product_weight`).
//! - Bits: D_d^i = δ_i D^i(q) ≥ δ_i L^i(q), L^i the minorant of item 2–3, since δ_i ≥ 0;
//!   then x = δ_i, y = L^i / D^i(q^k).
//! - Harvest: E_h^i = H_i(δ_i) g(u_i)/g(u^k) with H_i(δ) ≥ 0 the harvest at the current
//!   position (affine in δ, read off the model at δ = 0 and 1) and the path-gain ratio
//!   ≥ v_i = 1 − a (u_i − u^k)/u^k (item 4); x = H_i/H_i(0), y = v_i. The energy
//!   constraint stays a convex restriction.
//! - Relay: first order in (δ, q), as item 7.
//! - Backscatter and cache energy are affine in δ.
//!
//! With option `lp_rescore` each candidate's waypoints are also scored with the exact
//! LP-optimal δ, and the better (δ, q) of the two is the candidate: the LP's value is
//! the true value of the trajectory, so this only ever helps.
//!
//! # Safeguard
//!
//! Items 3 and 7 are exact only to first order, so a candidate is accepted only if the
//! true model ([`Model::fitness_of`]) finds it feasible and its delivered bits are not
//! below the current ones; otherwise the trust radius is halved and the surrogate solved
//! again. The neglected terms are second order in the step, so for a small enough radius
//! the realized gain approaches the predicted one: the loop ends with an accepted step or
//! with the radius below its floor (then the block has converged).

use skyisles_model::{EnergyForm, Model, Solution};

use crate::conic::{Aff, Conic};
use crate::delta::{FEASIBILITY_CAP, Goal, best_split};

/// The solver tolerance of a surrogate (see [`Conic::with_tolerance`]).
const SURROGATE_TOLERANCE: f64 = 1e-6;

/// Induced-power factor ι(V) from the identity y⁴ + y² b = 1 with b = V²/v0², written
/// as y² = 2 / (b + √(b² + 4)) to avoid cancellation at high speed.
pub(crate) fn induced_factor(speed: f64, v0: f64) -> f64 {
    let b = speed * speed / (v0 * v0);
    (2.0 / (b + (b * b + 4.0).sqrt())).sqrt()
}

/// The linearization data of one slot at the current point.
#[derive(Debug, Clone, Copy)]
struct SlotLin {
    u: f64,
    w: f64,
    step: f64,
    y: f64,
    bits_d: f64,
    bits_u: f64,
    gd_u: f64,
    gd_w: f64,
    gd_t: f64,
    gu_u: f64,
    gu_t: f64,
    /// Harvest and fixed (backscatter + cache) energy at δ = 0 and δ = 1; both are
    /// affine in δ, so these four numbers give them at every δ.
    harvest0: f64,
    harvest1: f64,
    fixed0: f64,
    fixed1: f64,
}

impl SlotLin {
    /// The harvest at ratio `d` (current position).
    fn harvest_at(&self, d: f64) -> f64 {
        self.harvest0 + d * (self.harvest1 - self.harvest0)
    }

    /// The backscatter and cache energy at ratio `d`.
    fn fixed_at(&self, d: f64) -> f64 {
        self.fixed0 + d * (self.fixed1 - self.fixed0)
    }
}

/// The constants the surrogate needs, read off the model.
#[derive(Debug, Clone, Copy)]
struct Consts {
    a: f64,
    slot_s: f64,
    gbs: [f64; 3],
    user: [f64; 3],
    altitude: f64,
    step_max: f64,
    lo: [f64; 2],
    hi: [f64; 2],
    fly_per_watt: f64,
}

fn consts(model: &Model) -> Consts {
    let s = model.scenario();
    let g = &s.geometry;
    // κσ_t, the joules per watt of propulsion power in one slot, as the model uses it.
    let hover = model.slot(g.start, g.start, 0.0);
    Consts {
        a: 0.5 * s.channel.alpha,
        slot_s: s.time.slot_s,
        gbs: g.gbs,
        user: g.user,
        altitude: g.altitude_m,
        step_max: model.step_max(),
        lo: [g.area_x[0], g.area_y[0]],
        hi: [g.area_x[1], g.area_y[1]],
        fly_per_watt: hover.e_fly / model.rotor().hover(),
    }
}

fn linearize(model: &Model, c: &Consts, from: [f64; 2], to: [f64; 2]) -> SlotLin {
    let s = model.slot(from, to, 1.0);
    let s0 = model.slot(from, to, 0.0);
    let u = model.dist_sq(from, c.gbs);
    let w = model.dist_sq(from, c.user);
    let (g_su, g_du) = (model.path_gain(u), model.path_gain(w));
    let (snr_u, snr_d) = model.snrs(g_su, g_du, s.zeta);
    let snr_b = snr_d - model.snrs(0.0, g_du, s.zeta).1;
    // bits_per_slot(snr) = K ln(1 + snr).
    let k = model.bits_per_slot(1.0) / std::f64::consts::LN_2;
    // Speed derivatives at fixed distances, by central differences through ζ (even in V).
    let h = 1e-4;
    let bits_at = |v: f64| {
        let (su, sd) = model.snrs(g_su, g_du, model.zeta(v));
        (model.bits_per_slot(su), model.bits_per_slot(sd))
    };
    let (up_u, up_d) = bits_at(s.speed + h);
    let (dn_u, dn_d) = bits_at((s.speed - h).abs());
    let per_step = 1.0 / (2.0 * h * c.slot_s);
    SlotLin {
        u,
        w,
        step: s.step,
        y: induced_factor(s.speed, model.rotor().v0),
        bits_d: model.bits_per_slot(snr_d),
        bits_u: model.bits_per_slot(snr_u),
        gd_u: -k * c.a * snr_b / (u * (1.0 + snr_d)),
        gd_w: -k * c.a * snr_d / (w * (1.0 + snr_d)),
        gd_t: ((up_d - dn_d) * per_step).min(0.0),
        gu_u: -k * c.a * snr_u / (u * (1.0 + snr_u)),
        gu_t: ((up_u - dn_u) * per_step).min(0.0),
        harvest0: s0.e_harvest,
        harvest1: s.e_harvest,
        fixed0: s0.e_back + s0.e_cache,
        fixed1: s.e_back + s.e_cache,
    }
}

/// The normalizations shared with the time-splitting block: ξ for bits, Σ E_con at
/// δ = 1 for energy.
fn scales(model: &Model, sol: &Solution) -> (f64, f64) {
    let bit_scale = model.scenario().link.demand_bits.max(1.0);
    let n = model.slots();
    let e: f64 = (0..n).map(|i| model.slot(sol.waypoints[i], sol.waypoints[i + 1], 1.0).e_consumed()).sum();
    (bit_scale, e.max(f64::MIN_POSITIVE))
}

/// A solved surrogate: the candidate waypoints, the candidate ratios when δ was a
/// variable too (the joint step), and the surrogate's predicted objective (delivered
/// bits for [`Goal::Bits`], the smallest normalized slack for feasibility).
#[derive(Debug, Clone)]
pub(crate) struct Candidate {
    pub waypoints: Vec<[f64; 2]>,
    pub delta: Option<Vec<f64>>,
    pub predicted: f64,
}

/// The concave minorant of the product x·y around (x0, y0) (see "The joint step"):
/// x0 y + y0 x − x0 y0 − z with z ≥ (c (x − x0) − (y − y0)/c)² / 4, the epigraph as a
/// rotated second-order cone ‖(g, z − 1)‖ ≤ z + 1 ⟺ g² ≤ 4z.
fn product_minorant(p: &mut Conic, x: &Aff, x0: f64, y: &Aff, y0: f64, c: f64) -> Aff {
    let z = p.var();
    let mut g = x.clone().plus(-x0).scaled(c);
    g.add_scaled(&y.clone().plus(-y0), -1.0 / c);
    p.soc(Aff::var(z, 1.0).plus(1.0), vec![g, Aff::var(z, 1.0).plus(-1.0)]);
    let mut m = y.clone().scaled(x0);
    m.add_scaled(x, y0);
    m.plus(-x0 * y0).add(z, -1.0)
}

/// The weight c² of [`product_minorant`] for a ratio δ ∈ [0, 1] times a relative factor
/// whose gradient norm is `rel_grad` [1/m]: the penalty vanishes along dy = c² dδ, so
/// c² is set to the change the factor can make inside the trust box, r·‖∇y‖ (clamped).
fn product_weight(rel_grad: f64, radius: f64) -> f64 {
    (rel_grad * radius * std::f64::consts::SQRT_2).clamp(1e-2, 1.0).sqrt()
}

/// Builds and solves the surrogate around `sol` with trust radius `radius` [m]; with
/// `joint`, the ratios δ are variables of the same program (bits goal only).
pub(crate) fn surrogate_step(
    model: &Model,
    sol: &Solution,
    goal: Goal,
    radius: f64,
    margin: f64,
    joint: bool,
) -> Option<Candidate> {
    let joint = joint && goal == Goal::Bits;
    let c = consts(model);
    let n = model.slots();
    let q = &sol.waypoints;
    let rotor = *model.rotor();
    let lin: Vec<SlotLin> = (0..n).map(|i| linearize(model, &c, q[i], q[i + 1])).collect();
    let (bit_scale, e_scale) = scales(model, sol);

    let mut p = Conic::with_tolerance(SURROGATE_TOLERANCE);
    // Free waypoint variables, j = 1..N−1.
    let xy: Vec<[usize; 2]> = (1..n).map(|_| [p.var(), p.var()]).collect();
    let pos = |j: usize, k: usize| -> Aff {
        if j == 0 || j == n { Aff::constant(q[j][k]) } else { Aff::var(xy[j - 1][k], 1.0) }
    };
    for j in 1..n {
        for k in 0..2 {
            let v = xy[j - 1][k];
            p.nonneg(Aff::var(v, 1.0).plus(-(c.lo[k].max(q[j][k] - radius))));
            p.nonneg(Aff::constant(c.hi[k].min(q[j][k] + radius)).add(v, -1.0));
        }
    }
    let theta = (goal == Goal::Feasibility).then(|| {
        let t = p.var();
        p.minimize(t, -1.0);
        p.nonneg(Aff::constant(FEASIBILITY_CAP).add(t, -1.0));
        t
    });
    let relaxed = |row: Aff| match theta {
        Some(t) => row.add(t, -1.0),
        None => row,
    };

    let v0sq_slot = rotor.v0 * rotor.v0 * c.slot_s * c.slot_s;
    let mut objective = Aff::default();
    let mut relay =
        Aff::constant(model.fitness_of(&Solution { waypoints: q.clone(), delta: vec![0.0; n] }).slack.relay);
    let mut energy = Aff::default();
    let mut energy_rows = Vec::new();
    let mut delta_vars = Vec::new();
    for (i, l) in lin.iter().enumerate() {
        let (u, w, t, e, pp, y) = (p.var(), p.var(), p.var(), p.var(), p.var(), p.var());
        // 1. distance slacks.
        for (var, node) in [(u, c.gbs), (w, c.user)] {
            p.soc(
                Aff::var(var, 1.0).plus(1.0),
                vec![
                    pos(i, 0).plus(-node[0]).scaled(2.0),
                    pos(i, 1).plus(-node[1]).scaled(2.0),
                    Aff::constant(2.0 * (c.altitude - node[2])),
                    Aff::var(var, 1.0).plus(-1.0),
                ],
            );
        }
        // 8. keep-out zones: both ends of the segment in the half-plane that supports the
        // zone's disc at the current segment's closest point (see KeepOut::away), so the
        // whole segment stays clear; an iterate that is clear keeps it. Only zones the
        // trust region lets the segment reach.
        for zone in model.keep_out() {
            let clear = zone.clearance(q[i], q[i + 1]);
            if clear > 2.0 * radius {
                continue;
            }
            let u = zone.escape(q[i], q[i + 1], c.lo, c.hi);
            // γ_I and γ_F are constants: a clear segment's fixed end is in the half-plane.
            for j in [i, i + 1].into_iter().filter(|&j| j != 0 && j != n) {
                let mut row = pos(j, 0).plus(-zone.center[0]).scaled(u[0]);
                row.add_scaled(&pos(j, 1).plus(-zone.center[1]), u[1]);
                p.nonneg(relaxed(row.plus(-zone.radius_m).scaled(1.0 / c.step_max)));
            }
        }
        // 6. step length and speed limit.
        let dx = pos(i + 1, 0).minus(&pos(i, 0));
        let dy = pos(i + 1, 1).minus(&pos(i, 1));
        p.soc(Aff::var(t, 1.0), vec![dx.clone(), dy.clone()]);
        p.nonneg(relaxed(Aff::constant(1.0).add(t, -1.0 / c.step_max)));
        // 5. propulsion epigraphs.
        p.soc(Aff::var(e, 1.0).plus(1.0), vec![Aff::var(t, 2.0), Aff::var(e, 1.0).plus(-1.0)]);
        p.power(1.0 / 3.0, Aff::var(pp, 1.0), Aff::constant(1.0), Aff::var(t, 1.0));
        let (dxk, dyk) = (q[i + 1][0] - q[i][0], q[i + 1][1] - q[i][1]);
        let mut rhs = Aff::var(y, 2.0 * l.y).plus(-l.y * l.y - (dxk * dxk + dyk * dyk) / v0sq_slot);
        rhs.add_scaled(&dx, 2.0 * dxk / v0sq_slot);
        rhs.add_scaled(&dy, 2.0 * dyk / v0sq_slot);
        p.power(2.0 / 3.0, Aff::var(y, 1.0), rhs, Aff::constant(1.0));

        // 2, 3. rate lower bounds of the full-slot bits.
        let d = sol.delta[i];
        let bits_d = Aff::constant(l.bits_d - l.gd_u * l.u - l.gd_w * l.w - l.gd_t * l.step)
            .add(u, l.gd_u)
            .add(w, l.gd_w)
            .add(t, l.gd_t);
        let bits_u = Aff::constant(l.bits_u - l.gu_u * l.u - l.gu_t * l.step).add(u, l.gu_u).add(t, l.gu_t);
        // 4. the relative harvest factor v ≥ 1 − a (u − u^k)/u^k (tangent of u^{−a}).
        let harvest_factor = Aff::constant(1.0 + c.a).add(u, -c.a / l.u);
        let f = c.fly_per_watt;
        let fly = Aff::constant(-f * rotor.p0)
            .add(e, -f * rotor.p0 * rotor.lambda1 / (c.slot_s * c.slot_s))
            .add(y, -f * rotor.p1)
            .add(pp, -f * rotor.parasite / (c.slot_s * c.slot_s * c.slot_s));
        let mut net = fly;
        if joint {
            let dv = p.var();
            delta_vars.push(dv);
            p.nonneg(Aff::var(dv, 1.0));
            p.nonneg(Aff::constant(1.0).add(dv, -1.0));
            let dvar = Aff::var(dv, 1.0);
            // Bits δ·D ≥ δ·L = b·δ·(L/b), minorized as a product (δ ≥ 0).
            let b = l.bits_d.max(1.0);
            let rel = bits_d.clone().scaled(1.0 / b);
            let [gx, gy] = [0, 1].map(|k| 2.0 * (l.gd_u * (q[i][k] - c.gbs[k]) + l.gd_w * (q[i][k] - c.user[k])) / b);
            objective
                .add_scaled(&product_minorant(&mut p, &dvar, d, &rel, 1.0, product_weight(gx.hypot(gy), radius)), b);
            // Relay: first order in (δ, q) (see item 7).
            let mut diff = bits_u.clone();
            diff.add_scaled(&bits_d, -1.0);
            relay.add_scaled(&diff, d);
            relay.add_scaled(&Aff::var(dv, l.bits_u - l.bits_d).plus(-(l.bits_u - l.bits_d) * d), 1.0);
            // Harvest H(δ)·v(u) with H(δ) = h0 (1 + δ (h1/h0 − 1)) ≥ 0, minorized as a
            // product of x = H/h0 and v (H ≥ 0 and E_h ≥ H·v).
            if l.harvest0 > 0.0 {
                let slope = l.harvest1 / l.harvest0 - 1.0;
                let x = Aff::constant(1.0).add(dv, slope);
                let dist = (q[i][0] - c.gbs[0]).hypot(q[i][1] - c.gbs[1]);
                let weight = product_weight(2.0 * c.a * dist / l.u, radius);
                net.add_scaled(
                    &product_minorant(&mut p, &x, 1.0 + slope * d, &harvest_factor, 1.0, weight),
                    l.harvest0,
                );
            }
            net = net.plus(-l.fixed0).add(dv, -(l.fixed1 - l.fixed0));
        } else {
            objective.add_scaled(&bits_d, d);
            relay.add_scaled(&bits_u, d);
            relay.add_scaled(&bits_d, -d);
            net.add_scaled(&harvest_factor, l.harvest_at(d));
            net = net.plus(-l.fixed_at(d));
        }
        energy.add_scaled(&net, 1.0);
        if model.scenario().link.energy == EnergyForm::Causal {
            energy_rows.push(energy.clone());
        }
    }
    if model.scenario().link.energy == EnergyForm::Total {
        energy_rows.push(energy);
    }
    for row in energy_rows {
        p.nonneg(relaxed(row.scaled(1.0 / e_scale).plus(-margin)));
    }
    p.nonneg(relaxed(relay.scaled(1.0 / bit_scale).plus(-margin)));
    let demand = model.scenario().link.demand_bits;
    p.nonneg(relaxed(objective.clone().plus(-demand).scaled(1.0 / bit_scale).plus(-margin)));
    if theta.is_none() {
        for &(v, coef) in &objective.terms {
            p.minimize(v, -coef / bit_scale);
        }
    }

    let x = p.solve().ok()?;
    let mut waypoints = q.clone();
    for j in 1..n {
        for k in 0..2 {
            waypoints[j][k] = x[xy[j - 1][k]].clamp(c.lo[k], c.hi[k]);
        }
    }
    let delta = joint.then(|| delta_vars.iter().map(|&v| x[v].clamp(0.0, 1.0)).collect());
    let predicted = match theta {
        Some(t) => x[t],
        None => objective.at(&x),
    };
    Some(Candidate { waypoints, delta, predicted })
}

/// How one SCA block went.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct BlockStats {
    /// Steps accepted.
    pub accepted: usize,
    /// Candidates rejected by the true check (each halves the radius).
    pub rejected: usize,
    /// Surrogates the solver could not solve.
    pub failed: usize,
}

/// The settings of one SCA block.
#[derive(Debug, Clone, Copy)]
pub(crate) struct BlockSettings {
    pub goal: Goal,
    pub max_steps: usize,
    pub min_radius: f64,
    pub max_radius: f64,
    pub margin: f64,
    pub tolerance: f64,
    /// Optimize δ together with the waypoints (see "The joint step").
    pub joint: bool,
    /// Re-score every candidate's waypoints with the LP-optimal δ (margin of the LP).
    pub rescore: Option<f64>,
}

/// A measure to maximize for `goal`: delivered bits (−∞ when infeasible) or minus the
/// normalized violation.
pub(crate) fn merit(model: &Model, sol: &Solution, goal: Goal) -> f64 {
    let f = model.fitness_of(sol);
    match goal {
        Goal::Bits if f.feasible => f.delivered_bits,
        Goal::Bits => f64::NEG_INFINITY,
        Goal::Feasibility if f.feasible => 0.0,
        Goal::Feasibility => -f.violation,
    }
}

/// Runs up to `max_steps` accepted SCA steps on `sol`, adapting `radius`. With
/// `joint` the candidate carries its own δ; with `rescore` the candidate's waypoints are
/// also scored with the exact LP-optimal δ ([`best_split`]) and the better of the two is
/// the candidate. Every accepted step keeps [`merit`] non-decreasing (and, for the bits
/// goal, the true problem feasible).
pub(crate) fn sca_block(
    model: &Model,
    sol: &mut Solution,
    radius: &mut f64,
    s: &BlockSettings,
    give_up: &dyn Fn() -> bool,
) -> BlockStats {
    let mut stats = BlockStats::default();
    let mut current = merit(model, sol, s.goal);
    for _ in 0..s.max_steps {
        // Every accepted step leaves a valid plan, so the block may end between two.
        if (s.goal == Goal::Feasibility && current >= 0.0) || give_up() {
            break;
        }
        let mut accepted = false;
        while *radius >= s.min_radius {
            let Some(cand) = surrogate_step(model, sol, s.goal, *radius, s.margin, s.joint) else {
                stats.failed += 1;
                *radius *= 0.5;
                continue;
            };
            let predicted_gain = match s.goal {
                Goal::Bits => cand.predicted - current,
                Goal::Feasibility => f64::INFINITY,
            };
            if s.goal == Goal::Bits && predicted_gain <= s.tolerance * current.abs().max(1.0) * 1e-2 {
                // The surrogate sees no gain worth taking: a stationary point.
                return stats;
            }
            let delta = cand.delta.unwrap_or_else(|| sol.delta.clone());
            let mut trial = Solution { waypoints: cand.waypoints, delta };
            let mut value = merit(model, &trial, s.goal);
            if let (Goal::Bits, Some(m)) = (s.goal, s.rescore) {
                if let Some(delta) = best_split(model, &trial.waypoints, m) {
                    let other = Solution { waypoints: trial.waypoints.clone(), delta };
                    let v = merit(model, &other, s.goal);
                    if v > value {
                        (trial, value) = (other, v);
                    }
                }
            }
            if value >= current && model.check_solution(&trial).is_ok() {
                let gain = value - current;
                if s.goal == Goal::Feasibility || gain >= 0.5 * predicted_gain {
                    *radius = (*radius * 2.0).min(s.max_radius);
                }
                *sol = trial;
                stats.accepted += 1;
                accepted = true;
                let rel = gain / current.abs().max(1.0);
                current = value;
                if s.goal == Goal::Bits && rel < s.tolerance * 1e-1 {
                    return stats;
                }
                break;
            }
            stats.rejected += 1;
            *radius *= 0.5;
        }
        if !accepted {
            break;
        }
    }
    stats
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::delta::SplitLp;
    use skyisles_model::{Scenario, ScenarioBuilder};

    #[test]
    fn propulsion_surrogate_is_tight_at_the_current_point() {
        let m = Model::new(&Scenario::default()).unwrap();
        let c = consts(&m);
        let r = m.rotor();
        for v in [0.0, 0.3, 1.0, 4.0, 12.0, 20.0] {
            let step = v * c.slot_s;
            let s = m.slot([2.0, 3.0], [2.0 + step, 3.0], 0.0);
            let t = step;
            let watts = r.p0 * (1.0 + r.lambda1 * (t / c.slot_s).powi(2))
                + r.p1 * induced_factor(v, r.v0)
                + r.parasite * (t / c.slot_s).powi(3);
            assert!(
                (c.fly_per_watt * watts - s.e_fly).abs() <= 1e-12 * s.e_fly,
                "v = {v}: {} vs {}",
                c.fly_per_watt * watts,
                s.e_fly
            );
        }
    }

    #[test]
    fn rate_gradients_match_finite_differences() {
        let m = Model::new(&Scenario::default()).unwrap();
        let c = consts(&m);
        let (from, to) = ([8.0, 4.0], [9.0, 3.5]);
        let l = linearize(&m, &c, from, to);
        // Move the start point toward ψ_s only in distance (through u) by nudging x.
        let h = 1e-5;
        let bits = |p: [f64; 2]| m.slot(p, [p[0] + 1.0, p[1] - 0.5], 1.0);
        let (a, b) = (bits([from[0] + h, from[1]]), bits([from[0] - h, from[1]]));
        let du_dx = 2.0 * (from[0] - c.gbs[0]);
        let dw_dx = 2.0 * (from[0] - c.user[0]);
        let fd = (a.bits_d - b.bits_d) / (2.0 * h);
        let an = l.gd_u * du_dx + l.gd_w * dw_dx;
        assert!((fd - an).abs() < 1e-5 * fd.abs().max(1.0), "bits_d: fd {fd} vs {an}");
        let fd = (a.bits_u - b.bits_u) / (2.0 * h);
        let an = l.gu_u * du_dx;
        assert!((fd - an).abs() < 1e-5 * fd.abs().max(1.0), "bits_u: fd {fd} vs {an}");
        // Speed: rates fall as the step grows.
        assert!(l.gd_t < 0.0 && l.gu_t < 0.0);
        let s2 = m.slot(from, [to[0] + 1e-4, to[1]], 1.0);
        let s1 = m.slot(from, [to[0] - 1e-4, to[1]], 1.0);
        let dstep = s2.step - s1.step;
        assert!(((s2.bits_d - s1.bits_d) / dstep - l.gd_t).abs() < 1e-3 * l.gd_t.abs());
    }

    /// Each SCA step from a feasible point: the true objective does not decrease and the
    /// true constraints hold, for both energy forms and both P_WPT ends of the sweep.
    #[test]
    fn each_step_is_feasible_and_monotone() {
        for sets in [&["power.p_wpt_w=\"40 dBW\""][..], &["power.p_wpt_w=\"30 dBW\"", "link.energy=\"causal\""][..]] {
            let mut b = ScenarioBuilder::new(Scenario::default());
            for s in sets {
                b.set(s).unwrap();
            }
            let m = Model::new(&b.build().unwrap()).unwrap();
            let mut start = crate::v_shape(&m, 0.5);
            start.delta = SplitLp::new(&m, &start.waypoints).solve(Goal::Bits, 1e-7).unwrap();
            assert!(m.fitness_of(&start).feasible, "{sets:?}: start infeasible");
            let mut gains = Vec::new();
            for joint in [false, true] {
                let mut sol = start.clone();
                let mut f = m.fitness_of(&sol);
                // Without re-scoring, so that a joint candidate is judged on its own δ.
                let settings = BlockSettings {
                    goal: Goal::Bits,
                    max_steps: 1,
                    min_radius: 1e-6,
                    max_radius: 20.0,
                    margin: 1e-8,
                    tolerance: 0.0,
                    joint,
                    rescore: None,
                };
                let mut radius = 2.0;
                let mut moved = 0;
                for _ in 0..8 {
                    let before = sol.clone();
                    let st = sca_block(&m, &mut sol, &mut radius, &settings, &|| false);
                    let g = m.fitness_of(&sol);
                    assert!(g.feasible, "{sets:?}: step left the feasible set: {:?}", g.slack);
                    assert!(
                        g.delivered_bits >= f.delivered_bits,
                        "{sets:?}: {} < {}",
                        g.delivered_bits,
                        f.delivered_bits
                    );
                    if st.accepted > 0 {
                        assert_ne!(before, sol);
                        moved += 1;
                    }
                    f = g;
                }
                assert!(moved >= 3, "{sets:?}, joint {joint}: only {moved} steps accepted");
                if joint {
                    assert_ne!(sol.delta, start.delta, "{sets:?}: the joint step never moved δ");
                }
                gains.push(f.delivered_bits - m.fitness_of(&start).delivered_bits);
            }
            // Trading energy for bits inside the step gains more than the δ-fixed step.
            assert!(gains[1] > gains[0], "{sets:?}: joint gain {} ≤ fixed-δ gain {}", gains[1], gains[0]);
        }
    }

    /// The product minorant lies below x·y everywhere and touches it at (x0, y0).
    #[test]
    fn product_minorant_is_a_tight_global_lower_bound() {
        let value = |x: f64, x0: f64, y: f64, y0: f64, c: f64| {
            let mut p = Conic::default();
            let m = product_minorant(&mut p, &Aff::constant(x), x0, &Aff::constant(y), y0, c);
            // The program maximizes the minorant: its epigraph variable goes to g²/4.
            for &(v, coef) in &m.terms {
                p.minimize(v, -coef);
            }
            let sol = p.solve().unwrap();
            m.at(&sol)
        };
        let mut worst_gap = f64::INFINITY;
        for (x0, y0, c) in [(0.0, 1.0, 0.3), (0.7, 1.0, 1.0), (1.0, 0.8, 0.1), (0.3, 2.0, 3.0)] {
            assert!((value(x0, x0, y0, y0, c) - x0 * y0).abs() < 1e-6, "not tight at ({x0}, {y0})");
            for x in [0.0, 0.25, 0.5, 1.0] {
                for y in [0.5, 0.9, 1.0, 1.3, 2.5] {
                    let gap = x * y - value(x, x0, y, y0, c);
                    assert!(gap >= -1e-6, "above x·y at ({x}, {y}) around ({x0}, {y0}), c {c}: gap {gap}");
                    worst_gap = worst_gap.min(gap);
                }
            }
        }
        assert!(worst_gap < 1e-4, "never tight: {worst_gap}");
    }
}
