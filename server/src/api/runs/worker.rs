//! A replica's run workers: each takes a batch of queued trials from the
//! index (`index::queue`), runs them in lockstep on one blocking thread
//! while it holds a permit of the run pool, and settles each trial with
//! its result. The replica that settles a run's last trial completes the
//! run's status document. Idle workers look at the queue every
//! [`POLL`], and at once when a run is queued on their own replica.
//!
//! A worker stops taking trials when the server starts shutting down; the
//! batch in flight is finished. A replica killed mid-batch leaves its
//! trials `running`; the other replicas' sweep puts them back in the queue
//! once its heartbeat is stale (`api::replica`), and the replica itself
//! does so when it starts again.

use std::collections::HashMap;
use std::num::NonZeroUsize;
use std::sync::Arc;
use std::time::Duration;

use super::trials::{RunContext, TrialError, plan_for};
use super::{RunRequest, RunView, Runs, TrialResult, assemble};
use crate::api::index::{Claim, Index, IndexError};
use crate::api::metrics::Metrics;
use crate::api::quotas::QuotaConfig;
use crate::api::sessions::now_ms;
use crate::expert::cnn::CnnModel;
use crate::recording::store::{SessionId, Store};
use crate::session::batch::{Executor, Next};

/// How often an idle worker looks at the queue.
pub const POLL: Duration = Duration::from_millis(250);

/// How long a worker waits after the index failed before it tries again.
pub const BACKOFF: Duration = Duration::from_secs(1);

/// Runs whose plans a worker keeps built.
const PLANS_KEPT: usize = 16;

/// What the workers share.
#[derive(Clone)]
pub struct Workers {
    /// The pool and the shutdown signal.
    pub runs: Arc<Runs>,
    /// The queue.
    pub index: Index,
    /// Where recordings go.
    pub store: Store,
    /// The CNN, if loaded.
    pub model: Option<Arc<CnnModel>>,
    /// Counters.
    pub metrics: Arc<Metrics>,
    /// The disk floor.
    pub quotas: QuotaConfig,
    /// Trials taken at once.
    pub batch: usize,
}

impl std::fmt::Debug for Workers {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Workers")
            .field("batch", &self.batch)
            .finish_non_exhaustive()
    }
}

impl Workers {
    /// Start `n` workers on the current runtime, tracked by the run pool
    /// (shutdown waits for them).
    pub fn start(self, n: usize) {
        for _ in 0..n.max(1) {
            let w = self.clone();
            self.runs.tasks().spawn(async move { w.work().await });
        }
    }

    async fn work(self) {
        let mut plans: HashMap<SessionId, Arc<RunContext>> = HashMap::new();
        loop {
            if self.runs.closing() {
                return;
            }
            let permit = tokio::select! {
                () = self.runs.closing.cancelled() => return,
                p = Arc::clone(self.runs.pool()).acquire_owned() => match p {
                    Ok(p) => p,
                    Err(_) => return,
                },
            };
            let (index, batch) = (self.index.clone(), self.batch);
            let claimed =
                tokio::task::spawn_blocking(move || index.claim_trials(now_ms(), batch)).await;
            let claims = match claimed {
                Ok(Ok(c)) => c,
                Ok(Err(e)) => {
                    drop(permit);
                    tracing::warn!("taking trials from the queue: {e}");
                    self.pause(BACKOFF).await;
                    continue;
                }
                Err(e) => {
                    tracing::error!("run worker: {e}");
                    return;
                }
            };
            if claims.is_empty() {
                drop(permit);
                let woken = self.runs.wake.notified();
                tokio::select! {
                    () = self.runs.closing.cancelled() => return,
                    () = woken => {}
                    () = tokio::time::sleep(POLL) => {}
                }
                continue;
            }
            self.metrics.trials_claimed.inc_by(claims.len() as u64);
            if plans.len() > PLANS_KEPT {
                plans.clear();
            }
            let w = self.clone();
            let mut kept = std::mem::take(&mut plans);
            let done = tokio::task::spawn_blocking(move || {
                let _permit = permit;
                w.run_batch(&claims, &mut kept);
                kept
            })
            .await;
            match done {
                Ok(kept) => plans = kept,
                Err(e) => tracing::error!("run worker: {e}"),
            }
        }
    }

    async fn pause(&self, d: Duration) {
        tokio::select! {
            () = self.runs.closing.cancelled() => {}
            () = tokio::time::sleep(d) => {}
        }
    }

    /// A run's plan, built from its document.
    fn plan(&self, run_id: SessionId) -> Result<RunContext, String> {
        let (owner, view) = self
            .index
            .get_run::<RunView>(run_id)
            .map_err(|e| e.to_string())?
            .ok_or_else(|| format!("run {run_id} is not in the index"))?;
        let RunRequest::Trials(req) = &view.request else {
            return Err(format!("run {run_id} is a study, not trials"));
        };
        let (plan, course) =
            plan_for(req, self.model.is_some()).map_err(|e| format!("run {run_id}: {e}"))?;
        Ok(RunContext {
            plan,
            model: self.model.clone(),
            run_id,
            owner,
            course,
            store: self.store.clone(),
            index: self.index.clone(),
            metrics: Arc::clone(&self.metrics),
            quotas: self.quotas.clone(),
        })
    }

    /// Run the claimed trials in lockstep, settle each, and complete the
    /// documents of the runs whose last trial this was.
    fn run_batch(&self, claims: &[Claim], plans: &mut HashMap<SessionId, Arc<RunContext>>) {
        let mut outcomes: Vec<Option<Result<TrialResult, String>>> = vec![None; claims.len()];
        let mut runnable: Vec<(usize, Arc<RunContext>)> = Vec::with_capacity(claims.len());
        for (k, c) in claims.iter().enumerate() {
            let ctx = match plans.entry(c.run_id) {
                std::collections::hash_map::Entry::Occupied(e) => Arc::clone(e.get()),
                std::collections::hash_map::Entry::Vacant(e) => match self.plan(c.run_id) {
                    Ok(ctx) => Arc::clone(e.insert(Arc::new(ctx))),
                    Err(why) => {
                        outcomes[k] = Some(Err(why));
                        continue;
                    }
                },
            };
            runnable.push((k, ctx));
        }
        if !runnable.is_empty() {
            let exec = Executor {
                threads: NonZeroUsize::MIN,
                lanes: runnable.len(),
            };
            let open = |i: usize| {
                let (k, ctx) = &runnable[i];
                ctx.open(claims[*k].trial)
            };
            let close = |i: usize, ran| -> Result<Next<TrialResult, _>, TrialError> {
                let (k, ctx) = &runnable[i];
                ctx.close(claims[*k].trial, ran)
            };
            match exec.run(runnable.len(), &open, &close) {
                Ok(results) => {
                    for ((k, _), r) in runnable.iter().zip(results) {
                        outcomes[*k] = Some(Ok(r));
                    }
                }
                // The executor stops a batch at its first error: every
                // trial of the batch is failed with it.
                Err(e) => {
                    let why = e.to_string();
                    for (k, _) in &runnable {
                        outcomes[*k] = Some(Err(why.clone()));
                    }
                }
            }
        }
        let mut runs: Vec<SessionId> = claims.iter().map(|c| c.run_id).collect();
        runs.dedup();
        for (c, outcome) in claims.iter().zip(outcomes) {
            let outcome = outcome.unwrap_or_else(|| Err("not run".to_owned()));
            if let Err(e) = self.settle(c, outcome) {
                tracing::error!(run = %c.run_id, trial = c.trial, "settling a trial: {e}");
            }
        }
        for run_id in runs {
            if let Err(e) = self.complete(run_id) {
                tracing::error!(run = %run_id, "completing the run: {e}");
            }
        }
    }

    fn settle(&self, c: &Claim, outcome: Result<TrialResult, String>) -> Result<(), IndexError> {
        let text = match &outcome {
            Ok(r) => Ok(serde_json::to_string(r).map_err(|source| IndexError::Json {
                column: "trials.result",
                source,
            })?),
            Err(e) => Err(e.as_str()),
        };
        let outcome = text.as_ref().map(String::as_str).map_err(|e| *e);
        if !self.index.settle_trial(c, outcome)? {
            tracing::warn!(
                run = %c.run_id,
                trial = c.trial,
                "a trial taken back from this replica was done elsewhere; this result is dropped"
            );
        }
        Ok(())
    }

    /// Write the run's final document once none of its trials is open.
    fn complete(&self, run_id: SessionId) -> Result<(), IndexError> {
        if !self.index.queue_counts(run_id)?.settled() {
            return Ok(());
        }
        let Some((_, view)) = self.index.get_run::<RunView>(run_id)? else {
            return Ok(());
        };
        let rows = self.index.run_trials(run_id)?;
        let view = assemble(view, &rows);
        tracing::info!(run = %run_id, trials = view.trials_done, status = ?view.status, "run ended");
        self.index.replace_run_body(run_id, &view)
    }
}
