//! `drivecoach run`: automated trials, faster than real time — the CNN +
//! PD autopilot (the paper's trials), a simulated trainee with guidance
//! off/fixed/fading, or a synthetic expert demo.

use std::fs::File;
use std::io::BufWriter;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

use anyhow::{Context, bail};
use serde::Serialize;

use crate::expert::cnn::CnnModel;
use crate::expert::styles;
use crate::session::batch::{self, BatchSummary, ExpertChoice, SpeedSpec, TrialMode, TrialPlan};
use crate::session::metrics::TrialMetrics;
use crate::session::recorder::Recorder;
use crate::session::trial::run_trial;
use crate::sim::course::Course;
use crate::sim::speed_profile::SpeedProfile;

/// Who drives.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum RunMode {
    /// Hands off: the expert + PD guidance steer alone.
    Autopilot,
    /// A simulated trainee (`--driver`) drives with guidance (`--guidance`).
    Trainee,
    /// A synthetic expert (`--driver`) drives without guidance.
    Demo,
}

impl From<RunMode> for TrialMode {
    fn from(m: RunMode) -> Self {
        match m {
            RunMode::Autopilot => TrialMode::Autopilot,
            RunMode::Trainee => TrialMode::Trainee,
            RunMode::Demo => TrialMode::Demo,
        }
    }
}

/// Guidance authority for trainee runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum GuidanceChoice {
    /// No guidance torque.
    Off,
    /// Full, constant authority.
    Fixed,
    /// Performance-based fading.
    Fading,
}

impl From<GuidanceChoice> for batch::GuidanceChoice {
    fn from(g: GuidanceChoice) -> Self {
        match g {
            GuidanceChoice::Off => Self::Off,
            GuidanceChoice::Fixed => Self::Fixed,
            GuidanceChoice::Fading => Self::Fading,
        }
    }
}

/// Arguments of `drivecoach run`.
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// Who drives.
    #[arg(long, value_enum, default_value_t = RunMode::Autopilot)]
    pub mode: RunMode,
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
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
    /// The expert giving θd: `cnn` (the ONNX model) or a synthetic driver `d1`…`d4`.
    #[arg(long, default_value = "cnn")]
    pub expert: String,
    /// ONNX model for `--expert cnn`.
    #[arg(long, default_value = "models/expert.onnx")]
    pub model: PathBuf,
    /// Driver for `trainee` and `demo` runs (`novice`, `d1`…`d4`).
    #[arg(long, default_value = "novice")]
    pub driver: String,
    /// Guidance for trainee runs.
    #[arg(long, value_enum, default_value_t = GuidanceChoice::Fixed)]
    pub guidance: GuidanceChoice,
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
    mode: RunMode,
    trials: Vec<TrialLine>,
    #[serde(flatten)]
    summary: BatchSummary,
    wall_time_s: f64,
}

fn speed_for(spec: &str) -> anyhow::Result<SpeedSpec> {
    if spec == "random" {
        return Ok(SpeedSpec::Random);
    }
    let speed = if let Some(kmh) = spec.strip_prefix("constant:") {
        let kmh: f64 = kmh
            .parse()
            .with_context(|| format!("--speed {spec}: not a number of km/h"))?;
        SpeedSpec::Constant { kmh }
    } else {
        let text = std::fs::read_to_string(spec)
            .with_context(|| format!("--speed {spec}: reading the profile file"))?;
        let profile: SpeedProfile = serde_json::from_str(&text)
            .with_context(|| format!("--speed {spec}: not a speed profile"))?;
        SpeedSpec::Profile { profile }
    };
    // Validate once up front (the profile does not depend on the trial).
    speed
        .profile(&mut rand::SeedableRng::seed_from_u64(0))
        .with_context(|| format!("--speed {spec}"))?;
    Ok(speed)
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

/// Run it.
pub fn run(args: RunArgs) -> anyhow::Result<()> {
    let course = load_course(args.course.as_ref())?;
    let model: Option<Arc<CnnModel>> = if args.expert == "cnn" {
        Some(load_model(&args.model)?)
    } else {
        None
    };
    let Some(expert) = ExpertChoice::by_name(&args.expert, model.as_ref()) else {
        bail!(
            "--expert {}: expected `cnn` or one of d1, d2, d3, d4",
            args.expert
        );
    };
    let driver = styles::by_name(&args.driver).with_context(|| {
        format!(
            "--driver {}: expected novice, d1, d2, d3 or d4",
            args.driver
        )
    })?;
    let plan = TrialPlan {
        mode: args.mode.into(),
        course,
        speed: speed_for(&args.speed)?,
        expert,
        driver,
        guidance: args.guidance.into(),
        seed: args.seed,
    };
    if let Some(out) = &args.out {
        std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    }
    let started = Instant::now();
    let mut lines = Vec::with_capacity(args.trials);
    for trial in 0..args.trials {
        let seed = plan.trial_seed(trial);
        let session = plan.session(trial)?;
        let outcome = match &args.out {
            Some(dir) => {
                let path = dir.join(format!("trial{trial:04}.mcap"));
                let file =
                    File::create(&path).with_context(|| format!("creating {}", path.display()))?;
                run_trial(session, Some(Recorder::new(BufWriter::new(file))?))?
            }
            None => run_trial::<std::io::Cursor<Vec<u8>>>(session, None)?,
        };
        if !args.json {
            let m = &outcome.metrics;
            println!(
                "trial {trial:3}  completed {:5}  cones {:2}  speed {:4.1}–{:4.1} km/h  peak θ {:5.1}°  rms θ̇ {:5.1}°/s  reversals {:5.1}/min  peak a_y {:4.2} m/s²  peak jerk {:5.1} m/s³",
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
        lines.push(TrialLine {
            trial,
            seed,
            metrics: outcome.metrics,
        });
    }
    let metrics: Vec<TrialMetrics> = lines.iter().map(|l| l.metrics.clone()).collect();
    let report = Report {
        mode: args.mode,
        summary: BatchSummary::of(&metrics),
        wall_time_s: started.elapsed().as_secs_f64(),
        trials: lines,
    };
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        let s = &report.summary;
        println!(
            "{} trials: {} completed, {} cone-free (success {:.1} %), {} cones hit; means: peak θ {:.1}°, rms θ̇ {:.1}°/s, reversals {:.1}/min, peak a_y {:.2} m/s², rms error vs expert {:.2}°; {:.2} s wall",
            report.trials.len(),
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
