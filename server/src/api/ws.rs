//! `GET /api/sessions/{id}/ws`: the WebSocket of a live session. The
//! route checks access, the Origin and the driver's seat, then hands the
//! socket to [`serve_connection`], which is generic over any `Sink` of
//! [`WsOut`] and `Stream` of [`WsIn`] — so tests drive it with plain
//! channels, no network. A driver's frames become loop commands; every
//! client gets status notices in order and the latest state frame (a slow
//! one skips frames); bad frames get an error frame and change nothing.

use std::sync::Arc;
use std::time::Duration;

use axum::Json;
use axum::extract::State;
use axum::extract::ws::rejection::WebSocketUpgradeRejection;
use axum::extract::ws::{CloseFrame, Message, Utf8Bytes, WebSocket, WebSocketUpgrade};
use axum::http::HeaderMap;
use axum::response::Response;
use futures_util::{Sink, SinkExt, Stream, StreamExt};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use tokio::sync::broadcast::error::RecvError;

use super::AppState;
use super::auth::{Caller, TICKET_TTL, bearer_token};
use super::error::{ApiError, ApiResult};
use super::extract::{ApiPath, ApiQuery};
use super::live::{LiveSession, encode};
use super::metrics::Metrics;
use super::protocol::{
    Incoming, MAX_WS_MESSAGE_BYTES, ServerMsg, WS_HARD_LIMIT_BYTES, WS_READ_BUFFER_BYTES,
    parse_client,
};
use super::proxy;
use super::sessions::{IdPath, blocking, visible};
use crate::recording::store::SessionId;
use crate::session::machine::Command;

/// Close code: normal.
pub const CLOSE_NORMAL: u16 = 1000;
/// Close code: the server is going away.
pub const CLOSE_GOING_AWAY: u16 = 1001;
/// Close code: unsupported data (binary frames).
pub const CLOSE_UNSUPPORTED: u16 = 1003;

/// A frame from the client, stripped of transport detail.
#[derive(Debug, Clone, PartialEq)]
pub enum WsIn {
    /// A text frame.
    Text(String),
    /// A binary frame of this many bytes (not part of the protocol).
    Binary(usize),
    /// Ping/pong (answered by the transport).
    Ping,
    /// The client closed.
    Close,
    /// The client broke the WebSocket protocol; the connection is closed
    /// with this code (RFC 6455 §7.4.1) and reason.
    Fault(u16, String),
}

/// Close code: the peer broke the protocol (unmasked frame, reserved
/// opcode or bits, bad fragmentation, oversized control frame).
pub const CLOSE_PROTOCOL: u16 = 1002;
/// Close code: a text message that is not UTF-8.
pub const CLOSE_INVALID_DATA: u16 = 1007;
/// Close code: a message over the hard limit.
pub const CLOSE_TOO_BIG: u16 = 1009;

/// What a transport error means for the connection: the close code owed
/// to the peer, or `None` when the transport itself is gone (reset, I/O)
/// and nothing can be sent.
pub fn fault_code(e: &tungstenite::Error) -> Option<u16> {
    use tungstenite::error::ProtocolError as P;
    match e {
        tungstenite::Error::Utf8(_) => Some(CLOSE_INVALID_DATA),
        tungstenite::Error::Capacity(_) => Some(CLOSE_TOO_BIG),
        tungstenite::Error::Protocol(P::ResetWithoutClosingHandshake) => None,
        tungstenite::Error::Protocol(_) => Some(CLOSE_PROTOCOL),
        _ => None,
    }
}

/// A frame to the client.
#[derive(Debug, Clone, PartialEq)]
pub enum WsOut {
    /// Text (JSON).
    Text(Utf8Bytes),
    /// Close with a code and a reason.
    Close(u16, String),
}

/// Which end of the session a connection is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ConnRole {
    /// Sends input and commands.
    Driver,
    /// Watches only.
    Viewer,
}

/// `?role=viewer` and how the caller is known.
#[derive(Debug, Default, Deserialize, JsonSchema)]
pub struct WsQuery {
    /// `viewer` to watch; the owner connects as the driver otherwise.
    pub role: Option<String>,
    /// A single-use ticket from `POST /api/sessions/{id}/ws-ticket`
    /// (browsers cannot set headers on WebSockets).
    pub ticket: Option<String>,
    /// A bearer token, for clients that can give neither header nor ticket
    /// (only this route takes it; a ticket keeps it out of URLs and logs).
    pub token: Option<String>,
}

impl WsQuery {
    /// The query again (`?role=…&ticket=…&token=…`, percent-encoded), or
    /// "" when empty: what a proxy sends on.
    pub fn to_query(&self) -> String {
        let pairs: Vec<String> = [
            ("role", &self.role),
            ("ticket", &self.ticket),
            ("token", &self.token),
        ]
        .into_iter()
        .filter_map(|(k, v)| v.as_deref().map(|v| format!("{k}={}", percent_encode(v))))
        .collect();
        if pairs.is_empty() {
            String::new()
        } else {
            format!("?{}", pairs.join("&"))
        }
    }
}

/// `s` with every byte but RFC 3986's unreserved ones as `%XX`.
fn percent_encode(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for b in s.bytes() {
        if b.is_ascii_alphanumeric() || b"-._~".contains(&b) {
            out.push(char::from(b));
        } else {
            out.push_str(&format!("%{b:02X}"));
        }
    }
    out
}

/// `POST /api/sessions/{id}/ws-ticket` answer.
#[derive(Debug, Serialize, JsonSchema)]
pub struct WsTicket {
    /// Put it in the WebSocket URL as `?ticket=`; it works once.
    pub ticket: String,
    /// Seconds it stays valid.
    pub expires_in_s: u64,
}

/// `POST /api/sessions/{id}/ws-ticket`: a short-lived, single-use ticket
/// for the caller to open this session's WebSocket with.
pub async fn ticket(
    State(state): State<AppState>,
    caller: Caller,
    ApiPath(p): ApiPath<IdPath>,
) -> ApiResult<Json<WsTicket>> {
    let id = p.parse()?;
    visible(&state, &caller, id).await?;
    let tickets = Arc::clone(&state.tickets);
    let ticket = blocking(move || tickets.issue(&caller, id)).await?;
    Ok(Json(WsTicket {
        ticket,
        expires_in_s: TICKET_TTL.as_secs(),
    }))
}

/// The caller of a WebSocket request: by ticket, header or `?token=`.
async fn ws_caller(
    state: &AppState,
    headers: &HeaderMap,
    q: &WsQuery,
    id: SessionId,
) -> ApiResult<Caller> {
    if let Some(t) = &q.ticket {
        let (tickets, t) = (Arc::clone(&state.tickets), t.clone());
        return blocking(move || tickets.redeem(&t, id)).await;
    }
    state
        .auth
        .identify(bearer_token(headers).or(q.token.as_deref()))
}

/// Whether a browser Origin may open a WebSocket: no Origin (not a
/// browser), the server's own host, or one of the configured origins.
pub fn origin_allowed(headers: &HeaderMap, allowed: &[String]) -> Result<(), ApiError> {
    let Some(origin) = headers.get(axum::http::header::ORIGIN) else {
        return Ok(());
    };
    let origin = origin
        .to_str()
        .map_err(|_| ApiError::BadOrigin("(not text)".into()))?;
    let host = headers
        .get(axum::http::header::HOST)
        .and_then(|h| h.to_str().ok());
    let own = origin
        .split_once("://")
        .map(|(_, rest)| rest)
        .is_some_and(|rest| Some(rest) == host);
    if own || allowed.iter().any(|a| a == origin) {
        Ok(())
    } else {
        Err(ApiError::BadOrigin(origin.chars().take(100).collect()))
    }
}

/// The route.
pub async fn upgrade(
    State(state): State<AppState>,
    ApiPath(p): ApiPath<IdPath>,
    ApiQuery(q): ApiQuery<WsQuery>,
    headers: HeaderMap,
    ws: Result<WebSocketUpgrade, WebSocketUpgradeRejection>,
) -> ApiResult<Response> {
    let id = p.parse()?;
    // Another replica's live session: proxied to it, which checks access.
    if state.hub.get(id).is_none()
        && !proxy::was_proxied(&headers)
        && let Some(owner) = proxy::owner_elsewhere(&state, id).await?
    {
        origin_allowed(&headers, &state.config.limits.allowed_origins)?;
        let ws = ws.map_err(|r| ApiError::UpgradeRequired(r.body_text()))?;
        let path = format!("/api/sessions/{id}/ws{}", q.to_query());
        return proxy::forward(&state, &owner, &path, &headers, ws).await;
    }
    let caller = ws_caller(&state, &headers, &q, id).await?;
    origin_allowed(&headers, &state.config.limits.allowed_origins)?;
    let row = visible(&state, &caller, id).await?;
    let live = state.hub.get(id).ok_or_else(|| {
        ApiError::Conflict(format!(
            "session {id} is not live (state {})",
            row.state.name()
        ))
    })?;
    // Access is decided before the upgrade is looked at.
    let ws = match ws {
        Ok(ws) => ws,
        Err(rejection) => return Err(ApiError::UpgradeRequired(rejection.body_text())),
    };
    let wants_viewer = q.role.as_deref() == Some("viewer");
    let role = if wants_viewer || caller.name != live.owner {
        if !caller.is_instructor() {
            return Err(ApiError::Forbidden(
                "only instructors watch others' sessions".into(),
            ));
        }
        ConnRole::Viewer
    } else if live.claim_driver() {
        ConnRole::Driver
    } else {
        return Err(ApiError::Conflict(
            "a driver is connected to this session; connect with role=viewer to watch".into(),
        ));
    };
    let metrics = Arc::clone(&state.metrics);
    let tasks = state.ws_tasks.clone();
    let ws = ws
        .max_message_size(WS_HARD_LIMIT_BYTES)
        .max_frame_size(WS_HARD_LIMIT_BYTES)
        .read_buffer_size(WS_READ_BUFFER_BYTES);
    Ok(ws.on_upgrade(move |socket| {
        tasks.track_future(async move { adapt(socket, live, role, metrics).await })
    }))
}

async fn adapt(socket: WebSocket, live: Arc<LiveSession>, role: ConnRole, metrics: Arc<Metrics>) {
    let (tx, rx) = socket.split();
    let tx = tx.with(|o: WsOut| async move {
        Ok::<_, axum::Error>(match o {
            WsOut::Text(t) => Message::Text(t),
            WsOut::Close(code, reason) => Message::Close(Some(CloseFrame {
                code,
                reason: reason.into(),
            })),
        })
    });
    let rx = rx.map(|m| match m {
        Ok(Message::Text(t)) => Ok(WsIn::Text(t.to_string())),
        Ok(Message::Binary(b)) => Ok(WsIn::Binary(b.len())),
        Ok(Message::Ping(_) | Message::Pong(_)) => Ok(WsIn::Ping),
        Ok(Message::Close(_)) => Ok(WsIn::Close),
        Err(e) => {
            let inner = e.into_inner();
            let code = inner
                .downcast_ref::<tungstenite::Error>()
                .and_then(fault_code);
            match code {
                Some(code) => Ok(WsIn::Fault(code, inner.to_string())),
                None => Err(inner),
            }
        }
    });
    serve_connection(live, role, Box::pin(tx), Box::pin(rx), &metrics).await;
}

/// Serve one connection until either side ends it.
pub async fn serve_connection<Tx, Rx, E>(
    live: Arc<LiveSession>,
    role: ConnRole,
    mut tx: Tx,
    mut rx: Rx,
    metrics: &Metrics,
) where
    Tx: Sink<WsOut> + Unpin,
    Rx: Stream<Item = Result<WsIn, E>> + Unpin,
    E: std::fmt::Display,
{
    metrics.ws_connections.inc();
    let mut notices = live.notices();
    let mut frames = live.frames();
    let role_name = match role {
        ConnRole::Driver => "driver",
        ConnRole::Viewer => "viewer",
    };
    let hello = ServerMsg::Status {
        session_state: frames.borrow_and_update().state,
        reason: "connected".into(),
        role: Some(role_name.into()),
    };
    let mut closing: Option<(u16, String)> = None;
    let meta = ServerMsg::Meta {
        geometry: (*live.geometry).clone(),
    };
    if tx.send(WsOut::Text(encode(&hello))).await.is_err()
        || tx.send(WsOut::Text(encode(&meta))).await.is_err()
    {
        closing = Some((CLOSE_NORMAL, String::new()));
    }
    if role == ConnRole::Driver {
        live.send(Command::DriverJoined).await;
    }
    while closing.is_none() {
        let out: Option<Utf8Bytes> = tokio::select! {
            biased;
            n = notices.recv() => match n {
                Ok(n) => Some(n.0),
                Err(RecvError::Lagged(_)) => None,
                Err(RecvError::Closed) => {
                    let state = frames.borrow().state;
                    let why = if state.is_over() { "session over" } else { "server shutting down" };
                    closing = Some((CLOSE_NORMAL, format!("{why} ({})", state.name())));
                    None
                }
            },
            incoming = rx.next() => match incoming {
                None => break,
                Some(Ok(WsIn::Close)) => {
                    // Complete the closing handshake: the transport echoes the close.
                    let _ = tx.close().await;
                    break;
                }
                Some(Err(e)) => {
                    // The transport is gone; there is no one to tell.
                    tracing::info!(session = %live.id, "websocket: {e}");
                    break;
                }
                Some(Ok(WsIn::Fault(code, why))) => {
                    tracing::info!(session = %live.id, code, "websocket protocol error: {why}");
                    closing = Some((code, why.chars().take(120).collect()));
                    None
                }
                Some(Ok(WsIn::Ping)) => None,
                Some(Ok(WsIn::Binary(n))) => Some(encode(&ServerMsg::error(
                    "bad_message",
                    format!("binary frame of {n} bytes: the protocol is JSON text frames"),
                ))),
                Some(Ok(WsIn::Text(t))) => handle_text(&live, role, &t).await,
            },
            changed = frames.changed() => {
                if changed.is_err() {
                    // The loop is gone: pass on its last notices, then say why.
                    while let Ok(n) = notices.try_recv() {
                        if tx.send(WsOut::Text(n.0)).await.is_err() {
                            break;
                        }
                    }
                    let snap = frames.borrow();
                    closing = Some(match snap.ended {
                        Some("shutdown") => (
                            CLOSE_GOING_AWAY,
                            format!("server shutting down; session {}", snap.state.name()),
                        ),
                        reason => (
                            CLOSE_NORMAL,
                            format!("session {} ({})", snap.state.name(), reason.unwrap_or("ended")),
                        ),
                    });
                    None
                } else {
                    frames.borrow_and_update().frame.clone()
                }
            }
        };
        if let Some(text) = out
            && tx.send(WsOut::Text(text)).await.is_err()
        {
            break;
        }
    }
    if let Some((code, reason)) = closing {
        // The peer may already be gone.
        let _ = tx.send(WsOut::Close(code, reason)).await;
        if matches!(code, CLOSE_PROTOCOL | CLOSE_INVALID_DATA | CLOSE_TOO_BIG) {
            tokio::time::sleep(LINGER_AFTER_FAULT).await;
        }
    }
    if role == ConnRole::Driver {
        live.release_driver();
        live.send(Command::DriverLeft).await;
    }
    metrics.ws_connections.dec();
}

/// How long a connection closed for a protocol fault stays open after its
/// close frame. The peer may still be sending (the rest of an oversized
/// frame, say), which the WebSocket layer no longer reads after the error;
/// a socket torn down with unread data is reset at once, and the reset can
/// overtake the close frame, so the peer would never learn why. Holding the
/// socket lets the close frame arrive first.
const LINGER_AFTER_FAULT: Duration = Duration::from_millis(300);

async fn handle_text(live: &LiveSession, role: ConnRole, text: &str) -> Option<Utf8Bytes> {
    let parsed = match parse_client(text, live.wheel) {
        Ok(p) => p,
        Err(r) => return Some(encode(&ServerMsg::error(r.code, r.message))),
    };
    if role == ConnRole::Viewer {
        return Some(encode(&ServerMsg::error(
            "read_only",
            "viewers cannot send input or commands",
        )));
    }
    match parsed {
        // Latest input wins: a full queue drops this one (the next follows within a tick).
        Incoming::Input(i) => {
            live.try_send(Command::Input(i));
            None
        }
        Incoming::Control(c) => {
            live.send(Command::Control(c)).await;
            None
        }
    }
}

/// The soft limit, documented with the route.
pub const WS_DOC: &str = concat!(
    "WebSocket of a live session: JSON text frames (`ClientMsg` in, `ServerMsg` out; see the ",
    "components and docs/protocol.md). Client frames above 4096 bytes get an error frame ",
    "(`too_large`); above 65536 bytes the connection is closed with 1009."
);

const _: () = assert!(MAX_WS_MESSAGE_BYTES == 4096 && WS_HARD_LIMIT_BYTES == 65536);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_proxied_query_is_the_clients_query_percent_encoded() {
        let q = WsQuery {
            role: Some("viewer".into()),
            ticket: None,
            token: Some("a b&c=d/é".into()),
        };
        assert_eq!(q.to_query(), "?role=viewer&token=a%20b%26c%3Dd%2F%C3%A9");
        assert_eq!(WsQuery::default().to_query(), "");
    }
}
