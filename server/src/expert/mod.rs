//! Experts: what steering-wheel angle an expert would hold now.
//!
//! Owns the paper's features (`features`), the [`Expert`] trait, the
//! synthetic human drivers that stand in for the paper's expert recordings
//! (`driver`, `styles`; their planning in `corridor`, `planner`, `route`,
//! `path`) and the CNN expert run with tract (`cnn`).
//! Must not do I/O beyond loading a model file, nor know about sessions.

pub mod cnn;
pub mod corridor;
pub mod driver;
pub mod features;
pub mod noise;
pub mod path;
pub mod planner;
pub mod route;
pub mod styles;

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::sim::course::Course;
use crate::sim::plant::{PlantParams, PlantState};
use features::Features;

/// What an expert sees at a control tick.
#[derive(Debug, Clone, Copy)]
pub struct Observation<'a> {
    /// The course being driven.
    pub course: &'a Course,
    /// Physical parameters in force.
    pub params: &'a PlantParams,
    /// The plant at the start of the tick.
    pub state: &'a PlantState,
    /// This tick's seven features.
    pub features: &'a Features,
}

/// The speeds an expert was trained on, m/s: outside them its answers are
/// not validated, and the session says so (`Event::OutsideTrainedSpeed`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct SpeedRange {
    /// Lowest trained speed, m/s.
    pub min_mps: f64,
    /// Highest trained speed, m/s.
    pub max_mps: f64,
}

impl SpeedRange {
    /// How far past an end the speed must go to count as outside, m/s
    /// (0.5 km/h): a car cruising at an end does not flicker in and out.
    pub const HYSTERESIS_MPS: f64 = 0.5 / 3.6;

    /// Whether `speed_mps` is outside, given whether the last one was: out
    /// past an end by more than [`Self::HYSTERESIS_MPS`], back once within
    /// the ends.
    pub fn is_outside(&self, speed_mps: f64, was_outside: bool) -> bool {
        let margin = if was_outside {
            0.0
        } else {
            Self::HYSTERESIS_MPS
        };
        !(speed_mps >= self.min_mps - margin && speed_mps <= self.max_mps + margin)
    }
}

/// Why an expert could not answer.
#[derive(Debug, Clone, thiserror::Error)]
pub enum ExpertError {
    /// The model failed to run.
    #[error("expert model inference failed: {0}")]
    Inference(String),
    /// The model answered with a non-finite angle.
    #[error("expert model produced a non-finite angle ({0})")]
    NonFinite(f64),
}

/// Anything that says which steering-wheel angle an expert would hold.
pub trait Expert: Send {
    /// A short name for recordings ("cnn", "synthetic:d1", …).
    fn name(&self) -> String;
    /// Forget per-run state (start of a run, or a reset).
    fn reset(&mut self);
    /// The desired steering-wheel angle, rad, positive = left. Called once per tick.
    fn desired_wheel_angle_rad(&mut self, obs: &Observation<'_>) -> Result<f64, ExpertError>;
}

#[cfg(test)]
mod tests {
    use super::SpeedRange;

    /// Out once past an end by more than the hysteresis, back once within
    /// the ends (hand-picked speeds around 4 and 16 m/s).
    #[test]
    fn the_speed_range_has_hysteresis() {
        let r = SpeedRange {
            min_mps: 4.0,
            max_mps: 16.0,
        };
        let h = SpeedRange::HYSTERESIS_MPS;
        assert!(!r.is_outside(10.0, false));
        assert!(!r.is_outside(4.0 - 0.9 * h, false));
        assert!(r.is_outside(4.0 - 1.1 * h, false));
        assert!(r.is_outside(4.0 - 0.9 * h, true));
        assert!(!r.is_outside(4.0, true));
        assert!(!r.is_outside(16.0 + 0.9 * h, false));
        assert!(r.is_outside(16.0 + 1.1 * h, false));
        assert!(r.is_outside(16.05, true));
        assert!(!r.is_outside(15.99, true));
        assert!(r.is_outside(f64::NAN, false));
    }
}
