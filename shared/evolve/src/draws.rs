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

/// Two uniform numbers in [0, 1) from one 64-bit draw, its high and its low half, each
/// a multiple of 2^−32: where an operator needs two numbers per gene (the swarm's r1, r2)
/// or one per gene (the crossover), half the draws. 2^−32 is far finer than anything the
/// operators resolve.
#[inline(always)]
pub fn unit_pair<R: RngCore + ?Sized>(rng: &mut R) -> (f64, f64) {
    const PER: f64 = 1.0 / 4_294_967_296.0;
    let bits = rng.next_u64();
    ((bits >> 32) as f64 * PER, (bits as u32) as f64 * PER)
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
