//! The evaluation report (`drivecoach report`): the paper's 17 autopilot
//! trials and its figures 8–12, many more trials for a success rate, the
//! smoothness comparison against the synthetic experts on the same speed
//! traces, and the simulated novice with guidance off, fixed and fading.
//!
//! Everything runs headless through the batch executor
//! ([`crate::session::batch`]) on [`TrialPlan`]s; trial `i` of a batch has
//! seed `mix_seed(seed, i)`, exactly as `drivecoach run`, so any row of
//! the report can be re-run there. The numbers are whatever the model
//! does: nothing here tunes or filters them.
//!
//! Layer: depends on `session`, `expert` and `sim`; nothing depends on it.
//! Writing files happens only in [`write`].

pub mod compare;
pub mod plots;
pub mod table;
#[cfg(test)]
mod tests;

use std::num::NonZeroUsize;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use serde::Serialize;

use crate::expert::cnn::CnnModel;
use crate::guidance::GuidanceConfig;
use crate::session::batch::{BatchSummary, Executor, Job, Next, Ran, StopRule, mean};
use crate::session::messages::TickRecord;
use crate::session::metrics::TrialMetrics;
use crate::session::spec::{
    DriverChoice, DriverSpec, ExpertChoice, GuidanceChoice, Mode, SessionSpec, SpecError, TrialPlan,
};
use crate::sim::course::Course;
use crate::sim::seed::mix_seed;
use crate::sim::speed_profile::RandomProfileSpec;
use compare::{Smoothness, cone_hit_cut, smoothness};

/// The bar for the many-trial success rate.
pub const TARGET_SUCCESS_RATE: f64 = 0.99;
/// The bar for the cut in the novice's cone hits that guidance brings.
pub const TARGET_CONE_HIT_CUT: f64 = 0.8;
/// The bar for the wall time of the 17 paper trials, s.
pub const TARGET_PAPER_WALL_S: f64 = 5.0;
/// Traces of fig. 8 (CNN vs experts on one speed trace each).
pub const FIG8_TRACES: usize = 2;

/// What to run.
#[derive(Debug, Clone)]
pub struct ReportConfig {
    /// Who gives θd: the CNN (what the report is for) or, in tests, a
    /// synthetic expert.
    pub expert: ExpertChoice,
    /// The CNN, when the expert is the CNN.
    pub model: Option<Arc<CnnModel>>,
    /// How the report names it: the model file as the user gave it.
    pub expert_label: String,
    /// The course.
    pub course: Course,
    /// Where the course came from (a file as named, or "built-in").
    pub course_source: String,
    /// Base seed.
    pub seed: u64,
    /// Paper trials (17).
    pub trials: usize,
    /// Trials for the success rate (500).
    pub many: usize,
    /// Simulated novice trials per guidance mode (40).
    pub novice_trials: usize,
    /// Worker threads for the parallel batches.
    pub threads: NonZeroUsize,
}

/// Why the report could not be made.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// A trial could not be built.
    #[error("running trials: {0}")]
    Spec(#[from] SpecError),
    /// A file could not be written.
    #[error("writing {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The JSON could not be encoded.
    #[error("encoding report.json: {0}")]
    Json(#[from] serde_json::Error),
    /// A plot failed.
    #[error(transparent)]
    Plot(#[from] plots::PlotError),
}

/// What was run.
#[derive(Debug, Clone, Serialize)]
pub struct Setup {
    /// The expert giving θd: the model file.
    pub model: String,
    /// The model's own `metrics` metadata (training/test scores), if any.
    pub model_metrics: Option<serde_json::Value>,
    /// The course's name.
    pub course: String,
    /// Where it came from.
    pub course_source: String,
    /// Base seed; trial `i` of each batch has seed `mix_seed(seed, i)`.
    pub seed: u64,
    /// Paper trials.
    pub trials: usize,
    /// Trials for the success rate.
    pub many: usize,
    /// Novice trials per guidance mode.
    pub novice_trials: usize,
    /// Worker threads.
    pub threads: usize,
    /// Lowest speed of the random profiles, km/h.
    pub speed_min_kmh: f64,
    /// Highest speed of the random profiles, km/h.
    pub speed_max_kmh: f64,
    /// Guidance of the autopilot trials.
    pub autopilot_guidance: GuidanceConfig,
}

/// One trial's row.
#[derive(Debug, Clone, Serialize)]
pub struct TrialLine {
    /// Index in its batch.
    pub trial: usize,
    /// Its seed.
    pub seed: u64,
    /// Its metrics.
    #[serde(flatten)]
    pub metrics: TrialMetrics,
}

/// The paper trials.
#[derive(Debug, Clone, Serialize)]
pub struct PaperTrials {
    /// Every trial.
    pub trials: Vec<TrialLine>,
    /// Success rate and means.
    #[serde(flatten)]
    pub summary: BatchSummary,
    /// Wall time of the run, s (on the batch executor, like `drivecoach run`).
    pub wall_time_s: f64,
    /// The bar for it, s.
    pub target_wall_time_s: f64,
}

/// The many-trial success rate.
#[derive(Debug, Clone, Serialize)]
pub struct ManyTrials {
    /// Trials run.
    pub trials: usize,
    /// Success rate and means.
    #[serde(flatten)]
    pub summary: BatchSummary,
    /// The bar.
    pub target_success_rate: f64,
    /// Whether the bar is met.
    pub meets_target: bool,
}

/// The novice with one guidance mode.
#[derive(Debug, Clone, Serialize)]
pub struct NoviceMode {
    /// The guidance.
    pub guidance: GuidanceChoice,
    /// Trials run.
    pub trials: usize,
    /// Success rate and means (`mean_rms_error_vs_expert_deg` is against the CNN).
    #[serde(flatten)]
    pub summary: BatchSummary,
    /// Mean guidance authority.
    pub mean_authority: f64,
}

/// The simulated novice.
#[derive(Debug, Clone, Serialize)]
pub struct Novice {
    /// Off, fixed, fading.
    pub modes: Vec<NoviceMode>,
    /// Cut in cone hits from off to fixed (`None`: no hits without guidance).
    pub cut_fixed: Option<f64>,
    /// Cut in cone hits from off to fading.
    pub cut_fading: Option<f64>,
    /// The bar for both cuts.
    pub target_cut: f64,
}

/// All the numbers (report.json).
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    /// What was run.
    pub setup: Setup,
    /// The paper trials.
    pub paper: PaperTrials,
    /// The success rate over many trials.
    pub many: ManyTrials,
    /// CNN vs synthetic experts on the paper trials' speed traces.
    pub smoothness: Smoothness,
    /// The simulated novice.
    pub novice: Novice,
    /// Wall time of the whole report, s.
    pub total_wall_time_s: f64,
}

/// The report and the traces its figures draw.
#[derive(Debug, Clone)]
pub struct Evaluation {
    /// The numbers.
    pub report: Report,
    /// The course.
    pub course: Course,
    /// Ticks of each paper trial.
    pub paper_ticks: Vec<Vec<TickRecord>>,
    /// Per synthetic expert, its ticks on the first [`FIG8_TRACES`] traces.
    pub expert_ticks: Vec<(String, Vec<Vec<TickRecord>>)>,
}

fn seeds(base: u64, n: usize) -> Vec<u64> {
    (0..n).map(|i| mix_seed(base, i as u64)).collect()
}

/// A finished trial as the report keeps it.
#[derive(Debug, Clone)]
pub struct TrialOutcome {
    /// Its ticks (empty unless kept).
    pub ticks: Vec<TickRecord>,
    /// Its metrics.
    pub metrics: TrialMetrics,
}

impl From<std::convert::Infallible> for ReportError {
    fn from(never: std::convert::Infallible) -> Self {
        match never {}
    }
}

/// Trials `first..first + n` of `plan` on the executor, in order.
fn run_trials(
    cfg: &ReportConfig,
    plan: &TrialPlan,
    first: usize,
    n: usize,
    keep_ticks: bool,
    on_done: &(dyn Fn() + Sync),
) -> Result<Vec<TrialOutcome>, ReportError> {
    let exec = Executor {
        threads: cfg.threads,
        ..Executor::default()
    };
    let open = |i: usize| -> Result<Job<()>, ReportError> {
        Ok(Job {
            session: plan.trial(first + i).build(cfg.model.as_ref())?,
            stop: StopRule::TRIAL,
            sink: (),
        })
    };
    let close = |_: usize, ran: Ran<()>| -> Result<Next<TrialOutcome, ()>, ReportError> {
        on_done();
        Ok(Next::Done(TrialOutcome {
            ticks: if keep_ticks { ran.ticks } else { Vec::new() },
            metrics: ran.metrics,
        }))
    };
    exec.run(n, &open, &close)
}

fn lines(seeds: &[u64], outcomes: &[TrialOutcome]) -> Vec<TrialLine> {
    outcomes
        .iter()
        .zip(seeds)
        .enumerate()
        .map(|(trial, (o, &seed))| TrialLine {
            trial,
            seed,
            metrics: o.metrics.clone(),
        })
        .collect()
}

fn summary(outcomes: &[TrialOutcome]) -> BatchSummary {
    BatchSummary::of(&outcomes.iter().map(|o| &o.metrics).collect::<Vec<_>>())
}

/// Run every trial of the report. `on_trial` is called once per finished
/// trial with the name of its stage, from any thread.
pub fn evaluate(
    cfg: &ReportConfig,
    on_trial: &(dyn Fn(&str) + Sync),
) -> Result<Evaluation, ReportError> {
    let started = Instant::now();
    let speed_spec = RandomProfileSpec::default();
    let plan = |mode, driver: Option<DriverChoice>, guidance: GuidanceChoice| TrialPlan {
        spec: SessionSpec {
            driver: driver.map(DriverSpec::from),
            guidance: guidance.into(),
            ..SessionSpec::new(mode, cfg.course.clone(), cfg.expert, 0)
        },
        seed: cfg.seed,
    };
    let autopilot = plan(Mode::Autopilot, None, GuidanceChoice::Fixed);

    // 1. The paper trials, timed, as `drivecoach run` runs them.
    let paper_seeds = seeds(cfg.seed, cfg.trials);
    let paper_started = Instant::now();
    let paper = run_trials(cfg, &autopilot, 0, cfg.trials, true, &|| {
        on_trial("paper trials");
    })?;
    let paper_wall_s = paper_started.elapsed().as_secs_f64();

    // 2. The synthetic experts on the same speed traces (demo: no guidance).
    let experts = [
        DriverChoice::D1,
        DriverChoice::D2,
        DriverChoice::D3,
        DriverChoice::D4,
    ];
    let mut expert_runs = Vec::with_capacity(experts.len());
    for driver in experts {
        let demo = plan(Mode::Demo, Some(driver), GuidanceChoice::Off);
        let outcomes = run_trials(cfg, &demo, 0, cfg.trials, true, &|| {
            on_trial("experts on the same traces");
        })?;
        expert_runs.push((driver.name().to_owned(), outcomes));
    }

    // 3. Many trials. The first ones are the paper trials (same seeds), so
    // only the rest are run.
    let mut many: Vec<TrialMetrics> = paper
        .iter()
        .take(cfg.many)
        .map(|o| o.metrics.clone())
        .collect();
    let rest = cfg.many.saturating_sub(many.len());
    let more = run_trials(cfg, &autopilot, many.len(), rest, false, &|| {
        on_trial("many trials");
    })?;
    many.extend(more.into_iter().map(|o| o.metrics));

    // 4. The simulated novice, guidance off / fixed / fading.
    let mut modes = Vec::with_capacity(3);
    for guidance in [
        GuidanceChoice::Off,
        GuidanceChoice::Fixed,
        GuidanceChoice::Fading,
    ] {
        let trainee = plan(Mode::Trainee, Some(DriverChoice::Novice), guidance);
        let outcomes = run_trials(cfg, &trainee, 0, cfg.novice_trials, false, &|| {
            on_trial("simulated novice");
        })?;
        modes.push(NoviceMode {
            guidance,
            trials: outcomes.len(),
            summary: summary(&outcomes),
            mean_authority: mean(outcomes.iter().map(|o| o.metrics.mean_authority)),
        });
    }
    let hits = |g: GuidanceChoice| {
        modes
            .iter()
            .find(|m| m.guidance == g)
            .map_or(0, |m| m.summary.total_cones_hit)
    };
    let novice = Novice {
        cut_fixed: cone_hit_cut(hits(GuidanceChoice::Off), hits(GuidanceChoice::Fixed)),
        cut_fading: cone_hit_cut(hits(GuidanceChoice::Off), hits(GuidanceChoice::Fading)),
        target_cut: TARGET_CONE_HIT_CUT,
        modes,
    };

    let traces: Vec<(usize, u64)> = paper_seeds.iter().copied().enumerate().collect();
    let smooth = smoothness(
        &traces,
        &paper.iter().map(|o| &o.metrics).collect::<Vec<_>>(),
        &expert_runs
            .iter()
            .map(|(name, os)| (name.clone(), os.iter().map(|o| &o.metrics).collect()))
            .collect::<Vec<_>>(),
    );
    let many_summary = BatchSummary::of(&many.iter().collect::<Vec<_>>());
    let report = Report {
        setup: Setup {
            model: cfg.expert_label.clone(),
            model_metrics: match (&cfg.expert, &cfg.model) {
                (ExpertChoice::Cnn, Some(model)) => model.metadata().json("metrics"),
                _ => None,
            },
            course: cfg.course.name.clone(),
            course_source: cfg.course_source.clone(),
            seed: cfg.seed,
            trials: cfg.trials,
            many: cfg.many,
            novice_trials: cfg.novice_trials,
            threads: cfg.threads.get(),
            speed_min_kmh: speed_spec.min_mps * 3.6,
            speed_max_kmh: speed_spec.max_mps * 3.6,
            autopilot_guidance: autopilot.spec.guidance_config(),
        },
        paper: PaperTrials {
            trials: lines(&paper_seeds, &paper),
            summary: summary(&paper),
            wall_time_s: paper_wall_s,
            target_wall_time_s: TARGET_PAPER_WALL_S,
        },
        many: ManyTrials {
            trials: many.len(),
            meets_target: many_summary.success_rate >= TARGET_SUCCESS_RATE,
            summary: many_summary,
            target_success_rate: TARGET_SUCCESS_RATE,
        },
        smoothness: smooth,
        novice,
        total_wall_time_s: started.elapsed().as_secs_f64(),
    };
    let expert_ticks = expert_runs
        .into_iter()
        .map(|(name, os)| {
            let ticks = os.into_iter().take(FIG8_TRACES).map(|o| o.ticks).collect();
            (name, ticks)
        })
        .collect();
    Ok(Evaluation {
        report,
        course: cfg.course.clone(),
        paper_ticks: paper.into_iter().map(|o| o.ticks).collect(),
        expert_ticks,
    })
}

/// File names written by [`write`].
pub const REPORT_MD: &str = "report.md";
/// The machine-readable numbers.
pub const REPORT_JSON: &str = "report.json";

/// Write report.md, report.json and the figures into `dir` (created if
/// needed); returns the files written.
pub fn write(dir: &Path, eval: &Evaluation) -> Result<Vec<PathBuf>, ReportError> {
    let io = |path: &Path| {
        let path = path.to_owned();
        move |source| ReportError::Io { path, source }
    };
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    let mut written = Vec::new();
    let json_path = dir.join(REPORT_JSON);
    let json = serde_json::to_string_pretty(&eval.report)?;
    std::fs::write(&json_path, json + "\n").map_err(io(&json_path))?;
    written.push(json_path);
    let md_path = dir.join(REPORT_MD);
    std::fs::write(&md_path, table::markdown(&eval.report)).map_err(io(&md_path))?;
    written.push(md_path);
    written.extend(plots::draw_all(dir, eval)?);
    Ok(written)
}
