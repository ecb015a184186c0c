//! Request bodies that describe a session (`POST /api/sessions`) and how
//! they resolve into a [`Session`]: course by name or inline, guidance,
//! speed, expert, seed — validated, with the defaults of each mode, and
//! the resolved settings that are stored with the session.

use std::sync::Arc;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::config::MAX_NAME_CHARS;
use super::error::ApiError;
use crate::expert::cnn::CnnModel;
use crate::expert::driver::HumanDriver;
use crate::expert::styles;
use crate::guidance::{AuthorityMode, FadingParams, GuidanceConfig};
use crate::session::batch::{ExpertChoice, GuidanceChoice, SpeedSpec, TrialMode};
use crate::session::live::{Pilot, Session, SessionSetup, SpeedControl};
use crate::sim::course::{BUILTIN_COURSES, Course};
use crate::sim::plant::PlantParams;

/// A course: a built-in name or an inline course object.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(untagged)]
pub enum CourseChoice {
    /// `slalom`, `iso3888-1`, `iso3888-2`.
    Name(String),
    /// A whole course (validated).
    Inline(Box<Course>),
}

impl CourseChoice {
    /// The course and the name it is listed under.
    pub fn resolve(choice: Option<&CourseChoice>) -> Result<(Course, String), ApiError> {
        match choice {
            None => Course::default_slalom()
                .map(|c| (c, "slalom".to_owned()))
                .map_err(ApiError::internal),
            Some(CourseChoice::Name(name)) => match Course::builtin(name) {
                Some(c) => Ok((c.map_err(ApiError::internal)?, name.clone())),
                None => Err(ApiError::BadRequest(format!(
                    "unknown course `{}`; built-in: {}",
                    name.chars().take(40).collect::<String>(),
                    BUILTIN_COURSES.map(|(n, _)| n).join(", ")
                ))),
            },
            Some(CourseChoice::Inline(c)) => {
                c.validate()
                    .map_err(|e| ApiError::BadRequest(format!("course: {e}")))?;
                Ok(((**c).clone(), format!("inline:{}", c.name)))
            }
        }
    }
}

/// Guidance of a session.
#[derive(Debug, Clone, Default, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct GuidanceSettings {
    /// `off`, `fixed` or `fading` (default: `fixed` for trainee and
    /// autopilot; a demo is always `off`).
    #[serde(default)]
    pub mode: Option<GuidanceChoice>,
    /// Authority of `fixed`, in [0, 1] (default 1).
    #[serde(default)]
    pub authority: Option<f64>,
    /// Parameters of `fading` (default: the documented defaults).
    #[serde(default)]
    pub fading: Option<FadingParams>,
}

/// Speed of a live session.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum SpeedSettings {
    /// Throttle and brake from the driver.
    Pedals {
        /// Speed at the start, m/s (default 0).
        #[serde(default)]
        initial_speed_mps: f64,
    },
    /// Cruise control at one speed, km/h.
    Constant {
        /// km/h.
        kmh: f64,
    },
    /// A smooth random 15–60 km/h profile.
    Random {
        /// Seed of the profile (default: the session's seed).
        #[serde(default)]
        seed: Option<u64>,
    },
}

/// Session mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum LiveMode {
    /// A person drives with guidance.
    Trainee,
    /// CNN (or synthetic expert) + PD steer alone.
    Autopilot,
    /// A synthetic expert drives, no guidance.
    Demo,
}

impl LiveMode {
    /// Name as stored.
    pub fn name(self) -> &'static str {
        match self {
            LiveMode::Trainee => "trainee",
            LiveMode::Autopilot => "autopilot",
            LiveMode::Demo => "demo",
        }
    }
}

/// `POST /api/sessions`.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct CreateSession {
    /// Who drives.
    pub mode: LiveMode,
    /// The trainee (default: the caller; trainees may only name themselves).
    #[serde(default)]
    pub trainee: Option<String>,
    /// Course (default `slalom`).
    #[serde(default)]
    pub course: Option<CourseChoice>,
    /// Guidance.
    #[serde(default)]
    pub guidance: Option<GuidanceSettings>,
    /// Speed (default: pedals for trainee, a random profile otherwise).
    #[serde(default)]
    pub speed: Option<SpeedSettings>,
    /// θd source: `cnn` (default when the server has a model) or `d1`…`d4`.
    #[serde(default)]
    pub expert: Option<String>,
    /// Who drives a demo: `d1`…`d4` (default `d1`).
    #[serde(default)]
    pub driver: Option<String>,
    /// Seed of the session's randomness (default: random).
    #[serde(default)]
    pub seed: Option<u64>,
}

/// A resolved session.
pub struct Resolved {
    /// The session at the start line.
    pub session: Session,
    /// The trainee.
    pub trainee: String,
    /// Course name.
    pub course: String,
    /// Whether a person steers.
    pub expects_input: bool,
    /// The settings in force, as stored.
    pub settings: serde_json::Value,
}

/// Check a person's name: 1–64 characters, no control characters.
pub fn check_name(what: &str, name: &str) -> Result<(), ApiError> {
    let n = name.chars().count();
    if n == 0 || n > MAX_NAME_CHARS || name.chars().any(char::is_control) {
        return Err(ApiError::BadRequest(format!(
            "{what} must have 1 to {MAX_NAME_CHARS} printable characters"
        )));
    }
    Ok(())
}

/// The θd source by name (default: the CNN if loaded, else `d1`).
pub fn expert_choice(
    name: Option<&str>,
    model: Option<&Arc<CnnModel>>,
) -> Result<(ExpertChoice, String), ApiError> {
    let name = name.unwrap_or(if model.is_some() { "cnn" } else { "d1" });
    match ExpertChoice::by_name(name, model) {
        Some(c) => Ok((c, name.to_owned())),
        None if name == "cnn" => Err(ApiError::BadRequest(
            "expert `cnn`: this server runs without a model (--model); use d1…d4".into(),
        )),
        None => Err(ApiError::BadRequest(format!(
            "unknown expert `{}`: expected cnn, d1, d2, d3 or d4",
            name.chars().take(40).collect::<String>()
        ))),
    }
}

fn guidance_config(mode: LiveMode, g: &GuidanceSettings) -> Result<GuidanceConfig, ApiError> {
    let authority = match (mode, g.mode.unwrap_or_default()) {
        (LiveMode::Demo, _) | (_, GuidanceChoice::Off) => AuthorityMode::Off,
        (_, GuidanceChoice::Fixed) => AuthorityMode::Fixed {
            authority: g.authority.unwrap_or(1.0),
        },
        (_, GuidanceChoice::Fading) => AuthorityMode::Fading(g.fading.clone().unwrap_or_default()),
    };
    let config = GuidanceConfig {
        mode: authority,
        ..GuidanceConfig::default()
    };
    config
        .validate()
        .map_err(|e| ApiError::BadRequest(format!("guidance: {e}")))?;
    Ok(config)
}

fn speed_control(
    mode: LiveMode,
    s: Option<&SpeedSettings>,
    seed: u64,
) -> Result<SpeedControl, ApiError> {
    let bad = |e: &dyn std::fmt::Display| ApiError::BadRequest(format!("speed: {e}"));
    let spec = match (mode, s) {
        (LiveMode::Trainee, None) => {
            return Ok(SpeedControl::Pedals {
                initial_speed_mps: 0.0,
            });
        }
        (_, Some(SpeedSettings::Pedals { initial_speed_mps })) => {
            if mode != LiveMode::Trainee {
                return Err(ApiError::BadRequest(
                    "speed `pedals` needs a driver: only trainee sessions have one".into(),
                ));
            }
            if !(0.0..=60.0 / 3.6).contains(initial_speed_mps) {
                return Err(bad(&"initial_speed_mps must be in [0, 16.7]"));
            }
            return Ok(SpeedControl::Pedals {
                initial_speed_mps: *initial_speed_mps,
            });
        }
        (_, None) => (SpeedSpec::Random, seed),
        (_, Some(SpeedSettings::Random { seed: s })) => (SpeedSpec::Random, s.unwrap_or(seed)),
        (_, Some(SpeedSettings::Constant { kmh })) => (SpeedSpec::Constant { kmh: *kmh }, seed),
    };
    let profile = spec
        .0
        .profile(&mut ChaCha8Rng::seed_from_u64(spec.1))
        .map_err(|e| bad(&e))?;
    Ok(SpeedControl::Profile { profile })
}

impl CreateSession {
    /// Resolve for `caller_name`.
    pub fn resolve(
        &self,
        caller_name: &str,
        model: Option<&Arc<CnnModel>>,
    ) -> Result<Resolved, ApiError> {
        let trainee = self
            .trainee
            .clone()
            .unwrap_or_else(|| caller_name.to_owned());
        check_name("trainee", &trainee)?;
        let (course, course_name) = CourseChoice::resolve(self.course.as_ref())?;
        let seed = self
            .seed
            .unwrap_or_else(|| uuid::Uuid::new_v4().as_u64_pair().0);
        let guidance = guidance_config(self.mode, &self.guidance.clone().unwrap_or_default())?;
        let speed = speed_control(self.mode, self.speed.as_ref(), seed)?;
        let (expert, expert_name) = expert_choice(self.expert.as_deref(), model)?;
        let (pilot, driver_name) = match self.mode {
            LiveMode::Trainee => (Pilot::External, None),
            LiveMode::Autopilot => (Pilot::HandsOff, None),
            LiveMode::Demo => {
                let name = self.driver.as_deref().unwrap_or("d1");
                let params = styles::by_name(name).ok_or_else(|| {
                    ApiError::BadRequest(format!(
                        "unknown driver `{}`: expected d1, d2, d3, d4 or novice",
                        name.chars().take(40).collect::<String>()
                    ))
                })?;
                (
                    Pilot::Simulated(Box::new(HumanDriver::new(params, seed ^ 1))),
                    Some(name.to_owned()),
                )
            }
        };
        let settings = serde_json::json!({
            "mode": self.mode,
            "trainee": trainee,
            "course": course_name,
            "guidance": guidance,
            "speed": speed,
            "expert": expert_name,
            "driver": driver_name,
            "seed": seed,
        });
        let setup = SessionSetup {
            mode: self.mode.name().to_owned(),
            course,
            plant: PlantParams::default(),
            guidance,
            speed,
            seed,
        };
        let expert = expert.expert(seed).map_err(ApiError::internal)?;
        let session = Session::new(setup, expert, pilot)
            .map_err(|e| ApiError::BadRequest(format!("guidance: {e}")))?;
        Ok(Resolved {
            session,
            trainee,
            course: course_name,
            expects_input: self.mode == LiveMode::Trainee,
            settings,
        })
    }
}

/// The mode of automated trials, from a live mode.
pub fn trial_mode(mode: LiveMode) -> TrialMode {
    match mode {
        LiveMode::Trainee => TrialMode::Trainee,
        LiveMode::Autopilot => TrialMode::Autopilot,
        LiveMode::Demo => TrialMode::Demo,
    }
}
