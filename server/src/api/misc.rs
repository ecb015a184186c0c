//! Small routes: health, metrics, the caller, built-in courses and the
//! web app (static files with an SPA fallback to `index.html`; unknown
//! `/api/…` paths stay JSON 404s). The recording download is `download`.

use axum::Json;
use axum::extract::{Request, State};
use axum::http::header;
use axum::response::{IntoResponse, Response};
use schemars::JsonSchema;
use serde::Serialize;
use tower::ServiceExt;
use tower_http::services::{ServeDir, ServeFile};

use super::AppState;
use super::auth::Caller;
use super::error::{ApiError, ApiResult, inferred_as, single_content_response};
use crate::sim::course::{BUILTIN_COURSES, Course};
use aide::OperationOutput;
use aide::generate::GenContext;
use aide::openapi::{MediaType, Operation, Response as ApiResponse};

/// `GET /healthz`: `ok` when the session index answers a query and the
/// recording store is there (its data dir; with S3, the service answers a
/// GET of a key never written with "no such key", and has the bucket);
/// 503 `unavailable` naming which does not.
pub async fn healthz(State(state): State<AppState>) -> ApiResult<&'static str> {
    let (index, store) = (state.index.clone(), state.store.clone());
    super::sessions::blocking(move || {
        index.version().map_err(|e| ApiError::Unavailable {
            what: "session index",
            source: e.into(),
        })?;
        store.check().map_err(|e| ApiError::Unavailable {
            what: "recording store",
            source: e.into(),
        })
    })
    .await?;
    Ok("ok")
}

/// The content type of `/metrics`.
pub const OPENMETRICS: &str = "application/openmetrics-text; version=1.0.0; charset=utf-8";

/// The metrics in the OpenMetrics text format.
#[derive(Debug)]
pub struct MetricsText(pub String);

impl IntoResponse for MetricsText {
    fn into_response(self) -> Response {
        ([(header::CONTENT_TYPE, OPENMETRICS)], self.0).into_response()
    }
}

impl OperationOutput for MetricsText {
    type Inner = String;

    fn operation_response(_: &mut GenContext, _: &mut Operation) -> Option<ApiResponse> {
        Some(single_content_response(
            "the server's counters and histograms, OpenMetrics text format",
            OPENMETRICS,
            MediaType::default(),
        ))
    }

    fn inferred_responses(
        ctx: &mut GenContext,
        op: &mut Operation,
    ) -> Vec<(Option<aide::openapi::StatusCode>, ApiResponse)> {
        inferred_as::<Self>(ctx, op, Some(aide::openapi::StatusCode::Code(200)))
    }
}

/// `GET /metrics`.
pub async fn metrics(State(state): State<AppState>) -> MetricsText {
    MetricsText(state.metrics.encode())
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
