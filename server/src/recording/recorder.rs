//! The MCAP recorder: JSON messages with JSON Schema, zstd-compressed chunks,
//! a chunk flushed about once a second (every [`FLUSH_EVERY_TICKS`] ticks) so
//! that a killed process loses at most that much.
//!
//! A live session, which can last half an hour, records into a working file
//! without chunks ([`Recorder::live`]), flushed as often: an MCAP writer keeps
//! an index entry per chunk for the summary section, so a chunked file's
//! writer grows by a few hundred bytes a second. [`Recorder::copy`] then
//! writes the working file's messages, in order and unchanged, into the
//! chunked recording when the session ends; the result is the file a
//! chunked recorder would have written directly.
//!
//! Log times come from the simulation's substep counter, never the wall
//! clock, so the same run gives a byte-identical file. This type does the
//! encoding only; the server puts it on its own writer thread.

use std::collections::BTreeMap;
use std::io::{Seek, Write};

use schemars::JsonSchema;
use serde::Serialize;

use crate::session::batch::TickSink;
use crate::session::messages::{Event, MetaRecord, SummaryRecord, TickRecord, topics};
use crate::sim::time::{SimTime, TICK_HZ};

/// Ticks between chunk flushes: one second of driving.
pub const FLUSH_EVERY_TICKS: u64 = TICK_HZ as u64;

/// Library string written into the MCAP header (fixed: part of determinism).
const LIBRARY: &str = concat!("drivecoach ", env!("CARGO_PKG_VERSION"));

/// Why recording failed.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// The MCAP writer failed (I/O underneath).
    #[error("mcap: {0}")]
    Mcap(#[from] mcap::McapError),
    /// A message could not be encoded.
    #[error("encoding {topic}: {source}")]
    Encode {
        /// Topic of the message.
        topic: &'static str,
        /// The serde error.
        source: serde_json::Error,
    },
}

#[derive(Debug, Clone, Copy)]
struct Channels {
    meta: u16,
    tick: u16,
    event: u16,
    summary: u16,
}

/// Writes one run to MCAP.
pub struct Recorder<W: Write + Seek> {
    writer: mcap::Writer<W>,
    channels: Channels,
    sequence: u32,
    ticks_since_flush: u64,
    buffer: Vec<u8>,
}

/// Schema name of the summary channel.
pub const SUMMARY_SCHEMA_NAME: &str = "drivecoach.Summary";

/// The MCAP writer options of every recording (also used by the repair).
pub fn recording_options() -> mcap::WriteOptions {
    mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        // Level 1 and no helper threads: a live server writes hundreds of
        // recordings at once, each a chunk of about 40 KB a second. The
        // library's defaults (level 3, one compression thread per core per
        // recording) made zstd the largest cost of a live session and
        // spawned threads per recording; level 1 compresses these JSON
        // chunks nearly as well.
        .compression_level(1)
        .compression_threads(0)
        .library(LIBRARY)
        .profile("")
        // Chunks are cut by our once-a-second flush; this is only a ceiling.
        .chunk_size(Some(4 * 1024 * 1024))
}

/// The MCAP writer options of a live session's working file: no chunks (the
/// writer then keeps nothing per message or chunk) and so no compression.
pub fn working_options() -> mcap::WriteOptions {
    recording_options().use_chunks(false).compression(None)
}

/// The JSON Schema of `T` as channel schema bytes.
pub fn schema_bytes<T: JsonSchema>() -> Result<Vec<u8>, RecordError> {
    serde_json::to_vec(&schemars::schema_for!(T)).map_err(|source| RecordError::Encode {
        topic: "schema",
        source,
    })
}

impl<W: Write + Seek> Recorder<W> {
    /// Start a recording on `w` (channels and schemas are written up front).
    pub fn new(w: W) -> Result<Self, RecordError> {
        Self::with_options(w, recording_options())
    }

    /// Start a live session's working file on `w` (see the module docs).
    pub fn live(w: W) -> Result<Self, RecordError> {
        Self::with_options(w, working_options())
    }

    fn with_options(w: W, options: mcap::WriteOptions) -> Result<Self, RecordError> {
        let mut writer = options.create(w)?;
        let none = BTreeMap::new();
        let mut add = |name: &str, topic: &str, schema: Vec<u8>| -> Result<u16, RecordError> {
            let id = writer.add_schema(name, "jsonschema", &schema)?;
            Ok(writer.add_channel(id, topic, "json", &none)?)
        };
        let channels = Channels {
            meta: add(
                "drivecoach.Meta",
                topics::META,
                schema_bytes::<MetaRecord>()?,
            )?,
            tick: add(
                "drivecoach.Tick",
                topics::TICK,
                schema_bytes::<TickRecord>()?,
            )?,
            event: add("drivecoach.Event", topics::EVENT, schema_bytes::<Event>()?)?,
            summary: add(
                SUMMARY_SCHEMA_NAME,
                topics::SUMMARY,
                schema_bytes::<SummaryRecord>()?,
            )?,
        };
        Ok(Self {
            writer,
            channels,
            sequence: 0,
            ticks_since_flush: 0,
            buffer: Vec::with_capacity(4096),
        })
    }

    fn put<T: Serialize>(
        &mut self,
        channel: u16,
        topic: &'static str,
        time: SimTime,
        msg: &T,
    ) -> Result<(), RecordError> {
        self.buffer.clear();
        serde_json::to_writer(&mut self.buffer, msg)
            .map_err(|source| RecordError::Encode { topic, source })?;
        self.sequence = self.sequence.wrapping_add(1);
        let header = mcap::records::MessageHeader {
            channel_id: channel,
            sequence: self.sequence,
            log_time: time.nanos(),
            publish_time: time.nanos(),
        };
        self.writer.write_to_known_channel(&header, &self.buffer)?;
        Ok(())
    }

    /// The run's parameters; write first.
    pub fn meta(&mut self, time: SimTime, meta: &MetaRecord) -> Result<(), RecordError> {
        self.put(self.channels.meta, topics::META, time, meta)?;
        self.writer.flush()?;
        Ok(())
    }

    /// One tick; its events also go to the event channel.
    pub fn tick(&mut self, time: SimTime, tick: &TickRecord) -> Result<(), RecordError> {
        self.buffer.clear();
        serde_json::to_writer(&mut self.buffer, tick).map_err(|source| RecordError::Encode {
            topic: topics::TICK,
            source,
        })?;
        let json = std::mem::take(&mut self.buffer);
        let done = self.tick_encoded(time, tick, &json);
        self.buffer = json;
        done
    }

    /// One tick whose JSON the caller has already made (`json` is
    /// `tick` serialised; a live session encodes each tick once, for the
    /// socket and the recording alike).
    pub fn tick_encoded(
        &mut self,
        time: SimTime,
        tick: &TickRecord,
        json: &[u8],
    ) -> Result<(), RecordError> {
        self.sequence = self.sequence.wrapping_add(1);
        let header = mcap::records::MessageHeader {
            channel_id: self.channels.tick,
            sequence: self.sequence,
            log_time: time.nanos(),
            publish_time: time.nanos(),
        };
        self.writer.write_to_known_channel(&header, json)?;
        for event in &tick.events {
            self.put(self.channels.event, topics::EVENT, time, event)?;
        }
        self.tick_written()
    }

    /// Count a tick; flush the chunk every [`FLUSH_EVERY_TICKS`].
    fn tick_written(&mut self) -> Result<(), RecordError> {
        self.ticks_since_flush += 1;
        if self.ticks_since_flush >= FLUSH_EVERY_TICKS {
            self.flush()?;
        }
        Ok(())
    }

    /// A message read from another recording of ours, written unchanged on
    /// its topic's channel with the flushes the original had (after the
    /// meta record, every [`FLUSH_EVERY_TICKS`] ticks), so that copying a
    /// whole recording in order reproduces it. Topics that are not ours
    /// are skipped.
    pub fn copy(&mut self, topic: &str, log_time: u64, data: &[u8]) -> Result<(), RecordError> {
        let channel = match topic {
            topics::META => self.channels.meta,
            topics::TICK => self.channels.tick,
            topics::EVENT => self.channels.event,
            topics::SUMMARY => self.channels.summary,
            _ => return Ok(()),
        };
        self.sequence = self.sequence.wrapping_add(1);
        let header = mcap::records::MessageHeader {
            channel_id: channel,
            sequence: self.sequence,
            log_time,
            publish_time: log_time,
        };
        self.writer.write_to_known_channel(&header, data)?;
        match topic {
            topics::META => Ok(self.writer.flush()?),
            topics::TICK => self.tick_written(),
            _ => Ok(()),
        }
    }

    /// An event outside a tick (e.g. a control command between ticks).
    pub fn event(&mut self, time: SimTime, event: &Event) -> Result<(), RecordError> {
        self.put(self.channels.event, topics::EVENT, time, event)
    }

    /// End the current chunk and push it to the file (what is written is
    /// then readable by another handle).
    pub fn flush(&mut self) -> Result<(), RecordError> {
        self.writer.flush()?;
        self.ticks_since_flush = 0;
        Ok(())
    }

    /// The summary, then the MCAP summary section and footer.
    pub fn finish(mut self, time: SimTime, summary: &SummaryRecord) -> Result<W, RecordError> {
        self.put(self.channels.summary, topics::SUMMARY, time, summary)?;
        self.writer.finish()?;
        Ok(self.writer.into_inner())
    }
}

/// A batch trial's ticks go straight into its recording, at the tick's time.
impl<W: Write + Seek + Send> TickSink for Recorder<W> {
    type Error = RecordError;
    fn tick(&mut self, tick: &TickRecord) -> Result<(), RecordError> {
        Recorder::tick(self, SimTime::from_ticks(tick.tick), tick)
    }
}
