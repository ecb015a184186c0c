//! Means with 95 % confidence intervals, for comparing tests across
//! trainees, groups of trainees and simulated learners.
//!
//! The interval is Student's t: `mean ± t₀.₉₇₅(n − 1) · s / √n`, `s` the
//! sample standard deviation. One value has no spread to estimate: its
//! interval is the value itself, and says so with `n = 1`.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// A mean and its 95 % confidence interval.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct MeanCi {
    /// The mean.
    pub mean: f64,
    /// Lower end of the 95 % interval.
    pub lo: f64,
    /// Upper end of the 95 % interval.
    pub hi: f64,
    /// How many values.
    pub n: u32,
}

/// t₀.₉₇₅ for 1–30 degrees of freedom.
const T975: [f64; 30] = [
    12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160,
    2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056,
    2.052, 2.048, 2.045, 2.042,
];

/// The 0.975 quantile of Student's t with `df` degrees of freedom: the
/// table up to 30, then the Cornish–Fisher expansion around the normal
/// quantile (error < 1e-4 from 30 on).
pub fn t975(df: u32) -> f64 {
    match df {
        0 => f64::INFINITY,
        1..=30 => T975[df as usize - 1],
        _ => {
            let z: f64 = 1.959_963_984_540_054;
            let n = f64::from(df);
            z + (z.powi(3) + z) / (4.0 * n)
                + (5.0 * z.powi(5) + 16.0 * z.powi(3) + 3.0 * z) / (96.0 * n * n)
                + (3.0 * z.powi(7) + 19.0 * z.powi(5) + 17.0 * z.powi(3) - 15.0 * z)
                    / (384.0 * n.powi(3))
        }
    }
}

impl MeanCi {
    /// Of the finite values among `xs`; `None` when there are none.
    pub fn of(xs: impl IntoIterator<Item = f64>) -> Option<Self> {
        let v: Vec<f64> = xs.into_iter().filter(|x| x.is_finite()).collect();
        let n = v.len();
        if n == 0 {
            return None;
        }
        let mean = v.iter().sum::<f64>() / n as f64;
        if n == 1 {
            return Some(Self {
                mean,
                lo: mean,
                hi: mean,
                n: 1,
            });
        }
        let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
        let half = t975(n as u32 - 1) * (var / n as f64).sqrt();
        Some(Self {
            mean,
            lo: mean - half,
            hi: mean + half,
            n: n as u32,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn t_quantiles_match_published_tables() {
        // Published two-sided 95 % critical values.
        for (df, t) in [
            (1, 12.706),
            (10, 2.228),
            (40, 2.021),
            (60, 2.000),
            (120, 1.980),
        ] {
            assert!((t975(df) - t).abs() < 1.5e-3, "df {df}: {}", t975(df));
        }
        assert!((t975(100_000) - 1.95996).abs() < 1e-4);
    }

    #[test]
    fn interval_of_a_small_sample_by_hand() {
        // 1, 2, 3, 4: mean 2.5, s² = 5/3, half-width 3.182 · √(5/12).
        let m = MeanCi::of([1.0, 2.0, 3.0, 4.0, f64::NAN]).unwrap_or_else(|| panic!("none"));
        let half = 3.182 * (5.0f64 / 12.0).sqrt();
        assert_eq!(m.n, 4);
        assert!((m.mean - 2.5).abs() < 1e-12);
        assert!((m.hi - (2.5 + half)).abs() < 1e-12 && (m.lo - (2.5 - half)).abs() < 1e-12);
        assert_eq!(MeanCi::of([7.0]).map(|m| (m.lo, m.hi)), Some((7.0, 7.0)));
        assert_eq!(MeanCi::of([]), None);
    }
}
