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
use tokio_util::task::TaskTracker;

use super::error::ApiError;
use super::index::Index;
use super::live::{LiveSession, LoopChannels, run_loop};
use super::metrics::Metrics;
use crate::recording::store::SessionId;
use crate::recording::writer::RecordingWriter;
use crate::session::machine::{Command, LiveMachine};

/// The hub.
#[derive(Debug)]
pub struct Hub {
    sessions: Mutex<HashMap<SessionId, Arc<LiveSession>>>,
    /// The session loops (shutdown waits for all of them).
    loops: TaskTracker,
    /// Cancelled when the server shuts down.
    closing: CancellationToken,
    max: usize,
}

impl Hub {
    /// A hub for at most `max` live sessions, closing when `closing` is
    /// cancelled.
    pub fn new(max: usize, closing: CancellationToken) -> Self {
        Self {
            sessions: Mutex::new(HashMap::new()),
            loops: TaskTracker::new(),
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

    /// Spawn the loop of a session whose handle and channels were made by
    /// [`LiveSession::new`].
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
        let hub = Arc::clone(self);
        self.loops.spawn(async move {
            let origin = Instant::now();
            run_loop(
                id,
                machine,
                writer,
                channels,
                index,
                Arc::clone(&metrics),
                origin,
            )
            .await;
            hub.map().remove(&id);
            metrics.sessions_live.dec();
        });
    }

    /// Refuse new sessions, end every live one, wait until all loops (and
    /// so all recordings) are finished.
    pub async fn shutdown(&self) {
        self.closing.cancel();
        self.loops.close();
        let live: Vec<Arc<LiveSession>> = self.map().values().cloned().collect();
        for s in &live {
            s.send(Command::Shutdown).await;
        }
        self.loops.wait().await;
    }
}
