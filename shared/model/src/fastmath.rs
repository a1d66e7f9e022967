//! Natural logarithm and exponential for the evaluation's hot loop: branch-free,
//! inlinable, within a few ulp of the correctly rounded result on the ranges the model
//! uses (normal positive arguments for [`ln`]; |y| ≤ 700 for [`exp`]).
//!
//! They replace calls into the platform's libm, which dominated the cost of one
//! evaluation (six calls per slot). The reductions are the textbook ones (Muller,
//! "Elementary Functions", ch. 11): ln x = e ln 2 + 2 atanh((m − 1)/(m + 1)) with
//! m ∈ [√½, √2), and e^y = 2^k e^r with |r| ≤ ln 2 / 2; the polynomials are
//! near-minimax (Chebyshev interpolants) of the lowest degree that keeps the error
//! near 1e-17 relative (one degree lower leaves 1e-15).

const LN2_HI: f64 = 6.931_471_803_691_238e-1;
const LN2_LO: f64 = 1.908_214_929_270_587_7e-10;
const INV_LN2: f64 = std::f64::consts::LOG2_E;
/// 2^52.
const TWO52: f64 = 4_503_599_627_370_496.0;
/// 1.5 · 2^52: adding it rounds to the nearest integer (round-to-nearest mode).
const ROUNDER: f64 = 6_755_399_441_055_744.0;

/// The polynomials' coefficients, highest degree first: Chebyshev interpolants computed
/// at 60 digits (mpmath's `chebyfit`) and rounded to f64. `LN_P` approximates
/// P(z) = (atanh(√z)/√z − 1)/z on [0, 0.0298], `EXP_P` e^r on |r| ≤ 1.001 · ln 2 / 2.
const LN_P: [f64; 7] = [
    0.073_165_941_507_823_32,
    0.076_651_795_256_375_64,
    0.090_914_651_848_102_9,
    0.111_111_052_826_048_41,
    0.142_857_143_147_431_75,
    0.199_999_999_999_458_58,
    0.333_333_333_333_333_5,
];
const EXP_P: [f64; 12] = [
    2.511_015_364_692_893e-8,
    2.763_279_054_211_718e-7,
    2.755_724_060_466_389_6e-6,
    2.480_148_507_410_511_5e-5,
    1.984_126_989_034_066_6e-4,
    1.388_888_895_269_651_6e-3,
    8.333_333_333_319_49e-3,
    4.166_666_666_648_666e-2,
    0.166_666_666_666_666_8,
    0.500_000_000_000_001_9,
    1.0,
    1.0,
];

/// How a kernel computes `a * b + c`: as one fused operation (one rounding; the SIMD
/// builds, whose CPUs have FMA) or as a multiply and an add (the portable build, where
/// `f64::mul_add` would call a slow software routine). A kernel generic over it is
/// written once and compiled both ways.
pub trait MulAdd: Copy {
    /// `a * b + c`.
    fn mul_add(a: f64, b: f64, c: f64) -> f64;
}

/// `a * b + c` rounded once.
#[derive(Debug, Clone, Copy)]
pub struct Fused;

/// `a * b + c` rounded twice.
#[derive(Debug, Clone, Copy)]
pub struct Separate;

impl MulAdd for Fused {
    #[inline(always)]
    fn mul_add(a: f64, b: f64, c: f64) -> f64 {
        a.mul_add(b, c)
    }
}

impl MulAdd for Separate {
    #[inline(always)]
    fn mul_add(a: f64, b: f64, c: f64) -> f64 {
        a * b + c
    }
}

/// ln x for normal, positive, finite x. Other inputs give unspecified values: callers
/// check their inputs (see [`is_normal_positive`]).
#[inline(always)]
pub fn ln(x: f64) -> f64 {
    ln_with::<Separate>(x)
}

/// [`ln`] with its multiply-adds computed the `A` way.
#[inline(always)]
pub fn ln_with<A: MulAdd>(x: f64) -> f64 {
    let (e, m) = reduce(x);
    ln_finish::<A>(e, (m - 1.0) / (m + 1.0))
}

/// [`ln_with`] of two arguments with one division between them (a divider is the
/// slowest unit of a vector core): s = (m − 1)/(m + 1) of each from one reciprocal of
/// the product of the denominators, each in [1.7, 2.5]. The quotients lose two roundings
/// more than a division would, a few ulp on the logarithm near 1 and less elsewhere.
#[inline(always)]
pub fn ln_pair_with<A: MulAdd>(x: f64, y: f64) -> (f64, f64) {
    let ((ex, mx), (ey, my)) = (reduce(x), reduce(y));
    let r = 1.0 / ((mx + 1.0) * (my + 1.0));
    let sx = (mx - 1.0) * ((my + 1.0) * r);
    let sy = (my - 1.0) * ((mx + 1.0) * r);
    (ln_finish::<A>(ex, sx), ln_finish::<A>(ey, sy))
}

/// x = 2^e m with m ∈ [√½, √2), both as floats.
#[inline(always)]
fn reduce(x: f64) -> (f64, f64) {
    let bits = x.to_bits();
    // The biased exponent as a float without an int-to-float conversion (which has no
    // vector form before AVX-512): 2^52 + k has k in its low mantissa bits.
    let biased = f64::from_bits((bits >> 52) | 0x4330_0000_0000_0000) - TWO52;
    let m = f64::from_bits((bits & 0x000f_ffff_ffff_ffff) | 0x3ff0_0000_0000_0000);
    // Fold m ∈ [1, 2) into [√½, √2).
    let big = m > std::f64::consts::SQRT_2;
    let m = if big { 0.5 * m } else { m };
    let e = biased - if big { 1022.0 } else { 1023.0 };
    (e, m)
}

/// e ln 2 + 2 atanh(s), s = (m − 1)/(m + 1).
#[inline(always)]
fn ln_finish<A: MulAdd>(e: f64, s: f64) -> f64 {
    let z = s * s;
    // 2 atanh(s) = 2s (1 + z P(z)) with P(z) = 1/3 + z/5 + z²/7 + …, |s| ≤ 0.1716,
    // z ≤ 0.0295. P is replaced by its degree-6 Chebyshev interpolant on [0, 0.0298]
    // (near-minimax; one degree below the truncated series of equal accuracy): its
    // error is below 1.7e-16 absolute, 5e-18 relative on the logarithm.
    let mut p = LN_P[0];
    for &c in &LN_P[1..] {
        p = A::mul_add(p, z, c);
    }
    let tail = 2.0 * s * z * p;
    // e·ln2_hi is exact (ln2_hi has 32 significant bits, |e| < 2^11).
    e * LN2_HI + A::mul_add(e, LN2_LO, 2.0 * s + tail)
}

/// e^y for |y| ≤ 700 (arguments beyond are clamped).
#[inline(always)]
pub fn exp(y: f64) -> f64 {
    exp_with::<Separate>(y)
}

/// [`exp`] with its multiply-adds computed the `A` way.
#[inline(always)]
pub fn exp_with<A: MulAdd>(y: f64) -> f64 {
    let y = y.clamp(-700.0, 700.0);
    // The rounding to an integer needs the product rounded first, so no fused form here.
    let t = y * INV_LN2 + ROUNDER;
    let k = t - ROUNDER;
    // k·ln2_hi is exact (|k| ≤ 1010).
    let r = A::mul_add(-k, LN2_LO, y - k * LN2_HI);
    // e^r, |r| ≤ 0.347, by its degree-11 Chebyshev interpolant on |r| ≤ 1.001 · ln 2 / 2
    // (near-minimax; the Taylor polynomial of equal accuracy has degree 12): relative
    // error below 1.4e-17 with the coefficients as rounded.
    let mut p = EXP_P[0];
    for &c in &EXP_P[1..] {
        p = A::mul_add(p, r, c);
    }
    // 2^k from t's low mantissa bits (2^51 + k, and 2^51 ≡ 0 mod 2^12): no float-to-int
    // conversion, so this vectorizes too.
    let scale = f64::from_bits(t.to_bits().wrapping_add(1023) << 52);
    p * scale
}

/// Whether `x` is a normal, positive, finite number (the domain of [`ln`]).
#[inline(always)]
pub fn is_normal_positive(x: f64) -> bool {
    (f64::MIN_POSITIVE..=f64::MAX).contains(&x)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ulps(a: f64, b: f64) -> f64 {
        ((a - b) / (b.abs() * f64::EPSILON)).abs()
    }

    #[test]
    fn ln_is_within_two_ulp_of_std() {
        let mut worst = 0.0f64;
        let mut x = 1e-300;
        while x < 1e300 {
            for f in [1.0, 1.000_000_1, 1.3, std::f64::consts::SQRT_2, 1.414_213_562_373_096, 1.9999] {
                let v = x * f;
                if (v - 1.0).abs() > 1e-3 {
                    worst = worst.max(ulps(ln(v), v.ln()));
                }
            }
            x *= 1.7;
        }
        assert!(worst <= 2.0, "worst {worst} ulp");
        assert_eq!(ln(1.0), 0.0);
        // Near 1 the absolute error stays at the ulp of the result's scale.
        for v in [1.0 + 1e-12, 1.0 - 1e-9, 1.0005] {
            assert!((ln(v) - v.ln()).abs() < 1e-16 * 4.0, "{v}");
        }
    }

    #[test]
    fn the_pair_is_within_four_ulp_of_std() {
        let mut worst = 0.0f64;
        let mut x = 1e-300;
        while x < 1e300 {
            for (f, g) in
                [(1.0, 1.3), (1.000_000_1, 1.9999), (std::f64::consts::SQRT_2, 1.0), (1.2, 1.414_213_562_373_096)]
            {
                let (a, b) = (x * f, x * g * 3.7);
                let (la, lb) = ln_pair_with::<Fused>(a, b);
                let (sa, sb) = ln_pair_with::<Separate>(a, b);
                for (got, v) in [(la, a), (lb, b), (sa, a), (sb, b)] {
                    if (v - 1.0).abs() > 1e-3 {
                        worst = worst.max(ulps(got, v.ln()));
                    }
                }
            }
            x *= 1.7;
        }
        assert!(worst <= 4.0, "worst {worst} ulp");
    }

    #[test]
    fn exp_is_within_two_ulp_of_std() {
        let mut worst = 0.0f64;
        let mut y = -700.0;
        while y <= 700.0 {
            worst = worst.max(ulps(exp(y), y.exp()));
            y += 0.013_7;
        }
        assert!(worst <= 2.0, "worst {worst} ulp");
        assert_eq!(exp(0.0), 1.0);
    }

    #[test]
    fn domain_check() {
        assert!(is_normal_positive(1e-300) && is_normal_positive(5.0));
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY, 1e-310] {
            assert!(!is_normal_positive(bad), "{bad}");
        }
    }
}
