//! `drivecoach serve`: parse the options, set up logging, load the model
//! and configuration, bind, print the bound URL on stdout
//! (`listening on http://ADDR`, so scripts can use port 0) and hand over
//! to `api::run` until Ctrl-C or SIGTERM.

use std::io::Write;
use std::path::PathBuf;
use std::sync::Arc;

use anyhow::Context;

use crate::api::config::ServerConfig;
use crate::api::index::IndexTarget;
use crate::api::{AppState, run as serve};
use crate::expert::cnn::CnnModel;
use crate::recording::store::{INDEX_FILE, StoreTarget};

/// Arguments of `drivecoach serve`.
#[derive(Debug, clap::Args)]
pub struct ServeArgs {
    /// Address to listen on (port 0 picks a free one).
    #[arg(long, default_value = "127.0.0.1:8080")]
    pub addr: String,
    /// Where recordings and the session index live (with `--store s3://…`:
    /// live recordings, uploads pending and the read cache).
    #[arg(long, default_value = "sessions")]
    pub data_dir: PathBuf,
    /// Where finished recordings are kept: `local` (the data dir) or
    /// `s3://bucket/prefix`, an S3 bucket (endpoint, region and
    /// credentials from the `AWS_*` environment variables; checked at
    /// start).
    #[arg(long, value_name = "local|s3://bucket/prefix", default_value = "local", value_parser = StoreTarget::parse)]
    pub store: StoreTarget,
    /// The session index: an SQLite file (default: `index.sqlite3` in the
    /// data dir) or `postgres://user:password@host:port/dbname`, a
    /// PostgreSQL database (created tables are migrated at start).
    #[arg(long, value_name = "FILE|postgres://…")]
    pub index: Option<String>,
    /// This server's name among replicas sharing one index (stable across
    /// restarts; default `[replica] name`, else `local`).
    #[arg(long, value_name = "NAME")]
    pub replica: Option<String>,
    /// Where the other replicas reach this one (default `[replica] url`,
    /// else `http://` and the address it listens on).
    #[arg(long, value_name = "URL")]
    pub advertise: Option<String>,
    /// ONNX expert model; if the file is absent the server runs with the
    /// synthetic experts only (`expert: "d1"`…`"d4"`).
    #[arg(long, default_value = "models/expert.onnx")]
    pub model: PathBuf,
    /// Configuration file (TOML: auth, watchdog, limits). Without one the
    /// server is unauthenticated: every caller is the local instructor.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// The built web app to serve (with SPA fallback), if the folder exists.
    #[arg(long, default_value = "web/dist")]
    pub web_dir: PathBuf,
}

async fn shutdown_signal() {
    let ctrl_c = async {
        // If the handler cannot be installed, only SIGTERM stops us.
        if tokio::signal::ctrl_c().await.is_err() {
            std::future::pending::<()>().await;
        }
    };
    #[cfg(unix)]
    let term = async {
        match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
            Ok(mut s) => {
                s.recv().await;
            }
            Err(_) => std::future::pending::<()>().await,
        }
    };
    #[cfg(not(unix))]
    let term = std::future::pending::<()>();
    tokio::select! {
        () = ctrl_c => {},
        () = term => {},
    }
}

/// Run it.
pub fn run(args: ServeArgs) -> anyhow::Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| "info,tower_http=warn".into()),
        )
        .with_writer(std::io::stderr)
        .init();
    let mut config = match &args.config {
        Some(path) => ServerConfig::load(path)?,
        None => ServerConfig::default(),
    };
    if let Some(name) = &args.replica {
        config.replica.name = Some(name.clone());
    }
    if let Some(url) = &args.advertise {
        config.replica.url = Some(url.clone());
    }
    let model: Option<Arc<CnnModel>> = if args.model.exists() {
        Some(
            CnnModel::load(&args.model)
                .with_context(|| format!("loading model {}", args.model.display()))?,
        )
    } else {
        tracing::warn!(model = %args.model.display(), "no model file: synthetic experts only");
        None
    };
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .context("starting the async runtime")?;
    // Bound first, so the address the other replicas reach this one at is
    // known before it registers.
    let listener = runtime
        .block_on(tokio::net::TcpListener::bind(&args.addr))
        .with_context(|| format!("binding {}", args.addr))?;
    let addr = listener.local_addr()?;
    if config.replica.url.is_none() {
        config.replica.url = Some(format!("http://{addr}"));
    }
    config.validate()?;
    // The state starts the session slots' tasks: inside the runtime.
    let entered = runtime.enter();
    let index = args.index.as_deref().map_or_else(
        || IndexTarget::Sqlite(args.data_dir.join(INDEX_FILE)),
        IndexTarget::parse,
    );
    let state = AppState::open_at(
        &args.data_dir,
        &index,
        &args.store,
        config,
        model,
        Some(args.web_dir.clone()),
    )
    .with_context(|| {
        format!(
            "opening the data dir {} (recordings: {})",
            args.data_dir.display(),
            args.store
        )
    })?;
    drop(entered);
    runtime.block_on(async move {
        {
            let mut out = std::io::stdout().lock();
            writeln!(out, "listening on http://{addr}")?;
            out.flush()?;
        }
        tracing::info!(%addr, data_dir = %args.data_dir.display(), "serving");
        serve(listener, state, shutdown_signal()).await?;
        tracing::info!("stopped");
        anyhow::Ok(())
    })
}
