//! Small routes: health, metrics, the caller, built-in courses, the
//! recording download and the web app (static files with an SPA fallback
//! to `index.html`; unknown `/api/…` paths stay JSON 404s).

use axum::Json;
use axum::extract::{Path, Request, State};
use axum::http::{HeaderValue, header};
use axum::response::{IntoResponse, Response};
use schemars::JsonSchema;
use serde::Serialize;
use tower::ServiceExt;
use tower_http::services::{ServeDir, ServeFile};

use super::AppState;
use super::auth::Caller;
use super::error::{ApiError, ApiResult};
use super::extract::McapFile;
use super::sessions::{IdPath, recording_path};
use crate::sim::course::{BUILTIN_COURSES, Course};

/// `GET /healthz`.
pub async fn healthz() -> &'static str {
    "ok"
}

/// `GET /metrics`.
pub async fn metrics(State(state): State<AppState>) -> Response {
    (
        [(
            header::CONTENT_TYPE,
            "application/openmetrics-text; version=1.0.0; charset=utf-8",
        )],
        state.metrics.encode(),
    )
        .into_response()
}

/// `GET /api/me`.
pub async fn me(caller: Caller) -> Json<Caller> {
    Json(caller)
}

/// A built-in course.
#[derive(Debug, Serialize, JsonSchema)]
pub struct NamedCourse {
    /// Name to use in requests.
    pub name: String,
    /// The course.
    pub course: Course,
}

/// `GET /api/courses`.
pub async fn courses(_caller: Caller) -> ApiResult<Json<Vec<NamedCourse>>> {
    BUILTIN_COURSES
        .iter()
        .map(|(name, json)| {
            Course::from_json_str(json)
                .map(|course| NamedCourse {
                    name: (*name).to_owned(),
                    course,
                })
                .map_err(ApiError::internal)
        })
        .collect::<Result<Vec<_>, _>>()
        .map(Json)
}

/// `GET /api/sessions/{id}/recording`: the finished MCAP file, streamed.
pub async fn recording(
    State(state): State<AppState>,
    caller: Caller,
    Path(p): Path<IdPath>,
    request: Request,
) -> ApiResult<McapFile> {
    let id = p.parse()?;
    let path = recording_path(&state, &caller, id).await?;
    let mut res = ServeFile::new(path)
        .oneshot(request)
        .await
        .map_err(ApiError::internal)?
        .into_response();
    let headers = res.headers_mut();
    headers.insert(
        header::CONTENT_TYPE,
        HeaderValue::from_static("application/octet-stream"),
    );
    if let Ok(v) = HeaderValue::from_str(&format!("attachment; filename=\"{id}.mcap\"")) {
        headers.insert(header::CONTENT_DISPOSITION, v);
    }
    Ok(McapFile(res))
}

/// Anything no route matched.
pub async fn fallback(State(state): State<AppState>, request: Request) -> Response {
    let path = request.uri().path().to_owned();
    let api = path == "/api" || path.starts_with("/api/");
    match &state.web_dir {
        Some(dir) if !api => {
            let spa = ServeDir::new(dir).fallback(ServeFile::new(dir.join("index.html")));
            match spa.oneshot(request).await {
                Ok(res) => res.into_response(),
                Err(e) => ApiError::internal(e).into_response(),
            }
        }
        _ => ApiError::NoRoute(path.chars().take(200).collect()).into_response(),
    }
}
