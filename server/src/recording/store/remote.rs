//! The S3 side of the recording store: one `object_store` client for a
//! bucket and key prefix, its settings from the environment
//! (`AmazonS3Builder::from_env`: `AWS_ENDPOINT_URL`/`AWS_ENDPOINT`,
//! `AWS_REGION`, `AWS_ACCESS_KEY_ID`, `AWS_SECRET_ACCESS_KEY`,
//! `AWS_ALLOW_HTTP`, …). Async requests only —
//! upload, download, ranged read, delete, a probe — each error naming the
//! bucket and key; the store around it decides where files go.

use std::ops::Range;
use std::sync::Arc;
use std::time::Duration;

use bytes::Bytes;
use futures_util::StreamExt;
use futures_util::stream::BoxStream;
use object_store::aws::{AmazonS3Builder, AmazonS3ConfigKey};
use object_store::path::Path as Key;
use object_store::{
    ClientConfigKey, GetOptions, GetRange, ObjectStore, ObjectStoreExt, PutPayload, RetryConfig,
};
use tokio::io::AsyncWriteExt;
use tokio::runtime::Handle;

use super::{RECORDING_SUFFIX, SessionId, StoreError};

/// Retries of a failed request (connection refused, timeout, 5xx) before
/// the store counts as down: a few, quickly. The default (ten, over three
/// minutes) would hold a finishing session's writer that long.
pub const RETRIES: usize = 3;

/// The longest the retries of one request may take.
pub const RETRY_TIMEOUT: Duration = Duration::from_secs(10);

/// Longest one request may take, body included, unless `AWS_TIMEOUT` says
/// otherwise: an 8 MiB part needs ~70 kB/s, and a download is
/// streamed to its client within it (a slow client on a large recording
/// needs a longer one).
pub const REQUEST_TIMEOUT: &str = "120 seconds";

/// Longest a health probe may take: it is one small request, not retried.
pub const PROBE_TIMEOUT: &str = "5 seconds";

/// The key probed by health checks; never written, so a healthy bucket
/// answers "no such key".
const PROBE_KEY: &str = ".drivecoach-probe";

/// A bucket and key prefix, with its clients.
#[derive(Debug)]
pub struct Remote {
    client: Arc<dyn ObjectStore>,
    /// The same, without retries and with a short timeout: health checks
    /// must answer while a load balancer still waits.
    probe: Arc<dyn ObjectStore>,
    bucket: String,
    prefix: String,
    handle: Handle,
    part_bytes: usize,
}

/// `AmazonS3Builder::from_env` for `bucket`, with our retries and, unless
/// the environment sets them, our timeouts.
fn build(bucket: &str, retries: usize, timeout: &str) -> Result<Arc<dyn ObjectStore>, StoreError> {
    let mut builder = AmazonS3Builder::from_env()
        .with_bucket_name(bucket)
        .with_retry(RetryConfig {
            max_retries: retries,
            retry_timeout: RETRY_TIMEOUT,
            ..RetryConfig::default()
        });
    // The client refuses plain HTTP unless allowed, with only "builder
    // error" for a reason: say what to set.
    let endpoint = builder.get_config_value(&AmazonS3ConfigKey::Endpoint);
    let allowed = builder
        .get_config_value(&AmazonS3ConfigKey::Client(ClientConfigKey::AllowHttp))
        .is_some_and(|v| v.eq_ignore_ascii_case("true"));
    if let Some(e) = endpoint.filter(|e| e.starts_with("http://") && !allowed) {
        return Err(StoreError::Config(format!(
            "the endpoint `{e}` is plain HTTP: set AWS_ALLOW_HTTP=true to use it"
        )));
    }
    let key = AmazonS3ConfigKey::Client(ClientConfigKey::Timeout);
    if retries == 0 || builder.get_config_value(&key).is_none() {
        builder = builder.with_config(key, timeout);
    }
    let store = builder
        .build()
        .map_err(|e| StoreError::Config(format!("S3 client for bucket `{bucket}`: {e}")))?;
    Ok(Arc::new(store))
}

impl Remote {
    /// Clients for `bucket`/`prefix`, driven on `handle`'s runtime,
    /// uploading parts of `part_bytes`. No request is made
    /// ([`Remote::check`] does).
    pub fn new(
        bucket: &str,
        prefix: &str,
        handle: Handle,
        part_bytes: usize,
    ) -> Result<Self, StoreError> {
        Ok(Self {
            client: build(bucket, RETRIES, REQUEST_TIMEOUT)?,
            probe: build(bucket, 0, PROBE_TIMEOUT)?,
            bucket: bucket.to_owned(),
            prefix: prefix.to_owned(),
            handle,
            part_bytes,
        })
    }

    /// `s3://bucket/prefix`, for messages.
    pub fn url(&self) -> String {
        if self.prefix.is_empty() {
            format!("s3://{}", self.bucket)
        } else {
            format!("s3://{}/{}", self.bucket, self.prefix)
        }
    }

    /// The bucket.
    pub fn bucket(&self) -> &str {
        &self.bucket
    }

    /// Block on `fut` on the server's runtime (synchronous callers).
    pub fn block_on<F: std::future::Future>(&self, fut: F) -> F::Output {
        crate::runtime::block_on(&self.handle, fut)
    }

    fn key_of(&self, name: &str) -> Key {
        if self.prefix.is_empty() {
            Key::from(name)
        } else {
            Key::from(format!("{}/{name}", self.prefix))
        }
    }

    /// The object key of `id`'s recording.
    pub fn key(&self, id: SessionId) -> Key {
        self.key_of(&format!("{id}{RECORDING_SUFFIX}"))
    }

    fn remote_err(&self, key: &Key) -> impl FnOnce(object_store::Error) -> StoreError + '_ {
        let key = key.to_string();
        move |cause| {
            if mentions(&cause, "NoSuchBucket") {
                StoreError::NoBucket {
                    bucket: self.bucket.clone(),
                }
            } else {
                StoreError::Remote {
                    bucket: self.bucket.clone(),
                    key,
                    cause,
                }
            }
        }
    }

    /// One cheap request: a GET of a key never written. "No such key"
    /// means the service answers and the bucket is there.
    pub async fn check(&self) -> Result<(), StoreError> {
        let key = self.key_of(PROBE_KEY);
        match self.probe.get_opts(&key, GetOptions::default()).await {
            Ok(_) => Ok(()),
            Err(e) if mentions(&e, "NoSuchBucket") => Err(StoreError::NoBucket {
                bucket: self.bucket.clone(),
            }),
            Err(object_store::Error::NotFound { .. }) => Ok(()),
            Err(e) => Err(self.remote_err(&key)(e)),
        }
    }

    /// Upload the file at `path` as `id`'s recording: one request below a
    /// part, else a multipart upload (aborted if a part fails, so no
    /// half-object is left, and none becomes visible).
    pub async fn upload(&self, path: &std::path::Path, id: SessionId) -> Result<(), StoreError> {
        let key = self.key(id);
        let io = |source| StoreError::Io {
            path: path.to_owned(),
            source,
        };
        let mut file = tokio::fs::File::open(path).await.map_err(io)?;
        let size = file.metadata().await.map_err(io)?.len();
        if size < self.part_bytes as u64 {
            let bytes = tokio::fs::read(path).await.map_err(io)?;
            self.client
                .put(&key, PutPayload::from(bytes))
                .await
                .map_err(self.remote_err(&key))?;
            return Ok(());
        }
        let mut upload = self
            .client
            .put_multipart(&key)
            .await
            .map_err(self.remote_err(&key))?;
        let parts = async {
            loop {
                let part = read_part(&mut file, self.part_bytes).await.map_err(io)?;
                if part.is_empty() {
                    break;
                }
                upload
                    .put_part(PutPayload::from(part))
                    .await
                    .map_err(self.remote_err(&key))?;
            }
            upload.complete().await.map_err(self.remote_err(&key))
        };
        match parts.await {
            Ok(_) => Ok(()),
            Err(e) => {
                // Best effort: an upload never completed is never visible;
                // aborting only frees the parts the service holds.
                let _ = upload.abort().await;
                Err(e)
            }
        }
    }

    /// Download `id`'s recording to `to` (created); `false` when there is
    /// no such object (`to` is then not created).
    pub async fn download(&self, id: SessionId, to: &std::path::Path) -> Result<bool, StoreError> {
        let key = self.key(id);
        let got = match self.client.get_opts(&key, GetOptions::default()).await {
            Ok(got) => got,
            Err(object_store::Error::NotFound { .. }) => return Ok(false),
            Err(e) => return Err(self.remote_err(&key)(e)),
        };
        let io = |source| StoreError::Io {
            path: to.to_owned(),
            source,
        };
        let mut file = tokio::fs::File::create(to).await.map_err(io)?;
        let mut body = got.into_stream();
        while let Some(chunk) = body.next().await {
            let chunk = chunk.map_err(self.remote_err(&key))?;
            file.write_all(&chunk).await.map_err(io)?;
        }
        file.sync_all().await.map_err(io)?;
        Ok(true)
    }

    /// The size of `id`'s recording, if there is one.
    pub async fn size(&self, id: SessionId) -> Result<Option<u64>, StoreError> {
        let key = self.key(id);
        match self.client.head(&key).await {
            Ok(meta) => Ok(Some(meta.size)),
            Err(object_store::Error::NotFound { .. }) => Ok(None),
            Err(e) => Err(self.remote_err(&key)(e)),
        }
    }

    /// The bytes `range` of `id`'s recording, as they arrive (a ranged GET).
    pub async fn read(
        &self,
        id: SessionId,
        range: Range<u64>,
    ) -> Result<BoxStream<'static, std::io::Result<Bytes>>, StoreError> {
        if range.is_empty() {
            return Ok(futures_util::stream::empty().boxed());
        }
        let key = self.key(id);
        let opts = GetOptions {
            range: Some(GetRange::Bounded(range)),
            ..GetOptions::default()
        };
        let got = self
            .client
            .get_opts(&key, opts)
            .await
            .map_err(self.remote_err(&key))?;
        Ok(got
            .into_stream()
            .map(|r| r.map_err(std::io::Error::other))
            .boxed())
    }

    /// Delete `id`'s recording (absent is fine: S3 says so too).
    pub async fn delete(&self, id: SessionId) -> Result<(), StoreError> {
        let key = self.key(id);
        match self.client.delete(&key).await {
            Ok(()) | Err(object_store::Error::NotFound { .. }) => Ok(()),
            Err(e) => Err(self.remote_err(&key)(e)),
        }
    }
}

/// Up to `n` bytes from `file` (fewer only at its end).
async fn read_part(file: &mut tokio::fs::File, n: usize) -> std::io::Result<Bytes> {
    use tokio::io::AsyncReadExt;
    let mut buf = Vec::with_capacity(n);
    (&mut *file).take(n as u64).read_to_end(&mut buf).await?;
    Ok(Bytes::from(buf))
}

/// Whether `e` or one of its sources says `word` (S3's error codes are in
/// the response body, which the client keeps in its message).
fn mentions(e: &(dyn std::error::Error + 'static), word: &str) -> bool {
    let mut next = Some(e);
    while let Some(err) = next {
        if err.to_string().contains(word) {
            return true;
        }
        next = err.source();
    }
    false
}
