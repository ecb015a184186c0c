//! The live session loop with paused tokio time (no network, no real
//! clock): watchdog thresholds, braking to a stop, disconnect and
//! reconnect within the grace period, grace expiry, and the WebSocket
//! logic driven through plain channels.

use std::sync::Arc;
use std::time::Duration;

use drivecoach::api::index::Index;
use drivecoach::api::live::{Ended, LiveSession, Notice, Shell};
use drivecoach::api::metrics::Metrics;
use drivecoach::api::protocol::{ControlCommand, ServerMsg, SessionState};
use drivecoach::api::settings::CreateSession;
use drivecoach::api::slots::Slots;
use drivecoach::api::ws::{ConnRole, WsIn, WsOut, serve_connection};
use drivecoach::recording::reader::read_topic;
use drivecoach::recording::store::{SessionId, Store};
use drivecoach::recording::writer::RecordingWriter;
use drivecoach::session::live::DriverInput;
use drivecoach::session::machine::{Command as LoopCmd, LiveMachine};
use drivecoach::session::messages::{Event, topics};
use drivecoach::session::spec::{ExpertChoice, Mode, SpeedSpec};
use drivecoach::session::watchdog::WatchdogConfig;
use tokio::sync::{broadcast, mpsc};
use tokio::task::JoinHandle;
use tokio::time::Instant;

struct Rig {
    live: Arc<LiveSession>,
    task: JoinHandle<Ended>,
    store: Store,
    id: SessionId,
    _dir: tempfile::TempDir,
}

fn rig(initial_speed_mps: f64) -> Rig {
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let store = Store::open(dir.path()).unwrap_or_else(|e| panic!("{e}"));
    let index = Index::in_memory().unwrap_or_else(|e| panic!("{e}"));
    let metrics = Arc::new(Metrics::new());
    let req = CreateSession {
        mode: Mode::Trainee,
        trainee: None,
        course: None,
        guidance: None,
        speed: Some(SpeedSpec::Pedals { initial_speed_mps }),
        expert: Some(ExpertChoice::D1),
        driver: None,
        seed: Some(7),
        program: None,
        wheel: None,
    };
    let parsed = req
        .parse("tess", false)
        .unwrap_or_else(|e| panic!("parse: {e}"));
    let session = parsed.spec.build(None).unwrap_or_else(|e| panic!("{e}"));
    let id = SessionId::new();
    let writer = RecordingWriter::start(
        &store,
        id,
        &session.meta(),
        metrics.recording_dropped.clone(),
    )
    .unwrap_or_else(|e| panic!("writer: {e}"));
    let machine = LiveMachine::new(session, WatchdogConfig::default(), Duration::ZERO);
    let geometry =
        drivecoach::session::messages::Geometry::of(&parsed.spec.course, &parsed.spec.plant);
    let (live, channels) = LiveSession::new(id, "tess".into(), geometry, parsed.spec.wheel);
    let origin = Instant::now();
    let shell = Shell::new(
        id,
        machine,
        writer,
        channels,
        index,
        Arc::clone(&metrics),
        origin,
    );
    let slots = Slots::new(1, metrics);
    let (done, ended) = tokio::sync::oneshot::channel();
    slots.add(
        shell,
        Box::new(move |e| {
            let _ = done.send(e);
        }),
    );
    let task = tokio::spawn(async move {
        let _slots = slots;
        ended.await.unwrap_or_else(|e| panic!("{e}"))
    });
    Rig {
        live,
        task,
        store,
        id,
        _dir: dir,
    }
}

fn input() -> LoopCmd {
    LoopCmd::Input(DriverInput::new(Some(0.05), 0.3, 0.0).unwrap_or_else(|e| panic!("{e}")))
}

/// Feed input at 30 Hz for `d`.
async fn drive_for(live: &LiveSession, d: Duration) {
    let end = Instant::now() + d;
    while Instant::now() < end {
        live.send(input()).await;
        tokio::time::sleep(Duration::from_millis(33)).await;
    }
}

/// The next status notice and when it came.
async fn next_status(rx: &mut broadcast::Receiver<Notice>) -> (String, String, Instant) {
    loop {
        let n = rx.recv().await.unwrap_or_else(|e| panic!("notices: {e}"));
        if let Ok(ServerMsg::Status {
            session_state,
            reason,
            ..
        }) = serde_json::from_str::<ServerMsg>(&n.0)
        {
            return (session_state.name().to_owned(), reason, Instant::now());
        }
    }
}

fn speed(live: &LiveSession) -> f64 {
    let snap = live.frames().borrow().clone();
    let frame = snap.frame.unwrap_or_else(|| panic!("no frame yet"));
    match serde_json::from_str::<ServerMsg>(&frame) {
        Ok(ServerMsg::State { tick, .. }) => tick.car.speed_mps,
        other => panic!("not a state frame: {other:?}"),
    }
}

fn watchdog_events(store: &Store, id: SessionId) -> Vec<String> {
    let path = store
        .local_copy(id)
        .unwrap_or_else(|e| panic!("{e}"))
        .unwrap_or_else(|| panic!("no finished recording"));
    let events: Vec<Event> = read_topic(&path, topics::EVENT).unwrap_or_else(|e| panic!("{e}"));
    events
        .into_iter()
        .filter_map(|e| match e {
            Event::Watchdog { state } => Some(state),
            _ => None,
        })
        .collect()
}

#[tokio::test(start_paused = true)]
async fn silence_goes_stale_at_100_ms_then_pauses_and_brakes_at_500_ms() {
    let r = rig(8.0);
    let mut notices = r.live.notices();
    r.live.send(LoopCmd::DriverJoined).await;
    r.live.send(LoopCmd::Control(ControlCommand::Start)).await;
    assert_eq!(next_status(&mut notices).await.1, "start");
    drive_for(&r.live, Duration::from_secs(2)).await;
    r.live.send(input()).await;
    let silent_from = Instant::now();

    let (state, reason, at) = next_status(&mut notices).await;
    let stale_after = at - silent_from;
    assert_eq!((state.as_str(), reason.as_str()), ("running", "stale"));
    // Polled each 33.3 ms tick: the first tick at or after 100 ms.
    assert!(
        stale_after >= Duration::from_millis(100) && stale_after < Duration::from_millis(134),
        "{stale_after:?}"
    );

    let (state, reason, at) = next_status(&mut notices).await;
    let paused_after = at - silent_from;
    assert_eq!((state.as_str(), reason.as_str()), ("paused", "watchdog"));
    assert!(
        paused_after >= Duration::from_millis(500) && paused_after < Duration::from_millis(534),
        "{paused_after:?}"
    );
    assert_eq!(r.live.state(), SessionState::Paused);

    // Braking to a stop, then the simulation freezes.
    let moving = speed(&r.live);
    assert!(moving > 1.0, "still rolling when paused: {moving}");
    tokio::time::sleep(Duration::from_secs(5)).await;
    // A record holds the state at the start of its tick: the last one is
    // less than one tick of full braking (8 m/s² / 30 Hz) from standstill.
    let stopped = speed(&r.live);
    assert!(stopped.abs() < 8.0 / 30.0 + 0.05, "{stopped}");
    let frozen = r.live.frames().borrow().frame.clone();
    tokio::time::sleep(Duration::from_secs(1)).await;
    assert_eq!(
        r.live.frames().borrow().frame,
        frozen,
        "no ticks while stopped and paused"
    );

    // Input again resumes.
    r.live.send(input()).await;
    let (state, reason, _) = next_status(&mut notices).await;
    assert_eq!((state.as_str(), reason.as_str()), ("running", "resumed"));
    r.live.send(LoopCmd::Control(ControlCommand::Finish)).await;
    let ended = r.task.await.unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(ended.state, SessionState::Finished);
    assert_eq!(
        watchdog_events(&r.store, r.id),
        ["stale", "paused", "resumed"]
    );
}

#[tokio::test(start_paused = true)]
async fn disconnect_pauses_reconnect_within_grace_resumes_and_grace_expiry_aborts() {
    let r = rig(5.0);
    let mut notices = r.live.notices();
    r.live.send(LoopCmd::DriverJoined).await;
    r.live.send(LoopCmd::Control(ControlCommand::Start)).await;
    next_status(&mut notices).await;
    drive_for(&r.live, Duration::from_secs(1)).await;

    r.live.send(LoopCmd::DriverLeft).await;
    let (state, reason, _) = next_status(&mut notices).await;
    assert_eq!(
        (state.as_str(), reason.as_str()),
        ("paused", "disconnected")
    );
    tokio::time::sleep(Duration::from_secs(29)).await;
    assert_eq!(
        r.live.state(),
        SessionState::Paused,
        "still within the 30 s grace"
    );
    r.live.send(LoopCmd::DriverJoined).await;
    let (state, reason, _) = next_status(&mut notices).await;
    assert_eq!((state.as_str(), reason.as_str()), ("running", "resumed"));
    drive_for(&r.live, Duration::from_millis(500)).await;

    r.live.send(LoopCmd::DriverLeft).await;
    let left = Instant::now();
    next_status(&mut notices).await;
    let (state, reason, at) = next_status(&mut notices).await;
    assert_eq!(
        (state.as_str(), reason.as_str()),
        ("aborted", "grace_expired")
    );
    let waited = at - left;
    assert!(
        waited >= Duration::from_secs(30) && waited < Duration::from_millis(30_100),
        "{waited:?}"
    );
    let ended = r.task.await.unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(ended.state, SessionState::Aborted);
    assert!(ended.recording_bytes.is_some_and(|b| b > 0));
    assert_eq!(
        watchdog_events(&r.store, r.id),
        ["disconnected", "resumed", "disconnected", "grace_expired"]
    );
}

type Out = mpsc::UnboundedReceiver<WsOut>;

fn channel_socket() -> (
    impl futures_util::Sink<WsOut, Error = String> + Unpin,
    Out,
    mpsc::UnboundedSender<WsIn>,
    impl futures_util::Stream<Item = Result<WsIn, String>> + Unpin,
) {
    let (out_tx, out_rx) = mpsc::unbounded_channel::<WsOut>();
    let sink = Box::pin(futures_util::sink::unfold(
        out_tx,
        |tx, item: WsOut| async move {
            tx.send(item).map_err(|e| e.to_string())?;
            Ok::<_, String>(tx)
        },
    ));
    let (in_tx, in_rx) = mpsc::unbounded_channel::<WsIn>();
    let stream = Box::pin(futures_util::stream::unfold(in_rx, |mut rx| async move {
        rx.recv().await.map(|m| (Ok::<_, String>(m), rx))
    }));
    (sink, out_rx, in_tx, stream)
}

async fn next_json(out: &mut Out) -> serde_json::Value {
    match out.recv().await {
        Some(WsOut::Text(t)) => serde_json::from_str(&t).unwrap_or_default(),
        other => panic!("expected a text frame, got {other:?}"),
    }
}

#[tokio::test(start_paused = true)]
async fn websocket_logic_over_channels() {
    let r = rig(3.0);
    let metrics = Metrics::new();
    let (sink, mut out, to_server, stream) = channel_socket();
    assert!(r.live.claim_driver());
    let live = Arc::clone(&r.live);
    let driver = tokio::spawn(async move {
        serve_connection(live, ConnRole::Driver, sink, stream, &metrics).await;
    });
    let hello = next_json(&mut out).await;
    assert_eq!(
        (hello["type"].as_str(), hello["role"].as_str()),
        (Some("status"), Some("driver"))
    );

    let send = |t: &str| {
        to_server
            .send(WsIn::Text(t.to_owned()))
            .map_err(|e| e.to_string())
    };
    send(r#"{"type":"control","command":"start"}"#).ok();
    for bad in ["{", r#"{"type":"nope"}"#, r#"{"type":"input","brake":2}"#] {
        send(bad).ok();
    }
    to_server.send(WsIn::Binary(10)).ok();
    let mut codes = Vec::new();
    let mut states = 0;
    while codes.len() < 4 {
        let v = next_json(&mut out).await;
        match v["type"].as_str() {
            Some("error") => codes.push(v["code"].as_str().unwrap_or_default().to_owned()),
            Some("state") => states += 1,
            _ => {}
        }
    }
    assert_eq!(
        codes,
        ["bad_message", "bad_message", "bad_value", "bad_message"]
    );
    // A viewer cannot steer.
    let (vsink, mut vout, vin, vstream) = channel_socket();
    let live = Arc::clone(&r.live);
    let viewer = tokio::spawn(async move {
        serve_connection(live, ConnRole::Viewer, vsink, vstream, &Metrics::new()).await;
    });
    let hello = next_json(&mut vout).await;
    assert_eq!(hello["role"].as_str(), Some("viewer"));
    vin.send(WsIn::Text(r#"{"type":"input","throttle":1}"#.into()))
        .ok();
    loop {
        let v = next_json(&mut vout).await;
        if v["type"] == "error" {
            assert_eq!(v["code"].as_str(), Some("read_only"));
            break;
        }
    }
    // The session kept ticking and ends cleanly; both sockets get a close.
    while states < 10 {
        if next_json(&mut out).await["type"] == "state" {
            states += 1;
        }
    }
    send(r#"{"type":"control","command":"finish"}"#).ok();
    let mut closed = None;
    while let Some(m) = out.recv().await {
        if let WsOut::Close(code, reason) = m {
            closed = Some((code, reason));
        }
    }
    let (code, reason) = closed.unwrap_or_else(|| panic!("no close frame"));
    assert_eq!(code, 1000);
    assert!(reason.contains("finished"), "{reason}");
    driver.await.ok();
    viewer.await.ok();
    r.task.await.ok();
}
