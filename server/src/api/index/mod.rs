//! The session index: each session's metadata, settings, state and
//! summary metrics, each automated run, the training programs. Two
//! engines behind one interface ([`db::Db`]): an SQLite file in the data
//! dir (the default: nothing else to run) or a PostgreSQL database that
//! several replicas share (`--index postgres://…`). The statements, their
//! decoding and the [`MIGRATIONS`] are the same for both; the schema is
//! versioned and migrated in place at open, each migration in its own
//! transaction. Synchronous: callers in async code use `spawn_blocking`.

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::settings::SessionSettings;
use crate::guidance::{AuthorityMode, GuidanceConfig};
use crate::recording::store::SessionId;
use crate::session::machine::SessionState;
use crate::session::messages::SummaryRecord;
use crate::session::spec::{GuidanceChoice, Mode, SpeedSpec};

pub mod db;
mod documents;
mod migrations;
pub mod postgres;
mod programs;
mod queue;
mod recordings;
mod replicas;
mod runs;
pub mod sqlite;
use db::{Db, Row, Value};
pub use migrations::MIGRATIONS;
use migrations::migrate;
pub use programs::{Enrolment, ProgramRow};
pub use queue::{Claim, QueueCounts, TrialRow};
pub use replicas::{MAX_TRIAL_ATTEMPTS, Reaped, ReplicaRow, TicketRow};

impl From<Mode> for Value {
    fn from(m: Mode) -> Self {
        Value::from(m.name())
    }
}

impl From<SessionState> for Value {
    fn from(st: SessionState) -> Self {
        Value::from(st.name())
    }
}

fn mode_of(name: &str) -> Result<Mode, IndexError> {
    Mode::parse(name).ok_or_else(|| IndexError::Decode {
        column: "mode",
        why: format!("unknown mode `{name}`"),
    })
}

fn state_of(name: &str) -> Result<SessionState, IndexError> {
    SessionState::parse(name).ok_or_else(|| IndexError::Decode {
        column: "state",
        why: format!("unknown session state `{name}`"),
    })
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
    #[error("session index (SQLite): {0}")]
    Sql(#[from] rusqlite::Error),
    /// PostgreSQL.
    #[error("session index (PostgreSQL): {0}")]
    Postgres(#[from] tokio_postgres::Error),
    /// No PostgreSQL connection could be had from the pool.
    #[error("session index (PostgreSQL): no connection: {0}")]
    Pool(#[from] deadpool_postgres::PoolError),
    /// The index's address is not one.
    #[error("session index: {0}")]
    Config(String),
    /// The database did not answer at start.
    #[error("session index: PostgreSQL at {at} does not answer: {why}")]
    Unreachable {
        /// host:port/dbname (no password).
        at: String,
        /// The driver's reason.
        why: String,
    },
    /// A stored value does not decode.
    #[error("session index: bad value in {column}: {why}")]
    Decode {
        /// Column.
        column: &'static str,
        /// What was wrong.
        why: String,
    },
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

impl IndexError {
    /// The database is not there (refused, closed, no connection to be
    /// had), as opposed to a statement or a value being wrong.
    pub fn is_unavailable(&self) -> bool {
        match self {
            Self::Pool(_) | Self::Unreachable { .. } => true,
            Self::Postgres(e) => e.is_closed() || e.as_db_error().is_none(),
            _ => false,
        }
    }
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

/// Where the index is kept.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum IndexTarget {
    /// An SQLite file.
    Sqlite(std::path::PathBuf),
    /// A PostgreSQL URL, `postgres://user:password@host:port/dbname`.
    Postgres(String),
}

impl IndexTarget {
    /// `postgres://…` or `postgresql://…` is PostgreSQL; anything else is
    /// an SQLite file's path.
    pub fn parse(s: &str) -> Self {
        if s.starts_with("postgres://") || s.starts_with("postgresql://") {
            Self::Postgres(s.to_owned())
        } else {
            Self::Sqlite(s.into())
        }
    }
}

/// The index.
#[derive(Debug, Clone)]
pub struct Index {
    db: Db,
    /// The replica this handle serves: the owner it writes on the sessions
    /// it creates, and whose unfinished sessions recovery closes.
    replica: std::sync::Arc<str>,
}

fn json_col<T: serde::de::DeserializeOwned>(
    column: &'static str,
    text: Option<String>,
) -> Result<Option<T>, IndexError> {
    text.map(|t| serde_json::from_str(&t).map_err(|source| IndexError::Json { column, source }))
        .transpose()
}

const SESSION_COLUMNS: &str = "id, owner, trainee, mode, course, created_at_ms, state, settings, summary, run_id, recording_bytes, program_id, program_step";

fn bad_id(column: &'static str) -> impl Fn(crate::recording::store::InvalidId) -> IndexError {
    move |e| IndexError::Decode {
        column,
        why: e.to_string(),
    }
}

/// A row of [`SESSION_COLUMNS`].
fn decode(r: &Row) -> Result<SessionRow, IndexError> {
    let mode = mode_of(&r.text(3, "mode")?)?;
    Ok(SessionRow {
        id: SessionId::parse(&r.text(0, "id")?).map_err(bad_id("id"))?,
        owner: r.text(1, "owner")?,
        trainee: r.text(2, "trainee")?,
        mode,
        course: r.text(4, "course")?,
        created_at_ms: r.int(5, "created_at_ms")?,
        state: state_of(&r.text(6, "state")?)?,
        settings: settings_of(mode, &r.text(7, "settings")?)?,
        summary: json_col("summary", r.opt_text(8, "summary")?)?,
        run_id: r
            .opt_text(9, "run_id")?
            .map(|s| SessionId::parse(&s))
            .transpose()
            .map_err(bad_id("run_id"))?,
        recording_bytes: r.opt_int(10, "recording_bytes")?.map(|b| b.max(0) as u64),
        program: match (
            r.opt_text(11, "program_id")?,
            r.opt_int(12, "program_step")?,
        ) {
            (Some(p), Some(step)) => Some(ProgramStep {
                program_id: SessionId::parse(&p).map_err(bad_id("program_id"))?,
                step: step.max(0) as usize,
            }),
            _ => None,
        },
    })
}

fn json_text<T: Serialize>(column: &'static str, v: &T) -> Result<String, IndexError> {
    serde_json::to_string(v).map_err(|source| IndexError::Json { column, source })
}

/// The replica name of a server that was given none (one node).
pub const DEFAULT_REPLICA: &str = "local";

/// Add or replace a session's row (an upsert both engines know).
const PUT_SESSION: &str = "INSERT INTO sessions (id, owner, trainee, mode, course, created_at_ms, state, settings, summary, run_id, recording_bytes, program_id, program_step, guidance, passed, assisted, replica)
     VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10, $11, $12, $13, $14, $15, $16, $17)
     ON CONFLICT (id) DO UPDATE SET owner = excluded.owner, trainee = excluded.trainee,
       mode = excluded.mode, course = excluded.course, created_at_ms = excluded.created_at_ms,
       state = excluded.state, settings = excluded.settings, summary = excluded.summary,
       run_id = excluded.run_id, recording_bytes = excluded.recording_bytes,
       program_id = excluded.program_id, program_step = excluded.program_step,
       guidance = excluded.guidance, passed = excluded.passed, assisted = excluded.assisted,
       replica = excluded.replica";

impl Index {
    /// Open (create, migrate) the index at `target`. PostgreSQL is driven
    /// on the current tokio runtime (call this inside one).
    pub fn connect(target: &IndexTarget) -> Result<Self, IndexError> {
        match target {
            IndexTarget::Sqlite(path) => Self::open(path),
            IndexTarget::Postgres(url) => {
                let handle = tokio::runtime::Handle::try_current().map_err(|_| {
                    IndexError::Config("PostgreSQL needs the server's runtime".into())
                })?;
                Self::postgres(url, handle)
            }
        }
    }

    /// Open (create, migrate) the SQLite index at `path`.
    pub fn open(path: &Path) -> Result<Self, IndexError> {
        Self::sqlite_at(path, MIGRATIONS.len())
    }

    /// An SQLite index in memory (tests).
    pub fn in_memory() -> Result<Self, IndexError> {
        Self::migrated(Db::Sqlite(sqlite::Sqlite::in_memory()?), MIGRATIONS.len())
    }

    /// Connect to (and migrate) the PostgreSQL index at `url`, driven on
    /// `handle`'s runtime.
    pub fn postgres(url: &str, handle: tokio::runtime::Handle) -> Result<Self, IndexError> {
        Self::postgres_at(url, handle, MIGRATIONS.len())
    }

    /// The SQLite index at `path`, migrated only as far as schema
    /// `version` (upgrade tests build an older index this way).
    pub fn sqlite_at(path: &Path, version: usize) -> Result<Self, IndexError> {
        Self::migrated(Db::Sqlite(sqlite::Sqlite::open(path)?), version)
    }

    /// The PostgreSQL index at `url`, migrated only as far as schema
    /// `version` (upgrade tests).
    pub fn postgres_at(
        url: &str,
        handle: tokio::runtime::Handle,
        version: usize,
    ) -> Result<Self, IndexError> {
        Self::migrated(
            Db::Postgres(postgres::Postgres::connect(url, handle)?),
            version,
        )
    }

    fn migrated(db: Db, version: usize) -> Result<Self, IndexError> {
        migrate(&db, version)?;
        Ok(Self {
            db,
            replica: DEFAULT_REPLICA.into(),
        })
    }

    /// This handle serving replica `name` (default [`DEFAULT_REPLICA`]).
    pub fn for_replica(mut self, name: &str) -> Self {
        self.replica = name.into();
        self
    }

    /// The replica this handle serves.
    pub fn replica(&self) -> &str {
        &self.replica
    }

    /// The engine's name (`sqlite`, `postgres`).
    pub fn engine(&self) -> &'static str {
        self.db.engine()
    }

    /// Run one statement as it is (tests write rows as an older version
    /// did; maintenance). `$1`… placeholders, bound to `params`.
    pub fn execute_raw(&self, sql: &str, params: &[Value]) -> Result<u64, IndexError> {
        self.db.run(|c| c.execute(sql, params))
    }

    /// The schema version in force.
    pub fn version(&self) -> Result<i64, IndexError> {
        self.db
            .transaction(Some(postgres::MIGRATION_LOCK), |c| c.schema_version())
    }

    /// Add (or replace) a session.
    pub fn put(&self, row: &SessionRow) -> Result<(), IndexError> {
        let summary = row
            .summary
            .as_ref()
            .map(|s| json_text("summary", s))
            .transpose()?;
        let params = [
            row.id.to_string().into(),
            row.owner.as_str().into(),
            row.trainee.as_str().into(),
            row.mode.into(),
            row.course.as_str().into(),
            row.created_at_ms.into(),
            row.state.into(),
            json_text("settings", &row.settings)?.into(),
            summary.into(),
            row.run_id.map(|r| r.to_string()).into(),
            row.recording_bytes.map(|b| b as i64).into(),
            row.program.map(|p| p.program_id.to_string()).into(),
            row.program.map(|p| p.step as i64).into(),
            guidance_of(&row.settings).name().into(),
            row.summary.as_ref().and_then(passed_of).into(),
            row.summary.as_ref().and_then(assisted_of).into(),
            self.replica.as_ref().into(),
        ];
        self.db.run(|c| c.execute(PUT_SESSION, &params)).map(drop)
    }

    /// Change a session's state.
    pub fn set_state(&self, id: SessionId, state: SessionState) -> Result<(), IndexError> {
        self.db
            .run(|c| {
                c.execute(
                    "UPDATE sessions SET state = $2 WHERE id = $1",
                    &[id.to_string().into(), state.into()],
                )
            })
            .map(drop)
    }

    /// Record the end of a session.
    pub fn finish(
        &self,
        id: SessionId,
        state: SessionState,
        summary: &SummaryRecord,
        recording_bytes: Option<u64>,
    ) -> Result<(), IndexError> {
        let params = [
            id.to_string().into(),
            state.into(),
            json_text("summary", summary)?.into(),
            recording_bytes.map(|b| b as i64).into(),
            passed_of(summary).into(),
            assisted_of(summary).into(),
        ];
        self.db
            .run(|c| {
                c.execute(
                    "UPDATE sessions SET state = $2, summary = $3, recording_bytes = $4, passed = $5, assisted = $6 WHERE id = $1",
                    &params,
                )
            })
            .map(drop)
    }

    /// One session.
    pub fn get(&self, id: SessionId) -> Result<Option<SessionRow>, IndexError> {
        let sql = format!("SELECT {SESSION_COLUMNS} FROM sessions WHERE id = $1");
        self.db
            .run(|c| c.query_opt(&sql, &[id.to_string().into()]))?
            .as_ref()
            .map(decode)
            .transpose()
    }

    /// Sessions matching `f`, newest first.
    pub fn list(&self, f: &Filter) -> Result<Vec<SessionRow>, IndexError> {
        let sql = format!(
            "SELECT {SESSION_COLUMNS} FROM sessions
             WHERE (CAST($1 AS TEXT) IS NULL OR owner = $1) AND (CAST($2 AS TEXT) IS NULL OR trainee = $2)
               AND (CAST($3 AS TEXT) IS NULL OR mode = $3) AND (CAST($4 AS BIGINT) IS NULL OR created_at_ms >= $4)
               AND (CAST($5 AS BIGINT) IS NULL OR created_at_ms < $5)
               AND (CAST($6 AS TEXT) IS NULL OR course = $6) AND (CAST($7 AS TEXT) IS NULL OR guidance = $7)
               AND (CAST($8 AS BIGINT) IS NULL OR passed = $8) AND (CAST($9 AS BIGINT) IS NULL OR assisted = $9)
               AND (CAST($10 AS TEXT) IS NULL OR program_id = $10)
             ORDER BY created_at_ms DESC, id LIMIT $11"
        );
        let params = [
            f.owner.clone().into(),
            f.trainee.clone().into(),
            f.mode.into(),
            f.since_ms.into(),
            f.until_ms.into(),
            f.course.clone().into(),
            f.guidance.map(GuidanceChoice::name).into(),
            f.passed.into(),
            f.assisted.into(),
            f.program_id.map(|p| p.to_string()).into(),
            i64::from(f.limit).into(),
        ];
        let rows = self.db.run(|c| c.query(&sql, &params))?;
        rows.iter().map(decode).collect()
    }

    /// This replica's sessions the index says are not over (after a
    /// crash: none of them is live), and those no replica owns (written
    /// before replicas were recorded).
    pub fn unfinished(&self) -> Result<Vec<SessionId>, IndexError> {
        let rows = self.db.run(|c| {
            c.query(
                "SELECT id FROM sessions WHERE state NOT IN ('finished', 'aborted')
                   AND (replica IS NULL OR replica = $1) ORDER BY id",
                &[self.replica.as_ref().into()],
            )
        })?;
        Ok(rows
            .iter()
            .filter_map(|r| r.text(0, "id").ok())
            .filter_map(|s| SessionId::parse(&s).ok())
            .collect())
    }

    /// Remove a session's row.
    pub fn delete(&self, id: SessionId) -> Result<bool, IndexError> {
        let n = self.db.run(|c| {
            c.execute(
                "DELETE FROM sessions WHERE id = $1",
                &[id.to_string().into()],
            )
        })?;
        Ok(n > 0)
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
