//! Invariants of the model, as property tests.

use proptest::prelude::*;
use skyisles_model::{Impossibility, Model, Scenario, ScenarioBuilder, Simd};

fn seed_model() -> Model {
    Model::new(&Scenario::default()).unwrap()
}

fn genome(len: usize) -> impl Strategy<Value = Vec<f64>> {
    prop::collection::vec(0.0f64..=1.0, len)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 128, ..ProptestConfig::default() })]

    #[test]
    fn delta_zero_delivers_nothing_and_harvests_most(g in genome(118), d in 0.0f64..=1.0) {
        let m = seed_model();
        let mut zero = g.clone();
        zero[78..].iter_mut().for_each(|x| *x = 0.0);
        let mut some = g;
        some[78..].iter_mut().for_each(|x| *x = x.max(d));
        let s0 = m.decode(&zero);
        let s1 = m.decode(&some);
        let r0 = m.evaluate(&s0);
        let r1 = m.evaluate(&s1);
        prop_assert_eq!(r0.delivered_bits, 0.0);
        prop_assert!(r0.totals.bits_u == 0.0);
        for i in 0..40 {
            prop_assert!(r0.slots.e_harvest_j[i] >= r1.slots.e_harvest_j[i]);
        }
        prop_assert!(r0.totals.e_harvest_j >= r1.totals.e_harvest_j);
    }

    #[test]
    fn delivered_bits_grow_with_ps_and_pu(g in genome(118), ps in 1e-3f64..1.0, pu in 1e-4f64..0.1, f in 1.0f64..10.0) {
        let eval = |ps: f64, pu: f64| {
            let mut b = ScenarioBuilder::new(Scenario::default());
            b.set(&format!("power.p_s_w={ps:e}")).unwrap();
            b.set(&format!("power.p_u_w={pu:e}")).unwrap();
            let m = Model::new(&b.build().unwrap()).unwrap();
            m.fitness(&g).delivered_bits
        };
        let base = eval(ps, pu);
        prop_assert!(eval(ps * f, pu) >= base);
        prop_assert!(eval(ps, pu * f) >= base);
    }

    #[test]
    fn repair_is_feasible_idempotent_and_keeps_endpoints(g in genome(118)) {
        let m = seed_model();
        let mut once = g.clone();
        m.repair_genome(&mut once);
        let sol = m.decode(&once);
        let f = m.fitness(&once);
        prop_assert!(f.slack.speed >= -1e-9 * m.step_max(), "speed slack {}", f.slack.speed);
        prop_assert_eq!(sol.waypoints[0], m.scenario().geometry.start);
        prop_assert_eq!(sol.waypoints[40], m.scenario().geometry.end);
        m.check_solution(&sol).unwrap();
        let mut twice = once.clone();
        m.repair_genome(&mut twice);
        prop_assert_eq!(&once, &twice);
        // The solution-level repair agrees with the genome-level one, up to the genome's
        // round-off, amplified where the two circles are nearly tangent.
        let mut s = m.decode(&g);
        m.repair(&mut s);
        for (a, b) in s.waypoints.iter().zip(&sol.waypoints) {
            prop_assert!((a[0] - b[0]).abs() < 1e-6 && (a[1] - b[1]).abs() < 1e-6, "{:?} vs {:?}", a, b);
        }
    }

    #[test]
    fn repair_works_whenever_the_end_is_reachable(g in genome(3 * 8 - 2), ex in 0.0f64..=20.0, ey in 0.0f64..=10.0) {
        // A short flight (N = 8, 80 m of travel at most) with a random end.
        let mut b = ScenarioBuilder::new(Scenario::default());
        b.set("time.flight_s=4").unwrap();
        b.set("geometry.v_max_mps=3").unwrap();
        b.set(&format!("geometry.end=[{ex}, {ey}]")).unwrap();
        let m = Model::new(&b.build().unwrap()).unwrap();
        let reachable = m.diagnose().iter().all(|i| !matches!(i, Impossibility::Unreachable { .. }));
        let mut r = g;
        m.repair_genome(&mut r);
        let speed = m.fitness(&r).slack.speed;
        if reachable {
            prop_assert!(speed >= -1e-9 * m.step_max(), "speed slack {speed}");
        }
    }

    #[test]
    fn repair_leaves_feasible_trajectories_alone(g in genome(118)) {
        // Pull every free waypoint toward the straight path until each step is allowed.
        let m = seed_model();
        let straight = m.straight_genome(0.5);
        let mut mixed: Vec<f64> = g.iter().zip(&straight).map(|(a, b)| b + 0.05 * (a - b)).collect();
        mixed[78..].copy_from_slice(&g[78..]);
        if m.fitness(&mixed).slack.speed >= 0.0 {
            let mut r = mixed.clone();
            m.repair_genome(&mut r);
            prop_assert_eq!(r, mixed);
        }
    }

    #[test]
    fn encode_decode_round_trips(g in genome(118)) {
        let m = seed_model();
        let s = m.decode(&g);
        m.check_solution(&s).unwrap();
        let back = m.encode(&s);
        for (a, b) in back.iter().zip(&g) {
            prop_assert!((a - b).abs() < 1e-14);
        }
        let s2 = m.decode(&back);
        for (a, b) in s.waypoints.iter().zip(&s2.waypoints) {
            prop_assert!((a[0] - b[0]).abs() < 1e-12 && (a[1] - b[1]).abs() < 1e-12);
        }
        // The batched fitness of the genome and the per-slot fitness of its solution
        // agree bit for bit.
        prop_assert_eq!(m.fitness(&g), m.fitness_of(&s));
    }
}

#[test]
fn zeng_physical_is_diagnosed_infeasible_with_its_numbers() {
    let m = Model::new(&Scenario::preset("zeng-physical").unwrap()).unwrap();
    let found = m.diagnose();
    let energy = found.iter().find_map(|i| match i {
        Impossibility::Energy { min_consumed_j, max_harvest_j, p_wpt_needed_w, min_power_w, .. } => {
            Some((*min_consumed_j, *max_harvest_j, *p_wpt_needed_w, *min_power_w))
        }
        _ => None,
    });
    let (consumed, harvest, needed, min_power) = energy.expect("zeng-physical must be diagnosed on energy");
    // 40 slots of 0.5 s at Zeng's minimum power 125.99 W, κ = 1.
    assert!((min_power - 125.99).abs() < 0.01, "{min_power}");
    assert!((consumed - 20.0 * 125.99).abs() < 0.5, "{consumed}");
    // 40 slots × ω0 μ σ_t P_WPT / H^α at the closest point, H = 10 m above the GBS.
    let want_harvest = 40.0 * 1e-3 * 0.84 * 0.5 * 1e4 / 10f64.powf(2.2);
    assert!((harvest - want_harvest).abs() < 1e-9 * want_harvest, "{harvest}");
    assert!((needed - 1e4 * consumed / harvest).abs() < 1e-6 * needed);
    let text = found.iter().map(|i| i.to_string()).collect::<Vec<_>>().join("\n");
    assert!(text.contains("p_wpt_w"), "{text}");
    // The seed preset shows nothing impossible.
    assert!(Model::new(&Scenario::default()).unwrap().diagnose().is_empty());
}

#[test]
fn unreachable_end_and_demand_are_diagnosed() {
    let mut b = ScenarioBuilder::new(Scenario::default());
    b.set("geometry.v_max_mps=0.5").unwrap();
    let m = Model::new(&b.build().unwrap()).unwrap();
    assert!(matches!(m.diagnose()[0], Impossibility::Unreachable { distance_m, max_travel_m }
        if (distance_m - 20.0).abs() < 1e-12 && (max_travel_m - 10.0).abs() < 1e-12));
    let mut b = ScenarioBuilder::new(Scenario::default());
    b.set("link.demand_bits=1e9").unwrap();
    let m = Model::new(&b.build().unwrap()).unwrap();
    assert!(m.diagnose().iter().any(|i| matches!(i, Impossibility::Demand { .. })));
}

#[test]
fn the_straight_path_of_the_seed_is_feasible_at_moderate_delta() {
    let m = seed_model();
    let f = m.fitness(&m.straight_genome(0.5));
    assert!(f.feasible, "{f:?}");
    assert!(f.delivered_bits > 20e6);
    assert_eq!(f.violation, 0.0);
    assert!((f.paper() + f.delivered_bits * 1e-6).abs() < 1e-12);
    let f = m.fitness(&m.straight_genome(1.0));
    assert!(!f.feasible && f.paper() == -1.0 && f.violation > 0.0, "{f:?}");
}

/// Every build of the kernel repairs a genome to the same bits: near-straight genomes,
/// some that fit as they are (the pre-check's answer) and some that do not.
#[test]
fn every_build_repairs_to_the_same_bits() {
    let base = seed_model();
    let straight = base.straight_genome(0.5);
    let free = 2 * (base.slots() - 1);
    let mut state = 7u64;
    let (mut kept, mut changed) = (0, 0);
    for case in 0..400 {
        let scale = [0.0, 0.3, 1.0, 3.0][case % 4];
        let mut g = straight.clone();
        for gene in &mut g[..free] {
            state = state.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
            *gene = (*gene + scale * ((state >> 11) as f64 / (1u64 << 53) as f64 - 0.5)).clamp(0.0, 1.0);
        }
        let mut want = g.clone();
        let walked = base.clone().with_simd(Simd::Portable).unwrap().repair_genome(&mut want);
        if want == g {
            kept += 1
        } else {
            changed += 1
        }
        // A genome the repair says it did not walk is untouched, bit for bit.
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert!(walked || bits(&want) == bits(&g), "case {case}");
        for simd in Simd::available() {
            let mut got = g.clone();
            assert_eq!(base.clone().with_simd(simd).unwrap().repair_genome(&mut got), walked, "{simd}, case {case}");
            assert_eq!(bits(&got), bits(&want), "{simd}, case {case}");
        }
    }
    assert!(kept > 0 && changed > 0, "kept {kept}, changed {changed}");
}
