//! The session index against SQLite files: migrations applied once and
//! kept across reopening, listing filters, unfinished sessions.

use drivecoach::api::index::{Filter, Index, IndexError, MIGRATIONS, SessionRow};
use drivecoach::api::store::SessionId;
fn row(owner: &str, mode: &str, at: i64) -> SessionRow {
    SessionRow {
        id: SessionId::new(),
        owner: owner.into(),
        trainee: owner.into(),
        mode: mode.into(),
        course: "slalom".into(),
        created_at_ms: at,
        state: "running".into(),
        settings: serde_json::json!({ "mode": mode }),
        summary: None,
        run_id: None,
        recording_bytes: None,
    }
}

#[test]
fn migrations_reach_the_latest_version_once() -> Result<(), IndexError> {
    let dir = tempfile::tempdir().map_err(|_| IndexError::Poisoned)?;
    let path = dir.path().join(drivecoach::api::store::INDEX_FILE);
    let ix = Index::open(&path)?;
    assert_eq!(ix.version()?, MIGRATIONS.len() as i64);
    let r = row("ana", "trainee", 5);
    ix.put(&r)?;
    drop(ix);
    // Reopening applies nothing twice and keeps the data.
    let ix = Index::open(&path)?;
    assert_eq!(ix.version()?, MIGRATIONS.len() as i64);
    assert_eq!(ix.get(r.id)?, Some(r));
    Ok(())
}

#[test]
fn filters_select_by_owner_mode_and_time() -> Result<(), IndexError> {
    let ix = Index::in_memory()?;
    let a = row("ana", "trainee", 1000);
    let b = row("bob", "autopilot", 2000);
    let c = row("ana", "autopilot", 3000);
    for r in [&a, &b, &c] {
        ix.put(r)?;
    }
    let ids = |f: Filter| -> Result<Vec<SessionId>, IndexError> {
        Ok(ix
            .list(&Filter { limit: 100, ..f })?
            .into_iter()
            .map(|r| r.id)
            .collect())
    };
    assert_eq!(ids(Filter::default())?, vec![c.id, b.id, a.id]);
    assert_eq!(
        ids(Filter {
            owner: Some("ana".into()),
            ..Filter::default()
        })?,
        vec![c.id, a.id]
    );
    assert_eq!(
        ids(Filter {
            mode: Some("autopilot".into()),
            ..Filter::default()
        })?,
        vec![c.id, b.id]
    );
    assert_eq!(
        ids(Filter {
            since_ms: Some(1500),
            until_ms: Some(3000),
            ..Filter::default()
        })?,
        vec![b.id]
    );
    assert_eq!(ix.unfinished()?.len(), 3);
    ix.set_state(a.id, "aborted")?;
    assert_eq!(ix.unfinished()?.len(), 2);
    assert!(ix.delete(a.id)?);
    assert!(!ix.delete(a.id)?);
    Ok(())
}
