//! `drivecoach dagger`: add DAgger rollouts of a model to a dataset (see
//! `dataset::dagger`).

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};

use crate::dataset::{Source, add_rollouts};
use crate::expert::cnn::CnnModel;

/// Arguments of `drivecoach dagger`.
#[derive(Debug, clap::Args)]
pub struct DaggerArgs {
    /// Dataset directory (made by `drivecoach dataset`); rollouts are added to it.
    #[arg(long)]
    pub data: PathBuf,
    /// The model that drives.
    #[arg(long)]
    pub model: PathBuf,
    /// Rollouts to add.
    #[arg(long, default_value_t = 200)]
    pub rollouts: usize,
    /// Worker threads (default: available cores).
    #[arg(long)]
    pub threads: Option<usize>,
}

/// Run it.
pub fn run(args: DaggerArgs) -> anyhow::Result<()> {
    let model = CnnModel::load(&args.model)
        .with_context(|| format!("loading model {}", args.model.display()))?;
    let threads = args
        .threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let bar = ProgressBar::new(args.rollouts as u64);
    bar.set_style(
        ProgressStyle::with_template("{elapsed_precise} [{bar:40}] {pos}/{len} rollouts")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let started = Instant::now();
    let manifest = add_rollouts(&args.data, &model, args.rollouts, threads, &|| bar.inc(1))
        .with_context(|| format!("adding rollouts to {}", args.data.display()))?;
    bar.finish_and_clear();
    let rollouts: Vec<_> = manifest
        .maneuvers
        .iter()
        .filter(|m| m.source == Source::Dagger)
        .collect();
    outln!(
        "{} rollouts in the dataset now ({} samples), {} added in {:.1} s",
        rollouts.len(),
        rollouts.iter().map(|m| m.ticks).sum::<u64>(),
        args.rollouts,
        started.elapsed().as_secs_f64()
    );
    Ok(())
}
