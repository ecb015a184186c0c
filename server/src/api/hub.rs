//! The live sessions of this server: a map from id to [`LiveSession`],
//! the spawning of each session's loop, the limit on how many run at once,
//! and shutdown (every loop told to end, then awaited, so every recording
//! is finished). Task bookkeeping is tokio-util's [`TaskTracker`]; the
//! shutdown signal is a [`CancellationToken`] shared with the runs and the
//! WebSockets. Owns no session logic.

use std::collections::HashMap;
use std::sync::{Arc, Mutex};

use tokio::time::Instant;
use tokio_util::sync::CancellationToken;

use super::error::ApiError;
use super::index::Index;
use super::live::{LiveSession, LoopChannels, Shell};
use super::metrics::Metrics;
use super::slots::{SLOTS, Slots};
use crate::recording::store::SessionId;
use crate::recording::writer::RecordingWriter;
use crate::session::machine::{Command, LiveMachine};

/// The hub.
#[derive(Debug)]
pub struct Hub {
    sessions: Mutex<HashMap<SessionId, Arc<LiveSession>>>,
    /// The clocks that tick the sessions (shutdown waits for every session).
    slots: Slots,
    /// Cancelled when the server shuts down.
    closing: CancellationToken,
    max: usize,
}

impl Hub {
    /// A hub for at most `max` live sessions, closing when `closing` is
    /// cancelled. Must be made inside the runtime (its slots are tasks).
    pub fn new(max: usize, closing: CancellationToken, metrics: Arc<Metrics>) -> Self {
        Self {
            sessions: Mutex::new(HashMap::new()),
            slots: Slots::new(SLOTS, metrics),
            closing,
            max,
        }
    }

    fn map(&self) -> std::sync::MutexGuard<'_, HashMap<SessionId, Arc<LiveSession>>> {
        // A poisoned map still holds consistent entries (inserts/removes only).
        self.sessions.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// A live session.
    pub fn get(&self, id: SessionId) -> Option<Arc<LiveSession>> {
        self.map().get(&id).cloned()
    }

    /// How many are live.
    pub fn len(&self) -> usize {
        self.map().len()
    }

    /// None live.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Whether a new session may start (not shutting down, under the limit).
    pub fn admit(&self) -> Result<(), ApiError> {
        if self.closing.is_cancelled() {
            return Err(ApiError::ShuttingDown);
        }
        if self.len() >= self.max {
            return Err(ApiError::TooManySessions(self.max));
        }
        Ok(())
    }

    /// Start a session whose handle and channels were made by
    /// [`LiveSession::new`]: it joins a slot.
    pub fn start(
        self: &Arc<Self>,
        live: Arc<LiveSession>,
        machine: LiveMachine,
        writer: RecordingWriter,
        channels: LoopChannels,
        index: Index,
        metrics: Arc<Metrics>,
    ) {
        let id = live.id;
        self.map().insert(id, live);
        metrics.sessions_live.inc();
        let shell = Shell::new(
            id,
            machine,
            writer,
            channels,
            index,
            Arc::clone(&metrics),
            Instant::now(),
        );
        let hub = Arc::clone(self);
        self.slots.add(
            shell,
            Box::new(move |_| {
                hub.map().remove(&id);
                metrics.sessions_live.dec();
            }),
        );
    }

    /// Refuse new sessions, end every live one, wait until all loops (and
    /// so all recordings) are finished.
    pub async fn shutdown(&self) {
        self.closing.cancel();
        let live: Vec<Arc<LiveSession>> = self.map().values().cloned().collect();
        for s in &live {
            s.send(Command::Shutdown).await;
        }
        self.slots.wait().await;
    }
}
