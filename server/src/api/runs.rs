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
use super::index::{Index, IndexError, SessionRow};
use super::quotas::{QuotaConfig, RUN_RETRY_S, TrialLedger};
use super::sessions::{IdPath, blocking, now_ms, rfc3339};
use super::settings::{CourseChoice, SessionSettings, check_name, expert_or_default};
use super::studies::{self, CreateStudy, PreparedStudy};
use crate::expert::cnn::CnnModel;
use crate::recording::recorder::{RecordError, Recorder};
use crate::recording::store::{SessionId, Store, StoreError};
use crate::session::batch::{BatchSummary, Executor, Job, Next, Ran, StopRule, TickSink};
use crate::session::machine::SessionState;
use crate::session::messages::TickRecord;
use crate::session::metrics::TrialMetrics;
use crate::session::spec::{
    DriverChoice, ExpertChoice, GuidanceChoice, Mode, SessionSpec, SpecError, SpeedSpec, TrialPlan,
};
use crate::sim::plant::PlantParams;
use crate::sim::time::SimTime;
use crate::training::study::StudyResult;
use crate::wire;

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

/// Why a trial of a run failed.
#[derive(Debug, thiserror::Error)]
pub enum TrialError {
    /// The trial's spec was refused.
    #[error("building the trial: {0}")]
    Spec(#[from] SpecError),
    /// Its recording failed.
    #[error("recording: {0}")]
    Record(#[from] RecordError),
    /// The index failed.
    #[error(transparent)]
    Index(#[from] IndexError),
    /// The store failed.
    #[error(transparent)]
    Store(#[from] StoreError),
    /// A file failed.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: std::path::PathBuf,
        /// The error.
        source: std::io::Error,
    },
    /// The server shut down before the trial started.
    #[error("the server shut down")]
    ShutDown,
    /// The store's disk is below its floor.
    #[error("{0}")]
    Refused(ApiError),
}

/// The run's plan and the name its course is listed under.
fn plan_for(req: &CreateRun, has_model: bool) -> ApiResult<(TrialPlan, String)> {
    if !(1..=MAX_RUN_TRIALS).contains(&req.trials) {
        return Err(ApiError::BadRequest(format!(
            "trials must be 1 to {MAX_RUN_TRIALS}"
        )));
    }
    let (course, course_name) = CourseChoice::resolve(req.course.as_ref())?;
    let driver = match req.mode {
        Mode::Autopilot => None,
        Mode::Demo => Some(req.driver.unwrap_or(DriverChoice::D1).into()),
        Mode::Trainee => Some(req.driver.unwrap_or(DriverChoice::Novice).into()),
    };
    let spec = SessionSpec {
        mode: req.mode,
        course,
        expert: Some(expert_or_default(req.expert, has_model)),
        driver,
        guidance: req.guidance.unwrap_or_default().into(),
        speed: req.speed.clone().unwrap_or_default(),
        seed: 0,
        plant: PlantParams::default(),
        label: Default::default(),
    };
    spec.validate()
        .map_err(|e| ApiError::BadRequest(e.to_string()))?;
    let plan = TrialPlan {
        spec,
        seed: req.seed.unwrap_or(1),
    };
    Ok((plan, course_name))
}

/// What a run does.
enum Work {
    /// Trials of a plan, their course listed under a name.
    Trials(Box<TrialPlan>, String),
    /// A study.
    Study(Box<PreparedStudy>),
}

/// What a run's trials share.
struct RunContext {
    plan: TrialPlan,
    model: Option<Arc<CnnModel>>,
    run_id: SessionId,
    owner: String,
    course: String,
    store: Store,
    index: Index,
    runs: Arc<Runs>,
    metrics: Arc<super::metrics::Metrics>,
    quotas: QuotaConfig,
}

/// A trial's recording in progress.
struct TrialRecording {
    id: SessionId,
    recorder: Recorder<BufWriter<File>>,
}

impl TickSink for TrialRecording {
    type Error = RecordError;
    fn tick(&mut self, tick: &TickRecord) -> Result<(), RecordError> {
        self.recorder.tick(SimTime::from_ticks(tick.tick), tick)
    }
}

impl RunContext {
    fn open(&self, trial: usize) -> Result<Job<TrialRecording>, TrialError> {
        if self.runs.closing.is_cancelled() {
            return Err(TrialError::ShutDown);
        }
        self.quotas
            .check_disk(self.store.dir())
            .map_err(TrialError::Refused)?;
        let spec = self.plan.trial(trial);
        let session = spec.build(self.model.as_ref())?;
        let id = SessionId::new();
        let row = SessionRow {
            id,
            owner: self.owner.clone(),
            trainee: self.owner.clone(),
            mode: spec.mode,
            course: self.course.clone(),
            created_at_ms: now_ms(),
            state: SessionState::Running,
            settings: SessionSettings::of(&spec, self.course.clone(), Some(trial)),
            summary: None,
            run_id: Some(self.run_id),
            recording_bytes: None,
            program: None,
        };
        self.index.put(&row)?;
        let partial = self.store.partial_path(id);
        let file = File::create(&partial).map_err(|source| TrialError::Io {
            path: partial.clone(),
            source,
        })?;
        let mut recorder = Recorder::new(BufWriter::new(file))?;
        recorder.meta(SimTime::default(), &session.meta())?;
        Ok(Job {
            session,
            stop: StopRule::TRIAL,
            sink: TrialRecording { id, recorder },
        })
    }

    fn close(
        &self,
        trial: usize,
        ran: Ran<TrialRecording>,
    ) -> Result<Next<(), TrialRecording>, TrialError> {
        let TrialRecording { id, recorder } = ran.sink;
        let partial = self.store.partial_path(id);
        let time = ran.session.run().state().time;
        let writer = recorder.finish(time, &ran.summary)?;
        writer.into_inner().map_err(|e| TrialError::Io {
            path: partial.clone(),
            source: e.into_error(),
        })?;
        let path = self.store.publish(&partial, id)?;
        let bytes = std::fs::metadata(&path).map(|m| m.len()).ok();
        self.index
            .finish(id, SessionState::Finished, &ran.summary, bytes)?;
        self.metrics.trials.inc();
        let result = TrialResult {
            trial,
            seed: self.plan.trial_seed(trial),
            session_id: id,
            metrics: ran.metrics,
        };
        if let Some(view) = self.runs.active().get_mut(&self.run_id) {
            view.trials.push(result);
            view.trials.sort_by_key(|t| t.trial);
            view.trials_done = view.trials.len();
        }
        Ok(Next::Done(()))
    }
}

async fn drive(ctx: RunContext, trials: usize) {
    let runs = Arc::clone(&ctx.runs);
    let run_id = ctx.run_id;
    let index = ctx.index.clone();
    let threads = trials.clamp(1, runs.workers);
    let permits = u32::try_from(threads).unwrap_or(1);
    let outcome = match Arc::clone(&runs.pool).acquire_many_owned(permits).await {
        Ok(permit) => {
            let done = tokio::task::spawn_blocking(move || {
                let _permit = permit;
                let exec = Executor {
                    threads: NonZeroUsize::new(threads).unwrap_or(NonZeroUsize::MIN),
                    ..Executor::default()
                };
                exec.run(trials, &|i| ctx.open(i), &|i, ran| ctx.close(i, ran))
            })
            .await;
            match done {
                Ok(Ok(_)) => None,
                Ok(Err(e)) => Some(e.to_string()),
                Err(e) => {
                    tracing::error!(run = %run_id, "run worker: {e}");
                    Some("internal error".to_owned())
                }
            }
        }
        Err(_) => Some(TrialError::ShutDown.to_string()),
    };
    let view = runs.active().remove(&run_id);
    if let Some(mut view) = view {
        let metrics: Vec<TrialMetrics> = view.trials.iter().map(|t| t.metrics.clone()).collect();
        view.summary = Some(BatchSummary::of(&metrics));
        view.status = if outcome.is_some() {
            RunStatus::Failed
        } else {
            RunStatus::Done
        };
        view.error = outcome;
        tracing::info!(run = %run_id, trials = view.trials_done, status = ?view.status, "run ended");
        let created = now_ms();
        let stored = tokio::task::spawn_blocking(move || {
            index.put_run(run_id, &view.owner.clone(), created, &view)
        })
        .await;
        match stored {
            Ok(Ok(())) => {}
            Ok(Err(e)) => tracing::error!(run = %run_id, "storing the run's results: {e}"),
            Err(e) => tracing::error!(run = %run_id, "storing the run's results: {e}"),
        }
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
