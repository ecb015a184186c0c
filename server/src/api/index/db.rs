//! The index's database, whichever engine holds it: one set of SQL
//! statements and one decoding, over two drivers (`sqlite`, `postgres`).
//!
//! Statements are written once, in the dialect both engines share:
//! `$1`-style placeholders (the SQLite driver turns them into SQLite's
//! numbered `?1`), `INSERT … ON CONFLICT … DO UPDATE/NOTHING` upserts,
//! `BIGINT`/`TEXT` columns, and a parameter tested for NULL cast to its
//! type (`CAST($1 AS TEXT) IS NULL`: PostgreSQL must infer every
//! parameter's type from its first use). Values cross as [`Value`]s (integers, reals,
//! text, null) and rows come back as owned [`Row`]s, so the index's queries
//! and their decoding know nothing of the engine. What differs — where the
//! schema version is kept, how concurrent migrations are serialised — is
//! behind [`Conn`].
//!
//! Synchronous by design (the index's callers run on blocking threads); the
//! PostgreSQL driver is async and is driven on the server's runtime.

use super::IndexError;
use super::postgres::Postgres;
use super::sqlite::Sqlite;

/// A value bound to a placeholder or read from a column.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    /// SQL NULL.
    Null,
    /// A 64-bit integer (`BIGINT`; booleans are 0 and 1).
    Int(i64),
    /// A double (`DOUBLE PRECISION`).
    Real(f64),
    /// Text.
    Text(String),
}

impl From<i64> for Value {
    fn from(v: i64) -> Self {
        Self::Int(v)
    }
}

impl From<bool> for Value {
    fn from(v: bool) -> Self {
        Self::Int(i64::from(v))
    }
}

impl From<&str> for Value {
    fn from(v: &str) -> Self {
        Self::Text(v.to_owned())
    }
}

impl From<String> for Value {
    fn from(v: String) -> Self {
        Self::Text(v)
    }
}

impl<T: Into<Value>> From<Option<T>> for Value {
    fn from(v: Option<T>) -> Self {
        v.map_or(Self::Null, Into::into)
    }
}

/// One result row, its columns in the statement's order.
#[derive(Debug, Clone, PartialEq)]
pub struct Row(pub Vec<Value>);

impl Row {
    fn at(&self, k: usize, column: &'static str) -> Result<&Value, IndexError> {
        self.0.get(k).ok_or(IndexError::Decode {
            column,
            why: "missing from the row".into(),
        })
    }

    /// Column `k`, NULL as `None`, else what `pick` takes from it.
    fn opt<T>(
        &self,
        k: usize,
        column: &'static str,
        expected: &str,
        pick: impl FnOnce(&Value) -> Option<T>,
    ) -> Result<Option<T>, IndexError> {
        match self.at(k, column)? {
            Value::Null => Ok(None),
            v => pick(v).map(Some).ok_or_else(|| IndexError::Decode {
                column,
                why: format!("expected {expected}, found {v:?}"),
            }),
        }
    }

    /// A text column that may be NULL.
    pub fn opt_text(&self, k: usize, column: &'static str) -> Result<Option<String>, IndexError> {
        self.opt(k, column, "text", |v| match v {
            Value::Text(s) => Some(s.clone()),
            _ => None,
        })
    }

    /// An integer column that may be NULL.
    pub fn opt_int(&self, k: usize, column: &'static str) -> Result<Option<i64>, IndexError> {
        self.opt(k, column, "an integer", |v| match v {
            Value::Int(i) => Some(*i),
            _ => None,
        })
    }

    /// A text column.
    pub fn text(&self, k: usize, column: &'static str) -> Result<String, IndexError> {
        self.opt_text(k, column)?.ok_or(IndexError::Decode {
            column,
            why: "NULL where text is required".into(),
        })
    }

    /// An integer column.
    pub fn int(&self, k: usize, column: &'static str) -> Result<i64, IndexError> {
        self.opt_int(k, column)?.ok_or(IndexError::Decode {
            column,
            why: "NULL where an integer is required".into(),
        })
    }
}

/// A connection (or a transaction on one) that runs statements.
pub trait Conn {
    /// Run one statement; the number of rows it changed.
    fn execute(&mut self, sql: &str, params: &[Value]) -> Result<u64, IndexError>;
    /// Run one query; its rows.
    fn query(&mut self, sql: &str, params: &[Value]) -> Result<Vec<Row>, IndexError>;
    /// Run several statements separated by `;` (no parameters).
    fn batch(&mut self, sql: &str) -> Result<(), IndexError>;
    /// The schema version in force (0 for an empty database).
    fn schema_version(&mut self) -> Result<i64, IndexError>;
    /// Record the schema version (inside the migration's transaction).
    fn set_schema_version(&mut self, version: i64) -> Result<(), IndexError>;
}

impl dyn Conn + '_ {
    /// The first row of a query, if any.
    pub fn query_opt(&mut self, sql: &str, params: &[Value]) -> Result<Option<Row>, IndexError> {
        Ok(self.query(sql, params)?.into_iter().next())
    }
}

/// Which engine holds the index.
#[derive(Debug, Clone)]
pub enum Db {
    /// An SQLite file (the embedded default) or memory.
    Sqlite(Sqlite),
    /// A PostgreSQL database, shared by every replica.
    Postgres(Postgres),
}

impl Db {
    /// Run `f` on a connection, outside any transaction.
    pub fn run<T>(
        &self,
        f: impl FnOnce(&mut dyn Conn) -> Result<T, IndexError>,
    ) -> Result<T, IndexError> {
        match self {
            Self::Sqlite(db) => db.run(f),
            Self::Postgres(db) => db.run(f),
        }
    }

    /// Run `f` in one transaction: committed if it returns `Ok`, rolled
    /// back otherwise. On PostgreSQL, `lock` first takes that
    /// transaction-scoped advisory lock (migrations: one replica at a time).
    pub fn transaction<T>(
        &self,
        lock: Option<i64>,
        f: impl FnOnce(&mut dyn Conn) -> Result<T, IndexError>,
    ) -> Result<T, IndexError> {
        match self {
            Self::Sqlite(db) => db.transaction(f),
            Self::Postgres(db) => db.transaction(lock, f),
        }
    }

    /// The engine's name, for logs and health checks.
    pub fn engine(&self) -> &'static str {
        match self {
            Self::Sqlite(_) => "sqlite",
            Self::Postgres(_) => "postgres",
        }
    }
}
