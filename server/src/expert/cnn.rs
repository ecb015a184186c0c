//! The CNN expert: the paper's network, trained in `models/train/` and
//! handed over as standard ONNX, run here with tract.
//!
//! The file is loaded and optimised once ([`CnnModel::load`]); the optimised
//! plan is shared (`Arc`) by every session, and each session holds only its
//! own small execution state ([`CnnExpert`]). The model is self-describing:
//! its metadata must name the same features, units and permutations the
//! server computes (`expert::features`), or it is refused with a message
//! naming the field that differs. Input: the raw 5×7 matrix as
//! `features_5x7` [N,1,5,7] f32 (normalisation is inside the graph); output:
//! `steering_wheel_angle_rad` [N,1], radians, positive = left.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use tract_onnx::prelude::*;
use tract_onnx::tract_core::knobs::KnobScope;

use super::features::{
    FEATURE_COUNT, FEATURE_NAMES, FEATURE_UNITS, FeatureMatrix, MATRIX_ROWS, PERMUTATIONS,
    feature_matrix,
};
use super::{Expert, ExpertError, Observation};

/// The model format this server understands.
pub const EXPERT_FORMAT: &str = "drivecoach-expert/1";
/// Name of the model's input.
pub const INPUT_NAME: &str = "features_5x7";
/// Name of the model's output.
pub const OUTPUT_NAME: &str = "steering_wheel_angle_rad";

/// Why a model was refused.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// The file could not be read or is not ONNX tract can run.
    #[error("{path}: cannot load ONNX model: {reason}")]
    Load {
        /// The file.
        path: PathBuf,
        /// tract's message.
        reason: String,
    },
    /// A metadata key the server needs is absent.
    #[error("model metadata has no `{key}`")]
    MissingMetadata {
        /// The key.
        key: &'static str,
    },
    /// A metadata value is not what the server computes.
    #[error(
        "model metadata `{field}` differs from what the server computes: server has {expected}, model has {found}"
    )]
    Mismatch {
        /// The key.
        field: &'static str,
        /// What the server computes.
        expected: String,
        /// What the model says.
        found: String,
    },
}

/// The model's self-description, as read from its ONNX metadata.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelMetadata {
    /// Every metadata key and its (string) value.
    pub props: BTreeMap<String, String>,
}

impl ModelMetadata {
    fn get(&self, key: &'static str) -> Result<&str, ModelError> {
        self.props
            .get(key)
            .map(String::as_str)
            .ok_or(ModelError::MissingMetadata { key })
    }

    /// A structured (JSON) metadata value, if present and parseable.
    pub fn json(&self, key: &str) -> Option<serde_json::Value> {
        self.props
            .get(key)
            .and_then(|v| serde_json::from_str(v).ok())
    }

    /// Check the model describes the features the server computes.
    pub fn check(&self) -> Result<(), ModelError> {
        let format = self.get("drivecoach.format")?;
        if format != EXPERT_FORMAT {
            return Err(mismatch("drivecoach.format", EXPERT_FORMAT, format));
        }
        compare_json("feature_names", &FEATURE_NAMES, self.get("feature_names")?)?;
        compare_json("feature_units", &FEATURE_UNITS, self.get("feature_units")?)?;
        compare_json("permutations", &PERMUTATIONS, self.get("permutations")?)?;
        Ok(())
    }
}

fn mismatch(field: &'static str, expected: impl ToString, found: impl ToString) -> ModelError {
    ModelError::Mismatch {
        field,
        expected: expected.to_string(),
        found: found.to_string(),
    }
}

fn compare_json<T: serde::Serialize>(
    field: &'static str,
    ours: &T,
    theirs: &str,
) -> Result<(), ModelError> {
    let ours = serde_json::to_value(ours).unwrap_or_default();
    match serde_json::from_str::<serde_json::Value>(theirs) {
        Ok(v) if v == ours => Ok(()),
        _ => Err(mismatch(field, ours, theirs)),
    }
}

/// A loaded, checked and optimised model, shared by all sessions.
#[derive(Debug)]
pub struct CnnModel {
    plan: Arc<TypedRunnableModel>,
    batch: usize,
    metadata: ModelMetadata,
    path: PathBuf,
}

fn load_error(path: &Path, e: impl std::fmt::Display) -> ModelError {
    ModelError::Load {
        path: path.to_owned(),
        reason: format!("{e:#}"),
    }
}

impl CnnModel {
    /// Load, check and optimise a model for batch-1 inference.
    pub fn load(path: impl AsRef<Path>) -> Result<Arc<Self>, ModelError> {
        Self::load_with_batch(path, 1)
    }

    /// Load for a fixed batch size (evaluation runs larger batches).
    pub fn load_with_batch(path: impl AsRef<Path>, batch: usize) -> Result<Arc<Self>, ModelError> {
        Self::load_tuned(path, batch, PLAN_KNOBS)
    }

    /// Load with tract's own default plan settings instead of [`PLAN_KNOBS`]
    /// (the benchmark's A/B).
    pub fn load_untuned(path: impl AsRef<Path>) -> Result<Arc<Self>, ModelError> {
        Self::load_tuned(path, 1, &[])
    }

    fn load_tuned(
        path: impl AsRef<Path>,
        batch: usize,
        knobs: &[(&str, &str)],
    ) -> Result<Arc<Self>, ModelError> {
        let path = path.as_ref();
        let scope = KnobScope::new(knobs.iter().copied()).map_err(|e| load_error(path, e))?;
        let onnx = tract_onnx::onnx();
        let proto = onnx
            .proto_model_for_path(path)
            .map_err(|e| load_error(path, e))?;
        let metadata = ModelMetadata {
            props: proto
                .metadata_props
                .iter()
                .map(|p| (p.key.clone(), p.value.clone()))
                .collect(),
        };
        metadata.check()?;
        let batch = batch.max(1);
        let plan = scope
            .enter(|| {
                onnx.model_for_proto_model(&proto).and_then(|m| {
                    m.with_input_fact(0, f32::fact([batch, 1, MATRIX_ROWS, FEATURE_COUNT]).into())?
                        .into_optimized()?
                        .into_runnable()
                })
            })
            .map_err(|e| load_error(path, e))?;
        Ok(Arc::new(Self {
            plan,
            batch,
            metadata,
            path: path.to_owned(),
        }))
    }

    /// The model's metadata.
    pub fn metadata(&self) -> &ModelMetadata {
        &self.metadata
    }

    /// Where it was loaded from.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The fixed batch size of the plan.
    pub fn batch(&self) -> usize {
        self.batch
    }

    /// A per-session runner sharing this plan.
    pub fn runner(self: &Arc<Self>) -> Result<CnnRunner, ExpertError> {
        let state = self
            .plan
            .spawn()
            .map_err(|e| ExpertError::Inference(format!("{e:#}")))?;
        Ok(CnnRunner {
            model: Arc::clone(self),
            state,
            input: vec![0.0; self.batch * MATRIX_ROWS * FEATURE_COUNT],
        })
    }
}

/// Runs the shared plan with a session's own state and input buffer.
#[derive(Debug)]
pub struct CnnRunner {
    model: Arc<CnnModel>,
    state: TypedSimpleState,
    input: Vec<f32>,
}

impl CnnRunner {
    /// Infer a full batch (`matrices.len()` ≤ batch; the rest is padding).
    pub fn infer_batch(&mut self, matrices: &[FeatureMatrix]) -> Result<Vec<f64>, ExpertError> {
        let batch = self.model.batch;
        let n = matrices.len().min(batch);
        self.input.fill(0.0);
        for (m, chunk) in matrices
            .iter()
            .take(n)
            .zip(self.input.chunks_mut(MATRIX_ROWS * FEATURE_COUNT))
        {
            for (cell, v) in chunk.iter_mut().zip(m.iter().flatten()) {
                *cell = *v as f32;
            }
        }
        let err = |e: TractError| ExpertError::Inference(format!("{e:#}"));
        let tensor = Tensor::from_shape(&[batch, 1, MATRIX_ROWS, FEATURE_COUNT], &self.input)
            .map_err(err)?;
        let out = self.state.run(tvec!(tensor.into())).map_err(err)?;
        let first = out
            .first()
            .ok_or_else(|| ExpertError::Inference("model produced no output".into()))?;
        let plain = first.try_as_plain_ram().map_err(err)?;
        let view = plain.as_slice::<f32>().map_err(err)?;
        Ok(view.iter().take(n).map(|&v| f64::from(v)).collect())
    }

    /// Infer one matrix.
    pub fn infer(&mut self, matrix: &FeatureMatrix) -> Result<f64, ExpertError> {
        let out = self.infer_batch(std::slice::from_ref(matrix))?;
        let angle = out
            .first()
            .copied()
            .ok_or_else(|| ExpertError::Inference("empty output".into()))?;
        if angle.is_finite() {
            Ok(angle)
        } else {
            Err(ExpertError::NonFinite(angle))
        }
    }
}

/// tract settings in force while the plan is optimised. Lazy im2col from a
/// kernel volume of 4 (tract's default is 6): the 2×2 convolutions then
/// gather their patches inside the matrix product instead of building an
/// im2col matrix first. Measured side by side with `benches/cnn.rs`
/// (README, Benchmarks); the arithmetic is the same, the outputs agree
/// with the golden fixtures either way.
pub const PLAN_KNOBS: &[(&str, &str)] = &[("TRACT_LAZY_IM2COL_MIN_KERNEL", "4")];

/// The CNN as an [`Expert`].
#[derive(Debug)]
pub struct CnnExpert {
    runner: CnnRunner,
}

impl CnnExpert {
    /// An expert for one session.
    pub fn new(model: &Arc<CnnModel>) -> Result<Self, ExpertError> {
        Ok(Self {
            runner: model.runner()?,
        })
    }
}

impl Expert for CnnExpert {
    fn name(&self) -> String {
        "cnn".to_owned()
    }

    fn reset(&mut self) {}

    fn desired_wheel_angle_rad(&mut self, obs: &Observation<'_>) -> Result<f64, ExpertError> {
        self.runner.infer(&feature_matrix(obs.features))
    }
}
