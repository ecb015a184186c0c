//! What the index knows of a session's recording beyond its end: the size
//! of a recording whose upload was pending when the session finished, set
//! once the upload succeeds (the recording store's sweep).

use super::{Index, IndexError};
use crate::recording::store::SessionId;

impl Index {
    /// Set the size of `id`'s recording; `false` if there is no such row
    /// (deleted meanwhile, or a file the index never had).
    pub fn set_recording_bytes(&self, id: SessionId, bytes: u64) -> Result<bool, IndexError> {
        let bytes = i64::try_from(bytes).unwrap_or(i64::MAX);
        let n = self.db.run(|c| {
            c.execute(
                "UPDATE sessions SET recording_bytes = $2 WHERE id = $1",
                &[id.to_string().into(), bytes.into()],
            )
        })?;
        Ok(n > 0)
    }
}
