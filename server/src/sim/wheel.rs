//! The force-feedback steering wheel: one rotational degree of freedom.
//!
//! J·θ̈ = τ_hand + τ_guidance − B·θ̇ − τ_friction − τ_align, with Coulomb
//! friction (stick/slip), a hard lock at ±450°, the self-aligning torque from
//! the front axle's lateral force through the trails and the steering ratio,
//! reduced by the power assist. The hand is a spring-damper towards a
//! commanded hand angle (`None` = hands off). Angles are positive to the left.
//! Semi-implicit Euler at the 960 Hz substep; pure, no I/O.
//!
//! A physical wheel ([`WheelSource::Physical`]) is not simulated: its
//! measured angle is the wheel's angle ([`follow`]). Over a tick the wheel
//! moves in equal steps from where it was to the measured angle, and the
//! hand's torque is estimated from the same balance with θ̈ = 0 (the
//! physical rim's own inertia is the device's business).

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// Wheel rates below this count as standing still for stiction, rad/s.
const STICK_RATE_RADPS: f64 = 1e-6;

/// Parameters of the wheel. Defaults are those of DESIGN.md.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct WheelParams {
    /// Rotational inertia of rim, column and motor, kg·m².
    pub inertia_kgm2: f64,
    /// Viscous damping, N·m·s/rad.
    pub damping_nms_per_rad: f64,
    /// Coulomb friction torque, N·m.
    pub coulomb_friction_nm: f64,
    /// Mechanical lock, ± this angle, rad (450°).
    pub lock_rad: f64,
    /// Pneumatic trail of the front tyres, m.
    pub pneumatic_trail_m: f64,
    /// Caster trail of the front suspension, m.
    pub caster_trail_m: f64,
    /// Fraction of the aligning torque the power assist takes away (0 = none, 1 = all).
    pub power_assist: f64,
}

impl Default for WheelParams {
    fn default() -> Self {
        Self {
            inertia_kgm2: 0.05,
            damping_nms_per_rad: 0.3,
            coulomb_friction_nm: 0.3,
            lock_rad: 450f64.to_radians(),
            pneumatic_trail_m: 0.03,
            caster_trail_m: 0.015,
            power_assist: 0.85,
        }
    }
}

/// Where the wheel's angle comes from.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum WheelSource {
    /// The simulated wheel (inertia, damping, friction, lock), moved by a
    /// hand model and the guidance motor.
    #[default]
    Simulated,
    /// A physical force-feedback wheel: the driver sends its measured angle
    /// and the guidance torque is applied beside it (the browser's loop).
    Physical,
}

/// A hand on the wheel: a spring-damper pulling towards `target_angle_rad`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Hand {
    /// Where the hand wants the wheel, rad.
    pub target_angle_rad: f64,
    /// Grip stiffness, N·m/rad (a weaker grip is a smaller number).
    pub stiffness_nm_per_rad: f64,
    /// Grip damping, N·m·s/rad.
    pub damping_nms_per_rad: f64,
}

impl Hand {
    /// Default grip of an attentive adult driver.
    pub const DEFAULT_STIFFNESS_NM_PER_RAD: f64 = 10.0;
    /// Default grip damping.
    pub const DEFAULT_DAMPING_NMS_PER_RAD: f64 = 0.5;

    /// A hand with the default grip holding `target_angle_rad`.
    pub fn holding(target_angle_rad: f64) -> Self {
        Self {
            target_angle_rad,
            stiffness_nm_per_rad: Self::DEFAULT_STIFFNESS_NM_PER_RAD,
            damping_nms_per_rad: Self::DEFAULT_DAMPING_NMS_PER_RAD,
        }
    }
}

/// The wheel's state.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct WheelState {
    /// Angle, rad, positive = left.
    pub angle_rad: f64,
    /// Angular rate, rad/s.
    pub rate_radps: f64,
}

/// Torques acting in the last step (for recording and display).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct WheelTorques {
    /// From the hand, N·m.
    pub hand_nm: f64,
    /// From the guidance motor, N·m.
    pub guidance_nm: f64,
    /// Self-aligning torque felt at the wheel (resisting), N·m.
    pub align_nm: f64,
    /// Friction torque (resisting), N·m.
    pub friction_nm: f64,
}

impl WheelParams {
    /// Aligning torque felt at the wheel from the front axle lateral force,
    /// through the trails, the steering ratio and the power assist, N·m.
    pub fn align_torque_nm(&self, front_lateral_force_n: f64, steering_ratio: f64) -> f64 {
        front_lateral_force_n * (self.pneumatic_trail_m + self.caster_trail_m) / steering_ratio
            * (1.0 - self.power_assist)
    }
}

fn finite_or_zero(v: f64) -> f64 {
    if v.is_finite() { v } else { 0.0 }
}

/// Advance the wheel by `dt_s`. Non-finite torques count as zero and a
/// non-finite hand target lets go, so the state always stays finite.
pub fn step(
    p: &WheelParams,
    s: &mut WheelState,
    hand: Option<Hand>,
    guidance_torque_nm: f64,
    align_torque_nm: f64,
    dt_s: f64,
) -> WheelTorques {
    let hand_nm = match hand {
        Some(h) if h.target_angle_rad.is_finite() => finite_or_zero(
            h.stiffness_nm_per_rad * (h.target_angle_rad - s.angle_rad)
                - h.damping_nms_per_rad * s.rate_radps,
        ),
        _ => 0.0,
    };
    let guidance_nm = finite_or_zero(guidance_torque_nm);
    let align_nm = finite_or_zero(align_torque_nm);
    let driving = hand_nm + guidance_nm - align_nm - p.damping_nms_per_rad * s.rate_radps;

    let friction_nm;
    let mut rate = s.rate_radps;
    if rate.abs() < STICK_RATE_RADPS && driving.abs() <= p.coulomb_friction_nm {
        // Stuck: friction balances the driving torque exactly.
        friction_nm = driving;
        rate = 0.0;
    } else {
        let direction = if rate.abs() >= STICK_RATE_RADPS {
            rate.signum()
        } else {
            driving.signum()
        };
        friction_nm = p.coulomb_friction_nm * direction;
        let next = rate + dt_s * (driving - friction_nm) / p.inertia_kgm2;
        // Friction can stop the wheel but never reverse it within a step.
        rate = if rate.abs() >= STICK_RATE_RADPS && next.signum() != rate.signum() {
            0.0
        } else {
            next
        };
    }
    let mut angle = s.angle_rad + dt_s * rate;
    if angle > p.lock_rad {
        angle = p.lock_rad;
        rate = rate.min(0.0);
    } else if angle < -p.lock_rad {
        angle = -p.lock_rad;
        rate = rate.max(0.0);
    }
    s.angle_rad = angle;
    s.rate_radps = rate;
    WheelTorques {
        hand_nm,
        guidance_nm,
        align_nm,
        friction_nm,
    }
}

/// Move a physical wheel's state one step of `dt_s` towards its measured
/// angle `measured_rad` (clamped to the lock), reached after
/// `steps_left` ≥ 1 equal steps. Returns the torques, the hand's estimated
/// from J·θ̈ = 0: τ_hand = B·θ̇ + τ_friction + τ_align − τ_guidance, with the
/// friction taking what it can when the wheel stands still.
pub fn follow(
    p: &WheelParams,
    s: &mut WheelState,
    measured_rad: f64,
    steps_left: u32,
    guidance_torque_nm: f64,
    align_torque_nm: f64,
    dt_s: f64,
) -> WheelTorques {
    let goal = if measured_rad.is_finite() {
        measured_rad.clamp(-p.lock_rad, p.lock_rad)
    } else {
        s.angle_rad
    };
    let step = (goal - s.angle_rad) / f64::from(steps_left.max(1));
    s.angle_rad += step;
    s.rate_radps = step / dt_s;
    let guidance_nm = finite_or_zero(guidance_torque_nm);
    let align_nm = finite_or_zero(align_torque_nm);
    let viscous_nm = p.damping_nms_per_rad * s.rate_radps;
    let (friction_nm, hand_nm) = if s.rate_radps.abs() >= STICK_RATE_RADPS {
        let f = p.coulomb_friction_nm * s.rate_radps.signum();
        (f, viscous_nm + f + align_nm - guidance_nm)
    } else {
        let f = (guidance_nm - align_nm).clamp(-p.coulomb_friction_nm, p.coulomb_friction_nm);
        (f, align_nm - guidance_nm + f)
    };
    WheelTorques {
        hand_nm,
        guidance_nm,
        align_nm,
        friction_nm,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::time::SUBSTEP_DT_S;

    /// A physical wheel reaches its measured angle at the tick's end in
    /// equal steps, and the estimated hand torque closes the balance.
    #[test]
    fn a_physical_wheel_follows_its_measurement() {
        let p = WheelParams::default();
        let mut s = WheelState::default();
        let mut last = WheelTorques::default();
        for k in 0..32u32 {
            last = follow(&p, &mut s, 0.32, 32 - k, 1.0, 0.2, SUBSTEP_DT_S);
        }
        assert!((s.angle_rad - 0.32).abs() < 1e-12);
        // 0.01 rad per substep at 960 Hz = 9.6 rad/s.
        assert!((s.rate_radps - 9.6).abs() < 1e-9);
        // Hand = 0.3·9.6 + 0.3 + 0.2 − 1.0 = 2.38 N·m.
        assert!((last.hand_nm - 2.38).abs() < 1e-9, "{}", last.hand_nm);
        // Standing still against a pull within friction: no hand needed.
        let t = follow(&p, &mut s, 0.32, 1, 0.25, 0.0, SUBSTEP_DT_S);
        assert_eq!(t.hand_nm, 0.0);
        // Beyond the lock it stops at the lock; NaN holds where it is.
        follow(&p, &mut s, 100.0, 1, 0.0, 0.0, SUBSTEP_DT_S);
        assert_eq!(s.angle_rad, p.lock_rad);
        follow(&p, &mut s, f64::NAN, 1, 0.0, 0.0, SUBSTEP_DT_S);
        assert_eq!(s.angle_rad, p.lock_rad);
        assert_eq!(s.rate_radps, 0.0);
    }

    /// J θ̈ + c θ̇ + k θ = 0 from θ(0) = θ0, θ̇(0) = 0 (underdamped):
    /// θ(t) = θ0 e^{−ζω t} (cos ω_d t + ζω/ω_d sin ω_d t).
    #[test]
    fn free_response_matches_second_order_solution() {
        let p = WheelParams {
            coulomb_friction_nm: 0.0,
            ..WheelParams::default()
        };
        let hand = Hand::holding(0.0);
        let (j, c, k) = (
            p.inertia_kgm2,
            p.damping_nms_per_rad + hand.damping_nms_per_rad,
            hand.stiffness_nm_per_rad,
        );
        let wn = (k / j).sqrt();
        let zeta = c / (2.0 * (k * j).sqrt());
        assert!(zeta < 1.0);
        let wd = wn * (1.0 - zeta * zeta).sqrt();
        let theta0 = 0.5;
        let mut s = WheelState {
            angle_rad: theta0,
            rate_radps: 0.0,
        };
        let mut worst: f64 = 0.0;
        for n in 1..=960 {
            step(&p, &mut s, Some(hand), 0.0, 0.0, SUBSTEP_DT_S);
            let t = n as f64 * SUBSTEP_DT_S;
            let expected = theta0
                * (-zeta * wn * t).exp()
                * ((wd * t).cos() + zeta * wn / wd * (wd * t).sin());
            worst = worst.max((s.angle_rad - expected).abs());
        }
        assert!(worst < 0.01 * theta0, "worst deviation {worst} rad");
    }

    #[test]
    fn coulomb_friction_holds_small_torques_and_stops_the_wheel() {
        let p = WheelParams::default();
        let mut s = WheelState::default();
        for _ in 0..960 {
            step(&p, &mut s, None, 0.25, 0.0, SUBSTEP_DT_S);
        }
        assert_eq!(s.angle_rad, 0.0, "0.25 N·m < 0.3 N·m breakaway");
        // Spinning hands-off, friction and damping stop it in finite time:
        // with B θ̇ + F_c the stop time is ≤ J/B·ln(1 + B ω0 / F_c).
        let mut s = WheelState {
            angle_rad: 0.0,
            rate_radps: 5.0,
        };
        let stop_bound = p.inertia_kgm2 / p.damping_nms_per_rad
            * (1.0 + p.damping_nms_per_rad * 5.0 / p.coulomb_friction_nm).ln();
        let steps = (stop_bound / SUBSTEP_DT_S).ceil() as usize + 2;
        for _ in 0..steps {
            step(&p, &mut s, None, 0.0, 0.0, SUBSTEP_DT_S);
        }
        assert_eq!(s.rate_radps, 0.0);
    }

    #[test]
    fn lock_and_aligning_torque_sign() {
        let p = WheelParams::default();
        let mut s = WheelState::default();
        for _ in 0..9600 {
            step(&p, &mut s, None, 3.0, 0.0, SUBSTEP_DT_S);
        }
        assert_eq!(s.angle_rad, p.lock_rad);
        assert!(
            p.align_torque_nm(3000.0, 16.0) > 0.0,
            "left-turning force resists left steer"
        );
        let t = step(
            &p,
            &mut s,
            Some(Hand::holding(f64::NAN)),
            f64::INFINITY,
            f64::NAN,
            SUBSTEP_DT_S,
        );
        assert_eq!((t.hand_nm, t.guidance_nm, t.align_nm), (0.0, 0.0, 0.0));
        assert!(s.angle_rad.is_finite());
    }
}
