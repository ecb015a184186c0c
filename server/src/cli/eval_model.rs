//! `drivecoach eval-model`: MSE and R² of a model on a dataset's train and
//! test splits, computed through tract (the serving path), to compare with
//! what the training side reports.

use std::path::PathBuf;

use anyhow::Context;
use serde::{Deserialize, Serialize};

use crate::dataset::{Manifest, Split};
use crate::expert::cnn::CnnModel;
use crate::expert::features::{FEATURE_COUNT, feature_matrix};
use crate::recording::reader::read_ticks;

/// Batch size for evaluation (padding fills the last batch).
const EVAL_BATCH: usize = 256;

/// Arguments of `drivecoach eval-model`.
#[derive(Debug, clap::Args)]
pub struct EvalArgs {
    /// Dataset directory (with manifest.json).
    #[arg(long)]
    pub data: PathBuf,
    /// The ONNX model.
    #[arg(long, default_value = "models/expert.onnx")]
    pub model: PathBuf,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Deserialize)]
struct WheelOnly {
    angle_rad: f64,
}

#[derive(Debug, Deserialize)]
struct Sample {
    features: [f64; FEATURE_COUNT],
    wheel: WheelOnly,
    expert_angle_rad: Option<f64>,
}

impl Sample {
    /// The training target named by the manifest; `None` when the tick has
    /// none (the trainer drops such ticks too).
    fn label(&self, field: &str) -> Option<f64> {
        match field {
            "wheel.angle_rad" => Some(self.wheel.angle_rad),
            _ => self.expert_angle_rad,
        }
        .filter(|v| v.is_finite())
    }
}

/// MSE (rad²) and R² of one split.
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct SplitMetrics {
    /// Samples.
    pub samples: usize,
    /// Mean squared error, rad².
    pub mse_rad2: f64,
    /// Coefficient of determination, 1 − SSE/SST.
    pub r2: f64,
}

/// Evaluation of a model on a dataset.
#[derive(Debug, Clone, Serialize)]
pub struct Evaluation {
    /// The model file.
    pub model: String,
    /// The dataset directory.
    pub data: String,
    /// Train split.
    pub train: SplitMetrics,
    /// Test split.
    pub test: SplitMetrics,
    /// Test R² (convenience for scripts).
    pub r2_test: f64,
    /// Train R².
    pub r2_train: f64,
}

fn metrics(pairs: &[(f64, f64)]) -> SplitMetrics {
    let n = pairs.len().max(1) as f64;
    let mean = pairs.iter().map(|p| p.0).sum::<f64>() / n;
    let sse: f64 = pairs.iter().map(|(y, p)| (y - p) * (y - p)).sum();
    let sst: f64 = pairs.iter().map(|(y, _)| (y - mean) * (y - mean)).sum();
    SplitMetrics {
        samples: pairs.len(),
        mse_rad2: sse / n,
        r2: if sst > 0.0 { 1.0 - sse / sst } else { 0.0 },
    }
}

/// Evaluate `model` on the dataset in `data`.
pub fn evaluate(data: &std::path::Path, model: &std::path::Path) -> anyhow::Result<Evaluation> {
    let manifest_path = data.join("manifest.json");
    let manifest: Manifest = serde_json::from_slice(
        &std::fs::read(&manifest_path)
            .with_context(|| format!("reading {}", manifest_path.display()))?,
    )
    .with_context(|| format!("parsing {}", manifest_path.display()))?;
    if !matches!(
        manifest.label.as_str(),
        "wheel.angle_rad" | "expert_angle_rad"
    ) {
        anyhow::bail!(
            "{}: label {:?} is not wheel.angle_rad or expert_angle_rad",
            manifest_path.display(),
            manifest.label
        );
    }
    let model = CnnModel::load_with_batch(model, EVAL_BATCH)?;
    let mut runner = model.runner()?;
    let (mut train, mut test) = (Vec::new(), Vec::new());
    for m in &manifest.maneuvers {
        let samples: Vec<(Sample, f64)> = read_ticks::<Sample>(&data.join(&m.file))?
            .into_iter()
            .filter(|s| s.features.iter().all(|f| f.is_finite()))
            .filter_map(|s| s.label(&manifest.label).map(|y| (s, y)))
            .collect();
        let matrices: Vec<_> = samples
            .iter()
            .map(|(s, _)| feature_matrix(&s.features))
            .collect();
        let out = if m.split == Split::Train {
            &mut train
        } else {
            &mut test
        };
        for (chunk, mats) in samples.chunks(EVAL_BATCH).zip(matrices.chunks(EVAL_BATCH)) {
            let predictions = runner.infer_batch(mats)?;
            out.extend(chunk.iter().zip(predictions).map(|((_, y), p)| (*y, p)));
        }
    }
    let (train, test) = (metrics(&train), metrics(&test));
    Ok(Evaluation {
        model: model.path().display().to_string(),
        data: data.display().to_string(),
        r2_test: test.r2,
        r2_train: train.r2,
        train,
        test,
    })
}

/// Run it.
pub fn run(args: EvalArgs) -> anyhow::Result<()> {
    let e = evaluate(&args.data, &args.model)?;
    if args.json {
        outln!("{}", serde_json::to_string_pretty(&e)?);
    } else {
        outln!("split   samples   MSE (rad²)   R²");
        outln!(
            "train  {:>8}   {:.3e}   {:.4}",
            e.train.samples,
            e.train.mse_rad2,
            e.train.r2
        );
        outln!(
            "test   {:>8}   {:.3e}   {:.4}",
            e.test.samples,
            e.test.mse_rad2,
            e.test.r2
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn metrics_by_hand() {
        // y = 1, 2, 3 (mean 2, SST 2); predictions 1, 2, 4 (SSE 1).
        let m = metrics(&[(1.0, 1.0), (2.0, 2.0), (3.0, 4.0)]);
        assert_eq!(m.samples, 3);
        assert!((m.mse_rad2 - 1.0 / 3.0).abs() < 1e-15);
        assert!((m.r2 - 0.5).abs() < 1e-15);
    }
}
