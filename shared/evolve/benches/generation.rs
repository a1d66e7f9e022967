//! One generation of each algorithm (population 100) on the UAV problem of the
//! `seed` preset (N = 40 slots, a genome of 118 genes), and one evaluation alone.
//!
//! The islands are configured as `skyisles run` configures them by default (Deb's
//! feasibility rules, the speed repair, IPSO's inertia horizon at the 6000-generation
//! budget), with either time split: `exact` (the run's default: the repair writes each
//! trajectory's optimal δ) or `genome` (δ evolved, so a generation is the operators,
//! the repair and the fitness). Each island first runs `WARM_UP` generations, so the
//! population has converged as it has for most of a run; every measured generation
//! then starts from that same state (a clone, made outside the timing).

// criterion_group! generates an undocumented public function.
#![allow(missing_docs)]

use std::hint::black_box;

use criterion::{BatchSize, Criterion, criterion_group, criterion_main};
use skyisles_evolve::{AlgorithmConfig, ConstraintHandling, Island, IslandConfig, Problem, Split, UavProblem};
use skyisles_model::Scenario;

/// Generations run before the measurement.
const WARM_UP: u64 = 2000;

fn generation(c: &mut Criterion) {
    let problem = UavProblem::new(&Scenario::default()).expect("the seed preset is valid");
    let genome = problem.straight_genome().to_vec();
    c.bench_function("uav_evaluation_n40", |b| b.iter(|| problem.evaluate(black_box(&genome))));
    for (split_name, split) in [("exact", Split::Exact), ("genome", Split::Genome)] {
        let problem = problem.clone().with_split(split);
        let mut group = c.benchmark_group(format!("generation_pop100_n40_{split_name}"));
        for name in ["ga", "ipso", "pso"] {
            let algorithm = AlgorithmConfig::by_name(name).expect("known algorithm");
            let config = IslandConfig { constraints: ConstraintHandling::Feasibility, repair: true, algorithm }
                .with_generation_budget(6000);
            let mut island = Island::new(&problem, config, 1, 0).expect("valid configuration");
            for _ in 0..WARM_UP {
                island.step(&problem);
            }
            group.bench_function(name, |b| {
                b.iter_batched(
                    || island.clone(),
                    |mut island| {
                        island.step(&problem);
                        island
                    },
                    BatchSize::SmallInput,
                )
            });
        }
        group.finish();
    }
}

/// The GA's operators on one pair of 118-gene genomes at the seed's rates: the
/// crossover (two children), and the mutation of one child (ε_m = 0.1, N(0, 1/40²)).
fn operators(c: &mut Criterion) {
    use rand::SeedableRng;
    use skyisles_evolve::draws::Draws;
    use skyisles_evolve::operators::{GaussianMutation, arithmetic_crossover};
    let mut group = c.benchmark_group("operators");
    let mut draws = Draws::new(&mut rand_pcg::Pcg64::seed_from_u64(1));
    let a: Vec<f64> = (0..118).map(|i| (i as f64 * 0.37).sin() * 0.5 + 0.5).collect();
    let b: Vec<f64> = (0..118).map(|i| (i as f64 * 0.11).cos() * 0.5 + 0.5).collect();
    let (mut c1, mut c2) = (vec![0.0; 118], vec![0.0; 118]);
    group.bench_function("crossover 118 genes", |bench| {
        bench.iter(|| arithmetic_crossover(black_box(&a), black_box(&b), 0.8, &mut draws, &mut c1, &mut c2))
    });
    let mutation = GaussianMutation::new(0.1, rand_distr::Normal::new(0.0, 1.0 / 40.0).unwrap());
    group.bench_function("mutation 118 genes", |bench| bench.iter(|| mutation.apply(black_box(&mut c1), &mut draws)));
    group.finish();
}

criterion_group!(benches, generation, operators);
criterion_main!(benches);
