//! The session index against SQLite files: migrations applied once and
//! kept across reopening, listing filters, unfinished sessions.

use drivecoach::api::index::{Filter, Index, IndexError, MIGRATIONS, SessionRow};
use drivecoach::api::settings::SessionSettings;
use drivecoach::recording::store::SessionId;
use drivecoach::session::machine::SessionState;
use drivecoach::session::spec::{Mode, SpeedSpec};

fn row(owner: &str, mode: Mode, at: i64) -> SessionRow {
    SessionRow {
        id: SessionId::new(),
        owner: owner.into(),
        trainee: owner.into(),
        mode,
        course: "slalom".into(),
        created_at_ms: at,
        state: SessionState::Running,
        settings: SessionSettings {
            mode,
            course: "slalom".into(),
            expert: None,
            driver: None,
            guidance: Default::default(),
            speed: SpeedSpec::default(),
            seed: 3,
            trial: None,
        },
        summary: None,
        run_id: None,
        recording_bytes: None,
    }
}

#[test]
fn migrations_reach_the_latest_version_once() -> Result<(), IndexError> {
    let dir = tempfile::tempdir().map_err(|_| IndexError::Poisoned)?;
    let path = dir.path().join(drivecoach::recording::store::INDEX_FILE);
    let ix = Index::open(&path)?;
    assert_eq!(ix.version()?, MIGRATIONS.len() as i64);
    let r = row("ana", Mode::Trainee, 5);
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
    let a = row("ana", Mode::Trainee, 1000);
    let b = row("bob", Mode::Autopilot, 2000);
    let c = row("ana", Mode::Autopilot, 3000);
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
            mode: Some(Mode::Autopilot),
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
    ix.set_state(a.id, SessionState::Aborted)?;
    assert_eq!(ix.unfinished()?.len(), 2);
    assert!(ix.delete(a.id)?);
    assert!(!ix.delete(a.id)?);
    Ok(())
}

/// A row written before settings were typed (an automated trial stored its
/// guidance as a name) still lists, its settings read field by field.
#[test]
fn rows_with_untyped_settings_still_list() -> Result<(), IndexError> {
    let dir = tempfile::tempdir().map_err(|_| IndexError::Poisoned)?;
    let path = dir.path().join("old.sqlite3");
    let ix = Index::open(&path)?;
    let r = row("ana", Mode::Autopilot, 5);
    ix.put(&r)?;
    drop(ix);
    let conn = rusqlite::Connection::open(&path).map_err(IndexError::Sql)?;
    conn.execute(
        "UPDATE sessions SET settings = ?1",
        [r#"{"mode":"autopilot","trial":4,"seed":9,"speed":{"kind":"random"},"guidance":"fixed"}"#],
    )
    .map_err(IndexError::Sql)?;
    drop(conn);
    let ix = Index::open(&path)?;
    let got = ix.get(r.id)?.ok_or(IndexError::Poisoned)?;
    assert_eq!(got.settings.trial, Some(4));
    assert_eq!(got.settings.seed, 9);
    assert_eq!(got.settings.guidance, Default::default());
    Ok(())
}
