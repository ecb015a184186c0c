//! Request bodies that describe a session (`POST /api/sessions`) and how
//! they parse into a [`SessionSpec`]: course by name or inline, and the
//! defaults of each mode. The spec is built by `session::spec`; what is
//! stored with the session is [`SessionSettings`], typed, so the web app
//! gets generated types instead of casts.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::wire;

use super::config::MAX_NAME_CHARS;
use super::error::ApiError;
use crate::guidance::GuidanceConfig;
use crate::session::spec::{
    DriverChoice, ExpertChoice, GuidanceSpec, Mode, SessionSpec, SpeedSpec,
};
use crate::sim::course::{BUILTIN_COURSES, Course};
use crate::sim::plant::PlantParams;
use crate::sim::wheel::WheelSource;

/// A course: a built-in name or an inline course object.
#[derive(Debug, Clone, Serialize, JsonSchema)]
#[serde(untagged)]
pub enum CourseChoice {
    /// `slalom`, `iso3888-1`, `iso3888-2`.
    Name(#[schemars(schema_with = "builtin_name_schema")] String),
    /// A whole course (validated).
    Inline(Box<Course>),
}

/// A string is a name; anything else must be a course, and when it is not,
/// the error says why (an untagged enum would only say that no variant
/// matched).
impl<'de> Deserialize<'de> for CourseChoice {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        use serde::de::Error;
        match serde_json::Value::deserialize(d)? {
            serde_json::Value::String(name) => Ok(Self::Name(name)),
            v => serde_json::from_value::<Course>(v)
                .map(|c| Self::Inline(Box::new(c)))
                .map_err(|e| D::Error::custom(format!("inline course: {e}"))),
        }
    }
}

/// The schema of a built-in course's name: one of [`BUILTIN_COURSES`].
fn builtin_name_schema(_: &mut schemars::SchemaGenerator) -> schemars::Schema {
    let names: Vec<&str> = BUILTIN_COURSES.iter().map(|(n, _)| *n).collect();
    schemars::json_schema!({ "type": "string", "enum": names })
}

impl CourseChoice {
    /// The course and the name it is listed under. An inline course must
    /// be valid and drivable by the synthetic experts (`api::drivable`).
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
                super::drivable::ensure_drivable(c)?;
                Ok(((**c).clone(), format!("inline:{}", c.name)))
            }
        }
    }
}

/// `POST /api/sessions`. The rules across fields are in the schema too:
/// pedals only in a trainee session without a simulated driver (a person
/// drives), and an autopilot always has guidance.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
#[schemars(extend("allOf" = [
    {
        "if": { "required": ["speed"], "properties": { "speed": {
            "type": "object", "required": ["kind"], "properties": { "kind": { "const": "pedals" } } } } },
        "then": { "properties": { "mode": { "const": "trainee" }, "driver": { "type": "null" } } }
    },
    {
        "if": { "required": ["mode"], "properties": { "mode": { "const": "autopilot" } } },
        "then": { "properties": { "guidance": { "anyOf": [
            { "type": "null" },
            { "type": "object", "properties": { "mode": { "not": { "const": "off" } } } }
        ] } } }
    },
    {
        "if": { "required": ["program"], "properties": { "program": { "type": "string" } } },
        "then": { "properties": {
            "mode": { "const": "trainee" },
            "course": { "type": "null" },
            "guidance": { "type": "null" },
            "speed": { "type": "null" },
            "driver": { "type": "null" }
        } }
    }
]))]
pub struct CreateSession {
    /// Who drives.
    pub mode: Mode,
    /// The trainee (default: the caller; trainees may only name themselves):
    /// 1 to 64 characters, no control characters.
    #[serde(default)]
    #[schemars(
        length(min = 1, max = 64),
        regex(pattern = r"^[^\u0000-\u001f\u007f-\u009f]*$")
    )]
    pub trainee: Option<String>,
    /// Course (default `slalom`).
    #[serde(default)]
    pub course: Option<CourseChoice>,
    /// Guidance.
    #[serde(default)]
    pub guidance: Option<GuidanceSpec>,
    /// Speed (default: pedals for trainee, a random profile otherwise).
    #[serde(default, deserialize_with = "wire::kind_tagged_opt")]
    pub speed: Option<SpeedSpec>,
    /// θd source (default `cnn` when the server has a model, else `d1`).
    #[serde(default)]
    pub expert: Option<ExpertChoice>,
    /// Who drives a demo (default `d1`).
    #[serde(default)]
    pub driver: Option<DriverChoice>,
    /// Seed of the session's randomness (default: random).
    #[serde(default, deserialize_with = "wire::whole_u64_opt")]
    pub seed: Option<u64>,
    /// Drive the trainee's next step of this training program (its id):
    /// course, guidance and speed come from the step, so none is given.
    #[serde(default)]
    #[schemars(
        regex(pattern = r"^[0-9a-f]{8}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{12}$"),
        extend("format" = "uuid")
    )]
    pub program: Option<String>,
    /// `physical`: the trainee holds a force-feedback wheel (WebHID) whose
    /// measured angle is the wheel's angle, and sends `wheel_angle_rad`
    /// (default `simulated`).
    #[serde(default)]
    pub wheel: Option<WheelSource>,
}

/// The settings in force, as stored with a session and shown by the API.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct SessionSettings {
    /// Who drives.
    pub mode: Mode,
    /// The course's listed name.
    pub course: String,
    /// θd source.
    pub expert: Option<ExpertChoice>,
    /// The simulated driver (demo, simulated trainee), by name.
    pub driver: Option<String>,
    /// The guidance law in force, resolved (authority, gains, envelope).
    pub guidance: GuidanceConfig,
    /// Speed.
    pub speed: SpeedSpec,
    /// Seed of the session's randomness.
    pub seed: u64,
    /// Index of the trial in its automated run.
    #[serde(default)]
    pub trial: Option<usize>,
    /// The simulated wheel or a physical one.
    #[serde(default)]
    pub wheel: WheelSource,
}

impl SessionSettings {
    /// The settings of a spec listed under `course`.
    pub fn of(spec: &SessionSpec, course: String, trial: Option<usize>) -> Self {
        Self {
            mode: spec.mode,
            course,
            expert: spec.expert,
            driver: spec.driver.as_ref().map(|d| d.params.name.clone()),
            guidance: spec.guidance_config(),
            speed: spec.speed.clone(),
            seed: spec.seed,
            trial,
            wheel: spec.wheel,
        }
    }
}

impl SessionSettings {
    /// What a recording's meta record says of its settings (a session the
    /// index lost, found again at start-up).
    pub fn recovered(meta: Option<&crate::session::messages::MetaRecord>) -> Self {
        let param = |k: &str| {
            meta.and_then(|m| m.parameters.get(k))
                .cloned()
                .unwrap_or(serde_json::Value::Null)
        };
        Self {
            mode: meta
                .and_then(|m| Mode::parse(&m.mode))
                .unwrap_or(Mode::Trainee),
            course: meta.map_or_else(|| "unknown".to_owned(), |m| m.course.name.clone()),
            expert: serde_json::from_value(param("expert")).ok(),
            driver: None,
            guidance: serde_json::from_value(param("guidance")).unwrap_or_default(),
            speed: SpeedSpec::default(),
            seed: meta.map_or(0, |m| m.seed),
            trial: None,
            wheel: serde_json::from_value(param("wheel")).unwrap_or_default(),
        }
    }
}

/// A parsed session request.
pub struct Parsed {
    /// The spec to build.
    pub spec: SessionSpec,
    /// The trainee.
    pub trainee: String,
    /// Course name as listed.
    pub course: String,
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

/// The θd source asked for, or the default: the CNN if loaded, else `d1`.
pub fn expert_or_default(asked: Option<ExpertChoice>, has_model: bool) -> ExpertChoice {
    asked.unwrap_or(if has_model {
        ExpertChoice::Cnn
    } else {
        ExpertChoice::D1
    })
}

impl CreateSession {
    /// Parse into a spec for `caller_name` (names and the course checked;
    /// the rest when the spec is built).
    pub fn parse(&self, caller_name: &str, has_model: bool) -> Result<Parsed, ApiError> {
        let trainee = self
            .trainee
            .clone()
            .unwrap_or_else(|| caller_name.to_owned());
        check_name("trainee", &trainee)?;
        let (course, course_name) = CourseChoice::resolve(self.course.as_ref())?;
        // A seed the server draws fits in 53 bits, so that a browser (whose
        // numbers are doubles) reads it back exactly.
        let seed = self
            .seed
            .unwrap_or_else(|| uuid::Uuid::new_v4().as_u64_pair().0 >> 11);
        let speed = match (&self.speed, self.mode) {
            (Some(s), _) => s.clone(),
            (None, Mode::Trainee) => SpeedSpec::Pedals {
                initial_speed_mps: 0.0,
            },
            (None, _) => SpeedSpec::default(),
        };
        let driver = match self.mode {
            Mode::Demo => Some(self.driver.unwrap_or(DriverChoice::D1).into()),
            Mode::Trainee | Mode::Autopilot => None,
        };
        let spec = SessionSpec {
            mode: self.mode,
            course,
            expert: Some(expert_or_default(self.expert, has_model)),
            driver,
            guidance: self.guidance.clone().unwrap_or_default(),
            speed,
            seed,
            plant: PlantParams::default(),
            label: Default::default(),
            wheel: self.wheel.unwrap_or_default(),
        };
        // The spec is checked when it is built (`SessionSpec::build`).
        Ok(Parsed {
            spec,
            trainee,
            course: course_name,
        })
    }
}
