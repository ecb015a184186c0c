//! Extractors and responses with the API's own error body: JSON bodies
//! whose rejections become [`ApiError`]s, the recording download, and the
//! rewriting of bare 413/408 responses from the tower-http layers into the
//! JSON error format.

use aide::OperationInput;
use aide::OperationOutput;
use aide::generate::GenContext;
use aide::openapi::{MediaType, Operation, Response as ApiResponse};
use axum::extract::{FromRequest, Request};
use axum::http::{StatusCode, header};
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

/// Bare 413 (body limit) and 408 (timeout) responses of the tower-http
/// layers get the JSON error body every other error has.
pub async fn jsonify_layer_errors(res: Response) -> Response {
    let is_json = res
        .headers()
        .get(header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .is_some_and(|v| v.starts_with("application/json"));
    if is_json {
        return res;
    }
    match res.status() {
        StatusCode::PAYLOAD_TOO_LARGE => ApiError::PayloadTooLarge(MAX_BODY_BYTES).into_response(),
        StatusCode::REQUEST_TIMEOUT => ApiError::Timeout.into_response(),
        _ => res,
    }
}
