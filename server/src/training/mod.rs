//! Training: programs an instructor defines (baseline, training blocks,
//! post-test, retention) and the simulated learners that go through them.
//!
//! - `program`: the program document, its schema and rules
//! - `progress`: a trainee's next step, test comparisons, a group's
//! - `curves`: a trainee's learning curves per course, guidance, speed band
//! - `learner`: the simulated learner's learning model (skill, reliance)
//! - `study`: learners in groups through a program, as one batch
//! - `estimate`: means over trainees or learners with 95 % confidence intervals
//!
//! Depends on `session` (a step's runs are sessions) and below; no I/O.

pub mod curves;
pub mod estimate;
pub mod learner;
pub mod program;
pub mod progress;
pub mod study;
