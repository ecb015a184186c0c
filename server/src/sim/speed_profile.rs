//! Speed profiles: what the (simulated) right foot asks for over a run.
//!
//! A profile maps time since the start of a run to a target speed. Random
//! profiles are drawn from a seeded RNG passed in: knots every few seconds at
//! speeds inside the allowed band, joined by smoothstep segments (C¹, and a
//! convex blend of two in-band speeds never leaves the band). A series is a
//! user-given list of (time, speed) points joined the same way.

use rand::Rng;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// Lowest speed of the paper's trials, m/s (15 km/h).
pub const MIN_TRIAL_SPEED_MPS: f64 = 15.0 / 3.6;
/// Highest speed of the paper's trials, m/s (60 km/h).
pub const MAX_TRIAL_SPEED_MPS: f64 = 60.0 / 3.6;

/// How to draw random profiles.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RandomProfileSpec {
    /// Lowest target speed, m/s.
    pub min_mps: f64,
    /// Highest target speed, m/s.
    pub max_mps: f64,
    /// Shortest time between knots, s.
    pub min_knot_interval_s: f64,
    /// Longest time between knots, s.
    pub max_knot_interval_s: f64,
    /// Successive knots differ by at least this much, m/s, so the speed
    /// really changes within a run.
    pub min_change_mps: f64,
}

impl Default for RandomProfileSpec {
    fn default() -> Self {
        Self {
            min_mps: MIN_TRIAL_SPEED_MPS,
            max_mps: MAX_TRIAL_SPEED_MPS,
            min_knot_interval_s: 3.0,
            max_knot_interval_s: 7.0,
            min_change_mps: 2.0,
        }
    }
}

/// A target speed over time.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum SpeedProfile {
    /// One speed throughout.
    Constant {
        /// Target speed, m/s, at most 150 km/h.
        #[schemars(range(min = 0.0, max = MAX_TARGET_SPEED_MPS))]
        speed_mps: f64,
    },
    /// Knots joined by smoothstep segments; held after the last knot.
    Knots {
        /// Knot times, s, strictly increasing, starting at 0.
        #[schemars(length(min = 1))]
        times_s: Vec<f64>,
        /// Speed at each knot, m/s, at most 150 km/h (as many as times).
        #[schemars(
            length(min = 1),
            extend("items" = { "type": "number", "minimum": 0.0, "maximum": MAX_TARGET_SPEED_MPS })
        )]
        speeds_mps: Vec<f64>,
    },
}

/// Why a profile is refused.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum SpeedProfileError {
    /// Times and speeds differ in length or are empty.
    #[error(
        "speed profile needs as many times as speeds and at least one point (got {times} times, {speeds} speeds)"
    )]
    Shape {
        /// Count of times.
        times: usize,
        /// Count of speeds.
        speeds: usize,
    },
    /// A value is not finite or negative, or times do not increase.
    #[error("speed profile point {index}: {reason}")]
    Point {
        /// Index of the point.
        index: usize,
        /// What is wrong.
        reason: &'static str,
    },
}

impl SpeedProfile {
    /// Draw a random profile long enough for `duration_s`.
    pub fn random(spec: &RandomProfileSpec, duration_s: f64, rng: &mut impl Rng) -> Self {
        let span = (spec.max_mps - spec.min_mps).max(0.0);
        let mut times_s = vec![0.0];
        let mut speeds_mps = vec![spec.min_mps + span * rng.random::<f64>()];
        let mut t = 0.0;
        while t < duration_s {
            t += spec.min_knot_interval_s
                + (spec.max_knot_interval_s - spec.min_knot_interval_s).max(0.0)
                    * rng.random::<f64>();
            let previous = speeds_mps.last().copied().unwrap_or(spec.min_mps);
            let mut next = spec.min_mps + span * rng.random::<f64>();
            // Redraw (bounded) until the change is noticeable.
            for _ in 0..8 {
                if (next - previous).abs() >= spec.min_change_mps.min(span / 2.0) {
                    break;
                }
                next = spec.min_mps + span * rng.random::<f64>();
            }
            times_s.push(t);
            speeds_mps.push(next);
        }
        Self::Knots {
            times_s,
            speeds_mps,
        }
    }

    /// Check a user-given profile.
    pub fn validate(&self) -> Result<(), SpeedProfileError> {
        match self {
            Self::Constant { speed_mps } => check_speed(0, *speed_mps),
            Self::Knots {
                times_s,
                speeds_mps,
            } => {
                if times_s.len() != speeds_mps.len() || times_s.is_empty() {
                    return Err(SpeedProfileError::Shape {
                        times: times_s.len(),
                        speeds: speeds_mps.len(),
                    });
                }
                for (i, (&t, &v)) in times_s.iter().zip(speeds_mps).enumerate() {
                    check_speed(i, v)?;
                    if !t.is_finite() {
                        return Err(SpeedProfileError::Point {
                            index: i,
                            reason: "time is not finite",
                        });
                    }
                    if i > 0 && t <= times_s[i - 1] {
                        return Err(SpeedProfileError::Point {
                            index: i,
                            reason: "times must increase",
                        });
                    }
                }
                Ok(())
            }
        }
    }

    /// The target speed at `t_s`, m/s.
    pub fn speed_at(&self, t_s: f64) -> f64 {
        match self {
            Self::Constant { speed_mps } => *speed_mps,
            Self::Knots {
                times_s,
                speeds_mps,
            } => {
                let i = times_s.partition_point(|&k| k <= t_s);
                match (i.checked_sub(1), times_s.get(i)) {
                    (None, _) => speeds_mps.first().copied().unwrap_or(0.0),
                    (Some(last), None) => speeds_mps.get(last).copied().unwrap_or(0.0),
                    (Some(a), Some(&tb)) => {
                        let (ta, va, vb) = (times_s[a], speeds_mps[a], speeds_mps[i]);
                        let u = ((t_s - ta) / (tb - ta)).clamp(0.0, 1.0);
                        let s = u * u * (3.0 - 2.0 * u);
                        va + (vb - va) * s
                    }
                }
            }
        }
    }

    /// The speed at the start (the car starts rolling at it).
    pub fn initial_speed_mps(&self) -> f64 {
        self.speed_at(0.0)
    }
}

/// Highest target speed a profile may ask for, m/s (150 km/h: well above
/// what any cone course is driven at; beyond it the simulation is not a
/// car any more).
pub const MAX_TARGET_SPEED_MPS: f64 = 150.0 / 3.6;

fn check_speed(index: usize, v: f64) -> Result<(), SpeedProfileError> {
    if !v.is_finite() {
        return Err(SpeedProfileError::Point {
            index,
            reason: "speed is not finite",
        });
    }
    if v < 0.0 {
        return Err(SpeedProfileError::Point {
            index,
            reason: "speed is negative",
        });
    }
    if v > MAX_TARGET_SPEED_MPS {
        return Err(SpeedProfileError::Point {
            index,
            reason: "speed is above 150 km/h",
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn random_profiles_stay_in_band_and_change() {
        let spec = RandomProfileSpec::default();
        for seed in 0..50 {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            let p = SpeedProfile::random(&spec, 60.0, &mut rng);
            let samples: Vec<f64> = (0..600).map(|k| p.speed_at(k as f64 * 0.1)).collect();
            let lo = samples.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = samples.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            assert!(lo >= spec.min_mps - 1e-12 && hi <= spec.max_mps + 1e-12);
            assert!(
                hi - lo >= 1.0,
                "seed {seed}: speed should vary within a run"
            );
        }
    }

    #[test]
    fn knots_interpolate_smoothly_and_validate() {
        let p = SpeedProfile::Knots {
            times_s: vec![0.0, 10.0],
            speeds_mps: vec![5.0, 15.0],
        };
        assert_eq!(p.speed_at(-1.0), 5.0);
        assert_eq!(p.speed_at(5.0), 10.0, "smoothstep midpoint");
        assert_eq!(p.speed_at(20.0), 15.0);
        assert!(p.validate().is_ok());
        let bad = SpeedProfile::Knots {
            times_s: vec![0.0, 0.0],
            speeds_mps: vec![5.0, 6.0],
        };
        assert_eq!(
            bad.validate(),
            Err(SpeedProfileError::Point {
                index: 1,
                reason: "times must increase"
            })
        );
        let nan = SpeedProfile::Constant {
            speed_mps: f64::NAN,
        };
        assert!(nan.validate().is_err());
    }
}
