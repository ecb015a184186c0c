//! Extractors and responses with the API's own error body: JSON bodies,
//! queries and paths whose rejections become [`ApiError`]s, the recording
//! download, and the fallback layer that rewrites any other error response
//! (tower-http's 413/408, axum's 405) into the JSON error format.

use aide::OperationInput;
use aide::OperationOutput;
use aide::generate::GenContext;
use aide::openapi::{MediaType, Operation, Response as ApiResponse};
use axum::extract::{FromRequest, FromRequestParts, Request};
use axum::http::request::Parts;
use axum::http::{StatusCode, header};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use schemars::JsonSchema;
use serde::de::DeserializeOwned;

use super::MAX_BODY_BYTES;
use super::error::{ApiError, inferred_as, single_content_response};

/// A JSON body; malformed or oversized bodies are `ApiError`s.
#[derive(Debug, Clone)]
pub struct ApiJson<T>(pub T);

impl<S: Send + Sync, T: DeserializeOwned> FromRequest<S> for ApiJson<T> {
    type Rejection = ApiError;

    async fn from_request(req: Request, state: &S) -> Result<Self, ApiError> {
        match axum::Json::<T>::from_request(req, state).await {
            Ok(axum::Json(v)) => Ok(Self(v)),
            Err(rej) if rej.status() == StatusCode::PAYLOAD_TOO_LARGE => {
                Err(ApiError::PayloadTooLarge(MAX_BODY_BYTES))
            }
            Err(rej) => Err(ApiError::BadRequest(rej.body_text())),
        }
    }
}

impl<T: JsonSchema> OperationInput for ApiJson<T> {
    fn operation_input(ctx: &mut GenContext, operation: &mut Operation) {
        axum::Json::<T>::operation_input(ctx, operation);
    }
}

/// An MCAP file being streamed.
#[derive(Debug)]
pub struct McapFile(pub Response);

impl IntoResponse for McapFile {
    fn into_response(self) -> Response {
        self.0
    }
}

impl OperationOutput for McapFile {
    type Inner = Vec<u8>;

    fn operation_response(_: &mut GenContext, _: &mut Operation) -> Option<ApiResponse> {
        Some(single_content_response(
            "the MCAP recording (JSON messages with JSON Schema, zstd chunks)",
            "application/octet-stream",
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

/// The fallback layer: every error response that is not already the JSON
/// error body (tower-http's 413 and 408, axum's bare 405 and rejections of
/// extractors that are not ours) is rewritten into it, keeping the status
/// and headers (`Allow` of a 405, say). Handlers never need their own fix.
pub async fn json_errors(req: Request, next: Next) -> Response {
    // Kept for the error's words; formatted only when there is an error.
    let (method, uri) = (req.method().clone(), req.uri().clone());
    let res = next.run(req).await;
    let status = res.status();
    let is_json = res
        .headers()
        .get(header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .is_some_and(|v| v.starts_with("application/json"));
    if is_json || !(status.is_client_error() || status.is_server_error()) {
        return res;
    }
    let (parts, body) = res.into_parts();
    let path: String = uri.path().chars().take(200).collect();
    let error = match status {
        StatusCode::PAYLOAD_TOO_LARGE => ApiError::PayloadTooLarge(MAX_BODY_BYTES),
        StatusCode::REQUEST_TIMEOUT => ApiError::Timeout,
        StatusCode::METHOD_NOT_ALLOWED => ApiError::MethodNotAllowed {
            method: method.to_string(),
            path,
        },
        StatusCode::NOT_FOUND => ApiError::NoRoute(path),
        s if s.is_client_error() => {
            // A rejection's text names what was wrong; keep it (bounded).
            let text = axum::body::to_bytes(body, 4096).await.unwrap_or_default();
            let text = String::from_utf8_lossy(&text).trim().to_owned();
            ApiError::BadRequest(if text.is_empty() {
                format!("{s}")
            } else {
                text
            })
        }
        s => ApiError::internal(format!("a layer answered {s} without a body")),
    };
    let mut fixed = error.into_response();
    *fixed.status_mut() = status;
    for (name, value) in &parts.headers {
        if name != header::CONTENT_TYPE && name != header::CONTENT_LENGTH {
            fixed.headers_mut().insert(name.clone(), value.clone());
        }
    }
    fixed
}

/// A query string; a malformed one is a `400 bad_request` naming the field.
#[derive(Debug, Clone)]
pub struct ApiQuery<T>(pub T);

impl<S: Send + Sync, T: DeserializeOwned> FromRequestParts<S> for ApiQuery<T> {
    type Rejection = ApiError;

    async fn from_request_parts(parts: &mut Parts, state: &S) -> Result<Self, ApiError> {
        axum::extract::Query::<T>::from_request_parts(parts, state)
            .await
            .map(|q| Self(q.0))
            .map_err(|rej| ApiError::BadRequest(rej.body_text()))
    }
}

impl<T: JsonSchema> OperationInput for ApiQuery<T> {
    fn operation_input(ctx: &mut GenContext, operation: &mut Operation) {
        axum::extract::Query::<T>::operation_input(ctx, operation);
    }
}

/// Path parameters; a malformed one is a `400 bad_request`.
#[derive(Debug, Clone)]
pub struct ApiPath<T>(pub T);

impl<S: Send + Sync, T: DeserializeOwned + Send> FromRequestParts<S> for ApiPath<T> {
    type Rejection = ApiError;

    async fn from_request_parts(parts: &mut Parts, state: &S) -> Result<Self, ApiError> {
        axum::extract::Path::<T>::from_request_parts(parts, state)
            .await
            .map(|p| Self(p.0))
            .map_err(|rej| ApiError::BadRequest(rej.body_text()))
    }
}

impl<T: JsonSchema> OperationInput for ApiPath<T> {
    fn operation_input(ctx: &mut GenContext, operation: &mut Operation) {
        axum::extract::Path::<T>::operation_input(ctx, operation);
    }
}
