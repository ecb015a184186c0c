//! The trials of an automated run: the plan a request makes, and each
//! trial opened as a recorded session and closed into its result, on a
//! run worker's thread (`runs::worker`).

use std::fs::File;
use std::io::BufWriter;
use std::sync::Arc;

use super::{CreateRun, MAX_RUN_TRIALS, TrialResult};
use crate::api::error::{ApiError, ApiResult};
use crate::api::index::{Index, IndexError, SessionRow};
use crate::api::quotas::QuotaConfig;
use crate::api::sessions::now_ms;
use crate::api::settings::{CourseChoice, SessionSettings, expert_or_default};
use crate::expert::cnn::CnnModel;
use crate::recording::recorder::{RecordError, Recorder};
use crate::recording::store::{SessionId, Store, StoreError};
use crate::recording::wall_clock_ns;
use crate::session::batch::{Job, Next, Ran, StopRule, TickSink};
use crate::session::machine::SessionState;
use crate::session::messages::TickRecord;
use crate::session::spec::{DriverChoice, Mode, SessionSpec, SpecError, TrialPlan};
use crate::sim::plant::PlantParams;
use crate::sim::time::SimTime;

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
    /// The store's disk is below its floor.
    #[error("{0}")]
    Refused(ApiError),
}

/// The run's plan and the name its course is listed under.
pub(super) fn plan_for(req: &CreateRun, has_model: bool) -> ApiResult<(TrialPlan, String)> {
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
        wheel: Default::default(),
    };
    spec.validate()
        .map_err(|e| ApiError::BadRequest(e.to_string()))?;
    let plan = TrialPlan {
        spec,
        seed: req.seed.unwrap_or(1),
    };
    Ok((plan, course_name))
}

/// What a run's trials share.
pub(super) struct RunContext {
    pub(super) plan: TrialPlan,
    pub(super) model: Option<Arc<CnnModel>>,
    pub(super) run_id: SessionId,
    pub(super) owner: String,
    pub(super) course: String,
    pub(super) store: Store,
    pub(super) index: Index,
    pub(super) metrics: Arc<crate::api::metrics::Metrics>,
    pub(super) quotas: QuotaConfig,
}

/// A trial's recording in progress.
pub(super) struct TrialRecording {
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
    /// Trial `trial` as a job, its session indexed and its recording open.
    pub(super) fn open(&self, trial: usize) -> Result<Job<TrialRecording>, TrialError> {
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
        recorder.meta(
            SimTime::default(),
            &session.meta().started_at(wall_clock_ns()),
        )?;
        Ok(Job {
            session,
            stop: StopRule::TRIAL,
            sink: TrialRecording { id, recorder },
        })
    }

    /// A finished trial: its recording published and indexed, its result.
    pub(super) fn close(
        &self,
        trial: usize,
        ran: Ran<TrialRecording>,
    ) -> Result<Next<TrialResult, TrialRecording>, TrialError> {
        let TrialRecording { id, recorder } = ran.sink;
        let partial = self.store.partial_path(id);
        let time = ran.session.run().state().time;
        let writer = recorder.finish(time, &ran.summary)?;
        writer.into_inner().map_err(|e| TrialError::Io {
            path: partial.clone(),
            source: e.into_error(),
        })?;
        let bytes = match self.store.publish(&partial, id) {
            Ok(published) => Some(published.bytes),
            // Kept in the data dir; the size is indexed once it is uploaded.
            Err(e) if e.is_pending() => {
                tracing::warn!(session = %id, "trial recording kept for a later upload: {e}");
                None
            }
            Err(e) => return Err(e.into()),
        };
        self.index
            .finish(id, SessionState::Finished, &ran.summary, bytes)?;
        self.metrics.trials.inc();
        Ok(Next::Done(TrialResult {
            trial,
            seed: self.plan.trial_seed(trial),
            session_id: id,
            replica: None,
            metrics: ran.metrics,
        }))
    }
}
