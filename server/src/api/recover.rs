//! Start-up recovery after a crash: every `<id>.mcap.partial` in the data
//! dir is repaired (each flushed message kept, a summary appended — see
//! `session::repair`), published as `<id>.mcap` and indexed as `aborted`;
//! index rows of this replica's sessions that were live when it died are
//! closed, and the trials it was running go back to the queue. Other
//! replicas' sessions are theirs to recover (a replica's data dir holds
//! only its own partial files).
//! Repairs are WARN (recovered); a file that cannot be repaired is ERROR
//! (data lost) and moved aside as `<id>.mcap.damaged`.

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
    let path = store.publish(&tmp, id)?;
    std::fs::remove_file(&partial).map_err(|source| RepairOneError::Io {
        path: partial.clone(),
        source,
    })?;
    let bytes = std::fs::metadata(&path).map(|m| m.len()).ok();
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
    Ok(out)
}
