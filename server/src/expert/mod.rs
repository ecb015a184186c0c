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
