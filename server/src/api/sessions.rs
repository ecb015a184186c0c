//! Session routes: create (a live session with its loop and recording),
//! list and get (index + live state), delete (instructors), download the
//! recording and its JSON trace. Handlers check access and translate; the
//! work is in `settings`, `hub`, `index`, `store`.

use std::sync::Arc;

use axum::Json;
use axum::extract::State;
use axum::http::{HeaderMap, StatusCode};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use time::OffsetDateTime;
use time::format_description::well_known::Rfc3339;

use super::AppState;
use super::auth::Caller;
use super::error::{ApiError, ApiResult};
use super::extract::{ApiJson, ApiPath, ApiQuery};
use super::index::{Filter, ProgramStep, SessionRow, guidance_of};
use super::live::LiveSession;
use super::programs;
use super::proxy;
use super::settings::{CourseChoice, CreateSession, SessionSettings};
use crate::recording::reader::{read_tick_records, read_topic};
use crate::recording::store::{SessionId, Store};
use crate::recording::wall_clock_ns;
use crate::recording::writer::RecordingWriter;
use crate::session::machine::{LiveMachine, SessionState};
use crate::session::messages::{Event, Geometry, MetaRecord, SummaryRecord, TickRecord, topics};
use crate::session::spec::{GuidanceChoice, Mode, SpecError};

/// Most sessions one listing returns.
pub const MAX_LIST: u32 = 1000;

/// The `{id}` of a path.
#[derive(Debug, Deserialize, JsonSchema)]
pub struct IdPath {
    /// Session (or run) id: a UUID, hyphenated, lower-case hex.
    #[schemars(
        regex(pattern = r"^[0-9a-f]{8}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{12}$"),
        extend("format" = "uuid")
    )]
    pub id: String,
}

impl IdPath {
    /// The parsed id.
    pub fn parse(&self) -> Result<SessionId, ApiError> {
        Ok(SessionId::parse(&self.id)?)
    }
}

/// A session as the API shows it.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
pub struct SessionView {
    /// Id.
    pub id: SessionId,
    /// Creator.
    pub owner: String,
    /// Trainee.
    pub trainee: String,
    /// Who drives.
    pub mode: Mode,
    /// Course name.
    pub course: String,
    /// Creation time, RFC 3339.
    pub created_at: String,
    /// Lifecycle state.
    pub state: SessionState,
    /// Has a running loop (WebSocket available).
    pub live: bool,
    /// Settings in force.
    pub settings: SessionSettings,
    /// Summary metrics once over.
    pub summary: Option<SummaryRecord>,
    /// The automated run it belongs to.
    pub run_id: Option<SessionId>,
    /// Recording size once finished and in the store, bytes (absent while
    /// its upload to a remote store is pending).
    pub recording_bytes: Option<u64>,
    /// The guidance mode in force (from the settings).
    pub guidance: GuidanceChoice,
    /// The training-program step it was driven as.
    pub program: Option<ProgramStep>,
}

/// `201` body of `POST /api/sessions`.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
pub struct CreatedSession {
    /// Id.
    pub id: SessionId,
    /// Where to connect the WebSocket.
    pub ws_url: String,
    /// The session.
    pub session: SessionView,
    /// What to draw: course, cones in hit-event order, the car.
    pub geometry: Geometry,
}

/// Listing filters.
#[derive(Debug, Default, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ListQuery {
    /// Only this trainee's.
    pub trainee: Option<String>,
    /// Only this mode.
    pub mode: Option<Mode>,
    /// Created at or after (RFC 3339).
    #[schemars(extend("format" = "date-time"))]
    pub since: Option<String>,
    /// Created before (RFC 3339).
    #[schemars(extend("format" = "date-time"))]
    pub until: Option<String>,
    /// Only live (true) or only not live (false).
    pub live: Option<bool>,
    /// Only on this course (its listed name).
    #[schemars(length(min = 1, max = 200))]
    pub course: Option<String>,
    /// Only with this guidance.
    pub guidance: Option<GuidanceChoice>,
    /// Only passed (true) or failed (false) runs; runs without a verdict
    /// (live, or recorded before verdicts) match neither.
    pub passed: Option<bool>,
    /// Only assisted (true) or unassisted (false) runs.
    pub assisted: Option<bool>,
    /// Only the runs of this training program (its id).
    #[schemars(
        regex(pattern = r"^[0-9a-f]{8}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{12}$"),
        extend("format" = "uuid")
    )]
    pub program: Option<String>,
    /// At most this many (default and maximum 1000; more is taken as 1000),
    /// newest first.
    #[schemars(range(max = 4_294_967_295u32))]
    pub limit: Option<u32>,
}

/// Milliseconds since the epoch, now.
pub fn now_ms() -> i64 {
    (OffsetDateTime::now_utc().unix_timestamp_nanos() / 1_000_000) as i64
}

/// RFC 3339 of a millisecond time.
pub fn rfc3339(ms: i64) -> String {
    OffsetDateTime::from_unix_timestamp_nanos(i128::from(ms) * 1_000_000)
        .ok()
        .and_then(|t| t.format(&Rfc3339).ok())
        .unwrap_or_default()
}

fn parse_time(what: &str, s: &str) -> Result<i64, ApiError> {
    OffsetDateTime::parse(s, &Rfc3339)
        .map(|t| (t.unix_timestamp_nanos() / 1_000_000) as i64)
        .map_err(|e| ApiError::BadRequest(format!("{what}: not an RFC 3339 time: {e}")))
}

/// The API view of an index row, with the live state if it has a loop.
pub fn view(row: SessionRow, live: Option<&LiveSession>) -> SessionView {
    let state = match live {
        Some(l) => l.state(),
        None => row.state,
    };
    SessionView {
        id: row.id,
        owner: row.owner,
        trainee: row.trainee,
        mode: row.mode,
        course: row.course,
        created_at: rfc3339(row.created_at_ms),
        state,
        live: live.is_some(),
        guidance: guidance_of(&row.settings),
        settings: row.settings,
        summary: row.summary,
        run_id: row.run_id,
        recording_bytes: row.recording_bytes,
        program: row.program,
    }
}

/// Run blocking index work off the async threads.
pub async fn blocking<T: Send + 'static>(
    f: impl FnOnce() -> Result<T, ApiError> + Send + 'static,
) -> Result<T, ApiError> {
    tokio::task::spawn_blocking(f)
        .await
        .map_err(ApiError::internal)?
}

/// The address of the replica running session `id` live, when that is
/// another one (and this request was not proxied here by it).
pub async fn live_elsewhere(
    state: &AppState,
    id: SessionId,
    headers: &axum::http::HeaderMap,
) -> ApiResult<Option<String>> {
    if proxy::was_proxied(headers) {
        return Ok(None);
    }
    proxy::owner_elsewhere(state, id).await
}

/// A session the caller may see, or 404.
pub async fn visible(state: &AppState, caller: &Caller, id: SessionId) -> ApiResult<SessionRow> {
    let index = state.index.clone();
    let row = blocking(move || index.get(id).map_err(ApiError::internal)).await?;
    match row {
        Some(r) if caller.may_see(&r.owner) => Ok(r),
        _ => Err(ApiError::no_session(id)),
    }
}

fn ws_url(headers: &HeaderMap, id: SessionId) -> String {
    let path = format!("/api/sessions/{id}/ws");
    let host = headers
        .get(axum::http::header::HOST)
        .and_then(|h| h.to_str().ok());
    let secure = headers
        .get("x-forwarded-proto")
        .and_then(|h| h.to_str().ok())
        .is_some_and(|p| p.eq_ignore_ascii_case("https"));
    match host {
        Some(h) => format!("{}://{h}{path}", if secure { "wss" } else { "ws" }),
        None => path,
    }
}

/// `POST /api/sessions`.
pub async fn create(
    State(state): State<AppState>,
    caller: Caller,
    headers: HeaderMap,
    ApiJson(req): ApiJson<CreateSession>,
) -> ApiResult<(StatusCode, Json<CreatedSession>)> {
    if !caller.is_instructor() && req.trainee.as_ref().is_some_and(|t| *t != caller.name) {
        return Err(ApiError::Forbidden(
            "trainees create sessions for themselves only".into(),
        ));
    }
    let per_trainee =
        (!caller.is_instructor()).then_some(state.config.quotas.live_sessions_per_trainee);
    let admission = state
        .hub
        .admit(&caller.name, per_trainee, state.config.watchdog.grace_s)?;
    state.config.quotas.check_disk(state.store.dir())?;
    let (req, program) = with_program_step(&state, &caller, req).await?;
    let parsed = req.parse(&caller.name, state.model.is_some())?;
    let session = parsed
        .spec
        .build(state.model.as_ref())
        .map_err(|e| match e {
            // The CNN's runner failing to start is the server's fault.
            SpecError::Expert(e) => ApiError::internal(e),
            other => ApiError::BadRequest(other.to_string()),
        })?;
    let id = SessionId::new();
    let row = SessionRow {
        id,
        owner: caller.name.clone(),
        trainee: parsed.trainee.clone(),
        mode: req.mode,
        course: parsed.course.clone(),
        created_at_ms: now_ms(),
        state: SessionState::Created,
        settings: SessionSettings::of(&parsed.spec, parsed.course, None),
        summary: None,
        run_id: None,
        recording_bytes: None,
        program,
    };
    let meta: MetaRecord = session.meta().started_at(wall_clock_ns());
    let (store, index, dropped, put) = (
        state.store.clone(),
        state.index.clone(),
        state.metrics.recording_dropped.clone(),
        row.clone(),
    );
    let writer = blocking(move || {
        index.put(&put).map_err(ApiError::internal)?;
        RecordingWriter::start(&store, id, &meta, dropped).map_err(ApiError::internal)
    })
    .await?;
    let geometry = Geometry::of(&parsed.spec.course, &parsed.spec.plant);
    let (live, channels) =
        LiveSession::new(id, caller.name.clone(), geometry.clone(), parsed.spec.wheel);
    let machine = LiveMachine::new(session, state.config.watchdog, std::time::Duration::ZERO);
    admission.start(
        Arc::clone(&live),
        machine,
        writer,
        channels,
        state.index.clone(),
        Arc::clone(&state.metrics),
    );
    tracing::info!(session = %id, owner = %caller.name, mode = req.mode.name(), "session created");
    let body = CreatedSession {
        id,
        ws_url: ws_url(&headers, id),
        session: view(row, Some(&live)),
        geometry,
    };
    Ok((StatusCode::CREATED, Json(body)))
}

/// A request naming a program becomes the trainee's next step of it:
/// its course, guidance and speed filled in.
async fn with_program_step(
    state: &AppState,
    caller: &Caller,
    mut req: CreateSession,
) -> ApiResult<(CreateSession, Option<ProgramStep>)> {
    let Some(program) = req.program.take() else {
        return Ok((req, None));
    };
    let program_id =
        SessionId::parse(&program).map_err(|e| ApiError::BadRequest(format!("program: {e}")))?;
    if req.mode != Mode::Trainee {
        return Err(ApiError::BadRequest(
            "program: a program step is driven in `trainee` mode".into(),
        ));
    }
    if req.course.is_some() || req.guidance.is_some() || req.speed.is_some() || req.driver.is_some()
    {
        return Err(ApiError::BadRequest(
            "program: the step sets course, guidance and speed; give none of them (nor a driver)"
                .into(),
        ));
    }
    let trainee = req.trainee.clone().unwrap_or_else(|| caller.name.clone());
    let index = state.index.clone();
    let (_, next) =
        blocking(move || programs::next_for_session(&index, program_id, &trainee)).await?;
    req.course = Some(CourseChoice::Name(next.course.clone()));
    req.guidance = Some(next.guidance.clone());
    req.speed = Some(next.speed.clone());
    Ok((
        req,
        Some(ProgramStep {
            program_id,
            step: next.step,
        }),
    ))
}

/// `GET /api/sessions`.
pub async fn list(
    State(state): State<AppState>,
    caller: Caller,
    ApiQuery(q): ApiQuery<ListQuery>,
) -> ApiResult<Json<Vec<SessionView>>> {
    if q.course
        .as_deref()
        .is_some_and(|c| c.is_empty() || c.chars().count() > 200)
    {
        return Err(ApiError::BadRequest(
            "course: a course name has 1 to 200 characters".into(),
        ));
    }
    let filter = Filter {
        owner: (!caller.is_instructor()).then(|| caller.name.clone()),
        trainee: q.trainee,
        mode: q.mode,
        since_ms: q
            .since
            .as_deref()
            .map(|s| parse_time("since", s))
            .transpose()?,
        until_ms: q
            .until
            .as_deref()
            .map(|s| parse_time("until", s))
            .transpose()?,
        limit: q.limit.unwrap_or(MAX_LIST).min(MAX_LIST),
        course: q.course,
        guidance: q.guidance,
        passed: q.passed,
        assisted: q.assisted,
        program_id: q
            .program
            .as_deref()
            .map(SessionId::parse)
            .transpose()
            .map_err(|e| ApiError::BadRequest(format!("program: {e}")))?,
    };
    let index = state.index.clone();
    let rows = blocking(move || index.list(&filter).map_err(ApiError::internal)).await?;
    let views = rows
        .into_iter()
        .map(|r| {
            let live = state.hub.get(r.id);
            view(r, live.as_deref())
        })
        .filter(|v| q.live.is_none_or(|l| l == v.live))
        .collect();
    Ok(Json(views))
}

/// `GET /api/sessions/{id}`.
pub async fn get_one(
    State(state): State<AppState>,
    caller: Caller,
    ApiPath(p): ApiPath<IdPath>,
) -> ApiResult<Json<SessionView>> {
    let id = p.parse()?;
    let row = visible(&state, &caller, id).await?;
    let live = state.hub.get(id);
    Ok(Json(view(row, live.as_deref())))
}

/// `DELETE /api/sessions/{id}` (instructors; not while live).
pub async fn delete(
    State(state): State<AppState>,
    caller: Caller,
    ApiPath(p): ApiPath<IdPath>,
) -> ApiResult<StatusCode> {
    let id = p.parse()?;
    if !caller.is_instructor() {
        return Err(ApiError::Forbidden(
            "only instructors delete sessions".into(),
        ));
    }
    visible(&state, &caller, id).await?;
    if state.hub.get(id).is_some() || proxy::owner_elsewhere(&state, id).await?.is_some() {
        return Err(ApiError::Conflict(
            "the session is live; finish it first".into(),
        ));
    }
    let (index, store) = (state.index.clone(), state.store.clone());
    blocking(move || {
        store.delete(id).map_err(ApiError::internal)?;
        index.delete(id).map_err(ApiError::internal)
    })
    .await?;
    tracing::info!(session = %id, by = %caller.name, "session deleted");
    Ok(StatusCode::NO_CONTENT)
}

/// A visible session that is not live (its recording, if any, is
/// finished), or 404 / 409.
pub async fn finished_recording(
    state: &AppState,
    caller: &Caller,
    id: SessionId,
) -> ApiResult<SessionRow> {
    let row = visible(state, caller, id).await?;
    if state.hub.get(id).is_some() || proxy::owner_elsewhere(state, id).await?.is_some() {
        return Err(ApiError::Conflict(
            "the session is live; its recording is not finished".into(),
        ));
    }
    Ok(row)
}

/// A local file of `id`'s finished recording (downloaded from a remote
/// store into its cache if need be), or 404. Blocks: call it inside
/// [`blocking`].
pub fn local_copy(store: &Store, id: SessionId) -> Result<std::path::PathBuf, ApiError> {
    store
        .local_copy(id)
        .map_err(ApiError::internal)?
        .ok_or(ApiError::NotFound {
            what: "recording",
            id: id.to_string(),
        })
}

/// A recording as JSON, for plots.
#[derive(Debug, Serialize, Deserialize, JsonSchema)]
pub struct Trace {
    /// The run's parameters.
    pub meta: Option<MetaRecord>,
    /// What to draw (from the recorded course and plant).
    pub geometry: Option<Geometry>,
    /// Every tick.
    pub ticks: Vec<TickRecord>,
    /// Every event (also inside the ticks; here with those between ticks).
    pub events: Vec<Event>,
    /// The summary.
    pub summary: Option<SummaryRecord>,
}

/// `GET /api/sessions/{id}/trace`.
pub async fn trace(
    State(state): State<AppState>,
    caller: Caller,
    ApiPath(p): ApiPath<IdPath>,
) -> ApiResult<Json<Trace>> {
    let id = p.parse()?;
    finished_recording(&state, &caller, id).await?;
    let store = state.store.clone();
    let trace = blocking(move || {
        let path = local_copy(&store, id)?;
        let bad = |e: crate::recording::reader::ReadError| ApiError::internal(e);
        let meta: Option<MetaRecord> = read_topic(&path, topics::META).map_err(bad)?.pop();
        Ok(Trace {
            geometry: meta.as_ref().map(|m| Geometry::of(&m.course, &m.plant)),
            meta,
            ticks: read_tick_records(&path).map_err(bad)?,
            events: read_topic(&path, topics::EVENT).map_err(bad)?,
            summary: read_topic(&path, topics::SUMMARY).map_err(bad)?.pop(),
        })
    })
    .await?;
    Ok(Json(trace))
}

/// `GET /api/sessions/{id}/geometry`: what to draw — live sessions from
/// their spec, finished ones from their recording's meta record.
pub async fn geometry(
    State(state): State<AppState>,
    caller: Caller,
    ApiPath(p): ApiPath<IdPath>,
    headers: axum::http::HeaderMap,
) -> ApiResult<Json<Geometry>> {
    let id = p.parse()?;
    visible(&state, &caller, id).await?;
    if let Some(live) = state.hub.get(id) {
        return Ok(Json((*live.geometry).clone()));
    }
    if let Some(owner) = live_elsewhere(&state, id, &headers).await? {
        let path = format!("/api/sessions/{id}/geometry");
        return proxy::get_from_owner(&state, &owner, &path, &headers)
            .await
            .map(Json);
    }
    let store = state.store.clone();
    let meta: Option<MetaRecord> = blocking(move || {
        let path = local_copy(&store, id)?;
        Ok(read_topic(&path, topics::META)
            .map_err(ApiError::internal)?
            .pop())
    })
    .await?;
    let meta = meta.ok_or(ApiError::NotFound {
        what: "meta record of recording",
        id: id.to_string(),
    })?;
    Ok(Json(Geometry::of(&meta.course, &meta.plant)))
}
