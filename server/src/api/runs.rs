//! Automated runs: `POST /api/runs` starts a batch of headless trials
//! (the same trials as `drivecoach run` for the same request, built by
//! `session::batch`), run faster than real time on a bounded pool —
//! each trial a `spawn_blocking` job holding a semaphore permit, so runs
//! never take more than `limits.run_workers` cores from the live loops.
//! Each trial is recorded and indexed as a session; the run's status
//! document is kept in the index.

use std::collections::HashMap;
use std::num::NonZeroUsize;
use std::sync::{Arc, Mutex};

use axum::Json;
use axum::extract::State;
use axum::http::StatusCode;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use tokio::sync::Semaphore;
use tokio_util::sync::CancellationToken;
use tokio_util::task::TaskTracker;

use super::AppState;
use super::auth::Caller;
use super::error::{ApiError, ApiResult};
use super::extract::{ApiJson, ApiPath};
use super::index::Index;
use super::quotas::{RUN_RETRY_S, TrialLedger};
use super::sessions::{IdPath, blocking, now_ms, rfc3339};
use super::settings::{CourseChoice, check_name};
use super::studies::{self, CreateStudy, PreparedStudy};

mod trials;
use crate::recording::store::SessionId;
use crate::session::batch::BatchSummary;
use crate::session::metrics::TrialMetrics;
use crate::session::spec::{
    DriverChoice, ExpertChoice, GuidanceChoice, Mode, SpecError, SpeedSpec, TrialPlan,
};
use crate::training::study::StudyResult;
use crate::wire;
pub use trials::TrialError;
use trials::{RunContext, drive, plan_for};

/// Most trials in one run (the paper's protocol is 17).
pub const MAX_RUN_TRIALS: usize = 200;

/// `POST /api/runs`. Rules across fields, in the schema too: no pedals (no
/// person drives a run), and an autopilot always has guidance.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
#[schemars(extend(
    "not" = { "required": ["speed"], "properties": { "speed": {
        "type": "object", "required": ["kind"], "properties": { "kind": { "const": "pedals" } } } } },
    "allOf" = [{
        "if": { "required": ["mode"], "properties": { "mode": { "const": "autopilot" } } },
        "then": { "properties": { "guidance": { "anyOf": [
            { "type": "null" },
            { "not": { "const": "off" } }
        ] } } }
    }]
))]
pub struct CreateRun {
    /// Course (default `slalom`).
    #[serde(default)]
    pub course: Option<CourseChoice>,
    /// Number of trials, 1–200.
    #[schemars(range(min = 1, max = 200))]
    #[serde(deserialize_with = "wire::whole_usize")]
    pub trials: usize,
    /// Who drives.
    pub mode: Mode,
    /// Simulated driver of trainee/demo trials (default `novice` / `d1`).
    #[serde(default)]
    pub driver: Option<DriverChoice>,
    /// Guidance of trainee trials (default `fixed`).
    #[serde(default)]
    pub guidance: Option<GuidanceChoice>,
    /// Speed of each trial (default random profiles).
    #[serde(default, deserialize_with = "wire::kind_tagged_opt")]
    pub speed: Option<SpeedSpec>,
    /// Batch seed (default 1, like the CLI).
    #[serde(default, deserialize_with = "wire::whole_u64_opt")]
    pub seed: Option<u64>,
    /// θd source (default `cnn` with a model, else `d1`).
    #[serde(default)]
    pub expert: Option<ExpertChoice>,
}

/// `POST /api/runs`: automated trials, or (`"kind": "study"`) a study of
/// simulated learners through a training program (`api::studies`).
#[derive(Debug, Clone, Serialize, JsonSchema)]
#[serde(untagged)]
pub enum RunRequest {
    /// A study.
    Study(CreateStudy),
    /// Trials.
    Trials(CreateRun),
}

/// `"kind": "study"` is a study; anything else is trials, and when it is
/// not, the error says why (an untagged enum would only say that no
/// variant matched).
impl<'de> Deserialize<'de> for RunRequest {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        use serde::de::Error;
        let v = serde_json::Value::deserialize(d)?;
        if v.get("kind").is_some() {
            serde_json::from_value(v)
                .map(Self::Study)
                .map_err(|e| D::Error::custom(format!("study: {e}")))
        } else {
            serde_json::from_value(v)
                .map(Self::Trials)
                .map_err(D::Error::custom)
        }
    }
}

/// Run status.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum RunStatus {
    /// Trials are running.
    Running,
    /// All trials ran.
    Done,
    /// Stopped early (error or shutdown; see `error`).
    Failed,
}

/// One trial's result: the CLI's per-trial metrics plus its session.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
pub struct TrialResult {
    /// Trial index.
    pub trial: usize,
    /// Trial seed.
    pub seed: u64,
    /// The session holding its recording.
    pub session_id: SessionId,
    /// Metrics.
    #[serde(flatten)]
    pub metrics: TrialMetrics,
}

/// A run's status document.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
pub struct RunView {
    /// Id.
    pub id: SessionId,
    /// Creator.
    pub owner: String,
    /// Status.
    pub status: RunStatus,
    /// Creation time, RFC 3339.
    pub created_at: String,
    /// The request.
    pub request: RunRequest,
    /// Trials finished.
    pub trials_done: usize,
    /// Results so far, by trial index.
    pub trials: Vec<TrialResult>,
    /// Aggregate metrics once done.
    pub summary: Option<BatchSummary>,
    /// Why it failed.
    pub error: Option<String>,
    /// A study's result once done (`trials_done` counts its runs).
    #[serde(default)]
    pub study: Option<StudyResult>,
}

/// `202` body.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
pub struct RunStarted {
    /// Id.
    pub id: SessionId,
    /// `running`.
    pub status: RunStatus,
}

/// The pool and the runs in progress.
#[derive(Debug)]
pub struct Runs {
    /// One permit per worker thread; a run holds as many as it uses.
    pool: Arc<Semaphore>,
    workers: usize,
    active: Mutex<HashMap<SessionId, RunView>>,
    /// Trials each caller started in the last hour.
    ledger: TrialLedger,
    tasks: TaskTracker,
    closing: CancellationToken,
}

impl Runs {
    /// A pool of `workers` threads, closing when `closing` is cancelled.
    pub fn new(workers: usize, closing: CancellationToken) -> Self {
        let workers = workers.max(1);
        Self {
            pool: Arc::new(Semaphore::new(workers)),
            workers,
            active: Mutex::new(HashMap::new()),
            ledger: TrialLedger::default(),
            tasks: TaskTracker::new(),
            closing,
        }
    }

    fn active(&self) -> std::sync::MutexGuard<'_, HashMap<SessionId, RunView>> {
        self.active.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// The worker permits.
    pub fn pool(&self) -> &Arc<Semaphore> {
        &self.pool
    }

    /// Whether the server is shutting down.
    pub fn closing(&self) -> bool {
        self.closing.is_cancelled()
    }

    /// Change an active run's status document.
    pub fn update(&self, id: SessionId, f: impl FnOnce(&mut RunView)) {
        if let Some(v) = self.active().get_mut(&id) {
            f(v);
        }
    }

    /// Remove an active run's status document (it is over).
    pub fn take(&self, id: SessionId) -> Option<RunView> {
        self.active().remove(&id)
    }

    /// Start no new trial; wait for the trials in flight.
    pub async fn shutdown(&self) {
        self.closing.cancel();
        self.tasks.close();
        self.tasks.wait().await;
    }
}

/// What a run does.
enum Work {
    /// Trials of a plan, their course listed under a name.
    Trials(Box<TrialPlan>, String),
    /// A study.
    Study(Box<PreparedStudy>),
}

/// Store an ended run's status document in the index, where `GET
/// /api/runs` finds it from then on. A failure is logged: the run is over
/// either way.
pub async fn store_finished(index: Index, view: RunView) {
    let (run_id, created) = (view.id, now_ms());
    let stored =
        tokio::task::spawn_blocking(move || index.put_run(run_id, &view.owner, created, &view))
            .await;
    match stored {
        Ok(Ok(())) => {}
        Ok(Err(e)) => tracing::error!(run = %run_id, "storing the run's result: {e}"),
        Err(e) => tracing::error!(run = %run_id, "storing the run's result: {e}"),
    }
}

/// `POST /api/runs`.
pub async fn create(
    State(state): State<AppState>,
    caller: Caller,
    ApiJson(req): ApiJson<RunRequest>,
) -> ApiResult<(StatusCode, Json<RunStarted>)> {
    check_name("owner", &caller.name)?;
    if state.runs.closing.is_cancelled() {
        return Err(ApiError::ShuttingDown);
    }
    let id = SessionId::new();
    let (trials, work) = match &req {
        RunRequest::Trials(r) => {
            let (plan, course) = plan_for(r, state.model.is_some())?;
            if plan.spec.expert == Some(ExpertChoice::Cnn) && state.model.is_none() {
                return Err(ApiError::BadRequest(SpecError::NoModel.to_string()));
            }
            state.config.quotas.check_disk(state.store.dir())?;
            let trials = r.trials;
            (trials, Work::Trials(Box::new(plan), course))
        }
        RunRequest::Study(r) => {
            let (index, model, r) = (state.index.clone(), state.model.clone(), r.clone());
            let threads = NonZeroUsize::new(state.runs.workers).unwrap_or(NonZeroUsize::MIN);
            let study = blocking(move || r.prepare(&index, model.as_ref(), threads)).await?;
            (study.runs, Work::Study(Box::new(study)))
        }
    };
    let quotas = &state.config.quotas;
    {
        // Checked and booked under the lock, so simultaneous requests cannot all pass.
        let mut active = state.runs.active();
        let mine = active.values().filter(|v| v.owner == caller.name).count();
        if mine >= quotas.runs_per_caller {
            return Err(ApiError::QuotaExceeded {
                message: format!(
                    "{} has {mine} runs queued or running, the quota is {}",
                    caller.name, quotas.runs_per_caller
                ),
                retry_after_s: RUN_RETRY_S,
            });
        }
        state.runs.ledger.book(
            &caller.name,
            trials,
            quotas.trials_per_caller_per_hour,
            std::time::Instant::now(),
        )?;
        active.insert(
            id,
            RunView {
                id,
                owner: caller.name.clone(),
                status: RunStatus::Running,
                created_at: rfc3339(now_ms()),
                request: req,
                trials_done: 0,
                trials: Vec::new(),
                summary: None,
                error: None,
                study: None,
            },
        );
    }
    tracing::info!(run = %id, owner = %caller.name, "run started");
    match work {
        Work::Trials(plan, course) => {
            let ctx = RunContext {
                plan: *plan,
                model: state.model.clone(),
                run_id: id,
                owner: caller.name.clone(),
                course,
                store: state.store.clone(),
                index: state.index.clone(),
                runs: Arc::clone(&state.runs),
                metrics: Arc::clone(&state.metrics),
                quotas: state.config.quotas.clone(),
            };
            state.runs.tasks.spawn(drive(ctx, trials));
        }
        Work::Study(study) => {
            let (runs, index) = (Arc::clone(&state.runs), state.index.clone());
            state
                .runs
                .tasks
                .spawn(studies::drive(runs, index, id, *study));
        }
    }
    Ok((
        StatusCode::ACCEPTED,
        Json(RunStarted {
            id,
            status: RunStatus::Running,
        }),
    ))
}

/// `GET /api/runs/{id}`.
pub async fn get_one(
    State(state): State<AppState>,
    caller: Caller,
    ApiPath(p): ApiPath<IdPath>,
) -> ApiResult<Json<RunView>> {
    let id = p.parse()?;
    let active = state.runs.active().get(&id).cloned();
    let view = match active {
        Some(v) => Some(v),
        None => {
            let index = state.index.clone();
            blocking(move || index.get_run::<RunView>(id).map_err(ApiError::internal))
                .await?
                .map(|(_, v)| v)
        }
    };
    match view {
        Some(v) if caller.may_see(&v.owner) => Ok(Json(v)),
        _ => Err(ApiError::NotFound {
            what: "run",
            id: id.to_string(),
        }),
    }
}

/// `GET /api/runs`.
pub async fn list(State(state): State<AppState>, caller: Caller) -> ApiResult<Json<Vec<RunView>>> {
    let owner = (!caller.is_instructor()).then(|| caller.name.clone());
    let mut views: Vec<RunView> = state
        .runs
        .active()
        .values()
        .filter(|v| caller.may_see(&v.owner))
        .cloned()
        .collect();
    let index = state.index.clone();
    let done = blocking(move || {
        index
            .list_runs::<RunView>(owner.as_deref(), 1000)
            .map_err(ApiError::internal)
    })
    .await?;
    views.extend(done);
    Ok(Json(views))
}
