//! J0, the Bessel function of the first kind of order 0.
//!
//! The model needs J0(x) for x = 2π f_D T_b, which stays well below the first zero
//! (2.4048…) at feasible speeds. On [0, 3] a Horner evaluation of the Maclaurin series
//! Σ (−1)^k (x²/4)^k / (k!)² with 14 terms is accurate to a few 1e-16 absolute (the
//! largest term is below 2.3, the truncation error below 2e-17) and costs 13 multiply-adds, far
//! less than the general-purpose algorithm; beyond 3 the `libm` port of the FreeBSD
//! implementation takes over. On [0, 1], where the seed's x stays at every speed up to
//! 20 m/s, 9 terms suffice ([`j0_short_with`]: the first term left out is below 3e-17).

use crate::fastmath::{MulAdd, Separate};

/// Coefficients (−1)^k / (k!)² of the series in y = x²/4, k = 0..=13.
const SERIES: [f64; 14] = {
    let mut c = [0.0; 14];
    let mut fact = 1.0f64;
    let mut k = 0;
    while k < 14 {
        if k > 0 {
            fact *= k as f64;
        }
        let sign = if k % 2 == 0 { 1.0 } else { -1.0 };
        c[k] = sign / (fact * fact);
        k += 1;
    }
    c
};

/// The largest |x| for which [`j0_series`] is accurate.
pub const SERIES_MAX: f64 = 3.0;

/// The largest |x| for which [`j0_short_with`] is accurate.
pub const SHORT_MAX: f64 = 1.0;

/// J0(x).
#[inline]
pub fn j0(x: f64) -> f64 {
    j0_with::<Separate>(x)
}

/// [`j0`] with the series' multiply-adds computed the `A` way.
#[inline]
pub fn j0_with<A: MulAdd>(x: f64) -> f64 {
    let ax = x.abs();
    if ax <= SERIES_MAX { j0_series_with::<A>(ax) } else { libm::j0(ax) }
}

/// J0(x) by its series: accurate for |x| ≤ [`SERIES_MAX`] only; branch-free.
#[inline(always)]
pub fn j0_series(x: f64) -> f64 {
    j0_series_with::<Separate>(x)
}

/// [`j0_series`] with its multiply-adds computed the `A` way.
#[inline(always)]
pub fn j0_series_with<A: MulAdd>(x: f64) -> f64 {
    j0_terms::<A, 14>(x)
}

/// J0(x) by the first 9 terms of its series: accurate for |x| ≤ [`SHORT_MAX`] only (the
/// series alternates and its terms fall there, so the error is below the first term left
/// out, (1/4)^9 / (9!)² < 3e-17); branch-free.
#[inline(always)]
pub fn j0_short_with<A: MulAdd>(x: f64) -> f64 {
    j0_terms::<A, 9>(x)
}

/// The series' first `TERMS` terms by Horner's rule in y = x²/4.
#[inline(always)]
fn j0_terms<A: MulAdd, const TERMS: usize>(x: f64) -> f64 {
    let y = 0.25 * x * x;
    let mut acc = SERIES[TERMS - 1];
    let mut k = TERMS - 1;
    while k > 0 {
        k -= 1;
        acc = A::mul_add(acc, y, SERIES[k]);
    }
    acc
}

#[cfg(test)]
mod tests {
    use super::{SHORT_MAX, j0, j0_series, j0_short_with};
    use crate::fastmath::Separate;

    /// Reference values (Abramowitz & Stegun Table 9.1; DLMF §10.21 for the zero).
    const TABLE: [(f64, f64); 10] = [
        (0.0, 1.0),
        (0.1, 0.997_501_562_066_040),
        (0.5, 0.938_469_807_240_813),
        (1.0, 0.765_197_686_557_966_6),
        (1.5, 0.511_827_671_735_918_1),
        (2.0, 0.223_890_779_141_235_7),
        (2.4, 0.002_507_683_297_243_813),
        (2.5, -0.048_383_776_468_197_99),
        (3.0, -0.260_051_954_901_933_4),
        (5.0, -0.177_596_771_314_338_3),
    ];

    #[test]
    fn matches_published_values() {
        for (x, want) in TABLE {
            let got = j0(x);
            assert!((got - want).abs() < 1e-14, "J0({x}) = {got:e}, want {want:e}");
            assert_eq!(j0(-x), got, "J0 is even");
        }
    }

    #[test]
    fn vanishes_at_its_first_zero() {
        let j01 = 2.404_825_557_695_773;
        assert!(j0(j01).abs() < 1e-15, "J0(j0,1) = {:e}", j0(j01));
        // Just either side the sign changes, with slope −J1(j0,1) ≈ −0.519147.
        let h = 1e-8;
        assert!((j0(j01 - h) - 0.519_147_497_289 * h).abs() < 1e-14);
        assert!((j0(j01 + h) + 0.519_147_497_289 * h).abs() < 1e-14);
    }

    #[test]
    fn series_agrees_with_libm_on_its_whole_range() {
        let mut worst = 0.0f64;
        for i in 0..=3000 {
            let x = i as f64 * 1e-3;
            worst = worst.max((j0(x) - libm::j0(x)).abs());
        }
        assert!(worst < 1e-14, "worst difference {worst:e}");
    }

    #[test]
    fn the_short_series_is_the_long_one_up_to_its_bound() {
        let mut worst = 0.0f64;
        for i in 0..=1000 {
            let x = i as f64 * 1e-3 * SHORT_MAX;
            worst = worst.max((j0_short_with::<Separate>(x) - j0_series(x)).abs());
        }
        assert!(worst <= 2e-16, "worst difference {worst:e}");
        // Beyond it the terms left out count.
        let far = (j0_short_with::<Separate>(3.0) - j0_series(3.0)).abs();
        assert!(far > 1e-9, "at 3: {far:e}");
    }
}
