//! A simulated learner: the simulated novice with skill that changes with
//! practice (error-based motor learning) and a reliance on guidance that
//! grows when guidance drives for it (the guidance hypothesis). The model,
//! its sources and its parameter table are in `docs/learners.md`; this
//! module owns the state, the update rule and the mapping from skill to
//! [`DriverParams`]. It does not run sessions (`training::study` does).
//!
//! State of one learner, between runs:
//!
//! - a fast and a slow learning state `x_f`, `x_s` (Smith, Ghazizadeh &
//!   Shadmehr 2006), the skill gained in this program;
//! - skill `s = clamp(s₀ + x_f + x_s, 0, 1)`, `s₀` the learner's skill on
//!   arrival;
//! - reliance `r ∈ [0, 1]` on guidance.
//!
//! After each run, from what the learner experienced in it (the error
//! `e ∈ [0, 1]`, [`Experience::error`], and the mean guidance authority
//! `a`), with the learner's rate multiplier `λ` and `s` the skill the run
//! was driven with:
//!
//! ```text
//! x_f ← A_f·x_f + λ·B_f·e
//! x_s ← A_s·x_s + λ·B_s·e + λ·U·a·(1 − s)         (use-dependent term)
//! r   ← r + K_up·a·(1 − r) − K_down·(1 − a)·r
//! ```
//!
//! Across a gap of `h` hours (a retention test): `x_f ← x_f·exp(−h/τ_f)`,
//! `x_s ← x_s·exp(−h/τ_s)`; reliance is kept (a habit, unlearned only by
//! practising alone).
//!
//! Skill maps to driver parameters by interpolation from the novice's
//! (`s = 0`) to the target expert's (`s = 1`), each numeric parameter
//! `p = (1 − s)·p_novice + s·p_target`; reliance then loosens the grip
//! (`× (1 − G·r)`), drops the aligning-torque anticipation (`× (1 − T·r)`)
//! and coarsens corrections (threshold `× (1 + H·r)`).
//!
//! Pure: no I/O, no clock; randomness only from the seed handed in.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::expert::driver::DriverParams;
use crate::expert::styles;
use crate::session::metrics::TrialMetrics;
use crate::session::spec::DriverChoice;
use crate::session::verdict::FailKind;

/// Name of the driver parameters a learner drives with.
pub const LEARNER_DRIVER_NAME: &str = "learner";

/// The parameters of the learning model: one table, documented with its
/// sources in `docs/learners.md`. Rates are per run; times in hours.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct LearnerModel {
    /// The expert a fully skilled learner drives like.
    pub target: DriverChoice,
    /// `A_f`: share of the fast state kept from one run to the next.
    pub fast_retention: f64,
    /// `B_f`: fast state gained per unit of error.
    pub fast_rate: f64,
    /// `A_s`: share of the slow state kept from one run to the next.
    pub slow_retention: f64,
    /// `B_s`: slow state gained per unit of error.
    pub slow_rate: f64,
    /// `τ_f`: time constant of the fast state's decay across a gap, h.
    pub fast_forget_h: f64,
    /// `τ_s`: time constant of the slow state's decay across a gap, h.
    pub slow_forget_h: f64,
    /// `U`: use-dependent gain per run at full authority, times the skill
    /// still to learn (a guided run repeats the expert's movement).
    pub use_rate: f64,
    /// `K_up`: reliance gained per run at full authority, times what is left to 1.
    pub reliance_gain: f64,
    /// `K_down`: reliance lost per run without guidance, times the reliance.
    pub reliance_decay: f64,
    /// `G`: share of grip stiffness and damping lost at full reliance.
    pub reliance_grip: f64,
    /// `T`: share of the aligning-torque anticipation lost at full reliance.
    pub reliance_compensation: f64,
    /// `H`: growth of the correction threshold at full reliance (1 doubles it).
    pub reliance_threshold: f64,
    /// `C`: failures in a run that make the error `1 − 1/e` (≈ 0.63).
    pub error_scale: f64,
    /// Seconds off the road that count as one failure, s.
    pub off_road_unit_s: f64,
    /// Failures a spin or not completing the run count as.
    pub gross_failure: f64,
    /// Skill on arrival is drawn uniformly from `[0, initial_skill_max]`.
    pub initial_skill_max: f64,
    /// The rate multiplier `λ` is drawn uniformly from `[1 − spread, 1 + spread]`.
    pub rate_spread: f64,
}

impl Default for LearnerModel {
    fn default() -> Self {
        Self {
            target: DriverChoice::D1,
            fast_retention: 0.59,
            fast_rate: 0.21,
            slow_retention: 0.992,
            slow_rate: 0.02,
            fast_forget_h: 1.0,
            slow_forget_h: 240.0,
            use_rate: 0.01,
            reliance_gain: 0.2,
            reliance_decay: 0.25,
            reliance_grip: 0.5,
            reliance_compensation: 1.0,
            reliance_threshold: 1.0,
            error_scale: 3.0,
            off_road_unit_s: 1.0,
            gross_failure: 3.0,
            initial_skill_max: 0.1,
            rate_spread: 0.4,
        }
    }
}

/// Why a model's parameters are refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("learner model: {field} must be {rule}, got {value}")]
pub struct ModelError {
    /// The parameter.
    pub field: &'static str,
    /// Its range, in words.
    pub rule: String,
    /// What it was.
    pub value: f64,
}

impl LearnerModel {
    /// Every parameter finite and in its range (so skill and reliance stay
    /// in [0, 1] and the parameters a learner drives with stay positive).
    pub fn validate(&self) -> Result<(), ModelError> {
        use Range::{BelowOne, Positive, Unit, ZeroTo};
        let checks = [
            ("fast_retention", self.fast_retention, Unit),
            ("fast_rate", self.fast_rate, Unit),
            ("slow_retention", self.slow_retention, Unit),
            ("slow_rate", self.slow_rate, Unit),
            ("fast_forget_h", self.fast_forget_h, Positive),
            ("slow_forget_h", self.slow_forget_h, Positive),
            ("use_rate", self.use_rate, Unit),
            ("reliance_gain", self.reliance_gain, Unit),
            ("reliance_decay", self.reliance_decay, Unit),
            ("reliance_grip", self.reliance_grip, BelowOne),
            ("reliance_compensation", self.reliance_compensation, Unit),
            ("reliance_threshold", self.reliance_threshold, ZeroTo(10.0)),
            ("error_scale", self.error_scale, Positive),
            ("off_road_unit_s", self.off_road_unit_s, Positive),
            ("gross_failure", self.gross_failure, ZeroTo(100.0)),
            ("initial_skill_max", self.initial_skill_max, Unit),
            ("rate_spread", self.rate_spread, Unit),
        ];
        match checks.into_iter().find(|(_, x, range)| !range.holds(*x)) {
            Some((field, value, range)) => Err(ModelError {
                field,
                rule: range.to_string(),
                value,
            }),
            None => Ok(()),
        }
    }

    /// A learner as it arrives, drawn from `seed`: skill on arrival and
    /// rate multiplier, uniform in their ranges.
    pub fn draw(&self, seed: u64) -> Learner {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let initial_skill = self.initial_skill_max * rng.random::<f64>();
        let rate = 1.0 + self.rate_spread * (2.0 * rng.random::<f64>() - 1.0);
        Learner {
            initial_skill,
            rate,
            state: SkillState::default(),
        }
    }

    /// The driver parameters at `skill` and `reliance` (both clamped to
    /// [0, 1]); see the module documentation.
    pub fn driver_params(&self, skill: f64, reliance: f64) -> DriverParams {
        let s = clamp_unit(skill);
        let r = clamp_unit(reliance);
        let n = styles::novice();
        let e = self.target.params();
        let mix = |a: f64, b: f64| (1.0 - s) * a + s * b;
        let grip = 1.0 - self.reliance_grip * r;
        DriverParams {
            name: LEARNER_DRIVER_NAME.to_owned(),
            shape: if s < 0.5 { n.shape } else { e.shape },
            start_delay_m: mix(n.start_delay_m, e.start_delay_m),
            lead_m: mix(n.lead_m, e.lead_m),
            clearance_m: mix(n.clearance_m, e.clearance_m),
            preview_time_s: mix(n.preview_time_s, e.preview_time_s),
            min_preview_m: mix(n.min_preview_m, e.min_preview_m),
            reaction_delay_s: mix(n.reaction_delay_s, e.reaction_delay_s),
            correction_interval_s: mix(n.correction_interval_s, e.correction_interval_s),
            correction_threshold_rad: mix(n.correction_threshold_rad, e.correction_threshold_rad)
                * (1.0 + self.reliance_threshold * r),
            neuromuscular_lag_s: mix(n.neuromuscular_lag_s, e.neuromuscular_lag_s),
            motor_noise_rad: mix(n.motor_noise_rad, e.motor_noise_rad),
            motor_noise_time_s: mix(n.motor_noise_time_s, e.motor_noise_time_s),
            prediction: mix(n.prediction, e.prediction),
            anticipation_share: mix(n.anticipation_share, e.anticipation_share),
            response_share: mix(n.response_share, e.response_share),
            torque_compensation: mix(n.torque_compensation, e.torque_compensation)
                * (1.0 - self.reliance_compensation * r),
            grip_stiffness_nm_per_rad: mix(
                n.grip_stiffness_nm_per_rad,
                e.grip_stiffness_nm_per_rad,
            ) * grip,
            grip_damping_nms_per_rad: mix(n.grip_damping_nms_per_rad, e.grip_damping_nms_per_rad)
                * grip,
        }
    }

    /// The error a run with these failures gives: `1 − exp(−failures / C)`.
    pub fn error_of_failures(&self, failures: f64) -> f64 {
        1.0 - (-failures.max(0.0) / self.error_scale).exp()
    }
}

/// The range a model parameter must lie in.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Range {
    /// [0, 1].
    Unit,
    /// [0, 1).
    BelowOne,
    /// Finite and > 0.
    Positive,
    /// [0, max].
    ZeroTo(f64),
}

impl Range {
    fn holds(self, x: f64) -> bool {
        match self {
            Self::Unit => (0.0..=1.0).contains(&x),
            Self::BelowOne => (0.0..1.0).contains(&x),
            Self::Positive => x.is_finite() && x > 0.0,
            Self::ZeroTo(max) => (0.0..=max).contains(&x),
        }
    }
}

impl std::fmt::Display for Range {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Unit => f.write_str("in [0, 1]"),
            Self::BelowOne => f.write_str("in [0, 1)"),
            Self::Positive => f.write_str("finite and > 0"),
            Self::ZeroTo(max) => write!(f, "in [0, {max}]"),
        }
    }
}

fn clamp_unit(x: f64) -> f64 {
    if x.is_nan() { 0.0 } else { x.clamp(0.0, 1.0) }
}

/// The learning state (what practice changes).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct SkillState {
    /// `x_f`: fast state (learns fast, forgets fast).
    pub fast: f64,
    /// `x_s`: slow state (learns slowly, retains).
    pub slow: f64,
    /// `r`: reliance on guidance, in [0, 1].
    pub reliance: f64,
}

/// What a learner took from one run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Experience {
    /// `e`: the error experienced, in [0, 1] (0: a clean run).
    pub error: f64,
    /// `a`: mean guidance authority over the run, in [0, 1].
    pub authority: f64,
}

impl Experience {
    /// What a learner experiences in a run, from its metrics: the failures
    /// it saw (each cone touched, each set area entered, every
    /// `off_road_unit_s` off the road, and `gross_failure` for a spin or a
    /// run not completed) turned into an error by
    /// [`LearnerModel::error_of_failures`], and the mean authority. With
    /// guidance the car is led past the cones, so the same learner
    /// experiences less error.
    pub fn of(metrics: &TrialMetrics, model: &LearnerModel) -> Self {
        let mut off_road_s = 0.0;
        let mut spun = false;
        for r in &metrics.verdict.reasons {
            match r.kind {
                FailKind::OffRoad { duration_s } => off_road_s += duration_s,
                FailKind::Spin { .. } => spun = true,
                _ => {}
            }
        }
        let gross = if spun || !metrics.completed {
            model.gross_failure
        } else {
            0.0
        };
        let failures = f64::from(metrics.cones_hit)
            + f64::from(metrics.sets_entered)
            + off_road_s / model.off_road_unit_s
            + gross;
        Self {
            error: model.error_of_failures(failures),
            authority: clamp_unit(metrics.mean_authority),
        }
    }
}

/// One simulated learner.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Learner {
    /// `s₀`: skill on arrival, in [0, 1].
    pub initial_skill: f64,
    /// `λ`: this learner's multiplier of every learning rate.
    pub rate: f64,
    /// What practice has changed.
    pub state: SkillState,
}

impl Learner {
    /// A learner with this skill on arrival and rate, nothing learned yet.
    pub fn new(initial_skill: f64, rate: f64) -> Self {
        Self {
            initial_skill,
            rate,
            state: SkillState::default(),
        }
    }

    /// `s = clamp(s₀ + x_f + x_s, 0, 1)`.
    pub fn skill(&self) -> f64 {
        clamp_unit(self.initial_skill + self.state.fast + self.state.slow)
    }

    /// The parameters this learner drives its next run with.
    pub fn driver_params(&self, model: &LearnerModel) -> DriverParams {
        model.driver_params(self.skill(), self.state.reliance)
    }

    /// Learn from one run (the update rule of the module documentation).
    pub fn practise(&mut self, model: &LearnerModel, run: &Experience) {
        let s = self.skill();
        let e = clamp_unit(run.error);
        let a = clamp_unit(run.authority);
        let x = &mut self.state;
        x.fast = model.fast_retention * x.fast + self.rate * model.fast_rate * e;
        x.slow = model.slow_retention * x.slow
            + self.rate * model.slow_rate * e
            + self.rate * model.use_rate * a * (1.0 - s);
        x.reliance = clamp_unit(
            x.reliance + model.reliance_gain * a * (1.0 - x.reliance)
                - model.reliance_decay * (1.0 - a) * x.reliance,
        );
    }

    /// Time passes without practice (`hours` ≥ 0): both learning states
    /// decay exponentially, reliance is kept.
    pub fn rest(&mut self, model: &LearnerModel, hours: f64) {
        let h = hours.max(0.0);
        self.state.fast *= (-h / model.fast_forget_h).exp();
        self.state.slow *= (-h / model.slow_forget_h).exp();
    }
}

#[cfg(test)]
mod tests;
