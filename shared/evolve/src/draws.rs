//! A generation's random numbers.
//!
//! The operators draw two or three numbers per gene: tens of thousands per generation.
//! Through `&mut dyn RngCore` each was a virtual call into the island's PCG-64, whose
//! 128-bit multiply is the slower part. [`Draws`] instead seeds a xoshiro256++ generator
//! (Blackman and Vigna, "Scrambled linear pseudorandom number generators", ACM TOMS 47,
//! 2021) from four values of the island's stream at the start of the generation, and,
//! being a concrete type, lets every draw of the generation inline. The island's stream
//! moves by exactly four values per generation, so runs stay reproducible and snapshots
//! (taken between generations) need nothing more than the island's generator.

use rand::{RngCore, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use wide::u64x4;

/// A generation's random numbers; see the module docs.
#[derive(Clone)]
pub struct Draws(Xoshiro256PlusPlus);

impl Draws {
    /// This generation's generator, seeded from `island`'s stream.
    pub fn new(island: &mut dyn RngCore) -> Self {
        let mut seed = [0u8; 32];
        island.fill_bytes(&mut seed);
        // An all-zero seed (xoshiro's one bad state) is replaced by the crate.
        Draws(Xoshiro256PlusPlus::from_seed(seed))
    }
}

impl RngCore for Draws {
    #[inline]
    fn next_u64(&mut self) -> u64 {
        self.0.next_u64()
    }

    #[inline]
    fn next_u32(&mut self) -> u32 {
        self.0.next_u32()
    }

    fn fill_bytes(&mut self, dst: &mut [u8]) {
        self.0.fill_bytes(dst);
    }
}

/// Four xoshiro256++ generators stepped side by side, each seeded from a [`Draws`]: a
/// buffer's draws wait on no other draw of their round (one generator's next state waits
/// on its last, about four cycles a draw), and a round is one vector operation per step of
/// the algorithm (`wide`'s u64x4: two SSE2 registers a word, the rotates as two shifts).
/// Each lane is the crate's generator (a test holds them equal).
#[derive(Clone)]
pub struct Lanes {
    /// `s[w]`: state word `w`, lane k of generator k.
    s: [u64x4; 4],
}

/// The generators of [`Lanes`].
const LANES: usize = 4;

impl Lanes {
    /// Four generators seeded from `draws` (32 bytes each; an all-zero seed, xoshiro's one
    /// bad state, becomes another).
    pub fn new(draws: &mut Draws) -> Self {
        let seeds: [[u64; 4]; LANES] = std::array::from_fn(|_| {
            let seed = std::array::from_fn(|_| draws.next_u64());
            if seed == [0; 4] { [1, 0, 0, 0] } else { seed }
        });
        Lanes { s: std::array::from_fn(|w| u64x4::new(std::array::from_fn(|k| seeds[k][w]))) }
    }

    /// Fills `out` with draws, lane by lane in turn: `out[4r + k]` is generator k's r-th.
    pub fn fill(&mut self, out: &mut [u64]) {
        let mut s = self.s;
        let mut groups = out.chunks_exact_mut(LANES);
        for group in &mut groups {
            group.copy_from_slice(&round(&mut s).to_array());
        }
        let rest = groups.into_remainder();
        if !rest.is_empty() {
            let last = round(&mut s).to_array();
            rest.copy_from_slice(&last[..rest.len()]);
        }
        self.s = s;
    }
}

/// One xoshiro256++ step of every lane (Blackman and Vigna's reference algorithm).
#[inline(always)]
fn round(s: &mut [u64x4; 4]) -> u64x4 {
    let out = rotate_left::<23>(s[0] + s[3]) + s[0];
    let t = s[1] << 17u32;
    s[2] ^= s[0];
    s[3] ^= s[1];
    s[1] ^= s[2];
    s[0] ^= s[3];
    s[2] ^= t;
    s[3] = rotate_left::<45>(s[3]);
    out
}

/// Each lane rotated left by `R` bits (0 < R < 64).
#[inline(always)]
fn rotate_left<const R: u32>(x: u64x4) -> u64x4 {
    (x << R) | (x >> (64 - R))
}

/// Two uniform numbers in [0, 1) from one 64-bit draw, its high and its low half, each
/// a multiple of 2^−32: where an operator needs two numbers per gene (the swarm's r1, r2)
/// or one per gene (the crossover), half the draws. 2^−32 is far finer than anything the
/// operators resolve.
#[inline(always)]
pub fn unit_pair<R: RngCore + ?Sized>(rng: &mut R) -> (f64, f64) {
    unit_halves(rng.next_u64())
}

/// [`unit_pair`] of a draw already made: each half h as h · 2^−32, made as 1 + h · 2^−32
/// (h in the top bits of the mantissa of 1.0) minus 1, exactly, without an integer-to-float
/// conversion, so that a loop over draws runs on vectors.
#[inline(always)]
pub fn unit_halves(bits: u64) -> (f64, f64) {
    const ONE: u64 = 0x3ff0_0000_0000_0000;
    let unit = |half: u64| f64::from_bits(ONE | half << 20) - 1.0;
    (unit(bits >> 32), unit(bits & 0xffff_ffff))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng;
    use rand_pcg::Pcg64;

    #[test]
    fn the_island_stream_moves_by_four_values_and_the_draws_follow_it() {
        let mut island = Pcg64::seed_from_u64(7);
        let first: Vec<u64> = {
            let mut d = Draws::new(&mut island);
            (0..100).map(|_| d.next_u64()).collect()
        };
        let mut direct = Pcg64::seed_from_u64(7);
        for _ in 0..4 {
            direct.next_u64();
        }
        assert_eq!(island.next_u64(), direct.next_u64());
        // The same island state gives the same draws; another gives others.
        let mut again = Pcg64::seed_from_u64(7);
        let mut d = Draws::new(&mut again);
        assert_eq!((0..100).map(|_| d.next_u64()).collect::<Vec<_>>(), first);
        let mut d = Draws::new(&mut island);
        assert_ne!((0..100).map(|_| d.next_u64()).collect::<Vec<_>>(), first);
        // Uniform in [0, 1): the mean of many draws is near ½.
        let mean = (0..100_000).map(|_| d.random::<f64>()).sum::<f64>() / 100_000.0;
        assert!((mean - 0.5).abs() < 0.005, "{mean}");
    }

    /// Each lane is the crate's xoshiro256++ from the lane's seed, in the documented order,
    /// across calls of any length (each starting at lane 0).
    #[test]
    fn each_lane_is_the_crates_generator() {
        let mut d = Draws::new(&mut Pcg64::seed_from_u64(11));
        let mut lanes = Lanes::new(&mut d.clone());
        let mut reference: Vec<Xoshiro256PlusPlus> = (0..LANES)
            .map(|_| {
                let mut seed = [0u8; 32];
                for word in seed.chunks_exact_mut(8) {
                    word.copy_from_slice(&d.next_u64().to_le_bytes());
                }
                Xoshiro256PlusPlus::from_seed(seed)
            })
            .collect();
        for len in [0, 1, 3, 4, 7, 118, 5] {
            let mut out = vec![0u64; len];
            lanes.fill(&mut out);
            for (r, group) in out.chunks(LANES).enumerate() {
                for (k, &v) in group.iter().enumerate() {
                    assert_eq!(v, reference[k].next_u64(), "length {len}, round {r}, lane {k}");
                }
                // A short last round still steps every lane; its other draws are lost.
                for generator in &mut reference[group.len()..] {
                    generator.next_u64();
                }
            }
        }
    }

    /// The halves are h · 2^−32 exactly, at the ends and between.
    #[test]
    fn the_halves_are_the_draws_halves_over_two_to_the_32() {
        let mut d = Draws::new(&mut Pcg64::seed_from_u64(5));
        let per = 1.0 / 4_294_967_296.0;
        for bits in [0, u64::MAX, 1, 1 << 32, 0xffff_ffff, 0x8000_0000_8000_0000]
            .into_iter()
            .chain((0..10_000).map(|_| d.next_u64()))
        {
            assert_eq!(unit_halves(bits), ((bits >> 32) as f64 * per, (bits as u32) as f64 * per), "{bits:#x}");
        }
    }

    /// Both halves of a pair are uniform on [0, 1) (ten bins each, a χ² test) and do not
    /// move together (their correlation is near 0).
    #[test]
    fn a_pair_is_two_independent_uniforms() {
        let mut d = Draws::new(&mut Pcg64::seed_from_u64(3));
        let n = 200_000;
        let (mut bins, mut sum_xy, mut sum_x, mut sum_y) = ([[0u32; 10]; 2], 0.0, 0.0, 0.0);
        for _ in 0..n {
            let (x, y) = unit_pair(&mut d);
            assert!((0.0..1.0).contains(&x) && (0.0..1.0).contains(&y));
            bins[0][(x * 10.0) as usize] += 1;
            bins[1][(y * 10.0) as usize] += 1;
            (sum_xy, sum_x, sum_y) = (sum_xy + x * y, sum_x + x, sum_y + y);
        }
        for half in bins {
            let expected = n as f64 / 10.0;
            let chi2: f64 = half.iter().map(|&c| (c as f64 - expected).powi(2) / expected).sum();
            // 9 degrees of freedom: P(χ² > 27.9) = 0.001.
            assert!(chi2 < 27.9, "{half:?}");
        }
        let cov = sum_xy / n as f64 - (sum_x / n as f64) * (sum_y / n as f64);
        // The covariance of independent uniforms is 0, with σ = 1/12 / √n ≈ 1.9e-4.
        assert!(cov.abs() < 1e-3, "{cov}");
    }
}
