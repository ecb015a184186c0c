//! What a session is made of, said once: [`SessionSpec`] (mode, course,
//! expert, driver, guidance, speed, seed) and [`SessionSpec::build`], the
//! one place a [`Session`] is assembled. The CLI, the API, the report, the
//! dataset and DAgger only parse their input into a spec; the rules that
//! follow from a spec ("a demo has no guidance", "the simulated driver's
//! seed is the session's seed ^ 1", "a random speed profile is drawn from
//! the session's seed") live here and nowhere else.
//!
//! [`TrialPlan`] is a batch of trials of one spec: trial `i` is the spec
//! with the seed `mix_seed(seed, i)`.
//!
//! Pure data and construction: no files, no clock, no threads.

use std::sync::Arc;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

pub use super::choice::{DriverChoice, ExpertChoice, GuidanceChoice, Mode};
use super::live::{Pilot, Session, SpeedControl};
use crate::expert::ExpertError;
use crate::expert::cnn::{CnnModel, CnnRunner};
use crate::expert::driver::{DriverParams, HumanDriver, LabelKind};
use crate::expert::noise::OuNoise;
use crate::guidance::{AuthorityMode, FadingParams, Guidance, GuidanceConfig, GuidanceConfigError};
use crate::sim::course::Course;
use crate::sim::plant::PlantParams;
use crate::sim::seed::mix_seed;
use crate::sim::speed_profile::{RandomProfileSpec, SpeedProfile, SpeedProfileError};
use crate::sim::wheel::WheelSource;

/// A trial that has not finished after this long is stopped (and counts as
/// not completed), s. Random speed profiles are drawn this long.
pub const MAX_TRIAL_S: f64 = 150.0;

/// Highest initial speed of a pedal session, m/s (the top of the 15–60
/// km/h band: a trainee starts no faster than the course is meant for).
pub const MAX_INITIAL_SPEED_MPS: f64 = 60.0 / 3.6;

/// How the car's speed is set.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum SpeedSpec {
    /// A smooth random profile in 15–60 km/h (cruise control).
    Random {
        /// Seed of the profile (default: the session's seed).
        #[serde(default, deserialize_with = "crate::wire::whole_u64_opt")]
        seed: Option<u64>,
    },
    /// Cruise control at one speed.
    Constant {
        /// km/h, at most 150.
        #[schemars(range(min = 0.0, max = 150.0))]
        kmh: f64,
    },
    /// An explicit profile (cruise control).
    Profile {
        /// The profile.
        #[serde(deserialize_with = "crate::wire::kind_tagged")]
        profile: SpeedProfile,
    },
    /// The driver's throttle and brake (trainee sessions with a person).
    Pedals {
        /// Speed at the start, m/s (default 0), at most 60 km/h.
        #[serde(default)]
        #[schemars(range(min = 0.0, max = MAX_INITIAL_SPEED_MPS))]
        initial_speed_mps: f64,
    },
}

impl Default for SpeedSpec {
    fn default() -> Self {
        SpeedSpec::Random { seed: None }
    }
}

/// Guidance of a session.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct GuidanceSpec {
    /// `off`, `fixed` or `fading` (default `fixed`; a demo is always off).
    #[serde(default)]
    pub mode: GuidanceChoice,
    /// Authority of `fixed`, in [0, 1] (default 1).
    #[serde(default)]
    #[schemars(range(min = 0.0, max = 1.0))]
    pub authority: Option<f64>,
    /// Parameters of `fading` (default: the documented defaults).
    #[serde(default)]
    pub fading: Option<FadingParams>,
    /// The torque limit τ_max, N·m (default 3, at most 10). A session with a
    /// physical wheel sets it to the wheel's peak torque at most, so the
    /// law, the stream and the recorded torque are what the motor gives.
    #[serde(default)]
    #[schemars(range(min = 0.0, max = 10.0))]
    pub torque_max_nm: Option<f64>,
}

impl From<GuidanceChoice> for GuidanceSpec {
    fn from(mode: GuidanceChoice) -> Self {
        Self {
            mode,
            ..Self::default()
        }
    }
}

/// A disturbance added to a simulated driver's hand during a
/// demonstration: an Ornstein–Uhlenbeck process the driver does not
/// intend and corrects. Recording an angle of the driver's own as the
/// label (wanted or intended, never the disturbed wheel) shows a learner
/// how the expert recovers, and breaks the copy-the-wheel shortcut:
/// without it the heading rate gives the current wheel angle away
/// (yaw rate ≈ v·θ / (N·(L + K·v²))) and a network fitted to the wheel
/// angle just holds whatever angle the wheel has, which in closed loop
/// drifts to the lock. This is noise injection into the supervisor (DART,
/// Laskey et al. 2017) for the causal confusion of imitation learning.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Disturbance {
    /// Stationary standard deviation, rad of wheel angle (0 = none).
    pub sigma_rad: f64,
    /// Correlation time, s.
    pub time_s: f64,
}

impl Disturbance {
    /// No disturbance: plain demonstrations.
    pub const NONE: Self = Self {
        sigma_rad: 0.0,
        time_s: 0.5,
    };
}

/// A simulated driver at the wheel.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DriverSpec {
    /// Its parameters (a named style, possibly varied).
    pub params: DriverParams,
    /// Seed of its randomness (default: the session's seed ^ 1, so its
    /// noise is decorrelated from a synthetic expert's, seeded with the
    /// session's seed).
    pub seed: Option<u64>,
    /// A disturbance of its hand and the seed of its randomness, if any.
    pub disturbance: Option<(Disturbance, u64)>,
}

impl From<DriverChoice> for DriverSpec {
    fn from(d: DriverChoice) -> Self {
        Self {
            params: d.params(),
            seed: None,
            disturbance: None,
        }
    }
}

/// What a tick records as `expert_angle_rad`, the angle the trainee is
/// compared with and a dataset trains on.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Label {
    /// The expert's θd (what guidance follows).
    #[default]
    Expert,
    /// The simulated driver's own angle of this kind (demonstrations).
    Driver {
        /// Wanted or intended.
        label: LabelKind,
    },
    /// A synthetic expert riding along, hands off the wheel, seeing what
    /// the expert sees (DAgger: the CNN drives, the passenger labels).
    Passenger {
        /// The passenger (boxed: a driver's parameters are most of the
        /// label's size).
        driver: Box<DriverSpec>,
        /// Wanted or intended.
        label: LabelKind,
    },
}

/// Everything a session is made from. Parsed from a request or the
/// command line; built into a [`Session`] by [`SessionSpec::build`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SessionSpec {
    /// Who drives.
    pub mode: Mode,
    /// The course.
    pub course: Course,
    /// Who gives θd; `None`: nobody (a demonstration labelled by its driver).
    pub expert: Option<ExpertChoice>,
    /// The simulated driver of a trainee or demo session; `None` for a
    /// trainee session is a person at the wheel.
    pub driver: Option<DriverSpec>,
    /// Guidance.
    pub guidance: GuidanceSpec,
    /// Speed.
    pub speed: SpeedSpec,
    /// Seed of the session's randomness.
    pub seed: u64,
    /// Physics.
    pub plant: PlantParams,
    /// What `expert_angle_rad` records.
    pub label: Label,
    /// The simulated wheel, or a person's physical force-feedback wheel.
    #[serde(default)]
    pub wheel: WheelSource,
}

/// Why a spec cannot become a session. Each names what was wrong.
#[derive(Debug, thiserror::Error)]
pub enum SpecError {
    /// The speed is invalid.
    #[error("speed: {0}")]
    Speed(#[from] SpeedProfileError),
    /// A pedal session's initial speed is out of range.
    #[error("speed: initial_speed_mps must be in [0, {MAX_INITIAL_SPEED_MPS:.1}], got {0}")]
    InitialSpeed(f64),
    /// Pedals without a person.
    #[error(
        "speed `pedals` needs a person at the wheel: only trainee sessions without a simulated driver have one"
    )]
    PedalsNeedAPerson,
    /// The guidance is invalid.
    #[error("guidance: {0}")]
    Guidance(#[from] GuidanceConfigError),
    /// Autopilot without guidance.
    #[error("guidance: an autopilot steers by guidance alone; `off` leaves nobody steering")]
    AutopilotWithoutGuidance,
    /// A demo needs a driver.
    #[error("a demo needs a simulated driver")]
    DemoWithoutDriver,
    /// Autopilot with a driver.
    #[error("an autopilot is hands off: it has no driver")]
    AutopilotWithDriver,
    /// A physical wheel without a person.
    #[error(
        "wheel `physical`: only a trainee session without a simulated driver has a person holding a physical wheel"
    )]
    PhysicalWheelNeedsAPerson,
    /// The course was refused.
    #[error("course: {0}")]
    Course(String),
    /// `cnn` without a model.
    #[error("expert `cnn`: no model is loaded; use d1…d4")]
    NoModel,
    /// The expert could not start.
    #[error("expert: {0}")]
    Expert(#[from] ExpertError),
}

impl From<std::convert::Infallible> for SpecError {
    fn from(never: std::convert::Infallible) -> Self {
        match never {}
    }
}

impl SessionSpec {
    /// A spec with the defaults: the slalom's plant, guidance fixed, a
    /// random speed profile, the expert as label.
    pub fn new(mode: Mode, course: Course, expert: ExpertChoice, seed: u64) -> Self {
        Self {
            mode,
            course,
            expert: Some(expert),
            driver: None,
            guidance: GuidanceSpec::default(),
            speed: SpeedSpec::default(),
            seed,
            plant: PlantParams::default(),
            label: Label::Expert,
            wheel: WheelSource::Simulated,
        }
    }

    /// The guidance in force: a demo is the driver alone, a guidance-less
    /// session has none, otherwise the chosen authority.
    pub fn guidance_config(&self) -> GuidanceConfig {
        let mode = match (self.mode, self.guidance.mode) {
            (Mode::Demo, _) | (_, GuidanceChoice::Off) => AuthorityMode::Off,
            (_, GuidanceChoice::Fixed) => AuthorityMode::Fixed {
                authority: self.guidance.authority.unwrap_or(1.0),
            },
            (_, GuidanceChoice::Fading) => {
                AuthorityMode::Fading(self.guidance.fading.clone().unwrap_or_default())
            }
        };
        let mut config = GuidanceConfig {
            mode,
            ..GuidanceConfig::default()
        };
        if let Some(max) = self.guidance.torque_max_nm {
            config.envelope.torque_max_nm = max;
        }
        config
    }

    /// Whether a person holds the wheel.
    pub fn has_person(&self) -> bool {
        self.mode == Mode::Trainee && self.driver.is_none()
    }

    /// The speed control in force (a random profile drawn from the seed).
    pub fn speed_control(&self) -> Result<SpeedControl, SpecError> {
        let profile = match &self.speed {
            SpeedSpec::Pedals { initial_speed_mps } => {
                if !self.has_person() {
                    return Err(SpecError::PedalsNeedAPerson);
                }
                if !(0.0..=MAX_INITIAL_SPEED_MPS).contains(initial_speed_mps) {
                    return Err(SpecError::InitialSpeed(*initial_speed_mps));
                }
                return Ok(SpeedControl::Pedals {
                    initial_speed_mps: *initial_speed_mps,
                });
            }
            SpeedSpec::Random { seed } => {
                let mut rng = ChaCha8Rng::seed_from_u64(seed.unwrap_or(self.seed));
                return Ok(SpeedControl::Profile {
                    profile: SpeedProfile::random(
                        &RandomProfileSpec::default(),
                        MAX_TRIAL_S,
                        &mut rng,
                    ),
                });
            }
            SpeedSpec::Constant { kmh } => SpeedProfile::Constant {
                speed_mps: kmh / 3.6,
            },
            SpeedSpec::Profile { profile } => profile.clone(),
        };
        profile.validate()?;
        Ok(SpeedControl::Profile { profile })
    }

    /// Check everything but the expert's model.
    pub fn validate(&self) -> Result<(), SpecError> {
        self.checked().map(|_| ())
    }

    /// The checks, once; what they produce (the guidance in force and the
    /// speed control, a random profile drawn) is what `build` uses.
    fn checked(&self) -> Result<(GuidanceConfig, SpeedControl), SpecError> {
        match (self.mode, &self.driver) {
            (Mode::Demo, None) => return Err(SpecError::DemoWithoutDriver),
            (Mode::Autopilot, Some(_)) => return Err(SpecError::AutopilotWithDriver),
            _ => {}
        }
        if self.mode == Mode::Autopilot && self.guidance.mode == GuidanceChoice::Off {
            return Err(SpecError::AutopilotWithoutGuidance);
        }
        if self.wheel == WheelSource::Physical && !self.has_person() {
            return Err(SpecError::PhysicalWheelNeedsAPerson);
        }
        self.course
            .validate()
            .map_err(|e| SpecError::Course(e.to_string()))?;
        // Parameters given are checked even where they are not in force
        // (fading parameters with fixed guidance, say): a wrong value is
        // refused, never silently ignored.
        if let Some(f) = &self.guidance.fading {
            AuthorityMode::Fading(f.clone()).validate()?;
        }
        if let Some(authority) = self.guidance.authority {
            AuthorityMode::Fixed { authority }.validate()?;
        }
        let guidance = self.guidance_config();
        guidance.validate()?;
        Ok((guidance, self.speed_control()?))
    }

    /// The session at the start line. `cnn` is the loaded model, needed
    /// when the expert is [`ExpertChoice::Cnn`].
    pub fn build(&self, cnn: Option<&Arc<CnnModel>>) -> Result<Session, SpecError> {
        let (guidance, speed) = self.checked()?;
        let expert = match self.expert {
            None => ExpertSlot::None,
            Some(ExpertChoice::Cnn) => {
                let model = cnn.ok_or(SpecError::NoModel)?;
                ExpertSlot::Cnn(Box::new(model.runner()?))
            }
            Some(choice) => match choice.synthetic() {
                Some(params) => {
                    ExpertSlot::Synthetic(Box::new(HumanDriver::new(params, self.seed)))
                }
                None => return Err(SpecError::NoModel),
            },
        };
        let pilot = match (&self.driver, self.mode) {
            (_, Mode::Autopilot) => Pilot::HandsOff,
            (None, _) => Pilot::External,
            (Some(d), _) => Pilot::Simulated(Box::new(self.simulated(d, 1))),
        };
        let label = match &self.label {
            Label::Expert => LabelSlot::Expert,
            Label::Driver { label } => LabelSlot::Driver(*label),
            Label::Passenger { driver, label } => {
                LabelSlot::Passenger(Box::new(self.simulated(driver, 2).driver), *label)
            }
        };
        let guidance = Guidance::new(guidance, &self.plant)?;
        Ok(Session::assemble(
            self.clone(),
            speed,
            guidance,
            expert,
            pilot,
            label,
        ))
    }

    fn simulated(&self, d: &DriverSpec, salt: u64) -> SimulatedDriver {
        SimulatedDriver {
            driver: HumanDriver::new(d.params.clone(), d.seed.unwrap_or(self.seed ^ salt)),
            disturbance: d.disturbance.map(|(x, seed)| {
                (
                    OuNoise::new(x.sigma_rad, x.time_s),
                    ChaCha8Rng::seed_from_u64(seed),
                    x.sigma_rad > 0.0,
                )
            }),
        }
    }
}

/// The expert of a built session.
#[derive(Debug)]
pub enum ExpertSlot {
    /// Nobody gives θd.
    None,
    /// The CNN, with this session's runner (batched executors infer for it).
    Cnn(Box<CnnRunner>),
    /// A synthetic expert.
    Synthetic(Box<HumanDriver>),
}

/// What a built session records as the label.
#[derive(Debug)]
pub enum LabelSlot {
    /// The expert's θd.
    Expert,
    /// The pilot's own angle.
    Driver(LabelKind),
    /// A passenger's angle.
    Passenger(Box<HumanDriver>, LabelKind),
}

/// A simulated driver and the disturbance of its hand.
#[derive(Debug, Clone)]
pub struct SimulatedDriver {
    /// The driver.
    pub driver: HumanDriver,
    /// The disturbance process, its RNG, and whether it is on (σ > 0).
    pub disturbance: Option<(OuNoise, ChaCha8Rng, bool)>,
}

/// A batch of trials of one spec. Trial `i` is the spec with seed
/// `mix_seed(seed, i)`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrialPlan {
    /// The spec (its own seed is replaced per trial).
    pub spec: SessionSpec,
    /// The batch's seed.
    pub seed: u64,
}

impl TrialPlan {
    /// The seed of trial `i`.
    pub fn trial_seed(&self, i: usize) -> u64 {
        mix_seed(self.seed, i as u64)
    }

    /// The spec of trial `i`.
    pub fn trial(&self, i: usize) -> SessionSpec {
        SessionSpec {
            seed: self.trial_seed(i),
            ..self.spec.clone()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn slalom() -> Course {
        Course::default_slalom().unwrap_or_else(|e| panic!("{e}"))
    }

    #[test]
    fn guidance_follows_the_mode() {
        let mut spec = SessionSpec::new(Mode::Autopilot, slalom(), ExpertChoice::D1, 1);
        assert_eq!(
            spec.guidance_config().mode,
            AuthorityMode::Fixed { authority: 1.0 }
        );
        spec.mode = Mode::Demo;
        spec.driver = Some(DriverChoice::D2.into());
        spec.guidance.mode = GuidanceChoice::Fading;
        assert_eq!(spec.guidance_config().mode, AuthorityMode::Off);
        spec.mode = Mode::Trainee;
        assert!(matches!(
            spec.guidance_config().mode,
            AuthorityMode::Fading(_)
        ));
    }

    #[test]
    fn refusals_name_what_is_wrong() {
        let base = SessionSpec::new(Mode::Autopilot, slalom(), ExpertChoice::Cnn, 1);
        let err = |s: &SessionSpec| s.build(None).err().map(|e| e.to_string());
        assert_eq!(
            err(&base).as_deref(),
            Some("expert `cnn`: no model is loaded; use d1…d4")
        );
        let off = SessionSpec {
            guidance: GuidanceChoice::Off.into(),
            ..base.clone()
        };
        assert!(err(&off).is_some_and(|e| e.contains("autopilot steers by guidance alone")));
        let pedals = SessionSpec {
            speed: SpeedSpec::Pedals {
                initial_speed_mps: 3.0,
            },
            ..base.clone()
        };
        assert!(err(&pedals).is_some_and(|e| e.contains("pedals")));
        let fast = SessionSpec {
            speed: SpeedSpec::Constant { kmh: f64::NAN },
            ..base.clone()
        };
        assert!(err(&fast).is_some_and(|e| e.starts_with("speed:")));
        let demo = SessionSpec {
            mode: Mode::Demo,
            ..base
        };
        assert!(err(&demo).is_some_and(|e| e.contains("demo needs")));
    }

    #[test]
    fn trial_seeds_follow_the_mix_rule() {
        let plan = TrialPlan {
            spec: SessionSpec::new(Mode::Autopilot, slalom(), ExpertChoice::D1, 0),
            seed: 1,
        };
        assert_eq!(plan.trial(3).seed, mix_seed(1, 3));
        assert_eq!(plan.trial(3).course, plan.spec.course);
    }

    #[test]
    fn names_round_trip_through_serde() {
        for m in [Mode::Trainee, Mode::Autopilot, Mode::Demo] {
            let json = serde_json::to_string(&m).unwrap_or_default();
            assert_eq!(json, format!("\"{}\"", m.name()));
            assert_eq!(Mode::parse(m.name()), Some(m));
        }
        for d in [DriverChoice::Novice, DriverChoice::D3] {
            assert_eq!(d.params().name, d.name());
        }
        assert_eq!(
            ExpertChoice::D4.synthetic().map(|p| p.name),
            Some("d4".into())
        );
    }
}
