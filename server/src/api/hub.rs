//! The live sessions of this server: a map from id to [`LiveSession`],
//! the spawning of each session's loop, the limit on how many run at once,
//! and shutdown (every loop told to end, then awaited, so every recording
//! is finished). Owns no session logic.

use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

use tokio::sync::watch;
use tokio::time::Instant;

use super::driving::{Driving, LoopCmd};
use super::error::ApiError;
use super::index::Index;
use super::live::{LiveSession, LoopChannels, run_loop};
use super::metrics::Metrics;
use super::store::SessionId;

/// The hub.
#[derive(Debug)]
pub struct Hub {
    sessions: Mutex<HashMap<SessionId, Arc<LiveSession>>>,
    /// Loops still running (shutdown waits for zero).
    running: watch::Sender<usize>,
    closing: AtomicBool,
    max: usize,
}

impl Hub {
    /// A hub for at most `max` live sessions.
    pub fn new(max: usize) -> Self {
        Self {
            sessions: Mutex::new(HashMap::new()),
            running: watch::Sender::new(0),
            closing: AtomicBool::new(false),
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
        if self.closing.load(Ordering::Acquire) {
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
        driving: Driving,
        channels: LoopChannels,
        index: Index,
        metrics: Arc<Metrics>,
    ) {
        let id = live.id;
        self.map().insert(id, live);
        self.running.send_modify(|n| *n += 1);
        metrics.sessions_live.inc();
        let hub = Arc::clone(self);
        tokio::spawn(async move {
            let origin = Instant::now();
            run_loop(id, driving, channels, index, Arc::clone(&metrics), origin).await;
            hub.map().remove(&id);
            metrics.sessions_live.dec();
            hub.running.send_modify(|n| *n = n.saturating_sub(1));
        });
    }

    /// Refuse new sessions, end every live one, wait until all loops (and
    /// so all recordings) are finished.
    pub async fn shutdown(&self) {
        self.closing.store(true, Ordering::Release);
        let live: Vec<Arc<LiveSession>> = self.map().values().cloned().collect();
        for s in &live {
            s.send(LoopCmd::Shutdown).await;
        }
        let mut rx = self.running.subscribe();
        // Err only if the sender is gone, i.e. the hub itself: nothing to wait for.
        let _ = rx.wait_for(|n| *n == 0).await;
    }
}
