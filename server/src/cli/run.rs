//! `drivecoach run`: automated trials, faster than real time — the CNN +
//! PD autopilot (the paper's trials), a simulated trainee with guidance
//! off/fixed/fading, or a synthetic expert demo.

use std::fs::File;
use std::io::BufWriter;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

use anyhow::{Context, bail};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use crate::dataset::mix_seed;
use crate::expert::Expert;
use crate::expert::cnn::{CnnExpert, CnnModel};
use crate::expert::driver::HumanDriver;
use crate::expert::styles;
use crate::guidance::{AuthorityMode, FadingParams, GuidanceConfig};
use crate::session::live::{Pilot, Session, SessionSetup, SpeedControl};
use crate::session::metrics::TrialMetrics;
use crate::session::recorder::Recorder;
use crate::session::trial::{MAX_TRIAL_S, run_trial};
use crate::sim::course::Course;
use crate::sim::plant::PlantParams;
use crate::sim::speed_profile::{RandomProfileSpec, SpeedProfile};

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
    success_rate: f64,
    completed: usize,
    cone_free: usize,
    mean_peak_wheel_angle_deg: f64,
    mean_rms_steering_rate_degps: f64,
    mean_reversal_rate_per_min: f64,
    mean_peak_lateral_accel_mps2: f64,
    mean_rms_error_vs_expert_deg: f64,
    total_cones_hit: u32,
    wall_time_s: f64,
}

fn speed_for(spec: &str, rng: &mut ChaCha8Rng) -> anyhow::Result<SpeedProfile> {
    if spec == "random" {
        return Ok(SpeedProfile::random(
            &RandomProfileSpec::default(),
            MAX_TRIAL_S,
            rng,
        ));
    }
    if let Some(kmh) = spec.strip_prefix("constant:") {
        let kmh: f64 = kmh
            .parse()
            .with_context(|| format!("--speed {spec}: not a number of km/h"))?;
        let p = SpeedProfile::Constant {
            speed_mps: kmh / 3.6,
        };
        p.validate().with_context(|| format!("--speed {spec}"))?;
        return Ok(p);
    }
    let text = std::fs::read_to_string(spec)
        .with_context(|| format!("--speed {spec}: reading the profile file"))?;
    let p: SpeedProfile = serde_json::from_str(&text)
        .with_context(|| format!("--speed {spec}: not a speed profile"))?;
    p.validate().with_context(|| format!("--speed {spec}"))?;
    Ok(p)
}

fn guidance_for(args: &RunArgs) -> GuidanceConfig {
    let mode = match (args.mode, args.guidance) {
        (RunMode::Autopilot, _) | (RunMode::Trainee, GuidanceChoice::Fixed) => {
            AuthorityMode::Fixed { authority: 1.0 }
        }
        (RunMode::Demo, _) | (RunMode::Trainee, GuidanceChoice::Off) => AuthorityMode::Off,
        (RunMode::Trainee, GuidanceChoice::Fading) => {
            AuthorityMode::Fading(FadingParams::default())
        }
    };
    GuidanceConfig {
        mode,
        ..GuidanceConfig::default()
    }
}

fn mean(xs: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = xs.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    if n == 0 { 0.0 } else { s / n as f64 }
}

/// Run it.
pub fn run(args: RunArgs) -> anyhow::Result<()> {
    let course = match &args.course {
        Some(path) => {
            Course::load(path).with_context(|| format!("loading course {}", path.display()))?
        }
        None => Course::default_slalom()?,
    };
    let model: Option<Arc<CnnModel>> = if args.expert == "cnn" {
        Some(
            CnnModel::load(&args.model)
                .with_context(|| format!("loading model {}", args.model.display()))?,
        )
    } else if styles::by_name(&args.expert).is_none() {
        bail!(
            "--expert {}: expected `cnn` or one of d1, d2, d3, d4",
            args.expert
        );
    } else {
        None
    };
    let driver = styles::by_name(&args.driver).with_context(|| {
        format!(
            "--driver {}: expected novice, d1, d2, d3 or d4",
            args.driver
        )
    })?;
    if let Some(out) = &args.out {
        std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    }
    let started = Instant::now();
    let mut lines = Vec::with_capacity(args.trials);
    for trial in 0..args.trials {
        let seed = mix_seed(args.seed, trial as u64);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let profile = speed_for(&args.speed, &mut rng)?;
        let expert: Box<dyn Expert> = match &model {
            Some(m) => Box::new(CnnExpert::new(m)?),
            None => Box::new(HumanDriver::new(
                styles::by_name(&args.expert).unwrap_or_else(|| styles::expert(0)),
                seed,
            )),
        };
        let pilot = match args.mode {
            RunMode::Autopilot => Pilot::HandsOff,
            RunMode::Trainee | RunMode::Demo => {
                Pilot::Simulated(Box::new(HumanDriver::new(driver.clone(), seed ^ 1)))
            }
        };
        let setup = SessionSetup {
            mode: format!("{:?}", args.mode).to_lowercase(),
            course: course.clone(),
            plant: PlantParams::default(),
            guidance: guidance_for(&args),
            speed: SpeedControl::Profile { profile },
            seed,
        };
        let session = Session::new(setup, expert, pilot)?;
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
    let n = lines.len().max(1) as f64;
    let ok = |l: &&TrialLine| {
        l.metrics.completed && l.metrics.cones_hit == 0 && l.metrics.sets_entered == 0
    };
    let report = Report {
        mode: args.mode,
        success_rate: lines.iter().filter(ok).count() as f64 / n,
        completed: lines.iter().filter(|l| l.metrics.completed).count(),
        cone_free: lines.iter().filter(ok).count(),
        mean_peak_wheel_angle_deg: mean(lines.iter().map(|l| l.metrics.peak_wheel_angle_deg)),
        mean_rms_steering_rate_degps: mean(lines.iter().map(|l| l.metrics.rms_steering_rate_degps)),
        mean_reversal_rate_per_min: mean(lines.iter().map(|l| l.metrics.reversal_rate_per_min)),
        mean_peak_lateral_accel_mps2: mean(lines.iter().map(|l| l.metrics.peak_lateral_accel_mps2)),
        mean_rms_error_vs_expert_deg: mean(lines.iter().map(|l| l.metrics.rms_error_vs_expert_deg)),
        total_cones_hit: lines.iter().map(|l| l.metrics.cones_hit).sum(),
        wall_time_s: started.elapsed().as_secs_f64(),
        trials: lines,
    };
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        println!(
            "{} trials: {} completed, {} cone-free (success {:.1} %), {} cones hit; means: peak θ {:.1}°, rms θ̇ {:.1}°/s, reversals {:.1}/min, peak a_y {:.2} m/s², rms error vs expert {:.2}°; {:.2} s wall",
            report.trials.len(),
            report.completed,
            report.cone_free,
            100.0 * report.success_rate,
            report.total_cones_hit,
            report.mean_peak_wheel_angle_deg,
            report.mean_rms_steering_rate_degps,
            report.mean_reversal_rate_per_min,
            report.mean_peak_lateral_accel_mps2,
            report.mean_rms_error_vs_expert_deg,
            report.wall_time_s
        );
    }
    Ok(())
}
