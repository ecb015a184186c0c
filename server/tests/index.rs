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
            wheel: Default::default(),
        },
        summary: None,
        run_id: None,
        recording_bytes: None,
        program: None,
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

/// An index at schema version 2 (before verdicts and programs), with rows
/// as that version wrote them, is upgraded in place: the rows still load,
/// the guidance column is back-filled from the settings, and rows without
/// a verdict match neither `passed` filter.
#[test]
fn version_2_is_upgraded_with_its_rows() -> Result<(), IndexError> {
    let dir = tempfile::tempdir().map_err(|_| IndexError::Poisoned)?;
    let path = dir.path().join("v2.sqlite3");
    let conn = rusqlite::Connection::open(&path).map_err(IndexError::Sql)?;
    for sql in &MIGRATIONS[..2] {
        conn.execute_batch(sql).map_err(IndexError::Sql)?;
    }
    conn.pragma_update(None, "user_version", 2)
        .map_err(IndexError::Sql)?;
    let fading = r#"{"mode":"trainee","course":"slalom","expert":"d1","driver":null,"guidance":{"mode":{"kind":"fading"}},"speed":{"kind":"pedals"},"seed":1}"#;
    let named =
        r#"{"mode":"autopilot","trial":4,"seed":9,"speed":{"kind":"random"},"guidance":"off"}"#;
    // A summary as version 2 wrote it: no verdict, assistance or score.
    let old_summary = r#"{"completed":true,"ticks":900,"duration_s":30.0,"cones_hit":2,"sets_entered":0,"off_road_ticks":0,"speed_min_mps":4.0,"speed_max_mps":11.0,"peak_wheel_angle_rad":0.5,"peak_lateral_accel_mps2":3.0,"metrics":{"rms_error_vs_expert_deg":4.5}}"#;
    let (a, b) = (SessionId::new(), SessionId::new());
    for (id, mode, settings) in [(a, "trainee", fading), (b, "autopilot", named)] {
        conn.execute(
            "INSERT INTO sessions (id, owner, trainee, mode, course, created_at_ms, state, settings, summary, run_id, recording_bytes)
             VALUES (?1, 'ana', 'ana', ?2, 'slalom', 7, 'finished', ?3, ?4, NULL, 1234)",
            rusqlite::params![id.to_string(), mode, settings, old_summary],
        )
        .map_err(IndexError::Sql)?;
    }
    drop(conn);
    let ix = Index::open(&path)?;
    assert_eq!(ix.version()?, MIGRATIONS.len() as i64);
    let got = ix.get(a)?.ok_or(IndexError::Poisoned)?;
    let summary = got.summary.ok_or(IndexError::Poisoned)?;
    assert_eq!(
        (summary.cones_hit, summary.verdict, summary.score),
        (2, None, None)
    );
    assert_eq!(got.program, None);
    let ids = |f: Filter| -> Result<Vec<SessionId>, IndexError> {
        Ok(ix
            .list(&Filter { limit: 10, ..f })?
            .into_iter()
            .map(|r| r.id)
            .collect())
    };
    use drivecoach::session::spec::GuidanceChoice;
    let by = |g| Filter {
        guidance: Some(g),
        ..Filter::default()
    };
    assert_eq!(ids(by(GuidanceChoice::Fading))?, vec![a]);
    // The old row stored the guidance as a name.
    assert_eq!(ids(by(GuidanceChoice::Off))?, vec![b]);
    assert_eq!(ids(by(GuidanceChoice::Fixed))?, Vec::<SessionId>::new());
    for passed in [true, false] {
        let f = Filter {
            passed: Some(passed),
            ..Filter::default()
        };
        assert!(ids(f)?.is_empty());
    }
    Ok(())
}

#[test]
fn programs_and_enrolments_round_trip() -> Result<(), IndexError> {
    use drivecoach::api::index::{Enrolment, ProgramRow};
    use drivecoach::training::program::Program;
    let ix = Index::in_memory()?;
    let p = ProgramRow {
        id: SessionId::new(),
        owner: "ines".into(),
        created_at_ms: 10,
        program: Program::default_program(),
    };
    ix.put_program(&p)?;
    assert_eq!(ix.get_program(p.id)?, Some(p.clone()));
    let e = |t: &str, at| Enrolment {
        program_id: p.id,
        trainee: t.into(),
        enrolled_at_ms: at,
    };
    assert!(ix.enrol(&e("tom", 20))?);
    assert!(
        !ix.enrol(&e("tom", 30))?,
        "a second enrolment keeps the first"
    );
    assert!(ix.enrol(&e("ann", 25))?);
    assert_eq!(ix.enrolments(p.id)?, vec![e("tom", 20), e("ann", 25)]);
    assert_eq!(ix.list_programs(Some("ann"))?.len(), 1);
    assert!(ix.list_programs(Some("bob"))?.is_empty());
    assert!(ix.unenrol(p.id, "ann")?);
    assert!(ix.list_programs(Some("ann"))?.is_empty());
    assert!(ix.delete_program(p.id)?);
    assert_eq!(ix.get_program(p.id)?, None);
    assert!(ix.enrolments(p.id)?.is_empty());
    Ok(())
}
