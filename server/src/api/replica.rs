//! This server as one replica of several sharing an index (and a
//! recording store): its heartbeat, and the sweep that closes what dead
//! replicas left open.
//!
//! Every `heartbeat_s` the replica writes its heartbeat and address to the
//! index, then sweeps: sessions of replicas silent for `stale_after_s` are
//! marked `aborted`, their running trials go back to the queue, and expired
//! WebSocket tickets are removed. Every replica sweeps; the statements are
//! idempotent, so two sweeping at once do the same work once. One server
//! alone (the default) beats and sweeps too, finding nothing to close.
//!
//! Live sessions belong to the replica that runs their loop; a WebSocket
//! that reaches another replica is proxied to the owner (`api::proxy`).

use std::sync::Arc;
use std::time::Duration;

use tokio_util::sync::CancellationToken;

use super::config::ReplicaConfig;
use super::index::Index;
use super::metrics::Metrics;
use super::sessions::now_ms;

/// Who this replica is and how it keeps in touch.
#[derive(Debug, Clone)]
pub struct Replica {
    /// Its name in the index.
    pub name: String,
    /// Where the other replicas reach it.
    pub url: String,
    /// Time between heartbeats.
    pub heartbeat: Duration,
    /// Silence after which a replica is taken for dead.
    pub stale_after: Duration,
    /// Trials a run worker takes at once.
    pub run_batch: usize,
}

impl Replica {
    /// From the configuration, with `url` when the configuration has none.
    pub fn of(config: &ReplicaConfig, url: &str) -> Self {
        Self {
            name: config.name().to_owned(),
            url: config.url.clone().unwrap_or_else(|| url.to_owned()),
            heartbeat: Duration::from_secs_f64(config.heartbeat_s),
            stale_after: Duration::from_secs_f64(config.stale_after_s),
            run_batch: config.run_batch,
        }
    }

    /// Whether a heartbeat at `heartbeat_ms` is still fresh at `now`.
    pub fn fresh(&self, heartbeat_ms: i64, now: i64) -> bool {
        now - heartbeat_ms < self.stale_after.as_millis() as i64
    }
}

/// One heartbeat and one sweep (blocking: call off the async threads).
pub fn beat(index: &Index, replica: &Replica, metrics: &Metrics) {
    let now = now_ms();
    if let Err(e) = index.heartbeat(&replica.url, now) {
        metrics.heartbeat_failures.inc();
        tracing::warn!("heartbeat: {e}");
        return;
    }
    match index.reap(now - replica.stale_after.as_millis() as i64) {
        Ok(r) => {
            metrics.sessions_reaped.inc_by(r.sessions_aborted);
            metrics.trials_requeued.inc_by(r.trials_requeued);
            if r.sessions_aborted + r.trials_requeued + r.trials_failed > 0 {
                tracing::warn!(
                    sessions_aborted = r.sessions_aborted,
                    trials_requeued = r.trials_requeued,
                    trials_failed = r.trials_failed,
                    "closed what a silent replica left open"
                );
            }
        }
        Err(e) => tracing::warn!("sweeping silent replicas: {e}"),
    }
    if let Err(e) = index.purge_tickets(now) {
        tracing::warn!("removing expired tickets: {e}");
    }
}

/// Beat until `closing` is cancelled.
pub async fn heartbeat_loop(
    index: Index,
    replica: Arc<Replica>,
    metrics: Arc<Metrics>,
    closing: CancellationToken,
) {
    let mut every = tokio::time::interval(replica.heartbeat);
    every.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    loop {
        tokio::select! {
            () = closing.cancelled() => return,
            _ = every.tick() => {}
        }
        let (index, replica, metrics) = (index.clone(), Arc::clone(&replica), Arc::clone(&metrics));
        let done = tokio::task::spawn_blocking(move || beat(&index, &replica, &metrics)).await;
        if let Err(e) = done {
            tracing::error!("heartbeat task: {e}");
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::api::index::{Claim, SessionRow};
    use crate::api::settings::SessionSettings;
    use crate::recording::store::SessionId;
    use crate::session::machine::SessionState;

    fn replica(name: &str) -> Replica {
        Replica {
            name: name.into(),
            url: format!("http://{name}"),
            heartbeat: Duration::from_secs(1),
            stale_after: Duration::from_secs(10),
            run_batch: 4,
        }
    }

    fn row(id: SessionId) -> SessionRow {
        let settings = SessionSettings::recovered(None);
        SessionRow {
            id,
            owner: "tom".into(),
            trainee: "tom".into(),
            mode: settings.mode,
            course: settings.course.clone(),
            created_at_ms: 1,
            state: SessionState::Running,
            settings,
            summary: None,
            run_id: None,
            recording_bytes: None,
            program: None,
        }
    }

    #[test]
    fn a_silent_replicas_sessions_and_trials_are_closed_by_another() {
        let shared = Index::in_memory().unwrap_or_else(|e| panic!("{e}"));
        let a = shared.clone().for_replica("a");
        let b = shared.for_replica("b");
        let (ra, rb) = (replica("a"), replica("b"));
        let metrics = Metrics::new();
        // A beats, starts a session and claims two trials of a run.
        a.heartbeat(&ra.url, 1_000)
            .unwrap_or_else(|e| panic!("{e}"));
        b.heartbeat(&rb.url, 1_000)
            .unwrap_or_else(|e| panic!("{e}"));
        let id = SessionId::new();
        a.put(&row(id)).unwrap_or_else(|e| panic!("{e}"));
        let run = SessionId::new();
        a.queue_run(run, "tom", 1_000, &serde_json::json!({}), 3)
            .unwrap_or_else(|e| panic!("{e}"));
        let claims = a.claim_trials(1_000, 2).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(claims.iter().map(|c| c.trial).collect::<Vec<_>>(), [0, 1]);
        // B within the limit: nothing closed.
        let r = b
            .reap(1_000 + 5_000 - 10_000)
            .unwrap_or_else(|e| panic!("{e}"));
        assert_eq!((r.sessions_aborted, r.trials_requeued), (0, 0));
        // B 11 s later: A is silent.
        b.heartbeat(&rb.url, 12_000)
            .unwrap_or_else(|e| panic!("{e}"));
        let r = b.reap(12_000 - 10_000).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!((r.sessions_aborted, r.trials_requeued), (1, 2));
        let state = b.get(id).unwrap_or_else(|e| panic!("{e}")).map(|r| r.state);
        assert_eq!(state, Some(SessionState::Aborted));
        // The trials are B's to take now, oldest first; A's late result
        // for trial 0 is not accepted.
        let took = b.claim_trials(12_000, 8).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(took.iter().map(|c| c.trial).collect::<Vec<_>>(), [0, 1, 2]);
        assert_eq!(took[0].attempts, 2);
        let late = Claim { ..claims[0] };
        assert!(
            !a.settle_trial(&late, Ok("{}"))
                .unwrap_or_else(|e| panic!("{e}"))
        );
        assert!(
            b.settle_trial(&took[0], Ok("{}"))
                .unwrap_or_else(|e| panic!("{e}"))
        );
        // B never reaps itself, however old its own heartbeat.
        let r = b.reap(i64::MAX).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(r.trials_requeued, 0);
        beat(&b, &rb, &metrics);
    }

    #[test]
    fn a_failed_trial_cancels_the_rest_of_its_run() {
        let index = Index::in_memory()
            .unwrap_or_else(|e| panic!("{e}"))
            .for_replica("a");
        let run = SessionId::new();
        index
            .queue_run(run, "tom", 5, &serde_json::json!({}), 4)
            .unwrap_or_else(|e| panic!("{e}"));
        let c = index.claim_trials(6, 1).unwrap_or_else(|e| panic!("{e}"));
        assert!(
            index
                .settle_trial(&c[0], Err("boom"))
                .unwrap_or_else(|e| panic!("{e}"))
        );
        let n = index.queue_counts(run).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!((n.queued, n.running, n.done, n.failed), (0, 0, 0, 4));
        assert!(n.settled());
        let rows = index.run_trials(run).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(rows[0].state, "failed");
        assert_eq!(rows[0].result.as_deref(), Some("boom"));
        assert_eq!(rows[3].state, "cancelled");
    }
}
