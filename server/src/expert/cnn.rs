//! The CNN expert: the paper's network, trained in `models/train/` and
//! handed over as standard ONNX, run here with tract.
//!
//! The file is loaded and optimised once ([`CnnModel::load`]); the optimised
//! plans are shared (`Arc`) by every session. A session holds a
//! [`CnnRunner`] for its own answers; batch executors and the live slots
//! infer many sessions at once through a [`CnnBatcher`]. The model is self-describing:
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
};
use super::{ExpertError, SpeedRange};

/// The model format this server understands. Version 2: the features'
/// references include lanes of boundary rows (`features::lanes`); a
/// version-1 model was trained on set-only references, which agree on
/// courses without rows but not on the ISO lanes, so it is refused by name.
pub const EXPERT_FORMAT: &str = "drivecoach-expert/2";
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
    /// A metadata value cannot be what it says it is.
    #[error("model metadata `{field}` is not valid: {reason} (found {found})")]
    Invalid {
        /// The key.
        field: &'static str,
        /// What is wrong with it.
        reason: &'static str,
        /// What the model says.
        found: String,
    },
}

/// The metadata key of the trained speed range: `[min, max]`, m/s.
pub const SPEED_RANGE_KEY: &str = "speed_range_mps";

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
        self.speed_range()?;
        Ok(())
    }

    /// The speeds the model was trained on (`speed_range_mps`); `None` for a
    /// model that does not say (trained before the key existed).
    pub fn speed_range(&self) -> Result<Option<SpeedRange>, ModelError> {
        let Some(text) = self.props.get(SPEED_RANGE_KEY) else {
            return Ok(None);
        };
        let invalid = |reason| ModelError::Invalid {
            field: SPEED_RANGE_KEY,
            reason,
            found: text.clone(),
        };
        let [min_mps, max_mps]: [f64; 2] =
            serde_json::from_str(text).map_err(|_| invalid("not two numbers [min, max]"))?;
        if !(min_mps.is_finite() && max_mps.is_finite() && 0.0 <= min_mps && min_mps < max_mps) {
            return Err(invalid("needs 0 ≤ min < max, both finite"));
        }
        Ok(Some(SpeedRange { min_mps, max_mps }))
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

/// Batch sizes a [`CnnBatcher`] has plans for. A call with `n` matrices
/// runs the largest sizes that fit (37 = 16 + 16 + 4 + 1); a lone matrix
/// runs in the batch of 2, padded.
///
/// Why not 1, nor above 16: tract multiplies a batch of one with its
/// matrix-*vector* kernels and larger batches with its matrix-*matrix*
/// kernels, which round differently (in the last bits of the f32 answer).
/// With the model of 2026-12-13 the batches of 2 to 32 agreed bit for bit;
/// with the model retrained on mixed courses the batch of 32 no longer did
/// (`batched_answers_equal_batch_of_one_bit_for_bit` failed at 33 = 32 + 1),
/// while 2 to 16 still do. Every answer the server gives — live sessions
/// one at a time, batch executors many at a time — goes through the
/// batch-2-to-16 kernels, so an answer is the same bits whatever batch it
/// was in (tested), and a trial is the same whatever the thread and lane
/// count.
pub const BATCH_SIZES: [usize; 4] = [2, 4, 8, 16];

/// A loaded, checked and optimised model, shared by all sessions.
#[derive(Debug)]
pub struct CnnModel {
    plan: Arc<TypedRunnableModel>,
    batch: usize,
    metadata: ModelMetadata,
    path: PathBuf,
    /// The decoded graph, for plans at other batch sizes.
    source: InferenceModel,
    /// The optimised plan of each of [`BATCH_SIZES`], made on first use.
    batch_plans: [std::sync::OnceLock<Result<Arc<TypedRunnableModel>, String>>; BATCH_SIZES.len()],
    knobs: &'static [(&'static str, &'static str)],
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
        knobs: &'static [(&'static str, &'static str)],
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
        let source = onnx
            .model_for_proto_model(&proto)
            .map_err(|e| load_error(path, e))?;
        let plan = scope
            .enter(|| plan_for(&source, batch))
            .map_err(|e| load_error(path, e))?;
        Ok(Arc::new(Self {
            plan,
            batch,
            metadata,
            path: path.to_owned(),
            source,
            batch_plans: Default::default(),
            knobs,
        }))
    }

    /// The plan for one of [`BATCH_SIZES`] (by its index), made once.
    fn batch_plan(&self, size_index: usize) -> Result<Arc<TypedRunnableModel>, ExpertError> {
        let size = BATCH_SIZES[size_index];
        let made = self.batch_plans[size_index].get_or_init(|| {
            KnobScope::new(self.knobs.iter().copied())
                .and_then(|scope| scope.enter(|| plan_for(&self.source, size)))
                .map_err(|e| format!("{e:#}"))
        });
        made.clone()
            .map_err(|e| ExpertError::Inference(format!("plan for batch {size}: {e}")))
    }

    /// A batch runner (one per thread) sharing this model's plans.
    pub fn batcher(self: &Arc<Self>) -> CnnBatcher {
        CnnBatcher {
            model: Arc::clone(self),
            states: (0..BATCH_SIZES.len()).map(|_| None).collect(),
            input: Vec::new(),
        }
    }

    /// The model's metadata.
    pub fn metadata(&self) -> &ModelMetadata {
        &self.metadata
    }

    /// The speeds it was trained on, when its metadata says (checked at load).
    pub fn speed_range(&self) -> Option<SpeedRange> {
        self.metadata.speed_range().ok().flatten()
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
            one: self.batcher(),
            answer: Vec::with_capacity(1),
        })
    }
}

fn plan_for(source: &InferenceModel, batch: usize) -> TractResult<Arc<TypedRunnableModel>> {
    source
        .clone()
        .with_input_fact(0, f32::fact([batch, 1, MATRIX_ROWS, FEATURE_COUNT]).into())?
        .into_optimized()?
        .into_runnable()
}

fn to_input(matrices: &[FeatureMatrix], input: &mut Vec<f32>) {
    input.clear();
    input.extend(
        matrices
            .iter()
            .flat_map(|m| m.iter().flatten())
            .map(|&v| v as f32),
    );
}

fn run_plan(
    state: &mut TypedSimpleState,
    shape: &[usize],
    input: &[f32],
) -> Result<Vec<f64>, ExpertError> {
    let err = |e: TractError| ExpertError::Inference(format!("{e:#}"));
    let tensor = Tensor::from_shape(shape, input).map_err(err)?;
    let out = state.run(tvec!(tensor.into())).map_err(err)?;
    let first = out
        .first()
        .ok_or_else(|| ExpertError::Inference("model produced no output".into()))?;
    let plain = first.try_as_plain_ram().map_err(err)?;
    let view = plain.as_slice::<f32>().map_err(err)?;
    Ok(view.iter().map(|&v| f64::from(v)).collect())
}

fn finite(angle: f64) -> Result<f64, ExpertError> {
    if angle.is_finite() {
        Ok(angle)
    } else {
        Err(ExpertError::NonFinite(angle))
    }
}

/// Runs the CNN for many sessions at once (the batch executor's workers,
/// one each). An answer does not depend on the batch it was in: every
/// sample's output equals its batch-of-one output, bit for bit (tested).
#[derive(Debug)]
pub struct CnnBatcher {
    model: Arc<CnnModel>,
    states: Vec<Option<TypedSimpleState>>,
    input: Vec<f32>,
}

impl CnnBatcher {
    /// The model.
    pub fn model(&self) -> &Arc<CnnModel> {
        &self.model
    }

    /// The angle for each matrix, in order, appended to `out`.
    pub fn infer(&mut self, matrices: &[FeatureMatrix], out: &mut Vec<Result<f64, ExpertError>>) {
        let mut rest = matrices;
        while !rest.is_empty() {
            let k = BATCH_SIZES
                .iter()
                .rposition(|&s| s <= rest.len())
                .unwrap_or(0);
            let size = BATCH_SIZES[k].min(rest.len());
            let (chunk, tail) = rest.split_at(size);
            rest = tail;
            match self.run_chunk(k, chunk, BATCH_SIZES[k]) {
                Ok(angles) => out.extend(angles.into_iter().take(size).map(finite)),
                Err(e) => out.extend(chunk.iter().map(|_| Err(e.clone()))),
            }
        }
    }

    fn run_chunk(
        &mut self,
        k: usize,
        chunk: &[FeatureMatrix],
        size: usize,
    ) -> Result<Vec<f64>, ExpertError> {
        if self.states[k].is_none() {
            let plan = self.model.batch_plan(k)?;
            let state = plan
                .spawn()
                .map_err(|e| ExpertError::Inference(format!("{e:#}")))?;
            self.states[k] = Some(state);
        }
        let Some(state) = self.states[k].as_mut() else {
            return Err(ExpertError::Inference("no plan state".into()));
        };
        to_input(chunk, &mut self.input);
        // Padding (a lone matrix in the batch of 2) is zeros; its answer is dropped.
        self.input.resize(size * MATRIX_ROWS * FEATURE_COUNT, 0.0);
        run_plan(state, &[size, 1, MATRIX_ROWS, FEATURE_COUNT], &self.input)
    }
}

/// Runs the shared plan with a session's own state and input buffer.
#[derive(Debug)]
pub struct CnnRunner {
    model: Arc<CnnModel>,
    state: TypedSimpleState,
    input: Vec<f32>,
    /// Single answers go through the batched kernels ([`BATCH_SIZES`]).
    one: CnnBatcher,
    answer: Vec<Result<f64, ExpertError>>,
}

impl CnnRunner {
    /// The model this runner runs.
    pub fn model(&self) -> &Arc<CnnModel> {
        &self.model
    }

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

    /// Infer one matrix: the answer a batch of any size gives it.
    pub fn infer(&mut self, matrix: &FeatureMatrix) -> Result<f64, ExpertError> {
        self.answer.clear();
        self.one
            .infer(std::slice::from_ref(matrix), &mut self.answer);
        self.answer
            .pop()
            .unwrap_or_else(|| Err(ExpertError::Inference("empty output".into())))
    }
}

/// tract settings in force while the plan is optimised. Lazy im2col from a
/// kernel volume of 4 (tract's default is 6): the 2×2 convolutions then
/// gather their patches inside the matrix product instead of building an
/// im2col matrix first. Measured side by side with `benches/cnn.rs`
/// (README, Benchmarks); the arithmetic is the same, the outputs agree
/// with the golden fixtures either way.
pub const PLAN_KNOBS: &[(&str, &str)] = &[("TRACT_LAZY_IM2COL_MIN_KERNEL", "4")];

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// A sample's answer does not depend on the batch it is in: batches of
    /// every size and split, at every position, give each sample's
    /// batch-of-one output bit for bit. The batch executor's determinism
    /// (same trial whatever the thread and lane count) rests on this.
    #[test]
    fn batched_answers_equal_batch_of_one_bit_for_bit() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../models/expert.onnx");
        let model = CnnModel::load(path).unwrap_or_else(|e| panic!("{e}"));
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let matrices: Vec<FeatureMatrix> = (0..100)
            .map(|_| {
                let mut m = [[0.0; FEATURE_COUNT]; MATRIX_ROWS];
                for v in m.iter_mut().flatten() {
                    *v = rng.random_range(-3.0..3.0);
                }
                m
            })
            .collect();
        let mut single = model.runner().unwrap_or_else(|e| panic!("{e}"));
        let alone: Vec<u64> = matrices
            .iter()
            .map(|m| {
                single
                    .infer(m)
                    .map(f64::to_bits)
                    .unwrap_or_else(|e| panic!("{e}"))
            })
            .collect();
        let mut batcher = model.batcher();
        for n in [1usize, 2, 3, 7, 16, 31, 33, 64, 100] {
            for start in [0usize, 1, 5] {
                let end = (start + n).min(matrices.len());
                let mut out = Vec::new();
                batcher.infer(&matrices[start..end], &mut out);
                let bits: Vec<u64> = out
                    .into_iter()
                    .map(|r| r.map(f64::to_bits).unwrap_or_else(|e| panic!("{e}")))
                    .collect();
                assert_eq!(bits, alone[start..end], "batch of {n} from {start}");
            }
        }
    }

    fn metadata_with(range: Option<&str>) -> ModelMetadata {
        let mut props = BTreeMap::new();
        if let Some(r) = range {
            props.insert(SPEED_RANGE_KEY.to_owned(), r.to_owned());
        }
        ModelMetadata { props }
    }

    /// The trained range is read as `[min, max]` in m/s; a model without it
    /// has none; a malformed one is refused, naming the key.
    #[test]
    fn the_trained_speed_range_is_read_or_refused() {
        assert_eq!(metadata_with(None).speed_range().ok(), Some(None));
        assert_eq!(
            metadata_with(Some("[4.16, 16.67]")).speed_range().ok(),
            Some(Some(SpeedRange {
                min_mps: 4.16,
                max_mps: 16.67
            }))
        );
        for bad in ["[16.67, 4.16]", "[-1, 3]", "[4]", "\"fast\"", "[1, 2, 3]"] {
            let e = metadata_with(Some(bad))
                .speed_range()
                .err()
                .map(|e| e.to_string());
            assert!(
                e.as_deref()
                    .is_some_and(|e| e.contains("speed_range_mps") && e.contains(bad)),
                "{bad}: {e:?}"
            );
        }
    }

    /// The shipped model says what it was trained on: the 15–60 km/h
    /// profiles of its dataset, within a few tenths of a km/h of the ends.
    #[test]
    fn the_shipped_model_has_its_trained_speeds() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../models/expert.onnx");
        let model = CnnModel::load(path).unwrap_or_else(|e| panic!("{e}"));
        let r = model
            .speed_range()
            .unwrap_or_else(|| panic!("no {SPEED_RANGE_KEY}"));
        assert!((r.min_mps * 3.6 - 15.0).abs() < 1.5, "{r:?}");
        assert!((r.max_mps * 3.6 - 60.0).abs() < 1.5, "{r:?}");
    }
}
