//! Recordings: the MCAP recorder (one file per session, JSON messages with
//! JSON Schema), the reader, the repair of files a crash left unfinished,
//! the writer thread of a live session, and the store of recordings on
//! disk.
//!
//! Depends on `session` (the messages it records) and below; knows nothing
//! of HTTP.

pub mod reader;
pub mod recorder;
pub mod repair;
pub mod store;
pub mod writer;
