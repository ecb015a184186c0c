//! The HTTP/WebSocket server: axum routes and their adapters — auth,
//! sessions, the live loops' hub, automated runs (a queue in the index),
//! the MCAP store (data dir or S3) and its index (SQLite or PostgreSQL),
//! this server as one replica of several (`replica`, `proxy`), metrics
//! and the OpenAPI document. The domain lives in
//! `session`, `guidance`, `expert`, `sim`; this layer only wires it to the
//! network, the disk and the clock.
//!
//! [`app`] builds the router from an [`AppState`] (tests call it
//! in-process); [`run`] serves it on a listener until `shutdown` resolves,
//! then ends every live session (recordings finished, sockets closed) and
//! waits for automated trials in flight. Log policy: ERROR = data lost,
//! WARN = recovered (watchdog, repair), INFO = lifecycle; tokens are never
//! logged (spans carry the path, not the query).

pub mod auth;
pub mod config;
pub mod download;
pub mod drivable;
pub mod error;
pub mod extract;
pub mod hub;
pub mod index;
pub mod live;
pub mod metrics;
pub mod misc;
pub mod openapi;
pub mod programs;
pub mod protocol;
pub mod proxy;
pub mod quotas;
pub mod recover;
pub mod replica;
pub mod review;
pub mod runs;
pub mod sessions;
pub mod settings;
pub mod slots;
pub mod studies;
pub mod ws;

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Duration;

use axum::Router;
use tokio::net::TcpListener;
use tokio_util::sync::CancellationToken;
use tokio_util::task::TaskTracker;

use crate::expert::cnn::CnnModel;
use auth::{Auth, Tickets};
use config::ServerConfig;
use hub::Hub;
use index::{Index, IndexTarget};
use metrics::Metrics;
use replica::Replica;
use runs::Runs;
use runs::worker::Workers;

use crate::recording::store::{self, Store, StoreTarget};

/// Largest request body, bytes: an inline course is a few KiB; 256 KiB
/// refuses floods early.
pub const MAX_BODY_BYTES: usize = 256 * 1024;

/// Longest a plain HTTP request may take (WebSockets and streaming
/// downloads are not bound by it once their response has started).
pub const REQUEST_TIMEOUT: Duration = Duration::from_secs(30);

/// The address a replica gives the others when it was told none (the
/// server's command line sets the one it listens on).
pub const DEFAULT_URL: &str = "http://127.0.0.1:8080";

/// How long shutdown waits for WebSocket tasks to send their close frames.
pub const WS_CLOSE_WAIT: Duration = Duration::from_secs(5);

/// Everything the handlers share.
#[derive(Debug, Clone)]
pub struct AppState {
    /// Who is who.
    pub auth: Arc<Auth>,
    /// WebSocket tickets waiting to be used.
    pub tickets: Arc<Tickets>,
    /// The configuration.
    pub config: Arc<ServerConfig>,
    /// Recordings (the data dir, or S3 with the data dir as spool).
    pub store: Store,
    /// The session index.
    pub index: Index,
    /// Live sessions.
    pub hub: Arc<Hub>,
    /// Automated runs.
    pub runs: Arc<Runs>,
    /// Prometheus metrics.
    pub metrics: Arc<Metrics>,
    /// The CNN, if loaded (shared plan).
    pub model: Option<Arc<CnnModel>>,
    /// WebSocket tasks (shutdown waits for their close frames).
    pub ws_tasks: TaskTracker,
    /// Cancelled when the server starts shutting down.
    pub closing: CancellationToken,
    /// The built web app, served with an SPA fallback if present.
    pub web_dir: Option<PathBuf>,
    /// This server as a replica.
    pub replica: Arc<Replica>,
}

/// Why the server could not start.
#[derive(Debug, thiserror::Error)]
pub enum StartError {
    /// The recording store.
    #[error(transparent)]
    Store(#[from] store::StoreError),
    /// The index.
    #[error(transparent)]
    Index(#[from] index::IndexError),
    /// Crash recovery.
    #[error(transparent)]
    Recover(#[from] recover::RecoverError),
}

impl AppState {
    /// Open the data dir as the recording store with its SQLite index,
    /// repair what a crash left behind, and build the state.
    pub fn open(
        data_dir: &Path,
        config: ServerConfig,
        model: Option<Arc<CnnModel>>,
        web_dir: Option<PathBuf>,
    ) -> Result<Self, StartError> {
        let index = IndexTarget::Sqlite(data_dir.join(store::INDEX_FILE));
        Self::open_at(
            data_dir,
            &index,
            &StoreTarget::Local,
            config,
            model,
            web_dir,
        )
    }

    /// [`AppState::open`] with the index at `index` (an SQLite file or a
    /// PostgreSQL database) and the recordings at `store` (the data dir or
    /// an S3 bucket); PostgreSQL and S3 need the runtime entered.
    pub fn open_at(
        data_dir: &Path,
        index: &IndexTarget,
        store: &StoreTarget,
        config: ServerConfig,
        model: Option<Arc<CnnModel>>,
        web_dir: Option<PathBuf>,
    ) -> Result<Self, StartError> {
        let store = Store::open_at(data_dir, store, &config.store)?;
        tracing::info!(at = %store.describe(), "recording store open");
        let replica = Arc::new(Replica::of(&config.replica, DEFAULT_URL));
        let index = Index::connect(index)?.for_replica(&replica.name);
        tracing::info!(engine = index.engine(), replica = %replica.name, url = %replica.url, "session index open");
        index.heartbeat(&replica.url, sessions::now_ms())?;
        let recovery = recover::recover(&store, &index)?;
        if !recovery.repaired.is_empty() || !recovery.damaged.is_empty() {
            tracing::warn!(
                repaired = recovery.repaired.len(),
                damaged = recovery.damaged.len(),
                "crash recovery"
            );
        }
        let closing = CancellationToken::new();
        let metrics = Arc::new(Metrics::new());
        metrics.set_replica(&replica.name);
        let state = Self {
            auth: Arc::new(Auth::new(&config.auth)),
            tickets: Arc::new(Tickets::new(index.clone())),
            hub: Arc::new(Hub::new(
                config.limits.max_live_sessions,
                closing.clone(),
                Arc::clone(&metrics),
            )),
            runs: Arc::new(Runs::new(config.limits.run_workers, closing.clone())),
            config: Arc::new(config),
            store,
            index,
            metrics,
            model,
            ws_tasks: TaskTracker::new(),
            closing,
            web_dir: web_dir.filter(|d| d.is_dir()),
            replica,
        };
        state.start_background();
        Ok(state)
    }

    /// Start the heartbeat and the run workers on the current runtime (a
    /// state built outside one runs neither: tests of single routes).
    fn start_background(&self) {
        if tokio::runtime::Handle::try_current().is_err() {
            tracing::warn!("no async runtime: no heartbeat and no run workers");
            return;
        }
        self.runs.tasks().spawn(replica::heartbeat_loop(
            self.index.clone(),
            Arc::clone(&self.replica),
            Arc::clone(&self.metrics),
            self.closing.clone(),
        ));
        Workers {
            runs: Arc::clone(&self.runs),
            index: self.index.clone(),
            store: self.store.clone(),
            model: self.model.clone(),
            metrics: Arc::clone(&self.metrics),
            quotas: self.config.quotas.clone(),
            batch: self.replica.run_batch,
        }
        .start(self.config.limits.run_workers);
    }

    /// End every live session (recordings finished, sockets closed with a
    /// reason) and wait for automated trials in flight.
    pub async fn shutdown(&self) {
        tracing::info!(live = self.hub.len(), "shutting down");
        self.closing.cancel();
        self.hub.shutdown().await;
        self.runs.shutdown().await;
        self.ws_tasks.close();
        if tokio::time::timeout(WS_CLOSE_WAIT, self.ws_tasks.wait())
            .await
            .is_err()
        {
            tracing::warn!(
                open = self.ws_tasks.len(),
                "websockets still open after shutdown wait"
            );
        }
    }
}

/// The router with every route and layer.
pub fn app(state: AppState) -> Router {
    openapi::router(state)
}

/// Serve `state` on `listener` until `shutdown` resolves; then shut down
/// gracefully (see [`AppState::shutdown`]).
pub async fn run(
    listener: TcpListener,
    state: AppState,
    shutdown: impl std::future::Future<Output = ()> + Send + 'static,
) -> std::io::Result<()> {
    let router = app(state.clone());
    tokio::spawn(recover::upload_sweeps(
        state.store.clone(),
        state.index.clone(),
        state.config.store.upload_retry(),
        state.closing.clone(),
    ));
    let closing = state.clone();
    axum::serve(listener, router)
        .with_graceful_shutdown(async move {
            shutdown.await;
            closing.shutdown().await;
        })
        .await
}
