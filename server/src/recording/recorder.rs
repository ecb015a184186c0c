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
//! Log times are the meta record's `wall_clock_start_ns` (the run's start,
//! given by whoever starts the run; 0 when absent) plus the simulation's
//! substep counter, never a clock read here, so the same run started at
//! the same time gives a byte-identical file. Beside our channels every
//! recording carries Foxglove's scene, the car's transform every tick and
//! the path driven (see `foxglove`). This type does the encoding only; the
//! server puts it on its own writer thread.

use std::collections::BTreeMap;
use std::io::{Seek, Write};

use schemars::JsonSchema;
use serde::Serialize;

use super::foxglove;
use crate::session::batch::TickSink;
use crate::session::messages::{Event, Geometry, MetaRecord, SummaryRecord, TickRecord, topics};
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
    scene: u16,
    tf: u16,
    path: u16,
}

/// Writes one run to MCAP.
pub struct Recorder<W: Write + Seek> {
    writer: mcap::Writer<W>,
    channels: Channels,
    sequence: u32,
    ticks_since_flush: u64,
    buffer: Vec<u8>,
    /// Log time of simulated time zero, ns since the epoch.
    base_ns: u64,
    /// The path so far, every [`foxglove::PATH_EVERY_TICKS`] ticks.
    path: Vec<foxglove::Pose>,
    /// A copied tick closed a second: flush before the next tick (after
    /// the messages that belong to this one), as the recorder did.
    flush_due: bool,
}

/// The part of a tick the path needs (read from a tick's JSON).
#[derive(serde::Deserialize)]
struct TickPose {
    tick: u64,
    car: CarPose,
}

#[derive(serde::Deserialize)]
struct CarPose {
    x_m: f64,
    y_m: f64,
    heading_rad: f64,
}

/// The part of a meta record the log times need.
#[derive(serde::Deserialize)]
struct MetaClock {
    #[serde(default)]
    wall_clock_start_ns: Option<u64>,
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
            scene: add(
                "foxglove.SceneUpdate",
                foxglove::topics::SCENE,
                schema_bytes::<foxglove::SceneUpdate>()?,
            )?,
            tf: add(
                "foxglove.FrameTransform",
                foxglove::topics::TF,
                schema_bytes::<foxglove::FrameTransform>()?,
            )?,
            path: add(
                "foxglove.PosesInFrame",
                foxglove::topics::PATH,
                schema_bytes::<foxglove::PosesInFrame>()?,
            )?,
        };
        Ok(Self {
            writer,
            channels,
            sequence: 0,
            ticks_since_flush: 0,
            buffer: Vec::with_capacity(4096),
            base_ns: 0,
            path: Vec::new(),
            flush_due: false,
        })
    }

    /// The log time of simulated time `time`, ns.
    pub fn log_time(&self, time: SimTime) -> u64 {
        self.base_ns.saturating_add(time.nanos())
    }

    /// The car's transform for a tick and, every few ticks, a pose of the
    /// path.
    fn car_pose(
        &mut self,
        tick: u64,
        car: (f64, f64, f64),
        log_time: u64,
    ) -> Result<(), RecordError> {
        if tick % foxglove::PATH_EVERY_TICKS == 0 {
            self.path.push(foxglove::Pose::at(car.0, car.1, 0.0, car.2));
        }
        let tf = foxglove::car_transform(car.0, car.1, car.2, log_time);
        self.put_at(self.channels.tf, foxglove::topics::TF, log_time, &tf)
    }

    fn put<T: Serialize>(
        &mut self,
        channel: u16,
        topic: &'static str,
        time: SimTime,
        msg: &T,
    ) -> Result<(), RecordError> {
        self.put_at(channel, topic, self.log_time(time), msg)
    }

    fn put_at<T: Serialize>(
        &mut self,
        channel: u16,
        topic: &'static str,
        log_time: u64,
        msg: &T,
    ) -> Result<(), RecordError> {
        self.buffer.clear();
        serde_json::to_writer(&mut self.buffer, msg)
            .map_err(|source| RecordError::Encode { topic, source })?;
        self.sequence = self.sequence.wrapping_add(1);
        let header = mcap::records::MessageHeader {
            channel_id: channel,
            sequence: self.sequence,
            log_time,
            publish_time: log_time,
        };
        self.writer.write_to_known_channel(&header, &self.buffer)?;
        Ok(())
    }

    /// The run's parameters, then the Foxglove scene; write first. Log
    /// times count from the meta's `wall_clock_start_ns` from here on.
    pub fn meta(&mut self, time: SimTime, meta: &MetaRecord) -> Result<(), RecordError> {
        self.base_ns = meta.wall_clock_start_ns.unwrap_or(0);
        self.put(self.channels.meta, topics::META, time, meta)?;
        let scene = foxglove::scene(
            &Geometry::of(&meta.course, &meta.plant),
            self.log_time(time),
        );
        self.put(self.channels.scene, foxglove::topics::SCENE, time, &scene)?;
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
        let log_time = self.log_time(time);
        let header = mcap::records::MessageHeader {
            channel_id: self.channels.tick,
            sequence: self.sequence,
            log_time,
            publish_time: log_time,
        };
        self.writer.write_to_known_channel(&header, json)?;
        let car = (tick.car.x_m, tick.car.y_m, tick.car.heading_rad);
        self.car_pose(tick.tick, car, log_time)?;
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
    /// scene, every [`FLUSH_EVERY_TICKS`] ticks), so that copying a whole
    /// working file in order gives the recording a recorder would have
    /// written. The path is made again from the ticks (a copied one is
    /// skipped); topics that are not ours are skipped.
    pub fn copy(&mut self, topic: &str, log_time: u64, data: &[u8]) -> Result<(), RecordError> {
        let channel = match topic {
            topics::META => {
                if let Ok(m) = serde_json::from_slice::<MetaClock>(data) {
                    self.base_ns = m.wall_clock_start_ns.unwrap_or(0);
                }
                self.channels.meta
            }
            topics::TICK => {
                if std::mem::take(&mut self.flush_due) {
                    self.flush()?;
                }
                if let Ok(t) = serde_json::from_slice::<TickPose>(data)
                    && t.tick % foxglove::PATH_EVERY_TICKS == 0
                {
                    let c = t.car;
                    self.path
                        .push(foxglove::Pose::at(c.x_m, c.y_m, 0.0, c.heading_rad));
                }
                self.channels.tick
            }
            topics::EVENT => self.channels.event,
            topics::SUMMARY => self.channels.summary,
            foxglove::topics::SCENE => self.channels.scene,
            foxglove::topics::TF => self.channels.tf,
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
            foxglove::topics::SCENE => Ok(self.writer.flush()?),
            topics::TICK => {
                self.ticks_since_flush += 1;
                self.flush_due = self.ticks_since_flush >= FLUSH_EVERY_TICKS;
                Ok(())
            }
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

    /// The path driven, the summary, then the MCAP summary section and
    /// footer.
    pub fn finish(mut self, time: SimTime, summary: &SummaryRecord) -> Result<W, RecordError> {
        if std::mem::take(&mut self.flush_due) {
            self.flush()?;
        }
        if !self.path.is_empty() {
            let path = foxglove::PosesInFrame {
                timestamp: foxglove::Time::from_nanos(self.log_time(time)),
                frame_id: foxglove::COURSE_FRAME.to_owned(),
                poses: std::mem::take(&mut self.path),
            };
            self.put(self.channels.path, foxglove::topics::PATH, time, &path)?;
        }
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
