//! The kernel across genomes: [`Model::fitness_batch`] evaluates [`LANES`] genomes at
//! once, lane k of every vector holding genome k, slot i in step. Each lane runs the
//! per-slot formulas of `Model::extremes_with` and adds its slots up in slot order, the
//! same operations in the same order as the one-genome kernel of the same [`Simd`]
//! build, so a genome's fitness is the same bits whichever way it is evaluated.
//!
//! Against the one-genome kernel (lanes across slots), the lanes need no gather of
//! consecutive waypoints into batches, and the running sums are per lane, so they are
//! vectors too.

use crate::bessel;
use crate::fastmath::{Fused, MulAdd, Separate};
use crate::model::{Acc, Extremes, Fitness, Model};
use crate::simd::Simd;

/// Genomes evaluated together: one AVX-512 vector of f64, two of AVX2.
pub const LANES: usize = 8;

impl Model {
    /// The fitness of each genome of `genomes`, written to `out` (of the same length):
    /// bit for bit [`Model::fitness`] of each, [`LANES`] genomes at a time.
    pub fn fitness_batch(&self, genomes: &[&[f64]], out: &mut [Fitness]) {
        assert_eq!(genomes.len(), out.len(), "one fitness per genome");
        for (chunk, out) in genomes.chunks(LANES).zip(out.chunks_mut(LANES)) {
            // Lanes without a genome of their own, and lanes of a genome with a NaN or
            // infinite gene, run a finite genome of the chunk and are not reported.
            let finite: Vec<bool> = chunk.iter().map(|g| Model::all_finite(g)).collect();
            let Some(stand_in) = chunk.iter().zip(&finite).find(|(_, f)| **f).map(|(g, _)| *g) else {
                out.fill(Model::degenerate());
                continue;
            };
            let lanes: [&[f64]; LANES] =
                std::array::from_fn(|k| if k < chunk.len() && finite[k] { chunk[k] } else { stand_in });
            for g in lanes {
                assert_eq!(g.len(), self.genome_len(), "a genome of 3N − 2 genes");
            }
            let sums = self.sums(&lanes);
            for (k, o) in out.iter_mut().enumerate() {
                *o = if finite[k] { self.finish(&sums[k]).0 } else { Model::degenerate() };
            }
        }
    }

    /// Each lane's running sums, on this model's build.
    fn sums(&self, lanes: &[&[f64]; LANES]) -> [Acc; LANES] {
        match self.simd() {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: `simd` is only ever a build the CPU runs (Model::new, Model::with_simd).
            #[allow(unsafe_code)]
            Simd::Avx512 => unsafe { self.sums_avx512(lanes) },
            #[cfg(target_arch = "x86_64")]
            // SAFETY: as above.
            #[allow(unsafe_code)]
            Simd::Avx2 => unsafe { self.sums_avx2(lanes) },
            _ => self.sums_with::<Separate>(lanes),
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,fma")]
    fn sums_avx512(&self, lanes: &[&[f64]; LANES]) -> [Acc; LANES] {
        self.sums_with::<Fused>(lanes)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn sums_avx2(&self, lanes: &[&[f64]; LANES]) -> [Acc; LANES] {
        self.sums_with::<Fused>(lanes)
    }

    #[inline(always)]
    fn sums_with<A: MulAdd>(&self, lanes: &[&[f64]; LANES]) -> [Acc; LANES] {
        let n = self.slots();
        let deltas: [&[f64]; LANES] = std::array::from_fn(|k| &lanes[k][2 * (n - 1)..]);
        let mut acc = [Acc::new(); LANES];
        let (lo, w) = (self.area_lo(), self.area_width());
        // Waypoint j of lane k.
        let at = |k: usize, j: usize| -> [f64; 2] {
            if j == 0 {
                self.start()
            } else if j >= n {
                self.end()
            } else {
                [lo[0] + lanes[k][j - 1] * w[0], lo[1] + lanes[k][n - 1 + j - 1] * w[1]]
            }
        };
        let mut first = 0;
        while first < n {
            // GROUP slots of every lane per stage: enough independent work to hide each
            // slot's chain of latencies. Slots past the end hover at γ_F, unreported.
            let mut from = [[0.0; 2]; GROUP * LANES];
            let mut to = [[0.0; 2]; GROUP * LANES];
            for g in 0..GROUP {
                for k in 0..LANES {
                    from[g * LANES + k] = at(k, (first + g).min(n));
                    to[g * LANES + k] = at(k, first + g + 1);
                }
            }
            let mut b = Stages::default();
            for e in 0..GROUP * LANES {
                (b.step[e], b.ln_su[e], b.ln_du[e]) = self.stage_geometry::<A>(from[e], to[e]);
            }
            for e in 0..GROUP * LANES {
                (b.gain_su[e], b.gain_du[e]) = self.stage_gains::<A>(b.ln_su[e], b.ln_du[e]);
            }
            for e in 0..GROUP * LANES {
                let (u, d, outside) =
                    self.stage_snrs::<A>(b.step[e], b.gain_su[e], b.gain_du[e], bessel::j0_series_with::<A>);
                (b.snr_u[e], b.snr_d[e], b.exact[e]) = (u, d, if outside { 1.0 } else { 0.0 });
            }
            for e in 0..GROUP * LANES {
                (b.bits_u[e], b.bits_d[e]) = self.bits_pair_fast::<A>(b.snr_u[e], b.snr_d[e]);
            }
            for e in 0..GROUP * LANES {
                (b.e_fly[e], b.harvest[e]) = self.stage_energy(b.step[e], b.gain_su[e]);
            }
            for g in 0..GROUP.min(n - first) {
                for k in 0..LANES {
                    let e = g * LANES + k;
                    let x = if b.exact[e] != 0.0 {
                        self.extremes_exact::<A>(from[e], to[e])
                    } else {
                        Extremes {
                            step: b.step[e],
                            bits_u: b.bits_u[e],
                            bits_d: b.bits_d[e],
                            e_fly: b.e_fly[e],
                            harvest: b.harvest[e],
                        }
                    };
                    acc[k].add(&self.shares(&x, deltas[k][first + g]), self.step_max());
                }
            }
            first += GROUP;
        }
        acc
    }
}

/// Slots of every lane per stage.
const GROUP: usize = 4;

/// A group's values between the stages.
struct Stages {
    step: [f64; GROUP * LANES],
    ln_su: [f64; GROUP * LANES],
    ln_du: [f64; GROUP * LANES],
    gain_su: [f64; GROUP * LANES],
    gain_du: [f64; GROUP * LANES],
    snr_u: [f64; GROUP * LANES],
    snr_d: [f64; GROUP * LANES],
    exact: [f64; GROUP * LANES],
    bits_u: [f64; GROUP * LANES],
    bits_d: [f64; GROUP * LANES],
    e_fly: [f64; GROUP * LANES],
    harvest: [f64; GROUP * LANES],
}

impl Default for Stages {
    fn default() -> Self {
        let z = [0.0; GROUP * LANES];
        Stages {
            step: z,
            ln_su: z,
            ln_du: z,
            gain_su: z,
            gain_du: z,
            snr_u: z,
            snr_d: z,
            exact: z,
            bits_u: z,
            bits_d: z,
            e_fly: z,
            harvest: z,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every build's batch gives each genome the bits of its own fitness, for a batch
    /// that is not a multiple of the lanes, with a degenerate genome among them.
    #[test]
    fn the_batch_is_each_genome_s_fitness_bit_for_bit() {
        let mut state = 3u64;
        let mut uniform = || {
            state = state.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        for sets in [&["time.flight_s=6.5"][..], &["channel.doppler=j0", "geometry.v_max_mps=300"][..]] {
            for simd in Simd::available() {
                let m = Model::seed_with(sets).unwrap().with_simd(simd).unwrap();
                let mut genomes: Vec<Vec<f64>> =
                    (0..19).map(|_| (0..m.genome_len()).map(|_| uniform()).collect()).collect();
                genomes[5][3] = f64::NAN;
                let refs: Vec<&[f64]> = genomes.iter().map(|g| g.as_slice()).collect();
                let mut out = vec![Model::degenerate(); refs.len()];
                m.fitness_batch(&refs, &mut out);
                for (g, f) in genomes.iter().zip(&out) {
                    let one = m.fitness(g);
                    // Compared as bits: NaN slacks of the degenerate genome too.
                    assert_eq!(format!("{f:?}"), format!("{one:?}"), "{sets:?}, {simd}");
                }
            }
        }
    }
}
