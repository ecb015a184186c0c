//! Batches of automated trials: how trial `i` of a batch is built (its
//! seed, speed profile, expert, pilot and guidance) and the batch's
//! aggregate metrics. Shared by `drivecoach run` and the server's
//! `POST /api/runs`, so both give the same trials for the same request.
//! Pure: no files, no threads; the callers record and schedule.

use std::sync::Arc;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::live::{Pilot, Session, SessionSetup, SpeedControl};
use super::metrics::TrialMetrics;
use super::trial::MAX_TRIAL_S;
use crate::dataset::mix_seed;
use crate::expert::cnn::{CnnExpert, CnnModel};
use crate::expert::driver::{DriverParams, HumanDriver};
use crate::expert::{Expert, ExpertError, styles};
use crate::guidance::{AuthorityMode, FadingParams, GuidanceConfig, GuidanceConfigError};
use crate::sim::course::Course;
use crate::sim::plant::PlantParams;
use crate::sim::speed_profile::{RandomProfileSpec, SpeedProfile, SpeedProfileError};

/// Who drives a trial.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum TrialMode {
    /// Hands off: the expert + PD guidance steer alone.
    Autopilot,
    /// A simulated trainee drives with guidance.
    Trainee,
    /// A synthetic expert drives without guidance.
    Demo,
}

impl TrialMode {
    /// The mode's name as recorded.
    pub fn name(self) -> &'static str {
        match self {
            TrialMode::Autopilot => "autopilot",
            TrialMode::Trainee => "trainee",
            TrialMode::Demo => "demo",
        }
    }
}

/// Guidance authority of trainee trials.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum GuidanceChoice {
    /// No guidance torque.
    Off,
    /// Full, constant authority.
    #[default]
    Fixed,
    /// Performance-based fading.
    Fading,
}

impl GuidanceChoice {
    /// Lower-case name for tables.
    pub fn name(self) -> &'static str {
        match self {
            Self::Off => "off",
            Self::Fixed => "fixed",
            Self::Fading => "fading",
        }
    }
}

/// The guidance of a trial: autopilot always gets full authority, a demo
/// none, a trainee what was chosen.
pub fn guidance_for(mode: TrialMode, choice: GuidanceChoice) -> GuidanceConfig {
    let mode = match (mode, choice) {
        (TrialMode::Autopilot, _) | (TrialMode::Trainee, GuidanceChoice::Fixed) => {
            AuthorityMode::Fixed { authority: 1.0 }
        }
        (TrialMode::Demo, _) | (TrialMode::Trainee, GuidanceChoice::Off) => AuthorityMode::Off,
        (TrialMode::Trainee, GuidanceChoice::Fading) => {
            AuthorityMode::Fading(FadingParams::default())
        }
    };
    GuidanceConfig {
        mode,
        ..GuidanceConfig::default()
    }
}

/// The speed of each trial.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum SpeedSpec {
    /// A smooth random profile in 15–60 km/h, drawn from the trial's seed.
    Random,
    /// One speed, km/h.
    Constant {
        /// Speed, km/h.
        kmh: f64,
    },
    /// An explicit profile.
    Profile {
        /// The profile.
        profile: SpeedProfile,
    },
}

impl SpeedSpec {
    /// The profile of a trial whose randomness comes from `rng`.
    pub fn profile(&self, rng: &mut ChaCha8Rng) -> Result<SpeedProfile, SpeedProfileError> {
        let p = match self {
            SpeedSpec::Random => {
                return Ok(SpeedProfile::random(
                    &RandomProfileSpec::default(),
                    MAX_TRIAL_S,
                    rng,
                ));
            }
            SpeedSpec::Constant { kmh } => SpeedProfile::Constant {
                speed_mps: kmh / 3.6,
            },
            SpeedSpec::Profile { profile } => profile.clone(),
        };
        p.validate()?;
        Ok(p)
    }
}

/// Where θd comes from.
#[derive(Debug, Clone)]
pub enum ExpertChoice {
    /// The CNN (shared plan; each trial gets its own runner).
    Cnn(Arc<CnnModel>),
    /// A synthetic expert driver.
    Synthetic(DriverParams),
}

impl ExpertChoice {
    /// `cnn` (needs `model`) or a synthetic expert `d1`…`d4`.
    pub fn by_name(name: &str, model: Option<&Arc<CnnModel>>) -> Option<Self> {
        match (name, model) {
            ("cnn", Some(m)) => Some(Self::Cnn(Arc::clone(m))),
            ("cnn", None) | ("novice", _) => None,
            _ => styles::by_name(name).map(Self::Synthetic),
        }
    }

    /// A fresh expert for one run seeded with `seed`.
    pub fn expert(&self, seed: u64) -> Result<Box<dyn Expert>, ExpertError> {
        Ok(match self {
            Self::Cnn(m) => Box::new(CnnExpert::new(m)?),
            Self::Synthetic(d) => Box::new(HumanDriver::new(d.clone(), seed)),
        })
    }
}

/// Why a trial could not be built.
#[derive(Debug, thiserror::Error)]
pub enum BatchError {
    /// The speed profile is invalid.
    #[error("speed: {0}")]
    Speed(#[from] SpeedProfileError),
    /// The expert could not start.
    #[error(transparent)]
    Expert(#[from] ExpertError),
    /// The guidance configuration is invalid.
    #[error(transparent)]
    Guidance(#[from] GuidanceConfigError),
}

/// Everything that defines a batch of trials.
#[derive(Debug, Clone)]
pub struct TrialPlan {
    /// Who drives.
    pub mode: TrialMode,
    /// The course.
    pub course: Course,
    /// Speed of each trial.
    pub speed: SpeedSpec,
    /// θd source.
    pub expert: ExpertChoice,
    /// The simulated driver of trainee and demo trials.
    pub driver: DriverParams,
    /// Guidance of trainee trials.
    pub guidance: GuidanceChoice,
    /// The batch's seed.
    pub seed: u64,
}

impl TrialPlan {
    /// The seed of trial `trial`.
    pub fn trial_seed(&self, trial: usize) -> u64 {
        mix_seed(self.seed, trial as u64)
    }

    /// The session of trial `trial`, at the start line.
    pub fn session(&self, trial: usize) -> Result<Session, BatchError> {
        let seed = self.trial_seed(trial);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let profile = self.speed.profile(&mut rng)?;
        let expert = self.expert.expert(seed)?;
        let parts = TrialParts {
            mode: self.mode,
            course: &self.course,
            plant: &PlantParams::default(),
            driver: &self.driver,
            guidance: self.guidance,
        };
        Ok(parts.session(profile, expert, seed)?)
    }
}

/// What the trials of a plan share beyond their seed, speed and expert
/// (this module's [`TrialPlan`] and the report's `session::plan`).
#[derive(Debug, Clone, Copy)]
pub struct TrialParts<'a> {
    /// Who drives.
    pub mode: TrialMode,
    /// The course.
    pub course: &'a Course,
    /// Physics.
    pub plant: &'a PlantParams,
    /// The simulated driver of trainee and demo trials.
    pub driver: &'a DriverParams,
    /// Guidance of trainee trials.
    pub guidance: GuidanceChoice,
}

impl TrialParts<'_> {
    /// The session of the trial with this seed, at the start line.
    pub fn session(
        &self,
        profile: SpeedProfile,
        expert: Box<dyn Expert>,
        seed: u64,
    ) -> Result<Session, GuidanceConfigError> {
        let pilot = match self.mode {
            TrialMode::Autopilot => Pilot::HandsOff,
            // The driver's own noise is decorrelated from a synthetic expert's.
            TrialMode::Trainee | TrialMode::Demo => {
                Pilot::Simulated(Box::new(HumanDriver::new(self.driver.clone(), seed ^ 1)))
            }
        };
        let setup = SessionSetup {
            mode: self.mode.name().to_owned(),
            course: self.course.clone(),
            plant: self.plant.clone(),
            guidance: guidance_for(self.mode, self.guidance),
            speed: SpeedControl::Profile { profile },
            seed,
        };
        Session::new(setup, expert, pilot)
    }
}

/// A batch's aggregate metrics (the bottom line of `drivecoach run`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct BatchSummary {
    /// Fraction of trials completed with no cone and no set entered.
    pub success_rate: f64,
    /// Trials that crossed the finish line.
    pub completed: usize,
    /// Trials completed cone-free.
    pub cone_free: usize,
    /// Mean peak |wheel angle|, deg.
    pub mean_peak_wheel_angle_deg: f64,
    /// Mean RMS steering rate, deg/s.
    pub mean_rms_steering_rate_degps: f64,
    /// Mean steering reversal rate, 1/min.
    pub mean_reversal_rate_per_min: f64,
    /// Mean peak |lateral acceleration|, m/s².
    pub mean_peak_lateral_accel_mps2: f64,
    /// Mean RMS error against the expert, deg.
    pub mean_rms_error_vs_expert_deg: f64,
    /// Cones hit over all trials.
    pub total_cones_hit: u32,
}

/// A clean trial: completed, no cone touched, no set area entered.
pub fn is_clean(m: &TrialMetrics) -> bool {
    m.completed && m.cones_hit == 0 && m.sets_entered == 0
}

/// Mean of the values, 0 for none.
pub fn mean(xs: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = xs.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    if n == 0 { 0.0 } else { s / n as f64 }
}

impl BatchSummary {
    /// Aggregate the trials' metrics.
    pub fn of<M: std::borrow::Borrow<TrialMetrics>>(trials: &[M]) -> Self {
        let trials: Vec<&TrialMetrics> = trials.iter().map(|m| m.borrow()).collect();
        let cone_free = trials.iter().filter(|m| is_clean(m)).count();
        let avg = |f: fn(&TrialMetrics) -> f64| mean(trials.iter().map(|m| f(m)));
        Self {
            success_rate: cone_free as f64 / trials.len().max(1) as f64,
            completed: trials.iter().filter(|m| m.completed).count(),
            cone_free,
            mean_peak_wheel_angle_deg: avg(|m| m.peak_wheel_angle_deg),
            mean_rms_steering_rate_degps: avg(|m| m.rms_steering_rate_degps),
            mean_reversal_rate_per_min: avg(|m| m.reversal_rate_per_min),
            mean_peak_lateral_accel_mps2: avg(|m| m.peak_lateral_accel_mps2),
            mean_rms_error_vs_expert_deg: avg(|m| m.rms_error_vs_expert_deg),
            total_cones_hit: trials.iter().map(|m| m.cones_hit).sum(),
        }
    }
}
