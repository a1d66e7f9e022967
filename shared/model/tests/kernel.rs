//! The evaluation kernel against the model's formulas written plainly (docs/model.md §4,
//! §5 with std's `powf`, `ln_1p`, `sqrt` and libm's J0), on every build this CPU runs,
//! the portable one included: the contract of docs/model.md §4.10.
//!
//! The bound: each total within 1e-12 of the sum of the magnitudes it is made of
//! (Σ D_d for the objective; τξ + Σ D_u + Σ D_d for the relay slack; Σ E_h + Σ E_con
//! for the energy slack; V_max σ_t + max Δ for the speed slack).

use proptest::prelude::*;
use skyisles_model::{Doppler, EnergyForm, Model, Scenario, ScenarioBuilder, Simd, Solution};

/// The documented bound.
const BOUND: f64 = 1e-12;

/// The totals and slacks of a solution, straight from the formulas.
#[derive(Debug)]
struct Plain {
    delivered: f64,
    relay: f64,
    demand: f64,
    energy: f64,
    speed: f64,
    /// The magnitudes each is bounded against.
    scale: [f64; 5],
}

fn plain(m: &Model, s: &Solution) -> Plain {
    let sc: &Scenario = m.scenario();
    let (g, c, p, l) = (&sc.geometry, &sc.channel, &sc.power, &sc.link);
    let r = m.rotor();
    let t = sc.time.slot_s;
    let k = (-0.577_215_664_9f64).exp() * c.omega0;
    let p_bar = if l.cache_fraction > 0.0 { p.p_u_w } else { 0.0 };
    let (mut du, mut dd, mut eh, mut econ, mut balance) = (0.0, 0.0, 0.0, 0.0, 0.0);
    let (mut min_prefix, mut min_speed_slack, mut max_step) = (f64::INFINITY, f64::INFINITY, 0.0f64);
    for i in 0..m.slots() {
        let (a, b, delta) = (s.waypoints[i], s.waypoints[i + 1], s.delta[i]);
        let step = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
        let v = step / t;
        let dist = |n: [f64; 3]| ((a[0] - n[0]).powi(2) + (a[1] - n[1]).powi(2) + (g.altitude_m - n[2]).powi(2)).sqrt();
        let (d_su, d_du) = (dist(g.gbs), dist(g.user));
        let x = 2.0 * std::f64::consts::PI * (v * c.carrier_hz / 299_792_458.0) * c.sampling_s;
        let zeta = match c.doppler {
            Doppler::J0Squared => libm::j0(x).powi(2),
            Doppler::J0 => libm::j0(x),
            Doppler::None => 1.0,
        };
        let z2 = zeta * zeta;
        let noise_u = c.noise_u_w + (1.0 - z2) * c.noise_n_w;
        let noise_d = c.noise_d_w + (1.0 - z2) * c.noise_n_w + (1.0 - z2).powi(2) * c.noise_n_w.powi(2);
        let snr_u = k * z2 * p.p_s_w / (d_su.powf(c.alpha) * noise_u);
        let snr_d = k / noise_d
            * (z2 * z2 * l.backscatter_coeff * c.omega0 * p.p_s_w / (d_su.powf(c.alpha) * d_du.powf(c.alpha))
                + z2 * p_bar / d_du.powf(c.alpha));
        let rate = |snr: f64| c.bandwidth_hz * snr.ln_1p() / std::f64::consts::LN_2;
        du += delta * t * rate(snr_u);
        dd += delta * t * rate(snr_d);
        let harvest = c.omega0 * p.harvest_efficiency * (1.0 - delta) * t * p.p_wpt_w / d_su.powf(c.alpha);
        let v2 = v * v;
        let induced = ((1.0 + v2 * v2 / (4.0 * r.v0.powi(4))).sqrt() - v2 / (2.0 * r.v0 * r.v0)).max(0.0).sqrt();
        let p_fly = r.p0 * (1.0 + r.lambda1 * v2) + r.p1 * induced + r.parasite * v2 * v;
        let consumed = sc.propulsion.energy_scale * t * p_fly + delta * t * p.p_b_w + delta * t * p.p_u_w;
        eh += harvest;
        econ += consumed;
        balance += harvest - consumed;
        min_prefix = min_prefix.min(balance);
        min_speed_slack = min_speed_slack.min(g.v_max_mps * t - step);
        max_step = max_step.max(step);
    }
    let relay_base = l.cache_fraction * l.demand_bits;
    Plain {
        delivered: dd,
        relay: relay_base + du - dd,
        demand: dd - l.demand_bits,
        energy: if l.energy == EnergyForm::Total { eh - econ } else { min_prefix },
        speed: min_speed_slack,
        scale: [dd, relay_base + du + dd, dd + l.demand_bits, eh + econ, g.v_max_mps * t + max_step],
    }
}

fn scenario(n: usize, v_max: f64, power: f64, doppler: &str, causal: bool) -> Model {
    scenario_sampled(n, v_max, power, doppler, causal, 0.05)
}

/// [`scenario`] with the sampling period T_b given: at the seed's 1 ms, x stays within the
/// short J0 series' range up to 23 m/s.
fn scenario_sampled(n: usize, v_max: f64, power: f64, doppler: &str, causal: bool, sampling_s: f64) -> Model {
    let mut b = ScenarioBuilder::new(Scenario::default());
    b.set(&format!("time.flight_s={}", n as f64 * 0.5)).unwrap();
    b.set(&format!("geometry.v_max_mps={v_max}")).unwrap();
    b.set(&format!("power.p_u_w={power:e}")).unwrap();
    b.set(&format!("power.p_s_w={power:e}")).unwrap();
    b.set(&format!("channel.doppler={doppler}")).unwrap();
    b.set(&format!("channel.sampling_s={sampling_s}")).unwrap();
    if causal {
        b.set("link.energy=causal").unwrap();
    }
    Model::new(&b.build().unwrap()).unwrap()
}

fn within(what: &str, simd: Simd, got: f64, want: f64, scale: f64) -> Result<(), TestCaseError> {
    let err = (got - want).abs();
    prop_assert!(err <= BOUND * scale.abs(), "{simd} {what}: {got} vs {want}, error {err:e} over {:e}", BOUND * scale);
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 160, ..ProptestConfig::default() })]

    /// Random genomes at N from 2 to 150 (one to three batches, mostly not whole vectors), every Doppler
    /// form, both energy forms, speeds up to 400 m/s (J0 beyond its series, past its first
    /// zero), both J0 series (T_b of 1 ms: the short one up to 20 m/s) and tiny powers
    /// (SNR below the ln(1 + SNR) range).
    #[test]
    fn every_build_is_within_the_bound_of_the_plain_formulas(
        n in 2usize..=150,
        seed in any::<u64>(),
        v_max in prop::sample::select(vec![1.0, 20.0, 120.0, 400.0]),
        power in prop::sample::select(vec![5e-3, 1.0, 1e-9, 1e-14]),
        doppler in prop::sample::select(vec!["j0-squared", "j0", "none"]),
        causal in any::<bool>(),
        sampling_s in prop::sample::select(vec![0.05, 1e-3]),
    ) {
        let base = scenario_sampled(n, v_max, power, doppler, causal, sampling_s);
        // A reproducible genome from the seed (splitmix64), with some genes at the bounds.
        let mut state = seed;
        let genome: Vec<f64> = (0..base.genome_len())
            .map(|_| {
                state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
                let mut z = state;
                z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
                z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
                let u = (z ^ (z >> 31)) as f64 / u64::MAX as f64;
                if u < 0.05 { 0.0 } else if u > 0.95 { 1.0 } else { u }
            })
            .collect();
        let solution = base.decode(&genome);
        let want = plain(&base, &solution);
        for simd in Simd::available() {
            let m = base.clone().with_simd(simd).unwrap();
            let f = m.fitness(&genome);
            within("delivered bits", simd, f.delivered_bits, want.delivered, want.scale[0])?;
            within("relay slack", simd, f.slack.relay, want.relay, want.scale[1])?;
            within("demand slack", simd, f.slack.demand, want.demand, want.scale[2])?;
            within("energy slack", simd, f.slack.energy, want.energy, want.scale[3])?;
            within("speed slack", simd, f.slack.speed, want.speed, want.scale[4])?;
            // One kernel: the genome, its solution and its report agree exactly.
            prop_assert_eq!(f, m.fitness_of(&solution));
            let r = m.evaluate(&solution);
            prop_assert_eq!((r.delivered_bits, r.slack), (f.delivered_bits, f.slack));
        }
    }
}

/// The test above can fail: an error of one part in 1e11 in one slot's bits is caught.
#[test]
fn the_bound_catches_an_error_above_it() {
    let m = scenario(13, 20.0, 5e-3, "j0-squared", false);
    let s = m.straight_solution(0.5);
    let want = plain(&m, &s);
    let wrong = want.delivered * (1.0 + 1e-11);
    assert!(within("delivered bits", Simd::Portable, wrong, want.delivered, want.scale[0]).is_err());
    assert!(
        within("delivered bits", Simd::Portable, m.fitness_of(&s).delivered_bits, want.delivered, want.scale[0])
            .is_ok()
    );
}
