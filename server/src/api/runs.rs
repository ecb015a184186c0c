//! Automated runs: `POST /api/runs` starts a batch of headless trials
//! (the same trials as `drivecoach run` for the same request, built by
//! `session::batch`), run faster than real time on a bounded pool —
//! each trial a `spawn_blocking` job holding a semaphore permit, so runs
//! never take more than `limits.run_workers` cores from the live loops.
//! Each trial is recorded and indexed as a session; the run's status
//! document is kept in the index.

use std::collections::HashMap;
use std::fs::File;
use std::io::BufWriter;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

use axum::Json;
use axum::extract::{Path, State};
use axum::http::StatusCode;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use tokio::sync::{Semaphore, watch};

use super::AppState;
use super::auth::Caller;
use super::error::{ApiError, ApiResult};
use super::extract::ApiJson;
use super::index::{Index, SessionRow};
use super::sessions::{IdPath, blocking, now_ms, rfc3339};
use super::settings::{CourseChoice, check_name, expert_choice};
use super::store::{SessionId, Store};
use crate::expert::styles;
use crate::session::batch::{BatchSummary, GuidanceChoice, SpeedSpec, TrialMode, TrialPlan};
use crate::session::metrics::TrialMetrics;
use crate::session::recorder::Recorder;
use crate::session::trial::run_trial;

/// Most trials in one run (the paper's protocol is 17).
pub const MAX_RUN_TRIALS: usize = 200;

/// `POST /api/runs`.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct CreateRun {
    /// Course (default `slalom`).
    #[serde(default)]
    pub course: Option<CourseChoice>,
    /// Number of trials, 1–200.
    pub trials: usize,
    /// Who drives.
    pub mode: TrialMode,
    /// Simulated driver of trainee/demo trials (default `novice` / `d1`).
    #[serde(default)]
    pub driver: Option<String>,
    /// Guidance of trainee trials (default `fixed`).
    #[serde(default)]
    pub guidance: Option<GuidanceChoice>,
    /// Speed of each trial (default random profiles).
    #[serde(default)]
    pub speed: Option<SpeedSpec>,
    /// Batch seed (default 1, like the CLI).
    #[serde(default)]
    pub seed: Option<u64>,
    /// θd source: `cnn` (default with a model) or `d1`…`d4`.
    #[serde(default)]
    pub expert: Option<String>,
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
    pub request: CreateRun,
    /// Trials finished.
    pub trials_done: usize,
    /// Results so far, by trial index.
    pub trials: Vec<TrialResult>,
    /// Aggregate metrics once done.
    pub summary: Option<BatchSummary>,
    /// Why it failed.
    pub error: Option<String>,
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
    pool: Arc<Semaphore>,
    active: Mutex<HashMap<SessionId, RunView>>,
    running: watch::Sender<usize>,
    closing: AtomicBool,
}

impl Runs {
    /// A pool of `workers`.
    pub fn new(workers: usize) -> Self {
        Self {
            pool: Arc::new(Semaphore::new(workers.max(1))),
            active: Mutex::new(HashMap::new()),
            running: watch::Sender::new(0),
            closing: AtomicBool::new(false),
        }
    }

    fn active(&self) -> std::sync::MutexGuard<'_, HashMap<SessionId, RunView>> {
        self.active.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Start no new trial; wait for the trials in flight.
    pub async fn shutdown(&self) {
        self.closing.store(true, Ordering::Release);
        let mut rx = self.running.subscribe();
        let _ = rx.wait_for(|n| *n == 0).await;
    }
}

fn plan_for(req: &CreateRun, state: &AppState) -> ApiResult<TrialPlan> {
    if !(1..=MAX_RUN_TRIALS).contains(&req.trials) {
        return Err(ApiError::BadRequest(format!(
            "trials must be 1 to {MAX_RUN_TRIALS}"
        )));
    }
    let (course, _) = CourseChoice::resolve(req.course.as_ref())?;
    let (expert, _) = expert_choice(req.expert.as_deref(), state.model.as_ref())?;
    let default_driver = if req.mode == TrialMode::Demo {
        "d1"
    } else {
        "novice"
    };
    let name = req.driver.as_deref().unwrap_or(default_driver);
    let driver = styles::by_name(name).ok_or_else(|| {
        ApiError::BadRequest(format!(
            "unknown driver `{}`: expected novice, d1, d2, d3 or d4",
            name.chars().take(40).collect::<String>()
        ))
    })?;
    let speed = req.speed.clone().unwrap_or(SpeedSpec::Random);
    // Check the profile once (it is per trial only for `random`).
    speed
        .profile(&mut rand::SeedableRng::seed_from_u64(0))
        .map_err(|e| ApiError::BadRequest(format!("speed: {e}")))?;
    Ok(TrialPlan {
        mode: req.mode,
        course,
        speed,
        expert,
        driver,
        guidance: req.guidance.unwrap_or_default(),
        seed: req.seed.unwrap_or(1),
    })
}

struct TrialJob {
    plan: Arc<TrialPlan>,
    trial: usize,
    run_id: SessionId,
    owner: String,
    store: Store,
    index: Index,
}

fn run_one(job: TrialJob) -> Result<TrialResult, String> {
    let id = SessionId::new();
    let session = job.plan.session(job.trial).map_err(|e| e.to_string())?;
    let seed = job.plan.trial_seed(job.trial);
    let row = SessionRow {
        id,
        owner: job.owner.clone(),
        trainee: job.owner.clone(),
        mode: job.plan.mode.name().to_owned(),
        course: job.plan.course.name.clone(),
        created_at_ms: now_ms(),
        state: "running".into(),
        settings: serde_json::json!({
            "mode": job.plan.mode, "trial": job.trial, "seed": seed,
            "speed": job.plan.speed, "guidance": job.plan.guidance, "run_id": job.run_id,
        }),
        summary: None,
        run_id: Some(job.run_id),
        recording_bytes: None,
    };
    job.index.put(&row).map_err(|e| e.to_string())?;
    let partial = job.store.partial_path(id);
    let file = File::create(&partial).map_err(|e| format!("{}: {e}", partial.display()))?;
    let recorder = Recorder::new(BufWriter::new(file)).map_err(|e| e.to_string())?;
    let outcome = run_trial(session, Some(recorder)).map_err(|e| e.to_string())?;
    let path = job.store.publish(&partial, id).map_err(|e| e.to_string())?;
    let bytes = std::fs::metadata(&path).map(|m| m.len()).ok();
    job.index
        .finish(id, "finished", &outcome.summary, bytes)
        .map_err(|e| e.to_string())?;
    Ok(TrialResult {
        trial: job.trial,
        seed,
        session_id: id,
        metrics: outcome.metrics,
    })
}

async fn drive(state: AppState, plan: Arc<TrialPlan>, run_id: SessionId, owner: String) {
    let runs = Arc::clone(&state.runs);
    let n = runs.active().get(&run_id).map_or(0, |r| r.request.trials);
    let mut jobs = tokio::task::JoinSet::new();
    for trial in 0..n {
        let job = TrialJob {
            plan: Arc::clone(&plan),
            trial,
            run_id,
            owner: owner.clone(),
            store: state.store.clone(),
            index: state.index.clone(),
        };
        let (pool, runs) = (Arc::clone(&runs.pool), Arc::clone(&runs));
        jobs.spawn(async move {
            let _permit = pool.acquire_owned().await.map_err(|e| e.to_string())?;
            if runs.closing.load(Ordering::Acquire) {
                return Err("the server shut down".to_owned());
            }
            tokio::task::spawn_blocking(move || run_one(job))
                .await
                .map_err(|e| e.to_string())?
        });
    }
    let mut error = None;
    while let Some(done) = jobs.join_next().await {
        match done.map_err(|e| e.to_string()).and_then(|r| r) {
            Ok(result) => {
                state.metrics.trials.inc();
                if let Some(view) = runs.active().get_mut(&run_id) {
                    view.trials.push(result);
                    view.trials.sort_by_key(|t| t.trial);
                    view.trials_done = view.trials.len();
                }
            }
            Err(e) => {
                error.get_or_insert(e);
            }
        }
    }
    let view = runs.active().remove(&run_id);
    if let Some(mut view) = view {
        let metrics: Vec<TrialMetrics> = view.trials.iter().map(|t| t.metrics.clone()).collect();
        view.summary = Some(BatchSummary::of(&metrics));
        view.status = if error.is_some() {
            RunStatus::Failed
        } else {
            RunStatus::Done
        };
        view.error = error;
        tracing::info!(run = %run_id, trials = view.trials_done, status = ?view.status, "run ended");
        let index = state.index.clone();
        let created = now_ms();
        let stored = tokio::task::spawn_blocking(move || {
            index.put_run(run_id, &view.owner.clone(), created, &view)
        })
        .await;
        if !matches!(stored, Ok(Ok(()))) {
            tracing::error!(run = %run_id, "storing the run's results failed");
        }
    }
    runs.running.send_modify(|n| *n = n.saturating_sub(1));
}

/// `POST /api/runs`.
pub async fn create(
    State(state): State<AppState>,
    caller: Caller,
    ApiJson(req): ApiJson<CreateRun>,
) -> ApiResult<(StatusCode, Json<RunStarted>)> {
    check_name("owner", &caller.name)?;
    if state.runs.closing.load(Ordering::Acquire) {
        return Err(ApiError::ShuttingDown);
    }
    let plan = Arc::new(plan_for(&req, &state)?);
    let id = SessionId::new();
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
    };
    state.runs.active().insert(id, view);
    state.runs.running.send_modify(|n| *n += 1);
    tracing::info!(run = %id, owner = %caller.name, "run started");
    tokio::spawn(drive(state.clone(), plan, id, caller.name.clone()));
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
    Path(p): Path<IdPath>,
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
