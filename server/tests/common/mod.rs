//! What the in-process API tests share: a server configured with tokens
//! (an instructor, two trainees), its router called with `oneshot`, and
//! the answer as status, headers and JSON body.

#![allow(dead_code)] // each test file uses its own part

use axum::body::Body;
use axum::http::{HeaderMap, Request, StatusCode};
use drivecoach::api::config::ServerConfig;
use drivecoach::api::{AppState, app};
use serde_json::Value;
use tower::ServiceExt;

/// The instructor `ines`.
pub const INES: &str = "instructor-ines-000000";
/// The trainee `tom`.
pub const TOM: &str = "trainee-tom-0000000000";
/// The trainee `ann`.
pub const ANN: &str = "trainee-ann-0000000000";
/// No one's token.
pub const BAD: &str = "not-a-token-0000000000";

/// Token auth for the three callers, then `extra` TOML (other sections).
pub fn config(extra: &str) -> ServerConfig {
    let toml = format!(
        r#"
[auth]
mode = "tokens"
[[auth.tokens]]
token = "{INES}"
role = "instructor"
name = "ines"
[[auth.tokens]]
token = "{TOM}"
role = "trainee"
name = "tom"
[[auth.tokens]]
token = "{ANN}"
role = "trainee"
name = "ann"
{extra}
"#
    );
    ServerConfig::parse(&toml, "test").unwrap_or_else(|e| panic!("config: {e}"))
}

/// A server state on a temporary data dir.
pub struct Api {
    /// The state the router is built from.
    pub state: AppState,
    _dir: tempfile::TempDir,
}

/// A response: status, headers, the body as JSON (`Null` if it is not).
pub struct Answer {
    /// Status.
    pub status: StatusCode,
    /// Headers.
    pub headers: HeaderMap,
    /// Body.
    pub body: Value,
}

impl Answer {
    /// The error code of a JSON error body.
    pub fn code(&self) -> Option<&str> {
        self.body["error"]["code"].as_str()
    }

    /// The message of a JSON error body ("" if there is none).
    pub fn message(&self) -> &str {
        self.body["error"]["message"].as_str().unwrap_or_default()
    }

    /// A header's value as text.
    pub fn header(&self, name: &str) -> Option<&str> {
        self.headers.get(name).and_then(|v| v.to_str().ok())
    }

    /// Whether this is the documented error body, as JSON.
    pub fn is_json_error(&self) -> bool {
        self.header("content-type") == Some("application/json")
            && self.body["error"]["code"].is_string()
            && self.body["error"]["message"].is_string()
    }
}

impl Api {
    /// A server with [`config`]`(extra)`, no model, no web app.
    pub fn new(extra: &str) -> Self {
        let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
        let state = AppState::open(dir.path(), config(extra), None, None)
            .unwrap_or_else(|e| panic!("state: {e}"));
        Self { state, _dir: dir }
    }

    /// Send a request built by the caller.
    pub async fn send(&self, req: axum::http::request::Builder, body: Body) -> Answer {
        let res = app(self.state.clone())
            .oneshot(req.body(body).unwrap_or_else(|e| panic!("{e}")))
            .await
            .unwrap_or_else(|e| match e {});
        let status = res.status();
        let headers = res.headers().clone();
        let bytes = axum::body::to_bytes(res.into_body(), 1 << 24)
            .await
            .unwrap_or_default();
        let body = serde_json::from_slice(&bytes).unwrap_or(Value::Null);
        Answer {
            status,
            headers,
            body,
        }
    }

    /// `method uri` with this `Authorization` header value and JSON body.
    pub async fn request(
        &self,
        method: &str,
        uri: &str,
        authorization: Option<&str>,
        body: Option<Value>,
    ) -> Answer {
        let mut req = Request::builder().method(method).uri(uri);
        if let Some(a) = authorization {
            req = req.header("authorization", a);
        }
        let body = match body {
            Some(b) => {
                req = req.header("content-type", "application/json");
                Body::from(b.to_string())
            }
            None => Body::empty(),
        };
        self.send(req, body).await
    }

    /// `method uri` as the holder of `token` (a bearer header).
    pub async fn answer(
        &self,
        method: &str,
        uri: &str,
        token: Option<&str>,
        body: Option<Value>,
    ) -> Answer {
        let auth = token.map(|t| format!("Bearer {t}"));
        self.request(method, uri, auth.as_deref(), body).await
    }

    /// The same, as status and body.
    pub async fn call(
        &self,
        method: &str,
        uri: &str,
        token: Option<&str>,
        body: Option<Value>,
    ) -> (StatusCode, Value) {
        let a = self.answer(method, uri, token, body).await;
        (a.status, a.body)
    }
}
