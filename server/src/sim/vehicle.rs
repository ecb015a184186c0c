//! The car: a linear dynamic bicycle model with saturating tyre forces,
//! blended to the kinematic bicycle model at low speed, plus longitudinal
//! dynamics driven by pedals or by a speed command.
//!
//! State is in the course frame (x forward along the course, y left, heading
//! ψ from +x, counter-clockwise positive — ISO 8855); velocities are in the
//! car frame. One call to [`step`] advances one physics substep with RK4.
//! This module must stay pure: no I/O, no clock, no randomness.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// Standard gravity, m/s².
pub const GRAVITY_MPS2: f64 = 9.81;

/// Physical parameters of the car. Defaults are those of DESIGN.md.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct VehicleParams {
    /// Mass, kg.
    pub mass_kg: f64,
    /// Yaw moment of inertia, kg·m².
    pub yaw_inertia_kgm2: f64,
    /// Centre of gravity to front axle, m.
    pub cg_to_front_axle_m: f64,
    /// Centre of gravity to rear axle, m.
    pub cg_to_rear_axle_m: f64,
    /// Front axle cornering stiffness, N/rad.
    pub cornering_stiffness_front_n_per_rad: f64,
    /// Rear axle cornering stiffness, N/rad.
    pub cornering_stiffness_rear_n_per_rad: f64,
    /// Body width, m.
    pub width_m: f64,
    /// Body length, m.
    pub length_m: f64,
    /// Front bumper ahead of the front axle, m (fixes where the footprint sits).
    pub front_overhang_m: f64,
    /// Steering ratio: steering-wheel angle / road-wheel angle.
    pub steering_ratio: f64,
    /// Tyre-road friction coefficient: caps each axle's lateral force at μ·F_z.
    pub friction_coeff: f64,
    /// Below this speed the model is purely kinematic, m/s.
    pub kinematic_below_mps: f64,
    /// Above this speed the model is purely dynamic, m/s.
    pub dynamic_above_mps: f64,
    /// Largest drive acceleration at full throttle, m/s².
    pub max_accel_mps2: f64,
    /// Largest braking deceleration at full brake, m/s².
    pub max_brake_mps2: f64,
    /// Rolling-resistance coefficient (force / weight).
    pub rolling_resistance: f64,
    /// Aerodynamic drag ½·ρ·C_d·A, N/(m/s)².
    pub aero_drag_n_per_mps2: f64,
    /// Gain of the speed controller used with a speed command, 1/s.
    pub speed_gain_per_s: f64,
}

impl Default for VehicleParams {
    fn default() -> Self {
        Self {
            mass_kg: 1500.0,
            yaw_inertia_kgm2: 2500.0,
            cg_to_front_axle_m: 1.2,
            cg_to_rear_axle_m: 1.5,
            cornering_stiffness_front_n_per_rad: 100_000.0,
            cornering_stiffness_rear_n_per_rad: 110_000.0,
            width_m: 1.8,
            length_m: 4.5,
            front_overhang_m: 0.9,
            steering_ratio: 16.0,
            friction_coeff: 1.0,
            kinematic_below_mps: 2.0,
            dynamic_above_mps: 4.0,
            max_accel_mps2: 3.0,
            max_brake_mps2: 8.0,
            rolling_resistance: 0.015,
            aero_drag_n_per_mps2: 0.42,
            speed_gain_per_s: 0.8,
        }
    }
}

impl VehicleParams {
    /// Wheelbase, m.
    pub fn wheelbase_m(&self) -> f64 {
        self.cg_to_front_axle_m + self.cg_to_rear_axle_m
    }

    /// Understeer gradient K_us = m/L · (l_r/C_f − l_f/C_r), rad per m/s² of
    /// lateral acceleration (positive = understeer).
    pub fn understeer_gradient_rad_per_mps2(&self) -> f64 {
        self.mass_kg / self.wheelbase_m()
            * (self.cg_to_rear_axle_m / self.cornering_stiffness_front_n_per_rad
                - self.cg_to_front_axle_m / self.cornering_stiffness_rear_n_per_rad)
    }

    /// Distance from the centre of gravity forward to the footprint centre, m.
    pub fn footprint_centre_ahead_m(&self) -> f64 {
        self.cg_to_front_axle_m + self.front_overhang_m - self.length_m / 2.0
    }

    /// Distance from the centre of gravity to the front bumper, m.
    pub fn front_bumper_ahead_m(&self) -> f64 {
        self.cg_to_front_axle_m + self.front_overhang_m
    }

    fn static_axle_loads_n(&self) -> (f64, f64) {
        let weight = self.mass_kg * GRAVITY_MPS2;
        let l = self.wheelbase_m();
        (
            weight * self.cg_to_rear_axle_m / l,
            weight * self.cg_to_front_axle_m / l,
        )
    }
}

/// The car's state.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct VehicleState {
    /// Centre of gravity along the course, m.
    pub x_m: f64,
    /// Centre of gravity across the course (left positive), m.
    pub y_m: f64,
    /// Heading from +x, counter-clockwise positive, rad.
    pub heading_rad: f64,
    /// Longitudinal speed in the car frame, m/s (never negative: no reverse).
    pub speed_mps: f64,
    /// Lateral velocity in the car frame (left positive), m/s.
    pub lateral_velocity_mps: f64,
    /// Yaw rate, rad/s.
    pub yaw_rate_radps: f64,
    /// Lateral acceleration of the last step (v̇_y + v_x·r), m/s².
    pub lateral_accel_mps2: f64,
    /// Longitudinal acceleration of the last step, m/s².
    pub longitudinal_accel_mps2: f64,
    /// Front axle lateral force of the last step, N (drives the aligning torque).
    pub front_lateral_force_n: f64,
}

impl VehicleState {
    /// A car at rest or rolling straight at `speed_mps` at the given pose.
    pub fn at(x_m: f64, y_m: f64, heading_rad: f64, speed_mps: f64) -> Self {
        Self {
            x_m,
            y_m,
            heading_rad,
            speed_mps: speed_mps.max(0.0),
            ..Self::default()
        }
    }
}

/// What drives the car along.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Longitudinal {
    /// Pedals, each in [0, 1].
    Pedals {
        /// Throttle position.
        throttle: f64,
        /// Brake position.
        brake: f64,
    },
    /// A cruise controller holds this speed (a speed profile's current value).
    Speed {
        /// Target speed, m/s.
        target_mps: f64,
    },
    /// No drive and no brake: the car rolls out against resistances.
    Coast,
}

/// Lateral tyre forces of both axles and the derivatives they imply.
struct Derivative {
    x: f64,
    y: f64,
    heading: f64,
    vy: f64,
    yaw_rate: f64,
    front_force_n: f64,
}

fn saturate(force_n: f64, limit_n: f64) -> f64 {
    force_n.clamp(-limit_n, limit_n)
}

/// Speed below which slip angles are computed at this floor to stay finite;
/// the kinematic blend owns the motion there anyway.
const SLIP_SPEED_FLOOR_MPS: f64 = 1.0;

fn derivative(
    p: &VehicleParams,
    heading: f64,
    vx: f64,
    vy: f64,
    r: f64,
    delta: f64,
    limits: (f64, f64),
) -> Derivative {
    let vx_slip = vx.max(SLIP_SPEED_FLOOR_MPS);
    let alpha_f = delta - (vy + p.cg_to_front_axle_m * r) / vx_slip;
    let alpha_r = -(vy - p.cg_to_rear_axle_m * r) / vx_slip;
    let fyf = saturate(p.cornering_stiffness_front_n_per_rad * alpha_f, limits.0);
    let fyr = saturate(p.cornering_stiffness_rear_n_per_rad * alpha_r, limits.1);
    let (sin_h, cos_h) = heading.sin_cos();
    Derivative {
        x: vx * cos_h - vy * sin_h,
        y: vx * sin_h + vy * cos_h,
        heading: r,
        vy: (fyf * delta.cos() + fyr) / p.mass_kg - vx * r,
        yaw_rate: (p.cg_to_front_axle_m * fyf * delta.cos() - p.cg_to_rear_axle_m * fyr)
            / p.yaw_inertia_kgm2,
        front_force_n: fyf,
    }
}

fn longitudinal_accel(p: &VehicleParams, speed_mps: f64, input: Longitudinal) -> f64 {
    let resist = if speed_mps > 0.0 {
        p.rolling_resistance * GRAVITY_MPS2
            + p.aero_drag_n_per_mps2 * speed_mps * speed_mps / p.mass_kg
    } else {
        0.0
    };
    match input {
        Longitudinal::Pedals { throttle, brake } => {
            let throttle = finite_unit(throttle);
            let brake = finite_unit(brake);
            throttle * p.max_accel_mps2 - brake * p.max_brake_mps2 - resist
        }
        // The cruise controller compensates resistances; its authority is the
        // same as the pedals'.
        Longitudinal::Speed { target_mps } => {
            let target = if target_mps.is_finite() {
                target_mps.max(0.0)
            } else {
                0.0
            };
            (p.speed_gain_per_s * (target - speed_mps)).clamp(-p.max_brake_mps2, p.max_accel_mps2)
        }
        Longitudinal::Coast => -resist,
    }
}

fn finite_unit(v: f64) -> f64 {
    if v.is_finite() {
        v.clamp(0.0, 1.0)
    } else {
        0.0
    }
}

fn smoothstep(edge0: f64, edge1: f64, v: f64) -> f64 {
    let t = ((v - edge0) / (edge1 - edge0)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// Advance the car by `dt_s` with the road-wheel angle `road_wheel_angle_rad`
/// (positive = left) held over the step. Non-finite inputs are treated as
/// zero steer / coasting so the state stays finite.
pub fn step(
    p: &VehicleParams,
    s: &mut VehicleState,
    road_wheel_angle_rad: f64,
    input: Longitudinal,
    dt_s: f64,
) {
    let delta = if road_wheel_angle_rad.is_finite() {
        road_wheel_angle_rad
    } else {
        0.0
    };
    let (load_f, load_r) = p.static_axle_loads_n();
    let limits = (p.friction_coeff * load_f, p.friction_coeff * load_r);

    // Longitudinal: explicit over the substep, no reverse.
    let ax = longitudinal_accel(p, s.speed_mps, input);
    let vx0 = s.speed_mps;
    let vx1 = (vx0 + ax * dt_s).max(0.0);
    let vx_mid = 0.5 * (vx0 + vx1);

    // Lateral/yaw/pose: RK4 with vx held at the substep's mean.
    let f = |h: f64, vy: f64, r: f64| derivative(p, h, vx_mid, vy, r, delta, limits);
    let k1 = f(s.heading_rad, s.lateral_velocity_mps, s.yaw_rate_radps);
    let k2 = f(
        s.heading_rad + 0.5 * dt_s * k1.heading,
        s.lateral_velocity_mps + 0.5 * dt_s * k1.vy,
        s.yaw_rate_radps + 0.5 * dt_s * k1.yaw_rate,
    );
    let k3 = f(
        s.heading_rad + 0.5 * dt_s * k2.heading,
        s.lateral_velocity_mps + 0.5 * dt_s * k2.vy,
        s.yaw_rate_radps + 0.5 * dt_s * k2.yaw_rate,
    );
    let k4 = f(
        s.heading_rad + dt_s * k3.heading,
        s.lateral_velocity_mps + dt_s * k3.vy,
        s.yaw_rate_radps + dt_s * k3.yaw_rate,
    );
    let avg = |a: f64, b: f64, c: f64, d: f64| (a + 2.0 * b + 2.0 * c + d) / 6.0;
    let dvy = avg(k1.vy, k2.vy, k3.vy, k4.vy);
    let mut vy = s.lateral_velocity_mps + dt_s * dvy;
    let mut r = s.yaw_rate_radps + dt_s * avg(k1.yaw_rate, k2.yaw_rate, k3.yaw_rate, k4.yaw_rate);
    let mut front_force = avg(
        k1.front_force_n,
        k2.front_force_n,
        k3.front_force_n,
        k4.front_force_n,
    );
    s.x_m += dt_s * avg(k1.x, k2.x, k3.x, k4.x);
    s.y_m += dt_s * avg(k1.y, k2.y, k3.y, k4.y);
    s.heading_rad += dt_s * avg(k1.heading, k2.heading, k3.heading, k4.heading);

    // Low-speed blend towards the kinematic bicycle (no tyre slip).
    let w = smoothstep(p.kinematic_below_mps, p.dynamic_above_mps, vx1);
    if w < 1.0 {
        let l = p.wheelbase_m();
        let beta = (p.cg_to_rear_axle_m * delta.tan() / l).atan();
        let vy_kin = vx1 * beta.tan();
        let r_kin = vx1 * beta.cos() * delta.tan() / l;
        vy = w * vy + (1.0 - w) * vy_kin;
        r = w * r + (1.0 - w) * r_kin;
        front_force *= w;
    }
    s.lateral_accel_mps2 = (vy - s.lateral_velocity_mps) / dt_s + vx_mid * r;
    s.longitudinal_accel_mps2 = (vx1 - vx0) / dt_s;
    s.speed_mps = vx1;
    s.lateral_velocity_mps = vy;
    s.yaw_rate_radps = r;
    s.front_lateral_force_n = front_force;
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::time::SUBSTEP_DT_S;

    fn settle(p: &VehicleParams, speed: f64, delta: f64, seconds: f64) -> VehicleState {
        let mut s = VehicleState::at(0.0, 0.0, 0.0, speed);
        let n = (seconds / SUBSTEP_DT_S) as usize;
        for _ in 0..n {
            step(
                p,
                &mut s,
                delta,
                Longitudinal::Speed { target_mps: speed },
                SUBSTEP_DT_S,
            );
        }
        s
    }

    /// Steady-state yaw-rate gain of the linear bicycle model:
    /// r/δ = v / (L + K_us·v²) (Gillespie, Fundamentals of Vehicle Dynamics, eq. 6-17).
    #[test]
    fn steady_state_yaw_rate_gain_matches_analytic() {
        let p = VehicleParams::default();
        for speed in [8.0, 12.0, 16.7, 25.0] {
            let delta = 0.01;
            let s = settle(&p, speed, delta, 6.0);
            let expected =
                speed / (p.wheelbase_m() + p.understeer_gradient_rad_per_mps2() * speed * speed);
            let got = s.yaw_rate_radps / delta;
            assert!(
                ((got - expected) / expected).abs() < 0.02,
                "speed {speed}: gain {got} vs analytic {expected}"
            );
        }
    }

    /// δ = L/R + K_us·a_y: regress the steady δ needed per unit lateral
    /// acceleration at constant radius and compare with the analytic K_us.
    #[test]
    fn understeer_gradient_matches_analytic() {
        let p = VehicleParams::default();
        let radius = 60.0;
        let l = p.wheelbase_m();
        // At steady state r = v/R. For each speed find δ by bisection on the simulated model.
        let mut points = Vec::new();
        for speed in [6.0, 10.0, 14.0, 18.0] {
            let target_r = speed / radius;
            let (mut lo, mut hi) = (0.0, 0.2);
            for _ in 0..30 {
                let mid = 0.5 * (lo + hi);
                if settle(&p, speed, mid, 4.0).yaw_rate_radps < target_r {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            points.push((speed * speed / radius, 0.5 * (lo + hi) - l / radius));
        }
        let n = points.len() as f64;
        let (sx, sy) = points
            .iter()
            .fold((0.0, 0.0), |a, p| (a.0 + p.0, a.1 + p.1));
        let (sxx, sxy) = points
            .iter()
            .fold((0.0, 0.0), |a, p| (a.0 + p.0 * p.0, a.1 + p.0 * p.1));
        let slope = (n * sxy - sx * sy) / (n * sxx - sx * sx);
        let expected = p.understeer_gradient_rad_per_mps2();
        assert!(
            ((slope - expected) / expected).abs() < 0.02,
            "K_us {slope} vs {expected}"
        );
    }

    #[test]
    fn kinematic_at_low_speed_follows_geometry() {
        let p = VehicleParams::default();
        let s = settle(&p, 1.0, 0.1, 2.0);
        let l = p.wheelbase_m();
        let beta = (p.cg_to_rear_axle_m * 0.1_f64.tan() / l).atan();
        let expected = 1.0 * beta.cos() * 0.1_f64.tan() / l;
        assert!((s.yaw_rate_radps - expected).abs() < 1e-9);
    }

    #[test]
    fn tyre_force_saturates() {
        let p = VehicleParams::default();
        let s = settle(&p, 20.0, 0.3, 3.0);
        assert!(s.lateral_accel_mps2.abs() <= p.friction_coeff * GRAVITY_MPS2 * 1.05);
        assert!(s.front_lateral_force_n.abs() <= p.static_axle_loads_n().0 + 1e-6);
    }

    #[test]
    fn speed_command_and_pedals() {
        let p = VehicleParams::default();
        let mut s = VehicleState::at(0.0, 0.0, 0.0, 5.0);
        for _ in 0..(20.0 / SUBSTEP_DT_S) as usize {
            step(
                &p,
                &mut s,
                0.0,
                Longitudinal::Speed { target_mps: 15.0 },
                SUBSTEP_DT_S,
            );
        }
        assert!((s.speed_mps - 15.0).abs() < 0.01);
        for _ in 0..(5.0 / SUBSTEP_DT_S) as usize {
            step(
                &p,
                &mut s,
                0.0,
                Longitudinal::Pedals {
                    throttle: 0.0,
                    brake: 1.0,
                },
                SUBSTEP_DT_S,
            );
        }
        assert_eq!(s.speed_mps, 0.0, "brakes to a stop and never reverses");
        step(
            &p,
            &mut s,
            f64::NAN,
            Longitudinal::Pedals {
                throttle: f64::NAN,
                brake: f64::INFINITY,
            },
            SUBSTEP_DT_S,
        );
        assert!(s.x_m.is_finite() && s.heading_rad.is_finite());
    }
}
