//! Assessment of one run: a pass/fail [`Verdict`] with its reasons, how
//! much of the driving was done by guidance ([`Assistance`]), and the
//! 0–100 score that follows from both. Computed from the run's tick
//! records and its course, so a recording made before this module existed
//! is judged the same way when it is read again.
//!
//! The rules, in the spirit of ISO 3888-1/-2 (a run is valid only when no
//! cone is displaced and the car stays in the marked lanes); each failure
//! is a [`FailReason`] with the time and place it happened:
//!
//! | reason | when |
//! |---|---|
//! | `cone_touched` | the footprint touches a cone (one reason per cone) |
//! | `set_entered` | the footprint enters a cone set's area (one per entry) |
//! | `off_road` | any part of the footprint leaves the road (one per excursion, with its duration) |
//! | `spin` | the heading turns [`SPIN_HEADING_RAD`] (90°) or more away from the course direction |
//! | `not_finished` | the run ends before the car's reference point crosses the finish line |
//! | `finished_off_road` | the finish line is crossed with the footprint off the road |
//!
//! *Completed* means the finish line crossed with the footprint on the
//! road. A run *passes* when it has no fail reason.
//!
//! **Assistance.** The hands-off time is the time with no hand on the
//! wheel (no hand angle in the input: an autopilot, or a trainee who let
//! go). The guidance work share is the positive mechanical work guidance
//! did on the wheel over the positive work of guidance and hands together,
//! `W⁺_g / (W⁺_g + W⁺_h)` with `W⁺ = Σ max(0, τ·θ̇)·Δt`: 0 when the hands did
//! all the turning, 1 when guidance did. A run is *assisted* when the hands
//! were off for more than [`ASSISTED_HANDS_OFF_S`] or guidance did more
//! than [`ASSISTED_WORK_SHARE`] of the work. An assisted run shows what
//! guidance can do, not what the trainee can: it is never a trainee's best.
//!
//! **Score.** A pass scores 60–100, a fail 0–50, so a failed run never
//! outscores a passed one. Both start from the line quality
//! `q = clamp(1 − max(0, e − 2°) / 18°, 0, 1)`, `e` the RMS wheel-angle
//! error against the expert (`q = 1` with no expert):
//! a pass scores `60 + 40·q`; a fail scores `50·q` less 10 per cone or set
//! entry, 20 for a spin, 20 for not finishing or finishing off the road
//! and 5 per second off the road, floored at 0. Rounded to a whole number.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::messages::{Event, TickRecord};
use super::run::footprint_at;
use crate::sim::collision::{Footprint, off_road};
use crate::sim::course::Course;
use crate::sim::plant::PlantParams;
use crate::sim::time::TICK_DT_S;

/// A heading this far from the course direction (+x), either way, is a spin, rad.
pub const SPIN_HEADING_RAD: f64 = std::f64::consts::FRAC_PI_2;
/// More hands-off time than this makes a run assisted, s.
pub const ASSISTED_HANDS_OFF_S: f64 = 2.0;
/// A larger guidance share of the steering work makes a run assisted.
pub const ASSISTED_WORK_SHARE: f64 = 0.5;
/// At most this many reasons are listed; the rest are counted in `omitted`.
pub const MAX_REASONS: usize = 100;

/// What went wrong.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum FailKind {
    /// A cone touched.
    ConeTouched {
        /// Cone index (as in `cone_hit` events).
        cone: usize,
        /// Its set, `None` for a lane-edge cone.
        set: Option<usize>,
    },
    /// A cone set's area entered.
    SetEntered {
        /// Set index.
        set: usize,
    },
    /// The footprint left the road.
    OffRoad {
        /// How long until it was back on the road (or the run ended), s.
        duration_s: f64,
    },
    /// The car turned across or against the course.
    Spin {
        /// Largest |heading| reached, deg.
        peak_heading_deg: f64,
    },
    /// The run ended before the finish line.
    NotFinished,
    /// The finish line was crossed off the road.
    FinishedOffRoad,
}

/// One failure, where and when.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct FailReason {
    /// What.
    #[serde(flatten)]
    pub kind: FailKind,
    /// When, s since the run's start.
    pub time_s: f64,
    /// Where: the car's centre of gravity, x, m.
    pub x_m: f64,
    /// Where: y, m.
    pub y_m: f64,
    /// In words, for people.
    pub text: String,
}

/// Pass or fail, and why.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Verdict {
    /// No fail reason.
    pub passed: bool,
    /// The finish line was crossed with the footprint on the road.
    pub completed: bool,
    /// The failures, in time order (at most [`MAX_REASONS`]).
    pub reasons: Vec<FailReason>,
    /// Further reasons not listed.
    #[serde(default)]
    pub omitted: u32,
}

/// How much of a run was driven by guidance.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Assistance {
    /// Time with no hand on the wheel, s.
    pub hands_off_s: f64,
    /// Guidance's share of the positive steering work on the wheel, in [0, 1].
    pub guidance_work_share: f64,
    /// Above a threshold (see the module documentation): never a best.
    pub assisted: bool,
}

/// Everything the judge needs besides the ticks.
#[derive(Debug, Clone, Copy)]
pub struct Judge<'a> {
    /// The course driven.
    pub course: &'a Course,
    /// The car (its footprint).
    pub plant: &'a PlantParams,
}

fn wrap(a: f64) -> f64 {
    let t = std::f64::consts::TAU;
    let r = a.rem_euclid(t);
    if r > std::f64::consts::PI { r - t } else { r }
}

impl Judge<'_> {
    fn footprint(&self, t: &TickRecord) -> Footprint {
        footprint_at(self.plant, t.car.x_m, t.car.y_m, t.car.heading_rad)
    }

    /// The verdict on a run's ticks (one run: from tick 0 to its end).
    pub fn verdict(&self, ticks: &[TickRecord]) -> Verdict {
        let mut reasons = Vec::new();
        let reason = |kind: FailKind, t: &TickRecord, text: String| FailReason {
            kind,
            time_s: t.time_s,
            x_m: t.car.x_m,
            y_m: t.car.y_m,
            text,
        };
        let set_name = |set: usize| {
            self.course
                .cone_sets
                .get(set)
                .map_or_else(|| format!("set {}", set + 1), |s| s.name.clone())
        };
        let mut off_since: Option<usize> = None;
        let mut spin: Option<(usize, f64)> = None;
        let mut finished = None;
        for (k, t) in ticks.iter().enumerate() {
            let off = off_road(&self.course.road, &self.footprint(t));
            match (off, off_since) {
                (true, None) => off_since = Some(k),
                (false, Some(from)) => {
                    reasons.push(self.off_road(ticks, from, k));
                    off_since = None;
                }
                _ => {}
            }
            let heading = wrap(t.car.heading_rad).abs();
            if heading >= SPIN_HEADING_RAD {
                spin = Some(match spin {
                    None => (k, heading),
                    Some((first, peak)) => (first, peak.max(heading)),
                });
            }
            for e in &t.events {
                match *e {
                    Event::ConeHit { cone, set, .. } => {
                        let what = set.map_or_else(|| "a lane-edge cone".to_owned(), set_name);
                        reasons.push(reason(
                            FailKind::ConeTouched { cone, set },
                            t,
                            format!(
                                "touched cone {} ({what}) at x = {:.1} m",
                                cone + 1,
                                t.car.x_m
                            ),
                        ));
                    }
                    Event::SetEntered { set } => reasons.push(reason(
                        FailKind::SetEntered { set },
                        t,
                        format!(
                            "entered the area of {} at x = {:.1} m",
                            set_name(set),
                            t.car.x_m
                        ),
                    )),
                    Event::Finished if finished.is_none() => finished = Some(k),
                    _ => {}
                }
            }
        }
        if let Some(from) = off_since {
            reasons.push(self.off_road(ticks, from, ticks.len()));
        }
        if let Some((k, peak)) = spin {
            reasons.push(reason(
                FailKind::Spin {
                    peak_heading_deg: peak.to_degrees(),
                },
                &ticks[k],
                format!(
                    "spun: heading {:.0}° from the course direction (peak {:.0}°) at x = {:.1} m",
                    wrap(ticks[k].car.heading_rad).abs().to_degrees(),
                    peak.to_degrees(),
                    ticks[k].car.x_m
                ),
            ));
        }
        let mut completed = false;
        match finished {
            Some(k) => {
                let t = &ticks[k];
                if off_road(&self.course.road, &self.footprint(t)) {
                    reasons.push(reason(
                        FailKind::FinishedOffRoad,
                        t,
                        format!(
                            "crossed the finish line off the road, at y = {:.1} m",
                            t.car.y_m
                        ),
                    ));
                } else {
                    completed = true;
                }
            }
            None => {
                if let Some(t) = ticks.last() {
                    reasons.push(reason(
                        FailKind::NotFinished,
                        t,
                        format!(
                            "did not reach the finish line (x = {:.1} m): the run ended at x = {:.1} m",
                            self.course.finish_x_m, t.car.x_m
                        ),
                    ));
                } else {
                    reasons.push(FailReason {
                        kind: FailKind::NotFinished,
                        time_s: 0.0,
                        x_m: self.course.start.x_m,
                        y_m: self.course.start.y_m,
                        text: "did not start: the run has no ticks".to_owned(),
                    });
                }
            }
        }
        reasons.sort_by(|a, b| a.time_s.total_cmp(&b.time_s));
        let omitted = reasons.len().saturating_sub(MAX_REASONS) as u32;
        reasons.truncate(MAX_REASONS);
        Verdict {
            passed: reasons.is_empty(),
            completed,
            reasons,
            omitted,
        }
    }

    fn off_road(&self, ticks: &[TickRecord], from: usize, until: usize) -> FailReason {
        let t = &ticks[from];
        let duration_s = (until - from) as f64 * TICK_DT_S;
        let side = if t.car.y_m > 0.5 * (self.course.road.y_min_m + self.course.road.y_max_m) {
            "left"
        } else {
            "right"
        };
        FailReason {
            kind: FailKind::OffRoad { duration_s },
            time_s: t.time_s,
            x_m: t.car.x_m,
            y_m: t.car.y_m,
            text: format!(
                "left the road on the {side} at x = {:.1} m for {duration_s:.1} s",
                t.car.x_m
            ),
        }
    }
}

/// Hands-off time and guidance's share of the steering work.
pub fn assistance(ticks: &[TickRecord]) -> Assistance {
    let mut hands_off = 0usize;
    let (mut w_guidance, mut w_hand) = (0.0, 0.0);
    for t in ticks {
        if t.input.hand_angle_rad.is_none() {
            hands_off += 1;
        }
        let rate = t.wheel.rate_radps;
        w_guidance += (t.wheel.guidance_torque_nm * rate).max(0.0) * TICK_DT_S;
        w_hand += (t.wheel.hand_torque_nm * rate).max(0.0) * TICK_DT_S;
    }
    let hands_off_s = hands_off as f64 * TICK_DT_S;
    let total = w_guidance + w_hand;
    let share = if total > 0.0 && total.is_finite() {
        w_guidance / total
    } else {
        0.0
    };
    Assistance {
        hands_off_s,
        guidance_work_share: share,
        assisted: hands_off_s > ASSISTED_HANDS_OFF_S || share > ASSISTED_WORK_SHARE,
    }
}

/// The 0–100 score of a verdict and the RMS error against the expert (deg;
/// `None` with no expert). See the module documentation.
pub fn score(verdict: &Verdict, rms_error_vs_expert_deg: Option<f64>) -> u32 {
    let q = rms_error_vs_expert_deg
        .filter(|e| e.is_finite())
        .map_or(1.0, |e| (1.0 - (e - 2.0).max(0.0) / 18.0).clamp(0.0, 1.0));
    if verdict.passed {
        return (60.0 + 40.0 * q).round() as u32;
    }
    let mut penalty = 10.0 * verdict.omitted as f64;
    for r in &verdict.reasons {
        penalty += match r.kind {
            FailKind::ConeTouched { .. } | FailKind::SetEntered { .. } => 10.0,
            FailKind::Spin { .. } | FailKind::NotFinished | FailKind::FinishedOffRoad => 20.0,
            FailKind::OffRoad { duration_s } => 5.0 * duration_s,
        };
    }
    (50.0 * q - penalty).clamp(0.0, 50.0).round() as u32
}

#[cfg(test)]
mod tests;
