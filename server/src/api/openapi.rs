//! The routes, declared once with aide so the OpenAPI document is
//! generated from the handlers' own extractor and response types (and the
//! schemars schemas of the message types); the tower-http layers; the
//! `GET /api/openapi.json` route and [`document`] for `drivecoach openapi`.

use std::sync::Arc;

use aide::axum::ApiRouter;
use aide::axum::routing::{delete_with, get_with, post_with};
use aide::openapi::{Info, OpenApi, Tag};
use aide::transform::TransformOpenApi;
use axum::Router;
use axum::extract::Request;
use axum::http::header;
use axum::response::IntoResponse;
use tower_http::compression::CompressionLayer;
use tower_http::limit::RequestBodyLimitLayer;
use tower_http::timeout::TimeoutLayer;
use tower_http::trace::TraceLayer;

use super::error::{ApiError, ErrorBody};
use super::extract::json_errors;
use super::programs::ProgramView;
use super::protocol::{ClientMsg, ServerMsg};
use super::runs::{RunStarted, RunView};
use super::sessions::{CreatedSession, SessionView, Trace};
use super::{
    AppState, MAX_BODY_BYTES, REQUEST_TIMEOUT, download, misc, programs, review, runs, sessions, ws,
};
use crate::session::messages::Geometry;
use axum::Json;

fn routes() -> ApiRouter<AppState> {
    ApiRouter::new()
        .api_route(
            "/healthz",
            get_with(misc::healthz, |o| o.summary("Health: `ok` when the session index and the recording store answer, else 503 `unavailable`").tag("server")),
        )
        .api_route(
            "/metrics",
            get_with(misc::metrics, |o| {
                o.summary("Prometheus metrics (text format)").tag("server")
            }),
        )
        .api_route(
            "/api/me",
            get_with(misc::me, |o| o.summary("The caller's name and role").tag("auth")),
        )
        .api_route(
            "/api/courses",
            get_with(misc::courses, |o| o.summary("Built-in courses").tag("courses")),
        )
        .api_route(
            "/api/sessions",
            post_with(sessions::create, |o| {
                o.summary("Create a live session")
                    .description("Trainees create sessions for themselves; the loop waits for `start` over the WebSocket.")
                    .response::<201, Json<CreatedSession>>()
                    .tag("sessions")
            })
            .get_with(sessions::list, |o| {
                o.summary("List sessions (trainees: their own)")
                    .response::<200, Json<Vec<SessionView>>>()
                    .tag("sessions")
            }),
        )
        .api_route(
            "/api/sessions/{id}",
            get_with(sessions::get_one, |o| {
                o.summary("A session: settings, state, summary").tag("sessions")
            })
            .merge(delete_with(sessions::delete, |o| {
                o.summary("Delete a finished session and its recording (instructors)")
                    .response::<204, ()>()
                    .tag("sessions")
            })),
        )
        .api_route(
            "/api/sessions/{id}/recording",
            get_with(download::recording, |o| {
                o.summary("Download the finished recording (MCAP)")
                    .description("Streamed from the recording store. One byte range (`Range: bytes=a-b`, `bytes=a-`, `bytes=-n`) is 206 with `Content-Range`; a range starting past the end is 416 `range_not_satisfiable` with `Content-Range: bytes */size`; a malformed or multi-range header gets the whole file (200).")
                    .tag("sessions")
            }),
        )
        .api_route(
            "/api/sessions/{id}/trace",
            get_with(sessions::trace, |o| {
                o.summary("The finished recording as JSON, for plots")
                    .response::<200, Json<Trace>>()
                    .tag("sessions")
            }),
        )
        .api_route(
            "/api/sessions/{id}/geometry",
            get_with(sessions::geometry, |o| {
                o.summary("What to draw: the course, its cones in hit-event order, the car")
                    .response::<200, Json<Geometry>>()
                    .tag("sessions")
            }),
        )
        .api_route(
            "/api/sessions/{id}/expert-path",
            get_with(review::expert_path, |o| {
                o.summary("The path expert d1 drives on the session's course at its speed, for the review")
                    .tag("sessions")
            }),
        )
        .api_route(
            "/api/sessions/{id}/ws",
            get_with(ws::upgrade, |o| {
                o.summary("WebSocket of a live session (driver or viewer)")
                    .description(ws::WS_DOC)
                    .response_with::<426, ApiError, _>(|r| {
                        r.description("not a WebSocket upgrade request (`upgrade_required`)")
                    })
                    .tag("sessions")
            }),
        )
        .api_route(
            "/api/sessions/{id}/ws-ticket",
            post_with(ws::ticket, |o| {
                o.summary("A single-use ticket to open the session's WebSocket with")
                    .description(
                        "Valid for 30 s and one connection: `GET /api/sessions/{id}/ws?ticket=…`. \
                         Keeps long-lived tokens out of URLs and logs.",
                    )
                    .tag("sessions")
            }),
        )
        .api_route(
            "/api/progress",
            get_with(programs::curves, |o| {
                o.summary("A trainee's learning curves, per course, guidance and speed band")
                    .tag("assessment")
            }),
        )
        .api_route(
            "/api/programs",
            post_with(programs::create, |o| {
                o.summary("Define a training program (instructors)")
                    .response::<201, Json<ProgramView>>()
                    .tag("programs")
            })
            .get_with(programs::list, |o| {
                o.summary("Programs (trainees: those they are enrolled in)")
                    .tag("programs")
            }),
        )
        .api_route(
            "/api/programs/schema",
            get_with(programs::schema, |o| {
                o.summary("JSON Schema of a program document").tag("programs")
            }),
        )
        .api_route(
            "/api/programs/next",
            get_with(programs::next, |o| {
                o.summary("A trainee's next step in each program it is enrolled in")
                    .tag("programs")
            }),
        )
        .api_route(
            "/api/programs/{id}",
            get_with(programs::get_one, |o| o.summary("A program").tag("programs")).merge(
                delete_with(programs::delete, |o| {
                    o.summary("Delete a program and its enrolments (instructors; sessions stay)")
                        .response::<204, ()>()
                        .tag("programs")
                }),
            ),
        )
        .api_route(
            "/api/programs/{id}/enrolments",
            post_with(programs::enrol, |o| {
                o.summary("Enrol a trainee (instructors); 201 new, 200 already enrolled")
                    .response::<201, Json<ProgramView>>()
                    .tag("programs")
            }),
        )
        .api_route(
            "/api/programs/{id}/enrolments/{trainee}",
            delete_with(programs::unenrol, |o| {
                o.summary("Remove an enrolment (instructors)")
                    .response::<204, ()>()
                    .tag("programs")
            }),
        )
        .api_route(
            "/api/programs/{id}/progress",
            get_with(programs::progress, |o| {
                o.summary("Each trainee's steps and baseline / post-test / retention, and the group's with 95 % intervals")
                    .tag("programs")
            }),
        )
        .api_route(
            "/api/runs",
            post_with(runs::create, |o| {
                o.summary("Start automated trials (asynchronous)")
                    .response::<202, Json<RunStarted>>()
                    .tag("runs")
            })
            .get_with(runs::list, |o| {
                o.summary("Runs (trainees: their own)")
                    .response::<200, Json<Vec<RunView>>>()
                    .tag("runs")
            }),
        )
        .api_route(
            "/api/runs/{id}",
            get_with(runs::get_one, |o| {
                o.summary("A run's status and per-trial metrics").tag("runs")
            }),
        )
}

fn describe(api: TransformOpenApi<'_>) -> TransformOpenApi<'_> {
    // The WebSocket messages are not request or response bodies; put their
    // schemas into the components so clients can generate types for them.
    aide::generate::in_context(|ctx| {
        ctx.schema.subschema_for::<ClientMsg>();
        ctx.schema.subschema_for::<ServerMsg>();
        ctx.schema.subschema_for::<ErrorBody>();
    });
    api.title("drivecoach")
        .version(env!("CARGO_PKG_VERSION"))
        .description(concat!(
            "Haptic driving trainer server: live sessions over WebSocket, recordings (MCAP), ",
            "automated runs. Auth: `Authorization: Bearer <token>`; the WebSocket route also takes a ",
            "single-use `?ticket=` (from `POST /api/sessions/{id}/ws-ticket`) or `?token=`; ",
            "every error is `{ error: { code, message } }`. See docs/protocol.md."
        ))
        .tag(Tag {
            name: "sessions".into(),
            description: Some("Live sessions, their recordings and WebSockets".into()),
            ..Default::default()
        })
}

fn generate(router: ApiRouter<AppState>) -> (Router<AppState>, OpenApi) {
    let mut api = OpenApi {
        info: Info::default(),
        ..OpenApi::default()
    };
    let router = router.finish_api_with(&mut api, describe);
    (router, api)
}

/// The OpenAPI document.
pub fn document() -> OpenApi {
    generate(routes()).1
}

/// The OpenAPI document as pretty JSON.
pub fn document_json() -> String {
    serde_json::to_string_pretty(&document()).unwrap_or_default()
}

/// The whole router: routes, OpenAPI route, fallback, layers, state.
pub fn router(state: AppState) -> Router {
    let (router, api) = generate(routes());
    let doc: Arc<str> = serde_json::to_string(&api).unwrap_or_default().into();
    let openapi = move || {
        let doc = Arc::clone(&doc);
        async move {
            (
                [(header::CONTENT_TYPE, "application/json")],
                doc.to_string(),
            )
                .into_response()
        }
    };
    router
        .route("/api/openapi.json", axum::routing::get(openapi))
        .fallback(misc::fallback)
        .layer(TimeoutLayer::with_status_code(
            axum::http::StatusCode::REQUEST_TIMEOUT,
            REQUEST_TIMEOUT,
        ))
        .layer(RequestBodyLimitLayer::new(MAX_BODY_BYTES))
        // Outside the layers that answer on their own, so it sees their errors.
        .layer(axum::middleware::from_fn(json_errors))
        .layer(CompressionLayer::new())
        .layer(TraceLayer::new_for_http().make_span_with(|req: &Request| {
            // The path only: a WebSocket URL's query holds a token.
            tracing::info_span!("http", method = %req.method(), path = %req.uri().path())
        }))
        .with_state(state)
}
