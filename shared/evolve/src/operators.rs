//! Variation and selection operators shared by the algorithms: arithmetic
//! crossover, Gaussian mutation, the individual adjustment back into `[0, 1]`, and
//! roulette-wheel selection with the seed's weights p_k = F_k / Σ F_j.

use rand::Rng;
use rand_distr::{Distribution, Normal};
use skyisles_model::fastmath;

use crate::draws::unit_pair;

/// Gene-wise arithmetic crossover (Algorithm 1): with probability `rate` per gene,
/// draw φ ~ U(0, 1) and set c¹ = φ a + (1 − φ) b, c² = φ b + (1 − φ) a; otherwise
/// copy the parents' genes. Children are written into `c1`, `c2`.
///
/// The operators draw from a copy of the generator held in a local and store it back at
/// the end: through the reference its state lives in memory (the children's stores might
/// alias it), so each draw would wait on the state the last one stored.
pub fn arithmetic_crossover<R: Rng + Clone>(
    a: &[f64],
    b: &[f64],
    rate: f64,
    rng: &mut R,
    c1: &mut [f64],
    c2: &mut [f64],
) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU runs AVX2 (detected just above).
        #[allow(unsafe_code)]
        return unsafe { crossover_avx2(a, b, rate, rng, c1, c2) };
    }
    crossover_on(a, b, rate, rng, c1, c2);
}

/// [`arithmetic_crossover`] on AVX2 vectors: the same bits (no multiply-add is fused).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn crossover_avx2<R: Rng + Clone>(a: &[f64], b: &[f64], rate: f64, rng: &mut R, c1: &mut [f64], c2: &mut [f64]) {
    crossover_on(a, b, rate, rng, c1, c2);
}

/// [`arithmetic_crossover`]'s body, for each build.
#[inline(always)]
fn crossover_on<R: Rng + Clone>(a: &[f64], b: &[f64], rate: f64, rng: &mut R, c1: &mut [f64], c2: &mut [f64]) {
    debug_assert!(a.len() == b.len() && c1.len() == a.len() && c2.len() == a.len());
    let per_rate = 1.0 / rate;
    let mut draws = rng.clone();
    // One number decides and, given u < rate, u / rate is uniform on [0, 1): φ. An
    // uncrossed gene is φ = 1 (c¹ = a, c² = b exactly), so there is no branch. Two genes
    // share a draw (draws::unit_pair). The numbers of a chunk of genes are drawn first,
    // so that the arithmetic runs on vectors, not between the draws.
    const CHUNK: usize = 64;
    let mut u = [0.0; CHUNK];
    for start in (0..a.len()).step_by(CHUNK) {
        let len = CHUNK.min(a.len() - start);
        for pair in u[..len.div_ceil(2) * 2].chunks_exact_mut(2) {
            (pair[0], pair[1]) = unit_pair(&mut draws);
        }
        let genes = a[start..start + len].iter().zip(&b[start..start + len]);
        let children = c1[start..start + len].iter_mut().zip(&mut c2[start..start + len]);
        for ((u, (a, b)), (c1, c2)) in u.iter().zip(genes).zip(children) {
            let phi = if *u < rate { u * per_rate } else { 1.0 };
            *c1 = phi * a + (1.0 - phi) * b;
            *c2 = phi * b + (1.0 - phi) * a;
        }
    }
    *rng = draws;
}

/// Gaussian mutation: adds N(0, σ²) to each gene with probability `rate`. Made once
/// per generation; [`GaussianMutation::apply`] per genome.
#[derive(Debug, Clone, Copy)]
pub struct GaussianMutation {
    picks: Picks,
    noise: Normal<f64>,
}

impl GaussianMutation {
    /// Genes picked at `rate` (in `[0, 1]`), each moved by a draw of `noise`.
    pub fn new(rate: f64, noise: Normal<f64>) -> Self {
        GaussianMutation { picks: Picks::new(rate), noise }
    }

    /// The distribution a mutated gene moves by.
    pub fn noise(&self) -> &Normal<f64> {
        &self.noise
    }

    /// Mutates `genome`; returns how many genes were mutated.
    pub fn apply<R: Rng + Clone>(&self, genome: &mut [f64], rng: &mut R) -> usize {
        let mut mutated = 0;
        self.picks.each(genome.len(), rng, |i, rng| {
            genome[i] += self.noise.sample(rng);
            mutated += 1;
        });
        mutated
    }
}

/// Indices picked independently with probability `rate` (in `[0, 1]`). The gaps
/// between picks are drawn instead of one number per index: a gap is geometric,
/// P(gap ≥ k) = (1 − rate)^k, so a rate of 0.1 costs a tenth of the draws.
#[derive(Debug, Clone, Copy)]
pub struct Picks {
    rate: f64,
    /// 1 / ln(1 − rate), a gap's scale (computed once: a logarithm of the platform's).
    per_ln: f64,
}

impl Picks {
    /// Picks at `rate`.
    pub fn new(rate: f64) -> Self {
        Picks { rate, per_ln: 1.0 / (-rate).ln_1p() }
    }

    /// Calls `chosen(i, rng)` for each index of `0..len` picked, in increasing order.
    ///
    /// `chosen` is given the local copy of the generator (see [`arithmetic_crossover`]).
    pub fn each<R: Rng + Clone>(&self, len: usize, rng: &mut R, mut chosen: impl FnMut(usize, &mut R)) {
        if self.rate.is_nan() || self.rate <= 0.0 {
            return;
        }
        if self.rate >= 1.0 {
            (0..len).for_each(|i| chosen(i, rng));
            return;
        }
        let mut draws = rng.clone();
        each_gap(len, self.per_ln, &mut draws, chosen);
        *rng = draws;
    }
}

/// [`Picks::each`] for a rate in (0, 1), whose `per_ln` is given.
#[inline(always)]
fn each_gap<R: Rng>(len: usize, per_ln: f64, rng: &mut R, mut chosen: impl FnMut(usize, &mut R)) {
    // The next index that may be picked.
    let mut i = 0usize;
    loop {
        // Gaps are drawn GAPS at a time: their logarithms do not wait on each other (one
        // at a time, each waited on the last). The draws a batch has left over when the
        // end is reached are discarded.
        let mut gaps = [0.0; GAPS];
        for g in &mut gaps {
            *g = 1.0 - rng.random::<f64>();
        }
        gap_logs(&mut gaps, per_ln);
        // The batch's picks first, then `chosen` for each: the chain of indices does not
        // wait on what `chosen` draws, which comes after the batch's gaps.
        let mut picks = [0usize; GAPS];
        let mut count = 0;
        let mut end = false;
        for g in gaps {
            // A huge gap saturates to usize::MAX.
            i = i.saturating_add(g as usize);
            end = i >= len;
            if end {
                break;
            }
            picks[count] = i;
            count += 1;
            i += 1;
        }
        for &pick in &picks[..count] {
            chosen(pick, rng);
        }
        if end {
            return;
        }
    }
}

/// Gaps drawn together by [`Picks::each`].
const GAPS: usize = 16;

/// Each g of `gaps` becomes ln(g) · `per_ln`: g = 1 − U ∈ [2^−53, 1] is a normal number
/// (the model's fast ln). On AVX2 where the CPU has it, four at a time; the same bits
/// either way (the ln's multiply-adds stay separate).
#[inline(always)]
fn gap_logs(gaps: &mut [f64; GAPS], per_ln: f64) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU runs AVX2 (detected just above).
        #[allow(unsafe_code)]
        return unsafe { gap_logs_avx2(gaps, per_ln) };
    }
    gap_logs_on(gaps, per_ln);
}

#[inline(always)]
fn gap_logs_on(gaps: &mut [f64; GAPS], per_ln: f64) {
    for g in gaps {
        *g = fastmath::ln(*g) * per_ln;
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn gap_logs_avx2(gaps: &mut [f64; GAPS], per_ln: f64) {
    gap_logs_on(gaps, per_ln);
}

/// The individual adjustment: brings every gene back into `[0, 1]`. A NaN gene
/// (which no operator here produces) becomes 0.5 so the genome stays valid. On AVX2
/// where the CPU has it, four genes at a time (comparisons and selects: the same bits).
pub fn clamp_unit(genome: &mut [f64]) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU runs AVX2 (detected just above).
        #[allow(unsafe_code)]
        return unsafe { clamp_unit_avx2(genome) };
    }
    clamp_unit_on(genome);
}

#[inline(always)]
fn clamp_unit_on(genome: &mut [f64]) {
    for g in genome.iter_mut() {
        *g = if g.is_nan() { 0.5 } else { g.clamp(0.0, 1.0) };
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn clamp_unit_avx2(genome: &mut [f64]) {
    clamp_unit_on(genome);
}

/// Roulette-wheel probabilities for fitness values to minimize.
///
/// When every value is finite and negative — always the case with the seed's
/// fitness (−Mbit or −1) — these are exactly the seed's p_k = F_k / Σ F_j, which
/// favour the larger magnitudes, i.e. the better members. Otherwise (positive or
/// zero values, as test functions give) that formula would favour the worst, so
/// the values are first shifted to F_k − max F − s with s = (max F − min F) / n
/// (or 1 if all values are equal), which makes them all negative while keeping
/// the worst member a small but non-zero chance. Non-finite values get weight 0.
pub fn roulette_probabilities(fitness: &[f64]) -> Vec<f64> {
    let mut out = Vec::with_capacity(fitness.len());
    roulette_weights(fitness, &mut out);
    let total: f64 = out.iter().sum();
    for w in &mut out {
        *w /= total;
    }
    out
}

/// Unnormalized roulette weights (see [`roulette_probabilities`]), written to `out`.
/// If no value is finite every member gets weight 1.
pub fn roulette_weights(fitness: &[f64], out: &mut Vec<f64>) {
    out.clear();
    let finite = || fitness.iter().copied().filter(|v| v.is_finite());
    let (min, max) = finite().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| (lo.min(v), hi.max(v)));
    if min > max {
        out.resize(fitness.len(), 1.0);
        return;
    }
    let shift = if max < 0.0 {
        0.0
    } else {
        let spread = max - min;
        let s = if spread > 0.0 { spread / fitness.len() as f64 } else { 1.0 };
        max + s
    };
    out.extend(fitness.iter().map(|&v| if v.is_finite() { -(v - shift) } else { 0.0 }));
}

/// Draws an index with probability proportional to `weights` (non-negative, not
/// all zero), using a cumulative table kept in `cumulative` to avoid allocating.
pub fn roulette_pick<R: Rng + ?Sized>(cumulative: &[f64], rng: &mut R) -> usize {
    let total = *cumulative.last().expect("roulette over an empty population");
    let r = rng.random::<f64>() * total;
    cumulative.partition_point(|&c| c <= r).min(cumulative.len() - 1)
}

/// Fills `cumulative` with the running sums of `weights`.
pub fn cumulate(weights: &[f64], cumulative: &mut Vec<f64>) {
    cumulative.clear();
    let mut acc = 0.0;
    for w in weights {
        acc += w;
        cumulative.push(acc);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_pcg::Pcg64;

    /// The crossover gives the same children, and leaves the generator in the same state,
    /// on every build; lengths past one chunk and odd ones, rates from none to all.
    #[test]
    fn every_build_of_the_crossover_is_the_same() {
        let mut rng = Pcg64::seed_from_u64(9);
        for case in 0..120 {
            let len = [1, 7, 64, 118, 129][case % 5];
            let rate = [0.0, 0.3, 0.8, 1.0][case % 4];
            let a: Vec<f64> = (0..len).map(|_| rng.random()).collect();
            let b: Vec<f64> = (0..len).map(|_| rng.random()).collect();
            let (mut want, mut got) = ((vec![0.0; len], vec![0.0; len]), (vec![0.0; len], vec![0.0; len]));
            let (mut r_want, mut r_got) = (rng.clone(), rng.clone());
            crossover_on(&a, &b, rate, &mut r_want, &mut want.0, &mut want.1);
            arithmetic_crossover(&a, &b, rate, &mut r_got, &mut got.0, &mut got.1);
            let bits = |v: &[f64]| v.iter().map(|g| g.to_bits()).collect::<Vec<_>>();
            assert_eq!((bits(&got.0), bits(&got.1)), (bits(&want.0), bits(&want.1)), "case {case}");
            assert_eq!(r_got.random::<u64>(), r_want.random::<u64>(), "case {case}");
            if rate > 0.0 && len > 7 {
                assert_ne!(want.0, a, "case {case}: nothing crossed");
            }
        }
    }

    /// The gaps' logarithms are the same bits on every build, at the ends of their range
    /// too (1 − U = 2^−53 and 1).
    #[test]
    fn every_build_of_the_gap_logs_is_the_same() {
        let mut rng = Pcg64::seed_from_u64(5);
        for case in 0..200 {
            let mut gaps: [f64; GAPS] = std::array::from_fn(|_| 1.0 - rng.random::<f64>());
            if case == 0 {
                (gaps[0], gaps[1], gaps[2]) = (f64::EPSILON / 2.0, 1.0, 1.0 - f64::EPSILON / 2.0);
            }
            let rate: f64 = [0.1, 0.5, 1e-6][case % 3];
            let per_ln = 1.0 / (-rate).ln_1p();
            let (mut want, mut got) = (gaps, gaps);
            gap_logs_on(&mut want, per_ln);
            gap_logs(&mut got, per_ln);
            assert_eq!(got.map(f64::to_bits), want.map(f64::to_bits), "case {case}");
            assert!(want.iter().all(|&g| g >= 0.0 && g.is_finite()), "case {case}: {want:?}");
        }
    }

    #[test]
    fn crossover_children_lie_between_parents() {
        let mut rng = Pcg64::seed_from_u64(1);
        let d = 50;
        for _ in 0..200 {
            let a: Vec<f64> = (0..d).map(|_| rng.random()).collect();
            let b: Vec<f64> = (0..d).map(|_| rng.random()).collect();
            let (mut c1, mut c2) = (vec![0.0; d], vec![0.0; d]);
            arithmetic_crossover(&a, &b, 0.8, &mut rng, &mut c1, &mut c2);
            for j in 0..d {
                let (lo, hi) = (a[j].min(b[j]), a[j].max(b[j]));
                assert!(lo <= c1[j] && c1[j] <= hi && lo <= c2[j] && c2[j] <= hi);
                // The pair keeps the parents' sum (c¹ + c² = a + b).
                assert!((c1[j] + c2[j] - a[j] - b[j]).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn crossover_rate_is_the_configured_one() {
        let mut rng = Pcg64::seed_from_u64(2);
        let d = 100_000;
        let a = vec![0.0; d];
        let b = vec![1.0; d];
        let (mut c1, mut c2) = (vec![0.0; d], vec![0.0; d]);
        arithmetic_crossover(&a, &b, 0.8, &mut rng, &mut c1, &mut c2);
        let crossed = c1.iter().filter(|&&v| v != 0.0).count() as f64 / d as f64;
        // Binomial standard deviation is 0.0013; allow 5σ.
        assert!((crossed - 0.8).abs() < 0.0065, "{crossed}");
    }

    #[test]
    fn mutation_rate_is_statistically_the_configured_one() {
        let mut rng = Pcg64::seed_from_u64(3);
        let noise = Normal::new(0.0, 0.1).unwrap();
        let trials = 2000;
        let d = 100;
        let mut total = 0;
        let mut genome = vec![0.5; d];
        for _ in 0..trials {
            genome.fill(0.5);
            let n = GaussianMutation::new(0.1, noise).apply(&mut genome, &mut rng);
            assert_eq!(n, genome.iter().filter(|&&g| g != 0.5).count());
            total += n;
        }
        let rate = total as f64 / (trials * d) as f64;
        // n = 200 000 Bernoulli(0.1): σ = 0.00067; allow 5σ.
        assert!((rate - 0.1).abs() < 0.0034, "{rate}");
    }

    /// The picks are independent with the given rate: their share, and the share of
    /// each index, at small and large rates; none at 0, all at 1.
    #[test]
    fn picks_follow_the_rate_at_every_index() {
        let mut rng = Pcg64::seed_from_u64(5);
        for rate in [0.003, 0.1, 0.5, 0.97] {
            let (trials, len) = (20_000, 50);
            let mut per_index = vec![0u32; len];
            for _ in 0..trials {
                let mut last = None;
                Picks::new(rate).each(len, &mut rng, |i, _| {
                    assert!(last.is_none_or(|l| l < i), "increasing");
                    last = Some(i);
                    per_index[i] += 1;
                });
            }
            let share = per_index.iter().sum::<u32>() as f64 / (trials * len) as f64;
            let sigma = (rate * (1.0 - rate) / (trials * len) as f64).sqrt();
            assert!((share - rate).abs() < 5.0 * sigma, "rate {rate}: {share}");
            let sigma_one = (rate * (1.0 - rate) / trials as f64).sqrt();
            for (i, &c) in per_index.iter().enumerate() {
                let s = c as f64 / trials as f64;
                assert!((s - rate).abs() < 5.0 * sigma_one + 1e-9, "rate {rate}, index {i}: {s}");
            }
        }
        let mut count = 0;
        Picks::new(0.0).each(100, &mut rng, |_, _| count += 1);
        Picks::new(f64::NAN).each(100, &mut rng, |_, _| count += 1);
        assert_eq!(count, 0);
        Picks::new(1.0).each(100, &mut rng, |_, _| count += 1);
        assert_eq!(count, 100);
    }

    /// A crossed gene's φ is uniform: c¹ = φ a + (1 − φ) b with a = 1, b = 0 is φ itself.
    #[test]
    fn crossover_weights_are_uniform() {
        let mut rng = Pcg64::seed_from_u64(6);
        let d = 200_000;
        let (a, b) = (vec![1.0; d], vec![0.0; d]);
        let (mut c1, mut c2) = (vec![0.0; d], vec![0.0; d]);
        arithmetic_crossover(&a, &b, 0.3, &mut rng, &mut c1, &mut c2);
        let phis: Vec<f64> = c1.iter().copied().filter(|&v| v != 1.0 && v != 0.0).collect();
        let mean = phis.iter().sum::<f64>() / phis.len() as f64;
        let below_quarter = phis.iter().filter(|&&p| p < 0.25).count() as f64 / phis.len() as f64;
        assert!((mean - 0.5).abs() < 0.005, "{mean}");
        assert!((below_quarter - 0.25).abs() < 0.006, "{below_quarter}");
    }

    #[test]
    fn mutation_noise_has_the_configured_spread() {
        let mut rng = Pcg64::seed_from_u64(4);
        let noise = Normal::new(0.0, 0.1).unwrap();
        let mut genome = vec![0.0; 50_000];
        GaussianMutation::new(1.0, noise).apply(&mut genome, &mut rng);
        let var = genome.iter().map(|g| g * g).sum::<f64>() / genome.len() as f64;
        assert!((var.sqrt() - 0.1).abs() < 0.002, "{}", var.sqrt());
    }

    #[test]
    fn roulette_weights_match_the_seed_formula_for_negative_fitness() {
        let f = [-70.0, -1.0, -35.0, -1.0];
        let p = roulette_probabilities(&f);
        let total: f64 = f.iter().sum();
        for (pk, fk) in p.iter().zip(f) {
            assert_eq!(*pk, fk / total);
        }
    }

    #[test]
    fn roulette_favours_the_better_for_positive_fitness() {
        let p = roulette_probabilities(&[0.0, 1.0, 4.0, 9.0]);
        assert!(p.windows(2).all(|w| w[0] > w[1]), "{p:?}");
        assert!(p[3] > 0.0);
        assert!((p.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        // Equal values: equal chances.
        assert_eq!(roulette_probabilities(&[2.0; 4]), vec![0.25; 4]);
        // Non-finite values never get picked.
        assert_eq!(roulette_probabilities(&[-1.0, f64::NAN, f64::INFINITY])[1..], [0.0, 0.0]);
    }

    #[test]
    fn roulette_sampling_follows_the_probabilities() {
        let f = [-6.0, -3.0, -1.0];
        let mut w = Vec::new();
        roulette_weights(&f, &mut w);
        let mut cum = Vec::new();
        cumulate(&w, &mut cum);
        let mut rng = Pcg64::seed_from_u64(5);
        let mut counts = [0usize; 3];
        let n = 100_000;
        for _ in 0..n {
            counts[roulette_pick(&cum, &mut rng)] += 1;
        }
        for (c, p) in counts.iter().zip([0.6, 0.3, 0.1]) {
            assert!((*c as f64 / n as f64 - p).abs() < 0.01, "{counts:?}");
        }
    }

    /// The clamp gives the same bits on every build, at the edges (signed zeros, the
    /// bounds, subnormals, infinities, NaNs) and between, at lengths around the vectors'.
    #[test]
    fn every_build_of_the_clamp_is_the_same() {
        let edges = [
            -0.0,
            0.0,
            1.0,
            -1.0,
            f64::MIN_POSITIVE / 4.0,
            -f64::MIN_POSITIVE / 4.0,
            1.0 + f64::EPSILON,
            1.0 - f64::EPSILON / 2.0,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
            -f64::NAN,
            f64::MAX,
            f64::MIN,
        ];
        let mut rng = Pcg64::seed_from_u64(12);
        for len in [0, 1, 3, 4, 5, 8, 13, 118] {
            for _ in 0..20 {
                let genome: Vec<f64> = (0..len)
                    .map(|_| {
                        if rng.random::<f64>() < 0.5 {
                            edges[rng.random_range(0..edges.len())]
                        } else {
                            rng.random::<f64>() * 3.0 - 1.0
                        }
                    })
                    .collect();
                let mut want = genome.clone();
                clamp_unit_on(&mut want);
                let mut got = genome.clone();
                clamp_unit(&mut got);
                let bits = |g: &[f64]| g.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&got), bits(&want), "{genome:?}");
                assert!(got.iter().all(|v| (0.0..=1.0).contains(v)), "{got:?}");
            }
        }
    }

    #[test]
    fn clamp_brings_genes_back() {
        let mut g = [-0.5, 0.3, 1.7, f64::NAN];
        clamp_unit(&mut g);
        assert_eq!(g, [0.0, 0.3, 1.0, 0.5]);
    }
}
