//! Training programs: what an instructor asks a trainee to do, as a JSON
//! document with a published JSON Schema (`drivecoach program schema`,
//! `GET /api/programs/schema`).
//!
//! A program is a list of steps, each a block of runs on chosen courses at
//! a chosen speed:
//!
//! - `baseline`: a test before training, guidance off;
//! - `training`: runs with guidance (fixed, fading, or off for a control
//!   group);
//! - `post_test`: a test after training, guidance off;
//! - `retention`: a test, guidance off, at least `gap_hours` after the end
//!   of the step before it.
//!
//! Run `i` of a step drives `courses[i % courses.len()]`. Tests never carry
//! guidance: their result is what the trainee can do alone. Validation
//! ([`Program::validate`]) names the step and the field that is wrong.
//!
//! Pure data: no files, no clock.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::session::spec::{
    ExpertChoice, GuidanceChoice, GuidanceSpec, Mode, SessionSpec, SpeedSpec,
};
use crate::sim::course::{BUILTIN_COURSES, Course};

/// Most steps in a program.
pub const MAX_STEPS: usize = 50;
/// Most runs in one step.
pub const MAX_STEP_RUNS: u32 = 100;
/// Longest retention gap, h (a year).
pub const MAX_GAP_HOURS: f64 = 8760.0;
/// Longest program name, characters.
pub const MAX_PROGRAM_NAME: usize = 80;

/// `programs/default.json`, the default program, embedded.
pub const DEFAULT_PROGRAM_JSON: &str = include_str!("../../../courses/programs/default.json");

/// What a step is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum StepKind {
    /// A test before training (guidance off).
    Baseline,
    /// Practice, with the step's guidance.
    Training,
    /// A test right after training (guidance off).
    PostTest,
    /// A test after a gap (guidance off).
    Retention,
}

impl StepKind {
    /// The name in documents and tables.
    pub fn name(self) -> &'static str {
        match self {
            Self::Baseline => "baseline",
            Self::Training => "training",
            Self::PostTest => "post_test",
            Self::Retention => "retention",
        }
    }

    /// A test (guidance off, the trainee alone).
    pub fn is_test(self) -> bool {
        !matches!(self, Self::Training)
    }
}

/// One block of runs. The rules across fields are in the schema too: no
/// pedals; a test has no guidance (or `off`); `gap_hours` (> 0) on a
/// retention test only, and there required.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
#[schemars(extend(
    "not" = { "required": ["speed"], "properties": { "speed": {
        "type": "object", "required": ["kind"], "properties": { "kind": { "const": "pedals" } } } } },
    "allOf" = [
        {
            "if": { "required": ["kind"], "properties": { "kind": { "enum": ["baseline", "post_test", "retention"] } } },
            "then": { "properties": { "guidance": { "anyOf": [
                { "type": "null" },
                { "type": "object", "required": ["mode"], "properties": { "mode": { "const": "off" } } }
            ] } } }
        },
        {
            "if": { "required": ["kind"], "properties": { "kind": { "const": "retention" } } },
            "then": { "required": ["gap_hours"], "properties": { "gap_hours": { "type": "number", "exclusiveMinimum": 0 } } },
            "else": { "properties": { "gap_hours": { "type": "null" } } }
        }
    ]
))]
pub struct Step {
    /// What the step is for.
    pub kind: StepKind,
    /// A label for people (default: the kind and its number).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schemars(length(min = 1, max = 80))]
    pub name: Option<String>,
    /// Runs in the step, 1–100.
    #[serde(deserialize_with = "crate::wire::whole_u32")]
    #[schemars(range(min = 1, max = 100))]
    pub runs: u32,
    /// Built-in course names, driven in turn (at least one).
    #[schemars(schema_with = "course_names_schema")]
    pub courses: Vec<String>,
    /// Speed of every run (cruise control: `constant`, `random` or
    /// `profile`; pedals would make runs incomparable).
    #[serde(default, deserialize_with = "crate::wire::kind_tagged")]
    pub speed: SpeedSpec,
    /// Guidance of a training step (default fixed); tests have none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub guidance: Option<GuidanceSpec>,
    /// A retention test starts at least this long after the end of the
    /// step before it, h (> 0; retention only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schemars(range(min = 0.0, max = 8760.0))]
    pub gap_hours: Option<f64>,
}

fn course_names_schema(_: &mut schemars::SchemaGenerator) -> schemars::Schema {
    let names: Vec<&str> = BUILTIN_COURSES.iter().map(|(n, _)| *n).collect();
    schemars::json_schema!({
        "type": "array",
        "minItems": 1,
        "maxItems": 20,
        "items": { "type": "string", "enum": names }
    })
}

/// A training program.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Program {
    /// Short name, 1–80 characters.
    #[schemars(length(min = 1, max = 80))]
    pub name: String,
    /// What it trains and why.
    #[serde(default)]
    pub description: String,
    /// The steps, in order (1–50).
    #[schemars(length(min = 1, max = 50))]
    pub steps: Vec<Step>,
}

/// Why a program is refused; each names the step and field.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ProgramError {
    /// Not JSON or not a program.
    #[error("program: {0}")]
    Parse(String),
    /// The name.
    #[error("program: name must be 1–{MAX_PROGRAM_NAME} characters")]
    Name,
    /// Step count.
    #[error("program: 1–{MAX_STEPS} steps, got {0}")]
    Steps(usize),
    /// One step.
    #[error("program: step {step} ({kind}): {what}")]
    Step {
        /// 1-based.
        step: usize,
        /// Its kind.
        kind: &'static str,
        /// What is wrong.
        what: String,
    },
}

impl Program {
    /// Parse and validate.
    pub fn from_json_str(json: &str) -> Result<Self, ProgramError> {
        let p: Program =
            serde_json::from_str(json).map_err(|e| ProgramError::Parse(e.to_string()))?;
        p.validate()?;
        Ok(p)
    }

    /// The default program (`courses/programs/default.json`).
    pub fn default_program() -> Self {
        Self::from_json_str(DEFAULT_PROGRAM_JSON)
            .unwrap_or_else(|e| unreachable!("the embedded default program is valid: {e}"))
    }

    /// Check every rule the schema cannot say.
    pub fn validate(&self) -> Result<(), ProgramError> {
        let n = self.name.chars().count();
        if n == 0 || n > MAX_PROGRAM_NAME || self.name.trim().is_empty() {
            return Err(ProgramError::Name);
        }
        if self.steps.is_empty() || self.steps.len() > MAX_STEPS {
            return Err(ProgramError::Steps(self.steps.len()));
        }
        for (i, s) in self.steps.iter().enumerate() {
            let fail = |what: String| ProgramError::Step {
                step: i + 1,
                kind: s.kind.name(),
                what,
            };
            if s.runs == 0 || s.runs > MAX_STEP_RUNS {
                return Err(fail(format!(
                    "runs must be 1–{MAX_STEP_RUNS}, got {}",
                    s.runs
                )));
            }
            if s.courses.is_empty() || s.courses.len() > 20 {
                return Err(fail("courses: 1–20 built-in course names".into()));
            }
            for c in &s.courses {
                match Course::builtin(c) {
                    Some(Ok(_)) => {}
                    _ => {
                        return Err(fail(format!(
                            "unknown course `{}`; built-in: {}",
                            c.chars().take(40).collect::<String>(),
                            BUILTIN_COURSES.map(|(n, _)| n).join(", ")
                        )));
                    }
                }
            }
            if matches!(s.speed, SpeedSpec::Pedals { .. }) {
                return Err(fail(
                    "speed: `pedals` makes runs incomparable; use constant, random or profile"
                        .into(),
                ));
            }
            if let SpeedSpec::Constant { kmh } = s.speed
                && !(kmh.is_finite() && (1.0..=150.0).contains(&kmh))
            {
                return Err(fail(format!(
                    "speed: constant kmh must be in [1, 150], got {kmh}"
                )));
            }
            if let Some(name) = &s.name
                && (name.trim().is_empty() || name.chars().count() > 80)
            {
                return Err(fail("name must be 1–80 characters".into()));
            }
            if s.kind.is_test()
                && s.guidance
                    .as_ref()
                    .is_some_and(|g| g.mode != GuidanceChoice::Off)
            {
                return Err(fail(
                    "a test has no guidance: remove `guidance` (only training steps carry it)"
                        .into(),
                ));
            }
            // Guidance and speed as any session checks them.
            let course = Course::builtin(&s.courses[0])
                .and_then(Result::ok)
                .ok_or_else(|| fail("courses: not loadable".into()))?;
            let mut spec = SessionSpec::new(Mode::Trainee, course, ExpertChoice::Cnn, 0);
            spec.guidance = s.guidance.clone().unwrap_or_default();
            spec.speed = s.speed.clone();
            spec.validate().map_err(|e| fail(e.to_string()))?;
            match (s.kind, s.gap_hours) {
                (StepKind::Retention, None) => {
                    return Err(fail("a retention test needs `gap_hours`".into()));
                }
                (StepKind::Retention, Some(h)) if !(h > 0.0 && h <= MAX_GAP_HOURS) => {
                    return Err(fail(format!(
                        "gap_hours must be in (0, {MAX_GAP_HOURS}], got {h}"
                    )));
                }
                (StepKind::Retention, Some(_)) if i == 0 => {
                    return Err(fail("a retention test comes after another step".into()));
                }
                (k, Some(_)) if k != StepKind::Retention => {
                    return Err(fail("only a retention test has `gap_hours`".into()));
                }
                _ => {}
            }
        }
        Ok(())
    }

    /// Every run of the program in order: `(step index, run index in the step)`.
    pub fn runs(&self) -> impl Iterator<Item = (usize, u32)> + '_ {
        self.steps
            .iter()
            .enumerate()
            .flat_map(|(i, s)| (0..s.runs).map(move |r| (i, r)))
    }

    /// Total runs.
    pub fn run_count(&self) -> u32 {
        self.steps.iter().map(|s| s.runs).sum()
    }
}

impl Step {
    /// The course of run `run` (`courses` in turn).
    pub fn course_of(&self, run: u32) -> &str {
        &self.courses[run as usize % self.courses.len()]
    }

    /// The guidance in force for this step's runs: off for tests, the
    /// step's (default fixed) for training.
    pub fn guidance_in_force(&self) -> GuidanceSpec {
        if self.kind.is_test() {
            GuidanceChoice::Off.into()
        } else {
            self.guidance.clone().unwrap_or_default()
        }
    }

    /// The guidance in force for this step's runs in a study group that
    /// trains with `group`: off for tests; for training, the group's mode
    /// with the step's own parameters (its fixed authority, its fading
    /// parameters; the defaults where it has none).
    pub fn guidance_in_group(&self, group: GuidanceChoice) -> GuidanceSpec {
        if self.kind.is_test() {
            GuidanceChoice::Off.into()
        } else {
            GuidanceSpec {
                mode: group,
                ..self.guidance.clone().unwrap_or_default()
            }
        }
    }

    /// A label for people.
    pub fn label(&self, index: usize) -> String {
        self.name
            .clone()
            .unwrap_or_else(|| format!("{} {}", self.kind.name().replace('_', "-"), index + 1))
    }
}

/// JSON Schema of a program document (draft 2020-12).
pub fn program_schema() -> serde_json::Value {
    let mut s = serde_json::to_value(schemars::schema_for!(Program)).unwrap_or_default();
    if let Some(o) = s.as_object_mut() {
        o.insert(
            "$id".into(),
            "https://drivecoach.invalid/schemas/program.json".into(),
        );
        o.insert("title".into(), "drivecoach training program".into());
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn step(kind: StepKind) -> Step {
        Step {
            kind,
            name: None,
            runs: 2,
            courses: vec!["slalom".into()],
            speed: SpeedSpec::Constant { kmh: 40.0 },
            guidance: None,
            gap_hours: (kind == StepKind::Retention).then_some(24.0),
        }
    }

    #[test]
    fn the_default_program_is_valid_and_has_every_kind() {
        let p = Program::default_program();
        for k in [
            StepKind::Baseline,
            StepKind::Training,
            StepKind::PostTest,
            StepKind::Retention,
        ] {
            assert!(p.steps.iter().any(|s| s.kind == k), "{k:?}");
        }
        assert_eq!(p.runs().count() as u32, p.run_count());
    }

    #[test]
    fn each_rule_names_its_step() {
        let ok = Program {
            name: "p".into(),
            description: String::new(),
            steps: vec![
                step(StepKind::Baseline),
                step(StepKind::Training),
                step(StepKind::Retention),
            ],
        };
        assert_eq!(ok.validate(), Ok(()));
        let with = |f: &dyn Fn(&mut Program)| {
            let mut p = ok.clone();
            f(&mut p);
            p.validate().map_err(|e| e.to_string())
        };
        let e = with(&|p| p.steps[0].guidance = Some(GuidanceChoice::Fixed.into()));
        assert!(
            e.as_ref()
                .is_err_and(|e| e.contains("step 1 (baseline)") && e.contains("no guidance")),
            "{e:?}"
        );
        let e = with(&|p| p.steps[2].gap_hours = None);
        assert!(e.is_err_and(|e| e.contains("step 3 (retention)") && e.contains("gap_hours")));
        let e = with(&|p| p.steps[1].courses = vec!["moon".into()]);
        assert!(e.is_err_and(|e| e.contains("unknown course `moon`")));
        let e = with(&|p| p.steps[1].runs = 0);
        assert!(e.is_err_and(|e| e.contains("runs must be")));
        let e = with(&|p| {
            p.steps[1].speed = SpeedSpec::Pedals {
                initial_speed_mps: 0.0,
            }
        });
        assert!(e.is_err_and(|e| e.contains("pedals")));
        let e = with(&|p| p.steps[1].gap_hours = Some(1.0));
        assert!(e.is_err_and(|e| e.contains("only a retention")));
        let e = with(&|p| p.steps.clear());
        assert!(e.is_err_and(|e| e.contains("1–50 steps")));
        let e = Program::from_json_str(r#"{"name":"x","steps":[],"extra":1}"#);
        assert!(matches!(e, Err(ProgramError::Parse(m)) if m.contains("extra")));
    }

    #[test]
    fn runs_take_the_courses_in_turn() {
        let mut s = step(StepKind::Training);
        s.courses = vec!["slalom".into(), "iso3888-2".into()];
        assert_eq!(
            [s.course_of(0), s.course_of(1), s.course_of(2)],
            ["slalom", "iso3888-2", "slalom"]
        );
        assert_eq!(s.guidance_in_force().mode, GuidanceChoice::Fixed);
        assert_eq!(
            step(StepKind::PostTest).guidance_in_force().mode,
            GuidanceChoice::Off
        );
        s.guidance = Some(GuidanceSpec {
            authority: Some(0.5),
            ..GuidanceChoice::Fixed.into()
        });
        let fading = s.guidance_in_group(GuidanceChoice::Fading);
        assert_eq!(
            (fading.mode, fading.authority),
            (GuidanceChoice::Fading, Some(0.5))
        );
        assert_eq!(
            step(StepKind::Baseline)
                .guidance_in_group(GuidanceChoice::Fixed)
                .mode,
            GuidanceChoice::Off
        );
    }
}
