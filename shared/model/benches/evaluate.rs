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
        // The exact split of the genome's trajectory (coefficients and simplex), written
        // into a copy of its δ genes.
        group.bench_with_input(BenchmarkId::new("split N", n), &genome, |bench, g| {
            bench.iter_batched_ref(|| g.clone(), |g| model.split_genome(black_box(g)), BatchSize::SmallInput)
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

/// The machine's ceiling for the kernel: 4096 fused multiply-adds per call in 64
/// independent chains (so latency never limits them), in the widest FMA build; the time
/// per call over 4096 is the cost of one lane-FMA at full throughput.
fn machine(c: &mut Criterion) {
    let mut group = c.benchmark_group("machine");
    #[cfg(target_arch = "x86_64")]
    for simd in Simd::available() {
        let f: fn(&mut [f64; 64], f64) = match simd {
            Simd::Avx512 => |acc, x| {
                // SAFETY: only called where the CPU runs the AVX-512 build.
                #[allow(unsafe_code)]
                unsafe {
                    fma_chains_avx512(acc, x)
                }
            },
            Simd::Avx2 => |acc, x| {
                // SAFETY: only called where the CPU runs the AVX2 build.
                #[allow(unsafe_code)]
                unsafe {
                    fma_chains_avx2(acc, x)
                }
            },
            Simd::Portable => continue,
        };
        group.bench_function(BenchmarkId::new("4096 lane-FMAs", simd), |b| {
            let mut acc = [1.0; 64];
            b.iter(|| f(black_box(&mut acc), black_box(0.999_999)))
        });
    }
    group.finish();
}

#[inline(always)]
fn fma_chains(acc: &mut [f64; 64], x: f64) {
    for _ in 0..64 {
        for a in acc.iter_mut() {
            *a = a.mul_add(x, 1e-9);
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,fma")]
fn fma_chains_avx512(acc: &mut [f64; 64], x: f64) {
    fma_chains(acc, x);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn fma_chains_avx2(acc: &mut [f64; 64], x: f64) {
    fma_chains(acc, x);
}

criterion_group!(benches, fitness, fitness_by_n, machine);
criterion_main!(benches);
