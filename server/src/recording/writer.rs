//! The recording writer of a live session: an OS thread that owns the MCAP
//! [`Recorder`] and the partial file, fed through a bounded channel, so a
//! slow disk never stalls the 30 Hz loop (the loop only `try_send`s; when
//! the queue is full the batch is dropped, counted and logged — data
//! loss, so ERROR). Messages go over in batches of [`BATCH_TICKS`] ticks:
//! a wake-up of the writer thread per tick was the largest single cost of
//! a live session (futex wake and wait, two context switches), and the
//! recorder flushes its chunk once a second anyway, so a killed process
//! loses what it lost before — the last second. The session is written
//! to a working file without chunks, `<id>.mcap.partial`, so the thread's
//! memory stays flat however long the session (see the recorder's docs).
//! On `Finish` it copies the working file into the chunked, compressed
//! recording (through `<id>.mcap.repairing`), adds the trial metrics of the
//! ticks read on the way to the summary, syncs it, publishes it to the
//! store (renamed to `<id>.mcap`, or uploaded: this thread waits for the
//! upload), removes the working file and answers on a oneshot channel.

use std::fs::File;
use std::io::BufWriter;
use std::path::PathBuf;
use std::sync::mpsc::{Receiver, SyncSender, TrySendError, sync_channel};

use tokio::sync::oneshot;

use prometheus_client::metrics::counter::Counter;

use super::recorder::{RecordError, Recorder};
use super::store::{SessionId, Store, StoreError};
use crate::session::batch::with_metrics;
use crate::session::messages::{
    Event, MetaRecord, SummaryRecord, TickRecord, normalise_ticks, topics,
};
use crate::session::metrics::trial_metrics;
use crate::session::verdict::Judge;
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
    /// Its local copy.
    pub path: PathBuf,
    /// Its size once it is in the store; `None` while its upload is
    /// pending (the file is kept, see `Store::upload_pending`).
    pub bytes: Option<u64>,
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
    /// Publishing the finished file failed.
    #[error(transparent)]
    Store(#[from] StoreError),
    /// The writer thread is gone.
    #[error("the recording writer stopped")]
    Gone,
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
        let mut recorder = Recorder::live(BufWriter::new(file))?;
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
                metrics_from.get_or_insert(recorder.log_time(time));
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
                let ended = Ending {
                    time,
                    summary: *summary,
                    completed,
                    metrics_from: from,
                };
                // The receiver may be gone (shutdown timeout); the file is done anyway.
                let _ = reply.send(finish(recorder, ended, &store, id));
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

/// How a session ended, for its recording.
struct Ending {
    time: SimTime,
    summary: SummaryRecord,
    completed: bool,
    /// The run's first tick (after the last reset), for the metrics.
    metrics_from: u64,
}

/// End the working file, then write the recording: every message of the
/// working file copied in order into a chunked, compressed file, and the
/// summary with the metrics of the run's ticks read back on the way (the
/// writer keeps no ticks while the session runs). A crash in between
/// leaves the working file, which the start-up repair recovers.
fn finish(
    mut working: Recorder<BufWriter<File>>,
    ended: Ending,
    store: &Store,
    id: SessionId,
) -> Result<Finished, WriterError> {
    working.flush()?;
    // Dropping the MCAP writer writes the working file's footer.
    drop(working);
    let partial = store.partial_path(id);
    let out = store.repairing_path(id);
    let io = |path: &PathBuf| {
        let path = path.clone();
        move |source| WriterError::Io { path, source }
    };
    let bytes = std::fs::read(&partial).map_err(io(&partial))?;
    let stream =
        mcap::MessageStream::new_with_options(&bytes, mcap::read::Options::IgnoreEndMagic.into())
            .map_err(RecordError::from)?;
    let file = File::create(&out).map_err(io(&out))?;
    let mut recording = Recorder::new(BufWriter::new(file))?;
    let mut ticks: Vec<TickRecord> = Vec::new();
    let mut meta: Option<MetaRecord> = None;
    for message in stream {
        let message = message.map_err(RecordError::from)?;
        let topic = message.channel.topic.as_str();
        if topic == topics::META && meta.is_none() {
            match serde_json::from_slice(&message.data) {
                Ok(m) => meta = Some(m),
                Err(e) => tracing::error!(session = %id, "the recorded meta does not decode: {e}"),
            }
        }
        if topic == topics::TICK && message.log_time >= ended.metrics_from {
            match serde_json::from_slice(&message.data) {
                Ok(tick) => ticks.push(tick),
                Err(e) => tracing::error!(session = %id, "a recorded tick does not decode: {e}"),
            }
        }
        recording.copy(topic, message.log_time, &message.data)?;
    }
    drop(bytes);
    normalise_ticks(&mut ticks);
    let summary = match &meta {
        Some(m) => {
            let judge = Judge {
                course: &m.course,
                plant: &m.plant,
            };
            with_metrics(ended.summary, &trial_metrics(&ticks, &judge))
        }
        // Never written without a meta; without one, no verdict.
        None => SummaryRecord {
            completed: ended.completed,
            ..ended.summary
        },
    };
    drop(ticks);
    let file = recording
        .finish(ended.time, &summary)?
        .into_inner()
        .map_err(|e| io(&out)(e.into_error()))?;
    file.sync_all().map_err(io(&out))?;
    drop(file);
    let (path, bytes) = match store.publish(&out, id) {
        Ok(published) => (published.path, Some(published.bytes)),
        Err(StoreError::Pending { path, cause }) => {
            tracing::warn!(session = %id, "recording kept for a later upload: {cause}");
            (path, None)
        }
        Err(e) => return Err(e.into()),
    };
    std::fs::remove_file(&partial).map_err(io(&partial))?;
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
        // The same messages through a chunked recorder, for the file's bytes.
        let mut direct =
            Recorder::new(std::io::Cursor::new(Vec::new())).unwrap_or_else(|e| panic!("{e}"));
        direct
            .meta(SimTime::default(), &session.meta())
            .unwrap_or_else(|e| panic!("{e}"));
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
                let time = SimTime::from_ticks(base + t.tick);
                direct.tick(time, &t).unwrap_or_else(|e| panic!("{e}"));
                w.tick(time, t, json);
            }
            base += n as u64 + 1;
        }
        let finished = w
            .finish(session.run().state().time, session.summary(), false)
            .await
            .unwrap_or_else(|e| panic!("{e}"));
        let judge = session.run().judge();
        let expected = with_metrics(session.summary(), &trial_metrics(&after_reset, &judge));
        assert_eq!(finished.summary, expected);
        let m: TrialMetrics = crate::session::metrics::trial_metrics(&after_reset, &judge);
        assert!((m.duration_s - 100.0 / 30.0).abs() < 1e-9);
        assert!(finished.bytes.is_some_and(|b| b > 0) && finished.path.exists());
        // The working file is gone, and the recording is the file a chunked
        // recorder writes for the same messages, byte for byte.
        assert!(!store.partial_path(id).exists());
        let direct = direct
            .finish(session.run().state().time, &finished.summary)
            .unwrap_or_else(|e| panic!("{e}"))
            .into_inner();
        let written = std::fs::read(&finished.path).unwrap_or_default();
        let topics_of = |b: &[u8]| -> Vec<(String, u64, usize)> {
            mcap::MessageStream::new(b)
                .unwrap_or_else(|e| panic!("{e}"))
                .map(|m| m.unwrap_or_else(|e| panic!("{e}")))
                .map(|m| (m.channel.topic.clone(), m.log_time, m.data.len()))
                .collect()
        };
        let (a, b) = (topics_of(&written), topics_of(&direct));
        for (i, (x, y)) in a.iter().zip(&b).enumerate() {
            assert_eq!(x, y, "message {i}");
        }
        assert_eq!(a.len(), b.len());
        assert_eq!(written.len(), direct.len());
        assert!(written == direct, "the recording differs from a direct one");
    }

    /// The working file of a live session has no chunks, so its MCAP writer
    /// keeps nothing per second of driving; it is readable while written.
    #[test]
    fn the_working_file_has_no_chunks_and_reads_while_open() {
        let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
        let path = dir.path().join("w.mcap.partial");
        let file = File::create(&path).unwrap_or_else(|e| panic!("{e}"));
        let course = Course::default_slalom().unwrap_or_else(|e| panic!("{e}"));
        let spec = SessionSpec::new(Mode::Autopilot, course, ExpertChoice::D1, 5);
        let mut session = spec.build(None).unwrap_or_else(|e| panic!("{e}"));
        let mut rec = Recorder::live(BufWriter::new(file)).unwrap_or_else(|e| panic!("{e}"));
        rec.meta(SimTime::default(), &session.meta())
            .unwrap_or_else(|e| panic!("{e}"));
        for _ in 0..65 {
            let t = session.step();
            rec.tick(SimTime::from_ticks(t.tick), &t)
                .unwrap_or_else(|e| panic!("{e}"));
        }
        // Two flushes (at 30 and 60 ticks) have reached the file.
        let bytes = std::fs::read(&path).unwrap_or_default();
        let mut ticks = 0;
        let mut chunks = 0;
        let mut tick_channel = None;
        for record in mcap::read::LinearReader::new_with_options(
            &bytes,
            mcap::read::Options::IgnoreEndMagic.into(),
        )
        .unwrap_or_else(|e| panic!("{e}"))
        .map_while(Result::ok)
        {
            match record {
                mcap::records::Record::Chunk { .. } => chunks += 1,
                mcap::records::Record::Channel(c) if c.topic == topics::TICK => {
                    tick_channel = Some(c.id)
                }
                mcap::records::Record::Message { header, .. }
                    if Some(header.channel_id) == tick_channel =>
                {
                    ticks += 1
                }
                _ => {}
            }
        }
        assert_eq!((chunks, ticks), (0, 60));
    }
}
