//! Start-up recovery after a crash: every `<id>.mcap.partial` in the data
//! dir is repaired (each flushed message kept, a summary appended — see
//! `session::repair`), published to the store (as `<id>.mcap`, or uploaded
//! with S3) and indexed as `aborted`; index rows of this replica's
//! sessions that were live when it died are closed, and the trials it was
//! running go back to the queue. Other replicas' sessions are theirs to
//! recover (a replica's data dir holds only its own partial files).
//! Repairs are WARN (recovered); a file that cannot be repaired is ERROR
//! (data lost) and moved aside as `<id>.mcap.damaged`.
//!
//! With S3, finished recordings whose upload failed wait in the data dir;
//! [`upload_pending`] uploads them and indexes their sizes — at start-up
//! here, and every `store.upload_retry_s` from [`upload_sweeps`].

use tokio_util::sync::CancellationToken;

use super::index::{Index, IndexError, SessionRow};
use super::sessions::now_ms;
use super::settings::SessionSettings;
use crate::recording::repair::{RepairError, repair};
use crate::recording::store::{SessionId, Store, StoreError};
use crate::session::machine::SessionState;

/// What recovery did.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Recovery {
    /// Recordings repaired.
    pub repaired: Vec<SessionId>,
    /// Recordings that could not be repaired.
    pub damaged: Vec<SessionId>,
    /// Index rows closed without a recording.
    pub closed: usize,
    /// Trials this replica was running, put back in the queue.
    pub requeued: u64,
    /// Recordings whose pending upload went up.
    pub uploaded: usize,
}

/// Why recovery could not run at all.
#[derive(Debug, thiserror::Error)]
pub enum RecoverError {
    /// The data dir.
    #[error(transparent)]
    Store(#[from] StoreError),
    /// The index.
    #[error(transparent)]
    Index(#[from] IndexError),
}

/// Why one recording could not be repaired.
#[derive(Debug, thiserror::Error)]
enum RepairOneError {
    #[error(transparent)]
    Repair(#[from] RepairError),
    #[error(transparent)]
    Store(#[from] StoreError),
    #[error(transparent)]
    Index(#[from] IndexError),
    #[error("{path}: {source}")]
    Io {
        path: std::path::PathBuf,
        source: std::io::Error,
    },
}

fn repair_one(store: &Store, index: &Index, id: SessionId) -> Result<(), RepairOneError> {
    let partial = store.partial_path(id);
    let tmp = store.repairing_path(id);
    let repaired = repair(&partial, &tmp)?;
    let bytes = match store.publish(&tmp, id) {
        Ok(published) => Some(published.bytes),
        // Kept in the data dir: the sweep uploads it and sets its size.
        Err(e) if e.is_pending() => {
            tracing::warn!(session = %id, "repaired recording kept for a later upload: {e}");
            None
        }
        Err(e) => return Err(e.into()),
    };
    std::fs::remove_file(&partial).map_err(|source| RepairOneError::Io {
        path: partial.clone(),
        source,
    })?;
    let known = index.get(id)?.is_some();
    if !known {
        // The index lost it (or never had it): list it for instructors.
        let settings = SessionSettings::recovered(repaired.meta.as_ref());
        index.put(&SessionRow {
            id,
            owner: "recovered".into(),
            trainee: "recovered".into(),
            mode: settings.mode,
            course: settings.course.clone(),
            created_at_ms: now_ms(),
            state: SessionState::Aborted,
            settings,
            summary: None,
            run_id: None,
            recording_bytes: None,
            program: None,
        })?;
    }
    index.finish(id, SessionState::Aborted, &repaired.summary, bytes)?;
    tracing::warn!(
        session = %id,
        messages = repaired.messages,
        ticks = repaired.summary.ticks,
        "repaired a recording cut off by a crash"
    );
    Ok(())
}

/// Repair and index everything a crash left behind.
pub fn recover(store: &Store, index: &Index) -> Result<Recovery, RecoverError> {
    let mut out = Recovery::default();
    for id in store.partials()? {
        match repair_one(store, index, id) {
            Ok(()) => out.repaired.push(id),
            Err(e) => {
                tracing::error!(session = %id, "recording could not be repaired: {e}");
                let damaged = store.dir().join(format!("{id}.mcap.damaged"));
                if let Err(e) = std::fs::rename(store.partial_path(id), &damaged) {
                    tracing::error!(session = %id, "moving the damaged recording aside: {e}");
                }
                let _ = index.set_state(id, SessionState::Aborted);
                out.damaged.push(id);
            }
        }
    }
    for id in index.unfinished()? {
        index.set_state(id, SessionState::Aborted)?;
        out.closed += 1;
    }
    out.requeued = index.requeue_own_trials()?;
    out.uploaded = upload_pending(store, index);
    Ok(out)
}

/// Upload the recordings whose upload is pending and index their sizes;
/// how many went up. A store still down is WARN (the files wait for the
/// next sweep); an index that cannot take a size is WARN too (the
/// recording is safe in the store, only its listed size is missing).
pub fn upload_pending(store: &Store, index: &Index) -> usize {
    let indexed = |id: SessionId, bytes: u64| {
        if let Err(e) = index.set_recording_bytes(id, bytes) {
            tracing::warn!(session = %id, "indexing the size of an uploaded recording: {e}");
        }
    };
    match store.upload_pending(indexed) {
        Ok(0) => 0,
        Ok(n) => {
            tracing::info!(uploaded = n, "pending recordings uploaded");
            n
        }
        Err(e) => {
            let left = store.pending().map_or(0, |p| p.len());
            tracing::warn!(left, "pending recordings not uploaded yet: {e}");
            0
        }
    }
}

/// Run [`upload_pending`] every `every` until `closing` is cancelled (the
/// first run after one period: start-up did one already).
pub async fn upload_sweeps(
    store: Store,
    index: Index,
    every: std::time::Duration,
    closing: CancellationToken,
) {
    let mut ticks = tokio::time::interval(every);
    ticks.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    ticks.tick().await;
    loop {
        tokio::select! {
            () = closing.cancelled() => return,
            _ = ticks.tick() => {}
        }
        let (store, index) = (store.clone(), index.clone());
        if let Err(e) = tokio::task::spawn_blocking(move || upload_pending(&store, &index)).await {
            tracing::warn!("the upload sweep stopped: {e}");
        }
    }
}
