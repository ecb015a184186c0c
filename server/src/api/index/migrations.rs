//! The index's schema migrations, applied in order at open, each in its own
//! transaction with the schema version it reaches, and the back-fills that
//! go with them. One text for both engines: `TEXT` and `BIGINT` columns
//! (SQLite reads `BIGINT` as its `BIGINT`, so the SQLite files the first
//! versions created with `BIGINT` are the same schema), `ALTER TABLE …
//! ADD COLUMN`, plain indexes.

use super::db::{Conn, Db};
use super::postgres::MIGRATION_LOCK;
use super::{IndexError, assisted_of, guidance_of, json_col, mode_of, passed_of, settings_of};
use crate::session::messages::SummaryRecord;

/// Schema migrations; entry `k` takes the schema version from `k` to `k + 1`.
pub const MIGRATIONS: &[&str] = &[
    // 1: sessions and runs.
    "CREATE TABLE sessions (
        id TEXT PRIMARY KEY NOT NULL,
        owner TEXT NOT NULL,
        trainee TEXT NOT NULL,
        mode TEXT NOT NULL,
        course TEXT NOT NULL,
        created_at_ms BIGINT NOT NULL,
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
        created_at_ms BIGINT NOT NULL,
        body TEXT NOT NULL
     );",
    // 2: recording size, for listings.
    "ALTER TABLE sessions ADD COLUMN recording_bytes BIGINT;",
    // 3: assessment and training programs. `guidance` (the mode's name),
    // `passed` and `assisted` are filters copied from the settings and the
    // summary (back-filled by `backfill_3`); a session driven as a step
    // of a program names it.
    "ALTER TABLE sessions ADD COLUMN guidance TEXT;
     ALTER TABLE sessions ADD COLUMN passed BIGINT;
     ALTER TABLE sessions ADD COLUMN assisted BIGINT;
     ALTER TABLE sessions ADD COLUMN program_id TEXT;
     ALTER TABLE sessions ADD COLUMN program_step BIGINT;
     CREATE INDEX sessions_program ON sessions (program_id, trainee);
     CREATE TABLE programs (
        id TEXT PRIMARY KEY NOT NULL,
        owner TEXT NOT NULL,
        created_at_ms BIGINT NOT NULL,
        body TEXT NOT NULL
     );
     CREATE TABLE enrolments (
        program_id TEXT NOT NULL REFERENCES programs (id) ON DELETE CASCADE,
        trainee TEXT NOT NULL,
        enrolled_at_ms BIGINT NOT NULL,
        PRIMARY KEY (program_id, trainee)
     );",
    // 4: replicas. A session names the replica that runs it; each replica
    // beats its heart in `replicas`; automated trials are a queue
    // (`trials`: queued → running on a replica → done | failed |
    // cancelled); WebSocket tickets are shared, so a ticket issued by one
    // replica opens a socket on another.
    "ALTER TABLE sessions ADD COLUMN replica TEXT;
     CREATE INDEX sessions_replica ON sessions (replica, state);
     CREATE TABLE replicas (
        name TEXT PRIMARY KEY NOT NULL,
        url TEXT NOT NULL,
        started_at_ms BIGINT NOT NULL,
        heartbeat_ms BIGINT NOT NULL
     );
     CREATE TABLE trials (
        run_id TEXT NOT NULL,
        trial BIGINT NOT NULL,
        queued_at_ms BIGINT NOT NULL,
        state TEXT NOT NULL,
        replica TEXT,
        claimed_at_ms BIGINT,
        attempts BIGINT NOT NULL,
        result TEXT,
        PRIMARY KEY (run_id, trial)
     );
     CREATE INDEX trials_state ON trials (state, queued_at_ms);
     CREATE TABLE tickets (
        ticket TEXT PRIMARY KEY NOT NULL,
        session_id TEXT NOT NULL,
        caller TEXT NOT NULL,
        expires_ms BIGINT NOT NULL
     );",
];

/// Fill migration 3's columns of the rows it found: the guidance from the
/// settings, passed and assisted from the summary (old summaries have
/// neither: the columns stay empty).
fn backfill_3(c: &mut dyn Conn) -> Result<(), IndexError> {
    let rows = c.query("SELECT id, mode, settings, summary FROM sessions", &[])?;
    for r in rows {
        let guidance = mode_of(&r.text(1, "mode")?)
            .and_then(|mode| settings_of(mode, &r.text(2, "settings")?))
            .map(|s| guidance_of(&s).name())
            .ok();
        let summary: Option<SummaryRecord> =
            json_col("summary", r.opt_text(3, "summary")?).unwrap_or(None);
        c.execute(
            "UPDATE sessions SET guidance = $2, passed = $3, assisted = $4 WHERE id = $1",
            &[
                r.text(0, "id")?.into(),
                guidance.into(),
                summary.as_ref().and_then(passed_of).into(),
                summary.as_ref().and_then(assisted_of).into(),
            ],
        )?;
    }
    Ok(())
}

/// Bring the schema to `target` (at most the latest), one migration per
/// transaction; each transaction reads the version afresh under the
/// migration lock, so replicas opening one PostgreSQL index together apply
/// each migration once.
pub(super) fn migrate(db: &Db, target: usize) -> Result<(), IndexError> {
    let target = target.min(MIGRATIONS.len());
    loop {
        let applied = db.transaction(Some(MIGRATION_LOCK), |c| {
            let version = c.schema_version()?.max(0) as usize;
            let Some(sql) = MIGRATIONS.get(version).filter(|_| version < target) else {
                return Ok(false);
            };
            c.batch(sql)?;
            if version + 1 == 3 {
                backfill_3(c)?;
            }
            c.set_schema_version(version as i64 + 1)?;
            Ok(true)
        })?;
        if !applied {
            return Ok(());
        }
    }
}
