//! What a review draws besides the recording: the path an expert drives on
//! the session's course at the session's speed (`GET
//! /api/sessions/{id}/expert-path`), computed on request by running the
//! synthetic expert d1 headless — a demonstration of the same spec, on the
//! one batch executor — so the trainee's line can be compared with an
//! expert's.

use axum::Json;
use axum::extract::State;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::AppState;
use super::auth::Caller;
use super::error::{ApiError, ApiResult};
use super::extract::ApiPath;
use super::proxy;
use super::sessions::{IdPath, blocking, live_elsewhere, local_copy, visible};
use crate::recording::reader::read_topic;
use crate::session::batch::{Executor, Job, Next, StopRule};
use crate::session::messages::{MetaRecord, topics};
use crate::session::spec::{DriverChoice, ExpertChoice, Mode, SessionSpec, SpecError, SpeedSpec};
use crate::sim::plant::PlantParams;

/// The speed an expert drives a pedal session at when the session has no
/// summary yet, km/h.
pub const DEFAULT_PEDAL_KMH: f64 = 40.0;

/// A point of a path.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct PathPoint {
    /// x, m.
    pub x_m: f64,
    /// y, m.
    pub y_m: f64,
    /// Heading, rad.
    pub heading_rad: f64,
}

/// `GET /api/sessions/{id}/expert-path`.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
pub struct ExpertPath {
    /// Who drove it (`d1`).
    pub expert: String,
    /// At what speed: the session's (a pedal session: constant at its mean
    /// speed, or 40 km/h before it has one).
    pub speed: SpeedSpec,
    /// The path of its centre of gravity, one point per 30 Hz tick.
    pub points: Vec<PathPoint>,
}

/// `GET /api/sessions/{id}/expert-path`.
pub async fn expert_path(
    State(state): State<AppState>,
    caller: Caller,
    ApiPath(p): ApiPath<IdPath>,
    headers: axum::http::HeaderMap,
) -> ApiResult<Json<ExpertPath>> {
    let id = p.parse()?;
    let row = visible(&state, &caller, id).await?;
    let live = state.hub.get(id).map(|l| l.geometry.course.clone());
    if live.is_none()
        && let Some(owner) = live_elsewhere(&state, id, &headers).await?
    {
        let path = format!("/api/sessions/{id}/expert-path");
        return proxy::get_from_owner(&state, &owner, &path, &headers)
            .await
            .map(Json);
    }
    let store = state.store.clone();
    let path = blocking(move || {
        let (course, plant) = match live {
            Some(course) => (course, PlantParams::default()),
            None => {
                let path = local_copy(&store, id)?;
                let meta: MetaRecord = read_topic(&path, topics::META)
                    .map_err(ApiError::internal)?
                    .pop()
                    .ok_or(ApiError::NotFound {
                        what: "meta record of recording",
                        id: id.to_string(),
                    })?;
                (meta.course, meta.plant)
            }
        };
        let speed = match &row.settings.speed {
            SpeedSpec::Pedals { .. } => SpeedSpec::Constant {
                kmh: row
                    .summary
                    .as_ref()
                    .and_then(|s| s.metrics.get("mean_speed_kmh").copied())
                    .filter(|k| *k > 1.0)
                    .unwrap_or(DEFAULT_PEDAL_KMH),
            },
            other => other.clone(),
        };
        let mut spec = SessionSpec::new(Mode::Demo, course, ExpertChoice::D1, row.settings.seed);
        spec.driver = Some(DriverChoice::D1.into());
        spec.speed = speed.clone();
        spec.plant = plant;
        let session = spec
            .build(None)
            .map_err(|e: SpecError| ApiError::BadRequest(format!("expert path: {e}")))?;
        let job = std::sync::Mutex::new(Some(Job {
            session,
            stop: StopRule::TRIAL,
            sink: (),
        }));
        let open = |_| {
            job.lock()
                .ok()
                .and_then(|mut j| j.take())
                .ok_or_else(|| ApiError::internal("expert path: the job ran twice"))
        };
        let close = |_, ran: crate::session::batch::Ran<()>| {
            let points = ran
                .ticks
                .iter()
                .map(|t| PathPoint {
                    x_m: t.car.x_m,
                    y_m: t.car.y_m,
                    heading_rad: t.car.heading_rad,
                })
                .collect();
            Ok(Next::Done(points))
        };
        let mut out: Vec<Vec<PathPoint>> = Executor::sequential().run(1, &open, &close)?;
        Ok(ExpertPath {
            expert: "d1".to_owned(),
            speed,
            points: out.pop().unwrap_or_default(),
        })
    })
    .await?;
    Ok(Json(path))
}
