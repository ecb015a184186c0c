//! The session store on disk: one MCAP file per session in the data dir,
//! written as `<id>.mcap.partial` and renamed to `<id>.mcap` when finished.
//! Ids are random UUIDs in their canonical lowercase form; a file name is
//! only ever built from a parsed [`SessionId`], so no request can name a
//! path outside the data dir. Owns paths and renames, not the index.

use std::fmt;
use std::path::{Path, PathBuf};

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// Suffix of a finished recording.
pub const RECORDING_SUFFIX: &str = ".mcap";
/// Suffix of a recording being written (or cut off by a crash).
pub const PARTIAL_SUFFIX: &str = ".mcap.partial";
/// Suffix of a repair in progress (deleted and redone if found at start-up).
pub const REPAIRING_SUFFIX: &str = ".mcap.repairing";
/// The index database's file name.
pub const INDEX_FILE: &str = "index.sqlite3";

/// A string that is not an id (its first 80 characters).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("`{0}` is not a valid id")]
pub struct InvalidId(pub String);

/// The id of a session or run: a v4 UUID, canonical lowercase hyphenated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct SessionId(uuid::Uuid);

impl SessionId {
    /// A fresh random id.
    pub fn new() -> Self {
        Self(uuid::Uuid::new_v4())
    }

    /// Parse the canonical form only (36 characters, lowercase, hyphens):
    /// anything else — other UUID spellings included — is refused.
    pub fn parse(s: &str) -> Result<Self, InvalidId> {
        match uuid::Uuid::try_parse(s) {
            Ok(u) if s.len() == 36 && u.hyphenated().to_string() == s => Ok(Self(u)),
            _ => Err(InvalidId(s.chars().take(80).collect())),
        }
    }
}

impl Default for SessionId {
    fn default() -> Self {
        Self::new()
    }
}

impl fmt::Display for SessionId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Display::fmt(&self.0.hyphenated(), f)
    }
}

impl Serialize for SessionId {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

impl<'de> Deserialize<'de> for SessionId {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let s = String::deserialize(d)?;
        SessionId::parse(&s).map_err(serde::de::Error::custom)
    }
}

impl JsonSchema for SessionId {
    fn schema_name() -> std::borrow::Cow<'static, str> {
        "Id".into()
    }

    fn json_schema(_: &mut schemars::SchemaGenerator) -> schemars::Schema {
        schemars::json_schema!({
            "type": "string",
            "format": "uuid",
            "pattern": "^[0-9a-f]{8}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{12}$",
            "description": "A UUID in canonical lowercase form"
        })
    }
}

/// Why the store failed.
#[derive(Debug, thiserror::Error)]
#[error("{path}: {source}")]
pub struct StoreError {
    /// The path.
    pub path: PathBuf,
    /// The error.
    pub source: std::io::Error,
}

/// The data dir.
#[derive(Debug, Clone)]
pub struct Store {
    dir: PathBuf,
}

impl Store {
    /// Open (create) the data dir.
    pub fn open(dir: &Path) -> Result<Self, StoreError> {
        std::fs::create_dir_all(dir).map_err(|source| StoreError {
            path: dir.to_owned(),
            source,
        })?;
        Ok(Self {
            dir: dir.to_owned(),
        })
    }

    /// The data dir.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    fn file(&self, id: SessionId, suffix: &str) -> PathBuf {
        self.dir.join(format!("{id}{suffix}"))
    }

    /// Where a recording is written.
    pub fn partial_path(&self, id: SessionId) -> PathBuf {
        self.file(id, PARTIAL_SUFFIX)
    }

    /// Where a finished recording lives.
    pub fn recording_path(&self, id: SessionId) -> PathBuf {
        self.file(id, RECORDING_SUFFIX)
    }

    /// Where a repair writes before its rename.
    pub fn repairing_path(&self, id: SessionId) -> PathBuf {
        self.file(id, REPAIRING_SUFFIX)
    }

    /// The finished recording, if there is one.
    pub fn recording(&self, id: SessionId) -> Option<PathBuf> {
        let p = self.recording_path(id);
        p.is_file().then_some(p)
    }

    /// Rename `<id>.mcap.partial` (or a repair) to `<id>.mcap`.
    pub fn publish(&self, from: &Path, id: SessionId) -> Result<PathBuf, StoreError> {
        let to = self.recording_path(id);
        std::fs::rename(from, &to).map_err(|source| StoreError {
            path: from.to_owned(),
            source,
        })?;
        Ok(to)
    }

    /// Recordings cut off by a crash: ids with a `.mcap.partial` file. Stale
    /// `.mcap.repairing` files (a crash during a repair) are removed.
    pub fn partials(&self) -> Result<Vec<SessionId>, StoreError> {
        let err = |source| StoreError {
            path: self.dir.clone(),
            source,
        };
        let mut ids = Vec::new();
        for entry in std::fs::read_dir(&self.dir).map_err(err)? {
            let name = entry.map_err(err)?.file_name();
            let Some(name) = name.to_str() else { continue };
            if let Some(stem) = name.strip_suffix(PARTIAL_SUFFIX) {
                if let Ok(id) = SessionId::parse(stem) {
                    ids.push(id);
                }
            } else if let Some(stem) = name.strip_suffix(REPAIRING_SUFFIX)
                && let Ok(id) = SessionId::parse(stem)
            {
                // Best effort: the repair is redone from the partial file.
                let _ = std::fs::remove_file(self.repairing_path(id));
            }
        }
        ids.sort();
        Ok(ids)
    }

    /// Remove every file of a session (absent files are fine).
    pub fn delete(&self, id: SessionId) -> Result<(), StoreError> {
        for path in [
            self.recording_path(id),
            self.partial_path(id),
            self.repairing_path(id),
        ] {
            match std::fs::remove_file(&path) {
                Ok(()) => {}
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
                Err(source) => return Err(StoreError { path, source }),
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_canonical_ids_parse() {
        let id = SessionId::new();
        let s = id.to_string();
        assert_eq!(SessionId::parse(&s).ok(), Some(id));
        for bad in [
            s.to_uppercase(),
            s.replace('-', ""),
            format!("{{{s}}}"),
            format!("urn:uuid:{s}"),
            "../../etc/passwd".to_owned(),
            format!("{s}/../x"),
            format!("..%2F{s}"),
            String::new(),
        ] {
            assert!(SessionId::parse(&bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn paths_stay_in_the_data_dir() -> Result<(), StoreError> {
        let dir = tempfile::tempdir().map_err(|source| StoreError {
            path: PathBuf::new(),
            source,
        })?;
        let store = Store::open(dir.path())?;
        let id = SessionId::new();
        for p in [store.partial_path(id), store.recording_path(id)] {
            assert_eq!(p.parent(), Some(dir.path()));
        }
        Ok(())
    }
}
