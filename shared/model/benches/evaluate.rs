//! One evaluation of the fitness (the algorithms' hot path) at N = 40 and N = 140, and
//! one exact split; the fitness at N = 20 … 280 in every build of the kernel this CPU
//! runs (AVX-512, AVX2, portable), for the cost's growth in N.
#![allow(missing_docs)] // criterion's macros generate undocumented items

use criterion::{BatchSize, BenchmarkId, Criterion, criterion_group, criterion_main};
use skyisles_model::{Model, Scenario, ScenarioBuilder, Simd};
use std::hint::black_box;

fn fitness(c: &mut Criterion) {
    let mut group = c.benchmark_group("fitness");
    for flight_s in [20.0, 70.0] {
        let mut b = ScenarioBuilder::new(Scenario::default());
        b.set(&format!("time.flight_s={flight_s}")).unwrap();
        let model = Model::new(&b.build().unwrap()).unwrap();
        let n = model.slots();
        // A wavy, realistic genome.
        let genome: Vec<f64> = (0..model.genome_len()).map(|i| 0.5 + 0.4 * ((i as f64) * 0.37).sin()).collect();
        group
            .bench_with_input(BenchmarkId::new("N", n), &genome, |bench, g| bench.iter(|| model.fitness(black_box(g))));
        let solution = model.decode(&genome);
        // The same totals through the per-slot (unbatched, scalar) path, for the ratio.
        group.bench_with_input(BenchmarkId::new("per-slot N", n), &solution, |bench, s| {
            bench.iter(|| model.fitness_of(black_box(s)))
        });
        group.bench_with_input(BenchmarkId::new("report N", n), &solution, |bench, s| {
            bench.iter(|| model.evaluate(black_box(s)))
        });
        // The speed repair of a genome that needs none (the common case: its pre-check):
        // a gently waving path from γ_I to γ_F.
        let m = n - 1;
        let fits: Vec<f64> = (0..model.genome_len())
            .map(|i| match i {
                i if i < m => (i + 1) as f64 / n as f64,
                i if i < 2 * m => 0.8 + 0.15 * ((i as f64) * 0.37).sin(),
                _ => 0.5,
            })
            .collect();
        let mut repaired = fits.clone();
        model.repair_genome(&mut repaired);
        assert_eq!(repaired, fits, "the repair bench's genome needs no repair");
        group.bench_with_input(BenchmarkId::new("repair N", n), &fits, |bench, g| {
            bench.iter_batched_ref(|| g.clone(), |g| model.repair_genome(black_box(g)), BatchSize::SmallInput)
        });
        // The exact split of the genome's trajectory (coefficients and simplex), written
        // into a copy of its δ genes, and the split genome's fitness: what an island does
        // per evaluation with the exact split.
        group.bench_with_input(BenchmarkId::new("split N", n), &genome, |bench, g| {
            bench.iter_batched_ref(|| g.clone(), |g| model.split_genome_fitness(black_box(g)), BatchSize::SmallInput)
        });
    }
    group.finish();
    // The split where the relay row binds too (a weak GBS, a strong cache transmitter),
    // so the simplex method runs rather than the greedy rule alone.
    let mut group = c.benchmark_group("split-relay-binds");
    for flight_s in [20.0, 70.0] {
        let mut b = ScenarioBuilder::new(Scenario::default());
        for set in [format!("time.flight_s={flight_s}"), "power.p_s_w=1e-5".into(), "power.p_u_w=1.0".into()] {
            b.set(&set).unwrap();
        }
        let model = Model::new(&b.build().unwrap()).unwrap();
        let genome: Vec<f64> = (0..model.genome_len()).map(|i| 0.5 + 0.4 * ((i as f64) * 0.37).sin()).collect();
        group.bench_with_input(BenchmarkId::new("N", model.slots()), &genome, |bench, g| {
            bench.iter_batched_ref(|| g.clone(), |g| model.split_genome(black_box(g)), BatchSize::SmallInput)
        });
    }
    group.finish();
}

fn fitness_by_n(c: &mut Criterion) {
    let mut group = c.benchmark_group("fitness-by-n");
    for flight_s in [10.0, 20.0, 40.0, 70.0, 140.0] {
        let mut b = ScenarioBuilder::new(Scenario::default());
        b.set(&format!("time.flight_s={flight_s}")).unwrap();
        let model = Model::new(&b.build().unwrap()).unwrap();
        let n = model.slots();
        let genome: Vec<f64> = (0..model.genome_len()).map(|i| 0.5 + 0.4 * ((i as f64) * 0.37).sin()).collect();
        for simd in Simd::available() {
            let model = model.clone().with_simd(simd).unwrap();
            group.bench_with_input(BenchmarkId::new(format!("{simd} N"), n), &genome, |bench, g| {
                bench.iter(|| model.fitness(black_box(g)))
            });
        }
    }
    group.finish();
}

/// The machine's ceilings for the kernel, in the widest FMA build: 4096 lane-operations
/// per call (fused multiply-adds, divisions, square roots) in 64 independent chains, so
/// latency never limits them; the time per call over 4096 is the cost of one lane-operation
/// at full throughput.
fn machine(c: &mut Criterion) {
    let mut group = c.benchmark_group("machine");
    #[cfg(target_arch = "x86_64")]
    for simd in Simd::available() {
        let run: fn(&mut [f64; 64], u8) = match simd {
            Simd::Avx512 => |acc, op| {
                // SAFETY: only called where the CPU runs the AVX-512 build.
                #[allow(unsafe_code)]
                unsafe {
                    chains_avx512(acc, op)
                }
            },
            Simd::Avx2 => |acc, op| {
                // SAFETY: only called where the CPU runs the AVX2 build.
                #[allow(unsafe_code)]
                unsafe {
                    chains_avx2(acc, op)
                }
            },
            Simd::Portable => continue,
        };
        for (op, name) in [(0, "4096 lane-FMAs"), (1, "4096 lane-divisions"), (2, "4096 lane-square-roots")] {
            group.bench_function(BenchmarkId::new(name, simd), |b| {
                let mut acc = [1.5; 64];
                b.iter(|| run(black_box(&mut acc), black_box(op)))
            });
        }
    }
    group.finish();
}

#[inline(always)]
fn chains(acc: &mut [f64; 64], op: u8) {
    match op {
        0 => each_64_times(acc, |x| x.mul_add(0.999_999, 1e-9)),
        1 => each_64_times(acc, |x| 1.000_001 / x),
        _ => each_64_times(acc, |x| x.sqrt() + 0.5),
    }
}

#[inline(always)]
fn each_64_times(acc: &mut [f64; 64], f: impl Fn(f64) -> f64) {
    for _ in 0..64 {
        for x in acc.iter_mut() {
            *x = f(*x);
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,fma")]
fn chains_avx512(acc: &mut [f64; 64], op: u8) {
    chains(acc, op);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn chains_avx2(acc: &mut [f64; 64], op: u8) {
    chains(acc, op);
}

criterion_group!(benches, fitness, fitness_by_n, machine);
criterion_main!(benches);
