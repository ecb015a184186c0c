//! The plant: car and steering wheel coupled, stepped one 960 Hz substep at
//! a time. The wheel's angle steers the road wheels through the steering
//! ratio; the front axle's lateral force comes back as aligning torque.
//!
//! Guidance torque is an input here — the PD law lives in `guidance` and is
//! evaluated by the caller every substep. Pure and deterministic.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::course::Course;
use super::time::{SUBSTEP_DT_S, SUBSTEPS_PER_TICK, SimTime};
use super::vehicle::{self, Longitudinal, VehicleParams, VehicleState};
use super::wheel::{self, Hand, WheelParams, WheelState, WheelTorques};

/// All physical parameters of a run.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct PlantParams {
    /// The car.
    pub vehicle: VehicleParams,
    /// The steering wheel.
    pub wheel: WheelParams,
}

/// What the driver does with hands and feet, held over a tick.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Controls {
    /// The hand on the wheel; `None` = hands off.
    pub hand: Option<Hand>,
    /// Pedals, speed command or coasting.
    pub longitudinal: Longitudinal,
    /// A physical wheel's measured angle, rad: the wheel follows it (its
    /// dynamics are not simulated and `hand` is not used). `None` = the
    /// simulated wheel.
    #[serde(default)]
    pub measured_wheel_rad: Option<f64>,
}

/// The full physical state of a run.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct PlantState {
    /// Time since the run started.
    pub time: SimTime,
    /// The car.
    pub car: VehicleState,
    /// The wheel.
    pub wheel: WheelState,
    /// Torques on the wheel in the last substep.
    pub torques: WheelTorques,
}

impl PlantState {
    /// The state at the course's start pose, rolling straight at `speed_mps`.
    pub fn at_start(course: &Course, speed_mps: f64) -> Self {
        Self {
            car: VehicleState::at(
                course.start.x_m,
                course.start.y_m,
                course.start.heading_rad,
                speed_mps,
            ),
            ..Self::default()
        }
    }
}

impl PlantParams {
    /// Road-wheel angle for a steering-wheel angle, rad.
    pub fn road_wheel_angle_rad(&self, wheel_angle_rad: f64) -> f64 {
        wheel_angle_rad / self.vehicle.steering_ratio
    }

    /// Advance one substep with `guidance_torque_nm` applied by the motor.
    pub fn substep(&self, s: &mut PlantState, controls: &Controls, guidance_torque_nm: f64) {
        let align_nm = self
            .wheel
            .align_torque_nm(s.car.front_lateral_force_n, self.vehicle.steering_ratio);
        s.torques = match controls.measured_wheel_rad {
            Some(measured) => {
                let into_tick = (s.time.substeps % u64::from(SUBSTEPS_PER_TICK)) as u32;
                wheel::follow(
                    &self.wheel,
                    &mut s.wheel,
                    measured,
                    SUBSTEPS_PER_TICK - into_tick,
                    guidance_torque_nm,
                    align_nm,
                    SUBSTEP_DT_S,
                )
            }
            None => wheel::step(
                &self.wheel,
                &mut s.wheel,
                controls.hand,
                guidance_torque_nm,
                align_nm,
                SUBSTEP_DT_S,
            ),
        };
        let delta = self.road_wheel_angle_rad(s.wheel.angle_rad);
        vehicle::step(
            &self.vehicle,
            &mut s.car,
            delta,
            controls.longitudinal,
            SUBSTEP_DT_S,
        );
        s.time.advance_substep();
    }
}
