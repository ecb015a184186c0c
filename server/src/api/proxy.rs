//! A live session's WebSocket (or one of its live HTTP views: geometry,
//! expert path) that reached a replica other than the one running its
//! loop is proxied to the owner. For the socket: this replica opens the same
//! path and query (the ticket or token included: tickets are shared
//! through the index, and the owner checks access as for any client) on
//! the owner's address, answers the client with the owner's refusal if
//! there is one, and otherwise pipes the frames both ways until either
//! side closes. Browsers do not follow redirects on a WebSocket
//! handshake, so a redirect would not do.
//!
//! The Origin is checked here against this replica's host (the one the
//! browser used) and not sent on: the owner sees a non-browser client. A
//! proxied request carries [`PROXIED_HEADER`]; a replica never proxies a
//! request that already was, so two replicas that disagree about an owner
//! cannot bounce a socket between them.

use axum::body::Body;
use axum::extract::ws::{CloseFrame, Message, WebSocket, WebSocketUpgrade};
use axum::http::{HeaderMap, HeaderValue, header};
use axum::response::Response;
use futures_util::{SinkExt, StreamExt};
use tokio_tungstenite::tungstenite;
use tungstenite::client::IntoClientRequest;

use super::AppState;
use super::error::{ApiError, ApiResult};
use super::protocol::{WS_HARD_LIMIT_BYTES, WS_READ_BUFFER_BYTES};
use super::sessions::{blocking, now_ms};
use crate::recording::store::SessionId;

/// Marks a request one replica proxied to another (value: its name).
pub const PROXIED_HEADER: &str = "x-drivecoach-proxied-by";

/// Whether the request was proxied by another replica.
pub fn was_proxied(headers: &HeaderMap) -> bool {
    headers.contains_key(PROXIED_HEADER)
}

/// The address of the live replica that owns session `id`, when that is
/// not this one and the session is not over.
pub async fn owner_elsewhere(state: &AppState, id: SessionId) -> ApiResult<Option<String>> {
    let (index, replica) = (state.index.clone(), state.replica.clone());
    blocking(move || {
        let owner = index.live_owner(id).map_err(ApiError::internal)?;
        Ok(owner
            .filter(|r| replica.fresh(r.heartbeat_ms, now_ms()))
            .map(|r| r.url))
    })
    .await
}

/// The HTTP client of the proxied views (one connection pool per process).
fn client() -> &'static reqwest::Client {
    static CLIENT: std::sync::OnceLock<reqwest::Client> = std::sync::OnceLock::new();
    CLIENT.get_or_init(|| {
        reqwest::Client::builder()
            .timeout(std::time::Duration::from_secs(10))
            .build()
            .unwrap_or_default()
    })
}

/// `GET path` on the owner with the caller's Authorization, decoded. The
/// caller's access was checked here already (the index is shared); the
/// owner's refusal of another kind is a conflict that quotes it.
pub async fn get_from_owner<T: serde::de::DeserializeOwned>(
    state: &AppState,
    owner_url: &str,
    path: &str,
    headers: &HeaderMap,
) -> ApiResult<T> {
    let gone = |e: reqwest::Error| ApiError::Unavailable {
        what: "the replica running this session",
        source: Box::new(e),
    };
    let url = format!("{}{path}", owner_url.trim_end_matches('/'));
    let mut req = client()
        .get(&url)
        .header(PROXIED_HEADER, state.replica.name.as_str());
    if let Some(auth) = headers.get(header::AUTHORIZATION) {
        req = req.header(header::AUTHORIZATION, auth.clone());
    }
    let res = req.send().await.map_err(gone)?;
    let status = res.status();
    let body = res.bytes().await.map_err(gone)?;
    if !status.is_success() {
        let why: serde_json::Value = serde_json::from_slice(&body).unwrap_or_default();
        return Err(ApiError::Conflict(format!(
            "the replica running this session answered {status}: {}",
            why["error"]["message"].as_str().unwrap_or("(no message)")
        )));
    }
    serde_json::from_slice(&body).map_err(ApiError::internal)
}

/// The owner's WebSocket URL for this request's path and query.
fn upstream_url(base: &str, path_and_query: &str) -> ApiResult<String> {
    let rest = base
        .strip_prefix("http://")
        .map(|r| format!("ws://{r}"))
        .or_else(|| base.strip_prefix("https://").map(|r| format!("wss://{r}")))
        .ok_or_else(|| ApiError::internal(format!("replica address `{base}` is not http(s)")))?;
    Ok(format!("{}{path_and_query}", rest.trim_end_matches('/')))
}

/// Open the owner's socket for this request and pipe the client to it.
pub async fn forward(
    state: &AppState,
    owner_url: &str,
    path_and_query: &str,
    headers: &HeaderMap,
    ws: WebSocketUpgrade,
) -> ApiResult<Response> {
    let url = upstream_url(owner_url, path_and_query)?;
    let mut req = url
        .as_str()
        .into_client_request()
        .map_err(ApiError::internal)?;
    if let Some(auth) = headers.get(header::AUTHORIZATION) {
        req.headers_mut()
            .insert(header::AUTHORIZATION, auth.clone());
    }
    if let Ok(me) = HeaderValue::from_str(&state.replica.name) {
        req.headers_mut().insert(PROXIED_HEADER, me);
    }
    let config = tungstenite::protocol::WebSocketConfig::default()
        .max_message_size(Some(WS_HARD_LIMIT_BYTES))
        .max_frame_size(Some(WS_HARD_LIMIT_BYTES));
    let (upstream, _) =
        match tokio_tungstenite::connect_async_with_config(req, Some(config), true).await {
            Ok(ok) => ok,
            // The owner refused (access, seat, not live): the client gets
            // the owner's answer.
            Err(tungstenite::Error::Http(res)) => {
                let (parts, body) = res.into_parts();
                let mut out = Response::new(Body::from(body.unwrap_or_default()));
                *out.status_mut() = parts.status;
                if let Some(ct) = parts.headers.get(header::CONTENT_TYPE) {
                    out.headers_mut().insert(header::CONTENT_TYPE, ct.clone());
                }
                return Ok(out);
            }
            Err(e) => {
                tracing::warn!(owner = %owner_url, "proxying a WebSocket to its owner: {e}");
                return Err(ApiError::Unavailable {
                    what: "the replica running this session",
                    source: Box::new(e),
                });
            }
        };
    state.metrics.ws_proxied.inc();
    let tasks = state.ws_tasks.clone();
    let ws = ws
        .max_message_size(WS_HARD_LIMIT_BYTES)
        .max_frame_size(WS_HARD_LIMIT_BYTES)
        .read_buffer_size(WS_READ_BUFFER_BYTES);
    Ok(ws.on_upgrade(move |socket| tasks.track_future(pipe(socket, upstream))))
}

fn to_upstream(m: Message) -> Option<tungstenite::Message> {
    Some(match m {
        Message::Text(t) => tungstenite::Message::text(t.as_str()),
        Message::Binary(b) => tungstenite::Message::Binary(b),
        Message::Ping(b) => tungstenite::Message::Ping(b),
        Message::Pong(b) => tungstenite::Message::Pong(b),
        Message::Close(c) => {
            tungstenite::Message::Close(c.map(|c| tungstenite::protocol::CloseFrame {
                code: c.code.into(),
                reason: c.reason.as_str().into(),
            }))
        }
    })
}

fn to_client(m: tungstenite::Message) -> Option<Message> {
    Some(match m {
        tungstenite::Message::Text(t) => Message::Text(t.as_str().into()),
        tungstenite::Message::Binary(b) => Message::Binary(b),
        tungstenite::Message::Ping(b) => Message::Ping(b),
        tungstenite::Message::Pong(b) => Message::Pong(b),
        tungstenite::Message::Close(c) => Message::Close(c.map(|c| CloseFrame {
            code: c.code.into(),
            reason: c.reason.as_str().into(),
        })),
        tungstenite::Message::Frame(_) => return None,
    })
}

/// Pipe frames both ways; a close from either side is passed on and ends
/// both.
async fn pipe<S>(client: WebSocket, upstream: tokio_tungstenite::WebSocketStream<S>)
where
    S: tokio::io::AsyncRead + tokio::io::AsyncWrite + Unpin,
{
    let (mut c_tx, mut c_rx) = client.split();
    let (mut u_tx, mut u_rx) = upstream.split();
    let up = async {
        while let Some(Ok(m)) = c_rx.next().await {
            let close = matches!(m, Message::Close(_));
            if let Some(m) = to_upstream(m)
                && u_tx.send(m).await.is_err()
            {
                break;
            }
            if close {
                break;
            }
        }
        let _ = u_tx.close().await;
    };
    let down = async {
        while let Some(Ok(m)) = u_rx.next().await {
            let close = matches!(m, tungstenite::Message::Close(_));
            if let Some(m) = to_client(m)
                && c_tx.send(m).await.is_err()
            {
                break;
            }
            if close {
                break;
            }
        }
        let _ = c_tx.close().await;
    };
    tokio::select! {
        () = up => {}
        () = down => {}
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_owners_socket_url_keeps_path_and_query() {
        let u = upstream_url(
            "http://10.0.0.5:8080/",
            "/api/sessions/x/ws?ticket=t&role=viewer",
        );
        assert_eq!(
            u.ok().as_deref(),
            Some("ws://10.0.0.5:8080/api/sessions/x/ws?ticket=t&role=viewer")
        );
        let u = upstream_url("https://a.example", "/p");
        assert_eq!(u.ok().as_deref(), Some("wss://a.example/p"));
        assert!(upstream_url("ftp://a", "/p").is_err());
    }
}
