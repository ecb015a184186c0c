//! Training-program routes: instructors define programs (JSON documents,
//! `training::program`) and enrol trainees; a trainee asks for its next
//! step and drives it (`POST /api/sessions` with `program`); the dashboard
//! reads each trainee's steps and baseline / post-test / retention
//! comparison and the group's (`training::progress`). Also a trainee's
//! learning curves (`GET /api/progress`, `training::curves`). Handlers
//! check access and translate; the rules are in `training`.

use axum::Json;
use axum::extract::State;
use axum::http::StatusCode;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::AppState;
use super::auth::Caller;
use super::error::{ApiError, ApiResult};
use super::extract::{ApiJson, ApiPath, ApiQuery};
use super::index::{Enrolment, Filter, Index, ProgramRow, SessionRow, guidance_of};
use super::sessions::{IdPath, MAX_LIST, blocking, now_ms, rfc3339};
use super::settings::check_name;
use crate::recording::store::SessionId;
use crate::session::machine::SessionState;
use crate::training::curves::{CurvePoint, RunInContext, Series, series};
use crate::training::program::{Program, program_schema};
use crate::training::progress::{
    Comparison, GroupComparison, NextStep, ProgramRun, StepState, group_comparison,
};

/// A program as the API shows it.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
pub struct ProgramView {
    /// Id.
    pub id: SessionId,
    /// Who defined it.
    pub owner: String,
    /// When, RFC 3339.
    pub created_at: String,
    /// The document.
    pub program: Program,
    /// Enrolled trainees (instructors only; empty for trainees).
    pub trainees: Vec<String>,
}

/// `POST /api/programs/{id}/enrolments`.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct EnrolRequest {
    /// The trainee: 1 to 64 characters, no control characters.
    #[schemars(
        length(min = 1, max = 64),
        regex(pattern = r"^[^\u0000-\u001f\u007f-\u009f]*$")
    )]
    pub trainee: String,
}

/// The `{id}` and `{trainee}` of an enrolment's path.
#[derive(Debug, Deserialize, JsonSchema)]
pub struct EnrolmentPath {
    /// Program id (UUID, lower-case hex).
    #[schemars(
        regex(pattern = r"^[0-9a-f]{8}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{12}$"),
        extend("format" = "uuid")
    )]
    pub id: String,
    /// Trainee.
    pub trainee: String,
}

/// `?trainee=` of the routes that default to the caller.
#[derive(Debug, Default, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct TraineeQuery {
    /// The trainee (default: the caller; trainees may only name themselves):
    /// 1 to 64 characters, no control characters.
    #[schemars(
        length(min = 1, max = 64),
        regex(pattern = r"^[^\u0000-\u001f\u007f-\u009f]*$")
    )]
    pub trainee: Option<String>,
}

/// A trainee's next step in one program.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
pub struct ProgramNext {
    /// The program.
    pub program_id: SessionId,
    /// Its name.
    pub program_name: String,
    /// The next step; `None` when the program is complete.
    pub next: Option<NextStepView>,
}

/// [`NextStep`] with its time as RFC 3339.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
pub struct NextStepView {
    /// The step.
    #[serde(flatten)]
    pub step: NextStep,
    /// Not before this time (a retention test), RFC 3339.
    pub available_at: Option<String>,
}

impl From<NextStep> for NextStepView {
    fn from(step: NextStep) -> Self {
        Self {
            available_at: step.available_at_ms.map(rfc3339),
            step,
        }
    }
}

/// One trainee in a program.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
pub struct TraineeInProgram {
    /// The trainee.
    pub trainee: String,
    /// Each step's runs done.
    pub steps: Vec<StepState>,
    /// The next step; `None` when complete.
    pub next: Option<NextStepView>,
    /// Baseline, post-test and retention.
    pub comparison: Comparison,
}

/// `GET /api/programs/{id}/progress`.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
pub struct ProgramProgress {
    /// The program.
    pub program: ProgramView,
    /// Its trainees (a trainee sees itself only).
    pub trainees: Vec<TraineeInProgram>,
    /// The group's comparison, with 95 % intervals over trainees
    /// (instructors only).
    pub group: Option<GroupComparison>,
}

/// `GET /api/progress`.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
pub struct Progress {
    /// The trainee.
    pub trainee: String,
    /// One learning curve per course, guidance mode and speed band.
    pub series: Vec<Series>,
}

fn no_program(id: SessionId) -> ApiError {
    ApiError::NotFound {
        what: "program",
        id: id.to_string(),
    }
}

fn instructors_only(caller: &Caller, what: &str) -> ApiResult<()> {
    if caller.is_instructor() {
        Ok(())
    } else {
        Err(ApiError::Forbidden(format!("only instructors {what}")))
    }
}

/// The trainee a request is about: the caller, or (instructors) the named one.
fn trainee_of(caller: &Caller, asked: Option<String>) -> ApiResult<String> {
    match asked {
        Some(t) if t != caller.name && !caller.is_instructor() => Err(ApiError::Forbidden(
            "trainees see their own progress only".into(),
        )),
        Some(t) => {
            check_name("trainee", &t)?;
            Ok(t)
        }
        None => Ok(caller.name.clone()),
    }
}

fn view_of(index: &Index, row: ProgramRow, caller: &Caller) -> Result<ProgramView, ApiError> {
    let trainees = if caller.is_instructor() {
        index
            .enrolments(row.id)
            .map_err(ApiError::internal)?
            .into_iter()
            .map(|e| e.trainee)
            .collect()
    } else {
        Vec::new()
    };
    Ok(ProgramView {
        id: row.id,
        owner: row.owner,
        created_at: rfc3339(row.created_at_ms),
        program: row.program,
        trainees,
    })
}

/// A program the caller may see: instructors any, trainees those they are
/// enrolled in.
fn visible_program(index: &Index, caller: &Caller, id: SessionId) -> ApiResult<ProgramRow> {
    let row = index
        .get_program(id)
        .map_err(ApiError::internal)?
        .ok_or_else(|| no_program(id))?;
    if caller.is_instructor() {
        return Ok(row);
    }
    let enrolled = index
        .enrolments(id)
        .map_err(ApiError::internal)?
        .iter()
        .any(|e| e.trainee == caller.name);
    if enrolled {
        Ok(row)
    } else {
        Err(no_program(id))
    }
}

/// A finished session as a run of a program.
fn program_run(row: &SessionRow) -> Option<ProgramRun> {
    let step = row.program?.step;
    let summary = row.summary.as_ref()?;
    if row.state != SessionState::Finished {
        return None;
    }
    Some(ProgramRun {
        step,
        at_ms: row.created_at_ms,
        session_id: row.id.to_string(),
        passed: summary.verdict.as_ref().map(|v| v.passed),
        cones_hit: summary.cones_hit,
        rms_error_deg: summary.metrics.get("rms_error_vs_expert_deg").copied(),
        mean_authority: summary
            .metrics
            .get("mean_authority")
            .copied()
            .unwrap_or(0.0),
        assisted: summary.assistance.is_some_and(|a| a.assisted),
    })
}

/// A trainee's finished runs of a program, oldest first.
pub fn runs_of(index: &Index, program: SessionId, trainee: &str) -> ApiResult<Vec<ProgramRun>> {
    let rows = index
        .list(&Filter {
            trainee: Some(trainee.to_owned()),
            program_id: Some(program),
            limit: MAX_LIST,
            ..Filter::default()
        })
        .map_err(ApiError::internal)?;
    let mut runs: Vec<ProgramRun> = rows.iter().filter_map(program_run).collect();
    runs.sort_by(|a, b| (a.at_ms, &a.session_id).cmp(&(b.at_ms, &b.session_id)));
    Ok(runs)
}

/// The step a trainee drives next in a program, for `POST /api/sessions`:
/// enrolled, not complete, open now.
pub fn next_for_session(
    index: &Index,
    program_id: SessionId,
    trainee: &str,
) -> ApiResult<(ProgramRow, NextStep)> {
    let row = index
        .get_program(program_id)
        .map_err(ApiError::internal)?
        .ok_or_else(|| no_program(program_id))?;
    let enrolled = index
        .enrolments(program_id)
        .map_err(ApiError::internal)?
        .iter()
        .any(|e| e.trainee == trainee);
    if !enrolled {
        return Err(ApiError::Conflict(format!(
            "`{trainee}` is not enrolled in program `{}`",
            row.program.name
        )));
    }
    let runs = runs_of(index, program_id, trainee)?;
    let Some(next) = row.program.next_step(&runs) else {
        return Err(ApiError::Conflict(format!(
            "`{trainee}` has completed program `{}`",
            row.program.name
        )));
    };
    if let Some(at) = next.available_at_ms.filter(|at| *at > now_ms()) {
        return Err(ApiError::Conflict(format!(
            "{} of program `{}` opens at {}",
            next.label,
            row.program.name,
            rfc3339(at)
        )));
    }
    Ok((row, next))
}

/// `POST /api/programs` (instructors).
pub async fn create(
    State(state): State<AppState>,
    caller: Caller,
    ApiJson(program): ApiJson<Program>,
) -> ApiResult<(StatusCode, Json<ProgramView>)> {
    instructors_only(&caller, "define programs")?;
    program
        .validate()
        .map_err(|e| ApiError::BadRequest(e.to_string()))?;
    let row = ProgramRow {
        id: SessionId::new(),
        owner: caller.name.clone(),
        created_at_ms: now_ms(),
        program,
    };
    let index = state.index.clone();
    let view = blocking(move || {
        index.put_program(&row).map_err(ApiError::internal)?;
        view_of(&index, row, &caller)
    })
    .await?;
    Ok((StatusCode::CREATED, Json(view)))
}

/// `GET /api/programs`.
pub async fn list(
    State(state): State<AppState>,
    caller: Caller,
) -> ApiResult<Json<Vec<ProgramView>>> {
    let index = state.index.clone();
    let views = blocking(move || {
        let trainee = (!caller.is_instructor()).then_some(caller.name.as_str());
        index
            .list_programs(trainee)
            .map_err(ApiError::internal)?
            .into_iter()
            .map(|r| view_of(&index, r, &caller))
            .collect::<Result<Vec<_>, _>>()
    })
    .await?;
    Ok(Json(views))
}

/// `GET /api/programs/schema`.
pub async fn schema(_caller: Caller) -> Json<serde_json::Value> {
    Json(program_schema())
}

/// `GET /api/programs/{id}`.
pub async fn get_one(
    State(state): State<AppState>,
    caller: Caller,
    ApiPath(p): ApiPath<IdPath>,
) -> ApiResult<Json<ProgramView>> {
    let id = p.parse()?;
    let index = state.index.clone();
    let view = blocking(move || {
        let row = visible_program(&index, &caller, id)?;
        view_of(&index, row, &caller)
    })
    .await?;
    Ok(Json(view))
}

/// `DELETE /api/programs/{id}` (instructors; its sessions stay).
pub async fn delete(
    State(state): State<AppState>,
    caller: Caller,
    ApiPath(p): ApiPath<IdPath>,
) -> ApiResult<StatusCode> {
    instructors_only(&caller, "delete programs")?;
    let id = p.parse()?;
    let index = state.index.clone();
    let gone = blocking(move || index.delete_program(id).map_err(ApiError::internal)).await?;
    if gone {
        Ok(StatusCode::NO_CONTENT)
    } else {
        Err(no_program(id))
    }
}

/// `POST /api/programs/{id}/enrolments` (instructors).
pub async fn enrol(
    State(state): State<AppState>,
    caller: Caller,
    ApiPath(p): ApiPath<IdPath>,
    ApiJson(req): ApiJson<EnrolRequest>,
) -> ApiResult<(StatusCode, Json<ProgramView>)> {
    instructors_only(&caller, "enrol trainees")?;
    check_name("trainee", &req.trainee)?;
    let id = p.parse()?;
    let index = state.index.clone();
    let (new, view) = blocking(move || {
        let row = visible_program(&index, &caller, id)?;
        let new = index
            .enrol(&Enrolment {
                program_id: id,
                trainee: req.trainee,
                enrolled_at_ms: now_ms(),
            })
            .map_err(ApiError::internal)?;
        Ok((new, view_of(&index, row, &caller)?))
    })
    .await?;
    let status = if new {
        StatusCode::CREATED
    } else {
        StatusCode::OK
    };
    Ok((status, Json(view)))
}

/// `DELETE /api/programs/{id}/enrolments/{trainee}` (instructors).
pub async fn unenrol(
    State(state): State<AppState>,
    caller: Caller,
    ApiPath(p): ApiPath<EnrolmentPath>,
) -> ApiResult<StatusCode> {
    instructors_only(&caller, "enrol trainees")?;
    let id = SessionId::parse(&p.id)?;
    let index = state.index.clone();
    let trainee = p.trainee;
    let gone = blocking(move || index.unenrol(id, &trainee).map_err(ApiError::internal)).await?;
    if gone {
        Ok(StatusCode::NO_CONTENT)
    } else {
        Err(ApiError::NotFound {
            what: "enrolment",
            id: id.to_string(),
        })
    }
}

/// `GET /api/programs/next`.
pub async fn next(
    State(state): State<AppState>,
    caller: Caller,
    ApiQuery(q): ApiQuery<TraineeQuery>,
) -> ApiResult<Json<Vec<ProgramNext>>> {
    let trainee = trainee_of(&caller, q.trainee)?;
    let index = state.index.clone();
    let out = blocking(move || {
        index
            .list_programs(Some(&trainee))
            .map_err(ApiError::internal)?
            .into_iter()
            .map(|row| {
                let runs = runs_of(&index, row.id, &trainee)?;
                Ok(ProgramNext {
                    program_id: row.id,
                    next: row.program.next_step(&runs).map(NextStepView::from),
                    program_name: row.program.name,
                })
            })
            .collect::<ApiResult<Vec<_>>>()
    })
    .await?;
    Ok(Json(out))
}

/// `GET /api/programs/{id}/progress`.
pub async fn progress(
    State(state): State<AppState>,
    caller: Caller,
    ApiPath(p): ApiPath<IdPath>,
) -> ApiResult<Json<ProgramProgress>> {
    let id = p.parse()?;
    let index = state.index.clone();
    let out = blocking(move || {
        let row = visible_program(&index, &caller, id)?;
        let names: Vec<String> = if caller.is_instructor() {
            index
                .enrolments(id)
                .map_err(ApiError::internal)?
                .into_iter()
                .map(|e| e.trainee)
                .collect()
        } else {
            vec![caller.name.clone()]
        };
        let mut trainees = Vec::with_capacity(names.len());
        for trainee in names {
            let runs = runs_of(&index, id, &trainee)?;
            trainees.push(TraineeInProgram {
                steps: row.program.step_states(&runs),
                next: row.program.next_step(&runs).map(NextStepView::from),
                comparison: row.program.comparison(&runs),
                trainee,
            });
        }
        let group = caller.is_instructor().then(|| {
            group_comparison(
                &trainees
                    .iter()
                    .map(|t| t.comparison.clone())
                    .collect::<Vec<_>>(),
            )
        });
        Ok(ProgramProgress {
            program: view_of(&index, row, &caller)?,
            trainees,
            group,
        })
    })
    .await?;
    Ok(Json(out))
}

/// `GET /api/progress`: a trainee's learning curves.
pub async fn curves(
    State(state): State<AppState>,
    caller: Caller,
    ApiQuery(q): ApiQuery<TraineeQuery>,
) -> ApiResult<Json<Progress>> {
    let trainee = trainee_of(&caller, q.trainee)?;
    let index = state.index.clone();
    let owner = (!caller.is_instructor()).then(|| caller.name.clone());
    let out = blocking(move || {
        let rows = index
            .list(&Filter {
                owner,
                trainee: Some(trainee.clone()),
                limit: MAX_LIST,
                ..Filter::default()
            })
            .map_err(ApiError::internal)?;
        let runs = rows
            .iter()
            .filter(|r| r.state == SessionState::Finished)
            .filter_map(|r| {
                let s = r.summary.as_ref()?;
                let metric = |k: &str| s.metrics.get(k).copied();
                Some(RunInContext {
                    course: r.course.clone(),
                    guidance: guidance_of(&r.settings),
                    mean_speed_kmh: metric("mean_speed_kmh")
                        .unwrap_or(1.8 * (s.speed_min_mps + s.speed_max_mps)),
                    at_ms: r.created_at_ms,
                    point: CurvePoint {
                        n: 0,
                        session_id: r.id.to_string(),
                        created_at: rfc3339(r.created_at_ms),
                        passed: s.verdict.as_ref().map(|v| v.passed),
                        assisted: s.assistance.is_some_and(|a| a.assisted),
                        cones_hit: s.cones_hit,
                        rms_error_deg: metric("rms_error_vs_expert_deg"),
                        mean_authority: metric("mean_authority").unwrap_or(0.0),
                        score: s.score,
                    },
                })
            })
            .collect();
        Ok(Progress {
            series: series(runs),
            trainee,
        })
    })
    .await?;
    Ok(Json(out))
}
