//! The local read cache of a remote store: finished recordings under
//! `<data-dir>/cache/`, one `<id>.mcap` each — those this replica uploaded
//! and those it downloaded to read (trace, geometry, expert path). At most
//! `store.cache_files` are kept (64 by default); beyond that the oldest by modification time
//! go (a read touches its file, so the least recently used go first). The
//! bucket holds every recording: evicting loses nothing.
//!
//! Files appear only by rename, so a reader never sees half a file:
//! downloads are written to a temporary name first ([`Cache::temp_path`]).
//! A file evicted while a reader has it open stays readable to that reader
//! (Unix semantics); a path handed out may be evicted before it is opened
//! only after that many other recordings were cached in between.

use std::path::{Path, PathBuf};
use std::time::SystemTime;

use super::{RECORDING_SUFFIX, SessionId, StoreError};

/// The cache folder's name in the data dir.
pub const CACHE_DIR: &str = "cache";

/// Suffix of a download in progress (removed at open: a crash left it).
const TEMP_SUFFIX: &str = ".download";

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> StoreError + '_ {
    move |source| StoreError::Io {
        path: path.to_owned(),
        source,
    }
}

/// The cache folder and its bound.
#[derive(Debug, Clone)]
pub struct Cache {
    dir: PathBuf,
    max_files: usize,
}

impl Cache {
    /// Open (create) the cache at `dir`, keeping at most `max_files`;
    /// downloads a crash cut off are removed.
    pub fn open(dir: PathBuf, max_files: usize) -> Result<Self, StoreError> {
        std::fs::create_dir_all(&dir).map_err(io(&dir))?;
        for entry in std::fs::read_dir(&dir).map_err(io(&dir))? {
            let path = entry.map_err(io(&dir))?.path();
            if path.to_str().is_some_and(|p| p.ends_with(TEMP_SUFFIX)) {
                // Best effort: a leftover is harmless, only space.
                let _ = std::fs::remove_file(&path);
            }
        }
        Ok(Self { dir, max_files })
    }

    /// The cached copy's path (whether or not it is there).
    pub fn path(&self, id: SessionId) -> PathBuf {
        self.dir.join(format!("{id}{RECORDING_SUFFIX}"))
    }

    /// A fresh temporary path for a download of `id`.
    pub fn temp_path(&self, id: SessionId) -> PathBuf {
        self.dir
            .join(format!("{id}.{}{TEMP_SUFFIX}", uuid::Uuid::new_v4()))
    }

    /// The cached copy, touched (it is now the most recently used), if
    /// there is one.
    pub fn get(&self, id: SessionId) -> Option<PathBuf> {
        let path = self.path(id);
        if !path.is_file() {
            return None;
        }
        // Best effort: an untouched file is only evicted a little early.
        if let Ok(file) = std::fs::File::options().write(true).open(&path) {
            let _ = file.set_modified(SystemTime::now());
        }
        Some(path)
    }

    /// Move the finished file `from` into the cache as `id`'s copy and
    /// evict beyond the bound; the copy's path.
    pub fn insert(&self, from: &Path, id: SessionId) -> Result<PathBuf, StoreError> {
        let to = self.path(id);
        std::fs::rename(from, &to).map_err(io(from))?;
        if let Ok(file) = std::fs::File::options().write(true).open(&to) {
            // A rename keeps the file's time; the newest entry must not be
            // the first to go. Best effort, as in `get`.
            let _ = file.set_modified(SystemTime::now());
        }
        self.evict()?;
        Ok(to)
    }

    /// Remove `id`'s copy (absent is fine).
    pub fn remove(&self, id: SessionId) -> Result<(), StoreError> {
        let path = self.path(id);
        match std::fs::remove_file(&path) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(io(&path)(e)),
            _ => Ok(()),
        }
    }

    /// Remove the oldest recordings beyond the bound (by modification
    /// time, then name, so equal times evict in a fixed order).
    pub fn evict(&self) -> Result<usize, StoreError> {
        let mut files: Vec<(SystemTime, PathBuf)> = Vec::new();
        for entry in std::fs::read_dir(&self.dir).map_err(io(&self.dir))? {
            let entry = entry.map_err(io(&self.dir))?;
            let path = entry.path();
            if !path.to_str().is_some_and(|p| p.ends_with(RECORDING_SUFFIX)) {
                continue;
            }
            // A file gone meanwhile (deleted, evicted by another call) is skipped.
            if let Ok(modified) = entry.metadata().and_then(|m| m.modified()) {
                files.push((modified, path));
            }
        }
        if files.len() <= self.max_files {
            return Ok(0);
        }
        files.sort();
        let excess = files.len() - self.max_files;
        let mut removed = 0;
        for (_, path) in files.into_iter().take(excess) {
            match std::fs::remove_file(&path) {
                Ok(()) => removed += 1,
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
                Err(e) => return Err(io(&path)(e)),
            }
        }
        Ok(removed)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    fn at(path: &Path, secs: u64) {
        let file = std::fs::File::options()
            .write(true)
            .open(path)
            .unwrap_or_else(|e| panic!("{e}"));
        file.set_modified(SystemTime::UNIX_EPOCH + Duration::from_secs(secs))
            .unwrap_or_else(|e| panic!("{e}"));
    }

    #[test]
    fn the_oldest_go_beyond_the_bound_and_reads_count_as_use() {
        let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
        let cache = Cache::open(dir.path().join("cache"), 2).unwrap_or_else(|e| panic!("{e}"));
        let ids: Vec<SessionId> = (0..4).map(|_| SessionId::new()).collect();
        let staged = |k: usize| {
            let p = dir.path().join(format!("staged-{k}"));
            std::fs::write(&p, [k as u8]).unwrap_or_else(|e| panic!("{e}"));
            p
        };
        // Two fit: nothing goes.
        for (k, id) in ids.iter().take(2).enumerate() {
            cache
                .insert(&staged(k), *id)
                .unwrap_or_else(|e| panic!("{e}"));
        }
        at(&cache.path(ids[0]), 1_000);
        at(&cache.path(ids[1]), 2_000);
        assert_eq!(cache.evict().ok(), Some(0));
        // Reading the older one makes it the newest; the next insert then
        // evicts the other.
        assert_eq!(cache.get(ids[0]), Some(cache.path(ids[0])));
        cache
            .insert(&staged(2), ids[2])
            .unwrap_or_else(|e| panic!("{e}"));
        assert!(cache.path(ids[0]).exists());
        assert!(!cache.path(ids[1]).exists(), "the least recently used went");
        assert!(cache.path(ids[2]).exists());
        assert_eq!(cache.get(ids[1]), None);
        // Files that are not recordings are never counted nor evicted.
        let other = dir.path().join("cache").join("notes.txt");
        std::fs::write(&other, b"x").unwrap_or_else(|e| panic!("{e}"));
        at(&other, 1);
        cache
            .insert(&staged(3), ids[3])
            .unwrap_or_else(|e| panic!("{e}"));
        assert!(other.exists());
        let kept = ids.iter().filter(|id| cache.path(**id).exists()).count();
        assert_eq!(kept, 2);
    }

    #[test]
    fn leftover_downloads_are_removed_at_open() {
        let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
        let cache = Cache::open(dir.path().to_owned(), 4).unwrap_or_else(|e| panic!("{e}"));
        let tmp = cache.temp_path(SessionId::new());
        std::fs::write(&tmp, b"half").unwrap_or_else(|e| panic!("{e}"));
        let kept = cache.path(SessionId::new());
        std::fs::write(&kept, b"whole").unwrap_or_else(|e| panic!("{e}"));
        Cache::open(dir.path().to_owned(), 4).unwrap_or_else(|e| panic!("{e}"));
        assert!(!tmp.exists() && kept.exists());
    }
}
