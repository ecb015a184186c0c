//! Headless trials: a session run from start to finish as fast as the CPU
//! allows, optionally recorded. Used by `drivecoach run`, automated runs
//! of the API and the evaluation.

use std::io::{Seek, Write};

use super::live::Session;
use super::messages::{SummaryRecord, TickRecord};
use super::metrics::{TrialMetrics, trial_metrics};
use super::recorder::{RecordError, Recorder};
use crate::sim::time::{SimTime, TICK_HZ};

/// A trial that has not finished after this long is stopped (and counts as
/// not completed), s.
pub const MAX_TRIAL_S: f64 = 150.0;

/// A finished trial.
#[derive(Debug, Clone)]
pub struct TrialOutcome {
    /// Every tick.
    pub ticks: Vec<TickRecord>,
    /// The summary record.
    pub summary: SummaryRecord,
    /// Its metrics.
    pub metrics: TrialMetrics,
}

/// Run `session` to the finish line (or the time limit), recording to
/// `recorder` if given.
pub fn run_trial<W: Write + Seek>(
    mut session: Session,
    recorder: Option<Recorder<W>>,
) -> Result<TrialOutcome, RecordError> {
    let mut recorder = recorder;
    if let Some(r) = recorder.as_mut() {
        r.meta(SimTime::default(), &session.meta())?;
    }
    let max_ticks = (MAX_TRIAL_S * f64::from(TICK_HZ)) as u64;
    let mut ticks = Vec::with_capacity(2048);
    while !session.finished() && session.run().state().time.tick() < max_ticks {
        let tick = session.step();
        if let Some(r) = recorder.as_mut() {
            r.tick(SimTime::from_ticks(tick.tick), &tick)?;
        }
        ticks.push(tick);
    }
    let metrics = trial_metrics(&ticks, session.finished());
    let summary = with_metrics(session.summary(), &metrics);
    if let Some(r) = recorder {
        r.finish(session.run().state().time, &summary)?;
    }
    Ok(TrialOutcome {
        ticks,
        summary,
        metrics,
    })
}

/// The summary with the trial metrics added to its `metrics` map (the
/// numeric ones, by field name), as every finished recording carries them.
pub fn with_metrics(mut summary: SummaryRecord, metrics: &TrialMetrics) -> SummaryRecord {
    if let Ok(serde_json::Value::Object(m)) = serde_json::to_value(metrics) {
        for (k, v) in m {
            if let Some(x) = v.as_f64() {
                summary.metrics.insert(k, x);
            }
        }
    }
    summary
}
