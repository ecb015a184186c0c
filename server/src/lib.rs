//! drivecoach — a haptic driving trainer.
//!
//! Layers (dependencies point inwards): `sim` (pure physics and courses) ←
//! `expert` (features, expert drivers, CNN) ← `guidance` (PD law, safety
//! envelope) ← `session` (one run: sim + expert + guidance, recording) ←
//! `dataset` / `api` (I/O adapters) ← `report` (the evaluation: figures
//! and tables from batches of trials; nothing depends on it). The binary in `main.rs` only wires them.

pub mod api;
pub mod cli;
pub mod dataset;
pub mod expert;
pub mod guidance;
pub mod report;
pub mod session;
pub mod sim;
