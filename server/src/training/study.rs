//! A study on simulated learners: N virtual trainees per group go through a
//! [`Program`], each run a real simulated session, and the groups' test
//! results are compared. Groups differ only in the guidance of the training
//! steps ([`GuidanceChoice`]: off, fixed, fading replace the program's own
//! mode; tests are always off).
//!
//! Each learner is a [`Learner`] of the [`LearnerModel`]: its runs are
//! trainee sessions with the learner's current [`DriverParams`] at the
//! wheel and the study's expert giving θd; after each run it learns from
//! what it experienced ([`Experience::of`]) and before a retention test it
//! rests for the step's `gap_hours`. Its runs are chained in one slot of
//! the batch executor (`close` hands back the learner's next run), so
//! learners run in parallel and each learner's runs in order.
//!
//! Seeds: learner `l` has the seed `mix_seed(seed, l)`; its profile is
//! drawn from `mix_seed(learner_seed, PROFILE_SALT)` and its run `k` (over
//! the whole program) is a session with seed `mix_seed(learner_seed, k)`.
//! Every group gets the same learners and run seeds (common random
//! numbers): groups differ by their guidance, not by who was drawn. The
//! result is a pure function of the configuration, whatever the thread
//! count.
//!
//! Statistics ([`Estimate`]): per learner, the mean over a step's runs;
//! across learners, the mean and its 95 % t interval.
//!
//! [`DriverParams`]: crate::expert::driver::DriverParams

use std::convert::Infallible;
use std::num::NonZeroUsize;
use std::sync::Arc;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::estimate::Estimate;
use super::learner::{Experience, Learner, LearnerModel, ModelError};
use super::program::{Program, ProgramError, StepKind};
use crate::expert::cnn::CnnModel;
use crate::expert::styles;
use crate::session::batch::{Executor, Job, Next, Ran, StopRule, TickSink};
use crate::session::messages::TickRecord;
use crate::session::spec::{
    DriverSpec, ExpertChoice, GuidanceChoice, Mode, SessionSpec, SpecError,
};
use crate::sim::course::Course;
use crate::sim::seed::mix_seed;

/// Most learners per group: a study of 1000 learners × 3 groups on the
/// default program is ~50 000 runs, already several minutes on two cores.
pub const MAX_LEARNERS: usize = 1000;

/// The groups of a full study, in the order reported.
pub const GROUPS: [GuidanceChoice; 3] = [
    GuidanceChoice::Off,
    GuidanceChoice::Fixed,
    GuidanceChoice::Fading,
];

/// Index mixed into a learner's seed for its profile (far from any run index).
pub const PROFILE_SALT: u64 = u64::MAX;
/// Index mixed into a run's seed for the variation of the learner's plan.
pub const PLAN_SALT: u64 = 3;

/// What to run.
#[derive(Debug, Clone)]
pub struct StudyConfig {
    /// The program every learner goes through.
    pub program: Program,
    /// Learners per group, 1–[`MAX_LEARNERS`].
    pub learners: usize,
    /// Seed of the learners and their runs.
    pub seed: u64,
    /// Who gives θd (what guidance follows and errors are measured against).
    pub expert: ExpertChoice,
    /// The CNN, when the expert is [`ExpertChoice::Cnn`].
    pub model: Option<Arc<CnnModel>>,
    /// The groups, each a guidance mode for the training steps (distinct).
    pub groups: Vec<GuidanceChoice>,
    /// The learning model's parameters.
    pub learner_model: LearnerModel,
    /// Worker threads (results do not depend on it).
    pub threads: NonZeroUsize,
}

/// Why a study cannot run. Each names what was wrong.
#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    /// Too few or too many learners.
    #[error("learners must be 1–{MAX_LEARNERS}, got {0}")]
    Learners(usize),
    /// No group, or one twice.
    #[error("groups: give each of off, fixed, fading at most once, and at least one")]
    Groups,
    /// The program is invalid.
    #[error(transparent)]
    Program(#[from] ProgramError),
    /// The learning model's parameters are invalid.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// Stopped before the end (the server shutting down).
    #[error("stopped before the end")]
    Stopped,
    /// A run could not be built.
    #[error("step {step} ({kind}): {source}")]
    Spec {
        /// 1-based.
        step: usize,
        /// Its kind.
        kind: &'static str,
        /// Why.
        source: SpecError,
    },
}

impl From<Infallible> for StudyError {
    fn from(never: Infallible) -> Self {
        match never {}
    }
}

/// One group's result for one step of the program.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct StepResult {
    /// Step index (0-based, as everywhere in the API).
    pub step: usize,
    /// What the step is for.
    pub kind: StepKind,
    /// Its label.
    pub label: String,
    /// Runs of each learner in the step.
    pub runs_per_learner: u32,
    /// Runs of the group in the step (learners × runs per learner).
    pub runs: usize,
    /// Share of runs passed (the verdict), in [0, 1].
    pub pass_rate: Estimate,
    /// Cones touched per run.
    pub cone_hits: Estimate,
    /// RMS wheel-angle error against the expert, deg.
    pub rms_error_vs_expert_deg: Estimate,
    /// Mean guidance authority (0 in tests).
    pub mean_authority: Estimate,
    /// The model's skill in force during the step's runs, in [0, 1].
    pub skill: Estimate,
    /// The model's reliance on guidance during the step's runs, in [0, 1].
    pub reliance: Estimate,
}

/// The group's mean over learners at one run of the program (a learning curve).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct GroupRun {
    /// Step index (0-based, as everywhere in the API).
    pub step: usize,
    /// 0-based run in the step.
    pub run: u32,
    /// Mean skill in force.
    pub skill: f64,
    /// Mean reliance in force.
    pub reliance: f64,
    /// Share of learners whose run passed.
    pub pass_rate: f64,
    /// Mean cones touched.
    pub cone_hits: f64,
    /// Mean guidance authority.
    pub authority: f64,
}

/// One group.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct GroupResult {
    /// The guidance of its training steps.
    pub guidance: GuidanceChoice,
    /// Every step of the program, in order.
    pub steps: Vec<StepResult>,
    /// Mean guidance authority over all training runs (per learner, then
    /// across learners).
    pub training_authority: Estimate,
    /// Every run of the program, in order.
    pub curve: Vec<GroupRun>,
}

impl GroupResult {
    /// The test steps (baseline, post-test, retention), in order.
    pub fn tests(&self) -> impl Iterator<Item = &StepResult> {
        self.steps.iter().filter(|s| s.kind.is_test())
    }
}

/// The result of a study (`drivecoach study --json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct StudyResult {
    /// The program's name.
    pub program: String,
    /// Learners per group.
    pub learners: usize,
    /// The seed.
    pub seed: u64,
    /// Who gave θd.
    pub expert: ExpertChoice,
    /// The learning model's parameters.
    pub learner_model: LearnerModel,
    /// Simulated runs in all.
    pub runs: usize,
    /// The groups, in the order asked.
    pub groups: Vec<GroupResult>,
}

/// One run as the study keeps it.
#[derive(Debug, Clone, Copy, PartialEq)]
struct RunRecord {
    passed: bool,
    cones_hit: u32,
    rms_error_deg: f64,
    authority: f64,
    skill: f64,
    reliance: f64,
}

/// A learner going through the program: the executor's sink for each of
/// its runs, handed back with the finished run, so the learner travels
/// with its job (ticks are not looked at as they come; what the learner
/// experienced is read from the finished run).
#[derive(Debug)]
struct Trainee {
    learner: Learner,
    seed: u64,
    next: usize,
    runs: Vec<RunRecord>,
}

impl TickSink for Trainee {
    type Error = Infallible;
    fn tick(&mut self, _: &TickRecord) -> Result<(), Infallible> {
        Ok(())
    }
}

/// A checked configuration, with the program's courses loaded and its
/// runs listed.
struct Plan<'a> {
    cfg: &'a StudyConfig,
    /// `(step, run in step)` of every run of the program.
    order: Vec<(usize, u32)>,
    /// Each step's courses.
    courses: Vec<Vec<Course>>,
}

impl Plan<'_> {
    fn spec_error(&self, step: usize, source: SpecError) -> StudyError {
        StudyError::Spec {
            step: step + 1,
            kind: self.cfg.program.steps[step].kind.name(),
            source,
        }
    }

    /// The job of the trainee's next run, after the rest a retention
    /// test's gap asks for.
    fn job(&self, group: GuidanceChoice, mut t: Trainee) -> Result<Job<Trainee>, StudyError> {
        let cfg = self.cfg;
        let (step_index, run) = self.order[t.next];
        let step = &cfg.program.steps[step_index];
        if run == 0
            && let Some(hours) = step.gap_hours
        {
            t.learner.rest(&cfg.learner_model, hours);
        }
        let seed = mix_seed(t.seed, t.next as u64);
        let mut rng = ChaCha8Rng::seed_from_u64(mix_seed(seed, PLAN_SALT));
        let params = styles::vary(&t.learner.driver_params(&cfg.learner_model), &mut rng);
        let courses = &self.courses[step_index];
        let course = courses[run as usize % courses.len()].clone();
        let spec = SessionSpec {
            driver: Some(DriverSpec {
                params,
                seed: None,
                disturbance: None,
            }),
            guidance: step.guidance_in_group(group),
            speed: step.speed.clone(),
            ..SessionSpec::new(Mode::Trainee, course, cfg.expert, seed)
        };
        let session = spec
            .build(cfg.model.as_ref())
            .map_err(|e| self.spec_error(step_index, e))?;
        Ok(Job {
            session,
            stop: StopRule::TRIAL,
            sink: t,
        })
    }
}

impl StudyConfig {
    fn check(&self) -> Result<Plan<'_>, StudyError> {
        if self.learners == 0 || self.learners > MAX_LEARNERS {
            return Err(StudyError::Learners(self.learners));
        }
        let distinct = self
            .groups
            .iter()
            .enumerate()
            .all(|(i, g)| !self.groups[..i].contains(g));
        if self.groups.is_empty() || !distinct {
            return Err(StudyError::Groups);
        }
        self.program.validate()?;
        self.learner_model.validate()?;
        let mut courses = Vec::with_capacity(self.program.steps.len());
        for (i, s) in self.program.steps.iter().enumerate() {
            let loaded: Result<Vec<Course>, ProgramError> = s
                .courses
                .iter()
                .map(|c| {
                    Course::builtin(c)
                        .and_then(Result::ok)
                        .ok_or_else(|| ProgramError::Step {
                            step: i + 1,
                            kind: s.kind.name(),
                            what: format!("course `{c}` is not loadable"),
                        })
                })
                .collect();
            courses.push(loaded?);
        }
        Ok(Plan {
            cfg: self,
            order: self.program.runs().collect(),
            courses,
        })
    }

    /// Runs in the whole study.
    pub fn run_count(&self) -> usize {
        self.groups.len() * self.learners * self.program.run_count() as usize
    }
}

/// Run the study. `on_run` is called once per finished run, from any
/// thread; when it returns false the study stops ([`StudyError::Stopped`]).
pub fn run_study(
    cfg: &StudyConfig,
    on_run: &(dyn Fn() -> bool + Sync),
) -> Result<StudyResult, StudyError> {
    let plan = cfg.check()?;
    let total = plan.order.len();
    let exec = Executor {
        threads: cfg.threads,
        ..Executor::default()
    };
    let group_of = |slot: usize| cfg.groups[slot / cfg.learners];
    let open = |slot: usize| -> Result<Job<Trainee>, StudyError> {
        let seed = mix_seed(cfg.seed, (slot % cfg.learners) as u64);
        let trainee = Trainee {
            learner: cfg.learner_model.draw(mix_seed(seed, PROFILE_SALT)),
            seed,
            next: 0,
            runs: Vec::with_capacity(total),
        };
        plan.job(group_of(slot), trainee)
    };
    let close =
        |slot: usize, ran: Ran<Trainee>| -> Result<Next<Vec<RunRecord>, Trainee>, StudyError> {
            if !on_run() {
                return Err(StudyError::Stopped);
            }
            let mut t = ran.sink;
            let m = &ran.metrics;
            t.runs.push(RunRecord {
                passed: m.verdict.passed,
                cones_hit: m.cones_hit,
                rms_error_deg: m.rms_error_vs_expert_deg,
                authority: m.mean_authority,
                skill: t.learner.skill(),
                reliance: t.learner.state.reliance,
            });
            t.learner
                .practise(&cfg.learner_model, &Experience::of(m, &cfg.learner_model));
            t.next += 1;
            if t.next < total {
                Ok(Next::Again(Box::new(plan.job(group_of(slot), t)?)))
            } else {
                Ok(Next::Done(t.runs))
            }
        };
    let learners = exec.run(cfg.groups.len() * cfg.learners, &open, &close)?;
    let groups = cfg
        .groups
        .iter()
        .zip(learners.chunks(cfg.learners))
        .map(|(&guidance, runs)| group_result(&plan, guidance, runs))
        .collect();
    Ok(StudyResult {
        program: cfg.program.name.clone(),
        learners: cfg.learners,
        seed: cfg.seed,
        expert: cfg.expert,
        learner_model: cfg.learner_model.clone(),
        runs: cfg.run_count(),
        groups,
    })
}

fn group_result(
    plan: &Plan<'_>,
    guidance: GuidanceChoice,
    learners: &[Vec<RunRecord>],
) -> GroupResult {
    let program = &plan.cfg.program;
    // Per learner, the mean of `f` over the runs whose index passes `keep`.
    let per_learner = |keep: &dyn Fn(usize) -> bool, f: fn(&RunRecord) -> f64| -> Vec<f64> {
        learners
            .iter()
            .map(|runs| {
                let xs: Vec<f64> = runs
                    .iter()
                    .enumerate()
                    .filter(|(k, _)| keep(*k))
                    .map(|(_, r)| f(r))
                    .collect();
                xs.iter().sum::<f64>() / xs.len().max(1) as f64
            })
            .collect()
    };
    let steps = program
        .steps
        .iter()
        .enumerate()
        .map(|(i, s)| {
            let in_step = |k: usize| plan.order.get(k).is_some_and(|(step, _)| *step == i);
            StepResult {
                step: i,
                kind: s.kind,
                label: s.label(i),
                runs_per_learner: s.runs,
                runs: learners.len() * s.runs as usize,
                pass_rate: Estimate::rate(&per_learner(&in_step, |r| {
                    f64::from(u8::from(r.passed))
                })),
                cone_hits: Estimate::non_negative(&per_learner(&in_step, |r| {
                    f64::from(r.cones_hit)
                })),
                rms_error_vs_expert_deg: Estimate::non_negative(&per_learner(&in_step, |r| {
                    r.rms_error_deg
                })),
                mean_authority: Estimate::rate(&per_learner(&in_step, |r| r.authority)),
                skill: Estimate::rate(&per_learner(&in_step, |r| r.skill)),
                reliance: Estimate::rate(&per_learner(&in_step, |r| r.reliance)),
            }
        })
        .collect();
    let training = |k: usize| {
        plan.order
            .get(k)
            .is_some_and(|(step, _)| program.steps[*step].kind == StepKind::Training)
    };
    let n = learners.len().max(1) as f64;
    let curve = plan
        .order
        .iter()
        .enumerate()
        .map(|(k, &(step, run))| {
            let mean = |f: fn(&RunRecord) -> f64| {
                learners
                    .iter()
                    .filter_map(|rs| rs.get(k))
                    .map(f)
                    .sum::<f64>()
                    / n
            };
            GroupRun {
                step,
                run,
                skill: mean(|r| r.skill),
                reliance: mean(|r| r.reliance),
                pass_rate: mean(|r| f64::from(u8::from(r.passed))),
                cone_hits: mean(|r| f64::from(r.cones_hit)),
                authority: mean(|r| r.authority),
            }
        })
        .collect();
    GroupResult {
        guidance,
        steps,
        training_authority: Estimate::rate(&per_learner(&training, |r| r.authority)),
        curve,
    }
}

/// The human-readable tables: per group and test, the three measures with
/// their 95 % intervals, and the training authority.
pub fn markdown(result: &StudyResult) -> String {
    let ci = |e: &Estimate, digits: usize| {
        format!("{:.digits$} [{:.digits$}, {:.digits$}]", e.mean, e.lo, e.hi)
    };
    let mut out = format!(
        "Study of `{}`: {} learners per group, seed {}, expert {}; means over learners with 95 % t intervals.\n\n",
        result.program,
        result.learners,
        result.seed,
        result.expert.name()
    );
    out.push_str("| group | test | runs | pass rate | cone hits / run | RMS error vs expert, deg | skill (model) |\n");
    out.push_str("|---|---|---:|---|---|---|---|\n");
    for g in &result.groups {
        for s in g.tests() {
            out.push_str(&format!(
                "| {} | {} | {} | {} | {} | {} | {:.2} |\n",
                g.guidance.name(),
                s.label,
                s.runs,
                ci(&s.pass_rate, 2),
                ci(&s.cone_hits, 2),
                ci(&s.rms_error_vs_expert_deg, 1),
                s.skill.mean
            ));
        }
    }
    out.push_str("\n| group | mean authority in training | reliance at the post-test (model) |\n|---|---|---|\n");
    for g in &result.groups {
        let reliance = g
            .steps
            .iter()
            .find(|s| s.kind == StepKind::PostTest)
            .map_or_else(|| "–".to_owned(), |s| format!("{:.2}", s.reliance.mean));
        out.push_str(&format!(
            "| {} | {} | {} |\n",
            g.guidance.name(),
            ci(&g.training_authority, 2),
            reliance
        ));
    }
    out
}

#[cfg(test)]
mod tests;
