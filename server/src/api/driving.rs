//! The state machine of one live session, apart from its clock: lifecycle
//! (created → running ⇄ paused → finished | aborted), the driver watchdog's
//! consequences, control commands, and what each tick produces (the state
//! frame for clients, the record for the writer). `live.rs` drives it from
//! a tokio interval; tests drive it with paused time. Knows nothing of
//! sockets.

use std::sync::Arc;
use std::time::Duration;

use axum::extract::ws::Utf8Bytes;

use super::metrics::Metrics;
use super::protocol::{ControlCommand, ServerMsg, SessionState};
use super::recording::RecordingWriter;
use crate::session::live::{DriverInput, Session};
use crate::session::messages::{Event, SummaryRecord};
use crate::session::watchdog::{Trip, Watchdog, WatchdogConfig};
use crate::sim::time::{SimTime, TICK_HZ};

/// A live session ends by itself after this long driving, s: a
/// forgotten tab must not record forever.
pub const MAX_LIVE_DRIVE_S: u64 = 30 * 60;

/// Below this speed a braking paused car counts as stopped and the
/// simulation freezes, m/s.
pub const STOPPED_SPEED_MPS: f64 = 0.05;

/// Why a session is paused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PauseReason {
    /// The driver's `pause`.
    Driver,
    /// Input went silent.
    Watchdog,
    /// The driver's connection dropped.
    Disconnect,
}

/// Something the loop tells connected clients (status changes in order;
/// these are never skipped, unlike state frames).
#[derive(Debug, Clone)]
pub struct Notice(pub Utf8Bytes);

/// What a call asks the loop to do next.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Next {
    /// Carry on.
    Continue,
    /// End the session in this state, for this reason.
    End(SessionState, &'static str),
}

/// Loop commands from connections and the hub.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LoopCmd {
    /// Driver input.
    Input(DriverInput),
    /// Driver command.
    Control(ControlCommand),
    /// A driver connected.
    DriverJoined,
    /// The driver's connection closed.
    DriverLeft,
    /// The server is shutting down.
    Shutdown,
}

/// One session's state machine.
pub struct Driving {
    session: Session,
    writer: Option<RecordingWriter>,
    watchdog: Watchdog,
    /// A person steers: input is expected while running.
    expects_input: bool,
    state: SessionState,
    pause: Option<PauseReason>,
    braking: bool,
    last_input: DriverInput,
    /// Recording-time offset of the current run (restarts keep time monotonic).
    tick_base: u64,
    limit_hits_seen: u64,
    metrics: Arc<Metrics>,
    notices: Vec<Notice>,
}

impl std::fmt::Debug for Driving {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Driving")
            .field("state", &self.state)
            .field("pause", &self.pause)
            .finish_non_exhaustive()
    }
}

fn encode(msg: &ServerMsg) -> Utf8Bytes {
    // Our own message types always serialise (finite floats are guaranteed
    // by the session; a failure would be a bug, so fall back to an error frame).
    serde_json::to_string(msg)
        .unwrap_or_else(|e| format!(r#"{{"type":"error","code":"internal","message":"{e}"}}"#))
        .into()
}

impl Driving {
    /// A session waiting for `start`, its recording already open, at loop
    /// time `now`.
    pub fn new(
        session: Session,
        writer: RecordingWriter,
        watchdog: WatchdogConfig,
        expects_input: bool,
        metrics: Arc<Metrics>,
        now: Duration,
    ) -> Self {
        Self {
            session,
            writer: Some(writer),
            watchdog: Watchdog::new(watchdog, now),
            expects_input,
            state: SessionState::Created,
            pause: None,
            braking: false,
            last_input: DriverInput::default(),
            tick_base: 0,
            limit_hits_seen: 0,
            metrics,
            notices: Vec::new(),
        }
    }

    /// Lifecycle state.
    pub fn state(&self) -> SessionState {
        self.state
    }

    /// Notices produced since the last call.
    pub fn take_notices(&mut self) -> Vec<Notice> {
        std::mem::take(&mut self.notices)
    }

    fn record_time(&self) -> SimTime {
        SimTime::from_ticks(self.tick_base + self.session.run().state().time.tick())
    }

    fn status(&mut self, reason: &str) {
        let msg = ServerMsg::Status {
            session_state: self.state,
            reason: reason.to_owned(),
            role: None,
        };
        self.notices.push(Notice(encode(&msg)));
    }

    fn event(&mut self, event: Event) {
        let time = self.record_time();
        if let Some(w) = self.writer.as_mut() {
            w.event(time, event);
        }
    }

    fn trip(&mut self, trip: Trip) -> Next {
        self.metrics.trip(trip.name());
        tracing::warn!(trip = trip.name(), state = self.state.name(), "watchdog");
        self.event(Event::Watchdog {
            state: trip.name().to_owned(),
        });
        match trip {
            Trip::Stale => {
                // Guidance ramps out; the car coasts (pedals released, the
                // hand where it was last).
                self.session.guidance_mut().stale();
                self.session.set_input(DriverInput {
                    throttle: 0.0,
                    brake: 0.0,
                    ..self.last_input
                });
                self.status("stale");
            }
            Trip::Paused | Trip::Disconnected => {
                self.session.guidance_mut().stale();
                if self.state == SessionState::Running {
                    self.state = SessionState::Paused;
                    self.pause = Some(if trip == Trip::Paused {
                        PauseReason::Watchdog
                    } else {
                        PauseReason::Disconnect
                    });
                    self.braking = true;
                    self.session.set_braking(true);
                    self.status(if trip == Trip::Paused {
                        "watchdog"
                    } else {
                        "disconnected"
                    });
                }
            }
            Trip::Resumed => {
                self.session.guidance_mut().resume();
                match (self.state, self.pause) {
                    (
                        SessionState::Paused,
                        Some(PauseReason::Watchdog | PauseReason::Disconnect),
                    ) => {
                        self.resume_running();
                        self.status("resumed");
                    }
                    (SessionState::Running, _) => self.status("resumed"),
                    _ => {}
                }
            }
            Trip::GraceExpired => return Next::End(SessionState::Aborted, "grace_expired"),
        }
        Next::Continue
    }

    fn resume_running(&mut self) {
        self.state = SessionState::Running;
        self.pause = None;
        self.braking = false;
        self.session.set_braking(false);
        self.session.set_input(self.last_input);
    }

    /// Handle a command at loop time `now`.
    pub fn command(&mut self, cmd: LoopCmd, now: Duration) -> Next {
        if self.state.is_over() {
            return Next::Continue;
        }
        match cmd {
            LoopCmd::Input(input) => {
                self.last_input = input;
                let trip = self.watchdog.on_input(now);
                self.session.set_input(input);
                if let Some(t) = trip {
                    return self.trip(t);
                }
            }
            LoopCmd::DriverJoined => {
                if let Some(t) = self.watchdog.on_connect(now) {
                    return self.trip(t);
                }
            }
            LoopCmd::DriverLeft => {
                if let Some(t) = self.watchdog.on_disconnect(now) {
                    return self.trip(t);
                }
            }
            LoopCmd::Shutdown => return Next::End(SessionState::Aborted, "shutdown"),
            LoopCmd::Control(c) => {
                self.event(Event::Control {
                    command: c.name().to_owned(),
                });
                match c {
                    ControlCommand::Start => {
                        if self.state != SessionState::Running {
                            // An explicit start re-arms everything the watchdog held.
                            self.session.guidance_mut().resume();
                            self.watchdog.on_input(now);
                            self.resume_running();
                            self.status("start");
                        }
                    }
                    ControlCommand::Pause => {
                        if self.state == SessionState::Running {
                            self.state = SessionState::Paused;
                            self.pause = Some(PauseReason::Driver);
                            self.status("pause");
                        }
                    }
                    ControlCommand::Reset => {
                        self.tick_base += self.session.run().state().time.tick() + 1;
                        self.session.restart();
                        self.last_input = DriverInput::default();
                        if let Some(w) = self.writer.as_mut() {
                            w.reset();
                        }
                        self.state = SessionState::Created;
                        self.pause = None;
                        self.braking = false;
                        self.status("reset");
                    }
                    ControlCommand::Finish => return Next::End(SessionState::Finished, "finish"),
                }
            }
        }
        Next::Continue
    }

    /// One 30 Hz tick at loop time `now`: the watchdog, then (if the car
    /// moves) a simulation step. Returns the state frame, if one was made.
    pub fn tick(&mut self, now: Duration) -> (Option<Utf8Bytes>, Next) {
        if self.state.is_over() {
            return (None, Next::Continue);
        }
        let watching = self.expects_input && self.state == SessionState::Running;
        if let Some(t) = self.watchdog.poll(now, watching)
            && let end @ Next::End(..) = self.trip(t)
        {
            return (None, end);
        }
        let stepping = self.state == SessionState::Running
            || (self.state == SessionState::Paused && self.braking);
        if !stepping {
            return (None, Next::Continue);
        }
        let record = self.session.step();
        self.metrics.ticks.inc();
        let hits = self.session.guidance().stats().limit_hits;
        self.metrics
            .torque_limit_hits
            .inc_by(hits.saturating_sub(self.limit_hits_seen));
        self.limit_hits_seen = hits;
        if self.braking && self.session.run().state().car.speed_mps.abs() < STOPPED_SPEED_MPS {
            self.braking = false;
            self.session.set_braking(false);
        }
        let time = SimTime::from_ticks(self.tick_base + record.tick);
        let msg = ServerMsg::State {
            session_state: self.state,
            lap_time_s: self.session.run().state().time.seconds(),
            cones_hit: self.session.run().stats().cones_hit,
            tick: record,
        };
        let frame = encode(&msg);
        if let (ServerMsg::State { tick, .. }, Some(w)) = (msg, self.writer.as_mut()) {
            w.tick(time, tick);
        }
        let next = if self.session.finished() {
            Next::End(SessionState::Finished, "finished")
        } else if self.session.run().state().time.tick() >= MAX_LIVE_DRIVE_S * u64::from(TICK_HZ) {
            Next::End(SessionState::Finished, "time_limit")
        } else {
            Next::Continue
        };
        (Some(frame), next)
    }

    /// End the session: the summary (with trial metrics) is written and the
    /// recording published; returns the summary and recording size.
    pub async fn end(&mut self, state: SessionState, reason: &str) -> (SummaryRecord, Option<u64>) {
        let time = self.record_time();
        let summary = self.session.summary();
        let completed = self.session.finished();
        self.state = state;
        let (summary, bytes) = match self.writer.take() {
            Some(w) => match w.finish(time, summary.clone(), completed).await {
                Ok(f) => (f.summary, Some(f.bytes)),
                Err(e) => {
                    tracing::error!("finishing the recording: {e}");
                    (summary, None)
                }
            },
            None => (summary, None),
        };
        self.status(reason);
        self.notices.push(Notice(encode(&ServerMsg::Summary {
            summary: summary.clone(),
        })));
        (summary, bytes)
    }
}
