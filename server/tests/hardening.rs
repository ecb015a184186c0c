//! Hardening, end to end: every error is the documented JSON body
//! (extractor rejections, the layers' 413, axum's 405), the bearer scheme
//! in any case, `?token=` on the WebSocket route only, single-use
//! WebSocket tickets, each per-caller quota and the disk floor with its
//! status and `Retry-After`, and the RFC 6455 close codes for protocol
//! faults, sent as raw frames built from the RFC's byte layout.

mod common;

use std::time::Duration;

use axum::body::Body;
use axum::http::{Request, StatusCode};
use common::{ANN, Answer, Api, INES, TOM};
use drivecoach::api::app;
use serde_json::{Value, json};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpStream;

/// A server whose `[quotas]` section is `quotas`.
fn with_quotas(quotas: &str) -> Api {
    Api::new(&format!("[quotas]\n{quotas}"))
}

async fn create_session(api: &Api, token: &str) -> Answer {
    api.answer(
        "POST",
        "/api/sessions",
        Some(token),
        Some(json!({ "mode": "trainee", "expert": "d1" })),
    )
    .await
}

fn long_run(trials: usize) -> Value {
    json!({ "trials": trials, "mode": "autopilot", "expert": "d2", "speed": { "kind": "constant", "kmh": 50 } })
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn every_error_is_the_documented_json_body() {
    let api = Api::new("");
    let ines = Some(INES);
    let cases = [
        // An extractor's rejection (a query that does not parse).
        (
            "GET",
            "/api/sessions?limit=abc",
            StatusCode::BAD_REQUEST,
            "bad_request",
        ),
        (
            "GET",
            "/api/sessions?live=maybe",
            StatusCode::BAD_REQUEST,
            "bad_request",
        ),
        // axum's 405, with the `Allow` header kept.
        (
            "PUT",
            "/api/me",
            StatusCode::METHOD_NOT_ALLOWED,
            "method_not_allowed",
        ),
        (
            "DELETE",
            "/api/runs",
            StatusCode::METHOD_NOT_ALLOWED,
            "method_not_allowed",
        ),
        ("GET", "/api/nowhere", StatusCode::NOT_FOUND, "not_found"),
    ];
    for (method, uri, status, code) in cases {
        let a = api.answer(method, uri, ines, None).await;
        assert_eq!((a.status, a.code()), (status, Some(code)), "{method} {uri}");
        assert!(a.is_json_error(), "{method} {uri}: {:?}", a.body);
    }
    // A malformed inline course names what is wrong with it.
    let a = api
        .answer(
            "POST",
            "/api/sessions",
            ines,
            Some(json!({ "mode": "demo", "course": { "name": "x", "road": {} } })),
        )
        .await;
    let message = a.message();
    assert!(
        message.contains("inline course: missing field `x_start_m`"),
        "{message}"
    );
    // A tag that is a number is refused, not taken as a variant's index.
    let a = api
        .answer(
            "POST",
            "/api/sessions",
            ines,
            Some(json!({ "mode": "demo", "speed": { "kind": 1, "kmh": 30 } })),
        )
        .await;
    assert_eq!(a.code(), Some("bad_request"), "{:?}", a.body);
    let a = api.answer("PUT", "/api/me", ines, None).await;
    assert_eq!(a.header("allow"), Some("GET,HEAD"));
    // The body limit layer answers from the Content-Length alone.
    let big = vec![b' '; 300 * 1024];
    let req = Request::builder()
        .method("POST")
        .uri("/api/sessions")
        .header("authorization", format!("Bearer {INES}"))
        .header("content-type", "application/json")
        .header("content-length", big.len());
    let a = api.send(req, Body::from(big)).await;
    assert_eq!(
        (a.status, a.code()),
        (StatusCode::PAYLOAD_TOO_LARGE, Some("payload_too_large"))
    );
    assert!(a.is_json_error(), "{:?}", a.body);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bearer_in_any_case_and_no_token_in_rest_urls() {
    let api = Api::new("");
    for scheme in ["Bearer", "bearer", "BEARER"] {
        let a = api
            .request("GET", "/api/me", Some(&format!("{scheme} {TOM}")), None)
            .await;
        assert_eq!(
            (a.status, a.body["name"].as_str()),
            (StatusCode::OK, Some("tom")),
            "{scheme}"
        );
    }
    let a = api
        .request("GET", "/api/me", Some(&format!("Basic {TOM}")), None)
        .await;
    assert_eq!(a.status, StatusCode::UNAUTHORIZED);
    // `?token=` is not a credential on plain REST routes.
    let a = api
        .answer("GET", &format!("/api/me?token={TOM}"), None, None)
        .await;
    assert_eq!(
        (a.status, a.code()),
        (StatusCode::UNAUTHORIZED, Some("unauthorized"))
    );
    let created = create_session(&api, TOM).await;
    let id = created.body["id"].as_str().unwrap_or_default().to_owned();
    let a = api
        .answer(
            "GET",
            &format!("/api/sessions/{id}?token={TOM}"),
            None,
            None,
        )
        .await;
    assert_eq!(a.status, StatusCode::UNAUTHORIZED);
    // Tickets: only for sessions the caller may see.
    let a = api
        .answer(
            "POST",
            &format!("/api/sessions/{id}/ws-ticket"),
            Some(ANN),
            None,
        )
        .await;
    assert_eq!(a.status, StatusCode::NOT_FOUND);
    let a = api
        .answer(
            "POST",
            &format!("/api/sessions/{id}/ws-ticket"),
            Some(TOM),
            None,
        )
        .await;
    assert_eq!(a.status, StatusCode::OK, "{:?}", a.body);
    assert_eq!(a.body["ticket"].as_str().map(str::len), Some(64));
    assert_eq!(a.body["expires_in_s"], 30);
    api.state.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn live_sessions_per_trainee_quota() {
    let api = with_quotas("live_sessions_per_trainee = 2");
    for _ in 0..2 {
        assert_eq!(create_session(&api, TOM).await.status, StatusCode::CREATED);
    }
    let refused = create_session(&api, TOM).await;
    assert_eq!(
        (refused.status, refused.code()),
        (StatusCode::TOO_MANY_REQUESTS, Some("quota_exceeded"))
    );
    assert!(refused.is_json_error());
    // Retry after the watchdog's grace: the time an unjoined session holds its place.
    assert_eq!(refused.header("retry-after"), Some("30"));
    let message = refused.message();
    assert!(message.contains("tom holds 2 live sessions"), "{message}");
    // Another trainee, and instructors, are not held back by tom.
    assert_eq!(create_session(&api, ANN).await.status, StatusCode::CREATED);
    for _ in 0..3 {
        assert_eq!(create_session(&api, INES).await.status, StatusCode::CREATED);
    }
    api.state.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn runs_per_caller_quota() {
    let api = with_quotas("runs_per_caller = 1");
    let first = api
        .answer("POST", "/api/runs", Some(TOM), Some(long_run(200)))
        .await;
    assert_eq!(first.status, StatusCode::ACCEPTED, "{:?}", first.body);
    let second = api
        .answer("POST", "/api/runs", Some(TOM), Some(long_run(1)))
        .await;
    assert_eq!(
        (second.status, second.code()),
        (StatusCode::TOO_MANY_REQUESTS, Some("quota_exceeded"))
    );
    assert_eq!(second.header("retry-after"), Some("10"));
    let other = api
        .answer("POST", "/api/runs", Some(ANN), Some(long_run(1)))
        .await;
    assert_eq!(other.status, StatusCode::ACCEPTED);
    api.state.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn trials_per_caller_per_hour_quota() {
    let api = with_quotas("trials_per_caller_per_hour = 5");
    let a = api
        .answer("POST", "/api/runs", Some(TOM), Some(long_run(3)))
        .await;
    assert_eq!(a.status, StatusCode::ACCEPTED);
    // Wait for it to end, so only the hourly count can refuse the next one.
    let id = a.body["id"].as_str().unwrap_or_default().to_owned();
    for _ in 0..600 {
        let r = api
            .answer("GET", &format!("/api/runs/{id}"), Some(TOM), None)
            .await;
        if r.body["status"] != "running" {
            break;
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    let over = api
        .answer("POST", "/api/runs", Some(TOM), Some(long_run(3)))
        .await;
    assert_eq!(
        (over.status, over.code()),
        (StatusCode::TOO_MANY_REQUESTS, Some("quota_exceeded"))
    );
    let retry: u64 = over
        .header("retry-after")
        .and_then(|v| v.parse().ok())
        .unwrap_or(0);
    assert!((3500..=3600).contains(&retry), "Retry-After {retry}");
    // Two more still fit in the hour.
    let fits = api
        .answer("POST", "/api/runs", Some(TOM), Some(long_run(2)))
        .await;
    assert_eq!(fits.status, StatusCode::ACCEPTED);
    api.state.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_disk_floor_refuses_sessions_and_runs() {
    // A floor of 1 EiB: no disk here has that much free.
    let api = with_quotas("min_free_disk_mib = 1099511627776");
    let s = create_session(&api, TOM).await;
    assert_eq!(
        (s.status, s.code()),
        (StatusCode::INSUFFICIENT_STORAGE, Some("store_full"))
    );
    assert!(s.is_json_error());
    let r = api
        .answer("POST", "/api/runs", Some(TOM), Some(long_run(1)))
        .await;
    assert_eq!(
        (r.status, r.code()),
        (StatusCode::INSUFFICIENT_STORAGE, Some("store_full"))
    );
    // Refused before anything was made.
    let list = api.answer("GET", "/api/sessions", Some(INES), None).await;
    assert_eq!(list.body.as_array().map(Vec::len), Some(0));
}

async fn ticket(api: &Api, id: String) -> String {
    let path = format!("/api/sessions/{id}/ws-ticket");
    let a = api.answer("POST", &path, Some(TOM), None).await;
    a.body["ticket"].as_str().unwrap_or_default().to_owned()
}

/// A client frame per RFC 6455 §5.2: FIN set, `opcode`, masked with `mask`
/// unless it is `None`.
fn frame(opcode: u8, payload: &[u8], mask: Option<[u8; 4]>) -> Vec<u8> {
    let mut f = vec![0x80 | opcode];
    let m = if mask.is_some() { 0x80 } else { 0 };
    match payload.len() {
        n if n < 126 => f.push(m | n as u8),
        n if n <= 0xFFFF => {
            f.push(m | 126);
            f.extend_from_slice(&(n as u16).to_be_bytes());
        }
        n => {
            f.push(m | 127);
            f.extend_from_slice(&(n as u64).to_be_bytes());
        }
    }
    match mask {
        Some(k) => {
            f.extend_from_slice(&k);
            f.extend(payload.iter().enumerate().map(|(i, b)| b ^ k[i % 4]));
        }
        None => f.extend_from_slice(payload),
    }
    f
}

/// Open the session's WebSocket on a raw socket (as a viewer, `?token=`).
async fn raw_socket(addr: std::net::SocketAddr, id: &str) -> TcpStream {
    let (s, head) = upgrade(addr, id, &format!("role=viewer&token={INES}")).await;
    assert!(head.starts_with("HTTP/1.1 101"), "{head}");
    // RFC 6455 §1.3's example key gives this accept value.
    assert!(head.contains("s3pPLMBiTxaQ9kYGzzhZRbK+xOo="), "{head}");
    s
}

/// Ask for the upgrade with `query`: the socket and the response head.
async fn upgrade(addr: std::net::SocketAddr, id: &str, query: &str) -> (TcpStream, String) {
    let mut s = TcpStream::connect(addr)
        .await
        .unwrap_or_else(|e| panic!("{e}"));
    let req = format!(
        "GET /api/sessions/{id}/ws?{query} HTTP/1.1\r\nHost: {addr}\r\n\
         Upgrade: websocket\r\nConnection: Upgrade\r\nSec-WebSocket-Version: 13\r\n\
         Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n\r\n"
    );
    s.write_all(req.as_bytes())
        .await
        .unwrap_or_else(|e| panic!("{e}"));
    // Read the 101 response up to its blank line.
    let mut head = Vec::new();
    while !head.ends_with(b"\r\n\r\n") {
        let mut b = [0u8; 1];
        s.read_exact(&mut b).await.unwrap_or_else(|e| panic!("{e}"));
        head.push(b[0]);
    }
    (s, String::from_utf8_lossy(&head).into_owned())
}

/// Read server frames until a close frame; its status code.
async fn close_code(s: &mut TcpStream) -> Option<u16> {
    loop {
        let mut h = [0u8; 2];
        tokio::time::timeout(Duration::from_secs(5), s.read_exact(&mut h))
            .await
            .ok()?
            .ok()?;
        let len = match h[1] & 0x7F {
            126 => {
                let mut l = [0u8; 2];
                s.read_exact(&mut l).await.ok()?;
                u64::from(u16::from_be_bytes(l))
            }
            127 => {
                let mut l = [0u8; 8];
                s.read_exact(&mut l).await.ok()?;
                u64::from_be_bytes(l)
            }
            n => u64::from(n),
        };
        let mut payload = vec![0u8; usize::try_from(len).ok()?];
        s.read_exact(&mut payload).await.ok()?;
        if h[0] & 0x0F == 0x8 {
            return payload.get(..2).map(|c| u16::from_be_bytes([c[0], c[1]]));
        }
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn protocol_faults_close_with_their_rfc_6455_codes() {
    let api = Api::new("");
    let created = create_session(&api, TOM).await;
    let id = created.body["id"].as_str().unwrap_or_default().to_owned();
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0")
        .await
        .unwrap_or_else(|e| panic!("{e}"));
    let addr = listener.local_addr().unwrap_or_else(|e| panic!("{e}"));
    let router = app(api.state.clone());
    tokio::spawn(async move { axum::serve(listener, router).await });
    let key = Some([0x37, 0xfa, 0x21, 0x3d]);
    let cases: [(&str, Vec<u8>, u16); 6] = [
        (
            "invalid UTF-8 in a text frame",
            frame(0x1, b"{\"type\":\"\xff\xfe\"}", key),
            1007,
        ),
        ("an unmasked client frame", frame(0x1, b"{}", None), 1002),
        ("reserved data opcode 0x3", frame(0x3, b"x", key), 1002),
        ("reserved control opcode 0xB", frame(0xB, b"", key), 1002),
        (
            "a continuation with nothing to continue",
            frame(0x0, b"x", key),
            1002,
        ),
        (
            "a message over 64 KiB",
            frame(0x1, &vec![b' '; 70_000], key),
            1009,
        ),
    ];
    for (what, bytes, want) in cases {
        let mut s = raw_socket(addr, &id).await;
        s.write_all(&bytes).await.unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(close_code(&mut s).await, Some(want), "{what}");
    }
    // The session lives on: a well-formed client still gets frames.
    let mut s = raw_socket(addr, &id).await;
    s.write_all(&frame(0x8, &1000u16.to_be_bytes(), key))
        .await
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(close_code(&mut s).await, Some(1000));
    // A ticket opens the socket once, for its own session only.
    let t = ticket(&api, id.clone()).await;
    let (_driver, head) = upgrade(addr, &id, &format!("ticket={t}")).await;
    assert!(head.starts_with("HTTP/1.1 101"), "{head}");
    let (_, head) = upgrade(addr, &id, &format!("ticket={t}")).await;
    assert!(
        head.starts_with("HTTP/1.1 401"),
        "a ticket used twice: {head}"
    );
    let other = create_session(&api, TOM).await.body["id"]
        .as_str()
        .unwrap_or_default()
        .to_owned();
    let t = ticket(&api, other).await;
    let (_, head) = upgrade(addr, &id, &format!("role=viewer&ticket={t}")).await;
    assert!(
        head.starts_with("HTTP/1.1 401"),
        "another session's ticket: {head}"
    );
    api.state.shutdown().await;
}

/// A CLI whose stdout is closed before it prints (the reader of a pipe
/// went away, as with `| head`) stops quietly: success, no panic.
#[test]
fn the_cli_stops_quietly_when_its_reader_goes_away() {
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_drivecoach"))
        .args(["run", "--mode", "demo", "--driver", "d1", "--expert", "d1"])
        .args(["--trials", "4", "--seed", "1", "--json"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("{e}"));
    // The trials take a while; the pipe's only reader is gone long before
    // the report is written.
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap_or_else(|e| panic!("{e}"));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{:?}: {stderr}", out.status);
    assert!(!stderr.contains("panicked"), "{stderr}");
}
