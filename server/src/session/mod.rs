//! One run: plant + features + expert (+ guidance) + driver input, stepped
//! tick by tick; its messages and the MCAP recorder.
//!
//! `step` is pure; recording and transport are done by the caller.

pub mod batch;
pub mod live;
pub mod messages;
pub mod metrics;
pub mod plan;
pub mod reader;
pub mod recorder;
pub mod repair;
pub mod run;
pub mod trial;
pub mod watchdog;
