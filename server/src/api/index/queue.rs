//! The queue of automated trials: one row per trial of a run, taken by
//! the run workers of every replica sharing the index.
//!
//! A trial is `queued`, then `running` on the replica that claimed it,
//! then `done` (with its result) or `failed` (with why); the rest of a
//! failed run's queued trials become `cancelled`. A claim is one
//! statement: on PostgreSQL the row is picked `FOR UPDATE SKIP LOCKED`,
//! so replicas claiming together take different trials without waiting on
//! each other; SQLite runs one writer at a time, which gives the same.
//! A result is only accepted from the replica that still holds the claim,
//! so a trial taken back from a replica thought dead is done once.

use super::db::Value;
use super::{Index, IndexError};
use crate::recording::store::SessionId;

/// A claimed trial.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Claim {
    /// The run.
    pub run_id: SessionId,
    /// The trial's index in its run.
    pub trial: usize,
    /// How many times it has been claimed, this claim included.
    pub attempts: i64,
}

/// A trial's row, as a run's status is built from it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TrialRow {
    /// The trial's index.
    pub trial: usize,
    /// `queued`, `running`, `done`, `failed` or `cancelled`.
    pub state: String,
    /// The replica that runs or ran it.
    pub replica: Option<String>,
    /// Its result (JSON) when done, why when failed.
    pub result: Option<String>,
}

/// Counts of a run's trials by state.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct QueueCounts {
    /// Waiting for a worker.
    pub queued: i64,
    /// Being run.
    pub running: i64,
    /// Done.
    pub done: i64,
    /// Failed or cancelled.
    pub failed: i64,
}

impl QueueCounts {
    /// Whether no trial is waiting or running.
    pub fn settled(&self) -> bool {
        self.queued == 0 && self.running == 0
    }
}

fn run_id_of(text: &str) -> Result<SessionId, IndexError> {
    SessionId::parse(text).map_err(|e| IndexError::Decode {
        column: "trials.run_id",
        why: e.to_string(),
    })
}

impl Index {
    /// Store a run's status document and queue its `trials` trials, in one
    /// transaction (no worker sees a run without its trials, or trials
    /// without their run).
    pub fn queue_run(
        &self,
        run_id: SessionId,
        owner: &str,
        created_at_ms: i64,
        body: &impl serde::Serialize,
        trials: usize,
    ) -> Result<(), IndexError> {
        let doc = self.document_statement(
            super::documents::Documents::Runs,
            run_id,
            owner,
            created_at_ms,
            body,
        )?;
        self.db.transaction(None, |c| {
            c.execute(&doc.0, &doc.1)?;
            for trial in 0..trials {
                c.execute(
                    "INSERT INTO trials (run_id, trial, queued_at_ms, state, attempts) VALUES ($1, $2, $3, 'queued', 0)",
                    &[run_id.to_string().into(), (trial as i64).into(), created_at_ms.into()],
                )?;
            }
            Ok(())
        })
    }

    /// Take up to `limit` of the oldest queued trials for this replica.
    /// An empty queue is seen by a read alone (idle workers poll it; no
    /// write transaction, no write lock).
    pub fn claim_trials(&self, now_ms: i64, limit: usize) -> Result<Vec<Claim>, IndexError> {
        let waiting = self
            .db
            .run(|c| c.query_opt("SELECT 1 FROM trials WHERE state = 'queued' LIMIT 1", &[]))?;
        if waiting.is_none() {
            return Ok(Vec::new());
        }
        let lock = match self.engine() {
            "postgres" => " FOR UPDATE SKIP LOCKED",
            _ => "",
        };
        let sql = format!(
            "UPDATE trials SET state = 'running', replica = $1, claimed_at_ms = $2, attempts = attempts + 1
             WHERE (run_id, trial) IN (
               SELECT run_id, trial FROM trials WHERE state = 'queued'
               ORDER BY queued_at_ms, run_id, trial LIMIT $3{lock})
             RETURNING run_id, trial, attempts"
        );
        let params = [
            self.replica.as_ref().into(),
            now_ms.into(),
            (limit.max(1) as i64).into(),
        ];
        let rows = self.db.transaction(None, |c| c.query(&sql, &params))?;
        let mut claims = rows
            .iter()
            .map(|r| {
                Ok(Claim {
                    run_id: run_id_of(&r.text(0, "trials.run_id")?)?,
                    trial: r.int(1, "trials.trial")?.max(0) as usize,
                    attempts: r.int(2, "trials.attempts")?,
                })
            })
            .collect::<Result<Vec<_>, IndexError>>()?;
        claims.sort_by_key(|c| (c.run_id, c.trial));
        Ok(claims)
    }

    /// Record a claimed trial's end: `Ok(result)` done, `Err(why)` failed
    /// (and the run's queued trials cancelled). `false` when this replica
    /// no longer holds the claim (it was taken back): nothing is written.
    pub fn settle_trial(
        &self,
        claim: &Claim,
        outcome: Result<&str, &str>,
    ) -> Result<bool, IndexError> {
        let (state, text) = match outcome {
            Ok(r) => ("done", r),
            Err(e) => ("failed", e),
        };
        let params: [Value; 5] = [
            claim.run_id.to_string().into(),
            (claim.trial as i64).into(),
            self.replica.as_ref().into(),
            state.into(),
            text.into(),
        ];
        self.db.transaction(None, |c| {
            let n = c.execute(
                "UPDATE trials SET state = $4, result = $5
                 WHERE run_id = $1 AND trial = $2 AND state = 'running' AND replica = $3",
                &params,
            )?;
            if n > 0 && state == "failed" {
                c.execute(
                    "UPDATE trials SET state = 'cancelled' WHERE run_id = $1 AND state = 'queued'",
                    &[claim.run_id.to_string().into()],
                )?;
            }
            Ok(n > 0)
        })
    }

    /// Put this replica's running trials back in the queue (at start-up:
    /// they died with the process).
    pub fn requeue_own_trials(&self) -> Result<u64, IndexError> {
        self.db.run(|c| {
            c.execute(
                "UPDATE trials SET state = 'queued', replica = NULL, claimed_at_ms = NULL
                 WHERE state = 'running' AND replica = $1",
                &[self.replica.as_ref().into()],
            )
        })
    }

    /// A run's trials, by index (empty for a run that was never queued).
    pub fn run_trials(&self, run_id: SessionId) -> Result<Vec<TrialRow>, IndexError> {
        let rows = self.db.run(|c| {
            c.query(
                "SELECT trial, state, replica, result FROM trials WHERE run_id = $1 ORDER BY trial",
                &[run_id.to_string().into()],
            )
        })?;
        rows.iter()
            .map(|r| {
                Ok(TrialRow {
                    trial: r.int(0, "trials.trial")?.max(0) as usize,
                    state: r.text(1, "trials.state")?,
                    replica: r.opt_text(2, "trials.replica")?,
                    result: r.opt_text(3, "trials.result")?,
                })
            })
            .collect()
    }

    /// A run's trials counted by state.
    pub fn queue_counts(&self, run_id: SessionId) -> Result<QueueCounts, IndexError> {
        let rows = self.db.run(|c| {
            c.query(
                "SELECT state, COUNT(*) FROM trials WHERE run_id = $1 GROUP BY state",
                &[run_id.to_string().into()],
            )
        })?;
        let mut out = QueueCounts::default();
        for r in rows {
            let n = r.int(1, "count")?;
            match r.text(0, "trials.state")?.as_str() {
                "queued" => out.queued += n,
                "running" => out.running += n,
                "done" => out.done += n,
                _ => out.failed += n,
            }
        }
        Ok(out)
    }

    /// Replace a run's document, keeping its owner and creation time.
    pub fn replace_run_body(
        &self,
        run_id: SessionId,
        body: &impl serde::Serialize,
    ) -> Result<(), IndexError> {
        let text = super::json_text("runs.body", body)?;
        self.db
            .run(|c| {
                c.execute(
                    "UPDATE runs SET body = $2 WHERE id = $1",
                    &[run_id.to_string().into(), text.into()],
                )
            })
            .map(drop)
    }

    /// How many of `owner`'s runs have trials queued or running.
    pub fn open_runs_of(&self, owner: &str) -> Result<i64, IndexError> {
        self.db.run(|c| {
            c.query_opt(
                "SELECT COUNT(DISTINCT t.run_id) FROM trials t JOIN runs r ON r.id = t.run_id
                 WHERE r.owner = $1 AND t.state IN ('queued', 'running')",
                &[owner.into()],
            )?
            .map_or(Ok(0), |r| r.int(0, "count"))
        })
    }
}
