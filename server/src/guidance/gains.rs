//! The gain schedule of the PD law: P from speed, D from the wheel's dynamics.
//!
//! The wheel with the hand (K_h, B_h; both 0 hands off) and the authority-scaled
//! PD closes the loop
//!
//! ```text
//! J θ̈ + (B + B_h + a·D) θ̇ + (K_h + a·P + (1 − f)·K_al(v)) θ = …
//! ```
//!
//! - K_al(v), the steady-state aligning stiffness felt at the rim, N·m/rad:
//!   `(1 − assist)·(t_p + t_c)/N² · m·l_r/L · v²/(L + K_us·v²)` — front axle
//!   force per road-wheel angle in a steady turn, through the trails, the
//!   steering ratio N (twice: angle down, torque up) and the power assist.
//!   0.07 N·m/rad at 15 km/h, 1.8 N·m/rad at 60 km/h with the defaults.
//! - P(v) = P₀ + c_v·K_al(v): stiffer at speed, where the aligning torque
//!   grows (P₀ = 40 N·m/rad, c_v = 5).
//! - f = align feed-forward fraction; the fed-forward share of K_al is
//!   cancelled, the rest stays in the loop's stiffness.
//! - a·D = max(0, 2ζ·√(J·K) − B − B_h), K = K_h + a·P + (1 − f)·K_al(v):
//!   the damping that gives the loop damping ratio ζ (0.9), hands on or off,
//!   at any authority. The damping is designed for the authority in force,
//!   so fading does not leave an underdamped wheel.
//!
//! Hands off, defaults: ω_n = √(40/0.05) = 28 rad/s (4.5 Hz), D = 2.2 N·m·s/rad.
//! Coulomb friction is left out of the design (it only adds damping); its
//! effect is the dead band F_c/P (0.43°). Pure functions, no state.

use crate::sim::plant::PlantParams;
use crate::sim::wheel::Hand;

use super::config::GainSchedule;

/// The schedule evaluates speeds up to this, m/s: beyond it the formula has
/// no physical meaning and a corrupt speed (1e300) must not blow it up.
pub const SCHEDULE_SPEED_MAX_MPS: f64 = 100.0;

/// The gains in force for one substep, authority already applied.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct EffectiveGains {
    /// a·P, N·m/rad.
    pub stiffness_nm_per_rad: f64,
    /// a·D, N·m·s/rad.
    pub damping_nms_per_rad: f64,
    /// a·f, the scale on the aligning-torque estimate.
    pub feedforward: f64,
}

/// Steady-state aligning stiffness at the rim at `speed_mps`, N·m/rad.
pub fn align_stiffness_nm_per_rad(plant: &PlantParams, speed_mps: f64) -> f64 {
    let v = &plant.vehicle;
    let w = &plant.wheel;
    let speed = if speed_mps.is_finite() {
        speed_mps.clamp(0.0, SCHEDULE_SPEED_MAX_MPS)
    } else {
        0.0
    };
    let l = v.wheelbase_m();
    // An oversteering car has a critical speed where L + K_us v² → 0; keep
    // the denominator at least a tenth of L so the schedule stays bounded.
    let denom = (l + v.understeer_gradient_rad_per_mps2() * speed * speed).max(0.1 * l);
    let front_force_per_rad = v.mass_kg * v.cg_to_rear_axle_m / l * speed * speed / denom;
    let ratio = v.steering_ratio;
    let k = (1.0 - w.power_assist) * (w.pneumatic_trail_m + w.caster_trail_m) / (ratio * ratio)
        * front_force_per_rad;
    if k.is_finite() { k.max(0.0) } else { 0.0 }
}

/// P(v) = P₀ + c_v·K_al(v), N·m/rad (before authority).
pub fn stiffness_nm_per_rad(schedule: &GainSchedule, align_stiffness: f64) -> f64 {
    schedule.base_stiffness_nm_per_rad + schedule.align_stiffness_factor * align_stiffness
}

/// The gains in force at authority `authority` with `hand` on the wheel.
pub fn effective(
    schedule: &GainSchedule,
    plant: &PlantParams,
    speed_mps: f64,
    hand: Option<&Hand>,
    authority: f64,
) -> EffectiveGains {
    let k_al = align_stiffness_nm_per_rad(plant, speed_mps);
    let (k_h, b_h) = hand.map_or((0.0, 0.0), |h| {
        (
            h.stiffness_nm_per_rad.max(0.0),
            h.damping_nms_per_rad.max(0.0),
        )
    });
    let a_p = authority * stiffness_nm_per_rad(schedule, k_al);
    let f = schedule.align_feedforward;
    let k = k_h + a_p + (1.0 - f) * k_al;
    let j = plant.wheel.inertia_kgm2;
    let b = plant.wheel.damping_nms_per_rad;
    let a_d = if authority > 0.0 {
        (2.0 * schedule.damping_ratio * (j * k).sqrt() - b - b_h).max(0.0)
    } else {
        0.0
    };
    EffectiveGains {
        stiffness_nm_per_rad: a_p,
        damping_nms_per_rad: a_d,
        feedforward: authority * f,
    }
}

/// Damping ratio of J s² + c s + k.
pub fn damping_ratio(j: f64, c: f64, k: f64) -> f64 {
    c / (2.0 * (j * k).sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn kmh(v: f64) -> f64 {
        v / 3.6
    }

    #[test]
    fn aligning_stiffness_by_hand() {
        let p = PlantParams::default();
        // K_us = 1500/2.7·(1.5/1e5 − 1.2/1.1e5) = 2.2727e-3 rad/(m/s²).
        let v = kmh(60.0);
        let kus = 1500.0 / 2.7 * (1.5 / 1e5 - 1.2 / 1.1e5);
        let expected = 0.15 * 0.045 / 256.0 * (1500.0 * 1.5 / 2.7) * v * v / (2.7 + kus * v * v);
        let got = align_stiffness_nm_per_rad(&p, v);
        assert!((got - expected).abs() < 1e-12, "{got} vs {expected}");
        assert!((got - 1.83).abs() < 0.01, "{got}");
        assert_eq!(align_stiffness_nm_per_rad(&p, 0.0), 0.0);
        assert!(align_stiffness_nm_per_rad(&p, 1e300).is_finite());
        assert!(align_stiffness_nm_per_rad(&p, kmh(30.0)) < got);
    }

    #[test]
    fn closed_loop_damping_ratio_is_on_target_hands_on_and_off() {
        let p = PlantParams::default();
        let s = GainSchedule::default();
        let (j, b) = (p.wheel.inertia_kgm2, p.wheel.damping_nms_per_rad);
        for speed in [0.0, kmh(15.0), kmh(60.0)] {
            for authority in [0.2, 0.5, 1.0] {
                for hand in [None, Some(Hand::holding(0.0))] {
                    let g = effective(&s, &p, speed, hand.as_ref(), authority);
                    let (k_h, b_h) = hand.map_or((0.0, 0.0), |h| {
                        (h.stiffness_nm_per_rad, h.damping_nms_per_rad)
                    });
                    let zeta = damping_ratio(
                        j,
                        b + b_h + g.damping_nms_per_rad,
                        k_h + g.stiffness_nm_per_rad,
                    );
                    assert!(
                        (zeta - 0.9).abs() < 1e-9,
                        "ζ = {zeta} at v {speed}, a {authority}, hand {hand:?}"
                    );
                }
            }
        }
        let off = effective(&s, &p, kmh(60.0), None, 1.0);
        assert!(off.stiffness_nm_per_rad > s.base_stiffness_nm_per_rad);
    }
}
