//! `drivecoach study`: simulated learners through a training program, in
//! groups (no guidance, fixed, fading), each group's tests with 95 %
//! confidence intervals (`training::study`, `docs/learners.md`).

use std::num::NonZeroUsize;
use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};

use super::run::load_model;
use crate::session::batch::default_threads;
use crate::session::spec::{ExpertChoice, GuidanceChoice};
use crate::training::learner::LearnerModel;
use crate::training::program::Program;
use crate::training::study::{GROUPS, StudyConfig, markdown, run_study};

/// Arguments of `drivecoach study`.
#[derive(Debug, clap::Args)]
pub struct StudyArgs {
    /// Program file (JSON; default: the shipped `courses/programs/default.json`).
    #[arg(long)]
    pub program: Option<PathBuf>,
    /// Learners per group, 1–1000.
    #[arg(long, default_value_t = 100)]
    pub learners: usize,
    /// Seed of the learners and their runs.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Groups, comma-separated (default: off, fixed, fading).
    #[arg(long, value_enum, value_delimiter = ',')]
    pub groups: Vec<GuidanceChoice>,
    /// The expert giving θd: the CNN (the ONNX model) or a synthetic expert.
    #[arg(long, value_enum, default_value_t = ExpertChoice::Cnn)]
    pub expert: ExpertChoice,
    /// ONNX model for `--expert cnn`.
    #[arg(long, default_value = "models/expert.onnx")]
    pub model: PathBuf,
    /// The learning model's parameters (JSON, any subset of the table in
    /// docs/learners.md; default: that table).
    #[arg(long)]
    pub learner_model: Option<PathBuf>,
    /// Print the result document (JSON) instead of tables.
    #[arg(long)]
    pub json: bool,
    /// Worker threads (default: every core). Results do not depend on it.
    #[arg(long)]
    pub threads: Option<NonZeroUsize>,
}

/// Run it.
pub fn run(args: StudyArgs) -> anyhow::Result<()> {
    let program = match &args.program {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("--program {}: reading the file", path.display()))?;
            Program::from_json_str(&text)
                .with_context(|| format!("--program {}", path.display()))?
        }
        None => Program::default_program(),
    };
    let learner_model: LearnerModel = match &args.learner_model {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("--learner-model {}: reading the file", path.display()))?;
            serde_json::from_str(&text)
                .with_context(|| format!("--learner-model {}", path.display()))?
        }
        None => LearnerModel::default(),
    };
    let model = if args.expert == ExpertChoice::Cnn {
        Some(load_model(&args.model)?)
    } else {
        None
    };
    let cfg = StudyConfig {
        program,
        learners: args.learners,
        seed: args.seed,
        expert: args.expert,
        model,
        groups: if args.groups.is_empty() {
            GROUPS.to_vec()
        } else {
            args.groups.clone()
        },
        learner_model,
        threads: args.threads.unwrap_or_else(default_threads),
    };
    let bar = ProgressBar::new(cfg.run_count() as u64);
    bar.set_style(
        ProgressStyle::with_template("{elapsed_precise} [{bar:40}] {pos}/{len} runs")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let started = Instant::now();
    let result = run_study(&cfg, &|| {
        bar.inc(1);
        true
    });
    bar.finish_and_clear();
    let result = result.context("running the study")?;
    let wall_s = started.elapsed().as_secs_f64();
    if args.json {
        outln!("{}", serde_json::to_string_pretty(&result)?);
    } else {
        out!("{}", markdown(&result));
        outln!(
            "\n{} runs in {wall_s:.1} s wall ({} threads).",
            result.runs,
            cfg.threads
        );
    }
    Ok(())
}
