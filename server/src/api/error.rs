//! The one error type of the HTTP API. Every variant has a stable,
//! machine-readable code and an HTTP status; the body is always
//! `{ "error": { "code", "message" } }`. Handlers return it; it is logged
//! once, here, when it is a server fault (5xx).

use aide::OperationOutput;
use aide::generate::GenContext;
use aide::openapi::{MediaType, Operation, Response as ApiResponse, SchemaObject};
use axum::Json;
use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};
use schemars::JsonSchema;
use serde::Serialize;

/// An API error.
#[derive(Debug, thiserror::Error)]
pub enum ApiError {
    /// The request is malformed or a value is out of range.
    #[error("{0}")]
    BadRequest(String),
    /// An id is not in the id format (never looked up, never a path).
    #[error("`{0}` is not a valid id")]
    InvalidId(String),
    /// No (valid) token.
    #[error("missing or unknown token")]
    Unauthorized,
    /// The caller's role may not do this.
    #[error("{0}")]
    Forbidden(String),
    /// The WebSocket's Origin is not allowed.
    #[error("origin `{0}` may not open WebSockets here")]
    BadOrigin(String),
    /// No such resource (or not visible to the caller).
    #[error("no {what} `{id}`")]
    NotFound {
        /// "session", "run", "recording".
        what: &'static str,
        /// The id asked for.
        id: String,
    },
    /// No such route.
    #[error("no route {0}")]
    NoRoute(String),
    /// The resource's state does not allow this.
    #[error("{0}")]
    Conflict(String),
    /// An inline course the synthetic experts cannot drive cleanly (who,
    /// where, at what speed, in words).
    #[error("{0}")]
    NotDrivable(String),
    /// Too many live sessions.
    #[error("the server runs its maximum of {0} live sessions")]
    TooManySessions(usize),
    /// A per-caller quota is used up; retry after the given seconds.
    #[error("{message}")]
    QuotaExceeded {
        /// What was exceeded and its limit, in words.
        message: String,
        /// When trying again can succeed, seconds (`Retry-After`).
        retry_after_s: u64,
    },
    /// The recording store is nearly full.
    #[error(
        "the recording store has {free_mib} MiB free, below its floor of {floor_mib} MiB: delete old sessions or add space"
    )]
    StoreFull {
        /// Free space, MiB.
        free_mib: u64,
        /// The configured floor, MiB.
        floor_mib: u64,
    },
    /// A `Range` that starts past the end of what was asked for.
    #[error("the range asked for is outside the {size} bytes there are")]
    RangeNotSatisfiable {
        /// The representation's size, bytes (`Content-Range: bytes */size`).
        size: u64,
    },
    /// The route exists but not with this method.
    #[error("{method} is not allowed on {path}")]
    MethodNotAllowed {
        /// The method used.
        method: String,
        /// The path.
        path: String,
    },
    /// The body is larger than the limit.
    #[error("request body larger than {0} bytes")]
    PayloadTooLarge(usize),
    /// The server is shutting down.
    #[error("the server is shutting down")]
    ShuttingDown,
    /// A WebSocket route called without a valid upgrade.
    #[error("this route is a WebSocket: {0}")]
    UpgradeRequired(String),
    /// The request took longer than the server allows.
    #[error("the request took too long")]
    Timeout,
    /// A service the server depends on (the session index's database,
    /// the recording store's S3) does not answer; the source is logged,
    /// the client told which.
    #[error("the {what} does not answer; try again shortly")]
    Unavailable {
        /// "session index", "recording store".
        what: &'static str,
        /// Why, for the log.
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    /// A fault inside the server. The source is logged once, when the
    /// response is made; the client gets a generic message only.
    #[error("internal error")]
    Internal(#[source] Box<dyn std::error::Error + Send + Sync>),
}

impl From<std::convert::Infallible> for ApiError {
    fn from(never: std::convert::Infallible) -> Self {
        match never {}
    }
}

impl From<crate::recording::store::InvalidId> for ApiError {
    fn from(e: crate::recording::store::InvalidId) -> Self {
        ApiError::InvalidId(e.0)
    }
}

/// An error and its sources, `: `-separated, for the log.
fn chain(e: &(dyn std::error::Error + 'static)) -> String {
    let mut words = e.to_string();
    let mut next = e.source();
    while let Some(s) = next {
        words.push_str(": ");
        words.push_str(&s.to_string());
        next = s.source();
    }
    words
}

impl ApiError {
    /// The stable code.
    pub fn code(&self) -> &'static str {
        match self {
            ApiError::BadRequest(_) => "bad_request",
            ApiError::InvalidId(_) => "invalid_id",
            ApiError::Unauthorized => "unauthorized",
            ApiError::Forbidden(_) => "forbidden",
            ApiError::BadOrigin(_) => "bad_origin",
            ApiError::NotFound { .. } | ApiError::NoRoute(_) => "not_found",
            ApiError::Conflict(_) => "conflict",
            ApiError::NotDrivable(_) => "course_not_drivable",
            ApiError::TooManySessions(_) => "too_many_sessions",
            ApiError::QuotaExceeded { .. } => "quota_exceeded",
            ApiError::StoreFull { .. } => "store_full",
            ApiError::RangeNotSatisfiable { .. } => "range_not_satisfiable",
            ApiError::MethodNotAllowed { .. } => "method_not_allowed",
            ApiError::PayloadTooLarge(_) => "payload_too_large",
            ApiError::ShuttingDown => "shutting_down",
            ApiError::Timeout => "timeout",
            ApiError::UpgradeRequired(_) => "upgrade_required",
            ApiError::Unavailable { .. } => "unavailable",
            ApiError::Internal(_) => "internal",
        }
    }

    /// The HTTP status.
    pub fn status(&self) -> StatusCode {
        match self {
            ApiError::BadRequest(_) | ApiError::InvalidId(_) => StatusCode::BAD_REQUEST,
            ApiError::Unauthorized => StatusCode::UNAUTHORIZED,
            ApiError::Forbidden(_) | ApiError::BadOrigin(_) => StatusCode::FORBIDDEN,
            ApiError::NotFound { .. } | ApiError::NoRoute(_) => StatusCode::NOT_FOUND,
            ApiError::Conflict(_) | ApiError::TooManySessions(_) => StatusCode::CONFLICT,
            ApiError::PayloadTooLarge(_) => StatusCode::PAYLOAD_TOO_LARGE,
            ApiError::NotDrivable(_) => StatusCode::UNPROCESSABLE_ENTITY,
            ApiError::QuotaExceeded { .. } => StatusCode::TOO_MANY_REQUESTS,
            ApiError::StoreFull { .. } => StatusCode::INSUFFICIENT_STORAGE,
            ApiError::RangeNotSatisfiable { .. } => StatusCode::RANGE_NOT_SATISFIABLE,
            ApiError::MethodNotAllowed { .. } => StatusCode::METHOD_NOT_ALLOWED,
            ApiError::ShuttingDown | ApiError::Unavailable { .. } => {
                StatusCode::SERVICE_UNAVAILABLE
            }
            ApiError::Timeout => StatusCode::REQUEST_TIMEOUT,
            ApiError::UpgradeRequired(_) => StatusCode::UPGRADE_REQUIRED,
            ApiError::Internal(_) => StatusCode::INTERNAL_SERVER_ERROR,
        }
    }

    /// A `NotFound` for a session.
    pub fn no_session(id: impl ToString) -> Self {
        ApiError::NotFound {
            what: "session",
            id: id.to_string(),
        }
    }

    /// An internal error, keeping its source for the log; an index whose
    /// database does not answer, or a recording store whose service does
    /// not, is [`ApiError::Unavailable`] instead.
    pub fn internal(e: impl Into<Box<dyn std::error::Error + Send + Sync>>) -> Self {
        let e = e.into();
        let index_down = e
            .downcast_ref::<crate::api::index::IndexError>()
            .is_some_and(crate::api::index::IndexError::is_unavailable);
        let store_down = e
            .downcast_ref::<crate::recording::store::StoreError>()
            .is_some_and(crate::recording::store::StoreError::is_unavailable);
        if index_down {
            ApiError::Unavailable {
                what: "session index",
                source: e,
            }
        } else if store_down {
            ApiError::Unavailable {
                what: "recording store",
                source: e,
            }
        } else {
            ApiError::Internal(e)
        }
    }
}

/// The error body.
#[derive(Debug, Serialize, JsonSchema)]
pub struct ErrorBody {
    /// The error.
    pub error: ErrorDetail,
}

/// Code and words.
#[derive(Debug, Serialize, JsonSchema)]
pub struct ErrorDetail {
    /// Stable machine-readable code (`not_found`, `bad_request`, …).
    pub code: String,
    /// Human-readable explanation.
    pub message: String,
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        let status = self.status();
        match &self {
            ApiError::Internal(source) => {
                tracing::error!(
                    code = self.code(),
                    "internal error: {}",
                    chain(source.as_ref())
                );
            }
            ApiError::Unavailable { source, .. } => {
                tracing::error!(code = self.code(), "{self}: {}", chain(source.as_ref()));
            }
            ApiError::ShuttingDown => {}
            e if status.is_server_error() => tracing::error!(code = e.code(), "{e}"),
            _ => {}
        }
        let body = ErrorBody {
            error: ErrorDetail {
                code: self.code().to_owned(),
                message: self.to_string(),
            },
        };
        let mut res = (status, Json(body)).into_response();
        if let ApiError::QuotaExceeded { retry_after_s, .. } = &self {
            res.headers_mut().insert(
                axum::http::header::RETRY_AFTER,
                axum::http::HeaderValue::from(*retry_after_s),
            );
        }
        if let ApiError::RangeNotSatisfiable { size } = &self
            && let Ok(v) = axum::http::HeaderValue::from_str(&format!("bytes */{size}"))
        {
            res.headers_mut()
                .insert(axum::http::header::CONTENT_RANGE, v);
        }
        res
    }
}

impl OperationOutput for ApiError {
    type Inner = ErrorBody;

    fn operation_response(ctx: &mut GenContext, _op: &mut Operation) -> Option<ApiResponse> {
        let schema = ctx.schema.subschema_for::<ErrorBody>();
        Some(single_content_response(
            "an error: `{ error: { code, message } }` with a stable code",
            "application/json",
            MediaType {
                schema: Some(SchemaObject {
                    json_schema: schema,
                    external_docs: None,
                    example: None,
                }),
                ..Default::default()
            },
        ))
    }

    fn inferred_responses(
        ctx: &mut GenContext,
        op: &mut Operation,
    ) -> Vec<(Option<aide::openapi::StatusCode>, ApiResponse)> {
        inferred_as::<Self>(ctx, op, None)
    }
}

/// An OpenAPI response with one content type.
pub(super) fn single_content_response(
    description: &str,
    content_type: &str,
    media: MediaType,
) -> ApiResponse {
    ApiResponse {
        description: description.to_owned(),
        content: [(content_type.to_owned(), media)].into_iter().collect(),
        ..Default::default()
    }
}

/// `T`'s documented response, under `status` (`None`: the default response).
pub(super) fn inferred_as<T: OperationOutput>(
    ctx: &mut GenContext,
    op: &mut Operation,
    status: Option<aide::openapi::StatusCode>,
) -> Vec<(Option<aide::openapi::StatusCode>, ApiResponse)> {
    T::operation_response(ctx, op)
        .map(|r| vec![(status, r)])
        .unwrap_or_default()
}

/// Result of a handler.
pub type ApiResult<T> = Result<T, ApiError>;
