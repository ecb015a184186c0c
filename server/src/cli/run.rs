//! `drivecoach run`: automated trials, faster than real time — the CNN +
//! PD autopilot (the paper's trials), a simulated trainee with guidance
//! off/fixed/fading, or a synthetic expert demo.

use std::fs::File;
use std::io::BufWriter;
use std::num::NonZeroUsize;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

use anyhow::Context;
use serde::Serialize;

use crate::expert::cnn::CnnModel;
use crate::recording::recorder::{RecordError, Recorder};
use crate::session::batch::{BatchSummary, Executor, Job, Next, Ran, StopRule, TickSink};
use crate::session::messages::TickRecord;
use crate::session::metrics::TrialMetrics;
use crate::session::spec::{
    DriverChoice, ExpertChoice, GuidanceChoice, Mode, SessionSpec, SpeedSpec, TrialPlan,
};
use crate::sim::course::Course;
use crate::sim::plant::PlantParams;
use crate::sim::speed_profile::SpeedProfile;
use crate::sim::time::SimTime;

/// Fail reasons printed per trial (the JSON has them all).
const MAX_REASONS_SHOWN: usize = 5;

/// Arguments of `drivecoach run`.
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// Who drives.
    #[arg(long, value_enum, default_value_t = Mode::Autopilot)]
    pub mode: Mode,
    /// Number of trials.
    #[arg(long, default_value_t = 17)]
    pub trials: usize,
    /// Course file (default: the built-in slalom).
    #[arg(long)]
    pub course: Option<PathBuf>,
    /// Seed of the trials' randomness.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Speed: `random` (smooth random profiles in 15–60 km/h), `constant:KMH`,
    /// or a JSON file with a speed profile (`{"kind":"knots","times_s":[…],"speeds_mps":[…]}`).
    #[arg(long, default_value = "random")]
    pub speed: String,
    /// Write each trial's recording here.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Wall-clock start of the recordings' log times: RFC 3339 or seconds
    /// since 1970 (default: now). The same start, seed and arguments give
    /// byte-identical recordings.
    #[arg(long, value_parser = crate::recording::parse_wall_clock)]
    pub clock: Option<u64>,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
    /// The expert giving θd: the CNN (the ONNX model) or a synthetic expert.
    #[arg(long, value_enum, default_value_t = ExpertChoice::Cnn)]
    pub expert: ExpertChoice,
    /// ONNX model for `--expert cnn`.
    #[arg(long, default_value = "models/expert.onnx")]
    pub model: PathBuf,
    /// Driver of `trainee` and `demo` runs.
    #[arg(long, value_enum, default_value_t = DriverChoice::Novice)]
    pub driver: DriverChoice,
    /// Guidance of trainee runs.
    #[arg(long, value_enum, default_value_t = GuidanceChoice::Fixed)]
    pub guidance: GuidanceChoice,
    /// Worker threads (default: every core). Results do not depend on it.
    #[arg(long)]
    pub threads: Option<NonZeroUsize>,
}

#[derive(Debug, Serialize)]
struct TrialLine {
    trial: usize,
    seed: u64,
    #[serde(flatten)]
    metrics: TrialMetrics,
}

#[derive(Debug, Serialize)]
struct Report {
    mode: Mode,
    trials: Vec<TrialLine>,
    #[serde(flatten)]
    summary: BatchSummary,
    wall_time_s: f64,
}

fn speed_for(spec: &str) -> anyhow::Result<SpeedSpec> {
    if spec == "random" {
        return Ok(SpeedSpec::Random { seed: None });
    }
    if let Some(kmh) = spec.strip_prefix("constant:") {
        let kmh: f64 = kmh
            .parse()
            .with_context(|| format!("--speed {spec}: not a number of km/h"))?;
        return Ok(SpeedSpec::Constant { kmh });
    }
    let text = std::fs::read_to_string(spec)
        .with_context(|| format!("--speed {spec}: reading the profile file"))?;
    let profile: SpeedProfile = serde_json::from_str(&text)
        .with_context(|| format!("--speed {spec}: not a speed profile"))?;
    Ok(SpeedSpec::Profile { profile })
}

/// The course file given, or the built-in slalom.
pub(crate) fn load_course(path: Option<&PathBuf>) -> anyhow::Result<Course> {
    Ok(match path {
        Some(path) => {
            Course::load(path).with_context(|| format!("loading course {}", path.display()))?
        }
        None => Course::default_slalom()?,
    })
}

/// The CNN model, checked and optimised.
pub(crate) fn load_model(path: &std::path::Path) -> anyhow::Result<Arc<CnnModel>> {
    CnnModel::load(path).with_context(|| format!("loading model {}", path.display()))
}

/// The batch the arguments describe.
pub fn plan_of(args: &RunArgs, course: Course) -> anyhow::Result<TrialPlan> {
    let driver = match args.mode {
        Mode::Autopilot => None,
        Mode::Trainee | Mode::Demo => Some(args.driver.into()),
    };
    let spec = SessionSpec {
        mode: args.mode,
        course,
        expert: Some(args.expert),
        driver,
        guidance: args.guidance.into(),
        speed: speed_for(&args.speed)?,
        seed: 0,
        plant: PlantParams::default(),
        label: Default::default(),
        wheel: Default::default(),
    };
    spec.validate()
        .with_context(|| format!("--mode {}", args.mode.name()))?;
    Ok(TrialPlan {
        spec,
        seed: args.seed,
    })
}

/// A trial's recording file, or none.
enum TrialFile {
    None,
    File(PathBuf, Box<Recorder<BufWriter<File>>>),
}

impl TickSink for TrialFile {
    type Error = RecordError;
    fn tick(&mut self, tick: &TickRecord) -> Result<(), RecordError> {
        match self {
            TrialFile::None => Ok(()),
            TrialFile::File(_, r) => r.tick(SimTime::from_ticks(tick.tick), tick),
        }
    }
}

/// Run it.
pub fn run(args: RunArgs) -> anyhow::Result<()> {
    let course = load_course(args.course.as_ref())?;
    let model: Option<Arc<CnnModel>> = if args.expert == ExpertChoice::Cnn {
        Some(load_model(&args.model)?)
    } else {
        None
    };
    let plan = plan_of(&args, course)?;
    if let Some(out) = &args.out {
        std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    }
    let exec = Executor {
        threads: args
            .threads
            .unwrap_or_else(crate::session::batch::default_threads),
        ..Executor::default()
    };
    let started = Instant::now();
    let clock = args.clock.unwrap_or_else(crate::recording::wall_clock_ns);
    let open = |trial: usize| -> anyhow::Result<Job<TrialFile>> {
        let session = plan.trial(trial).build(model.as_ref())?;
        let sink = match &args.out {
            Some(dir) => {
                let path = dir.join(format!("trial{trial:04}.mcap"));
                let file =
                    File::create(&path).with_context(|| format!("creating {}", path.display()))?;
                let mut rec = Recorder::new(BufWriter::new(file))?;
                rec.meta(SimTime::default(), &session.meta().started_at(clock))?;
                TrialFile::File(path, Box::new(rec))
            }
            None => TrialFile::None,
        };
        Ok(Job {
            session,
            stop: StopRule::TRIAL,
            sink,
        })
    };
    let close = |trial: usize, ran: Ran<TrialFile>| -> anyhow::Result<Next<TrialLine, TrialFile>> {
        if let TrialFile::File(path, rec) = ran.sink {
            let mut w = (*rec).finish(ran.session.run().state().time, &ran.summary)?;
            std::io::Write::flush(&mut w).with_context(|| format!("writing {}", path.display()))?;
        }
        Ok(Next::Done(TrialLine {
            trial,
            seed: plan.trial_seed(trial),
            metrics: ran.metrics,
        }))
    };
    let lines = exec.run(args.trials, &open, &close)?;
    let wall_time_s = started.elapsed().as_secs_f64();
    if !args.json {
        for TrialLine {
            trial, metrics: m, ..
        } in &lines
        {
            let verdict = if m.verdict.passed { "PASS" } else { "FAIL" };
            let assisted = if m.assistance.assisted {
                "  assisted"
            } else {
                ""
            };
            outln!(
                "trial {trial:3}  {verdict}  score {:3}{assisted}  hands off {:.1} s  guidance work {:.0} %",
                m.score,
                m.assistance.hands_off_s,
                100.0 * m.assistance.guidance_work_share
            );
            for r in m.verdict.reasons.iter().take(MAX_REASONS_SHOWN) {
                outln!("            {:6.2} s  {}", r.time_s, r.text);
            }
            let more = m.verdict.reasons.len().saturating_sub(MAX_REASONS_SHOWN)
                + m.verdict.omitted as usize;
            if more > 0 {
                outln!("            … and {more} more");
            }
            outln!(
                "            completed {:5}  cones {:2}  speed {:4.1}–{:4.1} km/h  peak θ {:5.1}°  rms θ̇ {:5.1}°/s  reversals {:5.1}/min  peak a_y {:4.2} m/s²  peak jerk {:5.1} m/s³",
                m.completed,
                m.cones_hit,
                m.speed_min_kmh,
                m.speed_max_kmh,
                m.peak_wheel_angle_deg,
                m.rms_steering_rate_degps,
                m.reversal_rate_per_min,
                m.peak_lateral_accel_mps2,
                m.peak_lateral_jerk_mps3
            );
        }
    }
    let metrics: Vec<TrialMetrics> = lines.iter().map(|l| l.metrics.clone()).collect();
    let report = Report {
        mode: args.mode,
        summary: BatchSummary::of(&metrics),
        wall_time_s,
        trials: lines,
    };
    if args.json {
        outln!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        let s = &report.summary;
        outln!(
            "{} trials: {} passed, {} assisted, {} completed, {} cone-free (success {:.1} %), {} cones hit; means: peak θ {:.1}°, rms θ̇ {:.1}°/s, reversals {:.1}/min, peak a_y {:.2} m/s², rms error vs expert {:.2}°; {:.2} s wall",
            report.trials.len(),
            s.passed,
            s.assisted,
            s.completed,
            s.cone_free,
            100.0 * s.success_rate,
            s.total_cones_hit,
            s.mean_peak_wheel_angle_deg,
            s.mean_rms_steering_rate_degps,
            s.mean_reversal_rate_per_min,
            s.mean_peak_lateral_accel_mps2,
            s.mean_rms_error_vs_expert_deg,
            report.wall_time_s
        );
    }
    Ok(())
}
