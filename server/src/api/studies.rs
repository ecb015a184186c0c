//! Studies as automated runs: `POST /api/runs` with `{"kind": "study"}`
//! runs simulated learners in groups (no guidance, fixed, fading) through
//! a training program (`training::study`), headless on the run pool, and
//! keeps the result in the run's status document, like `drivecoach study`
//! for the same request. Its runs are simulated and not recorded: they
//! count towards the caller's trials per hour, not the store.

use std::num::NonZeroUsize;
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::error::{ApiError, ApiResult};
use super::index::Index;
use super::runs::{RunStatus, Runs, store_finished};
use super::settings::expert_or_default;
use crate::expert::cnn::CnnModel;
use crate::recording::store::SessionId;
use crate::session::spec::{ExpertChoice, GuidanceChoice, SpecError};
use crate::training::learner::LearnerModel;
use crate::training::program::Program;
use crate::training::study::{GROUPS, StudyConfig, run_study};
use crate::wire;

/// Most learners per group in a study started through the API.
pub const MAX_API_LEARNERS: usize = 200;

/// The `kind` of a study request.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum StudyKind {
    /// A study of simulated learners.
    Study,
}

/// `POST /api/runs` for a study.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct CreateStudy {
    /// `study`.
    pub kind: StudyKind,
    /// The program (default: the stored program `program_id`, else the
    /// shipped default program).
    #[serde(default)]
    pub program: Option<Program>,
    /// A stored program's id, instead of `program`.
    #[serde(default)]
    #[schemars(
        regex(pattern = r"^[0-9a-f]{8}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{12}$"),
        extend("format" = "uuid")
    )]
    pub program_id: Option<String>,
    /// Learners per group, 1–200.
    #[serde(deserialize_with = "wire::whole_usize")]
    #[schemars(range(min = 1, max = 200))]
    pub learners: usize,
    /// Seed (default 1, like the CLI).
    #[serde(default, deserialize_with = "wire::whole_u64_opt")]
    pub seed: Option<u64>,
    /// The groups (default all three: off, fixed, fading).
    #[serde(default)]
    pub groups: Option<Vec<GuidanceChoice>>,
    /// θd source (default `cnn` with a model, else `d1`).
    #[serde(default)]
    pub expert: Option<ExpertChoice>,
    /// Learning-model parameters to change (default: the documented ones).
    #[serde(default)]
    pub learner_model: Option<LearnerModel>,
}

/// A study checked and ready to run.
pub struct PreparedStudy {
    /// The study.
    pub config: StudyConfig,
    /// Its runs (for the quota).
    pub runs: usize,
}

impl CreateStudy {
    /// Resolve the program, check everything, and build the study to run on
    /// `threads`.
    pub fn prepare(
        &self,
        index: &Index,
        model: Option<&Arc<CnnModel>>,
        threads: NonZeroUsize,
    ) -> ApiResult<PreparedStudy> {
        if !(1..=MAX_API_LEARNERS).contains(&self.learners) {
            return Err(ApiError::BadRequest(format!(
                "learners must be 1 to {MAX_API_LEARNERS}"
            )));
        }
        let program = match (&self.program, &self.program_id) {
            (Some(_), Some(_)) => {
                return Err(ApiError::BadRequest(
                    "give `program` or `program_id`, not both".into(),
                ));
            }
            (Some(p), None) => p.clone(),
            (None, Some(id)) => {
                let id = SessionId::parse(id)
                    .map_err(|e| ApiError::BadRequest(format!("program_id: {e}")))?;
                index
                    .get_program(id)
                    .map_err(ApiError::internal)?
                    .ok_or(ApiError::NotFound {
                        what: "program",
                        id: id.to_string(),
                    })?
                    .program
            }
            (None, None) => Program::default_program(),
        };
        program
            .validate()
            .map_err(|e| ApiError::BadRequest(e.to_string()))?;
        let expert = expert_or_default(self.expert, model.is_some());
        if expert == ExpertChoice::Cnn && model.is_none() {
            return Err(ApiError::BadRequest(SpecError::NoModel.to_string()));
        }
        let learner_model = self.learner_model.clone().unwrap_or_default();
        learner_model
            .validate()
            .map_err(|e| ApiError::BadRequest(format!("learner_model: {e}")))?;
        let config = StudyConfig {
            program,
            learners: self.learners,
            seed: self.seed.unwrap_or(1),
            expert,
            model: model.cloned(),
            groups: self.groups.clone().unwrap_or_else(|| GROUPS.to_vec()),
            learner_model,
            threads,
        };
        let runs = config.run_count();
        Ok(PreparedStudy { config, runs })
    }
}

/// Run a prepared study as run `run_id`: progress in its status document
/// as runs finish, the result (or the error) at the end, stored in the
/// index.
pub async fn drive(runs: Arc<Runs>, index: Index, run_id: SessionId, study: PreparedStudy) {
    let threads = study.config.threads.get();
    let permits = u32::try_from(threads).unwrap_or(1);
    let outcome = match Arc::clone(runs.pool()).acquire_many_owned(permits).await {
        Ok(permit) => {
            let progress = Arc::clone(&runs);
            let done = tokio::task::spawn_blocking(move || {
                let _permit = permit;
                let count = AtomicUsize::new(0);
                run_study(&study.config, &|| {
                    let n = count.fetch_add(1, Ordering::Relaxed) + 1;
                    // Progress every 50 runs keeps the lock off the hot path.
                    if n % 50 == 0 || n == study.runs {
                        progress.update(run_id, |v| v.trials_done = n);
                    }
                    !progress.closing()
                })
            })
            .await;
            match done {
                Ok(r) => r.map_err(|e| e.to_string()),
                Err(e) => {
                    tracing::error!(run = %run_id, "study worker: {e}");
                    Err("internal error".to_owned())
                }
            }
        }
        Err(_) => Err("the server shut down".to_owned()),
    };
    let Some(mut view) = runs.take(run_id) else {
        return;
    };
    match outcome {
        Ok(result) => {
            view.trials_done = result.runs;
            view.study = Some(result);
            view.status = RunStatus::Done;
        }
        Err(e) => {
            view.status = RunStatus::Failed;
            view.error = Some(e);
        }
    }
    tracing::info!(run = %run_id, status = ?view.status, "study ended");
    store_finished(index, view).await;
}
