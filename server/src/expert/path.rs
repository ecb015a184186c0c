//! Planned paths of the synthetic drivers: a lateral position y(x) sampled
//! on the planner's stations ([`SampledPath`]), and the lane-change shapes
//! ([`Polynomial`]) that name a driver's smoothness.
//!
//! The shapes: a lane change from y₀ to y₁ over [x_a, x_b] along
//! y₀ + (y₁ − y₀)·s(u), u = (x − x_a)/(x_b − x_a), with s the quintic
//! 10u³ − 15u⁴ + 6u⁵ (zero slope and curvature at both ends) or the septic
//! 35u⁴ − 84u⁵ + 70u⁶ − 20u⁷ (zero jerk too). The planner no longer draws
//! these curves; a driver's shape chooses how much its QP weighs the
//! curvature rate (`expert::styles`). Pure.

use serde::{Deserialize, Serialize};

/// The shape of a lane change.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Polynomial {
    /// Fifth order, minimum jerk.
    Quintic,
    /// Seventh order, zero jerk at the ends.
    Septic,
}

impl Polynomial {
    /// s(u), s'(u), s''(u) for u in [0, 1] (clamped outside).
    pub fn eval(self, u: f64) -> (f64, f64, f64) {
        if u <= 0.0 {
            return (0.0, 0.0, 0.0);
        }
        if u >= 1.0 {
            return (1.0, 0.0, 0.0);
        }
        let u2 = u * u;
        let u3 = u2 * u;
        match self {
            Self::Quintic => (
                u3 * (10.0 - 15.0 * u + 6.0 * u2),
                u2 * (30.0 - 60.0 * u + 30.0 * u2),
                u * (60.0 - 180.0 * u + 120.0 * u2),
            ),
            Self::Septic => {
                let u4 = u2 * u2;
                (
                    u4 * (35.0 - 84.0 * u + 70.0 * u2 - 20.0 * u3),
                    u3 * (140.0 - 420.0 * u + 420.0 * u2 - 140.0 * u3),
                    u2 * (420.0 - 1680.0 * u + 2100.0 * u2 - 840.0 * u3),
                )
            }
        }
    }

    /// Largest |s''| over [0, 1]: 10/√3 for the quintic, 84·√5/25 for the septic.
    pub fn peak_second_derivative(self) -> f64 {
        match self {
            Self::Quintic => 10.0 / 3f64.sqrt(),
            Self::Septic => 84.0 * 5f64.sqrt() / 25.0,
        }
    }
}

/// Path point: lateral position, slope dy/dx and curvature (of the graph).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathPoint {
    /// y, m.
    pub y_m: f64,
    /// dy/dx.
    pub slope: f64,
    /// Signed curvature, 1/m (left positive).
    pub curvature_per_m: f64,
}

/// A planned path sampled at stations `x0 + k·h` (the planner's output):
/// y between stations is the cubic Hermite interpolant of the samples and
/// their central-difference slopes; slope and curvature are interpolated
/// linearly. Before the first station and past the last the path goes on
/// straight along its end slope.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SampledPath {
    x0_m: f64,
    h_m: f64,
    y_m: Vec<f64>,
    slope: Vec<f64>,
    curvature_per_m: Vec<f64>,
}

impl SampledPath {
    /// The path through `y_m[k]` at `x0_m + k·h_m` (`h_m` > 0).
    pub fn new(x0_m: f64, h_m: f64, y_m: Vec<f64>) -> Self {
        let n = y_m.len();
        let at = |k: usize| y_m.get(k).copied().unwrap_or(0.0);
        let slope: Vec<f64> = (0..n)
            .map(|k| match k {
                _ if n < 2 => 0.0,
                0 => (at(1) - at(0)) / h_m,
                k if k + 1 == n => (at(k) - at(k - 1)) / h_m,
                k => (at(k + 1) - at(k - 1)) / (2.0 * h_m),
            })
            .collect();
        let curvature_per_m = (0..n)
            .map(|k| {
                if k == 0 || k + 1 >= n {
                    return 0.0;
                }
                let y2 = (at(k - 1) - 2.0 * at(k) + at(k + 1)) / (h_m * h_m);
                let s = slope[k];
                y2 / (1.0 + s * s).powf(1.5)
            })
            .collect();
        Self {
            x0_m,
            h_m,
            y_m,
            slope,
            curvature_per_m,
        }
    }

    /// A straight path at `y_m` (before any plan exists).
    pub fn straight(y_m: f64) -> Self {
        Self::new(0.0, 1.0, vec![y_m, y_m])
    }

    /// The samples: (x, y) of each station.
    pub fn samples(&self) -> impl Iterator<Item = (f64, f64)> + '_ {
        self.y_m
            .iter()
            .enumerate()
            .map(|(k, &y)| (self.x0_m + k as f64 * self.h_m, y))
    }

    /// Where the samples end, m.
    pub fn x_end_m(&self) -> f64 {
        self.x0_m + self.y_m.len().saturating_sub(1) as f64 * self.h_m
    }

    /// The path at `x_m`.
    pub fn at(&self, x_m: f64) -> PathPoint {
        let n = self.y_m.len();
        let (Some(&y_first), Some(&y_last)) = (self.y_m.first(), self.y_m.last()) else {
            return PathPoint {
                y_m: 0.0,
                slope: 0.0,
                curvature_per_m: 0.0,
            };
        };
        let u = (x_m - self.x0_m) / self.h_m;
        let straight = |y: f64, s: f64, dx: f64| PathPoint {
            y_m: y + s * dx,
            slope: s,
            curvature_per_m: 0.0,
        };
        if u <= 0.0 || n < 2 {
            return straight(y_first, self.slope[0], x_m - self.x0_m);
        }
        if u >= (n - 1) as f64 {
            return straight(y_last, self.slope[n - 1], x_m - self.x_end_m());
        }
        let k = (u.floor() as usize).min(n - 2);
        let t = u - k as f64;
        let (y0, y1) = (self.y_m[k], self.y_m[k + 1]);
        let (m0, m1) = (self.slope[k] * self.h_m, self.slope[k + 1] * self.h_m);
        let (t2, t3) = (t * t, t * t * t);
        let y = (2.0 * t3 - 3.0 * t2 + 1.0) * y0
            + (t3 - 2.0 * t2 + t) * m0
            + (-2.0 * t3 + 3.0 * t2) * y1
            + (t3 - t2) * m1;
        let lerp = |v: &[f64]| v[k] + t * (v[k + 1] - v[k]);
        PathPoint {
            y_m: y,
            slope: lerp(&self.slope),
            curvature_per_m: lerp(&self.curvature_per_m),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn polynomials_meet_their_boundary_conditions_and_peaks() {
        for p in [Polynomial::Quintic, Polynomial::Septic] {
            let eps = 1e-6;
            let (s0, d0, a0) = p.eval(eps);
            let (s1, d1, a1) = p.eval(1.0 - eps);
            assert!(s0 < 1e-9 && d0 < 1e-6 && a0.abs() < 1e-3);
            assert!((s1 - 1.0).abs() < 1e-9 && d1 < 1e-6 && a1.abs() < 1e-3);
            assert!((p.eval(0.5).0 - 0.5).abs() < 1e-12, "symmetric");
            let peak = (1..10_000)
                .map(|k| p.eval(k as f64 / 10_000.0).2.abs())
                .fold(0.0, f64::max);
            assert!(
                (peak - p.peak_second_derivative()).abs() < 1e-3,
                "{p:?}: {peak}"
            );
            // s' is the derivative of s (central difference).
            let h = 1e-5;
            let num = (p.eval(0.3 + h).0 - p.eval(0.3 - h).0) / (2.0 * h);
            assert!((num - p.eval(0.3).1).abs() < 1e-6);
        }
    }

    #[test]
    fn sampled_path_interpolates_a_parabola() {
        // y = 0.01·x² sampled every 0.5 m: slope 0.02·x, y'' = 0.02.
        let y: Vec<f64> = (0..41).map(|k| 0.01 * (0.5 * k as f64).powi(2)).collect();
        let path = SampledPath::new(0.0, 0.5, y);
        let p = path.at(7.25);
        assert!((p.y_m - 0.01 * 7.25 * 7.25).abs() < 1e-3, "{}", p.y_m);
        assert!((p.slope - 0.145).abs() < 1e-9, "{}", p.slope);
        let expected = 0.02 / (1.0 + 0.145f64 * 0.145).powf(1.5);
        assert!((p.curvature_per_m - expected).abs() < 1e-4);
        // Straight on past the end, along the end slope.
        let end = path.at(25.0);
        assert!((end.slope - path.at(20.0).slope).abs() < 1e-12);
        assert_eq!(end.curvature_per_m, 0.0);
    }
}
