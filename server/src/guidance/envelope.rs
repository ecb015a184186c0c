//! The safety envelope: the last thing every guidance torque passes through.
//!
//! Whatever the law upstream computes — or fails to compute — the output
//! τ_k satisfies, for every substep k:
//!
//! - τ_k is finite;
//! - |τ_k| ≤ τ_max;
//! - |τ_k − τ_{k−1}| ≤ slew·dt (also across faults, stale and `reset`).
//!
//! A command is one of: `Drive(τ)` (clipped to ±τ_max, counted as a limit
//! hit, then slew-limited), `Release` (stale input: ramp to zero at
//! min(slew, τ_max/stale_ramp_s), so zero within max(stale_ramp_s,
//! τ_max/slew)) or `Fault` (non-finite input: ramp to zero at the full slew
//! rate, zero within τ_max/slew = 50 ms). The envelope never jumps to zero:
//! a step of 3 N·m in the rim is itself a hazard. It must not know why a
//! command is what it is; counting is for metrics only.

use super::config::EnvelopeParams;
use crate::sim::time::SUBSTEP_DT_S;

/// Relative slack on the slew step that absorbs floating-point rounding.
pub const SNAP_TOLERANCE: f64 = 1e-9;

/// What the law asks of the envelope for one substep.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Command {
    /// Apply this torque (any value; non-finite is handled as `Fault`), N·m.
    Drive(f64),
    /// Input is stale: ramp out gently.
    Release,
    /// An input was not finite: ramp out as fast as the slew limit allows.
    Fault,
}

/// Counters of envelope interventions, for metrics.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct EnvelopeCounts {
    /// Times the command went beyond ±τ_max (entries into saturation).
    pub limit_hits: u64,
    /// Substeps spent clipped at ±τ_max.
    pub limit_substeps: u64,
    /// Substeps where the slew limit changed the output.
    pub slew_limited_substeps: u64,
}

/// The envelope and the torque it last put out.
#[derive(Debug, Clone, PartialEq)]
pub struct Envelope {
    params: EnvelopeParams,
    last_nm: f64,
    saturated: bool,
    counts: EnvelopeCounts,
}

impl Envelope {
    /// An envelope putting out zero (`params` assumed valid).
    pub fn new(params: EnvelopeParams) -> Self {
        Self {
            params,
            last_nm: 0.0,
            saturated: false,
            counts: EnvelopeCounts::default(),
        }
    }

    /// The limits.
    pub fn params(&self) -> &EnvelopeParams {
        &self.params
    }

    /// The torque last put out, N·m.
    pub fn last_nm(&self) -> f64 {
        self.last_nm
    }

    /// Interventions so far.
    pub fn counts(&self) -> EnvelopeCounts {
        self.counts
    }

    /// Forget the counters (the motor keeps its torque: no jump on reset).
    pub fn reset_counts(&mut self) {
        self.counts = EnvelopeCounts::default();
        self.saturated = false;
    }

    fn slew_step_nm(&self) -> f64 {
        self.params.slew_nm_per_s * SUBSTEP_DT_S
    }

    /// Largest per-substep change on release.
    fn release_step_nm(&self) -> f64 {
        let ramp = if self.params.stale_ramp_s > 0.0 {
            self.params.torque_max_nm / self.params.stale_ramp_s
        } else {
            f64::INFINITY
        };
        self.params.slew_nm_per_s.min(ramp) * SUBSTEP_DT_S
    }

    /// Time within which a release reaches zero from any output, s.
    pub fn release_time_bound_s(&self) -> f64 {
        self.params
            .stale_ramp_s
            .max(self.params.torque_max_nm / self.params.slew_nm_per_s)
    }

    /// One substep: the torque to apply, N·m.
    pub fn apply(&mut self, command: Command) -> f64 {
        let max = self.params.torque_max_nm;
        let (goal, step) = match command {
            Command::Drive(t) if t.is_finite() => {
                let clipped = t.clamp(-max, max);
                let over = t.abs() > max;
                if over {
                    self.counts.limit_substeps += 1;
                    if !self.saturated {
                        self.counts.limit_hits += 1;
                    }
                }
                self.saturated = over;
                (clipped, self.slew_step_nm())
            }
            Command::Release => {
                self.saturated = false;
                (0.0, self.release_step_nm())
            }
            Command::Drive(_) | Command::Fault => {
                self.saturated = false;
                (0.0, self.slew_step_nm())
            }
        };
        let (next, limited) = slew_toward(self.last_nm, goal, step);
        if limited {
            self.counts.slew_limited_substeps += 1;
        }
        // last_nm and goal are both within ±max, so the result is too; the
        // clamp only guards against rounding.
        self.last_nm = next.clamp(-max, max);
        self.last_nm
    }
}

/// One slew-limited move from `last` towards `goal` by at most `step`:
/// the new value, and whether the limit shaped it. Within rounding of one
/// step it lands on the goal exactly, so a ramp of whole steps ends at an
/// exact zero on time.
pub fn slew_toward(last: f64, goal: f64, step: f64) -> (f64, bool) {
    let change = goal - last;
    if change.abs() <= step * (1.0 + SNAP_TOLERANCE) {
        (last + change, false)
    } else {
        (last + change.clamp(-step, step), true)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clips_slews_and_counts() {
        let mut e = Envelope::new(EnvelopeParams::default());
        let step = 60.0 * SUBSTEP_DT_S;
        assert_eq!(e.apply(Command::Drive(10.0)), step);
        for _ in 0..200 {
            e.apply(Command::Drive(10.0));
        }
        assert_eq!(e.last_nm(), 3.0);
        e.apply(Command::Drive(1.0));
        e.apply(Command::Drive(10.0));
        assert_eq!(e.counts().limit_hits, 2);
        assert_eq!(e.counts().limit_substeps, 202);
        assert!((e.apply(Command::Drive(f64::NAN)) - (3.0 - step)).abs() < 1e-12);
    }

    /// From full torque the release reaches zero within the bound (0.1 s,
    /// 96 substeps) and not a substep later.
    #[test]
    fn release_reaches_zero_within_the_bound() {
        let mut e = Envelope::new(EnvelopeParams::default());
        for _ in 0..100 {
            e.apply(Command::Drive(-5.0));
        }
        assert_eq!(e.last_nm(), -3.0);
        let bound = (e.release_time_bound_s() / SUBSTEP_DT_S).ceil() as usize;
        assert_eq!(bound, 96);
        let mut n = 0;
        while e.apply(Command::Release) != 0.0 {
            n += 1;
            assert!(n < bound, "not zero after {n} substeps");
        }
    }
}
