//! Start-up recovery after a crash: every `<id>.mcap.partial` in the data
//! dir is repaired (each flushed message kept, a summary appended — see
//! `session::repair`), published as `<id>.mcap` and indexed as `aborted`;
//! index rows of sessions that were live when the server died are closed.
//! Repairs are WARN (recovered); a file that cannot be repaired is ERROR
//! (data lost) and moved aside as `<id>.mcap.damaged`.

use super::index::{Index, IndexError, SessionRow};
use super::sessions::now_ms;
use super::store::{SessionId, Store, StoreError};
use crate::session::repair::repair;

/// What recovery did.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Recovery {
    /// Recordings repaired.
    pub repaired: Vec<SessionId>,
    /// Recordings that could not be repaired.
    pub damaged: Vec<SessionId>,
    /// Index rows closed without a recording.
    pub closed: usize,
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

fn repair_one(store: &Store, index: &Index, id: SessionId) -> Result<(), String> {
    let partial = store.partial_path(id);
    let tmp = store.repairing_path(id);
    let repaired = repair(&partial, &tmp).map_err(|e| e.to_string())?;
    let path = store.publish(&tmp, id).map_err(|e| e.to_string())?;
    std::fs::remove_file(&partial).map_err(|e| format!("{}: {e}", partial.display()))?;
    let bytes = std::fs::metadata(&path).map(|m| m.len()).ok();
    let known = index.get(id).map_err(|e| e.to_string())?.is_some();
    if !known {
        // The index lost it (or never had it): list it for instructors.
        let meta = repaired.meta.as_ref();
        index
            .put(&SessionRow {
                id,
                owner: "recovered".into(),
                trainee: "recovered".into(),
                mode: meta.map_or("unknown".into(), |m| m.mode.clone()),
                course: meta.map_or("unknown".into(), |m| m.course.name.clone()),
                created_at_ms: now_ms(),
                state: "aborted".into(),
                settings: meta.map_or(serde_json::Value::Null, |m| m.parameters.clone()),
                summary: None,
                run_id: None,
                recording_bytes: None,
            })
            .map_err(|e| e.to_string())?;
    }
    index
        .finish(id, "aborted", &repaired.summary, bytes)
        .map_err(|e| e.to_string())?;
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
                let _ = index.set_state(id, "aborted");
                out.damaged.push(id);
            }
        }
    }
    for id in index.unfinished()? {
        index.set_state(id, "aborted")?;
        out.closed += 1;
    }
    Ok(out)
}
