//! Repairing a recording cut off by a crash: every complete message of the
//! damaged file (the recorder flushes a chunk once a second) is copied
//! verbatim into a new, valid MCAP file, followed by a summary computed
//! from the surviving ticks (marked `repaired`). Reads and writes the two
//! files it is given; choosing names and indexing is the caller's job.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use super::recorder::{SUMMARY_SCHEMA_NAME, recording_options, schema_bytes};
use crate::session::batch::with_metrics;
use crate::session::messages::{Event, MetaRecord, SummaryRecord, TickRecord, topics};
use crate::session::metrics::trial_metrics;
use crate::session::run::footprint_at;
use crate::session::verdict::Judge;
use crate::sim::collision::off_road;
use crate::sim::course::Course;
use crate::sim::plant::PlantParams;
use crate::sim::time::SimTime;

/// Why a recording could not be repaired.
#[derive(Debug, thiserror::Error)]
pub enum RepairError {
    /// File system trouble.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The error.
        source: std::io::Error,
    },
    /// Not even the start of an MCAP file (nothing to keep).
    #[error("{path}: not an MCAP recording: {source}")]
    NotMcap {
        /// The file.
        path: PathBuf,
        /// The reader's error.
        source: mcap::McapError,
    },
    /// Not a single complete message in it.
    #[error("{path}: no complete message to keep")]
    Empty {
        /// The file.
        path: PathBuf,
    },
    /// Writing the repaired file failed.
    #[error("writing {path}: {source}")]
    Write {
        /// The file.
        path: PathBuf,
        /// The writer's error.
        source: mcap::McapError,
    },
}

/// What a repair kept.
#[derive(Debug, Clone)]
pub struct Repaired {
    /// Messages copied.
    pub messages: usize,
    /// The run's parameters, if the meta record survived.
    pub meta: Option<MetaRecord>,
    /// The summary written at the end (computed from the surviving ticks).
    pub summary: SummaryRecord,
}

struct Kept {
    channel: Arc<mcap::Channel<'static>>,
    sequence: u32,
    log_time: u64,
    publish_time: u64,
    data: Vec<u8>,
}

/// Copy every readable message of `damaged` into a new recording at `out`
/// and append a summary.
pub fn repair(damaged: &Path, out: &Path) -> Result<Repaired, RepairError> {
    let bytes = std::fs::read(damaged).map_err(|source| RepairError::Io {
        path: damaged.to_owned(),
        source,
    })?;
    let not_mcap = |source| RepairError::NotMcap {
        path: damaged.to_owned(),
        source,
    };
    let stream =
        mcap::MessageStream::new_with_options(&bytes, mcap::read::Options::IgnoreEndMagic.into())
            .map_err(not_mcap)?;
    // Channels are re-created with owned data so the kept messages outlive `bytes`.
    let mut channels: BTreeMap<u16, Arc<mcap::Channel<'static>>> = BTreeMap::new();
    let mut kept = Vec::new();
    // The stream ends with an error where the file was cut: keep what came before.
    let mut first_error = None;
    let messages = stream.map_while(|m| match m {
        Ok(m) => Some(m),
        Err(e) => {
            first_error = Some(e);
            None
        }
    });
    for message in messages {
        let channel = channels
            .entry(message.channel.id)
            .or_insert_with(|| Arc::new(owned_channel(&message.channel)))
            .clone();
        kept.push(Kept {
            channel,
            sequence: message.sequence,
            log_time: message.log_time,
            publish_time: message.publish_time,
            data: message.data.into_owned(),
        });
    }
    if kept.is_empty() {
        return Err(match first_error {
            Some(source) => not_mcap(source),
            None => RepairError::Empty {
                path: damaged.to_owned(),
            },
        });
    }
    let decode = |topic: &'static str| kept.iter().filter(move |k| k.channel.topic == topic);
    let meta: Option<MetaRecord> =
        decode(topics::META).find_map(|k| serde_json::from_slice(&k.data).ok());
    let ticks: Vec<TickRecord> = decode(topics::TICK)
        .filter_map(|k| serde_json::from_slice(&k.data).ok())
        .collect();
    let summary = summary_of(&ticks, meta.as_ref());

    let write_err = |source| RepairError::Write {
        path: out.to_owned(),
        source,
    };
    let file = File::create(out).map_err(|source| RepairError::Io {
        path: out.to_owned(),
        source,
    })?;
    let mut writer = recording_options()
        .create(BufWriter::new(file))
        .map_err(write_err)?;
    for k in &kept {
        writer
            .write(&mcap::Message {
                channel: Arc::clone(&k.channel),
                sequence: k.sequence,
                log_time: k.log_time,
                publish_time: k.publish_time,
                data: k.data.as_slice().into(),
            })
            .map_err(write_err)?;
    }
    if !kept.iter().any(|k| k.channel.topic == topics::SUMMARY) {
        let schema_id = channels
            .values()
            .filter_map(|c| c.schema.as_ref().map(|s| s.id))
            .max()
            .unwrap_or(0)
            + 1;
        let channel_id = channels.keys().max().copied().unwrap_or(0) + 1;
        let schema = schema_bytes::<SummaryRecord>().unwrap_or_default();
        let channel = Arc::new(mcap::Channel {
            id: channel_id,
            topic: topics::SUMMARY.to_owned(),
            schema: Some(Arc::new(mcap::Schema {
                id: schema_id,
                name: SUMMARY_SCHEMA_NAME.to_owned(),
                encoding: "jsonschema".to_owned(),
                data: schema.into(),
            })),
            message_encoding: "json".to_owned(),
            metadata: BTreeMap::new(),
        });
        let last = kept.iter().map(|k| k.log_time).max().unwrap_or(0);
        let time = last.max(SimTime::from_ticks(summary.ticks).nanos());
        let data = serde_json::to_vec(&summary).unwrap_or_default();
        writer
            .write(&mcap::Message {
                channel,
                sequence: kept.len() as u32 + 1,
                log_time: time,
                publish_time: time,
                data: data.into(),
            })
            .map_err(write_err)?;
    }
    writer.finish().map_err(write_err)?;
    let mut inner = writer.into_inner();
    let io_err = |source| RepairError::Io {
        path: out.to_owned(),
        source,
    };
    inner.flush().map_err(io_err)?;
    inner.get_ref().sync_all().map_err(io_err)?;
    Ok(Repaired {
        messages: kept.len(),
        meta,
        summary,
    })
}

fn owned_channel(c: &mcap::Channel<'_>) -> mcap::Channel<'static> {
    mcap::Channel {
        id: c.id,
        topic: c.topic.clone(),
        schema: c.schema.as_ref().map(|s| {
            Arc::new(mcap::Schema {
                id: s.id,
                name: s.name.clone(),
                encoding: s.encoding.clone(),
                data: s.data.to_vec().into(),
            })
        }),
        message_encoding: c.message_encoding.clone(),
        metadata: c.metadata.clone(),
    }
}

/// The summary of the ticks since the last restart (tick 0), as far as it
/// can be recomputed from the recording; `metrics.repaired = 1`.
pub fn summary_of(all: &[TickRecord], meta: Option<&MetaRecord>) -> SummaryRecord {
    let start = all.iter().rposition(|t| t.tick == 0).unwrap_or(0);
    let ticks = all.get(start..).unwrap_or_default();
    let events = || ticks.iter().flat_map(|t| &t.events);
    let completed = events().any(|e| matches!(e, Event::Finished));
    let off_road_ticks = meta.map_or(0, |m| {
        ticks
            .iter()
            .filter(|t| {
                let fp = footprint_at(&m.plant, t.car.x_m, t.car.y_m, t.car.heading_rad);
                off_road(&m.course.road, &fp)
            })
            .count() as u64
    });
    // Counts and peaks that the trial metrics already hold in the
    // summary's units come from them; speeds and the wheel angle are kept
    // in SI here (the metrics hold km/h and degrees).
    // Without the recording's course the metrics are scored on the default
    // slalom and the verdict left out (below); loaded only then.
    let fallback;
    let judge = match meta {
        Some(m) => Judge {
            course: &m.course,
            plant: &m.plant,
        },
        None => {
            fallback = (
                Course::default_slalom()
                    .unwrap_or_else(|e| unreachable!("the embedded slalom loads: {e}")),
                PlantParams::default(),
            );
            Judge {
                course: &fallback.0,
                plant: &fallback.1,
            }
        }
    };
    let scored = trial_metrics(ticks, &judge);
    let speeds = ticks.iter().map(|t| t.car.speed_mps);
    let summary = SummaryRecord {
        completed,
        ticks: ticks.len() as u64,
        duration_s: SimTime::from_ticks(ticks.len() as u64).seconds(),
        cones_hit: scored.cones_hit,
        sets_entered: scored.sets_entered,
        off_road_ticks,
        speed_min_mps: if ticks.is_empty() {
            0.0
        } else {
            speeds.clone().fold(f64::INFINITY, f64::min)
        },
        speed_max_mps: speeds.fold(0.0, f64::max),
        peak_wheel_angle_rad: ticks
            .iter()
            .fold(0.0, |m, t| f64::max(m, t.wheel.angle_rad.abs())),
        peak_lateral_accel_mps2: scored.peak_lateral_accel_mps2,
        metrics: BTreeMap::from([("repaired".to_owned(), 1.0)]),
        verdict: None,
        assistance: None,
        score: None,
    };
    let mut summary = with_metrics(summary, &scored);
    // Without the recording's course the verdict would judge the wrong
    // road: leave it out, keep what the ticks alone tell.
    if meta.is_none() {
        (summary.completed, summary.verdict, summary.score) = (completed, None, None);
    }
    summary
}

#[cfg(test)]
mod tests {
    use std::io::{Cursor, Seek, SeekFrom};
    use std::sync::{Arc, Mutex};

    use super::*;
    use crate::recording::reader::read_ticks;
    use crate::recording::recorder::{FLUSH_EVERY_TICKS, Recorder};
    use crate::session::spec::{ExpertChoice, Mode, SessionSpec, SpeedSpec, TrialPlan};
    use crate::sim::course::Course;

    /// A file whose bytes can be copied while the recorder still holds it:
    /// what a killed process leaves on disk.
    #[derive(Clone, Default)]
    struct Shared(Arc<Mutex<Cursor<Vec<u8>>>>);

    impl Write for Shared {
        fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
            self.0
                .lock()
                .map_err(|_| std::io::ErrorKind::Other)?
                .write(buf)
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }

    impl Seek for Shared {
        fn seek(&mut self, pos: SeekFrom) -> std::io::Result<u64> {
            self.0
                .lock()
                .map_err(|_| std::io::ErrorKind::Other)?
                .seek(pos)
        }
    }

    /// The bytes on disk after `ticks` ticks of a d1 autopilot run.
    fn crashed_after(ticks: u64) -> Vec<u8> {
        let course = Course::default_slalom().unwrap_or_else(|e| panic!("{e}"));
        let plan = TrialPlan {
            spec: SessionSpec {
                speed: SpeedSpec::Constant { kmh: 40.0 },
                ..SessionSpec::new(Mode::Autopilot, course, ExpertChoice::D1, 0)
            },
            seed: 4,
        };
        let mut session = plan.trial(0).build(None).unwrap_or_else(|e| panic!("{e}"));
        let file = Shared::default();
        let mut rec = Recorder::new(file.clone()).unwrap_or_else(|e| panic!("{e}"));
        rec.meta(SimTime::default(), &session.meta())
            .unwrap_or_else(|e| panic!("{e}"));
        for _ in 0..ticks {
            let t = session.step();
            rec.tick(SimTime::from_ticks(t.tick), &t)
                .unwrap_or_else(|e| panic!("{e}"));
        }
        let bytes = file
            .0
            .lock()
            .map(|c| c.get_ref().clone())
            .unwrap_or_default();
        std::mem::forget(rec); // a killed process runs no destructor
        bytes
    }

    fn repaired_ticks(bytes: &[u8]) -> Result<(Vec<u64>, Repaired), RepairError> {
        let dir = tempfile::tempdir().map_err(|source| RepairError::Io {
            path: PathBuf::new(),
            source,
        })?;
        let (damaged, out) = (dir.path().join("a.mcap.partial"), dir.path().join("a.mcap"));
        std::fs::write(&damaged, bytes).map_err(|source| RepairError::Io {
            path: damaged.clone(),
            source,
        })?;
        let r = repair(&damaged, &out)?;
        let ticks: Vec<TickRecord> =
            read_ticks(&out).unwrap_or_else(|e| panic!("repaired file unreadable: {e}"));
        let summary: Vec<SummaryRecord> =
            crate::recording::reader::read_topic(&out, topics::SUMMARY)
                .unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(summary.len(), 1);
        assert_eq!(summary[0], r.summary);
        Ok((ticks.iter().map(|t| t.tick).collect(), r))
    }

    #[test]
    fn every_flushed_tick_survives_a_kill() -> Result<(), RepairError> {
        let flush = FLUSH_EVERY_TICKS;
        let bytes = crashed_after(3 * flush + 10);
        let (ticks, r) = repaired_ticks(&bytes)?;
        // Three flushed chunks; the ten ticks of the open chunk were in memory.
        assert_eq!(ticks, (0..3 * flush).collect::<Vec<_>>());
        assert!(r.meta.is_some());
        assert_eq!(r.summary.ticks, 3 * flush);
        assert_eq!(r.summary.metrics.get("repaired"), Some(&1.0));
        assert!(!r.summary.completed);
        Ok(())
    }

    #[test]
    fn a_chunk_cut_in_the_middle_is_dropped_whole() -> Result<(), RepairError> {
        let flush = FLUSH_EVERY_TICKS;
        let full = crashed_after(3 * flush);
        let two = crashed_after(2 * flush).len();
        // Cut halfway through the third chunk.
        let cut = &full[..(two + (full.len() - two) / 2)];
        let (ticks, _) = repaired_ticks(cut)?;
        assert_eq!(ticks, (0..2 * flush).collect::<Vec<_>>());
        Ok(())
    }

    #[test]
    fn not_an_mcap_file_is_an_error() {
        assert!(matches!(
            repaired_ticks(b"hello"),
            Err(RepairError::NotMcap { .. })
        ));
    }
}
