//! Planned paths of the synthetic drivers: a lateral position y(x) made of
//! straight segments joined by polynomial lane changes.
//!
//! A lane change from y₀ to y₁ over [x_a, x_b] follows y₀ + (y₁ − y₀)·s(u),
//! u = (x − x_a)/(x_b − x_a), with s the quintic 10u³ − 15u⁴ + 6u⁵ (zero
//! slope and curvature at both ends) or the septic 35u⁴ − 84u⁵ + 70u⁶ − 20u⁷
//! (zero jerk too; smoother at the ends, steeper in the middle). Pure.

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

/// One planned lane change.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LaneChange {
    /// Where it begins, m.
    pub x_start_m: f64,
    /// Where it ends, m.
    pub x_end_m: f64,
    /// Lateral position before, m.
    pub y_from_m: f64,
    /// Lateral position after, m.
    pub y_to_m: f64,
    /// Shape.
    pub shape: Polynomial,
}

/// A planned path: the start lateral position and lane changes in x order.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct PlannedPath {
    /// Lateral position before the first lane change, m.
    pub y_initial_m: f64,
    /// Lane changes, non-overlapping, in x order.
    pub changes: Vec<LaneChange>,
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

impl PlannedPath {
    /// The path at `x_m`.
    pub fn at(&self, x_m: f64) -> PathPoint {
        let mut y = self.y_initial_m;
        for c in &self.changes {
            if x_m < c.x_start_m {
                break;
            }
            let len = (c.x_end_m - c.x_start_m).max(f64::EPSILON);
            let (s, ds, dds) = c.shape.eval((x_m - c.x_start_m) / len);
            let h = c.y_to_m - c.y_from_m;
            if x_m < c.x_end_m {
                let slope = h * ds / len;
                let y2 = h * dds / (len * len);
                return PathPoint {
                    y_m: c.y_from_m + h * s,
                    slope,
                    curvature_per_m: y2 / (1.0 + slope * slope).powf(1.5),
                };
            }
            y = c.y_to_m;
        }
        PathPoint {
            y_m: y,
            slope: 0.0,
            curvature_per_m: 0.0,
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
    fn path_is_piecewise() {
        let path = PlannedPath {
            y_initial_m: 0.0,
            changes: vec![LaneChange {
                x_start_m: 10.0,
                x_end_m: 50.0,
                y_from_m: 0.0,
                y_to_m: 3.5,
                shape: Polynomial::Quintic,
            }],
        };
        assert_eq!(path.at(5.0).y_m, 0.0);
        assert!((path.at(30.0).y_m - 1.75).abs() < 1e-12);
        assert_eq!(path.at(60.0).y_m, 3.5);
        // Peak y'' = 5.7735·3.5/40² at u = 0.5 − 1/(2√3), where the slope is
        // 30u²(1−u)²·3.5/40; curvature = y''/(1 + y'²)^1.5.
        let u = 0.5 - 1.0 / (2.0 * 3f64.sqrt());
        let slope = 30.0 * u * u * (1.0 - u) * (1.0 - u) * 3.5 / 40.0;
        let expected = 5.773_502_7 * 3.5 / 1600.0 / (1.0 + slope * slope).powf(1.5);
        let k = path.at(10.0 + 40.0 * u).curvature_per_m;
        assert!((k - expected).abs() < 1e-7, "{k} vs {expected}");
    }
}
