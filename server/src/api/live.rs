//! A live session's shell around its [`LiveMachine`]: the handle
//! connections use (commands in through a queue; the latest state frame
//! out through a `watch`, so a slow viewer skips frames and never slows the
//! session; ordered notices through a `broadcast`), the recording writer,
//! the Prometheus counters and the log. It turns each [`Output`] into I/O:
//! a tick is encoded once and the same JSON goes to the clients' frame and
//! to the recording. The clock that ticks it is its slot's (`slots`).

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use axum::extract::ws::Utf8Bytes;
use tokio::sync::{broadcast, mpsc, watch};
use tokio::time::Instant;

use super::index::Index;
use super::metrics::Metrics;
use super::protocol::ServerMsg;
use crate::expert::SpeedRange;
use crate::guidance::GuidanceStream;
use crate::recording::store::SessionId;
use crate::recording::writer::RecordingWriter;
use crate::session::machine::{Command, LiveMachine, Output, SessionState};
use crate::session::messages::{Geometry, SummaryRecord};
use crate::sim::time::TICK_DT_S;
use crate::sim::wheel::WheelSource;

/// Something the loop tells connected clients, encoded once (status
/// changes in order; these are never skipped, unlike state frames).
#[derive(Debug, Clone)]
pub struct Notice(pub Utf8Bytes);

/// Encode a server message. Our own message types always serialise
/// (floats in them are finite by construction); should one ever fail, the
/// client gets an error frame and the fault is logged.
pub fn encode(msg: &ServerMsg) -> Utf8Bytes {
    match serde_json::to_string(msg) {
        Ok(s) => s.into(),
        Err(e) => {
            tracing::error!("encoding a server message: {e}");
            Utf8Bytes::from_static(
                r#"{"type":"error","code":"internal","message":"internal error"}"#,
            )
        }
    }
}

/// The control period.
pub const TICK_PERIOD: Duration = Duration::from_nanos((TICK_DT_S * 1e9) as u64);

/// Commands queued per session: a few ticks of input at any sane rate.
/// A client flooding inputs beyond this loses the excess (latest wins
/// anyway at the next tick).
pub const COMMAND_QUEUE: usize = 64;

/// Notices buffered per session for slow clients (a client further behind
/// skips the oldest).
pub const NOTICE_QUEUE: usize = 32;

/// What the session looks like now (for connections and `GET`).
#[derive(Debug, Clone)]
pub struct Snapshot {
    /// Lifecycle state.
    pub state: SessionState,
    /// The latest state frame, encoded once for every receiver.
    pub frame: Option<Utf8Bytes>,
    /// Why the session ended, once it has.
    pub ended: Option<&'static str>,
}

/// The handle of a live session, shared by the hub and its connections.
#[derive(Debug)]
pub struct LiveSession {
    /// Id.
    pub id: SessionId,
    /// Owner.
    pub owner: String,
    /// What clients draw (sent on connect).
    pub geometry: Arc<Geometry>,
    /// The simulated wheel or a physical one: which angle the driver sends.
    pub wheel: WheelSource,
    cmd: mpsc::Sender<Command>,
    snapshot: watch::Receiver<Snapshot>,
    notices: broadcast::Sender<Notice>,
    driver: AtomicBool,
}

/// The loop's ends of the channels.
#[derive(Debug)]
pub struct LoopChannels {
    cmd: mpsc::Receiver<Command>,
    snapshot: watch::Sender<Snapshot>,
    notices: broadcast::Sender<Notice>,
}

impl LiveSession {
    /// A handle and the channels of its loop.
    pub fn new(
        id: SessionId,
        owner: String,
        geometry: Geometry,
        wheel: WheelSource,
    ) -> (Arc<Self>, LoopChannels) {
        let (cmd_tx, cmd_rx) = mpsc::channel(COMMAND_QUEUE);
        let (snap_tx, snap_rx) = watch::channel(Snapshot {
            state: SessionState::Created,
            frame: None,
            ended: None,
        });
        let (notice_tx, _) = broadcast::channel(NOTICE_QUEUE);
        let live = Arc::new(Self {
            id,
            owner,
            geometry: Arc::new(geometry),
            wheel,
            cmd: cmd_tx,
            snapshot: snap_rx,
            notices: notice_tx.clone(),
            driver: AtomicBool::new(false),
        });
        let channels = LoopChannels {
            cmd: cmd_rx,
            snapshot: snap_tx,
            notices: notice_tx,
        };
        (live, channels)
    }

    /// The state now.
    pub fn state(&self) -> SessionState {
        self.snapshot.borrow().state
    }

    /// A receiver of the latest frame.
    pub fn frames(&self) -> watch::Receiver<Snapshot> {
        self.snapshot.clone()
    }

    /// A receiver of notices from now on.
    pub fn notices(&self) -> broadcast::Receiver<Notice> {
        self.notices.subscribe()
    }

    /// Take the driver's seat; `false` if someone holds it.
    pub fn claim_driver(&self) -> bool {
        self.driver
            .compare_exchange(false, true, Ordering::AcqRel, Ordering::Acquire)
            .is_ok()
    }

    /// Leave the driver's seat.
    pub fn release_driver(&self) {
        self.driver.store(false, Ordering::Release);
    }

    /// Queue a command without waiting; `false` if the queue is full or the
    /// loop is gone.
    pub fn try_send(&self, cmd: Command) -> bool {
        self.cmd.try_send(cmd).is_ok()
    }

    /// Queue a command, waiting for room; `false` if the loop is gone.
    pub async fn send(&self, cmd: Command) -> bool {
        self.cmd.send(cmd).await.is_ok()
    }
}

/// How a loop ended.
#[derive(Debug, Clone)]
pub struct Ended {
    /// Final state.
    pub state: SessionState,
    /// Summary written.
    pub summary: SummaryRecord,
    /// Recording size, if it was finished.
    pub recording_bytes: Option<u64>,
}

/// The shell's side of one session: the machine, its channels, the
/// recording writer, the counters.
pub struct Shell {
    /// Id.
    pub id: SessionId,
    /// The lifecycle.
    pub machine: LiveMachine,
    ch: LoopChannels,
    writer: Option<RecordingWriter>,
    metrics: Arc<Metrics>,
    index: Index,
    /// The session's time origin (the watchdog's clock reads from it).
    pub origin: Instant,
    limit_hits_seen: u64,
    /// Outputs not yet carried out.
    pub out: Vec<Output>,
}

impl std::fmt::Debug for Shell {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Shell")
            .field("id", &self.id)
            .field("machine", &self.machine)
            .finish_non_exhaustive()
    }
}

/// What the machine's end said.
#[derive(Debug)]
pub struct EndInfo {
    state: SessionState,
    reason: &'static str,
    time: crate::sim::time::SimTime,
    summary: SummaryRecord,
    completed: bool,
}

/// How a session's end is to be carried out (recording finished, clients
/// told, index updated), off the tick path.
#[derive(Debug)]
pub struct Ending {
    /// The session.
    pub shell: Box<Shell>,
    /// Its end.
    pub info: EndInfo,
}

impl Shell {
    /// A session's shell, its time starting at `origin`.
    pub fn new(
        id: SessionId,
        machine: LiveMachine,
        writer: RecordingWriter,
        ch: LoopChannels,
        index: Index,
        metrics: Arc<Metrics>,
        origin: Instant,
    ) -> Self {
        Self {
            id,
            machine,
            ch,
            writer: Some(writer),
            metrics,
            index,
            origin,
            limit_hits_seen: 0,
            out: Vec::with_capacity(8),
        }
    }

    /// Hand the queued commands to the machine at `now` (never waits; a
    /// closed queue means every handle is gone: the session ends).
    pub fn take_commands(&mut self, now: Instant) {
        let at = now - self.origin;
        loop {
            match self.ch.cmd.try_recv() {
                Ok(cmd) => self.machine.command(cmd, at, &mut self.out),
                Err(mpsc::error::TryRecvError::Empty) => break,
                Err(mpsc::error::TryRecvError::Disconnected) => {
                    self.machine.command(Command::Shutdown, at, &mut self.out);
                    break;
                }
            }
        }
    }

    /// Carry out what the machine asked for: encode (each tick once), send,
    /// record, count, log. An end is returned, to be finished off the tick
    /// path ([`Ending::finish`]).
    pub fn apply(&mut self) -> Option<EndInfo> {
        let mut frame = None;
        let mut end = None;
        for output in std::mem::take(&mut self.out) {
            match output {
                Output::Tick {
                    time,
                    record,
                    state,
                    lap_time_s,
                    cones_hit,
                    guidance,
                } => {
                    self.metrics.ticks.inc();
                    let hits = self.machine.session().guidance().stats().limit_hits;
                    self.metrics
                        .torque_limit_hits
                        .inc_by(hits.saturating_sub(self.limit_hits_seen));
                    self.limit_hits_seen = hits;
                    let untrained = self.machine.session().outside_trained_speed();
                    match serde_json::to_string(&*record) {
                        Ok(json) => {
                            frame = Some(state_frame(
                                state,
                                lap_time_s,
                                cones_hit,
                                &json,
                                guidance.as_ref(),
                                untrained.as_ref(),
                            ));
                            if let Some(w) = self.writer.as_mut() {
                                w.tick(time, *record, json);
                            }
                        }
                        Err(e) => tracing::error!(session = %self.id, "encoding a tick: {e}"),
                    }
                }
                Output::Event(time, event) => {
                    if let Some(w) = self.writer.as_mut() {
                        w.event(time, event);
                    }
                }
                Output::Reset => {
                    self.limit_hits_seen = 0;
                    if let Some(w) = self.writer.as_mut() {
                        w.reset();
                    }
                }
                Output::Trip(trip) => {
                    self.metrics.trip(trip.name());
                    tracing::warn!(session = %self.id, trip = trip.name(), "watchdog");
                }
                Output::Status(state, reason) => status(&self.ch, state, reason),
                Output::End {
                    state,
                    reason,
                    time,
                    summary,
                    completed,
                } => end = Some((state, reason, time, *summary, completed)),
            }
        }
        let state = self.machine.state();
        // Receivers are woken for new frames only (state changes reach them
        // as notices); the state is updated for `GET` either way.
        self.ch.snapshot.send_if_modified(|s| {
            s.state = state;
            match frame.take() {
                Some(f) => {
                    s.frame = Some(f);
                    true
                }
                None => false,
            }
        });
        end.map(|(state, reason, time, summary, completed)| EndInfo {
            state,
            reason,
            time,
            summary,
            completed,
        })
    }
}

impl Ending {
    /// Finish the recording (with the trial metrics), tell the clients
    /// (status, then the summary), update the index; the session's handle
    /// learns it is over when this returns.
    pub async fn finish(self) -> Ended {
        let Ending {
            mut shell,
            info:
                EndInfo {
                    state,
                    reason,
                    time,
                    summary,
                    completed,
                },
        } = self;
        let id = shell.id;
        let (summary, recording_bytes) = match shell.writer.take() {
            Some(w) => match w.finish(time, summary.clone(), completed).await {
                Ok(f) => (f.summary, f.bytes),
                Err(e) => {
                    tracing::error!(session = %id, "finishing the recording: {e}");
                    (summary, None)
                }
            },
            None => (summary, None),
        };
        status(&shell.ch, state, reason);
        notify(
            &shell.ch,
            &ServerMsg::Summary {
                summary: summary.clone(),
            },
        );
        let row_summary = summary.clone();
        let ix = shell.index.clone();
        let stored = tokio::task::spawn_blocking(move || {
            ix.finish(id, state, &row_summary, recording_bytes)
        })
        .await;
        match stored {
            Ok(Ok(())) => {}
            Ok(Err(e)) => tracing::error!(session = %id, "indexing the finished session: {e}"),
            Err(e) => tracing::error!(session = %id, "indexing the finished session: {e}"),
        }
        shell.ch.snapshot.send_if_modified(|s| {
            s.state = state;
            // Not a new frame: receivers learn of it when the sender drops.
            s.ended = Some(reason);
            false
        });
        tracing::info!(session = %id, state = state.name(), reason, ticks = summary.ticks, "session ended");
        Ended {
            state,
            summary,
            recording_bytes,
        }
    }
}

/// The state frame around a tick's JSON (the tick is not encoded again),
/// with a physical wheel's guidance stream when there is one.
fn state_frame(
    state: SessionState,
    lap_time_s: f64,
    cones_hit: u32,
    tick_json: &str,
    guidance: Option<&GuidanceStream>,
    untrained_speed: Option<&SpeedRange>,
) -> Utf8Bytes {
    let lap =
        serde_json::Number::from_f64(lap_time_s).map_or_else(|| "0".to_owned(), |n| n.to_string());
    let mut frame = String::with_capacity(tick_json.len() + 96);
    frame.push_str(r#"{"type":"state","session_state":""#);
    frame.push_str(state.name());
    frame.push_str(r#"","lap_time_s":"#);
    frame.push_str(&lap);
    frame.push_str(r#","cones_hit":"#);
    frame.push_str(&cones_hit.to_string());
    frame.push_str(r#","tick":"#);
    frame.push_str(tick_json);
    if let Some(stream) = guidance {
        match serde_json::to_string(stream) {
            Ok(json) => {
                frame.push_str(r#","guidance":"#);
                frame.push_str(&json);
            }
            Err(e) => tracing::error!("encoding a guidance stream: {e}"),
        }
    }
    if let Some(range) = untrained_speed {
        match serde_json::to_string(range) {
            Ok(json) => {
                frame.push_str(r#","untrained_speed":"#);
                frame.push_str(&json);
            }
            Err(e) => tracing::error!("encoding a speed range: {e}"),
        }
    }
    frame.push('}');
    frame.into()
}

fn status(ch: &LoopChannels, state: SessionState, reason: &str) {
    notify(
        ch,
        &ServerMsg::Status {
            session_state: state,
            reason: reason.to_owned(),
            role: None,
        },
    );
}

fn notify(ch: &LoopChannels, msg: &ServerMsg) {
    // No receiver is fine.
    let _ = ch.notices.send(Notice(encode(msg)));
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::session::messages::TickRecord;

    /// The frame built around a tick's JSON is the `ServerMsg::State` the
    /// protocol documents, field for field.
    #[test]
    fn the_state_frame_is_the_documented_message() {
        let course = crate::sim::course::Course::default_slalom().unwrap_or_else(|e| panic!("{e}"));
        let spec = crate::session::spec::SessionSpec::new(
            crate::session::spec::Mode::Autopilot,
            course,
            crate::session::spec::ExpertChoice::D1,
            3,
        );
        let mut session = spec.build(None).unwrap_or_else(|e| panic!("{e}"));
        let tick: TickRecord = session.step();
        let json = serde_json::to_string(&tick).unwrap_or_default();
        let frame = state_frame(SessionState::Running, 1.25, 2, &json, None, None);
        let parsed: ServerMsg = serde_json::from_str(&frame).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(
            parsed,
            ServerMsg::State {
                session_state: SessionState::Running,
                lap_time_s: 1.25,
                cones_hit: 2,
                tick: tick.clone(),
                guidance: None,
                untrained_speed: None,
            }
        );
        let stream = crate::guidance::GuidanceStream {
            tick: 4,
            target_rad: 0.5,
            authority: 1.0,
            stiffness_nm_per_rad: 40.0,
            damping_nms_per_rad: 2.2,
            feedforward: 1.0,
            align_torque_nm: 0.1,
            torque_max_nm: 3.0,
            slew_nm_per_s: 60.0,
            bandwidth_radps: 20.0,
            stale_after_s: 0.05,
        };
        let range = crate::expert::SpeedRange {
            min_mps: 4.1,
            max_mps: 16.7,
        };
        let frame = state_frame(
            SessionState::Running,
            1.25,
            2,
            &json,
            Some(&stream),
            Some(&range),
        );
        let parsed: ServerMsg = serde_json::from_str(&frame).unwrap_or_else(|e| panic!("{e}"));
        assert!(
            matches!(parsed, ServerMsg::State { guidance: Some(g), untrained_speed: Some(r), .. } if g == stream && r == range)
        );
    }
}
