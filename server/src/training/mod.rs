//! Training: programs an instructor defines (baseline, training blocks,
//! post-test, retention) and the simulated learners that go through them.
//!
//! - `curves`: a trainee's learning curves per course, guidance, speed band
//! - `program`: the program document, its schema and rules
//! - `progress`: a trainee's next step, test comparisons, a group's
//! - `stats`: means with 95 % confidence intervals
//!
//! Depends on `session` (a step's runs are sessions) and below; no I/O.

pub mod curves;
pub mod program;
pub mod progress;
pub mod stats;
