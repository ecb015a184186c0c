//! Every parameter of the guidance servo, as one serialisable value.
//!
//! `GuidanceConfig` is what a session writes into its recording ("every
//! parameter in force") and what the API accepts. It owns validation: a config
//! that `validate()` accepts keeps the safety envelope's guarantees; anything
//! else is rejected with the offending field, never silently repaired. It must
//! not hold state or know about sessions.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// No configuration may ask for more guidance torque than this, N·m. A desktop
/// force-feedback wheel peaks near 10 N·m; guidance above that can hurt a
/// wrist that is caught by surprise, whatever the operator types.
pub const TORQUE_MAX_CEILING_NM: f64 = 10.0;

/// No configuration may allow a faster torque slew than this, N·m/s
/// (≈ 1 N·m per 960 Hz substep: beyond it the limiter no longer smooths).
pub const SLEW_CEILING_NM_PER_S: f64 = 1000.0;

/// Longest allowed stale ramp-down, s: the watchdog's promise ("torque goes
/// to zero soon after input stops") must stay a short, bounded time.
pub const STALE_RAMP_CEILING_S: f64 = 1.0;

/// The complete guidance configuration.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct GuidanceConfig {
    /// How much of the PD torque reaches the wheel.
    pub mode: AuthorityMode,
    /// Gain schedule of the PD law.
    pub gains: GainSchedule,
    /// Smoothing of the 30 Hz target for the 960 Hz servo.
    pub reference: ReferenceFilterParams,
    /// Safety envelope, applied last to every output.
    pub envelope: EnvelopeParams,
}

/// Authority: the factor in τ = authority · (P e + D ė + feed-forward).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum AuthorityMode {
    /// No guidance torque (the envelope still ramps any torque out smoothly).
    Off,
    /// A constant authority in [0, 1]; 1 for autopilot.
    Fixed {
        /// The authority, in [0, 1].
        authority: f64,
    },
    /// Performance-based fading (see `guidance::authority`).
    Fading(FadingParams),
}

impl Default for AuthorityMode {
    /// Full authority: the paper's autopilot trials.
    fn default() -> Self {
        Self::Fixed { authority: 1.0 }
    }
}

/// Parameters of performance-based fading. Errors are wheel angles in
/// radians; the defaults are round numbers of degrees.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct FadingParams {
    /// RMS error at or below which authority falls to `authority_min`, rad
    /// (default 3°: about the resolution a trainee perceives on the rim).
    #[schemars(range(min = 0.0))]
    pub error_low_rad: f64,
    /// RMS error at or above which authority rises to `authority_max`, rad
    /// (default 12°: a clearly wrong line through a cone gate).
    #[schemars(range(min = 0.0))]
    pub error_high_rad: f64,
    /// Least authority, in [0, 1] (default 0.2: a good trainee still feels
    /// a hint of the expert instead of a sudden silence).
    #[schemars(range(min = 0.0, max = 1.0))]
    pub authority_min: f64,
    /// Largest authority, in [0, 1] (default 1).
    #[schemars(range(min = 0.0, max = 1.0))]
    pub authority_max: f64,
    /// Time constant of the exponentially weighted mean square error, s
    /// (default 2 s: about one lane change of the slalom).
    #[schemars(extend("exclusiveMinimum" = 0.0))]
    pub window_s: f64,
    /// Fastest rise of authority, 1/s (default 0.5: full help back within
    /// 2 s of losing the line).
    #[schemars(range(min = 0.0))]
    pub rise_per_s: f64,
    /// Fastest fall of authority, 1/s (default 0.1: help is withdrawn over
    /// ~8 s, slower than it returns, so fading is not felt as a jolt).
    #[schemars(range(min = 0.0))]
    pub fall_per_s: f64,
}

impl Default for FadingParams {
    fn default() -> Self {
        Self {
            error_low_rad: 3f64.to_radians(),
            error_high_rad: 12f64.to_radians(),
            authority_min: 0.2,
            authority_max: 1.0,
            window_s: 2.0,
            rise_per_s: 0.5,
            fall_per_s: 0.1,
        }
    }
}

/// Gain schedule: see `guidance::gains` for the formulas.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct GainSchedule {
    /// P at standstill, N·m/rad (default 40: Coulomb friction of 0.3 N·m can
    /// hold the wheel at most 0.3/40 rad = 0.43° off target).
    pub base_stiffness_nm_per_rad: f64,
    /// Extra P per unit of steady-state aligning stiffness K_al(v), so the
    /// servo stiffens with speed (default 5: the aligning torque the
    /// feed-forward misestimates by x % costs at most x/6 % of the target).
    pub align_stiffness_factor: f64,
    /// Target damping ratio of the closed loop (default 0.9).
    pub damping_ratio: f64,
    /// Fraction of the estimated aligning torque fed forward, in [0, 1]
    /// (default 1: cancel it, so tracking does not degrade with speed).
    pub align_feedforward: f64,
}

impl Default for GainSchedule {
    fn default() -> Self {
        Self {
            base_stiffness_nm_per_rad: 40.0,
            align_stiffness_factor: 5.0,
            damping_ratio: 0.9,
            align_feedforward: 1.0,
        }
    }
}

/// The reference filter that turns the 30 Hz target into a smooth θd, θ̇d.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct ReferenceFilterParams {
    /// Natural frequency of the critically damped filter, rad/s (default 20:
    /// the fastest that keeps a 30° step free of overshoot once the 3 N·m
    /// limit saturates the servo; 2 % settling of the filter itself after a
    /// step in 0.29 s; low-frequency lag 2/ω = 100 ms, plus half a tick for
    /// the input ramp).
    pub bandwidth_radps: f64,
}

impl Default for ReferenceFilterParams {
    fn default() -> Self {
        Self {
            bandwidth_radps: 20.0,
        }
    }
}

/// The safety envelope.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct EnvelopeParams {
    /// |τ| never exceeds this, N·m (default 3, DESIGN.md; ≤ 10).
    pub torque_max_nm: f64,
    /// |dτ/dt| never exceeds this, N·m/s (default 60: full scale in 50 ms,
    /// felt as a push rather than a knock, while the ~4 Hz servo keeps its
    /// small-signal behaviour; 0.0625 N·m per substep).
    pub slew_nm_per_s: f64,
    /// When stale, torque ramps from full scale to zero in this time, s
    /// (default 0.1; the zero is reached within max(this, τ_max/slew)).
    pub stale_ramp_s: f64,
    /// A target older than this many ticks counts as stale (default 3 =
    /// 100 ms at 30 Hz, the server watchdog's period).
    pub target_stale_after_ticks: u32,
}

impl Default for EnvelopeParams {
    fn default() -> Self {
        Self {
            torque_max_nm: 3.0,
            slew_nm_per_s: 60.0,
            stale_ramp_s: 0.1,
            target_stale_after_ticks: 3,
        }
    }
}

/// Why a configuration was rejected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GuidanceConfigError {
    /// A value is not finite or lies outside its range.
    #[error("{field} = {value} is outside [{min}, {max}]")]
    OutOfRange {
        /// Dotted path of the field.
        field: &'static str,
        /// The rejected value.
        value: f64,
        /// Least allowed value.
        min: f64,
        /// Largest allowed value.
        max: f64,
    },
    /// Two values contradict each other.
    #[error("{lower} = {lower_value} must be below {upper} = {upper_value}")]
    Order {
        /// The field that must be smaller.
        lower: &'static str,
        /// Its value.
        lower_value: f64,
        /// The field that must be larger.
        upper: &'static str,
        /// Its value.
        upper_value: f64,
    },
}

fn check(field: &'static str, value: f64, min: f64, max: f64) -> Result<(), GuidanceConfigError> {
    // NaN fails both comparisons, so it is rejected here too.
    if value >= min && value <= max && value.is_finite() {
        Ok(())
    } else {
        Err(GuidanceConfigError::OutOfRange {
            field,
            value,
            min,
            max,
        })
    }
}

fn strictly_below(
    lower: (&'static str, f64),
    upper: (&'static str, f64),
) -> Result<(), GuidanceConfigError> {
    if lower.1 < upper.1 {
        Ok(())
    } else {
        Err(GuidanceConfigError::Order {
            lower: lower.0,
            lower_value: lower.1,
            upper: upper.0,
            upper_value: upper.1,
        })
    }
}

impl AuthorityMode {
    /// Check ranges: authorities in [0, 1], positive times and rates.
    pub fn validate(&self) -> Result<(), GuidanceConfigError> {
        match self {
            Self::Off => Ok(()),
            Self::Fixed { authority } => check("mode.authority", *authority, 0.0, 1.0),
            Self::Fading(f) => {
                check("mode.error_low_rad", f.error_low_rad, 0.0, f64::MAX)?;
                check("mode.error_high_rad", f.error_high_rad, 0.0, f64::MAX)?;
                strictly_below(
                    ("mode.error_low_rad", f.error_low_rad),
                    ("mode.error_high_rad", f.error_high_rad),
                )?;
                check("mode.authority_min", f.authority_min, 0.0, 1.0)?;
                check("mode.authority_max", f.authority_max, 0.0, 1.0)?;
                if f.authority_min > f.authority_max {
                    return Err(GuidanceConfigError::Order {
                        lower: "mode.authority_min",
                        lower_value: f.authority_min,
                        upper: "mode.authority_max",
                        upper_value: f.authority_max,
                    });
                }
                check("mode.window_s", f.window_s, f64::MIN_POSITIVE, f64::MAX)?;
                check("mode.rise_per_s", f.rise_per_s, 0.0, f64::MAX)?;
                check("mode.fall_per_s", f.fall_per_s, 0.0, f64::MAX)
            }
        }
    }
}

impl GuidanceConfig {
    /// Check every field. Gains need only be finite and non-negative: the
    /// envelope keeps even absurd gains safe. Envelope limits have ceilings.
    pub fn validate(&self) -> Result<(), GuidanceConfigError> {
        self.mode.validate()?;
        let g = &self.gains;
        check(
            "gains.base_stiffness_nm_per_rad",
            g.base_stiffness_nm_per_rad,
            0.0,
            f64::MAX,
        )?;
        check(
            "gains.align_stiffness_factor",
            g.align_stiffness_factor,
            0.0,
            f64::MAX,
        )?;
        check("gains.damping_ratio", g.damping_ratio, 0.0, f64::MAX)?;
        check("gains.align_feedforward", g.align_feedforward, 0.0, 1.0)?;
        check(
            "reference.bandwidth_radps",
            self.reference.bandwidth_radps,
            f64::MIN_POSITIVE,
            f64::MAX,
        )?;
        let e = &self.envelope;
        check(
            "envelope.torque_max_nm",
            e.torque_max_nm,
            0.0,
            TORQUE_MAX_CEILING_NM,
        )?;
        check(
            "envelope.slew_nm_per_s",
            e.slew_nm_per_s,
            f64::MIN_POSITIVE,
            SLEW_CEILING_NM_PER_S,
        )?;
        check(
            "envelope.stale_ramp_s",
            e.stale_ramp_s,
            0.0,
            STALE_RAMP_CEILING_S,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_validate_and_bad_values_are_named() {
        assert_eq!(GuidanceConfig::default().validate(), Ok(()));
        let mut c = GuidanceConfig::default();
        c.gains.damping_ratio = f64::NAN;
        assert!(matches!(
            c.validate(),
            Err(GuidanceConfigError::OutOfRange {
                field: "gains.damping_ratio",
                ..
            })
        ));
        let mut c = GuidanceConfig::default();
        c.envelope.torque_max_nm = 11.0;
        assert!(c.validate().is_err());
        let c = GuidanceConfig {
            mode: AuthorityMode::Fading(FadingParams {
                error_low_rad: 0.3,
                error_high_rad: 0.2,
                ..FadingParams::default()
            }),
            ..GuidanceConfig::default()
        };
        assert!(matches!(
            c.validate(),
            Err(GuidanceConfigError::Order { .. })
        ));
    }

    #[test]
    fn config_round_trips_through_json() -> Result<(), serde_json::Error> {
        let c = GuidanceConfig {
            mode: AuthorityMode::Fading(FadingParams::default()),
            ..GuidanceConfig::default()
        };
        let text = serde_json::to_string(&c)?;
        assert!(text.contains("\"kind\":\"fading\""), "{text}");
        let back: GuidanceConfig = serde_json::from_str(&text)?;
        assert_eq!(back, c);
        let partial: GuidanceConfig = serde_json::from_str(r#"{"mode":{"kind":"off"}}"#)?;
        assert_eq!(partial.mode, AuthorityMode::Off);
        assert_eq!(partial.envelope, EnvelopeParams::default());
        Ok(())
    }
}
