//! A live session's task: the 30 Hz tokio interval that drives its
//! [`Driving`] state machine, the channels connections use (commands in;
//! the latest state frame out through a `watch`, so a slow viewer skips
//! frames and never slows the loop; ordered notices through a
//! `broadcast`), tick-lateness measurement, and the end of the session
//! (recording finished, index updated).
//!
//! Missed ticks are *skipped* (`MissedTickBehavior::Skip`): after a stall
//! the loop resumes on the original 30 Hz grid instead of bursting through
//! the missed ticks back to back — a burst would make the car jump under
//! the driver's hands and delay input handling further. The simulation
//! just runs slower for the stalled moment (its time is the tick count);
//! skipped ticks are counted in `drivecoach_ticks_skipped`.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use axum::extract::ws::Utf8Bytes;
use tokio::sync::{broadcast, mpsc, watch};
use tokio::time::{Instant, MissedTickBehavior};

use super::driving::{Driving, LoopCmd, Next, Notice};
use super::index::Index;
use super::metrics::Metrics;
use super::protocol::SessionState;
use super::store::SessionId;
use crate::session::messages::SummaryRecord;
use crate::sim::time::TICK_DT_S;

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
    cmd: mpsc::Sender<LoopCmd>,
    snapshot: watch::Receiver<Snapshot>,
    notices: broadcast::Sender<Notice>,
    driver: AtomicBool,
}

/// The loop's ends of the channels.
#[derive(Debug)]
pub struct LoopChannels {
    cmd: mpsc::Receiver<LoopCmd>,
    snapshot: watch::Sender<Snapshot>,
    notices: broadcast::Sender<Notice>,
}

impl LiveSession {
    /// A handle and the channels of its loop.
    pub fn new(id: SessionId, owner: String) -> (Arc<Self>, LoopChannels) {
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
    pub fn try_send(&self, cmd: LoopCmd) -> bool {
        self.cmd.try_send(cmd).is_ok()
    }

    /// Queue a command, waiting for room; `false` if the loop is gone.
    pub async fn send(&self, cmd: LoopCmd) -> bool {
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

fn publish(ch: &LoopChannels, driving: &mut Driving, frame: Option<Utf8Bytes>) {
    for n in driving.take_notices() {
        // No receiver is fine.
        let _ = ch.notices.send(n);
    }
    let state = driving.state();
    // Receivers are woken for new frames only (state changes reach them as
    // notices); the state is updated for `GET` either way.
    ch.snapshot.send_if_modified(|s| {
        s.state = state;
        match &frame {
            Some(f) => {
                s.frame = Some(f.clone());
                true
            }
            None => false,
        }
    });
}

/// Run a session until it ends; then the recording is finished and the
/// index updated.
pub async fn run_loop(
    id: SessionId,
    mut driving: Driving,
    mut ch: LoopChannels,
    index: Index,
    metrics: Arc<Metrics>,
    origin: Instant,
) -> Ended {
    let mut interval = tokio::time::interval_at(origin + TICK_PERIOD, TICK_PERIOD);
    interval.set_missed_tick_behavior(MissedTickBehavior::Skip);
    let mut last_deadline: Option<Instant> = None;
    let (state, reason) = loop {
        let next = tokio::select! {
            biased;
            cmd = ch.cmd.recv() => {
                let cmd = cmd.unwrap_or(LoopCmd::Shutdown);
                let next = driving.command(cmd, origin.elapsed());
                publish(&ch, &mut driving, None);
                next
            }
            deadline = interval.tick() => {
                let now = Instant::now();
                metrics.tick_lateness.observe((now - deadline).as_secs_f64());
                if let Some(last) = last_deadline {
                    let periods = (deadline - last).as_nanos() / TICK_PERIOD.as_nanos().max(1);
                    if periods > 1 {
                        metrics.ticks_skipped.inc_by(periods as u64 - 1);
                    }
                }
                last_deadline = Some(deadline);
                let (frame, next) = driving.tick(now - origin);
                publish(&ch, &mut driving, frame);
                next
            }
        };
        if let Next::End(state, reason) = next {
            break (state, reason);
        }
    };
    let (summary, recording_bytes) = driving.end(state, reason).await;
    let row_summary = summary.clone();
    let ix = index.clone();
    let stored = tokio::task::spawn_blocking(move || {
        ix.finish(id, state.name(), &row_summary, recording_bytes)
    })
    .await;
    match stored {
        Ok(Ok(())) => {}
        Ok(Err(e)) => tracing::error!(session = %id, "indexing the finished session: {e}"),
        Err(e) => tracing::error!(session = %id, "indexing the finished session: {e}"),
    }
    publish(&ch, &mut driving, None);
    // Not a new frame: receivers learn of it when the sender drops.
    ch.snapshot.send_if_modified(|s| {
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
