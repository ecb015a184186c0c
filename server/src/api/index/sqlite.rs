//! The SQLite driver of the index (the embedded default): one connection
//! behind a mutex, WAL journal. The schema version is `PRAGMA
//! user_version`, as data dirs written before PostgreSQL was supported
//! keep it.

use std::path::Path;
use std::sync::{Arc, Mutex};

use rusqlite::Connection;
use rusqlite::types::{ToSqlOutput, ValueRef};

use super::IndexError;
use super::db::{Conn, Row, Value};

/// An SQLite index database.
#[derive(Debug, Clone)]
pub struct Sqlite {
    conn: Arc<Mutex<Connection>>,
}

impl Sqlite {
    /// Open (create) the file at `path`.
    pub fn open(path: &Path) -> Result<Self, IndexError> {
        Self::from_connection(Connection::open(path)?)
    }

    /// A database in memory (tests).
    pub fn in_memory() -> Result<Self, IndexError> {
        Self::from_connection(Connection::open_in_memory()?)
    }

    fn from_connection(conn: Connection) -> Result<Self, IndexError> {
        let patience = std::time::Duration::from_secs(5);
        conn.busy_timeout(patience)?;
        // WAL: readers do not block the writer; NORMAL sync is durable
        // enough for an index that can be rebuilt from the recordings.
        // Switching a new file to WAL needs it to itself, and SQLite
        // answers "database is locked" at once, without its busy handler,
        // while a second opener (two processes starting on one data dir)
        // has it open: retried until the same patience is spent (the index
        // suite's two-openers case failed about 1 run in 20 without).
        let deadline = std::time::Instant::now() + patience;
        loop {
            match conn.pragma_update(None, "journal_mode", "WAL") {
                Err(rusqlite::Error::SqliteFailure(e, _))
                    if e.code == rusqlite::ErrorCode::DatabaseBusy
                        && std::time::Instant::now() < deadline =>
                {
                    std::thread::sleep(std::time::Duration::from_millis(5));
                }
                other => break other?,
            }
        }
        conn.pragma_update(None, "synchronous", "NORMAL")?;
        Ok(Self {
            conn: Arc::new(Mutex::new(conn)),
        })
    }

    pub(super) fn run<T>(
        &self,
        f: impl FnOnce(&mut dyn Conn) -> Result<T, IndexError>,
    ) -> Result<T, IndexError> {
        let conn = self.conn.lock().map_err(|_| IndexError::Poisoned)?;
        f(&mut Plain(&conn))
    }

    pub(super) fn transaction<T>(
        &self,
        f: impl FnOnce(&mut dyn Conn) -> Result<T, IndexError>,
    ) -> Result<T, IndexError> {
        let mut conn = self.conn.lock().map_err(|_| IndexError::Poisoned)?;
        // IMMEDIATE: the write lock first, so two connections migrating one
        // file wait for each other instead of failing on the upgrade.
        let tx = conn.transaction_with_behavior(rusqlite::TransactionBehavior::Immediate)?;
        let out = f(&mut Plain(&tx))?;
        tx.commit()?;
        Ok(out)
    }
}

/// A connection or transaction (both deref to `Connection`).
struct Plain<'c>(&'c Connection);

/// SQLite numbers placeholders `?N`; the shared statements write `$N`
/// (and no `$` anywhere else: they are ours, with no literals holding one).
fn dialect(sql: &str) -> std::borrow::Cow<'_, str> {
    if sql.contains('$') {
        sql.replace('$', "?").into()
    } else {
        sql.into()
    }
}

fn bind(v: &Value) -> ToSqlOutput<'_> {
    match v {
        Value::Null => ToSqlOutput::Owned(rusqlite::types::Value::Null),
        Value::Int(i) => ToSqlOutput::Owned(rusqlite::types::Value::Integer(*i)),
        Value::Real(x) => ToSqlOutput::Owned(rusqlite::types::Value::Real(*x)),
        Value::Text(s) => ToSqlOutput::Borrowed(ValueRef::Text(s.as_bytes())),
    }
}

struct Bound<'a>(&'a Value);

impl rusqlite::ToSql for Bound<'_> {
    fn to_sql(&self) -> rusqlite::Result<ToSqlOutput<'_>> {
        Ok(bind(self.0))
    }
}

fn params(values: &[Value]) -> Vec<Bound<'_>> {
    values.iter().map(Bound).collect()
}

fn read(r: &rusqlite::Row<'_>, columns: usize) -> rusqlite::Result<Row> {
    (0..columns)
        .map(|k| {
            Ok(match r.get_ref(k)? {
                ValueRef::Null => Value::Null,
                ValueRef::Integer(i) => Value::Int(i),
                ValueRef::Real(x) => Value::Real(x),
                ValueRef::Text(t) => Value::Text(String::from_utf8_lossy(t).into_owned()),
                ValueRef::Blob(b) => Value::Text(String::from_utf8_lossy(b).into_owned()),
            })
        })
        .collect::<rusqlite::Result<Vec<_>>>()
        .map(Row)
}

impl Conn for Plain<'_> {
    fn execute(&mut self, sql: &str, values: &[Value]) -> Result<u64, IndexError> {
        let mut stmt = self.0.prepare_cached(&dialect(sql))?;
        let changed = stmt.execute(rusqlite::params_from_iter(params(values)))?;
        Ok(changed as u64)
    }

    fn query(&mut self, sql: &str, values: &[Value]) -> Result<Vec<Row>, IndexError> {
        let mut stmt = self.0.prepare_cached(&dialect(sql))?;
        let columns = stmt.column_count();
        let rows = stmt
            .query_map(rusqlite::params_from_iter(params(values)), |r| {
                read(r, columns)
            })?
            .collect::<rusqlite::Result<Vec<_>>>()?;
        Ok(rows)
    }

    fn batch(&mut self, sql: &str) -> Result<(), IndexError> {
        Ok(self.0.execute_batch(sql)?)
    }

    fn schema_version(&mut self) -> Result<i64, IndexError> {
        Ok(self
            .0
            .pragma_query_value(None, "user_version", |r| r.get(0))?)
    }

    fn set_schema_version(&mut self, version: i64) -> Result<(), IndexError> {
        Ok(self.0.pragma_update(None, "user_version", version)?)
    }
}
