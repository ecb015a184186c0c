//! Where the recordings are kept, as given on the command line
//! (`--store`): the local data dir (the default) or a bucket and key
//! prefix of an S3-compatible service; and how, from the configuration
//! file's `[store]`. Parsing and validation only: no I/O.

use std::fmt;
use std::time::Duration;

use serde::Deserialize;

/// The smallest part S3 accepts (every part but the last), MiB.
pub const MIN_PART_MIB: usize = 5;

/// The largest part S3 accepts, MiB (5 GiB).
pub const MAX_PART_MIB: usize = 5 * 1024;

/// `[store]` of the configuration file: how a remote store uploads and
/// caches (a local store uses none of it).
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StoreConfig {
    /// Part size of a multipart upload, MiB; a smaller recording goes up
    /// in one request. S3 takes parts of 5 MiB to 5 GiB.
    pub part_mib: usize,
    /// How often uploads that failed are tried again, seconds.
    pub upload_retry_s: u64,
    /// Recordings kept in the local read cache (the oldest go first).
    pub cache_files: usize,
}

impl Default for StoreConfig {
    fn default() -> Self {
        Self {
            // Most recordings (about a megabyte a minute) fit in one part.
            part_mib: 8,
            upload_retry_s: 30,
            // A few review pages' worth.
            cache_files: 64,
        }
    }
}

impl StoreConfig {
    /// Check the bounds serde cannot.
    pub fn validate(&self) -> Result<(), String> {
        if !(MIN_PART_MIB..=MAX_PART_MIB).contains(&self.part_mib) {
            return Err(format!(
                "store.part_mib is {}: S3 takes parts of {MIN_PART_MIB} to {MAX_PART_MIB} MiB",
                self.part_mib
            ));
        }
        if self.upload_retry_s == 0 || self.cache_files == 0 {
            return Err("store.upload_retry_s and store.cache_files must be at least 1".into());
        }
        Ok(())
    }

    /// The part size, bytes.
    pub fn part_bytes(&self) -> usize {
        self.part_mib << 20
    }

    /// How often failed uploads are retried.
    pub fn upload_retry(&self) -> Duration {
        Duration::from_secs(self.upload_retry_s)
    }
}

/// Where finished recordings are kept.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub enum StoreTarget {
    /// Files in the data dir (`--store local`, or no `--store`).
    #[default]
    Local,
    /// Objects `<prefix>/<id>.mcap` in an S3 bucket (`s3://bucket/prefix`);
    /// the data dir is then the spool of live recordings and a read cache.
    S3 {
        /// The bucket.
        bucket: String,
        /// The key prefix, without leading or trailing `/` (may be empty).
        prefix: String,
    },
}

/// Why a `--store` value is not one.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum TargetError {
    /// Neither `local` nor `s3://…`.
    #[error("`{0}` is not a recording store: give `local` or `s3://bucket/prefix`")]
    Scheme(String),
    /// `s3://` with no bucket.
    #[error("`{0}` names no bucket: give `s3://bucket` or `s3://bucket/prefix`")]
    NoBucket(String),
    /// The bucket name breaks S3's naming rules.
    #[error(
        "`{0}` is not a bucket name: 3 to 63 lowercase letters, digits, dots and hyphens, starting and ending with a letter or digit"
    )]
    BadBucket(String),
    /// A prefix with an empty, `.` or `..` segment, or a query.
    #[error(
        "`{0}` is not a key prefix: segments separated by single `/`, none of them `.` or `..`, no `?` or `#`"
    )]
    BadPrefix(String),
}

/// Shown at most this many characters of a bad value (it is echoed back).
const SHOWN_CHARS: usize = 200;

fn shown(s: &str) -> String {
    s.chars().take(SHOWN_CHARS).collect()
}

fn bucket_ok(b: &str) -> bool {
    let edge = |c: Option<char>| c.is_some_and(|c| c.is_ascii_lowercase() || c.is_ascii_digit());
    (3..=63).contains(&b.len())
        && b.chars()
            .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '.' || c == '-')
        && edge(b.chars().next())
        && edge(b.chars().last())
}

impl StoreTarget {
    /// `local`, or `s3://bucket` with an optional key prefix
    /// (`s3://bucket/some/prefix`, a trailing `/` ignored).
    pub fn parse(s: &str) -> Result<Self, TargetError> {
        if s == "local" {
            return Ok(Self::Local);
        }
        let Some(rest) = s.strip_prefix("s3://") else {
            return Err(TargetError::Scheme(shown(s)));
        };
        let (bucket, prefix) = rest.split_once('/').unwrap_or((rest, ""));
        if bucket.is_empty() {
            return Err(TargetError::NoBucket(shown(s)));
        }
        if !bucket_ok(bucket) {
            return Err(TargetError::BadBucket(shown(bucket)));
        }
        let prefix = prefix.strip_suffix('/').unwrap_or(prefix);
        let bad_segment = |seg: &str| seg.is_empty() || seg == "." || seg == "..";
        if prefix.contains(['?', '#']) || (!prefix.is_empty() && prefix.split('/').any(bad_segment))
        {
            return Err(TargetError::BadPrefix(shown(prefix)));
        }
        Ok(Self::S3 {
            bucket: bucket.to_owned(),
            prefix: prefix.to_owned(),
        })
    }
}

impl std::str::FromStr for StoreTarget {
    type Err = TargetError;

    fn from_str(s: &str) -> Result<Self, TargetError> {
        Self::parse(s)
    }
}

impl fmt::Display for StoreTarget {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Local => f.write_str("local"),
            Self::S3 { bucket, prefix } if prefix.is_empty() => write!(f, "s3://{bucket}"),
            Self::S3 { bucket, prefix } => write!(f, "s3://{bucket}/{prefix}"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn s3(bucket: &str, prefix: &str) -> StoreTarget {
        StoreTarget::S3 {
            bucket: bucket.into(),
            prefix: prefix.into(),
        }
    }

    #[test]
    fn local_and_s3_urls_parse() {
        assert_eq!(StoreTarget::parse("local"), Ok(StoreTarget::Local));
        assert_eq!(StoreTarget::parse("s3://rec"), Ok(s3("rec", "")));
        assert_eq!(StoreTarget::parse("s3://rec/"), Ok(s3("rec", "")));
        assert_eq!(
            StoreTarget::parse("s3://my.rec-01/site/a"),
            Ok(s3("my.rec-01", "site/a"))
        );
        assert_eq!(StoreTarget::parse("s3://rec/site/"), Ok(s3("rec", "site")));
        // Display gives back what parses to the same target.
        for t in ["local", "s3://rec", "s3://rec/site/a"] {
            let parsed = StoreTarget::parse(t);
            assert_eq!(parsed.as_ref().map(ToString::to_string), Ok(t.to_owned()));
        }
    }

    #[test]
    fn what_is_wrong_is_named() {
        assert_eq!(
            StoreTarget::parse("s3://"),
            Err(TargetError::NoBucket("s3://".into()))
        );
        assert_eq!(
            StoreTarget::parse("s3:///prefix"),
            Err(TargetError::NoBucket("s3:///prefix".into()))
        );
        for other in [
            "gs://rec/x",
            "S3://rec",
            "rec",
            "",
            "file:///var/rec",
            "s3:/rec",
        ] {
            assert_eq!(
                StoreTarget::parse(other),
                Err(TargetError::Scheme(other.into())),
                "{other}"
            );
        }
        for bucket in ["ab", "Rec", "rec_1", "-rec", "rec.", &"a".repeat(64)] {
            assert_eq!(
                StoreTarget::parse(&format!("s3://{bucket}/p")),
                Err(TargetError::BadBucket(bucket.to_owned())),
                "{bucket}"
            );
        }
        for prefix in ["a//b", "./a", "a/../b", "a?x=1", "a#b"] {
            assert_eq!(
                StoreTarget::parse(&format!("s3://rec/{prefix}")),
                Err(TargetError::BadPrefix(prefix.to_owned())),
                "{prefix}"
            );
        }
        let msg = TargetError::NoBucket("s3://".into()).to_string();
        assert!(msg.contains("names no bucket"), "{msg}");
    }

    #[test]
    fn part_sizes_are_s3_s() {
        let ok = StoreConfig::default();
        assert_eq!(ok.validate(), Ok(()));
        assert_eq!(ok.part_bytes(), 8 * 1024 * 1024);
        for part_mib in [0, 4, 5121] {
            let bad = StoreConfig {
                part_mib,
                ..StoreConfig::default()
            };
            assert!(bad.validate().is_err(), "{part_mib}");
        }
        for fine in [5, 5120] {
            let c = StoreConfig {
                part_mib: fine,
                ..StoreConfig::default()
            };
            assert_eq!(c.validate(), Ok(()));
        }
        let never = StoreConfig {
            upload_retry_s: 0,
            ..StoreConfig::default()
        };
        assert!(never.validate().is_err());
    }
}
