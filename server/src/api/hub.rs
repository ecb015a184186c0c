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
    /// Places admitted but not yet started, by owner.
    pending: Mutex<HashMap<String, usize>>,
}

/// A place held for a session being set up (see [`Hub::admit`]).
#[derive(Debug)]
pub struct Admission {
    hub: Arc<Hub>,
    owner: String,
    /// Still counted in `pending`.
    held: bool,
}

impl Admission {
    /// Start the admitted session, whose handle and channels were made by
    /// [`LiveSession::new`]: it joins a slot.
    pub fn start(
        mut self,
        live: Arc<LiveSession>,
        machine: LiveMachine,
        writer: RecordingWriter,
        channels: LoopChannels,
        index: Index,
        metrics: Arc<Metrics>,
    ) {
        let id = live.id;
        {
            let hub = Arc::clone(&self.hub);
            let mut map = hub.map();
            map.insert(id, live);
            // The place is in the map now; release the hold in the same step.
            self.release();
        }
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
        let hub = Arc::clone(&self.hub);
        self.hub.slots.add(
            shell,
            Box::new(move |_| {
                hub.map().remove(&id);
                metrics.sessions_live.dec();
            }),
        );
    }

    fn release(&mut self) {
        if std::mem::take(&mut self.held) {
            let mut pending = self.hub.pending();
            if let Some(n) = pending.get_mut(&self.owner) {
                *n = n.saturating_sub(1);
                if *n == 0 {
                    pending.remove(&self.owner);
                }
            }
        }
    }
}

impl Drop for Admission {
    fn drop(&mut self) {
        self.release();
    }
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
            pending: Mutex::new(HashMap::new()),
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

    /// Whether a new session may start: not shutting down, under the
    /// server's limit and, with `per_owner`, under the owner's quota
    /// (`retry_after_s` goes with its refusal). The place is held until the
    /// [`Admission`] is dropped, so requests at the same moment cannot all
    /// pass; [`Admission::start`] takes it over.
    pub fn admit(
        self: &Arc<Self>,
        owner: &str,
        per_owner: Option<usize>,
        retry_after_s: u64,
    ) -> Result<Admission, ApiError> {
        if self.closing.is_cancelled() {
            return Err(ApiError::ShuttingDown);
        }
        let map = self.map();
        let mut pending = self.pending();
        if map.len() + pending.values().sum::<usize>() >= self.max {
            return Err(ApiError::TooManySessions(self.max));
        }
        if let Some(limit) = per_owner {
            let live = map.values().filter(|s| s.owner == owner).count();
            let held = live + pending.get(owner).copied().unwrap_or(0);
            if held >= limit {
                return Err(ApiError::QuotaExceeded {
                    message: format!(
                        "{owner} holds {held} live sessions, the quota per trainee is {limit}: \
                         finish one (a session nobody joins ends after the grace)"
                    ),
                    retry_after_s,
                });
            }
        }
        *pending.entry(owner.to_owned()).or_default() += 1;
        Ok(Admission {
            hub: Arc::clone(self),
            owner: owner.to_owned(),
            held: true,
        })
    }

    fn pending(&self) -> std::sync::MutexGuard<'_, HashMap<String, usize>> {
        self.pending.lock().unwrap_or_else(|p| p.into_inner())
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
