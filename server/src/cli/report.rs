//! `drivecoach report`: the evaluation report — the paper's trials and
//! figures, the success rate over many trials, the smoothness comparison
//! and the simulated novice — written as markdown, JSON and PNG.

use std::num::NonZeroUsize;
use std::path::PathBuf;

use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};

use super::run::{load_course, load_model};
use crate::expert::styles::EXPERT_COUNT;
use crate::report::{self, ReportConfig};
use crate::session::batch::default_threads;

/// Arguments of `drivecoach report`.
#[derive(Debug, clap::Args)]
pub struct ReportArgs {
    /// Directory for report.md, report.json and the figures (created if needed).
    #[arg(long)]
    pub out: PathBuf,
    /// ONNX model of the CNN expert.
    #[arg(long, default_value = "models/expert.onnx")]
    pub model: PathBuf,
    /// Course file (default: the built-in slalom).
    #[arg(long)]
    pub course: Option<PathBuf>,
    /// Base seed; trial i of every batch has the seed `drivecoach run --seed` gives it.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Paper trials: CNN autopilot at random speed profiles, 15–60 km/h.
    #[arg(long, default_value_t = 17)]
    pub trials: usize,
    /// CNN autopilot trials for the success rate.
    #[arg(long, default_value_t = 500)]
    pub many: usize,
    /// Simulated novice trials per guidance mode (off, fixed, fading).
    #[arg(long, default_value_t = 40)]
    pub novice_trials: usize,
    /// Worker threads (default: every core).
    #[arg(long)]
    pub threads: Option<NonZeroUsize>,
    /// Print report.json to standard output instead of a short summary.
    #[arg(long)]
    pub json: bool,
}

/// Run it.
pub fn run(args: ReportArgs) -> anyhow::Result<()> {
    let course = load_course(args.course.as_ref())?;
    let model = load_model(&args.model)?;
    let cfg = ReportConfig {
        model: Some(model),
        expert: crate::session::spec::ExpertChoice::Cnn,
        expert_label: args.model.display().to_string(),
        course,
        course_source: args
            .course
            .as_ref()
            .map_or_else(|| "built-in".to_owned(), |p| p.display().to_string()),
        seed: args.seed,
        trials: args.trials,
        many: args.many,
        novice_trials: args.novice_trials,
        threads: args.threads.unwrap_or_else(default_threads),
    };
    let paper_run_again = args.trials.min(args.many);
    let total =
        args.trials * (1 + EXPERT_COUNT) + args.many - paper_run_again + 3 * args.novice_trials;
    let bar = ProgressBar::new(total as u64);
    bar.set_style(
        ProgressStyle::with_template("{elapsed_precise} [{bar:40}] {pos}/{len} trials  {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let eval = report::evaluate(&cfg, &|stage| {
        bar.set_message(stage.to_owned());
        bar.inc(1);
    })
    .context("running the report's trials")?;
    bar.finish_and_clear();
    let files = report::write(&args.out, &eval)
        .with_context(|| format!("writing the report to {}", args.out.display()))?;
    let r = &eval.report;
    if args.json {
        outln!("{}", serde_json::to_string_pretty(r)?);
        return Ok(());
    }
    let cut =
        |c: Option<f64>| c.map_or_else(|| "n/a".to_owned(), |c| format!("{:.0} %", 100.0 * c));
    outln!(
        "paper trials: {}/{} cone-free ({:.2} s wall); many: {}/{} cone-free ({:.1} %); novice cone hits cut by guidance: fixed {}, fading {}",
        r.paper.summary.cone_free,
        r.paper.trials.len(),
        r.paper.wall_time_s,
        r.many.summary.cone_free,
        r.many.trials,
        100.0 * r.many.summary.success_rate,
        cut(r.novice.cut_fixed),
        cut(r.novice.cut_fading)
    );
    outln!("smoothness: {}", r.smoothness.verdict);
    for f in files {
        outln!("wrote {}", f.display());
    }
    Ok(())
}
