//! A mean over independent units (learners, trainees) with its 95 %
//! confidence interval: the Student t interval `x̄ ± t₀.₉₇₅,ₙ₋₁ · s/√n`.
//!
//! Each unit contributes one number (a learner's mean over its runs of a
//! step), so runs of one learner, which are not independent, are never
//! counted as separate observations. A quantity with natural bounds (a
//! rate in [0, 1], a count ≥ 0) has its interval clipped to them. With one
//! unit there is no spread to estimate: the interval is the mean alone.
//!
//! Pure arithmetic; the t quantile comes from `statrs`.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use statrs::distribution::{ContinuousCDF, StudentsT};

/// Confidence level of every interval.
pub const CONFIDENCE: f64 = 0.95;

/// A mean with its confidence interval.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Estimate {
    /// The mean over units.
    pub mean: f64,
    /// Lower end of the 95 % interval.
    pub lo: f64,
    /// Upper end of the 95 % interval.
    pub hi: f64,
    /// Units averaged.
    pub n: usize,
}

/// The two-sided t quantile for `n` units (`n − 1` degrees of freedom);
/// `None` for fewer than two.
pub fn t_quantile(n: usize) -> Option<f64> {
    if n < 2 {
        return None;
    }
    let t = StudentsT::new(0.0, 1.0, (n - 1) as f64).ok()?;
    Some(t.inverse_cdf(0.5 + CONFIDENCE / 2.0))
}

impl Estimate {
    /// The mean of `xs` and its t interval, clipped to `[min, max]`. No
    /// values: all zero with `n = 0`.
    pub fn of(xs: &[f64], min: f64, max: f64) -> Self {
        let n = xs.len();
        if n == 0 {
            return Self {
                mean: 0.0,
                lo: 0.0,
                hi: 0.0,
                n,
            };
        }
        let mean = xs.iter().sum::<f64>() / n as f64;
        let half = t_quantile(n).map_or(0.0, |t| {
            let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
            t * (var / n as f64).sqrt()
        });
        Self {
            mean,
            lo: (mean - half).clamp(min, max),
            hi: (mean + half).clamp(min, max),
            n,
        }
    }

    /// A rate: clipped to [0, 1].
    pub fn rate(xs: &[f64]) -> Self {
        Self::of(xs, 0.0, 1.0)
    }

    /// A non-negative quantity.
    pub fn non_negative(xs: &[f64]) -> Self {
        Self::of(xs, 0.0, f64::INFINITY)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Table values of t₀.₉₇₅: 12.706 (1 df), 2.776 (4), 2.045 (29), 1.984 (99).
    #[test]
    fn quantiles_match_the_table() {
        for (n, t) in [(2, 12.706), (5, 2.776), (30, 2.045), (100, 1.984)] {
            let q = t_quantile(n).unwrap_or_else(|| panic!("n = {n}"));
            assert!((q - t).abs() < 5e-4, "n = {n}: {q}");
        }
        assert_eq!(t_quantile(1), None);
    }

    #[test]
    fn an_interval_by_hand() {
        // 1, 2, 3, 4, 5: mean 3, s² = 2.5, s/√n = √0.5; half = 2.776·0.7071.
        let e = Estimate::of(&[1.0, 2.0, 3.0, 4.0, 5.0], f64::NEG_INFINITY, f64::INFINITY);
        let half = t_quantile(5).unwrap_or_default() * 0.5f64.sqrt();
        assert!((e.mean - 3.0).abs() < 1e-12);
        assert!((e.lo - (3.0 - half)).abs() < 1e-12 && (e.hi - (3.0 + half)).abs() < 1e-12);
        assert!((half - 1.963).abs() < 1e-3);
        assert_eq!(e.n, 5);
    }

    #[test]
    fn bounds_clip_and_degenerate_cases_are_the_mean() {
        let e = Estimate::rate(&[0.0, 0.0, 1.0]);
        assert!(e.lo == 0.0 && e.hi == 1.0 && (e.mean - 1.0 / 3.0).abs() < 1e-12);
        let same = Estimate::rate(&[0.5; 4]);
        assert_eq!((same.lo, same.mean, same.hi), (0.5, 0.5, 0.5));
        let one = Estimate::non_negative(&[2.0]);
        assert_eq!((one.lo, one.mean, one.hi, one.n), (2.0, 2.0, 2.0, 1));
        assert_eq!(Estimate::rate(&[]).n, 0);
    }
}
