//! The live lifecycle of one session as a sans-io state machine: created →
//! running ⇄ paused → finished | aborted, the driver watchdog's
//! consequences, control commands, and what each 30 Hz tick produces.
//!
//! Commands ([`Command`]) and clock ticks go in, with the time passed by
//! the caller; [`Output`]s come out: a tick to send and record, an event
//! to record, a status notice for clients, the end. The machine does no
//! I/O, no encoding, no metrics and no logging — the server's shell
//! (`api::live`) does those with what comes out, and tests drive it with
//! synthetic time. The driver's input and the pedal hold have one owner:
//! the [`Session`].

use std::time::Duration;

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::live::{DriverInput, Hold, Session};
use super::messages::{Event, SummaryRecord, TickRecord};
use super::watchdog::{Trip, Watchdog, WatchdogConfig};
use crate::expert::ExpertError;
use crate::expert::features::FeatureMatrix;
use crate::guidance::GuidanceStream;
use crate::sim::time::{SimTime, TICK_HZ};

/// A live session ends by itself after this long driving, s: a
/// forgotten tab must not record forever.
pub const MAX_LIVE_DRIVE_S: u64 = 30 * 60;

/// Below this speed a braking paused car counts as stopped and the
/// simulation freezes, m/s.
pub const STOPPED_SPEED_MPS: f64 = 0.05;

/// Session lifecycle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum SessionState {
    /// Waiting for `start`.
    Created,
    /// The loop steps at 30 Hz.
    Running,
    /// Paused (by the driver, the watchdog or a disconnect).
    Paused,
    /// Over, recording finished.
    Finished,
    /// Over without finishing (grace period expired, server shut down, crash repaired).
    Aborted,
}

impl SessionState {
    /// The name stored in the index.
    pub fn name(self) -> &'static str {
        match self {
            SessionState::Created => "created",
            SessionState::Running => "running",
            SessionState::Paused => "paused",
            SessionState::Finished => "finished",
            SessionState::Aborted => "aborted",
        }
    }

    /// The state of a stored name.
    pub fn parse(name: &str) -> Option<Self> {
        [
            SessionState::Created,
            SessionState::Running,
            SessionState::Paused,
            SessionState::Finished,
            SessionState::Aborted,
        ]
        .into_iter()
        .find(|s| s.name() == name)
    }

    /// Over.
    pub fn is_over(self) -> bool {
        matches!(self, SessionState::Finished | SessionState::Aborted)
    }
}

/// A driver's control command.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum ControlCommand {
    /// Start (or resume after a pause).
    Start,
    /// Pause: the simulation stops.
    Pause,
    /// Back to the start line (the recording goes on).
    Reset,
    /// End the session: summary, recording finished.
    Finish,
}

impl ControlCommand {
    /// Name as recorded.
    pub fn name(self) -> &'static str {
        match self {
            ControlCommand::Start => "start",
            ControlCommand::Pause => "pause",
            ControlCommand::Reset => "reset",
            ControlCommand::Finish => "finish",
        }
    }
}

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

/// What comes into the machine, besides ticks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Command {
    /// Driver input (checked where it entered).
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

/// Why a status changed; clients see these words.
pub type Reason = &'static str;

/// What the machine asks its shell to do.
#[derive(Debug, Clone, PartialEq)]
pub enum Output {
    /// A tick was stepped: send it to the clients, record it at `time`.
    Tick {
        /// Recording time (monotonic across resets).
        time: SimTime,
        /// The tick.
        record: Box<TickRecord>,
        /// Lifecycle state when it was made.
        state: SessionState,
        /// Time since the (last) start, s.
        lap_time_s: f64,
        /// Cones hit so far in this run.
        cones_hit: u32,
        /// For a physical wheel: what the law beside it needs.
        guidance: Option<GuidanceStream>,
    },
    /// Record an event between ticks.
    Event(SimTime, Event),
    /// The run restarted: recorded metrics start again.
    Reset,
    /// The watchdog tripped (the shell counts and logs it).
    Trip(Trip),
    /// The lifecycle state changed; tell every client.
    Status(SessionState, Reason),
    /// The session is over: finish the recording with this summary, then
    /// tell the clients (status, then the summary with its metrics).
    End {
        /// Final state.
        state: SessionState,
        /// Why.
        reason: Reason,
        /// Recording time of the summary.
        time: SimTime,
        /// The session's summary (trial metrics are added by the recorder).
        summary: Box<SummaryRecord>,
        /// Crossed the finish line.
        completed: bool,
    },
}

/// One live session's lifecycle.
pub struct LiveMachine {
    session: Session,
    watchdog: Watchdog,
    /// A person steers: input is expected while running.
    expects_input: bool,
    state: SessionState,
    pause: Option<PauseReason>,
    /// Recording-time offset of the current run (restarts keep time monotonic).
    tick_base: u64,
}

impl std::fmt::Debug for LiveMachine {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LiveMachine")
            .field("state", &self.state)
            .field("pause", &self.pause)
            .finish_non_exhaustive()
    }
}

impl LiveMachine {
    /// A session waiting for `start` at time `now`. A person's session
    /// (`spec().has_person()`) expects input while running.
    pub fn new(session: Session, watchdog: WatchdogConfig, now: Duration) -> Self {
        Self {
            expects_input: session.spec().has_person(),
            session,
            watchdog: Watchdog::new(watchdog, now),
            state: SessionState::Created,
            pause: None,
            tick_base: 0,
        }
    }

    /// Lifecycle state.
    pub fn state(&self) -> SessionState {
        self.state
    }

    /// Why it is paused, if it is.
    pub fn pause_reason(&self) -> Option<PauseReason> {
        self.pause
    }

    /// The session (read-only: statistics for the shell's counters).
    pub fn session(&self) -> &Session {
        &self.session
    }

    fn record_time(&self) -> SimTime {
        SimTime::from_ticks(self.tick_base + self.session.run().state().time.tick())
    }

    fn event(&self, event: Event, out: &mut Vec<Output>) {
        out.push(Output::Event(self.record_time(), event));
    }

    fn end(&mut self, state: SessionState, reason: Reason, out: &mut Vec<Output>) {
        self.state = state;
        out.push(Output::End {
            state,
            reason,
            time: self.record_time(),
            summary: Box::new(self.session.summary()),
            completed: self.session.finished(),
        });
    }

    fn trip(&mut self, trip: Trip, out: &mut Vec<Output>) {
        out.push(Output::Trip(trip));
        self.event(
            Event::Watchdog {
                state: trip.name().to_owned(),
            },
            out,
        );
        match trip {
            Trip::Stale => {
                // Guidance ramps out; the car coasts (pedals released, the
                // hand where it was last).
                self.session.guidance_mut().stale();
                if self.session.hold() == Hold::Free {
                    self.session.set_hold(Hold::Coast);
                }
                out.push(Output::Status(self.state, "stale"));
            }
            Trip::Paused | Trip::Disconnected => {
                self.session.guidance_mut().stale();
                if self.state == SessionState::Running {
                    self.state = SessionState::Paused;
                    let (reason, words) = if trip == Trip::Paused {
                        (PauseReason::Watchdog, "watchdog")
                    } else {
                        (PauseReason::Disconnect, "disconnected")
                    };
                    self.pause = Some(reason);
                    self.session.set_hold(Hold::Brake);
                    out.push(Output::Status(self.state, words));
                }
            }
            Trip::Resumed => {
                self.session.guidance_mut().resume();
                if self.session.hold() == Hold::Coast {
                    self.session.set_hold(Hold::Free);
                }
                match (self.state, self.pause) {
                    (
                        SessionState::Paused,
                        Some(PauseReason::Watchdog | PauseReason::Disconnect),
                    ) => {
                        self.resume_running();
                        out.push(Output::Status(self.state, "resumed"));
                    }
                    (SessionState::Running, _) => {
                        out.push(Output::Status(self.state, "resumed"));
                    }
                    _ => {}
                }
            }
            Trip::GraceExpired => self.end(SessionState::Aborted, "grace_expired", out),
        }
    }

    fn resume_running(&mut self) {
        self.state = SessionState::Running;
        self.pause = None;
        self.session.set_hold(Hold::Free);
    }

    /// Handle a command at time `now`; what it causes is appended to `out`.
    pub fn command(&mut self, cmd: Command, now: Duration, out: &mut Vec<Output>) {
        if self.state.is_over() {
            return;
        }
        let trip = match cmd {
            Command::Input(input) => {
                self.session.set_input(input);
                self.watchdog.on_input(now)
            }
            Command::DriverJoined => self.watchdog.on_connect(now),
            Command::DriverLeft => self.watchdog.on_disconnect(now),
            Command::Shutdown => {
                self.end(SessionState::Aborted, "shutdown", out);
                None
            }
            Command::Control(c) => {
                self.control(c, now, out);
                None
            }
        };
        if let Some(t) = trip {
            self.trip(t, out);
        }
    }

    fn control(&mut self, c: ControlCommand, now: Duration, out: &mut Vec<Output>) {
        self.event(
            Event::Control {
                command: c.name().to_owned(),
            },
            out,
        );
        match c {
            ControlCommand::Start => {
                if self.state != SessionState::Running {
                    // An explicit start re-arms everything the watchdog held.
                    self.session.guidance_mut().resume();
                    self.watchdog.on_input(now);
                    self.resume_running();
                    out.push(Output::Status(self.state, "start"));
                }
            }
            ControlCommand::Pause => {
                if self.state == SessionState::Running {
                    self.state = SessionState::Paused;
                    self.pause = Some(PauseReason::Driver);
                    out.push(Output::Status(self.state, "pause"));
                }
            }
            ControlCommand::Reset => {
                self.tick_base += self.session.run().state().time.tick() + 1;
                self.session.restart();
                out.push(Output::Reset);
                self.state = SessionState::Created;
                self.pause = None;
                out.push(Output::Status(self.state, "reset"));
            }
            ControlCommand::Finish => self.end(SessionState::Finished, "finish", out),
        }
    }

    /// One 30 Hz tick at time `now`: the watchdog, then (if the car moves)
    /// a simulation step; what it causes is appended to `out`.
    pub fn tick(&mut self, now: Duration, out: &mut Vec<Output>) {
        if let TickStart::Stepping(_) = self.begin_tick(now, out) {
            self.end_tick(None, out);
        }
    }

    /// First half of a tick (a shell that batches the CNN over many
    /// sessions calls this for all of them, infers once, then calls
    /// [`LiveMachine::end_tick`] for each that is stepping).
    pub fn begin_tick(&mut self, now: Duration, out: &mut Vec<Output>) -> TickStart {
        if self.state.is_over() {
            return TickStart::Idle;
        }
        let watching = self.expects_input && self.state == SessionState::Running;
        if let Some(t) = self.watchdog.poll(now, watching) {
            self.trip(t, out);
            if self.state.is_over() {
                return TickStart::Idle;
            }
        }
        let braking = self.session.hold() == Hold::Brake;
        let stepping =
            self.state == SessionState::Running || (self.state == SessionState::Paused && braking);
        if stepping {
            TickStart::Stepping(self.session.begin_tick())
        } else {
            TickStart::Idle
        }
    }

    /// Second half of a stepping tick: `cnn` is the answer to the matrix
    /// [`LiveMachine::begin_tick`] returned (`None`: the session infers
    /// itself).
    pub fn end_tick(&mut self, cnn: Option<Result<f64, ExpertError>>, out: &mut Vec<Output>) {
        let braking = self.session.hold() == Hold::Brake;
        let record = self.session.end_tick(cnn);
        if braking && self.session.run().state().car.speed_mps.abs() < STOPPED_SPEED_MPS {
            self.session.set_hold(Hold::Free);
        }
        let run = self.session.run();
        out.push(Output::Tick {
            time: SimTime::from_ticks(self.tick_base + record.tick),
            state: self.state,
            lap_time_s: run.state().time.seconds(),
            cones_hit: run.stats().cones_hit,
            record: Box::new(record),
            guidance: self.session.guidance_stream(),
        });
        if self.session.finished() {
            self.end(SessionState::Finished, "finished", out);
        } else if self.session.run().state().time.tick() >= MAX_LIVE_DRIVE_S * u64::from(TICK_HZ) {
            self.end(SessionState::Finished, "time_limit", out);
        }
    }
}

/// What the first half of a tick found.
// The matrix (280 bytes) is moved once per tick into the CNN batch; boxing
// it would cost an allocation per tick for no gain.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TickStart {
    /// Nothing to step (not running, or a stopped pause).
    Idle,
    /// Stepping; the CNN's input if the session's expert is the CNN.
    Stepping(Option<FeatureMatrix>),
}

#[cfg(test)]
mod tests;
