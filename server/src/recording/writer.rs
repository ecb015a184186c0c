//! The recording writer of a live session: an OS thread that owns the MCAP
//! [`Recorder`] and the partial file, fed through a bounded channel, so a
//! slow disk never stalls the 30 Hz loop (the loop only `try_send`s; when
//! the queue is full the batch is dropped, counted and logged — data
//! loss, so ERROR). Messages go over in batches of [`BATCH_TICKS`] ticks:
//! a wake-up of the writer thread per tick was the largest single cost of
//! a live session (futex wake and wait, two context switches), and the
//! recorder flushes its chunk once a second anyway, so a killed process
//! loses what it lost before — the last second. On `Finish` it adds the trial metrics to the summary,
//! finishes the file, syncs it and renames `<id>.mcap.partial` to
//! `<id>.mcap`, then answers on a oneshot channel.

use std::fs::File;
use std::io::BufWriter;
use std::path::PathBuf;
use std::sync::mpsc::{Receiver, SyncSender, TrySendError, sync_channel};

use tokio::sync::oneshot;

use prometheus_client::metrics::counter::Counter;

use super::reader::read_partial_ticks;
use super::recorder::{RecordError, Recorder};
use super::store::{SessionId, Store};
use crate::session::batch::with_metrics;
use crate::session::messages::{Event, MetaRecord, SummaryRecord, TickRecord};
use crate::session::metrics::trial_metrics;
use crate::sim::time::SimTime;

/// Ticks sent to the writer at once: one second, the recorder's flush
/// interval ([`super::recorder::FLUSH_EVERY_TICKS`]).
pub const BATCH_TICKS: usize = 30;

/// Batches the writer may fall behind by: ten seconds of ticks. More
/// means the disk is failing, not slow, and memory must stay bounded.
pub const WRITER_QUEUE: usize = 10;

/// What the loop sends.
#[derive(Debug)]
pub enum WriterMsg {
    /// One tick at recording time `time`, with its JSON (encoded once by
    /// the caller, who sent the same bytes to the clients).
    Tick(SimTime, Box<TickRecord>, String),
    /// An event between ticks.
    Event(SimTime, Event),
    /// The run restarted: metrics start again.
    Reset,
    /// The end.
    Finish {
        /// Recording time of the summary.
        time: SimTime,
        /// The session's summary (trial metrics are added here).
        summary: Box<SummaryRecord>,
        /// Crossed the finish line.
        completed: bool,
        /// Where the answer goes.
        reply: oneshot::Sender<Result<Finished, WriterError>>,
    },
}

/// A finished recording.
#[derive(Debug, Clone)]
pub struct Finished {
    /// The summary written (with the trial metrics).
    pub summary: SummaryRecord,
    /// The file.
    pub path: PathBuf,
    /// Its size.
    pub bytes: u64,
}

/// Why the writer failed.
#[derive(Debug, thiserror::Error)]
pub enum WriterError {
    /// Encoding or MCAP trouble.
    #[error(transparent)]
    Record(#[from] RecordError),
    /// File trouble.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The error.
        source: std::io::Error,
    },
    /// The writer thread is gone.
    #[error("the recording writer stopped")]
    Gone,
    /// The ticks could not be read back for the summary.
    #[error("reading the recording back: {0}")]
    Reread(#[from] super::reader::ReadError),
}

/// The loop's end of the writer.
#[derive(Debug)]
pub struct RecordingWriter {
    tx: Option<SyncSender<Vec<WriterMsg>>>,
    /// Messages not yet sent, and how many of them are ticks.
    pending: Vec<WriterMsg>,
    pending_ticks: usize,
    /// Counts messages dropped because the writer fell behind (data lost).
    dropped_counter: Counter,
    dropped: u64,
}

impl RecordingWriter {
    /// Create `<id>.mcap.partial`, write the meta record and start the thread.
    pub fn start(
        store: &Store,
        id: SessionId,
        meta: &MetaRecord,
        dropped_counter: Counter,
    ) -> Result<Self, WriterError> {
        let path = store.partial_path(id);
        let io = |source| WriterError::Io {
            path: path.clone(),
            source,
        };
        let file = File::create(&path).map_err(io)?;
        let mut recorder = Recorder::new(BufWriter::new(file))?;
        recorder.meta(SimTime::default(), meta)?;
        let (tx, rx) = sync_channel::<Vec<WriterMsg>>(WRITER_QUEUE);
        let store = store.clone();
        std::thread::Builder::new()
            .name(format!("rec-{id}"))
            .spawn(move || write_loop(recorder, rx, store, id))
            .map_err(io)?;
        Ok(Self {
            tx: Some(tx),
            pending: Vec::with_capacity(BATCH_TICKS + 4),
            pending_ticks: 0,
            dropped_counter,
            dropped: 0,
        })
    }

    fn send(&mut self, msg: WriterMsg) {
        if matches!(msg, WriterMsg::Tick(..)) {
            self.pending_ticks += 1;
        }
        self.pending.push(msg);
        if self.pending_ticks >= BATCH_TICKS {
            self.flush();
        }
    }

    /// Hand the pending messages to the writer thread.
    fn flush(&mut self) {
        self.pending_ticks = 0;
        if self.pending.is_empty() {
            return;
        }
        let batch = std::mem::replace(&mut self.pending, Vec::with_capacity(BATCH_TICKS + 4));
        let Some(tx) = &self.tx else { return };
        match tx.try_send(batch) {
            Ok(()) => {}
            Err(TrySendError::Full(lost)) => {
                self.dropped += lost.len() as u64;
                self.dropped_counter.inc_by(lost.len() as u64);
                let before = self.dropped - lost.len() as u64;
                // Logged when the count passes a power of two: 1, 2, 4, …
                if before.leading_zeros() != self.dropped.leading_zeros() {
                    tracing::error!(
                        dropped = self.dropped,
                        "recording writer is behind; messages dropped"
                    );
                }
            }
            Err(TrySendError::Disconnected(_)) => {
                tracing::error!(
                    "recording writer stopped; the rest of the session is not recorded"
                );
                self.tx = None;
            }
        }
    }

    /// Record a tick whose JSON is `json`.
    pub fn tick(&mut self, time: SimTime, tick: TickRecord, json: String) {
        self.send(WriterMsg::Tick(time, Box::new(tick), json));
    }

    /// Record an event outside a tick.
    pub fn event(&mut self, time: SimTime, event: Event) {
        self.send(WriterMsg::Event(time, event));
    }

    /// The run restarted.
    pub fn reset(&mut self) {
        self.send(WriterMsg::Reset);
    }

    /// Finish the recording (waits for the writer, not for the loop's clock).
    pub async fn finish(
        mut self,
        time: SimTime,
        summary: SummaryRecord,
        completed: bool,
    ) -> Result<Finished, WriterError> {
        let mut last = std::mem::take(&mut self.pending);
        let tx = self.tx.take().ok_or(WriterError::Gone)?;
        let (reply, answer) = oneshot::channel();
        last.push(WriterMsg::Finish {
            time,
            summary: Box::new(summary),
            completed,
            reply,
        });
        // The finish must not be dropped: a blocking send on a helper thread.
        tokio::task::spawn_blocking(move || tx.send(last))
            .await
            .map_err(|_| WriterError::Gone)?
            .map_err(|_| WriterError::Gone)?;
        answer.await.map_err(|_| WriterError::Gone)?
    }
}

fn write_loop(
    mut recorder: Recorder<BufWriter<File>>,
    rx: Receiver<Vec<WriterMsg>>,
    store: Store,
    id: SessionId,
) {
    // The run's ticks are not kept here (memory would grow with the
    // session): at the end they are read back from the file, from the
    // first tick after the last reset.
    let mut metrics_from: Option<u64> = Some(0);
    let mut failed = false;
    for msg in rx.iter().flatten() {
        let result = match msg {
            WriterMsg::Tick(time, tick, json) => {
                metrics_from.get_or_insert(time.nanos());
                recorder.tick_encoded(time, &tick, json.as_bytes())
            }
            WriterMsg::Event(time, event) => recorder.event(time, &event),
            WriterMsg::Reset => {
                metrics_from = None;
                Ok(())
            }
            WriterMsg::Finish {
                time,
                summary,
                completed,
                reply,
            } => {
                let from = metrics_from.unwrap_or(u64::MAX);
                let summary = match recorder.flush().map_err(WriterError::from).and_then(|()| {
                    read_partial_ticks(&store.partial_path(id), from).map_err(WriterError::from)
                }) {
                    Ok(ticks) => with_metrics(*summary, &trial_metrics(&ticks, completed)),
                    Err(e) => {
                        tracing::error!(session = %id, "reading the ticks back for the summary: {e}");
                        *summary
                    }
                };
                // The receiver may be gone (shutdown timeout); the file is done anyway.
                let _ = reply.send(finish(recorder, time, summary, &store, id));
                return;
            }
        };
        if let Err(e) = result
            && !failed
        {
            failed = true;
            tracing::error!(session = %id, "recording failed: {e}");
        }
    }
    // The loop went away without finishing: leave the partial file for the
    // start-up repair, but make sure what we have is on disk.
    tracing::error!(session = %id, "session loop ended without finishing its recording");
}

fn finish(
    recorder: Recorder<BufWriter<File>>,
    time: SimTime,
    summary: SummaryRecord,
    store: &Store,
    id: SessionId,
) -> Result<Finished, WriterError> {
    let partial = store.partial_path(id);
    let io = |source| WriterError::Io {
        path: partial.clone(),
        source,
    };
    let writer = recorder.finish(time, &summary)?;
    let file = writer.into_inner().map_err(|e| io(e.into_error()))?;
    file.sync_all().map_err(io)?;
    let bytes = file.metadata().map_err(io)?.len();
    drop(file);
    let path = store.publish(&partial, id).map_err(|e| WriterError::Io {
        path: e.path,
        source: e.source,
    })?;
    Ok(Finished {
        summary,
        path,
        bytes,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::session::metrics::TrialMetrics;
    use crate::session::spec::{ExpertChoice, Mode, SessionSpec, SpeedSpec};
    use crate::sim::course::Course;

    /// The summary's metrics are those of the ticks since the last reset,
    /// read back from the file (the writer keeps no ticks), equal to the
    /// metrics of the same ticks computed directly.
    #[tokio::test]
    async fn the_summary_is_computed_from_the_ticks_since_the_last_reset() {
        let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
        let store = Store::open(dir.path()).unwrap_or_else(|e| panic!("{e}"));
        let course = Course::default_slalom().unwrap_or_else(|e| panic!("{e}"));
        let spec = SessionSpec {
            speed: SpeedSpec::Constant { kmh: 30.0 },
            ..SessionSpec::new(Mode::Autopilot, course, ExpertChoice::D1, 5)
        };
        let mut session = spec.build(None).unwrap_or_else(|e| panic!("{e}"));
        let id = SessionId::new();
        let mut w = RecordingWriter::start(&store, id, &session.meta(), Counter::default())
            .unwrap_or_else(|e| panic!("{e}"));
        let mut base = 0;
        let mut after_reset = Vec::new();
        for (run, n) in [(0, 75usize), (1, 100)] {
            if run == 1 {
                w.reset();
                session.restart();
            }
            for _ in 0..n {
                let t = session.step();
                let json = serde_json::to_string(&t).unwrap_or_default();
                if run == 1 {
                    after_reset.push(t.clone());
                }
                w.tick(SimTime::from_ticks(base + t.tick), t, json);
            }
            base += n as u64 + 1;
        }
        let finished = w
            .finish(session.run().state().time, session.summary(), false)
            .await
            .unwrap_or_else(|e| panic!("{e}"));
        let expected = with_metrics(session.summary(), &trial_metrics(&after_reset, false));
        assert_eq!(finished.summary, expected);
        let m: TrialMetrics = crate::session::metrics::trial_metrics(&after_reset, false);
        assert!((m.duration_s - 100.0 / 30.0).abs() < 1e-9);
        assert!(finished.bytes > 0 && finished.path.exists());
    }
}
