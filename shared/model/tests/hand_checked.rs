//! One small scenario and solution, every per-slot quantity recomputed here straight
//! from the formulas of docs/model.md (with `powf`, `log2` and libm's J0 instead of the crate's
//! forms), and compared with the report.

use skyisles_model::{Model, Scenario, ScenarioBuilder, Solution};

fn close(got: f64, want: f64, what: &str) {
    let tol = 1e-12 * want.abs().max(1e-300);
    assert!((got - want).abs() <= tol, "{what}: got {got:e}, want {want:e}");
}

#[test]
fn every_slot_quantity_matches_the_formulas() {
    let mut b = ScenarioBuilder::new(Scenario::default());
    for set in ["time.flight_s=1", "time.slot_s=0.5", "geometry.end=[10, 10]", "power.p_wpt_w=\"30 dBW\""] {
        b.set(set).unwrap();
    }
    let s = b.build().unwrap();
    let model = Model::new(&s).unwrap();
    let sol = Solution { waypoints: vec![[0.0, 10.0], [4.0, 7.0], [10.0, 10.0]], delta: vec![0.3, 0.8] };
    model.check_solution(&sol).unwrap();
    let r = model.evaluate(&sol);

    // Constants written out by hand from the seed preset.
    let (sigma, h, alpha, omega0, mu) = (0.5, 10.0, 2.2, 1e-3, 0.84);
    let (p_wpt, p_s, p_u, p_b) = (1e3, 0.039_810_717_055_349_72, 5e-3, 1e-6);
    let (nu, nd, nn) = (1e-9, 1e-9, 1e-9);
    let (eta, bw, f0, tb, kappa) = (0.5, 1e6, 2e9, 1e-3, 1e-3);
    let gbs = [5.0, 0.0, 0.0];
    let user = [15.0, 0.0, 0.0];
    let e = (-0.577_215_664_9f64).exp();
    // Propulsion, Tran's small UAV.
    let (w, rho, rr, a, om, sol_, d0, k, dp) = (0.5f64, 1.225f64, 0.08f64, 0.8f64, 100.0f64, 0.05, 0.3775, 0.1, 0.012);
    let p0 = dp / 8.0 * rho * sol_ * a * om.powi(3) * rr.powi(3);
    let p1 = (1.0 + k) * w.powf(1.5) / (2.0 * rho * a).sqrt();
    let utip = om * rr;
    let v0 = (w / (2.0 * rho * a)).sqrt();
    let pfly = |v: f64| {
        p0 * (1.0 + 3.0 * v * v / (utip * utip))
            + p1 * ((1.0 + v.powi(4) / (4.0 * v0.powi(4))).sqrt() - v * v / (2.0 * v0 * v0)).sqrt()
            + 0.5 * d0 * rho * sol_ * a * v.powi(3)
    };
    let mut sum_du = 0.0;
    let mut sum_dd = 0.0;
    let mut sum_eh = 0.0;
    let mut sum_econ = 0.0;
    for i in 0..2 {
        let p = sol.waypoints[i];
        let q = sol.waypoints[i + 1];
        let delta = sol.delta[i];
        let step = ((q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2)).sqrt();
        let v = step / sigma;
        let dsu = ((p[0] - gbs[0]).powi(2) + (p[1] - gbs[1]).powi(2) + (h - gbs[2]).powi(2)).sqrt();
        let ddu = ((p[0] - user[0]).powi(2) + (p[1] - user[1]).powi(2) + (h - user[2]).powi(2)).sqrt();
        let x = 2.0 * std::f64::consts::PI * (v * f0 / 299_792_458.0) * tb;
        let zeta = libm::j0(x).powi(2);
        let su = nu + (1.0 - zeta * zeta) * nn;
        let sd = nd + (1.0 - zeta * zeta) * nn + (1.0 - zeta * zeta).powi(2) * nn * nn;
        let snr_u = e * omega0 * zeta * zeta * p_s / (dsu.powf(alpha) * su);
        let snr_d = e * omega0 * (zeta.powi(4) * eta * omega0 * p_s + zeta * zeta * p_u * dsu.powf(alpha))
            / ((dsu * ddu).powf(alpha) * sd);
        let ru = bw * (1.0 + snr_u).log2();
        let rd = bw * (1.0 + snr_d).log2();
        let eh = omega0 * mu * (1.0 - delta) * sigma * p_wpt / dsu.powf(alpha);
        let efly = kappa * sigma * pfly(v);
        let eback = delta * sigma * p_b;
        let ecache = delta * sigma * p_u;
        let t = &r.slots;
        close(t.speed_mps[i], v, "speed");
        close(t.d_su_m[i], dsu, "d_su");
        close(t.d_du_m[i], ddu, "d_du");
        close(t.zeta[i], zeta, "zeta");
        close(t.rate_u_bps[i], ru, "rate_u");
        close(t.rate_d_bps[i], rd, "rate_d");
        close(t.bits_u[i], delta * sigma * ru, "bits_u");
        close(t.bits_d[i], delta * sigma * rd, "bits_d");
        close(t.e_harvest_j[i], eh, "e_harvest");
        close(t.e_fly_j[i], efly, "e_fly");
        close(t.e_back_j[i], eback, "e_back");
        close(t.e_cache_j[i], ecache, "e_cache");
        sum_du += delta * sigma * ru;
        sum_dd += delta * sigma * rd;
        sum_eh += eh;
        sum_econ += efly + eback + ecache;
    }
    let xi = 20e6;
    close(r.delivered_bits, sum_dd, "delivered");
    close(r.slack.relay, 0.5 * xi + sum_du - sum_dd, "relay slack");
    close(r.slack.demand, sum_dd - xi, "demand slack");
    close(r.slack.energy, sum_eh - sum_econ, "energy slack");
    let step2 = (36.0f64 + 9.0).sqrt();
    close(r.slack.speed, 10.0 - step2, "speed slack");
    // This short flight cannot meet a 20 Mbit demand.
    assert!(!r.feasible);
    assert!(r.violation > 0.0);
    // The allocation-free fitness agrees with the report.
    let f = model.fitness(&model.encode(&sol));
    close(f.delivered_bits, r.delivered_bits, "fitness delivered");
    assert_eq!(f.feasible, r.feasible);
}
