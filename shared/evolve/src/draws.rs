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
}
