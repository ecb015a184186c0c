//! The recording store: one MCAP file per session, kept in the data dir
//! (the default) or as objects `<prefix>/<id>.mcap` in an S3 bucket
//! ([`StoreTarget`]). One type, [`Store`], local or remote inside.
//!
//! Either way a live recording is written to the data dir as
//! `<id>.mcap.partial` and finished through [`Store::publish`]. Locally
//! that renames it to `<id>.mcap`. With S3 it uploads it (one request, or
//! a multipart upload for a large file) and only then returns; the file
//! then moves to the bounded read cache (`cache/`, see [`cache`]). An
//! upload that fails leaves the finished file in the data dir as
//! `<id>.mcap` — the spool of uploads pending — and [`Store::upload_pending`]
//! uploads those later: nothing finished is lost while the service is down.
//! Readers ask for [`Store::local_copy`] (downloaded into the cache if need
//! be) or stream ranges of it ([`Store::open_recording`]).
//!
//! Ids are random UUIDs in their canonical lowercase form; a file name or
//! key is only ever built from a parsed [`SessionId`], so no request can
//! name a path outside the data dir or a key outside the prefix. Owns
//! files, objects and renames, not the index. Synchronous methods block on
//! the server's runtime (their callers are threads, not tasks); the
//! `async` ones are for handlers.

pub mod cache;
mod id;
pub mod remote;
pub mod target;

use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use bytes::Bytes;
use futures_util::StreamExt;
use futures_util::stream::BoxStream;

use cache::{CACHE_DIR, Cache};
pub use id::{InvalidId, SessionId};
use remote::Remote;
pub use target::{StoreConfig, StoreTarget, TargetError};

/// Suffix of a finished recording.
pub const RECORDING_SUFFIX: &str = ".mcap";
/// Suffix of a recording being written (or cut off by a crash).
pub const PARTIAL_SUFFIX: &str = ".mcap.partial";
/// Suffix of a repair in progress (deleted and redone if found at start-up).
pub const REPAIRING_SUFFIX: &str = ".mcap.repairing";
/// The index database's file name.
pub const INDEX_FILE: &str = "index.sqlite3";

/// Why the store failed. A remote cause is kept as a field, not as the
/// error's `source()`: its message already holds its own chain (the
/// client's errors print their sources), which logs would repeat.
#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    /// A file or folder of the data dir.
    #[error("{path}: {source}")]
    Io {
        /// The path.
        path: PathBuf,
        /// The error.
        source: std::io::Error,
    },
    /// A request to the object store failed.
    #[error("recording store s3://{bucket}/{key}: {cause}")]
    Remote {
        /// The bucket.
        bucket: String,
        /// The object's key.
        key: String,
        /// The client's error.
        cause: object_store::Error,
    },
    /// The bucket is not there.
    #[error("recording store: bucket `{bucket}` does not exist")]
    NoBucket {
        /// The bucket.
        bucket: String,
    },
    /// A finished recording could not be uploaded; it is kept in the data
    /// dir for [`Store::upload_pending`].
    #[error("{path} is kept for a later upload: {cause}")]
    Pending {
        /// Where the finished file now is.
        path: PathBuf,
        /// Why the upload failed.
        cause: Box<StoreError>,
    },
    /// The store's settings (the client could not be built, a bad part
    /// size, no runtime).
    #[error("recording store: {0}")]
    Config(String),
    /// The service did not answer at open.
    #[error("recording store {url} does not answer: {cause}")]
    Unreachable {
        /// `s3://bucket/prefix`.
        url: String,
        /// Why.
        cause: Box<StoreError>,
    },
}

impl StoreError {
    fn io(path: &Path) -> impl FnOnce(std::io::Error) -> Self + '_ {
        move |source| Self::Io {
            path: path.to_owned(),
            source,
        }
    }

    /// The object store does not answer, or refuses (as opposed to a
    /// local file being wrong): the caller may try again later.
    pub fn is_unavailable(&self) -> bool {
        match self {
            Self::Remote { cause, .. } => !matches!(cause, object_store::Error::NotFound { .. }),
            Self::NoBucket { .. } | Self::Pending { .. } | Self::Unreachable { .. } => true,
            Self::Io { .. } | Self::Config(_) => false,
        }
    }

    /// A finished recording was kept for a later upload (nothing is lost).
    pub fn is_pending(&self) -> bool {
        matches!(self, Self::Pending { .. })
    }
}

/// A finished recording, published.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Published {
    /// Its local copy (the data dir's file; with S3, the cache's).
    pub path: PathBuf,
    /// Its size.
    pub bytes: u64,
}

/// A finished recording to stream ([`Store::open_recording`]).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Recording {
    id: SessionId,
    /// Its size, bytes.
    pub size: u64,
    /// A file of the data dir (local store, or an upload pending), else
    /// the object.
    file: Option<PathBuf>,
}

/// The S3 half of a store: the bucket and the local read cache.
#[derive(Debug)]
struct S3 {
    remote: Remote,
    cache: Cache,
}

#[derive(Debug)]
struct Inner {
    dir: PathBuf,
    s3: Option<S3>,
}

/// The recording store (cheap to clone: one shared inside).
#[derive(Debug, Clone)]
pub struct Store {
    inner: Arc<Inner>,
}

impl Store {
    /// Open (create) the data dir as a local store.
    pub fn open(dir: &Path) -> Result<Self, StoreError> {
        std::fs::create_dir_all(dir).map_err(StoreError::io(dir))?;
        Ok(Self {
            inner: Arc::new(Inner {
                dir: dir.to_owned(),
                s3: None,
            }),
        })
    }

    /// Open the store at `target` with `dir` as its data dir (with S3: the
    /// spool of live recordings and uploads pending, and the read cache),
    /// configured by `config`. S3 is driven on the current tokio runtime
    /// (call this inside one), and must answer one request here: a wrong
    /// endpoint, bucket or credentials fail now, by name.
    pub fn open_at(
        dir: &Path,
        target: &StoreTarget,
        config: &StoreConfig,
    ) -> Result<Self, StoreError> {
        let StoreTarget::S3 { bucket, prefix } = target else {
            return Self::open(dir);
        };
        let handle = tokio::runtime::Handle::try_current()
            .map_err(|_| StoreError::Config("S3 needs the server's runtime".into()))?;
        std::fs::create_dir_all(dir).map_err(StoreError::io(dir))?;
        let remote = Remote::new(bucket, prefix, handle, config.part_bytes())?;
        remote.block_on(remote.check()).map_err(|e| match e {
            StoreError::NoBucket { .. } => e,
            other => StoreError::Unreachable {
                url: remote.url(),
                cause: Box::new(other),
            },
        })?;
        let cache = Cache::open(dir.join(CACHE_DIR), config.cache_files)?;
        Ok(Self {
            inner: Arc::new(Inner {
                dir: dir.to_owned(),
                s3: Some(S3 { remote, cache }),
            }),
        })
    }

    /// The data dir.
    pub fn dir(&self) -> &Path {
        &self.inner.dir
    }

    /// Where recordings are kept, for logs: the data dir or `s3://…`.
    pub fn describe(&self) -> String {
        match &self.inner.s3 {
            Some(s3) => s3.remote.url(),
            None => self.inner.dir.display().to_string(),
        }
    }

    fn file(&self, id: SessionId, suffix: &str) -> PathBuf {
        self.inner.dir.join(format!("{id}{suffix}"))
    }

    /// Where a recording is written.
    pub fn partial_path(&self, id: SessionId) -> PathBuf {
        self.file(id, PARTIAL_SUFFIX)
    }

    /// Where a finished recording lives in the data dir (with S3: only
    /// while its upload is pending).
    pub fn recording_path(&self, id: SessionId) -> PathBuf {
        self.file(id, RECORDING_SUFFIX)
    }

    /// Where a repair writes before its rename.
    pub fn repairing_path(&self, id: SessionId) -> PathBuf {
        self.file(id, REPAIRING_SUFFIX)
    }

    /// Publish the finished file `from` (`<id>.mcap.partial` or a repair)
    /// as `id`'s recording. Locally: renamed to `<id>.mcap`. With S3:
    /// uploaded to `<prefix>/<id>.mcap`, then moved into the read cache;
    /// if the upload fails the file is renamed to `<id>.mcap` in the data
    /// dir and [`StoreError::Pending`] names the cause (see
    /// [`Store::upload_pending`]). Blocks until done.
    pub fn publish(&self, from: &Path, id: SessionId) -> Result<Published, StoreError> {
        let bytes = std::fs::metadata(from).map_err(StoreError::io(from))?.len();
        let Some(s3) = &self.inner.s3 else {
            let to = self.recording_path(id);
            std::fs::rename(from, &to).map_err(StoreError::io(from))?;
            return Ok(Published { path: to, bytes });
        };
        match s3.remote.block_on(s3.remote.upload(from, id)) {
            Ok(()) => Ok(Published {
                path: s3.cache.insert(from, id)?,
                bytes,
            }),
            Err(e) => {
                let to = self.recording_path(id);
                std::fs::rename(from, &to).map_err(StoreError::io(from))?;
                Err(StoreError::Pending {
                    path: to,
                    cause: Box::new(e),
                })
            }
        }
    }

    /// Finished recordings whose upload is pending: `<id>.mcap` files of
    /// the data dir (none for a local store, where they are the store).
    pub fn pending(&self) -> Result<Vec<SessionId>, StoreError> {
        if self.inner.s3.is_none() {
            return Ok(Vec::new());
        }
        let mut ids = self.ids_with(RECORDING_SUFFIX)?;
        ids.sort();
        Ok(ids)
    }

    /// Upload every pending recording ([`Store::pending`]), oldest id
    /// first, moving each into the read cache; `uploaded(id, bytes)` is
    /// called after each. Stops at the first failure (the service is
    /// likely down: the rest wait for the next sweep) and returns it.
    pub fn upload_pending(
        &self,
        mut uploaded: impl FnMut(SessionId, u64),
    ) -> Result<usize, StoreError> {
        let Some(s3) = &self.inner.s3 else {
            return Ok(0);
        };
        let mut done = 0;
        for id in self.pending()? {
            let path = self.recording_path(id);
            let bytes = match std::fs::metadata(&path) {
                Ok(m) => m.len(),
                // Deleted meanwhile: nothing to upload.
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => continue,
                Err(e) => return Err(StoreError::io(&path)(e)),
            };
            s3.remote.block_on(s3.remote.upload(&path, id))?;
            s3.cache.insert(&path, id)?;
            uploaded(id, bytes);
            done += 1;
        }
        Ok(done)
    }

    /// A local file of `id`'s finished recording, to read: the data dir's
    /// (local store, or an upload pending), else the cache's, downloaded
    /// first if need be (to a temporary name, then renamed: no reader sees
    /// half a file). `None` when there is no such recording. Blocks.
    pub fn local_copy(&self, id: SessionId) -> Result<Option<PathBuf>, StoreError> {
        let here = self.recording_path(id);
        if here.is_file() {
            return Ok(Some(here));
        }
        let Some(s3) = &self.inner.s3 else {
            return Ok(None);
        };
        if let Some(cached) = s3.cache.get(id) {
            return Ok(Some(cached));
        }
        let tmp = s3.cache.temp_path(id);
        match s3.remote.block_on(s3.remote.download(id, &tmp)) {
            Ok(true) => s3.cache.insert(&tmp, id).map(Some),
            Ok(false) => Ok(None),
            Err(e) => {
                // Best effort: a leftover is removed at the next open.
                let _ = std::fs::remove_file(&tmp);
                Err(e)
            }
        }
    }

    /// `id`'s finished recording, to stream ranges of: a file of the data
    /// dir (local store, or an upload pending), else the object (one HEAD
    /// request for its size). `None` when there is none.
    pub async fn open_recording(&self, id: SessionId) -> Result<Option<Recording>, StoreError> {
        let here = self.recording_path(id);
        match tokio::fs::metadata(&here).await {
            Ok(m) if m.is_file() => {
                return Ok(Some(Recording {
                    id,
                    size: m.len(),
                    file: Some(here),
                }));
            }
            Ok(_) => {}
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => return Err(StoreError::io(&here)(e)),
        }
        let Some(s3) = &self.inner.s3 else {
            return Ok(None);
        };
        Ok(s3.remote.size(id).await?.map(|size| Recording {
            id,
            size,
            file: None,
        }))
    }

    /// The bytes `range` (within its size) of a recording opened by
    /// [`Store::open_recording`], as they are read: from the file, or a
    /// ranged GET of the object.
    pub async fn read(
        &self,
        recording: &Recording,
        range: Range<u64>,
    ) -> Result<BoxStream<'static, std::io::Result<Bytes>>, StoreError> {
        use tokio::io::{AsyncReadExt, AsyncSeekExt};
        let opened = match &recording.file {
            Some(path) => Some((path, tokio::fs::File::open(path).await)),
            None => None,
        };
        let (path, mut file) = match (opened, &self.inner.s3) {
            (Some((path, Ok(file))), _) => (path, file),
            // An upload pending when the recording was opened went up since
            // (its file moved to the cache): the object has the same bytes.
            (Some((_, Err(e))), Some(s3)) if e.kind() == std::io::ErrorKind::NotFound => {
                return s3.remote.read(recording.id, range).await;
            }
            (Some((path, Err(e))), _) => return Err(StoreError::io(path)(e)),
            (None, Some(s3)) => return s3.remote.read(recording.id, range).await,
            (None, None) => {
                return Err(StoreError::Config(
                    "an object without a remote store".into(),
                ));
            }
        };
        file.seek(std::io::SeekFrom::Start(range.start))
            .await
            .map_err(StoreError::io(path))?;
        let part = file.take(range.end.saturating_sub(range.start));
        Ok(tokio_util::io::ReaderStream::with_capacity(part, READ_CHUNK_BYTES).boxed())
    }

    /// Check the store: the data dir is there and, with S3, the service
    /// answers one cheap request (a GET of a key never written) and has
    /// the bucket. Blocks.
    pub fn check(&self) -> Result<(), StoreError> {
        std::fs::metadata(self.dir()).map_err(StoreError::io(self.dir()))?;
        match &self.inner.s3 {
            Some(s3) => s3.remote.block_on(s3.remote.check()),
            None => Ok(()),
        }
    }

    /// Recordings cut off by a crash: ids with a `.mcap.partial` file. Stale
    /// `.mcap.repairing` files (a crash during a repair) are removed.
    pub fn partials(&self) -> Result<Vec<SessionId>, StoreError> {
        let mut ids = self.ids_with(PARTIAL_SUFFIX)?;
        for id in self.ids_with(REPAIRING_SUFFIX)? {
            // Best effort: the repair is redone from the partial file.
            let _ = std::fs::remove_file(self.repairing_path(id));
        }
        ids.sort();
        Ok(ids)
    }

    /// Ids of the data dir's files named `<id><suffix>`.
    fn ids_with(&self, suffix: &str) -> Result<Vec<SessionId>, StoreError> {
        let dir = self.dir();
        let mut ids = Vec::new();
        for entry in std::fs::read_dir(dir).map_err(StoreError::io(dir))? {
            let name = entry.map_err(StoreError::io(dir))?.file_name();
            if let Some(stem) = name.to_str().and_then(|n| n.strip_suffix(suffix))
                && let Ok(id) = SessionId::parse(stem)
            {
                ids.push(id);
            }
        }
        Ok(ids)
    }

    /// Remove every file of a session (absent files are fine) and, with
    /// S3, its object and cached copy. Blocks.
    pub fn delete(&self, id: SessionId) -> Result<(), StoreError> {
        if let Some(s3) = &self.inner.s3 {
            s3.remote.block_on(s3.remote.delete(id))?;
            s3.cache.remove(id)?;
        }
        for path in [
            self.recording_path(id),
            self.partial_path(id),
            self.repairing_path(id),
        ] {
            match std::fs::remove_file(&path) {
                Ok(()) => {}
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
                Err(source) => return Err(StoreError::Io { path, source }),
            }
        }
        Ok(())
    }
}

/// Bytes read from a file at a time when streaming it: each read is a hop
/// through tokio's blocking pool, so not too few; a download holds one
/// such buffer, so not too many.
const READ_CHUNK_BYTES: usize = 64 * 1024;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paths_stay_in_the_data_dir() -> Result<(), StoreError> {
        let dir = tempfile::tempdir().map_err(StoreError::io(Path::new("")))?;
        let store = Store::open(dir.path())?;
        let id = SessionId::new();
        for p in [store.partial_path(id), store.recording_path(id)] {
            assert_eq!(p.parent(), Some(dir.path()));
        }
        Ok(())
    }

    #[tokio::test(flavor = "multi_thread", worker_threads = 1)]
    async fn a_local_store_publishes_reads_ranges_and_deletes() -> Result<(), StoreError> {
        let dir = tempfile::tempdir().map_err(StoreError::io(Path::new("")))?;
        let store = Store::open_at(dir.path(), &StoreTarget::Local, &StoreConfig::default())?;
        let id = SessionId::new();
        assert_eq!(store.local_copy(id)?, None);
        assert_eq!(store.open_recording(id).await?, None);
        let partial = store.partial_path(id);
        std::fs::write(&partial, b"0123456789").map_err(StoreError::io(&partial))?;
        let published = store.publish(&partial, id)?;
        assert_eq!(published.path, store.recording_path(id));
        assert_eq!(published.bytes, 10);
        assert!(!partial.exists());
        assert_eq!(store.local_copy(id)?, Some(store.recording_path(id)));
        // A local store has no uploads pending: its files are the store.
        assert_eq!(store.pending()?, Vec::new());
        assert_eq!(store.upload_pending(|_, _| {})?, 0);
        let rec = store.open_recording(id).await?;
        let rec = rec.ok_or(StoreError::Config("not found".into()))?;
        assert_eq!(rec.size, 10);
        let mut got = Vec::new();
        let mut body = store.read(&rec, 3..7).await?;
        while let Some(chunk) = body.next().await {
            got.extend_from_slice(&chunk.map_err(StoreError::io(Path::new("")))?);
        }
        assert_eq!(got, b"3456");
        store.check()?;
        store.delete(id)?;
        assert_eq!(store.local_copy(id)?, None);
        Ok(())
    }
}
