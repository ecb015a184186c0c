//! `GET /api/sessions/{id}/ws`: the WebSocket of a live session. The
//! route checks access, the Origin and the driver's seat, then hands the
//! socket to [`serve_connection`], which is generic over any `Sink` of
//! [`WsOut`] and `Stream` of [`WsIn`] — so tests drive it with plain
//! channels, no network. A driver's frames become loop commands; every
//! client gets status notices in order and the latest state frame (a slow
//! one skips frames); bad frames get an error frame and change nothing.

use std::sync::Arc;
use std::time::Duration;

use axum::extract::ws::rejection::WebSocketUpgradeRejection;
use axum::extract::ws::{CloseFrame, Message, Utf8Bytes, WebSocket, WebSocketUpgrade};
use axum::extract::{Path, Query, State};
use axum::http::HeaderMap;
use axum::response::Response;
use futures_util::{Sink, SinkExt, Stream, StreamExt};
use schemars::JsonSchema;
use serde::Deserialize;
use tokio::sync::broadcast::error::RecvError;

use super::AppState;
use super::auth::Caller;
use super::error::{ApiError, ApiResult};
use super::live::{LiveSession, encode};
use super::metrics::Metrics;
use super::protocol::{
    Incoming, MAX_WS_MESSAGE_BYTES, ServerMsg, WS_HARD_LIMIT_BYTES, WS_READ_BUFFER_BYTES,
    parse_client,
};
use super::sessions::{IdPath, visible};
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

/// `?role=viewer` (and the token).
#[derive(Debug, Default, Deserialize, JsonSchema)]
pub struct WsQuery {
    /// `viewer` to watch; the owner connects as the driver otherwise.
    pub role: Option<String>,
    /// Token (browsers cannot set headers on WebSockets).
    pub token: Option<String>,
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
    caller: Caller,
    Path(p): Path<IdPath>,
    Query(q): Query<WsQuery>,
    headers: HeaderMap,
    ws: Result<WebSocketUpgrade, WebSocketUpgradeRejection>,
) -> ApiResult<Response> {
    let id = p.parse()?;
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
    let rx = rx.map(|m| {
        m.map(|m| match m {
            Message::Text(t) => WsIn::Text(t.to_string()),
            Message::Binary(b) => WsIn::Binary(b.len()),
            Message::Ping(_) | Message::Pong(_) => WsIn::Ping,
            Message::Close(_) => WsIn::Close,
        })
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
                None | Some(Ok(WsIn::Close)) => break,
                Some(Err(e)) => {
                    // Transport errors include frames over the hard limit.
                    tracing::info!(session = %live.id, "websocket: {e}");
                    closing = Some((CLOSE_TOO_BIG, format!("{e}")));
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
        if code == CLOSE_TOO_BIG {
            tokio::time::sleep(LINGER_AFTER_TOO_BIG).await;
        }
    }
    if role == ConnRole::Driver {
        live.release_driver();
        live.send(Command::DriverLeft).await;
    }
    metrics.ws_connections.dec();
}

/// Close code for a frame over the hard limit (RFC 6455 "message too big").
const CLOSE_TOO_BIG: u16 = 1009;

/// How long a connection closed for an oversized frame stays open after
/// its close frame. The peer is usually still sending the rest of that
/// frame, which the WebSocket layer no longer reads after the error; a
/// socket torn down with unread data is reset at once, and the reset can
/// overtake the close frame, so the peer would never learn why. Holding the
/// socket lets the close frame arrive first.
const LINGER_AFTER_TOO_BIG: Duration = Duration::from_millis(300);

async fn handle_text(live: &LiveSession, role: ConnRole, text: &str) -> Option<Utf8Bytes> {
    let parsed = match parse_client(text) {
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
