//! Automated runs in the index: each run's whole status document.

use serde::Serialize;
use serde::de::DeserializeOwned;

use super::documents::Documents;
use super::{Index, IndexError};
use crate::recording::store::SessionId;

impl Index {
    /// Store a run (its whole status document).
    pub fn put_run<T: Serialize>(
        &self,
        id: SessionId,
        owner: &str,
        created_at_ms: i64,
        body: &T,
    ) -> Result<(), IndexError> {
        self.put_document(Documents::Runs, id, owner, created_at_ms, body)
    }

    /// One run's status document and owner.
    pub fn get_run<T: DeserializeOwned>(
        &self,
        id: SessionId,
    ) -> Result<Option<(String, T)>, IndexError> {
        let row = self.db.run(|c| {
            c.query_opt(
                "SELECT owner, body FROM runs WHERE id = $1",
                &[id.to_string().into()],
            )
        })?;
        row.map(|r| Ok((r.text(0, "runs.owner")?, Documents::Runs.body(&r, 1)?)))
            .transpose()
    }

    /// Runs, newest first (of one owner if given).
    pub fn list_runs<T: DeserializeOwned>(
        &self,
        owner: Option<&str>,
        limit: u32,
    ) -> Result<Vec<T>, IndexError> {
        let rows = self.db.run(|c| {
            c.query(
                "SELECT body FROM runs WHERE (CAST($1 AS TEXT) IS NULL OR owner = $1) ORDER BY created_at_ms DESC, id LIMIT $2",
                &[owner.into(), i64::from(limit).into()],
            )
        })?;
        rows.iter().map(|r| Documents::Runs.body(r, 0)).collect()
    }
}
