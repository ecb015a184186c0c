//! The session index: an SQLite file in the data dir holding each
//! session's metadata, settings, state and summary metrics, and each
//! automated run. The schema is versioned with `PRAGMA user_version`;
//! [`MIGRATIONS`] are applied in order, each in its own transaction, so an
//! older data dir is upgraded in place. Synchronous: callers in async code
//! use `spawn_blocking`.

use std::path::Path;
use std::sync::{Arc, Mutex};

use rusqlite::{Connection, OptionalExtension, params};
use serde::{Deserialize, Serialize};

use rusqlite::types::{FromSql, FromSqlError, FromSqlResult, ToSql, ToSqlOutput, ValueRef};

use super::settings::SessionSettings;
use crate::guidance::{AuthorityMode, GuidanceConfig};
use crate::recording::store::SessionId;
use crate::session::machine::SessionState;
use crate::session::messages::SummaryRecord;
use crate::session::spec::{GuidanceChoice, Mode, SpeedSpec};

mod migrations;
mod programs;
pub use migrations::MIGRATIONS;
use migrations::migrate;
pub use programs::{Enrolment, ProgramRow};

impl ToSql for Mode {
    fn to_sql(&self) -> rusqlite::Result<ToSqlOutput<'_>> {
        Ok(ToSqlOutput::from(self.name()))
    }
}

impl FromSql for Mode {
    fn column_result(value: ValueRef<'_>) -> FromSqlResult<Self> {
        let name = value.as_str()?;
        Mode::parse(name)
            .ok_or_else(|| FromSqlError::Other(format!("unknown mode `{name}`").into()))
    }
}

impl ToSql for SessionState {
    fn to_sql(&self) -> rusqlite::Result<ToSqlOutput<'_>> {
        Ok(ToSqlOutput::from(self.name()))
    }
}

impl FromSql for SessionState {
    fn column_result(value: ValueRef<'_>) -> FromSqlResult<Self> {
        let name = value.as_str()?;
        SessionState::parse(name)
            .ok_or_else(|| FromSqlError::Other(format!("unknown session state `{name}`").into()))
    }
}

/// Settings of a row, typed. Rows written before the settings were typed
/// (an automated trial stored its guidance as a name, a live session its
/// resolved speed control) are read field by field: what does not decode
/// takes the mode's default, so an old row still lists.
fn settings_of(mode: Mode, text: &str) -> Result<SessionSettings, IndexError> {
    if let Ok(s) = serde_json::from_str::<SessionSettings>(text) {
        return Ok(s);
    }
    let v: serde_json::Value = serde_json::from_str(text).map_err(|source| IndexError::Json {
        column: "settings",
        source,
    })?;
    let field = |k: &str| v.get(k).cloned().unwrap_or(serde_json::Value::Null);
    Ok(SessionSettings {
        mode,
        course: field("course").as_str().unwrap_or("").to_owned(),
        expert: serde_json::from_value(field("expert")).ok(),
        driver: field("driver").as_str().map(str::to_owned),
        guidance: guidance_field(&field("guidance")),
        speed: serde_json::from_value::<SpeedSpec>(field("speed")).unwrap_or_default(),
        seed: field("seed").as_u64().unwrap_or(0),
        trial: field("trial").as_u64().map(|t| t as usize),
        wheel: serde_json::from_value(field("wheel")).unwrap_or_default(),
    })
}

/// A stored guidance: the resolved config, or (older rows) a mode's name
/// with that mode's defaults; anything else is the default.
fn guidance_field(v: &serde_json::Value) -> GuidanceConfig {
    if let Ok(g) = serde_json::from_value::<GuidanceConfig>(v.clone()) {
        return g;
    }
    let mode = match v.as_str() {
        Some("off") => AuthorityMode::Off,
        Some("fading") => AuthorityMode::Fading(Default::default()),
        _ => AuthorityMode::default(),
    };
    GuidanceConfig {
        mode,
        ..GuidanceConfig::default()
    }
}

/// Why the index failed.
#[derive(Debug, thiserror::Error)]
pub enum IndexError {
    /// SQLite.
    #[error("session index: {0}")]
    Sql(#[from] rusqlite::Error),
    /// A stored JSON column does not decode.
    #[error("session index: bad JSON in {column}: {source}")]
    Json {
        /// Column.
        column: &'static str,
        /// Error.
        source: serde_json::Error,
    },
    /// A thread holding the connection panicked.
    #[error("session index: connection poisoned")]
    Poisoned,
}

/// One session's row.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SessionRow {
    /// Id.
    pub id: SessionId,
    /// Who created it.
    pub owner: String,
    /// Who drives (or for whom a run was made).
    pub trainee: String,
    /// Who drives.
    pub mode: Mode,
    /// Course name ("inline" for an inline course).
    pub course: String,
    /// Creation time, ms since the Unix epoch.
    pub created_at_ms: i64,
    /// Lifecycle state.
    pub state: SessionState,
    /// The settings in force (the creation request, resolved).
    pub settings: SessionSettings,
    /// Summary metrics once finished.
    pub summary: Option<SummaryRecord>,
    /// The automated run it belongs to.
    pub run_id: Option<SessionId>,
    /// Size of the finished recording.
    pub recording_bytes: Option<u64>,
    /// The program step it was driven as.
    pub program: Option<ProgramStep>,
}

/// A session driven as a step of a training program.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct ProgramStep {
    /// The program.
    pub program_id: SessionId,
    /// Step index (0-based).
    pub step: usize,
}

/// The guidance mode of settings, for the `guidance` column.
pub fn guidance_of(settings: &SessionSettings) -> GuidanceChoice {
    match settings.guidance.mode {
        AuthorityMode::Off => GuidanceChoice::Off,
        AuthorityMode::Fixed { .. } => GuidanceChoice::Fixed,
        AuthorityMode::Fading(_) => GuidanceChoice::Fading,
    }
}

/// A listing filter.
#[derive(Debug, Clone, Default)]
pub struct Filter {
    /// Only this owner's (trainees see their own only).
    pub owner: Option<String>,
    /// Only this trainee's.
    pub trainee: Option<String>,
    /// Only this mode.
    pub mode: Option<Mode>,
    /// Only on this course (its listed name).
    pub course: Option<String>,
    /// Only with this guidance.
    pub guidance: Option<GuidanceChoice>,
    /// Only passed (true) or failed (false) runs.
    pub passed: Option<bool>,
    /// Only assisted (true) or unassisted (false) runs.
    pub assisted: Option<bool>,
    /// Only the runs of this program.
    pub program_id: Option<SessionId>,
    /// Created at or after, ms.
    pub since_ms: Option<i64>,
    /// Created before, ms.
    pub until_ms: Option<i64>,
    /// At most this many, newest first.
    pub limit: u32,
}

/// The index.
#[derive(Debug, Clone)]
pub struct Index {
    conn: Arc<Mutex<Connection>>,
}

fn json_col<T: serde::de::DeserializeOwned>(
    column: &'static str,
    text: Option<String>,
) -> Result<Option<T>, IndexError> {
    text.map(|t| serde_json::from_str(&t).map_err(|source| IndexError::Json { column, source }))
        .transpose()
}

const SESSION_COLUMNS: &str = "id, owner, trainee, mode, course, created_at_ms, state, settings, summary, run_id, recording_bytes, program_id, program_step";

type RawRow = (
    String,
    String,
    String,
    Mode,
    String,
    i64,
    SessionState,
    String,
    Option<String>,
    Option<String>,
    Option<i64>,
    Option<String>,
    Option<i64>,
);

fn raw(r: &rusqlite::Row<'_>) -> rusqlite::Result<RawRow> {
    Ok((
        r.get(0)?,
        r.get(1)?,
        r.get(2)?,
        r.get(3)?,
        r.get(4)?,
        r.get(5)?,
        r.get(6)?,
        r.get(7)?,
        r.get(8)?,
        r.get(9)?,
        r.get(10)?,
        r.get(11)?,
        r.get(12)?,
    ))
}

fn decode(r: RawRow) -> Result<SessionRow, IndexError> {
    let bad_id = |_| IndexError::Sql(rusqlite::Error::InvalidQuery);
    Ok(SessionRow {
        id: SessionId::parse(&r.0).map_err(bad_id)?,
        owner: r.1,
        trainee: r.2,
        mode: r.3,
        course: r.4,
        created_at_ms: r.5,
        state: r.6,
        settings: settings_of(r.3, &r.7)?,
        summary: json_col("summary", r.8)?,
        run_id: r
            .9
            .map(|s| SessionId::parse(&s))
            .transpose()
            .map_err(bad_id)?,
        recording_bytes: r.10.map(|b| b.max(0) as u64),
        program: match (r.11, r.12) {
            (Some(p), Some(step)) => Some(ProgramStep {
                program_id: SessionId::parse(&p).map_err(bad_id)?,
                step: step.max(0) as usize,
            }),
            _ => None,
        },
    })
}

impl Index {
    /// Open (create, migrate) the index at `path`.
    pub fn open(path: &Path) -> Result<Self, IndexError> {
        Self::from_connection(Connection::open(path)?)
    }

    /// An index in memory (tests).
    pub fn in_memory() -> Result<Self, IndexError> {
        Self::from_connection(Connection::open_in_memory()?)
    }

    fn from_connection(mut conn: Connection) -> Result<Self, IndexError> {
        // WAL: readers do not block the writer; NORMAL sync is durable
        // enough for an index that can be rebuilt from the recordings.
        conn.pragma_update(None, "journal_mode", "WAL")?;
        conn.pragma_update(None, "synchronous", "NORMAL")?;
        conn.busy_timeout(std::time::Duration::from_secs(5))?;
        migrate(&mut conn)?;
        Ok(Self {
            conn: Arc::new(Mutex::new(conn)),
        })
    }

    fn with<T>(
        &self,
        f: impl FnOnce(&Connection) -> Result<T, IndexError>,
    ) -> Result<T, IndexError> {
        let conn = self.conn.lock().map_err(|_| IndexError::Poisoned)?;
        f(&conn)
    }

    /// The schema version in force.
    pub fn version(&self) -> Result<i64, IndexError> {
        self.with(|c| Ok(c.pragma_query_value(None, "user_version", |r| r.get(0))?))
    }

    /// Add (or replace) a session.
    pub fn put(&self, row: &SessionRow) -> Result<(), IndexError> {
        let summary = row
            .summary
            .as_ref()
            .map(serde_json::to_string)
            .transpose()
            .map_err(|source| IndexError::Json {
                column: "summary",
                source,
            })?;
        self.with(|c| {
            c.execute(
                &format!(
                    "INSERT OR REPLACE INTO sessions ({SESSION_COLUMNS}, guidance, passed, assisted) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13, ?14, ?15, ?16)"
                ),
                params![
                    row.id.to_string(),
                    row.owner,
                    row.trainee,
                    row.mode,
                    row.course,
                    row.created_at_ms,
                    row.state,
                    serde_json::to_string(&row.settings).map_err(|source| IndexError::Json {
                        column: "settings",
                        source,
                    })?,
                    summary,
                    row.run_id.map(|r| r.to_string()),
                    row.recording_bytes.map(|b| b as i64),
                    row.program.map(|p| p.program_id.to_string()),
                    row.program.map(|p| p.step as i64),
                    guidance_of(&row.settings).name(),
                    row.summary.as_ref().and_then(passed_of),
                    row.summary.as_ref().and_then(assisted_of),
                ],
            )?;
            Ok(())
        })
    }

    /// Change a session's state.
    pub fn set_state(&self, id: SessionId, state: SessionState) -> Result<(), IndexError> {
        self.with(|c| {
            c.execute(
                "UPDATE sessions SET state = ?2 WHERE id = ?1",
                params![id.to_string(), state],
            )?;
            Ok(())
        })
    }

    /// Record the end of a session.
    pub fn finish(
        &self,
        id: SessionId,
        state: SessionState,
        summary: &SummaryRecord,
        recording_bytes: Option<u64>,
    ) -> Result<(), IndexError> {
        let summary_text = serde_json::to_string(summary).map_err(|source| IndexError::Json {
            column: "summary",
            source,
        })?;
        self.with(|c| {
            c.execute(
                "UPDATE sessions SET state = ?2, summary = ?3, recording_bytes = ?4, passed = ?5, assisted = ?6 WHERE id = ?1",
                params![
                    id.to_string(),
                    state,
                    summary_text,
                    recording_bytes.map(|b| b as i64),
                    passed_of(summary),
                    assisted_of(summary),
                ],
            )?;
            Ok(())
        })
    }

    /// One session.
    pub fn get(&self, id: SessionId) -> Result<Option<SessionRow>, IndexError> {
        let r = self.with(|c| {
            Ok(c.query_row(
                &format!("SELECT {SESSION_COLUMNS} FROM sessions WHERE id = ?1"),
                [id.to_string()],
                raw,
            )
            .optional()?)
        })?;
        r.map(decode).transpose()
    }

    /// Sessions matching `f`, newest first.
    pub fn list(&self, f: &Filter) -> Result<Vec<SessionRow>, IndexError> {
        let rows = self.with(|c| {
            let mut stmt = c.prepare_cached(&format!(
                "SELECT {SESSION_COLUMNS} FROM sessions
                 WHERE (?1 IS NULL OR owner = ?1) AND (?2 IS NULL OR trainee = ?2)
                   AND (?3 IS NULL OR mode = ?3) AND (?4 IS NULL OR created_at_ms >= ?4)
                   AND (?5 IS NULL OR created_at_ms < ?5)
                   AND (?7 IS NULL OR course = ?7) AND (?8 IS NULL OR guidance = ?8)
                   AND (?9 IS NULL OR passed = ?9) AND (?10 IS NULL OR assisted = ?10)
                   AND (?11 IS NULL OR program_id = ?11)
                 ORDER BY created_at_ms DESC, id LIMIT ?6"
            ))?;
            let rows = stmt
                .query_map(
                    params![
                        f.owner,
                        f.trainee,
                        f.mode,
                        f.since_ms,
                        f.until_ms,
                        f.limit,
                        f.course,
                        f.guidance.map(GuidanceChoice::name),
                        f.passed,
                        f.assisted,
                        f.program_id.map(|p| p.to_string()),
                    ],
                    raw,
                )?
                .collect::<Result<Vec<_>, _>>()?;
            Ok(rows)
        })?;
        rows.into_iter().map(decode).collect()
    }

    /// Sessions the index says are not over (after a crash: none is live).
    pub fn unfinished(&self) -> Result<Vec<SessionId>, IndexError> {
        let ids: Vec<String> = self.with(|c| {
            let mut stmt = c.prepare(
                "SELECT id FROM sessions WHERE state NOT IN ('finished', 'aborted') ORDER BY id",
            )?;
            let ids = stmt
                .query_map([], |r| r.get(0))?
                .collect::<Result<Vec<_>, _>>()?;
            Ok(ids)
        })?;
        Ok(ids
            .iter()
            .filter_map(|s| SessionId::parse(s).ok())
            .collect())
    }

    /// Remove a session's row.
    pub fn delete(&self, id: SessionId) -> Result<bool, IndexError> {
        self.with(|c| Ok(c.execute("DELETE FROM sessions WHERE id = ?1", [id.to_string()])? > 0))
    }

    /// Store a run (its whole status document).
    pub fn put_run<T: Serialize>(
        &self,
        id: SessionId,
        owner: &str,
        created_at_ms: i64,
        body: &T,
    ) -> Result<(), IndexError> {
        let body = serde_json::to_string(body).map_err(|source| IndexError::Json {
            column: "runs.body",
            source,
        })?;
        self.with(|c| {
            c.execute(
                "INSERT OR REPLACE INTO runs (id, owner, created_at_ms, body) VALUES (?1, ?2, ?3, ?4)",
                params![id.to_string(), owner, created_at_ms, body],
            )?;
            Ok(())
        })
    }

    /// One run's status document and owner.
    pub fn get_run<T: serde::de::DeserializeOwned>(
        &self,
        id: SessionId,
    ) -> Result<Option<(String, T)>, IndexError> {
        let r: Option<(String, String)> = self.with(|c| {
            Ok(c.query_row(
                "SELECT owner, body FROM runs WHERE id = ?1",
                [id.to_string()],
                |r| Ok((r.get(0)?, r.get(1)?)),
            )
            .optional()?)
        })?;
        r.map(|(owner, body)| {
            serde_json::from_str(&body)
                .map(|b| (owner, b))
                .map_err(|source| IndexError::Json {
                    column: "runs.body",
                    source,
                })
        })
        .transpose()
    }

    /// Runs, newest first (of one owner if given).
    pub fn list_runs<T: serde::de::DeserializeOwned>(
        &self,
        owner: Option<&str>,
        limit: u32,
    ) -> Result<Vec<T>, IndexError> {
        let bodies: Vec<String> = self.with(|c| {
            let mut stmt = c.prepare_cached(
                "SELECT body FROM runs WHERE (?1 IS NULL OR owner = ?1) ORDER BY created_at_ms DESC, id LIMIT ?2",
            )?;
            let rows = stmt
                .query_map(params![owner, limit], |r| r.get(0))?
                .collect::<Result<Vec<_>, _>>()?;
            Ok(rows)
        })?;
        bodies
            .iter()
            .map(|b| {
                serde_json::from_str(b).map_err(|source| IndexError::Json {
                    column: "runs.body",
                    source,
                })
            })
            .collect()
    }
}

/// Whether a summary's run passed, for the `passed` column.
fn passed_of(s: &SummaryRecord) -> Option<bool> {
    s.verdict.as_ref().map(|v| v.passed)
}

/// Whether a summary's run was assisted, for the `assisted` column.
fn assisted_of(s: &SummaryRecord) -> Option<bool> {
    s.assistance.map(|a| a.assisted)
}
