//! One session: a spec built into plant + features + expert + guidance +
//! pilot, stepped tick by tick; the live lifecycle as a sans-io machine;
//! the one executor of batches of trials; metrics and the messages a
//! session produces.
//!
//! - `choice`: the names (mode, guidance, expert, driver)
//! - `spec`: [`spec::SessionSpec`] → [`live::Session`], [`spec::TrialPlan`]
//! - `live`: [`live::Session::step`], pure
//! - `machine`: the live lifecycle — commands and ticks in, outputs out
//! - `batch`: the executor of every batch of trials
//! - `verdict`: pass/fail with reasons, assistance, the score
//! - `drivable`: can the synthetic experts drive a course cleanly
//! - `run`, `metrics`, `messages`, `watchdog`
//!
//! Nothing here does I/O: recording, transport and scheduling are the
//! callers' (`recording`, `api`, `cli`). Depends only on `sim`, `expert`
//! and `guidance`.

pub mod batch;
pub mod choice;
pub mod drivable;
pub mod live;
pub mod machine;
pub mod messages;
pub mod metrics;
pub mod run;
pub mod spec;
pub mod verdict;
pub mod watchdog;
