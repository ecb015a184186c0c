//! Training programs through the API, in-process: who may define and
//! enrol, the next step a trainee is offered and drives, the dashboard's
//! comparison, the retention gap. Finished runs are put in the index as a
//! finished session would leave them (the browser test drives real ones).

mod common;

use axum::http::StatusCode;
use common::{ANN, Api, INES, TOM};
use drivecoach::api::index::{ProgramStep, SessionRow};
use drivecoach::api::settings::SessionSettings;
use drivecoach::recording::store::SessionId;
use drivecoach::session::machine::SessionState;
use drivecoach::session::messages::SummaryRecord;
use drivecoach::session::spec::{Mode, SpeedSpec};
use drivecoach::session::verdict::{Assistance, Verdict};
use serde_json::{Value, json};

fn program() -> Value {
    json!({
        "name": "short",
        "steps": [
            { "kind": "baseline", "runs": 1, "courses": ["iso3888-2"], "speed": { "kind": "constant", "kmh": 50 } },
            { "kind": "training", "runs": 2, "courses": ["slalom", "iso3888-2"], "speed": { "kind": "constant", "kmh": 40 }, "guidance": { "mode": "fading" } },
            { "kind": "post_test", "runs": 1, "courses": ["iso3888-2"], "speed": { "kind": "constant", "kmh": 50 } },
            { "kind": "retention", "runs": 1, "courses": ["iso3888-2"], "speed": { "kind": "constant", "kmh": 50 }, "gap_hours": 24 }
        ]
    })
}

/// A finished run of `step`, as the end of a live session records it.
fn finished(
    trainee: &str,
    program: SessionId,
    step: usize,
    passed: bool,
    cones: u32,
) -> SessionRow {
    SessionRow {
        id: SessionId::new(),
        owner: trainee.into(),
        trainee: trainee.into(),
        mode: Mode::Trainee,
        course: "iso3888-2".into(),
        created_at_ms: drivecoach::api::sessions::now_ms(),
        state: SessionState::Finished,
        settings: SessionSettings {
            mode: Mode::Trainee,
            course: "iso3888-2".into(),
            expert: None,
            driver: None,
            guidance: Default::default(),
            speed: SpeedSpec::Constant { kmh: 50.0 },
            seed: 1,
            trial: None,
            wheel: Default::default(),
        },
        summary: Some(SummaryRecord {
            completed: true,
            verdict: Some(Verdict {
                passed,
                completed: true,
                reasons: Vec::new(),
                omitted: 0,
            }),
            assistance: Some(Assistance {
                hands_off_s: 0.0,
                guidance_work_share: 0.1,
                assisted: false,
            }),
            score: Some(if passed { 90 } else { 30 }),
            ticks: 300,
            duration_s: 10.0,
            cones_hit: cones,
            sets_entered: 0,
            off_road_ticks: 0,
            speed_min_mps: 13.0,
            speed_max_mps: 14.0,
            peak_wheel_angle_rad: 0.4,
            peak_lateral_accel_mps2: 3.0,
            metrics: [("rms_error_vs_expert_deg".to_owned(), f64::from(cones))].into(),
        }),
        run_id: None,
        recording_bytes: Some(1000),
        program: Some(ProgramStep {
            program_id: program,
            step,
        }),
    }
}

async fn created_program(api: &Api) -> String {
    let (status, body) = api
        .call("POST", "/api/programs", Some(INES), Some(program()))
        .await;
    assert_eq!(status, StatusCode::CREATED, "{body}");
    body["id"].as_str().unwrap_or_default().to_owned()
}

#[tokio::test]
async fn instructors_define_and_enrol_trainees_see_their_own() {
    let api = Api::new("");
    let a = api
        .answer("POST", "/api/programs", Some(TOM), Some(program()))
        .await;
    assert_eq!(
        (a.status, a.code()),
        (StatusCode::FORBIDDEN, Some("forbidden"))
    );
    let mut bad = program();
    bad["steps"][0]["guidance"] = json!({ "mode": "fixed" });
    let a = api
        .answer("POST", "/api/programs", Some(INES), Some(bad))
        .await;
    assert_eq!(a.status, StatusCode::BAD_REQUEST);
    let msg = a.message();
    assert!(
        msg.contains("step 1 (baseline)") && msg.contains("no guidance"),
        "{msg}"
    );
    let id = created_program(&api).await;
    let uri = format!("/api/programs/{id}/enrolments");
    let (s, _) = api
        .call("POST", &uri, Some(TOM), Some(json!({ "trainee": "tom" })))
        .await;
    assert_eq!(s, StatusCode::FORBIDDEN);
    let (s, body) = api
        .call("POST", &uri, Some(INES), Some(json!({ "trainee": "tom" })))
        .await;
    assert_eq!(
        (s, &body["trainees"]),
        (StatusCode::CREATED, &json!(["tom"]))
    );
    let (s, _) = api
        .call("POST", &uri, Some(INES), Some(json!({ "trainee": "tom" })))
        .await;
    assert_eq!(s, StatusCode::OK);
    // Tom sees it; Ann, not enrolled, does not.
    let (_, list) = api.call("GET", "/api/programs", Some(TOM), None).await;
    assert_eq!(list.as_array().map(Vec::len), Some(1));
    let (_, list) = api.call("GET", "/api/programs", Some(ANN), None).await;
    assert_eq!(list, json!([]));
    let (s, _) = api
        .call("GET", &format!("/api/programs/{id}"), Some(ANN), None)
        .await;
    assert_eq!(s, StatusCode::NOT_FOUND);
    let (s, schema) = api
        .call("GET", "/api/programs/schema", Some(TOM), None)
        .await;
    assert_eq!(s, StatusCode::OK);
    assert_eq!(schema["title"], "drivecoach training program");
    // Ann cannot drive Tom's program.
    let a = api
        .answer(
            "POST",
            "/api/sessions",
            Some(ANN),
            Some(json!({ "mode": "trainee", "program": id })),
        )
        .await;
    assert_eq!(a.status, StatusCode::CONFLICT, "{}", a.body);
}

#[tokio::test]
async fn the_next_step_is_driven_then_counted_and_compared() {
    let api = Api::new("");
    let id = created_program(&api).await;
    let pid = SessionId::parse(&id).unwrap_or_else(|e| panic!("{e}"));
    let uri = format!("/api/programs/{id}/enrolments");
    for t in ["tom", "ann"] {
        api.call("POST", &uri, Some(INES), Some(json!({ "trainee": t })))
            .await;
    }
    let (_, next) = api.call("GET", "/api/programs/next", Some(TOM), None).await;
    let n = &next[0]["next"];
    assert_eq!(
        (&n["kind"], &n["step"], &n["course"]),
        (&json!("baseline"), &json!(0), &json!("iso3888-2"))
    );
    assert_eq!(n["guidance"]["mode"], "off");
    // A session for the step takes its course, speed and guidance.
    let body = json!({ "mode": "trainee", "program": id, "expert": "d1" });
    let (s, created) = api
        .call("POST", "/api/sessions", Some(TOM), Some(body))
        .await;
    assert_eq!(s, StatusCode::CREATED, "{created}");
    let session = &created["session"];
    assert_eq!(session["course"], "iso3888-2");
    assert_eq!(session["guidance"], "off");
    assert_eq!(
        session["settings"]["speed"],
        json!({ "kind": "constant", "kmh": 50.0 })
    );
    assert_eq!(session["program"], json!({ "program_id": id, "step": 0 }));
    let extra = json!({ "mode": "trainee", "program": id, "course": "slalom" });
    let a = api
        .answer("POST", "/api/sessions", Some(TOM), Some(extra))
        .await;
    assert_eq!(a.status, StatusCode::BAD_REQUEST);
    // Finished runs: Tom baseline (fail, 4 cones), 2 training, post (pass);
    // Ann baseline (fail, 2 cones).
    let index = &api.state.index;
    let put = |r: SessionRow| index.put(&r).unwrap_or_else(|e| panic!("{e}"));
    put(finished("tom", pid, 0, false, 4));
    let (_, next) = api.call("GET", "/api/programs/next", Some(TOM), None).await;
    assert_eq!(
        (&next[0]["next"]["kind"], &next[0]["next"]["course"]),
        (&json!("training"), &json!("slalom"))
    );
    assert_eq!(next[0]["next"]["guidance"]["mode"], "fading");
    put(finished("tom", pid, 1, true, 0));
    let (_, next) = api.call("GET", "/api/programs/next", Some(TOM), None).await;
    assert_eq!(
        (&next[0]["next"]["run"], &next[0]["next"]["course"]),
        (&json!(1), &json!("iso3888-2"))
    );
    put(finished("tom", pid, 1, true, 0));
    put(finished("tom", pid, 2, true, 0));
    put(finished("ann", pid, 0, false, 2));
    // Retention opens 24 h after the post-test.
    let (_, next) = api.call("GET", "/api/programs/next", Some(TOM), None).await;
    assert_eq!(next[0]["next"]["kind"], "retention");
    assert!(next[0]["next"]["available_at"].is_string());
    let a = api
        .answer(
            "POST",
            "/api/sessions",
            Some(TOM),
            Some(json!({ "mode": "trainee", "program": id })),
        )
        .await;
    assert_eq!(a.status, StatusCode::CONFLICT);
    assert!(a.message().contains("opens at"), "{}", a.body);
    // The dashboard.
    let (s, p) = api
        .call(
            "GET",
            &format!("/api/programs/{id}/progress"),
            Some(INES),
            None,
        )
        .await;
    assert_eq!(s, StatusCode::OK, "{p}");
    let tom = &p["trainees"][0];
    assert_eq!(tom["trainee"], "tom");
    let done: Vec<&Value> = tom["steps"]
        .as_array()
        .map(|s| s.iter().map(|s| &s["done"]).collect())
        .unwrap_or_default();
    assert_eq!(done, [&json!(1), &json!(2), &json!(1), &json!(0)]);
    assert_eq!(tom["comparison"]["baseline"]["cones_hit"], 4.0);
    assert_eq!(tom["comparison"]["post_test"]["pass_rate"], 1.0);
    assert_eq!(tom["comparison"]["retention"], Value::Null);
    // Group baseline over Tom (4 cones) and Ann (2): mean 3, n 2,
    // half-width t(1) · s/√2 = 12.706 · √2/√2; the low end clipped at 0.
    let g = &p["group"]["baseline"]["cones_hit"];
    assert_eq!(
        (&g["mean"], &g["n"], &g["lo"]),
        (&json!(3.0), &json!(2), &json!(0.0))
    );
    let hi = g["hi"].as_f64().unwrap_or_default();
    assert!((hi - (3.0 + 12.706)).abs() < 1e-3, "{g}");
    // A trainee sees itself only, without the group.
    let (_, p) = api
        .call(
            "GET",
            &format!("/api/programs/{id}/progress"),
            Some(ANN),
            None,
        )
        .await;
    assert_eq!(p["trainees"].as_array().map(Vec::len), Some(1));
    assert_eq!(p["group"], Value::Null);
}

#[tokio::test]
async fn progress_curves_split_by_context_and_skip_assisted_bests() {
    let api = Api::new("");
    let pid = SessionId::new();
    let mut assisted = finished("tom", pid, 0, true, 0);
    assisted.program = None;
    if let Some(s) = assisted.summary.as_mut() {
        s.score = Some(99);
        s.assistance = Some(Assistance {
            hands_off_s: 20.0,
            guidance_work_share: 1.0,
            assisted: true,
        });
    }
    let mut plain = finished("tom", pid, 0, true, 0);
    plain.program = None;
    plain.created_at_ms += 1;
    for r in [&assisted, &plain] {
        api.state.index.put(r).unwrap_or_else(|e| panic!("{e}"));
    }
    let (s, p) = api.call("GET", "/api/progress", Some(TOM), None).await;
    assert_eq!(s, StatusCode::OK, "{p}");
    let series = &p["series"][0];
    assert_eq!(
        (&series["course"], &series["speed_band"]),
        (&json!("iso3888-2"), &json!("45–60"))
    );
    assert_eq!(series["points"].as_array().map(Vec::len), Some(2));
    assert_eq!(series["best_session_id"], json!(plain.id.to_string()));
    let (s, _) = api
        .call("GET", "/api/progress?trainee=ann", Some(TOM), None)
        .await;
    assert_eq!(s, StatusCode::FORBIDDEN);
    // The list filters.
    let (_, list) = api
        .call("GET", "/api/sessions?assisted=true", Some(INES), None)
        .await;
    assert_eq!(list.as_array().map(Vec::len), Some(1));
    let (_, list) = api
        .call(
            "GET",
            "/api/sessions?course=iso3888-2&guidance=fixed&passed=true",
            Some(INES),
            None,
        )
        .await;
    assert_eq!(list.as_array().map(Vec::len), Some(2));
    let (_, list) = api
        .call("GET", "/api/sessions?guidance=off", Some(INES), None)
        .await;
    assert_eq!(list, json!([]));
}

/// A study is a run kind: simulated learners through a program, the result
/// in the run's document, the same as `drivecoach study` computes.
#[tokio::test]
async fn a_study_runs_as_a_run_kind() {
    let api = Api::new("");
    let tiny = json!({
        "name": "tiny",
        "steps": [
            { "kind": "baseline", "runs": 1, "courses": ["slalom"], "speed": { "kind": "constant", "kmh": 40 } },
            { "kind": "training", "runs": 1, "courses": ["slalom"], "speed": { "kind": "constant", "kmh": 40 } },
            { "kind": "post_test", "runs": 1, "courses": ["slalom"], "speed": { "kind": "constant", "kmh": 40 } }
        ]
    });
    let body =
        json!({ "kind": "study", "learners": 2, "seed": 4, "expert": "d1", "program": tiny });
    let (s, started) = api
        .call("POST", "/api/runs", Some(INES), Some(body.clone()))
        .await;
    assert_eq!(s, StatusCode::ACCEPTED, "{started}");
    let id = started["id"].as_str().unwrap_or_default().to_owned();
    let mut run = Value::Null;
    for _ in 0..600 {
        run = api
            .call("GET", &format!("/api/runs/{id}"), Some(INES), None)
            .await
            .1;
        if run["status"] != "running" {
            break;
        }
        tokio::time::sleep(std::time::Duration::from_millis(50)).await;
    }
    assert_eq!(run["status"], "done", "{run}");
    let study = &run["study"];
    assert_eq!(study["program"], "tiny");
    // 3 groups × 2 learners × 3 runs.
    assert_eq!(
        (&study["runs"], &run["trials_done"]),
        (&json!(18), &json!(18))
    );
    let groups: Vec<&Value> = study["groups"]
        .as_array()
        .map(|g| g.iter().map(|g| &g["guidance"]).collect())
        .unwrap_or_default();
    assert_eq!(groups, [&json!("off"), &json!("fixed"), &json!("fading")]);
    assert_eq!(run["request"]["kind"], "study");
    // The CLI's answer for the same request is the API's.
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let file = dir.path().join("tiny.json");
    std::fs::write(&file, body["program"].to_string()).unwrap_or_else(|e| panic!("{e}"));
    let bin = env!("CARGO_BIN_EXE_drivecoach");
    let out = std::process::Command::new(bin)
        .args([
            "study",
            "--learners",
            "2",
            "--seed",
            "4",
            "--expert",
            "d1",
            "--json",
            "--program",
        ])
        .arg(&file)
        .output()
        .unwrap_or_else(|e| panic!("{e}"));
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let cli: Value = serde_json::from_slice(&out.stdout).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(&cli, study);
    // Refusals name what is wrong.
    let a = api
        .answer(
            "POST",
            "/api/runs",
            Some(INES),
            Some(json!({ "kind": "study", "learners": 0 })),
        )
        .await;
    assert_eq!(a.status, StatusCode::BAD_REQUEST);
    assert!(a.message().contains("learners"), "{}", a.body);
    let a = api
        .answer(
            "POST",
            "/api/runs",
            Some(INES),
            Some(json!({ "kind": "race", "learners": 2 })),
        )
        .await;
    assert_eq!(a.status, StatusCode::BAD_REQUEST);
    assert!(a.message().contains("study:"), "{}", a.body);
}
