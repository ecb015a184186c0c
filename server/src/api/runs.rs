//! Automated runs: `POST /api/runs` queues a batch of headless trials
//! (the same trials as `drivecoach run` for the same request, built by
//! `session::batch`) in the index, one row per trial. The run workers of
//! every replica sharing the index take trials from that queue
//! (`runs::worker`) and run them faster than real time, each batch a
//! `spawn_blocking` job holding a semaphore permit, so runs never take
//! more than `limits.run_workers` cores from the live loops. Each trial is
//! recorded and indexed as a session; the run's status is its document
//! plus its trials' rows, and the document is completed when the last
//! trial settles. Studies run on the replica that was asked.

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
use super::index::{Index, IndexError, MAX_TRIAL_ATTEMPTS, TrialRow};
use super::quotas::{RUN_RETRY_S, TrialLedger};
use super::sessions::{IdPath, blocking, now_ms, rfc3339};
use super::settings::{CourseChoice, check_name};
use super::studies::{self, CreateStudy, PreparedStudy};

mod trials;
pub mod worker;
use crate::recording::store::SessionId;
use crate::session::batch::BatchSummary;
use crate::session::metrics::TrialMetrics;
use crate::session::spec::{
    DriverChoice, ExpertChoice, GuidanceChoice, Mode, SpecError, SpeedSpec,
};
use crate::training::study::StudyResult;
use crate::wire;
pub use trials::TrialError;
use trials::plan_for;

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
    /// The replica that ran it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub replica: Option<String>,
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
    /// Held while a run is admitted (quota checked, trials queued).
    admit: tokio::sync::Mutex<()>,
    /// Wakes this replica's workers when a run is queued here.
    wake: tokio::sync::Notify,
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
            admit: tokio::sync::Mutex::new(()),
            wake: tokio::sync::Notify::new(),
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

    /// The task tracker shutdown waits for (workers, studies).
    pub fn tasks(&self) -> &TaskTracker {
        &self.tasks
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
    /// Trials, queued in the index.
    Trials,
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
            let (plan, _) = plan_for(r, state.model.is_some())?;
            if plan.spec.expert == Some(ExpertChoice::Cnn) && state.model.is_none() {
                return Err(ApiError::BadRequest(SpecError::NoModel.to_string()));
            }
            state.config.quotas.check_disk(state.store.dir())?;
            (r.trials, Work::Trials)
        }
        RunRequest::Study(r) => {
            let (index, model, r) = (state.index.clone(), state.model.clone(), r.clone());
            let threads = NonZeroUsize::new(state.runs.workers).unwrap_or(NonZeroUsize::MIN);
            let study = blocking(move || r.prepare(&index, model.as_ref(), threads)).await?;
            (study.runs, Work::Study(Box::new(study)))
        }
    };
    let quotas = &state.config.quotas;
    // Checked and booked under the lock, so simultaneous requests to this
    // replica cannot all pass.
    let _admitting = state.runs.admit.lock().await;
    let queued = {
        let (index, name) = (state.index.clone(), caller.name.clone());
        blocking(move || index.open_runs_of(&name).map_err(ApiError::internal)).await?
    };
    let view = RunView {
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
    };
    {
        let mut active = state.runs.active();
        let studying = active.values().filter(|v| v.owner == caller.name).count();
        let mine = studying + usize::try_from(queued).unwrap_or(0);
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
        if matches!(work, Work::Study(_)) {
            active.insert(id, view.clone());
        }
    }
    tracing::info!(run = %id, owner = %caller.name, trials, "run started");
    match work {
        Work::Trials => {
            let index = state.index.clone();
            let (owner, created) = (caller.name.clone(), now_ms());
            blocking(move || {
                index
                    .queue_run(id, &owner, created, &view, trials)
                    .map_err(ApiError::internal)
            })
            .await?;
            state.runs.wake.notify_waiters();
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

/// A run's status: its document, brought up to date from its trials'
/// rows while it is open (a finished run's document is complete).
pub fn current(index: &Index, view: RunView) -> Result<RunView, IndexError> {
    if view.status != RunStatus::Running || !matches!(view.request, RunRequest::Trials(_)) {
        return Ok(view);
    }
    let rows = index.run_trials(view.id)?;
    Ok(assemble(view, &rows))
}

/// `view` with the trials in `rows`: results of the done ones, the status
/// (running while any is queued or running; failed when one failed), and
/// the aggregate once none is open. A run without rows is left as it is.
pub fn assemble(mut view: RunView, rows: &[TrialRow]) -> RunView {
    if rows.is_empty() {
        return view;
    }
    let mut results = Vec::with_capacity(rows.len());
    let mut error: Option<String> = None;
    let mut open = false;
    for r in rows {
        match r.state.as_str() {
            "done" => match r.result.as_deref().map(serde_json::from_str::<TrialResult>) {
                Some(Ok(mut t)) => {
                    t.replica = r.replica.clone();
                    results.push(t);
                }
                _ => {
                    error.get_or_insert_with(|| {
                        format!("trial {}: its result does not decode", r.trial)
                    });
                }
            },
            "failed" => {
                error.get_or_insert_with(|| {
                    r.result.clone().unwrap_or_else(|| {
                        format!(
                            "trial {} was taken by {MAX_TRIAL_ATTEMPTS} replicas that stopped on it",
                            r.trial
                        )
                    })
                });
            }
            "queued" | "running" => open = true,
            _ => {}
        }
    }
    view.trials_done = results.len();
    view.trials = results;
    view.status = if open {
        RunStatus::Running
    } else if error.is_some() {
        RunStatus::Failed
    } else {
        RunStatus::Done
    };
    if !open {
        let metrics: Vec<TrialMetrics> = view.trials.iter().map(|t| t.metrics.clone()).collect();
        view.summary = Some(BatchSummary::of(&metrics));
        view.error = error;
    }
    view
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
            blocking(move || {
                index
                    .get_run::<RunView>(id)
                    .and_then(|r| r.map(|(_, v)| current(&index, v)).transpose())
                    .map_err(ApiError::internal)
            })
            .await?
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
        let listed = index
            .list_runs::<RunView>(owner.as_deref(), 1000)
            .map_err(ApiError::internal)?;
        listed
            .into_iter()
            .map(|v| current(&index, v))
            .collect::<Result<Vec<_>, _>>()
            .map_err(ApiError::internal)
    })
    .await?;
    views.extend(done);
    Ok(Json(views))
}
