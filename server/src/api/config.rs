//! The server's configuration file (`--config FILE`, TOML): who may do
//! what (auth), the watchdog's thresholds and the server's limits. Parsing
//! and validation only; the values are used by the rest of `api`.
//!
//! ```toml
//! [auth]
//! mode = "tokens"            # or "local" (the default): everyone is instructor `local`
//! [[auth.tokens]]
//! token = "a-long-random-string"
//! role = "instructor"        # or "trainee"
//! name = "ines"
//!
//! [watchdog]
//! stale_ms = 100
//! pause_ms = 500
//! grace_s = 30
//!
//! [limits]
//! max_live_sessions = 256
//! run_workers = 1
//! allowed_origins = ["http://localhost:5173"]
//!
//! [quotas]                   # per caller; see `api::quotas` (these are the defaults)
//! live_sessions_per_trainee = 3
//! runs_per_caller = 4        # queued and running
//! trials_per_caller_per_hour = 5000
//! min_free_disk_mib = 256    # new sessions and runs refused below it (0: off)
//!
//! [replica]                  # several servers on one PostgreSQL index (README)
//! name = "a"                 # stable across restarts; default "local" (or --replica)
//! url = "http://10.0.0.5:8080"  # where the other replicas reach it (or --advertise)
//! heartbeat_s = 2.0
//! stale_after_s = 15.0       # a replica silent this long is taken for dead
//! run_batch = 8              # trials a run worker takes from the queue at once
//!
//! [store]                    # with `--store s3://…` only (these are the defaults)
//! part_mib = 8               # multipart upload part size, 5 to 5120 MiB
//! upload_retry_s = 30        # how often failed uploads are tried again
//! cache_files = 64           # recordings kept in the data dir's read cache
//! ```

use std::path::Path;

use serde::Deserialize;

use super::quotas::QuotaConfig;
use crate::recording::store::StoreConfig;
use crate::session::watchdog::{WatchdogConfig, WatchdogConfigError};

/// Live sessions at once, by default. Each costs a 30 Hz loop, a writer
/// thread and a few MB; 256 leaves headroom over the 200 the load benchmark
/// runs on two cores.
pub const DEFAULT_MAX_LIVE_SESSIONS: usize = 256;

/// Longest name of a trainee or token holder, characters.
pub const MAX_NAME_CHARS: usize = 64;

/// A role.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize, schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum Role {
    /// Sees, watches, downloads and deletes everything.
    Instructor,
    /// Creates and drives their own sessions only.
    Trainee,
}

/// One token.
#[derive(Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TokenEntry {
    /// The secret (never logged).
    pub token: String,
    /// Its role.
    pub role: Role,
    /// The holder's name (sessions are owned by it).
    pub name: String,
}

impl std::fmt::Debug for TokenEntry {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TokenEntry")
            .field("role", &self.role)
            .field("name", &self.name)
            .finish_non_exhaustive()
    }
}

/// How callers are identified.
#[derive(Debug, Clone, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AuthMode {
    /// Single machine: every caller is the instructor `local`.
    #[default]
    Local,
    /// Bearer tokens from `[[auth.tokens]]`.
    Tokens,
}

/// `[auth]`.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AuthConfig {
    /// The mode.
    pub mode: AuthMode,
    /// The tokens (mode `tokens`).
    pub tokens: Vec<TokenEntry>,
}

/// `[limits]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Limits {
    /// Live sessions at once; creating one more is `409 too_many_sessions`.
    pub max_live_sessions: usize,
    /// Automated trials run at once (each takes one core while it runs).
    pub run_workers: usize,
    /// Origins allowed to open WebSockets besides the server's own.
    pub allowed_origins: Vec<String>,
}

impl Default for Limits {
    fn default() -> Self {
        Self {
            max_live_sessions: DEFAULT_MAX_LIVE_SESSIONS,
            run_workers: 1,
            allowed_origins: Vec::new(),
        }
    }
}

/// `[replica]`: this server as one of several sharing an index.
#[derive(Debug, Clone, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ReplicaConfig {
    /// Its name, stable across restarts (a restarted replica recovers the
    /// sessions and trials recorded under it). Default `local`.
    pub name: Option<String>,
    /// Where the other replicas reach it; default `http://` and the
    /// address it listens on.
    pub url: Option<String>,
    /// Seconds between heartbeats.
    pub heartbeat_s: f64,
    /// Seconds without a heartbeat after which the other replicas take it
    /// for dead (close its sessions, take back its trials).
    pub stale_after_s: f64,
    /// Trials a run worker takes from the queue at once (stepped in
    /// lockstep; more is faster on one replica, fewer spreads a run wider).
    pub run_batch: usize,
}

impl Default for ReplicaConfig {
    fn default() -> Self {
        Self {
            name: None,
            url: None,
            heartbeat_s: 2.0,
            stale_after_s: 15.0,
            run_batch: 8,
        }
    }
}

impl ReplicaConfig {
    /// The name in force.
    pub fn name(&self) -> &str {
        self.name
            .as_deref()
            .unwrap_or(super::index::DEFAULT_REPLICA)
    }

    fn validate(&self) -> Result<(), ConfigError> {
        let bad = |m: &str| Err(ConfigError::Invalid(m.to_owned()));
        if !(self.heartbeat_s.is_finite() && self.heartbeat_s >= 0.05) {
            return bad("replica.heartbeat_s must be at least 0.05");
        }
        if !(self.stale_after_s.is_finite() && self.stale_after_s >= 2.0 * self.heartbeat_s) {
            return bad("replica.stale_after_s must be at least twice replica.heartbeat_s");
        }
        if self.run_batch == 0 || self.run_batch > 256 {
            return bad("replica.run_batch must be 1 to 256");
        }
        let name = self.name();
        if name.is_empty()
            || name.len() > MAX_NAME_CHARS
            || !name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || "-_.:".contains(c))
        {
            return Err(ConfigError::Invalid(format!(
                "replica name `{}` must be 1 to {MAX_NAME_CHARS} of A-Z a-z 0-9 - _ . :",
                name.chars().take(80).collect::<String>()
            )));
        }
        if let Some(url) = &self.url
            && !(url.starts_with("http://") || url.starts_with("https://"))
        {
            return Err(ConfigError::Invalid(format!(
                "replica url `{}` must start with http:// or https://",
                url.chars().take(200).collect::<String>()
            )));
        }
        Ok(())
    }
}

/// The whole file.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ServerConfig {
    /// Who may do what.
    pub auth: AuthConfig,
    /// Driver watchdog.
    pub watchdog: WatchdogConfig,
    /// Limits.
    pub limits: Limits,
    /// Per-caller quotas and the disk floor.
    pub quotas: QuotaConfig,
    /// This server as a replica.
    pub replica: ReplicaConfig,
    /// How a remote recording store uploads and caches.
    pub store: StoreConfig,
}

/// Why a configuration is refused.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// Unreadable file.
    #[error("reading {path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The error.
        source: std::io::Error,
    },
    /// Not valid TOML for this schema.
    #[error("{path}: {source}")]
    Parse {
        /// The file.
        path: String,
        /// The parser's message.
        source: toml::de::Error,
    },
    /// The watchdog thresholds are not ordered.
    #[error(transparent)]
    Watchdog(#[from] WatchdogConfigError),
    /// Something else is wrong.
    #[error("{0}")]
    Invalid(String),
}

impl ServerConfig {
    /// Read and validate a file.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io {
            path: path.display().to_string(),
            source,
        })?;
        Self::parse(&text, &path.display().to_string())
    }

    /// Parse and validate TOML text (`origin` names it in messages).
    pub fn parse(text: &str, origin: &str) -> Result<Self, ConfigError> {
        let config: ServerConfig = toml::from_str(text).map_err(|source| ConfigError::Parse {
            path: origin.to_owned(),
            source,
        })?;
        config.validate()?;
        Ok(config)
    }

    /// Check what serde cannot.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.watchdog.validate()?;
        self.quotas.validate().map_err(ConfigError::Invalid)?;
        self.store.validate().map_err(ConfigError::Invalid)?;
        if self.auth.mode == AuthMode::Tokens && self.auth.tokens.is_empty() {
            return Err(ConfigError::Invalid(
                "auth mode `tokens` needs at least one [[auth.tokens]] entry".into(),
            ));
        }
        for t in &self.auth.tokens {
            if t.token.len() < 16 {
                return Err(ConfigError::Invalid(format!(
                    "the token of `{}` is shorter than 16 characters",
                    t.name
                )));
            }
            if t.name.is_empty() || t.name.chars().count() > MAX_NAME_CHARS {
                return Err(ConfigError::Invalid(format!(
                    "token holder names must have 1 to {MAX_NAME_CHARS} characters"
                )));
            }
        }
        self.replica.validate()?;
        if self.limits.run_workers == 0 || self.limits.max_live_sessions == 0 {
            return Err(ConfigError::Invalid(
                "limits.run_workers and limits.max_live_sessions must be at least 1".into(),
            ));
        }
        Ok(())
    }
}
