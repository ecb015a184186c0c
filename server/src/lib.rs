//! drivecoach — a haptic driving trainer.
//!
//! Layers; each depends only on those above it in this list:
//!
//! 0. `wire` — JSON values read as the published schemas say (no domain)
//! 1. `sim` — pure physics, courses, collisions, seeds
//! 2. `expert` — the paper's features, synthetic drivers, the CNN (tract)
//! 3. `guidance` — the PD law, authority, the torque envelope
//! 4. `session` — spec → session, the live machine, the batch executor
//! 5. `recording` — MCAP recorder, reader, repair, writer thread, store
//! 6. `dataset`, `report`, `training` — training data, the evaluation,
//!    training programs and simulated learners, as batches
//! 7. `api` — the axum shell; `cli` — the `drivecoach` subcommands
//!
//! `runtime` (blocking on the server's runtime from synchronous code) is
//! used by any layer that drives an async client.
//!
//! The binary in `main.rs` only wires them.

pub mod api;
pub mod cli;
pub mod dataset;
pub mod expert;
pub mod guidance;
pub mod recording;
pub mod report;
pub mod runtime;
pub mod session;
pub mod sim;
pub mod training;
pub mod wire;
