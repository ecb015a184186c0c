//! The integer time base shared by everything that steps the simulation.
//!
//! The control tick runs at 30 Hz (the paper's sampling rate, which two of
//! the features are rates at); physics and the guidance servo run 32 substeps
//! per tick (960 Hz). Time is a substep counter; seconds are derived from it,
//! never accumulated, so long runs do not drift and runs are reproducible.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// Control ticks per second.
pub const TICK_HZ: u32 = 30;
/// Physics substeps per control tick.
pub const SUBSTEPS_PER_TICK: u32 = 32;
/// Physics substeps per second (960 Hz).
pub const SUBSTEP_HZ: u32 = TICK_HZ * SUBSTEPS_PER_TICK;
/// Length of one physics substep, seconds.
pub const SUBSTEP_DT_S: f64 = 1.0 / SUBSTEP_HZ as f64;
/// Length of one control tick, seconds.
pub const TICK_DT_S: f64 = 1.0 / TICK_HZ as f64;

/// Simulation time as a count of physics substeps since the start of a run.
#[derive(
    Debug,
    Clone,
    Copy,
    Default,
    PartialEq,
    Eq,
    PartialOrd,
    Ord,
    Hash,
    Serialize,
    Deserialize,
    JsonSchema,
)]
pub struct SimTime {
    /// Substeps elapsed.
    pub substeps: u64,
}

impl SimTime {
    /// The time at the start of control tick `tick`.
    pub fn from_ticks(tick: u64) -> Self {
        Self {
            substeps: tick * u64::from(SUBSTEPS_PER_TICK),
        }
    }

    /// Whole control ticks elapsed.
    pub fn tick(self) -> u64 {
        self.substeps / u64::from(SUBSTEPS_PER_TICK)
    }

    /// Seconds elapsed (derived from the counter).
    pub fn seconds(self) -> f64 {
        self.substeps as f64 / f64::from(SUBSTEP_HZ)
    }

    /// Nanoseconds elapsed, rounded down; used as MCAP log time.
    pub fn nanos(self) -> u64 {
        let ns = u128::from(self.substeps) * 1_000_000_000 / u128::from(SUBSTEP_HZ);
        u64::try_from(ns).unwrap_or(u64::MAX)
    }

    /// Advance by one substep.
    pub fn advance_substep(&mut self) {
        self.substeps += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seconds_are_derived_not_accumulated() {
        let t = SimTime::from_ticks(30 * 3600);
        assert_eq!(t.seconds(), 3600.0);
        assert_eq!(t.tick(), 108_000);
        assert_eq!(SimTime { substeps: 960 }.nanos(), 1_000_000_000);
        assert_eq!(SimTime { substeps: 1 }.nanos(), 1_041_666);
    }
}
