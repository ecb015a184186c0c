//! Reading recordings back: the messages of one MCAP file by topic, decoded
//! into our message types. Used by evaluation and review; the recorder's
//! counterpart.

use std::path::{Path, PathBuf};

use serde::de::DeserializeOwned;

use crate::session::messages::{TickRecord, normalise_ticks, topics};

/// Why a recording could not be read.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    /// File system trouble.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The error.
        source: std::io::Error,
    },
    /// Not a readable MCAP file.
    #[error("{path}: not a readable MCAP recording: {source}")]
    Mcap {
        /// The file.
        path: PathBuf,
        /// The error.
        source: mcap::McapError,
    },
    /// A message did not decode.
    #[error("{path}: message {index} on {topic} does not decode: {source}")]
    Decode {
        /// The file.
        path: PathBuf,
        /// Topic.
        topic: String,
        /// Index among that topic's messages.
        index: usize,
        /// The serde error.
        source: serde_json::Error,
    },
}

/// Every message on `topic` of the recording at `path`, decoded as `T` (a
/// type may name just the fields it needs).
pub fn read_topic<T: DeserializeOwned>(path: &Path, topic: &str) -> Result<Vec<T>, ReadError> {
    let bytes = std::fs::read(path).map_err(|source| ReadError::Io {
        path: path.to_owned(),
        source,
    })?;
    let mcap_err = |source| ReadError::Mcap {
        path: path.to_owned(),
        source,
    };
    let mut out = Vec::new();
    for message in mcap::MessageStream::new(&bytes).map_err(mcap_err)? {
        let message = message.map_err(mcap_err)?;
        if message.channel.topic != topic {
            continue;
        }
        let value = serde_json::from_slice(&message.data).map_err(|source| ReadError::Decode {
            path: path.to_owned(),
            topic: topic.to_owned(),
            index: out.len(),
            source,
        })?;
        out.push(value);
    }
    Ok(out)
}

/// The tick messages of a recording.
pub fn read_ticks<T: DeserializeOwned>(path: &Path) -> Result<Vec<T>, ReadError> {
    read_topic(path, topics::TICK)
}

/// The tick records of a recording, of any record version, brought to the
/// current one ([`normalise_ticks`]).
pub fn read_tick_records(path: &Path) -> Result<Vec<TickRecord>, ReadError> {
    let mut ticks: Vec<TickRecord> = read_topic(path, topics::TICK)?;
    normalise_ticks(&mut ticks);
    Ok(ticks)
}
