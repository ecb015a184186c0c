//! The index's schema migrations, applied in order at open, each in its own
//! transaction (`PRAGMA user_version` counts them), and the back-fills that
//! go with them.

use rusqlite::{Connection, params};

use super::{IndexError, assisted_of, guidance_of, json_col, passed_of, settings_of};
use crate::session::messages::SummaryRecord;
use crate::session::spec::Mode;

/// Schema migrations; entry `k` takes `user_version` from `k` to `k + 1`.
pub const MIGRATIONS: &[&str] = &[
    // 1: sessions and runs.
    "CREATE TABLE sessions (
        id TEXT PRIMARY KEY NOT NULL,
        owner TEXT NOT NULL,
        trainee TEXT NOT NULL,
        mode TEXT NOT NULL,
        course TEXT NOT NULL,
        created_at_ms INTEGER NOT NULL,
        state TEXT NOT NULL,
        settings TEXT NOT NULL,
        summary TEXT,
        run_id TEXT
     );
     CREATE INDEX sessions_trainee ON sessions (trainee);
     CREATE INDEX sessions_created ON sessions (created_at_ms);
     CREATE TABLE runs (
        id TEXT PRIMARY KEY NOT NULL,
        owner TEXT NOT NULL,
        created_at_ms INTEGER NOT NULL,
        body TEXT NOT NULL
     );",
    // 2: recording size, for listings.
    "ALTER TABLE sessions ADD COLUMN recording_bytes INTEGER;",
    // 3: assessment and training programs. `guidance` (the mode's name),
    // `passed` and `assisted` are filters copied from the settings and the
    // summary (back-filled by `backfill_3`); a session driven as a step
    // of a program names it.
    "ALTER TABLE sessions ADD COLUMN guidance TEXT;
     ALTER TABLE sessions ADD COLUMN passed INTEGER;
     ALTER TABLE sessions ADD COLUMN assisted INTEGER;
     ALTER TABLE sessions ADD COLUMN program_id TEXT;
     ALTER TABLE sessions ADD COLUMN program_step INTEGER;
     CREATE INDEX sessions_program ON sessions (program_id, trainee);
     CREATE TABLE programs (
        id TEXT PRIMARY KEY NOT NULL,
        owner TEXT NOT NULL,
        created_at_ms INTEGER NOT NULL,
        body TEXT NOT NULL
     );
     CREATE TABLE enrolments (
        program_id TEXT NOT NULL REFERENCES programs (id) ON DELETE CASCADE,
        trainee TEXT NOT NULL,
        enrolled_at_ms INTEGER NOT NULL,
        PRIMARY KEY (program_id, trainee)
     );",
];

/// Fill migration 3's columns of the rows it found: the guidance from the
/// settings, passed and assisted from the summary (old summaries have
/// neither: the columns stay empty).
fn backfill_3(tx: &rusqlite::Transaction<'_>) -> Result<(), IndexError> {
    let rows: Vec<(String, Mode, String, Option<String>)> = {
        let mut stmt = tx.prepare("SELECT id, mode, settings, summary FROM sessions")?;
        stmt.query_map([], |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?, r.get(3)?)))?
            .collect::<Result<_, _>>()?
    };
    let mut update =
        tx.prepare("UPDATE sessions SET guidance = ?2, passed = ?3, assisted = ?4 WHERE id = ?1")?;
    for (id, mode, settings, summary) in rows {
        let guidance = settings_of(mode, &settings)
            .map(|s| guidance_of(&s).name())
            .ok();
        let summary: Option<SummaryRecord> = json_col("summary", summary).unwrap_or(None);
        update.execute(params![
            id,
            guidance,
            summary.as_ref().and_then(passed_of),
            summary.as_ref().and_then(assisted_of),
        ])?;
    }
    Ok(())
}

pub(super) fn migrate(conn: &mut Connection) -> Result<(), IndexError> {
    let version: i64 = conn.pragma_query_value(None, "user_version", |r| r.get(0))?;
    for (k, sql) in MIGRATIONS.iter().enumerate().skip(version.max(0) as usize) {
        let tx = conn.transaction()?;
        tx.execute_batch(sql)?;
        if k + 1 == 3 {
            backfill_3(&tx)?;
        }
        tx.pragma_update(None, "user_version", k as i64 + 1)?;
        tx.commit()?;
    }
    Ok(())
}
