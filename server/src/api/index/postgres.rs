//! The PostgreSQL driver of the index, for several replicas sharing one
//! index: tokio-postgres (the maintained async driver) with a deadpool
//! connection pool, driven on the server's runtime from the index's
//! blocking callers.
//!
//! The schema version is the one row of `drivecoach_schema`. Migrations
//! run in a transaction that first takes an advisory lock
//! ([`MIGRATION_LOCK`]), so replicas starting together migrate one after
//! the other and the second finds nothing left to do.

use std::error::Error as StdError;

use deadpool_postgres::{Manager, ManagerConfig, Pool, RecyclingMethod};
use tokio::runtime::Handle;
use tokio_postgres::NoTls;
use tokio_postgres::types::{IsNull, ToSql, Type, to_sql_checked};

use super::IndexError;
use super::db::{Conn, Row, Value};

/// The advisory lock key of schema migrations ("drivecoach" in ASCII,
/// truncated to 8 bytes): any fixed key no other application uses.
pub const MIGRATION_LOCK: i64 = 0x6472_6976_6563_6f61;

/// Connections each replica keeps at most: the index's callers are the
/// blocking pool and the run workers, and every call holds one connection
/// for one statement or transaction.
pub const POOL_SIZE: usize = 16;

/// A PostgreSQL index database.
#[derive(Clone)]
pub struct Postgres {
    pool: Pool,
    handle: Handle,
    /// Where, without the password (logs and health checks).
    shown: String,
}

impl std::fmt::Debug for Postgres {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Postgres")
            .field("at", &self.shown)
            .finish_non_exhaustive()
    }
}

/// `host:port/dbname` of a config, for messages (never the password).
fn shown(config: &tokio_postgres::Config) -> String {
    use tokio_postgres::config::Host;
    let host = match config.get_hosts().first() {
        Some(Host::Tcp(h)) => h.clone(),
        Some(Host::Unix(p)) => p.display().to_string(),
        None => "localhost".into(),
    };
    let port = config.get_ports().first().copied().unwrap_or(5432);
    let db = config.get_dbname().unwrap_or("");
    format!("{host}:{port}/{db}")
}

impl Postgres {
    /// Connect to `url` (`postgres://user:password@host:port/dbname`),
    /// driving the driver on `handle`'s runtime; one connection is made at
    /// once, so a wrong address or password fails here, by name.
    pub fn connect(url: &str, handle: Handle) -> Result<Self, IndexError> {
        let config: tokio_postgres::Config = url.parse().map_err(|e: tokio_postgres::Error| {
            IndexError::Config(format!("not a PostgreSQL URL ({e})"))
        })?;
        let shown = shown(&config);
        let manager = Manager::from_config(
            config,
            NoTls,
            ManagerConfig {
                recycling_method: RecyclingMethod::Fast,
            },
        );
        let pool = Pool::builder(manager)
            .max_size(POOL_SIZE)
            .runtime(deadpool_postgres::Runtime::Tokio1)
            .build()
            .map_err(|e| IndexError::Config(e.to_string()))?;
        let db = Self {
            pool,
            handle,
            shown,
        };
        db.run(|c| c.query("SELECT 1", &[]).map(drop))
            .map_err(|e| IndexError::Unreachable {
                at: db.shown.clone(),
                why: e.to_string(),
            })?;
        Ok(db)
    }

    /// Block on `fut` on the runtime (see [`crate::runtime::block_on`]).
    fn block<F: std::future::Future>(&self, fut: F) -> F::Output {
        crate::runtime::block_on(&self.handle, fut)
    }

    pub(super) fn run<T>(
        &self,
        f: impl FnOnce(&mut dyn Conn) -> Result<T, IndexError>,
    ) -> Result<T, IndexError> {
        let pooled = self.block(self.pool.get())?;
        let client: &tokio_postgres::Client = &pooled;
        f(&mut Plain { db: self, client })
    }

    pub(super) fn transaction<T>(
        &self,
        lock: Option<i64>,
        f: impl FnOnce(&mut dyn Conn) -> Result<T, IndexError>,
    ) -> Result<T, IndexError> {
        let mut pooled = self.block(self.pool.get())?;
        let client: &mut tokio_postgres::Client = &mut pooled;
        let tx = self.block(client.transaction())?;
        if let Some(key) = lock {
            self.block(tx.execute("SELECT pg_advisory_xact_lock($1)", &[&key]))?;
        }
        let out = f(&mut Plain {
            db: self,
            client: &tx,
        })?;
        self.block(tx.commit())?;
        Ok(out)
    }
}

/// A pooled client or a transaction on one: both are
/// [`tokio_postgres::GenericClient`]s.
struct Plain<'a, C: tokio_postgres::GenericClient + Sync> {
    db: &'a Postgres,
    client: &'a C,
}

/// A [`Value`] bound to a PostgreSQL parameter of whatever type the
/// server inferred for it.
#[derive(Debug)]
struct Bound<'a>(&'a Value);

type BoxError = Box<dyn StdError + Sync + Send>;

impl ToSql for Bound<'_> {
    fn to_sql(&self, ty: &Type, out: &mut bytes::BytesMut) -> Result<IsNull, BoxError> {
        match self.0 {
            Value::Null => Ok(IsNull::Yes),
            Value::Int(i) => match *ty {
                Type::INT8 => i.to_sql(ty, out),
                Type::INT4 => i32::try_from(*i)?.to_sql(ty, out),
                Type::INT2 => i16::try_from(*i)?.to_sql(ty, out),
                Type::BOOL => (*i != 0).to_sql(ty, out),
                Type::FLOAT8 => (*i as f64).to_sql(ty, out),
                _ => Err(format!("an integer bound to a {ty} parameter").into()),
            },
            Value::Real(x) => match *ty {
                Type::FLOAT8 => x.to_sql(ty, out),
                Type::FLOAT4 => (*x as f32).to_sql(ty, out),
                _ => Err(format!("a real bound to a {ty} parameter").into()),
            },
            Value::Text(s) => s.as_str().to_sql(ty, out),
        }
    }

    fn accepts(_: &Type) -> bool {
        true
    }

    to_sql_checked!();
}

fn read(row: &tokio_postgres::Row) -> Result<Row, IndexError> {
    let value = |k: usize, ty: &Type| -> Result<Value, tokio_postgres::Error> {
        Ok(match *ty {
            Type::INT8 => row.try_get::<_, Option<i64>>(k)?.map(Value::Int),
            Type::INT4 => row
                .try_get::<_, Option<i32>>(k)?
                .map(|v| Value::Int(v.into())),
            Type::INT2 => row
                .try_get::<_, Option<i16>>(k)?
                .map(|v| Value::Int(v.into())),
            Type::BOOL => row
                .try_get::<_, Option<bool>>(k)?
                .map(|v| Value::Int(v.into())),
            Type::FLOAT8 => row.try_get::<_, Option<f64>>(k)?.map(Value::Real),
            Type::FLOAT4 => row
                .try_get::<_, Option<f32>>(k)?
                .map(|v| Value::Real(v.into())),
            _ => row.try_get::<_, Option<String>>(k)?.map(Value::Text),
        }
        .unwrap_or(Value::Null))
    };
    row.columns()
        .iter()
        .enumerate()
        .map(|(k, c)| value(k, c.type_()).map_err(IndexError::from))
        .collect::<Result<Vec<_>, _>>()
        .map(Row)
}

impl<C: tokio_postgres::GenericClient + Sync> Conn for Plain<'_, C> {
    fn execute(&mut self, sql: &str, values: &[Value]) -> Result<u64, IndexError> {
        let params: Vec<Bound<'_>> = values.iter().map(Bound).collect();
        let refs: Vec<&(dyn ToSql + Sync)> =
            params.iter().map(|p| p as &(dyn ToSql + Sync)).collect();
        Ok(self.db.block(self.client.execute(sql, &refs))?)
    }

    fn query(&mut self, sql: &str, values: &[Value]) -> Result<Vec<Row>, IndexError> {
        let params: Vec<Bound<'_>> = values.iter().map(Bound).collect();
        let refs: Vec<&(dyn ToSql + Sync)> =
            params.iter().map(|p| p as &(dyn ToSql + Sync)).collect();
        let rows = self.db.block(self.client.query(sql, &refs))?;
        rows.iter().map(read).collect()
    }

    fn batch(&mut self, sql: &str) -> Result<(), IndexError> {
        Ok(self.db.block(self.client.batch_execute(sql))?)
    }

    fn schema_version(&mut self) -> Result<i64, IndexError> {
        self.batch("CREATE TABLE IF NOT EXISTS drivecoach_schema (version BIGINT NOT NULL)")?;
        let rows = self.query("SELECT version FROM drivecoach_schema", &[])?;
        match rows.first() {
            Some(r) => r.int(0, "drivecoach_schema.version"),
            None => Ok(0),
        }
    }

    fn set_schema_version(&mut self, version: i64) -> Result<(), IndexError> {
        self.execute("DELETE FROM drivecoach_schema", &[])?;
        self.execute(
            "INSERT INTO drivecoach_schema (version) VALUES ($1)",
            &[Value::Int(version)],
        )?;
        Ok(())
    }
}
