//! Training: programs an instructor defines (baseline, training blocks,
//! post-test, retention) and the simulated learners that go through them.
//!
//! - `program`: the program document, its schema and rules
//!
//! Depends on `session` (a step's runs are sessions) and below; no I/O.

pub mod program;
