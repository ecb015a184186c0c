//! Role × route matrix, in-process (`app(state)` + `oneshot`): who gets
//! which status on every route, with the stable error codes.

mod common;

use std::time::Duration;

use axum::http::StatusCode;
use common::{ANN, Api, BAD, INES, TOM};
use serde_json::{Value, json};

fn session_body() -> Value {
    json!({ "mode": "trainee", "expert": "d1" })
}

fn run_body() -> Value {
    json!({ "trials": 1, "mode": "autopilot", "expert": "d2", "speed": { "kind": "constant", "kmh": 50 } })
}

async fn finished_run(api: &Api, token: &str) -> (String, String) {
    let (status, started) = api
        .call("POST", "/api/runs", Some(token), Some(run_body()))
        .await;
    assert_eq!(status, StatusCode::ACCEPTED, "{started}");
    let id = started["id"].as_str().unwrap_or_default().to_owned();
    for _ in 0..600 {
        let (_, run) = api
            .call("GET", &format!("/api/runs/{id}"), Some(token), None)
            .await;
        if run["status"] == "done" {
            let session = run["trials"][0]["session_id"]
                .as_str()
                .unwrap_or_default()
                .to_owned();
            return (id, session);
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    panic!("run did not finish");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn role_by_route_matrix() {
    let api = Api::new("");
    let (_, live) = api
        .call("POST", "/api/sessions", Some(TOM), Some(session_body()))
        .await;
    let live = live["id"].as_str().unwrap_or_default().to_owned();
    let (run, done) = finished_run(&api, TOM).await;

    // (method, uri, body) × callers [none, bad token, instructor, owner tom, other trainee ann].
    use StatusCode as S;
    let (ok, created, accepted, unauth, forbidden, missing) = (
        S::OK,
        S::CREATED,
        S::ACCEPTED,
        S::UNAUTHORIZED,
        S::FORBIDDEN,
        S::NOT_FOUND,
    );
    let upgrade = S::UPGRADE_REQUIRED; // past every access check: only the upgrade is missing
    let rows: Vec<(&str, String, Option<Value>, [StatusCode; 5])> = vec![
        ("GET", "/healthz".into(), None, [ok, ok, ok, ok, ok]),
        ("GET", "/metrics".into(), None, [ok, ok, ok, ok, ok]),
        (
            "GET",
            "/api/openapi.json".into(),
            None,
            [ok, ok, ok, ok, ok],
        ),
        ("GET", "/api/me".into(), None, [unauth, unauth, ok, ok, ok]),
        (
            "GET",
            "/api/courses".into(),
            None,
            [unauth, unauth, ok, ok, ok],
        ),
        (
            "POST",
            "/api/sessions".into(),
            Some(session_body()),
            [unauth, unauth, created, created, created],
        ),
        (
            "GET",
            "/api/sessions".into(),
            None,
            [unauth, unauth, ok, ok, ok],
        ),
        (
            "GET",
            format!("/api/sessions/{live}"),
            None,
            [unauth, unauth, ok, ok, missing],
        ),
        (
            "GET",
            format!("/api/sessions/{live}/ws"),
            None,
            [unauth, unauth, upgrade, upgrade, missing],
        ),
        (
            "GET",
            format!("/api/sessions/{done}/recording"),
            None,
            [unauth, unauth, ok, ok, missing],
        ),
        (
            "GET",
            format!("/api/sessions/{done}/trace"),
            None,
            [unauth, unauth, ok, ok, missing],
        ),
        (
            "POST",
            "/api/runs".into(),
            Some(run_body()),
            [unauth, unauth, accepted, accepted, accepted],
        ),
        (
            "GET",
            "/api/runs".into(),
            None,
            [unauth, unauth, ok, ok, ok],
        ),
        (
            "GET",
            format!("/api/runs/{run}"),
            None,
            [unauth, unauth, ok, ok, missing],
        ),
        (
            "DELETE",
            format!("/api/sessions/{done}"),
            None,
            [unauth, unauth, S::NO_CONTENT, forbidden, forbidden],
        ),
    ];
    let callers = [None, Some(BAD), Some(INES), Some(TOM), Some(ANN)];
    for (method, uri, body, expected) in rows {
        // The instructor goes last on DELETE so the others meet the session.
        let order: [usize; 5] = if method == "DELETE" {
            [0, 1, 3, 4, 2]
        } else {
            [0, 1, 2, 3, 4]
        };
        for k in order {
            let (status, value) = api.call(method, &uri, callers[k], body.clone()).await;
            assert_eq!(status, expected[k], "{method} {uri} as caller {k}: {value}");
            let code = value["error"]["code"].as_str();
            match status {
                S::UNAUTHORIZED => assert_eq!(code, Some("unauthorized")),
                S::FORBIDDEN => assert_eq!(code, Some("forbidden")),
                S::NOT_FOUND => assert_eq!(code, Some("not_found")),
                S::UPGRADE_REQUIRED => assert_eq!(code, Some("upgrade_required")),
                _ => {}
            }
        }
    }

    // Listings: trainees see only their own; the instructor sees all.
    let (_, ann_list) = api.call("GET", "/api/sessions", Some(ANN), None).await;
    assert!(
        ann_list
            .as_array()
            .is_some_and(|l| l.iter().all(|s| s["owner"] == "ann"))
    );
    let (_, all) = api.call("GET", "/api/sessions", Some(INES), None).await;
    let owners: Vec<&str> = all
        .as_array()
        .into_iter()
        .flatten()
        .filter_map(|s| s["owner"].as_str())
        .collect();
    assert!(owners.contains(&"tom") && owners.contains(&"ann") && owners.contains(&"ines"));
    // A trainee cannot create sessions for someone else.
    let (status, v) = api
        .call(
            "POST",
            "/api/sessions",
            Some(TOM),
            Some(json!({ "mode": "trainee", "trainee": "ann" })),
        )
        .await;
    assert_eq!(
        (status, v["error"]["code"].as_str()),
        (S::FORBIDDEN, Some("forbidden"))
    );
    // A live session cannot be deleted; the deleted one is gone.
    let (status, v) = api
        .call("DELETE", &format!("/api/sessions/{live}"), Some(INES), None)
        .await;
    assert_eq!(
        (status, v["error"]["code"].as_str()),
        (S::CONFLICT, Some("conflict"))
    );
    let (status, _) = api
        .call(
            "GET",
            &format!("/api/sessions/{done}/recording"),
            Some(INES),
            None,
        )
        .await;
    assert_eq!(status, S::NOT_FOUND);
    api.state.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_requests_have_stable_codes() {
    let api = Api::new("");
    let cases = [
        ("/api/sessions/not-an-id", S400, "invalid_id"),
        (
            "/api/sessions/0A0B0C0D-0000-4000-8000-000000000000",
            S400,
            "invalid_id",
        ),
        (
            "/api/sessions/0a0b0c0d-0000-4000-8000-000000000000",
            S404,
            "not_found",
        ),
        ("/api/sessions?since=yesterday", S400, "bad_request"),
        ("/api/nowhere", S404, "not_found"),
    ];
    for (uri, status, code) in cases {
        let (s, v) = api.call("GET", uri, Some(INES), None).await;
        assert_eq!(
            (s, v["error"]["code"].as_str()),
            (status, Some(code)),
            "{uri}"
        );
    }
    let posts = [
        (json!({ "mode": "flying" }), "bad_request"),
        (
            json!({ "mode": "trainee", "course": "moon" }),
            "bad_request",
        ),
        (json!({ "mode": "trainee", "expert": "cnn" }), "bad_request"),
        (
            json!({ "mode": "autopilot", "speed": { "kind": "constant", "kmh": -5 } }),
            "bad_request",
        ),
        (
            json!({ "mode": "trainee", "guidance": { "mode": "fixed", "authority": 3 } }),
            "bad_request",
        ),
        (json!({ "mode": "trainee", "surprise": 1 }), "bad_request"),
    ];
    for (body, code) in posts {
        let (s, v) = api
            .call("POST", "/api/sessions", Some(INES), Some(body.clone()))
            .await;
        assert_eq!(
            (s, v["error"]["code"].as_str()),
            (S400, Some(code)),
            "{body}"
        );
    }
    let huge = json!({ "mode": "trainee", "trainee": "x".repeat(300 * 1024) });
    let (s, v) = api
        .call("POST", "/api/sessions", Some(INES), Some(huge))
        .await;
    assert_eq!(
        (s, v["error"]["code"].as_str()),
        (StatusCode::PAYLOAD_TOO_LARGE, Some("payload_too_large"))
    );
    let (s, v) = api
        .call(
            "POST",
            "/api/runs",
            Some(INES),
            Some(json!({ "trials": 0, "mode": "demo" })),
        )
        .await;
    assert_eq!(
        (s, v["error"]["code"].as_str()),
        (S400, Some("bad_request"))
    );
}

const S400: StatusCode = StatusCode::BAD_REQUEST;
const S404: StatusCode = StatusCode::NOT_FOUND;

/// The expert's path of a finished session: d1 on the same course at the
/// same speed, from the start pose past the finish line, on the road; as
/// private as the session.
#[tokio::test]
async fn the_expert_path_of_a_session_runs_its_course() {
    let api = Api::new("");
    let (_, session) = finished_run(&api, TOM).await;
    let uri = format!("/api/sessions/{session}/expert-path");
    let (status, path) = api.call("GET", &uri, Some(TOM), None).await;
    assert_eq!(status, StatusCode::OK, "{path}");
    assert_eq!(path["expert"], "d1");
    assert_eq!(path["speed"], json!({ "kind": "constant", "kmh": 50.0 }));
    let course =
        drivecoach::sim::course::Course::default_slalom().unwrap_or_else(|e| panic!("{e}"));
    let points = path["points"].as_array().cloned().unwrap_or_default();
    let xy = |p: &Value| {
        (
            p["x_m"].as_f64().unwrap_or(f64::NAN),
            p["y_m"].as_f64().unwrap_or(f64::NAN),
        )
    };
    assert_eq!(
        points.first().map(xy),
        Some((course.start.x_m, course.start.y_m))
    );
    let (x_end, _) = points.last().map(xy).unwrap_or_default();
    // The last tick starts within one tick (50 km/h: 0.46 m) of the line.
    assert!(x_end > course.finish_x_m - 0.5, "{x_end}");
    assert!(
        points
            .iter()
            .map(xy)
            .all(|(_, y)| y > course.road.y_min_m && y < course.road.y_max_m)
    );
    let (status, _) = api.call("GET", &uri, Some(ANN), None).await;
    assert_eq!(status, StatusCode::NOT_FOUND);
}
