//! Guidance: the adaptive PD law that turns the expert's angle into torque on
//! the wheel, its authority (fixed or fading) and the safety envelope.
//!
//! Every substep, in this order:
//!
//! 1. inputs are checked: any non-finite wheel angle/rate, speed, front
//!    force, hand parameter or target ⇒ the envelope ramps the torque to
//!    zero at the full slew rate (≤ 50 ms) and `faulted` is set;
//! 2. a target older than `target_stale_after_ticks`, or a `stale()` call
//!    not yet followed by `resume()` ⇒ ramp to zero within
//!    `Envelope::release_time_bound_s` (0.1 s by default);
//! 3. the 30 Hz target θd (clamped to the lock) is ramped linearly over
//!    the tick it belongs to, and the ramp drives a critically damped
//!    second-order filter (`reference`) giving θr, θ̇r; both start
//!    bumplessly from the wheel's own state when guidance engages;
//! 4. the error e = θr − θ updates the authority a (`authority`);
//! 5. gains come from speed, wheel and hand (`gains`), and the law is
//!    τ = a·(P·(θr − θ) + D·(θ̇r − θ̇) + f·τ̂_align).
//!    The sign is the opposite of the paper's eq. (5) (e = θa − θd there):
//!    positive gains pull θ towards θd. τ̂_align = the plant's own aligning
//!    torque from the front lateral force in the state, fed forward
//!    (fraction f, default 1) because it is a measured, speed-dependent
//!    disturbance that would otherwise hold the wheel off target by τ_align/P
//!    (measured: see the feed-forward report test) and make the servo feel
//!    softer at speed;
//! 6. the envelope (`envelope`) makes the output finite, ≤ τ_max, slew-limited.
//!
//! Pure: no clock (time is the substep count), no I/O, no allocation per call.

pub mod authority;
pub mod config;
pub mod envelope;
pub mod gains;
pub mod reference;
pub mod remote;

#[cfg(test)]
mod tests;

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::sim::plant::{PlantParams, PlantState};
use crate::sim::time::{SUBSTEP_DT_S, SUBSTEPS_PER_TICK};
use crate::sim::wheel::Hand;

pub use authority::Authority;
pub use config::{
    AuthorityMode, EnvelopeParams, FadingParams, GainSchedule, GuidanceConfig, GuidanceConfigError,
    ReferenceFilterParams,
};
pub use envelope::{Command, Envelope};
pub use gains::EffectiveGains;
pub use reference::Reference;
pub use remote::{GuidanceStream, RemoteLaw};

/// A wheel rate beyond this is not physical, rad/s; the reference never
/// starts faster (a hand spin peaks near 20 rad/s).
pub const START_RATE_CLAMP_RADPS: f64 = 50.0;

/// Counters and last-substep flags, for metrics and the recording.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct GuidanceStats {
    /// Entries into the ±τ_max clip.
    pub limit_hits: u64,
    /// Substeps spent clipped at ±τ_max.
    pub limit_substeps: u64,
    /// Substeps where the slew limit shaped the output.
    pub slew_limited_substeps: u64,
    /// Non-finite inputs rejected (targets, and substeps with a non-finite
    /// state or hand).
    pub nonfinite_inputs: u64,
    /// Substeps where finite inputs gave a non-finite command (overflow).
    pub nonfinite_commands: u64,
    /// Substeps spent ramping out because input was stale.
    pub stale_substeps: u64,
    /// Targets ignored because their tick was older than the last one.
    pub out_of_order_targets: u64,
    /// The last substep was forced to zero by a non-finite value.
    pub faulted: bool,
    /// The last substep was ramping out because input was stale.
    pub stale: bool,
    /// Authority in force, [0, 1].
    pub authority: f64,
    /// RMS of θr − θ over the fading window, rad.
    pub rms_error_rad: f64,
    /// The last torque put out, N·m.
    pub torque_nm: f64,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Target {
    /// None received since the start or the last reset.
    Missing,
    /// The last target was not finite.
    Invalid,
    /// A usable angle, rad, clamped to the lock, approached by a ramp.
    Angle(Ramp),
}

/// The reference filter's input: a linear ramp over one tick from where the
/// input was when the target arrived to the new target, so the filter's
/// acceleration is continuous too and the D term has no slope steps at 30 Hz.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Ramp {
    /// Start of the ramp, rad; `None` until the reference exists (then it is
    /// the reference's own angle: engaging ramps from the wheel).
    from: Option<f64>,
    /// The target, rad.
    to: f64,
}

impl Ramp {
    /// The input `substeps` into the ramp.
    fn at(&self, from: f64, substeps: u64) -> f64 {
        let fraction = (substeps as f64 / f64::from(SUBSTEPS_PER_TICK)).min(1.0);
        from + (self.to - from) * fraction
    }
}

/// The law's sum: τ = a·P·e + a·D·ė + a·f·τ̂_align, N·m, for the error
/// `error_rad` = θr − θ, its rate, and the aligning-torque estimate.
pub fn pd_torque(
    gains: &EffectiveGains,
    error_rad: f64,
    error_rate_radps: f64,
    align_nm: f64,
) -> f64 {
    gains.stiffness_nm_per_rad * error_rad
        + gains.damping_nms_per_rad * error_rate_radps
        + gains.feedforward * align_nm
}

/// The guidance servo of one run.
#[derive(Debug, Clone)]
pub struct Guidance {
    config: GuidanceConfig,
    plant: PlantParams,
    authority: Authority,
    envelope: Envelope,
    target: Target,
    last_target_tick: Option<u64>,
    substeps_since_target: u64,
    stale_latched: bool,
    reference: Option<Reference>,
    gains: EffectiveGains,
    stats: GuidanceStats,
}

fn all_finite(values: &[f64]) -> bool {
    values.iter().all(|v| v.is_finite())
}

impl Guidance {
    /// Guidance for a plant with `plant`'s wheel and car; rejects an invalid
    /// `config` with the field that is wrong.
    pub fn new(config: GuidanceConfig, plant: &PlantParams) -> Result<Self, GuidanceConfigError> {
        config.validate()?;
        Ok(Self {
            authority: Authority::new(config.mode.clone()),
            envelope: Envelope::new(config.envelope.clone()),
            config,
            plant: plant.clone(),
            target: Target::Missing,
            last_target_tick: None,
            substeps_since_target: 0,
            stale_latched: false,
            reference: None,
            gains: EffectiveGains::default(),
            stats: GuidanceStats::default(),
        })
    }

    /// The configuration in force (for the recording).
    pub fn config(&self) -> &GuidanceConfig {
        &self.config
    }

    /// Change the authority mode mid-run; the torque follows within the
    /// slew limit.
    pub fn set_mode(&mut self, mode: AuthorityMode) -> Result<(), GuidanceConfigError> {
        mode.validate()?;
        self.authority.set_mode(mode.clone());
        self.config.mode = mode;
        Ok(())
    }

    /// The expert's angle θd for control tick `tick` (the `SimTime::tick()`
    /// of the state it was computed from). Call once per tick; a repeat for
    /// the same tick replaces it, an older tick is ignored and counted.
    pub fn set_target(&mut self, theta_d_rad: f64, tick: u64) {
        if self.last_target_tick.is_some_and(|last| tick < last) {
            self.stats.out_of_order_targets += 1;
            return;
        }
        self.last_target_tick = Some(tick);
        let from = match self.target {
            Target::Angle(ramp) if self.reference.is_some() => ramp
                .from
                .map(|from| ramp.at(from, self.substeps_since_target)),
            _ => None,
        };
        self.substeps_since_target = 0;
        if theta_d_rad.is_finite() {
            let lock = self.plant.wheel.lock_rad;
            self.target = Target::Angle(Ramp {
                from,
                to: theta_d_rad.clamp(-lock, lock),
            });
        } else {
            self.stats.nonfinite_inputs += 1;
            self.target = Target::Invalid;
        }
    }

    /// Input went stale (server watchdog): ramp the torque to zero within
    /// `stale_time_bound_s()` and hold it there until `resume()`.
    pub fn stale(&mut self) {
        self.stale_latched = true;
    }

    /// Input is fresh again after `stale()`: guidance re-engages bumplessly
    /// from the wheel's state, torque rising within the slew limit.
    pub fn resume(&mut self) {
        self.stale_latched = false;
    }

    /// Longest time from `stale()` to zero torque, s.
    pub fn stale_time_bound_s(&self) -> f64 {
        self.envelope.release_time_bound_s()
    }

    /// Start a new run: target, reference, authority, latch and counters
    /// are forgotten. The torque already applied is not dropped at once
    /// (that would be a step in the rim); it ramps out like a missing target.
    pub fn reset(&mut self) {
        self.authority = Authority::new(self.config.mode.clone());
        self.envelope.reset_counts();
        self.target = Target::Missing;
        self.last_target_tick = None;
        self.substeps_since_target = 0;
        self.stale_latched = false;
        self.reference = None;
        self.gains = EffectiveGains::default();
        self.stats = GuidanceStats {
            torque_nm: self.envelope.last_nm(),
            ..GuidanceStats::default()
        };
    }

    /// Authority in force, [0, 1].
    pub fn authority(&self) -> f64 {
        self.authority.value()
    }

    /// The smoothed target θr, θ̇r, when guidance is engaged.
    pub fn reference(&self) -> Option<Reference> {
        self.reference
    }

    /// Gains used in the last substep (authority applied).
    pub fn gains(&self) -> EffectiveGains {
        self.gains
    }

    /// What a law beside a physical wheel needs for the coming tick
    /// ([`RemoteLaw`]), with the wheel's aligning torque `align_nm` at the
    /// end of the tick; `None` while guidance is not engaged.
    pub fn stream(&self, align_nm: f64) -> Option<GuidanceStream> {
        let (Target::Angle(ramp), Some(_), Some(tick)) =
            (self.target, self.reference, self.last_target_tick)
        else {
            return None;
        };
        let e = &self.config.envelope;
        Some(GuidanceStream {
            tick,
            target_rad: ramp.to,
            authority: self.authority.value(),
            stiffness_nm_per_rad: self.gains.stiffness_nm_per_rad,
            damping_nms_per_rad: self.gains.damping_nms_per_rad,
            feedforward: self.gains.feedforward,
            align_torque_nm: align_nm,
            torque_max_nm: e.torque_max_nm,
            slew_nm_per_s: e.slew_nm_per_s,
            bandwidth_radps: self.config.reference.bandwidth_radps,
            stale_after_s: remote::STALE_AFTER_S,
        })
    }

    /// Counters and flags.
    pub fn stats(&self) -> GuidanceStats {
        let c = self.envelope.counts();
        GuidanceStats {
            limit_hits: c.limit_hits,
            limit_substeps: c.limit_substeps,
            slew_limited_substeps: c.slew_limited_substeps,
            authority: self.authority.value(),
            rms_error_rad: self.authority.rms_error_rad(),
            torque_nm: self.envelope.last_nm(),
            ..self.stats
        }
    }

    /// The motor torque for the substep starting at `state`, N·m, with the
    /// trainee's `hand` on the wheel (`None` = hands off). Call once per
    /// 960 Hz substep.
    pub fn torque(&mut self, state: &PlantState, hand: Option<&Hand>) -> f64 {
        self.substeps_since_target = self.substeps_since_target.saturating_add(1);
        let command = self.command(state, hand);
        self.stats.faulted = command == Command::Fault;
        self.stats.stale = command == Command::Release && self.target != Target::Missing;
        if self.stats.stale {
            self.stats.stale_substeps += 1;
        }
        if !matches!(command, Command::Drive(_)) {
            // Disengaged: the next engagement starts again from the wheel.
            self.reference = None;
            if let Target::Angle(ramp) = &mut self.target {
                ramp.from = None;
            }
            self.gains = EffectiveGains::default();
        }
        self.envelope.apply(command)
    }

    fn command(&mut self, state: &PlantState, hand: Option<&Hand>) -> Command {
        let w = &state.wheel;
        let car = &state.car;
        let state_ok = all_finite(&[
            w.angle_rad,
            w.rate_radps,
            car.speed_mps,
            car.front_lateral_force_n,
        ]);
        let hand_ok = hand.is_none_or(|h| {
            all_finite(&[
                h.target_angle_rad,
                h.stiffness_nm_per_rad,
                h.damping_nms_per_rad,
            ])
        });
        if !(state_ok && hand_ok) {
            self.stats.nonfinite_inputs += 1;
            return Command::Fault;
        }
        let ramp = match self.target {
            Target::Missing => return Command::Release,
            Target::Invalid => return Command::Fault,
            Target::Angle(ramp) => ramp,
        };
        let stale_after =
            u64::from(self.config.envelope.target_stale_after_ticks) * u64::from(SUBSTEPS_PER_TICK);
        if self.stale_latched || self.substeps_since_target > stale_after {
            return Command::Release;
        }

        let lock = self.plant.wheel.lock_rad;
        let r = *self.reference.get_or_insert_with(|| {
            Reference::starting_at(
                w.angle_rad.clamp(-lock, lock),
                w.rate_radps
                    .clamp(-START_RATE_CLAMP_RADPS, START_RATE_CLAMP_RADPS),
            )
        });
        let from = ramp.from.unwrap_or(r.angle_rad);
        self.target = Target::Angle(Ramp {
            from: Some(from),
            ..ramp
        });
        let input_rad = ramp.at(from, self.substeps_since_target);
        let error_rad = r.angle_rad - w.angle_rad;
        let error_rate_radps = r.rate_radps - w.rate_radps;
        if let Some(next) = self.reference.as_mut() {
            next.step(
                input_rad,
                self.config.reference.bandwidth_radps,
                SUBSTEP_DT_S,
            );
        }

        self.authority.update(error_rad, SUBSTEP_DT_S);
        let a = self.authority.value();
        self.gains = gains::effective(&self.config.gains, &self.plant, car.speed_mps, hand, a);
        let align_nm = self
            .plant
            .wheel
            .align_torque_nm(car.front_lateral_force_n, self.plant.vehicle.steering_ratio);
        let torque_nm = pd_torque(&self.gains, error_rad, error_rate_radps, align_nm);
        if torque_nm.is_finite() {
            Command::Drive(torque_nm)
        } else {
            self.stats.nonfinite_commands += 1;
            Command::Fault
        }
    }
}
