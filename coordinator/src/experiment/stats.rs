//! Summary statistics of repeated runs: mean, sample standard deviation, extremes and
//! the 95 % confidence interval of the mean from Student's t distribution.

/// The summary of one sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Summary {
    /// Sample size.
    pub n: usize,
    /// Mean (NaN for an empty sample).
    pub mean: f64,
    /// Sample standard deviation, divisor n − 1 (NaN for n < 2).
    pub std: f64,
    /// Smallest value.
    pub min: f64,
    /// Largest value.
    pub max: f64,
    /// Half-width of the 95 % confidence interval of the mean, t_{0.975, n−1} s / √n
    /// (NaN for n < 2).
    pub ci95: f64,
}

impl Summary {
    /// The summary of `values` (non-finite values are the caller's to exclude).
    pub fn of(values: &[f64]) -> Summary {
        let n = values.len();
        if n == 0 {
            return Summary { n, mean: f64::NAN, std: f64::NAN, min: f64::NAN, max: f64::NAN, ci95: f64::NAN };
        }
        let mean = values.iter().sum::<f64>() / n as f64;
        let min = values.iter().copied().fold(f64::INFINITY, f64::min);
        let max = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let (std, ci95) = if n < 2 {
            (f64::NAN, f64::NAN)
        } else {
            let var = values.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / (n - 1) as f64;
            let std = var.sqrt();
            (std, t_975(n - 1) * std / (n as f64).sqrt())
        };
        Summary { n, mean, std, min, max, ci95 }
    }

    /// Lower end of the 95 % interval.
    pub fn ci_low(&self) -> f64 {
        self.mean - self.ci95
    }

    /// Upper end of the 95 % interval.
    pub fn ci_high(&self) -> f64 {
        self.mean + self.ci95
    }
}

/// The 0.975 quantile of Student's t with `df` degrees of freedom (statrs); NaN for
/// `df` = 0.
pub fn t_975(df: usize) -> f64 {
    use statrs::distribution::{ContinuousCDF, StudentsT};
    StudentsT::new(0.0, 1.0, df as f64).map_or(f64::NAN, |t| t.inverse_cdf(0.975))
}

/// Least-squares line through (x, y): (slope, R²). R² is 1 for a constant y that the
/// line fits exactly, NaN with fewer than two distinct x.
pub fn linear_fit(x: &[f64], y: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let mx = x.iter().sum::<f64>() / n;
    let my = y.iter().sum::<f64>() / n;
    let sxx: f64 = x.iter().map(|a| (a - mx) * (a - mx)).sum();
    let sxy: f64 = x.iter().zip(y).map(|(a, b)| (a - mx) * (b - my)).sum();
    let syy: f64 = y.iter().map(|b| (b - my) * (b - my)).sum();
    if sxx == 0.0 {
        return (f64::NAN, f64::NAN);
    }
    let slope = sxy / sxx;
    let r2 = if syy == 0.0 { 1.0 } else { sxy * sxy / (sxx * syy) };
    (slope, r2)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol
    }

    #[test]
    fn summary_matches_hand_computed_values() {
        // 2, 4, 4, 4, 5, 5, 7, 9: mean 5, Σ(x − 5)² = 32, s² = 32/7, s = 2.13809.
        // CI: t_{0.975,7} = 2.364624, half-width 2.364624 × 2.13809 / √8 = 1.78749.
        let s = Summary::of(&[2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0]);
        assert_eq!(s.n, 8);
        assert_eq!(s.mean, 5.0);
        assert!(close(s.std, (32.0f64 / 7.0).sqrt(), 1e-12), "{}", s.std);
        assert!(close(s.std, 2.13809, 1e-5));
        assert_eq!((s.min, s.max), (2.0, 9.0));
        assert!(close(s.ci95, 1.78749, 1e-5), "{}", s.ci95);
        assert!(close(s.ci_low(), 3.21251, 1e-5) && close(s.ci_high(), 6.78749, 1e-5));

        // Two values 10 and 12: mean 11, s = √2, half-width t_{0.975,1} × √2 / √2.
        let s = Summary::of(&[10.0, 12.0]);
        assert!(close(s.ci95, 12.706204736, 1e-8), "{}", s.ci95);

        // One value: no spread, no interval.
        let s = Summary::of(&[3.5]);
        assert_eq!((s.n, s.mean, s.min, s.max), (1, 3.5, 3.5, 3.5));
        assert!(s.std.is_nan() && s.ci95.is_nan());
        assert!(Summary::of(&[]).mean.is_nan());
    }

    #[test]
    fn t_quantiles_are_student_t() {
        assert!(close(t_975(1), 12.706205, 1e-5), "{}", t_975(1));
        assert!(close(t_975(7), 2.364624, 1e-6), "{}", t_975(7));
        assert!(close(t_975(9), 2.262157, 1e-6), "{}", t_975(9));
        // t_{0.975,40} = 2.021075, t_{0.975,120} = 1.979930.
        assert!(close(t_975(40), 2.021075, 1e-4), "{}", t_975(40));
        assert!(close(t_975(120), 1.979930, 1e-4), "{}", t_975(120));
        assert!(t_975(0).is_nan());
    }

    #[test]
    fn linear_fit_of_a_line_and_of_noise() {
        let x = [1.0, 2.0, 3.0, 4.0];
        let (slope, r2) = linear_fit(&x, &[3.0, 5.0, 7.0, 9.0]);
        assert!(close(slope, 2.0, 1e-12) && close(r2, 1.0, 1e-12));
        // y = 1, 3, 2, 4: slope 0.8, r = 0.8.
        let (slope, r2) = linear_fit(&x, &[1.0, 3.0, 2.0, 4.0]);
        assert!(close(slope, 0.8, 1e-12) && close(r2, 0.64, 1e-12), "{slope} {r2}");
    }
}
