//! The guidance law run beside a physical wheel (in the browser, at the
//! device's input-report rate), from parameters the server streams once per
//! tick.
//!
//! A 30 Hz loop over a network cannot hold a physical wheel: the servo's
//! ~4.5 Hz bandwidth needs torque updates every few milliseconds. So with a
//! physical wheel the server keeps what is slow (the expert's θd, the
//! authority, the gain schedule, the aligning-torque estimate) and streams
//! it as a [`GuidanceStream`]; the fast part runs where the wheel is. That
//! fast part is this module: the same pieces as [`super::Guidance`] — the
//! input ramp over one tick, the critically damped reference
//! ([`super::Reference`]), the PD sum ([`super::pd_torque`]) and the
//! envelope's clip and slew ([`super::envelope::slew_toward`]) — with the
//! step `dt` of the device instead of the 960 Hz substep.
//!
//! The browser's copy (`web/src/lib/guidance-law.ts`) is pinned to this one
//! by golden vectors this module's tests generate
//! (`web/test/fixtures/guidance-golden.json`; agreement ≤ 1e-9 N·m).
//!
//! Safety, applied last: no stream, a stream older than its
//! `stale_after_s` ([`STALE_AFTER_S`]), [`RemoteLaw::stop`], or any non-finite value ramps the
//! torque to zero at the full slew rate (zero within τ_max/slew, 50 ms by
//! default); the output is always finite, within ±τ_max and slew-limited.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::START_RATE_CLAMP_RADPS;
use super::envelope::slew_toward;
use super::reference::Reference;
use super::{EffectiveGains, pd_torque};
use crate::sim::time::TICK_DT_S;

/// What the server streams, once per tick, for the law beside a physical
/// wheel (the `guidance` field of a `state` frame).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct GuidanceStream {
    /// The control tick the target belongs to (older ticks are ignored).
    pub tick: u64,
    /// The expert's angle θd for this tick, clamped to the lock, rad.
    pub target_rad: f64,
    /// Authority in force, [0, 1] (already applied to the gains below).
    pub authority: f64,
    /// a·P, N·m/rad.
    pub stiffness_nm_per_rad: f64,
    /// a·D, N·m·s/rad.
    pub damping_nms_per_rad: f64,
    /// a·f, the scale on the aligning-torque estimate.
    pub feedforward: f64,
    /// The aligning torque at the wheel at the end of the tick, N·m.
    pub align_torque_nm: f64,
    /// |τ| never exceeds this, N·m.
    pub torque_max_nm: f64,
    /// |dτ/dt| never exceeds this, N·m/s.
    pub slew_nm_per_s: f64,
    /// Natural frequency of the reference filter, rad/s.
    pub bandwidth_radps: f64,
    /// With no newer stream after this long, the torque ramps out, s.
    pub stale_after_s: f64,
}

impl GuidanceStream {
    fn finite(&self) -> bool {
        [
            self.target_rad,
            self.authority,
            self.stiffness_nm_per_rad,
            self.damping_nms_per_rad,
            self.feedforward,
            self.align_torque_nm,
            self.torque_max_nm,
            self.slew_nm_per_s,
            self.bandwidth_radps,
            self.stale_after_s,
        ]
        .iter()
        .all(|v| v.is_finite())
            && self.torque_max_nm >= 0.0
            && self.slew_nm_per_s > 0.0
    }

    fn gains(&self) -> EffectiveGains {
        EffectiveGains {
            stiffness_nm_per_rad: self.stiffness_nm_per_rad,
            damping_nms_per_rad: self.damping_nms_per_rad,
            feedforward: self.feedforward,
        }
    }
}

/// With no stream for this long the law beside the wheel ramps out, s:
/// 1.5 ticks, so one late frame is tolerated, and with the default
/// envelope's ramp (τ_max/slew = 50 ms) the torque is zero within 100 ms of
/// the last stream.
pub const STALE_AFTER_S: f64 = 0.05;

/// The slew limit used when there is no usable stream to take it from, N·m/s
/// (the default envelope's; a stream replaces it).
pub const FALLBACK_SLEW_NM_PER_S: f64 = 60.0;

/// The law beside the wheel: one per session, stepped at the device's rate.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RemoteLaw {
    stream: Option<GuidanceStream>,
    /// Where the ramp of the current target started, rad (`None` until the
    /// reference exists: engaging ramps from the wheel).
    ramp_from: Option<f64>,
    since_stream_s: f64,
    reference: Option<Reference>,
    last_nm: f64,
    /// The slew limit of the last usable stream, N·m/s.
    slew_nm_per_s: f64,
    stopped: bool,
}

impl RemoteLaw {
    /// A law putting out zero.
    pub fn new() -> Self {
        Self {
            slew_nm_per_s: FALLBACK_SLEW_NM_PER_S,
            ..Self::default()
        }
    }

    /// The torque last put out, N·m.
    pub fn last_nm(&self) -> f64 {
        self.last_nm
    }

    /// The ramp's input `since_s` into the current target.
    fn ramp_input(&self, stream: &GuidanceStream, from: f64) -> f64 {
        let fraction = (self.since_stream_s / TICK_DT_S).min(1.0);
        from + (stream.target_rad - from) * fraction
    }

    /// A new stream from the server. An older tick than the one in force is
    /// ignored; a stream with a non-finite value counts as none.
    pub fn receive(&mut self, stream: GuidanceStream) {
        if self.stream.is_some_and(|s| stream.tick < s.tick) {
            return;
        }
        let from = match (&self.stream, &self.reference, self.ramp_from) {
            (Some(old), Some(_), Some(from)) => Some(self.ramp_input(old, from)),
            _ => None,
        };
        if stream.finite() {
            self.slew_nm_per_s = stream.slew_nm_per_s;
            self.stream = Some(stream);
            self.ramp_from = from;
        } else {
            self.stream = None;
            self.ramp_from = None;
        }
        self.since_stream_s = 0.0;
    }

    /// Stop: the torque ramps to zero and stays there until
    /// [`RemoteLaw::resume`] (a stop button or key, the tab hidden, the
    /// socket closed).
    pub fn stop(&mut self) {
        self.stopped = true;
    }

    /// Undo [`RemoteLaw::stop`]; guidance re-engages from the wheel's state
    /// with the next stream.
    pub fn resume(&mut self) {
        self.stopped = false;
        self.stream = None;
        self.ramp_from = None;
        self.reference = None;
    }

    /// One step of `dt_s` seconds with the wheel at `angle_rad`, turning at
    /// `rate_radps`: the torque to apply, N·m (positive = left).
    pub fn step(&mut self, angle_rad: f64, rate_radps: f64, dt_s: f64) -> f64 {
        let dt = if dt_s.is_finite() && dt_s > 0.0 {
            dt_s
        } else {
            0.0
        };
        self.since_stream_s += dt;
        let goal = self.goal(angle_rad, rate_radps, dt);
        let (max, slew) = match (&self.stream, goal) {
            (Some(s), Some(_)) => (s.torque_max_nm, s.slew_nm_per_s),
            (Some(s), None) => (s.torque_max_nm.max(self.last_nm.abs()), s.slew_nm_per_s),
            (None, _) => (self.last_nm.abs(), self.slew_nm_per_s),
        };
        if goal.is_none() {
            self.reference = None;
            self.ramp_from = None;
        }
        let goal = goal.map_or(0.0, |g| g.clamp(-max, max));
        let (next, _) = slew_toward(self.last_nm, goal, slew * dt);
        self.last_nm = next.clamp(-max, max);
        self.last_nm
    }

    /// The torque the law asks for, before the slew limit; `None` = ramp out.
    fn goal(&mut self, angle_rad: f64, rate_radps: f64, dt: f64) -> Option<f64> {
        let stream = self.stream?;
        if self.stopped
            || !(angle_rad.is_finite() && rate_radps.is_finite())
            || dt == 0.0
            || self.since_stream_s > stream.stale_after_s
        {
            return None;
        }
        let r = *self.reference.get_or_insert_with(|| {
            Reference::starting_at(
                angle_rad,
                rate_radps.clamp(-START_RATE_CLAMP_RADPS, START_RATE_CLAMP_RADPS),
            )
        });
        let from = *self.ramp_from.get_or_insert(r.angle_rad);
        let input_rad = self.ramp_input(&stream, from);
        let torque = pd_torque(
            &stream.gains(),
            r.angle_rad - angle_rad,
            r.rate_radps - rate_radps,
            stream.align_torque_nm,
        );
        if let Some(next) = self.reference.as_mut() {
            next.step(input_rad, stream.bandwidth_radps, dt);
        }
        torque.is_finite().then_some(torque)
    }
}

#[cfg(test)]
mod tests;
