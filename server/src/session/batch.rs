//! The one executor of batches of trials: `drivecoach run`, the report, the
//! dataset's demonstrations, DAgger rollouts and the API's automated runs
//! all hand it jobs ([`Job`]: a built session, when to stop it, where its
//! ticks go) and get back each finished trial ([`Ran`]) in index order.
//!
//! Speed: trials run on every core (one scoped thread per worker), and
//! each worker steps up to [`Executor::lanes`] trials in lockstep so that
//! the CNN runs once per tick for all of them ([`CnnBatcher`]) instead of
//! once per trial. Results do not depend on the thread or lane count: each
//! trial is a pure function of its job, and a CNN answer does not depend
//! on what else is in its batch (pinned by the CNN's tests).
//!
//! Pure apart from the threads: sinks (recorders) are handed in by the
//! caller; nothing here opens a file.

use std::convert::Infallible;
use std::num::NonZeroUsize;
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::live::Session;
use super::messages::{SummaryRecord, TickRecord};
use super::metrics::{TrialMetrics, trial_metrics};
use super::spec::{ExpertSlot, MAX_TRIAL_S};
use crate::expert::cnn::CnnBatcher;
use crate::expert::features::FeatureMatrix;
use crate::sim::time::TICK_HZ;

/// Trials each worker steps in lockstep by default: enough that a CNN
/// batch amortises tract's per-call cost (README, Benchmarks), few enough
/// that the trials' tick lists stay small in memory.
pub const DEFAULT_LANES: usize = 32;

/// When a trial stops.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StopRule {
    /// Stop when this many ticks have run.
    pub max_ticks: u64,
    /// Stop when the car has been off the road this many ticks.
    pub max_off_road_ticks: Option<u64>,
    /// Stop at the first cone touched, set entered or road edge crossed
    /// (a demonstration that is not clean is of no use).
    pub stop_unclean: bool,
}

impl StopRule {
    /// An automated trial: to the finish or [`MAX_TRIAL_S`].
    pub const TRIAL: Self = Self {
        max_ticks: (MAX_TRIAL_S as u64) * TICK_HZ as u64,
        max_off_road_ticks: None,
        stop_unclean: false,
    };
}

/// Why a trial stopped.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema, thiserror::Error,
)]
#[serde(rename_all = "snake_case")]
pub enum StopReason {
    /// It crossed the finish line.
    #[error("crossed the finish line")]
    Finished,
    /// It ran out of time.
    #[error("did not finish within the time limit")]
    TimeLimit,
    /// It was off the road too long.
    #[error("was off the road too long")]
    OffRoadLimit,
    /// (Clean runs only) it touched a cone or entered a set.
    #[error("hit a cone or entered a cone set")]
    ConeHit,
    /// (Clean runs only) it left the road.
    #[error("left the road")]
    OffRoad,
}

impl From<Infallible> for StopReason {
    fn from(never: Infallible) -> Self {
        match never {}
    }
}

/// Where a trial's ticks go as they are made (a recorder, or nowhere).
pub trait TickSink: Send {
    /// What can go wrong.
    type Error: Send;
    /// One tick.
    fn tick(&mut self, tick: &TickRecord) -> Result<(), Self::Error>;
}

/// Ticks go nowhere (they are still kept in [`Ran::ticks`]).
impl TickSink for () {
    type Error = Infallible;
    fn tick(&mut self, _: &TickRecord) -> Result<(), Infallible> {
        Ok(())
    }
}

/// One trial to run.
#[derive(Debug)]
pub struct Job<S> {
    /// At the start line.
    pub session: Session,
    /// When to stop.
    pub stop: StopRule,
    /// Where its ticks go.
    pub sink: S,
}

/// A finished trial.
#[derive(Debug)]
pub struct Ran<S> {
    /// The session as it ended.
    pub session: Session,
    /// Every tick.
    pub ticks: Vec<TickRecord>,
    /// Why it stopped.
    pub reason: StopReason,
    /// Its metrics.
    pub metrics: TrialMetrics,
    /// The summary record, with the metrics.
    pub summary: SummaryRecord,
    /// The sink, to finish.
    pub sink: S,
}

/// What to do with a finished trial's slot.
#[derive(Debug)]
pub enum Next<R, S> {
    /// The trial's result.
    Done(R),
    /// Run this job in its place (a rejected draw redrawn).
    Again(Box<Job<S>>),
}

/// The summary with the trial metrics added to its `metrics` map (the
/// numeric ones, by field name), as every finished recording carries them.
pub fn with_metrics(mut summary: SummaryRecord, metrics: &TrialMetrics) -> SummaryRecord {
    summary.completed = metrics.completed;
    summary.verdict = Some(metrics.verdict.clone());
    summary.assistance = Some(metrics.assistance);
    summary.score = Some(metrics.score);
    if let Ok(serde_json::Value::Object(m)) = serde_json::to_value(metrics) {
        // The score has its own field.
        for (k, v) in m.into_iter().filter(|(k, _)| k != "score") {
            if let Some(x) = v.as_f64() {
                summary.metrics.insert(k, x);
            }
        }
    }
    summary
}

/// How many threads to use by default: every core.
pub fn default_threads() -> NonZeroUsize {
    std::thread::available_parallelism().unwrap_or(NonZeroUsize::MIN)
}

/// Runs batches of trials.
#[derive(Debug, Clone, Copy)]
pub struct Executor {
    /// Worker threads.
    pub threads: NonZeroUsize,
    /// Trials per worker stepped in lockstep (≥ 1).
    pub lanes: usize,
}

impl Default for Executor {
    fn default() -> Self {
        Self {
            threads: default_threads(),
            lanes: DEFAULT_LANES,
        }
    }
}

struct Lane<S> {
    index: usize,
    job: Job<S>,
    ticks: Vec<TickRecord>,
}

fn stop_before(lane: &Lane<impl Sized>) -> Option<StopReason> {
    let run = lane.job.session.run();
    if run.finished() {
        return Some(StopReason::Finished);
    }
    if run.state().time.tick() >= lane.job.stop.max_ticks {
        return Some(StopReason::TimeLimit);
    }
    if lane
        .job
        .stop
        .max_off_road_ticks
        .is_some_and(|m| run.stats().off_road_ticks >= m)
    {
        return Some(StopReason::OffRoadLimit);
    }
    None
}

fn stop_after(lane: &Lane<impl Sized>) -> Option<StopReason> {
    if !lane.job.stop.stop_unclean {
        return None;
    }
    let stats = lane.job.session.run().stats();
    if stats.cones_hit > 0 || stats.sets_entered > 0 {
        Some(StopReason::ConeHit)
    } else if stats.off_road_ticks > 0 {
        Some(StopReason::OffRoad)
    } else {
        None
    }
}

fn ran<S>(lane: Lane<S>, reason: StopReason) -> (usize, Ran<S>) {
    let Lane { index, job, ticks } = lane;
    let metrics = trial_metrics(&ticks, &job.session.run().judge());
    let summary = with_metrics(job.session.summary(), &metrics);
    (
        index,
        Ran {
            session: job.session,
            ticks,
            reason,
            metrics,
            summary,
            sink: job.sink,
        },
    )
}

impl Executor {
    /// One thread, one lane: trials one after the other.
    pub fn sequential() -> Self {
        Self {
            threads: NonZeroUsize::MIN,
            lanes: 1,
        }
    }

    /// Run trials `0..n`: `open(i)` makes trial i's job, `close(i, ran)`
    /// turns the finished trial into its result (or a job to run in its
    /// place). Results come back in index order. The first error stops
    /// the batch (trials not yet opened are not run) and is returned.
    pub fn run<S, R, E>(
        &self,
        n: usize,
        open: &(dyn Fn(usize) -> Result<Job<S>, E> + Sync),
        close: &(dyn Fn(usize, Ran<S>) -> Result<Next<R, S>, E> + Sync),
    ) -> Result<Vec<R>, E>
    where
        S: TickSink,
        E: From<S::Error> + Send,
        R: Send,
    {
        let next = AtomicUsize::new(0);
        let failed = AtomicBool::new(false);
        let results: Mutex<Vec<(usize, R)>> = Mutex::new(Vec::with_capacity(n));
        let first_error: Mutex<Option<E>> = Mutex::new(None);
        let lanes = self.lanes.max(1);
        let worker = || {
            if let Err(e) = self.work(n, lanes, &next, &failed, open, close, &results) {
                failed.store(true, Ordering::Release);
                if let Ok(mut slot) = first_error.lock() {
                    slot.get_or_insert(e);
                }
            }
        };
        let workers = self.threads.get().min(n.max(1));
        std::thread::scope(|s| {
            for _ in 1..workers {
                s.spawn(worker);
            }
            worker();
        });
        if let Some(e) = first_error.into_inner().ok().flatten() {
            return Err(e);
        }
        let mut all = results.into_inner().unwrap_or_else(|p| p.into_inner());
        all.sort_by_key(|(i, _)| *i);
        Ok(all.into_iter().map(|(_, r)| r).collect())
    }

    #[allow(clippy::too_many_arguments)]
    fn work<S, R, E>(
        &self,
        n: usize,
        lanes: usize,
        next: &AtomicUsize,
        failed: &AtomicBool,
        open: &(dyn Fn(usize) -> Result<Job<S>, E> + Sync),
        close: &(dyn Fn(usize, Ran<S>) -> Result<Next<R, S>, E> + Sync),
        results: &Mutex<Vec<(usize, R)>>,
    ) -> Result<(), E>
    where
        S: TickSink,
        E: From<S::Error>,
    {
        let mut active: Vec<Lane<S>> = Vec::with_capacity(lanes);
        let mut batcher: Option<CnnBatcher> = None;
        let mut matrices: Vec<FeatureMatrix> = Vec::with_capacity(lanes);
        let mut asking: Vec<usize> = Vec::with_capacity(lanes);
        let mut answers = Vec::with_capacity(lanes);
        let mut done: Vec<(usize, StopReason)> = Vec::new();
        loop {
            if failed.load(Ordering::Acquire) {
                return Ok(());
            }
            while active.len() < lanes {
                let index = next.fetch_add(1, Ordering::Relaxed);
                if index >= n {
                    break;
                }
                active.push(Lane {
                    index,
                    job: open(index)?,
                    ticks: Vec::with_capacity(1024),
                });
            }
            if active.is_empty() {
                return Ok(());
            }
            // Lanes that are over before this tick.
            done.clear();
            for (k, lane) in active.iter().enumerate() {
                if let Some(r) = stop_before(lane) {
                    done.push((k, r));
                }
            }
            if done.is_empty() {
                // First halves, then one CNN call for every lane that asks.
                matrices.clear();
                asking.clear();
                for (k, lane) in active.iter_mut().enumerate() {
                    if let Some(m) = lane.job.session.begin_tick() {
                        if batcher.is_none()
                            && let ExpertSlot::Cnn(r) = lane.job.session.expert_slot()
                        {
                            batcher = Some(r.model().batcher());
                        }
                        matrices.push(m);
                        asking.push(k);
                    }
                }
                answers.clear();
                if let Some(b) = batcher.as_mut().filter(|_| !matrices.is_empty()) {
                    b.infer(&matrices, &mut answers);
                }
                let mut answer = answers.drain(..);
                let mut asked = asking.iter().peekable();
                for (k, lane) in active.iter_mut().enumerate() {
                    let cnn = if asked.peek() == Some(&&k) {
                        asked.next();
                        answer.next()
                    } else {
                        None
                    };
                    let tick = lane.job.session.end_tick(cnn);
                    lane.job.sink.tick(&tick)?;
                    lane.ticks.push(tick);
                    if let Some(r) = stop_after(lane) {
                        done.push((k, r));
                    }
                }
            }
            // Close finished lanes, last first so indices stay valid.
            done.sort_unstable_by_key(|(k, _)| std::cmp::Reverse(*k));
            for &(k, reason) in &done {
                let lane = active.swap_remove(k);
                let (index, ran) = ran(lane, reason);
                match close(index, ran)? {
                    Next::Done(r) => {
                        if let Ok(mut all) = results.lock() {
                            all.push((index, r));
                        }
                    }
                    Next::Again(job) => active.push(Lane {
                        index,
                        job: *job,
                        ticks: Vec::with_capacity(1024),
                    }),
                }
            }
        }
    }
}

/// A batch's aggregate metrics (the bottom line of `drivecoach run`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct BatchSummary {
    /// Fraction of trials completed with no cone and no set entered.
    pub success_rate: f64,
    /// Trials that crossed the finish line.
    pub completed: usize,
    /// Trials completed cone-free.
    pub cone_free: usize,
    /// Mean peak |wheel angle|, deg.
    pub mean_peak_wheel_angle_deg: f64,
    /// Mean RMS steering rate, deg/s.
    pub mean_rms_steering_rate_degps: f64,
    /// Mean steering reversal rate, 1/min.
    pub mean_reversal_rate_per_min: f64,
    /// Mean peak |lateral acceleration|, m/s².
    pub mean_peak_lateral_accel_mps2: f64,
    /// Mean RMS error against the expert, deg.
    pub mean_rms_error_vs_expert_deg: f64,
    /// Cones hit over all trials.
    pub total_cones_hit: u32,
    /// Trials that passed (`session::verdict`).
    #[serde(default)]
    pub passed: usize,
    /// Trials that were assisted.
    #[serde(default)]
    pub assisted: usize,
}

/// A clean trial: completed, no cone touched, no set area entered.
pub fn is_clean(m: &TrialMetrics) -> bool {
    m.completed && m.cones_hit == 0 && m.sets_entered == 0
}

/// Mean of the values, 0 for none.
pub fn mean(xs: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = xs.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    if n == 0 { 0.0 } else { s / n as f64 }
}

impl BatchSummary {
    /// Aggregate the trials' metrics.
    pub fn of<M: std::borrow::Borrow<TrialMetrics>>(trials: &[M]) -> Self {
        let trials: Vec<&TrialMetrics> = trials.iter().map(|m| m.borrow()).collect();
        let cone_free = trials.iter().filter(|m| is_clean(m)).count();
        let avg = |f: fn(&TrialMetrics) -> f64| mean(trials.iter().map(|m| f(m)));
        Self {
            success_rate: cone_free as f64 / trials.len().max(1) as f64,
            completed: trials.iter().filter(|m| m.completed).count(),
            cone_free,
            mean_peak_wheel_angle_deg: avg(|m| m.peak_wheel_angle_deg),
            mean_rms_steering_rate_degps: avg(|m| m.rms_steering_rate_degps),
            mean_reversal_rate_per_min: avg(|m| m.reversal_rate_per_min),
            mean_peak_lateral_accel_mps2: avg(|m| m.peak_lateral_accel_mps2),
            mean_rms_error_vs_expert_deg: avg(|m| m.rms_error_vs_expert_deg),
            total_cones_hit: trials.iter().map(|m| m.cones_hit).sum(),
            passed: trials.iter().filter(|m| m.verdict.passed).count(),
            assisted: trials.iter().filter(|m| m.assistance.assisted).count(),
        }
    }
}

#[cfg(test)]
pub(crate) mod tests;
