//! drivecoach — a haptic driving trainer.
//!
//! Layers (dependencies point inwards): `sim` (pure physics and courses) ←
//! `expert` (features, expert drivers, CNN) ← `guidance` (PD law, safety
//! envelope) ← `session` (one run: sim + expert + guidance, recording) ←
//! `dataset` / `api` (I/O adapters). The binary in `main.rs` only wires them.

pub mod api;
pub mod cli;
pub mod dataset;
pub mod expert;
pub mod guidance;
pub mod session;
pub mod sim;
