//! Replicas in the index: each one's heartbeat and address, the sessions
//! of a replica that stopped beating (closed by the others), and the
//! WebSocket tickets every replica can redeem.
//!
//! A replica writes `replicas.heartbeat_ms` every heartbeat period. One
//! whose heartbeat is older than the stale limit is taken for dead by the
//! others: its unfinished sessions are marked `aborted` and its running
//! trials go back to the queue (see `queue`). When it starts again it
//! repairs its own recordings (`api::recover`) and beats again.

use super::db::{Row, Value};
use super::{Index, IndexError};
use crate::recording::store::SessionId;
use crate::session::machine::SessionState;

/// Trials a replica may take before one is given up (a trial that kills
/// every replica that runs it must not go round for ever).
pub const MAX_TRIAL_ATTEMPTS: i64 = 3;

/// A replica as the index knows it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ReplicaRow {
    /// Its name.
    pub name: String,
    /// Where the other replicas reach it (`http://host:port`).
    pub url: String,
    /// Its last heartbeat, ms since the epoch.
    pub heartbeat_ms: i64,
}

impl ReplicaRow {
    /// From a row of `name, url, heartbeat_ms`.
    fn of(r: &Row) -> Result<Self, IndexError> {
        Ok(Self {
            name: r.text(0, "replicas.name")?,
            url: r.text(1, "replicas.url")?,
            heartbeat_ms: r.int(2, "replicas.heartbeat_ms")?,
        })
    }
}

/// What one sweep over stale replicas did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Reaped {
    /// Sessions of stale replicas marked aborted.
    pub sessions_aborted: u64,
    /// Running trials of stale replicas put back in the queue.
    pub trials_requeued: u64,
    /// Running trials given up after [`MAX_TRIAL_ATTEMPTS`].
    pub trials_failed: u64,
}

/// A redeemed ticket.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TicketRow {
    /// The session it opens.
    pub session: SessionId,
    /// Who it stands for (the auth layer's encoding).
    pub caller: String,
    /// When it expires, ms since the epoch.
    pub expires_ms: i64,
}

/// The unfinished session states, as an SQL list.
const UNFINISHED: &str = "('created', 'running', 'paused')";

impl Index {
    /// Record this replica's heartbeat (and its address) at `now_ms`.
    pub fn heartbeat(&self, url: &str, now_ms: i64) -> Result<(), IndexError> {
        self.db
            .run(|c| {
                c.execute(
                    "INSERT INTO replicas (name, url, started_at_ms, heartbeat_ms) VALUES ($1, $2, $3, $3)
                     ON CONFLICT (name) DO UPDATE SET url = excluded.url, heartbeat_ms = excluded.heartbeat_ms",
                    &[self.replica.as_ref().into(), url.into(), now_ms.into()],
                )
            })
            .map(drop)
    }

    /// A replica's row.
    pub fn replica_row(&self, name: &str) -> Result<Option<ReplicaRow>, IndexError> {
        let row = self.db.run(|c| {
            c.query_opt(
                "SELECT name, url, heartbeat_ms FROM replicas WHERE name = $1",
                &[name.into()],
            )
        })?;
        row.as_ref().map(ReplicaRow::of).transpose()
    }

    /// The replica that owns session `id` (none for sessions recorded
    /// before replicas were).
    pub fn session_replica(&self, id: SessionId) -> Result<Option<String>, IndexError> {
        let row = self.db.run(|c| {
            c.query_opt(
                "SELECT replica FROM sessions WHERE id = $1",
                &[id.to_string().into()],
            )
        })?;
        Ok(row
            .map(|r| r.opt_text(0, "sessions.replica"))
            .transpose()?
            .flatten())
    }

    /// The replica running session `id`, when the session is not over and
    /// that replica is another one: one query.
    pub fn live_owner(&self, id: SessionId) -> Result<Option<ReplicaRow>, IndexError> {
        let row = self.db.run(|c| {
            c.query_opt(
                &format!(
                    "SELECT r.name, r.url, r.heartbeat_ms FROM sessions s JOIN replicas r ON r.name = s.replica
                     WHERE s.id = $1 AND s.replica <> $2 AND s.state IN {UNFINISHED}"
                ),
                &[id.to_string().into(), self.replica.as_ref().into()],
            )
        })?;
        row.as_ref().map(ReplicaRow::of).transpose()
    }

    /// Close what replicas whose heartbeat is older than `stale_before_ms`
    /// left open: their unfinished sessions become `aborted`, their
    /// running trials go back to the queue (or fail after
    /// [`MAX_TRIAL_ATTEMPTS`]). Never this replica's own. One transaction.
    pub fn reap(&self, stale_before_ms: i64) -> Result<Reaped, IndexError> {
        let me: Value = self.replica.as_ref().into();
        let stale = "SELECT name FROM replicas WHERE heartbeat_ms < $1 AND name <> $2";
        self.db.transaction(None, |c| {
            let params = [stale_before_ms.into(), me.clone()];
            let sessions_aborted = c.execute(
                &format!(
                    "UPDATE sessions SET state = '{}' WHERE state IN {UNFINISHED} AND replica IN ({stale})",
                    SessionState::Aborted.name()
                ),
                &params,
            )?;
            let params = [stale_before_ms.into(), me.clone(), MAX_TRIAL_ATTEMPTS.into()];
            let trials_failed = c.execute(
                &format!(
                    "UPDATE trials SET state = 'failed', result = NULL
                     WHERE state = 'running' AND attempts >= $3 AND replica IN ({stale})"
                ),
                &params,
            )?;
            let trials_requeued = c.execute(
                &format!(
                    "UPDATE trials SET state = 'queued', replica = NULL, claimed_at_ms = NULL
                     WHERE state = 'running' AND attempts < $3 AND replica IN ({stale})"
                ),
                &params,
            )?;
            Ok(Reaped {
                sessions_aborted,
                trials_requeued,
                trials_failed,
            })
        })
    }

    /// Store a WebSocket ticket.
    pub fn put_ticket(
        &self,
        ticket: &str,
        session: SessionId,
        caller: &str,
        expires_ms: i64,
    ) -> Result<(), IndexError> {
        self.db
            .run(|c| {
                c.execute(
                    "INSERT INTO tickets (ticket, session_id, caller, expires_ms) VALUES ($1, $2, $3, $4)",
                    &[
                        ticket.into(),
                        session.to_string().into(),
                        caller.into(),
                        expires_ms.into(),
                    ],
                )
            })
            .map(drop)
    }

    /// Use a ticket up: its row, deleted in the same statement, so two
    /// replicas cannot both redeem it.
    pub fn take_ticket(&self, ticket: &str) -> Result<Option<TicketRow>, IndexError> {
        let row = self.db.run(|c| {
            c.query_opt(
                "DELETE FROM tickets WHERE ticket = $1 RETURNING session_id, caller, expires_ms",
                &[ticket.into()],
            )
        })?;
        row.map(|r| {
            Ok(TicketRow {
                session: SessionId::parse(&r.text(0, "tickets.session_id")?).map_err(|e| {
                    IndexError::Decode {
                        column: "tickets.session_id",
                        why: e.to_string(),
                    }
                })?,
                caller: r.text(1, "tickets.caller")?,
                expires_ms: r.int(2, "tickets.expires_ms")?,
            })
        })
        .transpose()
    }

    /// Remove tickets expired at `now_ms`; how many tickets are left.
    pub fn purge_tickets(&self, now_ms: i64) -> Result<i64, IndexError> {
        self.db.run(|c| {
            c.execute(
                "DELETE FROM tickets WHERE expires_ms <= $1",
                &[now_ms.into()],
            )?;
            c.query_opt("SELECT COUNT(*) FROM tickets", &[])?
                .map_or(Ok(0), |r| r.int(0, "count"))
        })
    }
}
