//! Tables of whole JSON documents — `runs` (a run's status) and
//! `programs` (a training program): an id, an owner, a creation time and
//! the body, stored and read back the same way for both.

use serde::Serialize;
use serde::de::DeserializeOwned;

use super::db::{Row, Value};
use super::{Index, IndexError, json_text};
use crate::recording::store::SessionId;

/// Which document table.
#[derive(Debug, Clone, Copy)]
pub(super) enum Documents {
    /// Automated runs.
    Runs,
    /// Training programs.
    Programs,
}

impl Documents {
    /// The table's name.
    pub(super) fn table(self) -> &'static str {
        match self {
            Self::Runs => "runs",
            Self::Programs => "programs",
        }
    }

    /// The body column, for messages.
    fn body_column(self) -> &'static str {
        match self {
            Self::Runs => "runs.body",
            Self::Programs => "programs.body",
        }
    }

    /// The document in column `k` of `row`.
    pub(super) fn body<T: DeserializeOwned>(self, row: &Row, k: usize) -> Result<T, IndexError> {
        let column = self.body_column();
        serde_json::from_str(&row.text(k, column)?)
            .map_err(|source| IndexError::Json { column, source })
    }
}

impl Index {
    /// The upsert of a document: its SQL and parameters.
    pub(super) fn document_statement<T: Serialize>(
        &self,
        table: Documents,
        id: SessionId,
        owner: &str,
        created_at_ms: i64,
        body: &T,
    ) -> Result<(String, [Value; 4]), IndexError> {
        let params = [
            id.to_string().into(),
            owner.into(),
            created_at_ms.into(),
            json_text(table.body_column(), body)?.into(),
        ];
        let sql = format!(
            "INSERT INTO {} (id, owner, created_at_ms, body) VALUES ($1, $2, $3, $4)
             ON CONFLICT (id) DO UPDATE SET owner = excluded.owner,
               created_at_ms = excluded.created_at_ms, body = excluded.body",
            table.table()
        );
        Ok((sql, params))
    }

    /// Add or replace a document.
    pub(super) fn put_document<T: Serialize>(
        &self,
        table: Documents,
        id: SessionId,
        owner: &str,
        created_at_ms: i64,
        body: &T,
    ) -> Result<(), IndexError> {
        let (sql, params) = self.document_statement(table, id, owner, created_at_ms, body)?;
        self.db.run(|c| c.execute(&sql, &params)).map(drop)
    }
}
