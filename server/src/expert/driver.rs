//! A human-like driver model: plans a path through the course's free
//! corridor (`expert::route`: a QP over the corridor of `expert::corridor`)
//! and tracks it with a predictive preview controller seen through human
//! limitations — reaction delay, intermittent corrections, neuromuscular lag
//! and motor noise — steering through the simulated wheel with a hand of
//! finite grip (so the recorded angle is the wheel's, not a commanded number).
//!
//! Runs once per control tick; randomness comes from the RNG it owns, seeded
//! by the caller. The same model with other parameters is the simulated
//! novice. Pure: no I/O.

use std::collections::VecDeque;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::noise::OuNoise;
use super::path::{Polynomial, SampledPath};
use super::route::{self, RouteError};
use super::{Expert, ExpertError, Observation};
use crate::sim::course::Course;
use crate::sim::plant::PlantParams;
use crate::sim::time::TICK_DT_S;
use crate::sim::vehicle::GRAVITY_MPS2;
use crate::sim::wheel::Hand;

/// Everything that makes one driver steer differently from another.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DriverParams {
    /// Identifier ("d1" … "d4", "novice").
    pub name: String,
    /// Smoothness: the QP's smoothing length of the curvature rate
    /// (quintic 2 m, septic 4 m; `expert::route::weights`).
    pub shape: Polynomial,
    /// Aggression: at low speed the driver keeps the previous pass lane
    /// this far past a set before changing lanes, m; shrinks linearly to
    /// zero at 60 km/h, where every driver uses all the room.
    pub start_delay_m: f64,
    /// The driver is in the next pass lane this far before a set, m (at
    /// low speed; shrinks to zero at 60 km/h like `start_delay_m`).
    pub lead_m: f64,
    /// Gap kept between the car's side and cones when passing, m (less
    /// where a lane is barely wider than the car).
    pub clearance_m: f64,
    /// Preview time: the driver aims at the path this far ahead, s.
    pub preview_time_s: f64,
    /// Shortest preview distance, m.
    pub min_preview_m: f64,
    /// Perception-to-action delay, s.
    pub reaction_delay_s: f64,
    /// Time between corrections of the held command, s (intermittent control).
    pub correction_interval_s: f64,
    /// A change in the wanted angle larger than this triggers an early correction, rad.
    pub correction_threshold_rad: f64,
    /// Time constant of the arm (first-order lag), s.
    pub neuromuscular_lag_s: f64,
    /// Standard deviation of the motor noise on the hand angle, rad.
    pub motor_noise_rad: f64,
    /// Correlation time of the motor noise, s.
    pub motor_noise_time_s: f64,
    /// How much of the aligning torque the driver anticipates (0 none, 1 all).
    pub torque_compensation: f64,
    /// How much of its own delays (reaction, arm lag, half a hold) the
    /// driver predicts the car's motion over before judging the error
    /// (0: judges the car where it is; 1: where it will be when the
    /// command acts). Experts predict; the novice hardly does.
    #[serde(default = "full_prediction")]
    pub prediction: f64,
    /// Share of its own delays (reaction, arm lag, half a hold) the driver
    /// feeds the planned curvature forward over ([`ANTICIPATION_SHARE`]
    /// for the experts).
    #[serde(default = "expert_anticipation")]
    pub anticipation_share: f64,
    /// How much of the car's response time m·v/(C_f + C_r) the driver
    /// steers ahead of ([`VEHICLE_RESPONSE_SHARE`] for the experts).
    #[serde(default = "expert_response")]
    pub response_share: f64,
    /// Grip stiffness, N·m/rad.
    pub grip_stiffness_nm_per_rad: f64,
    /// Grip damping, N·m·s/rad.
    pub grip_damping_nms_per_rad: f64,
}

fn full_prediction() -> f64 {
    1.0
}

fn expert_anticipation() -> f64 {
    ANTICIPATION_SHARE
}

fn expert_response() -> f64 {
    VEHICLE_RESPONSE_SHARE
}

/// Weight of the heading error in the previewed error: 1 is plain pure
/// pursuit (damping ratio 0.71 without delays). 1.4 (damping ≈ 1.0 before
/// the delays) was used until the experts had to keep to 0.1 m margins in
/// ISO 3888-2: on random 15–60 km/h profiles there, 20 trials each, d1–d4
/// drove 14/20/13/14 cone-free with 1.4 and 17/20/17/17 with 1.0, every
/// constant-speed cell and 50 generated courses clean with both
/// (docs/experts.md).
const HEADING_WEIGHT: f64 = 1.0;

/// Largest share of μ·g a driver steers for. The wheel angle it allows
/// goes through the same steady-state steering (wheelbase plus understeer)
/// as the command: capping at the wheelbase alone (as before) held the
/// wheel at 0.75 μg at 60 km/h, below the 0.8 μg a plan may use. Above 1
/// the front tyres saturate and more steering only scrubs, but a driver
/// that has fallen behind a plan at 0.8 μg needs the room to catch up for
/// a moment: with 0.95, ISO 3888-2 at a constant 60 km/h was 0/20 for every
/// expert, the wanted angle sitting at the cap through the lane change
/// while the car drifted 0.2 m outside its plan; with 1.2 it is 20/20
/// (docs/experts.md).
const STEER_LIMIT_SHARE: f64 = 1.2;

/// The time the car takes to turn a steering input into curvature, which
/// an experienced driver has learned to steer ahead of, as a share of the
/// lateral mode's time constant m·v/(C_f + C_r) of the bicycle model
/// (0.06 s at 30 km/h, 0.12 s at 60 km/h for the default car): it grows
/// with speed, and the share covers the hand's give as well. Measured on
/// ISO 3888-2 (20 trials per expert and cell): a fixed 0.05 s (the value
/// until then) left every expert behind its plan at 60 km/h; a fixed 0.1 s
/// turned d3 and d4 in too early at 30 km/h (0/20); with
/// [`ANTICIPATION_SHARE`] 0.6, a share of 1.4 (0.08 s at 30 km/h, 0.17 s
/// at 60) drives every constant-speed cell clean and the most random
/// profiles; 1.7 with 0.6, or 1.4 with 0.5, lose 60 km/h or the experts
/// as a guidance target at 45 km/h (docs/experts.md).
pub const VEHICLE_RESPONSE_SHARE: f64 = 1.4;

/// Speeds between which the driver's prediction takes in the car's yaw
/// rate, from none to all, m/s (15 and 30 km/h).
const YAW_PREDICTION_FROM_MPS: f64 = 15.0 / 3.6;
const YAW_PREDICTION_FULL_MPS: f64 = 30.0 / 3.6;

/// Share of its own delays (reaction, arm lag, half a hold) the driver
/// feeds the planned curvature forward over: the arm's lag is first order,
/// so a command is mostly in force before a full lag has passed, and
/// anticipating all of it steers early (measured: 0.8 against 1.0 on the
/// ISO 3888 courses, docs/experts.md). With the car's response anticipated
/// in proportion to speed ([`VEHICLE_RESPONSE_SHARE`]) the delays' share
/// fell to 0.6: on random 15–60 km/h profiles through ISO 3888-2 the
/// slower experts turned in early at 30–40 km/h and came back late
/// (0.24 m either side of the plan); 0.6 with 1.4 of the car's time
/// constant drove 38/38/39/37 of 40 there against 34/38/33/33 with 0.8
/// and 0.84, and 59/59/60/60 against 56/60/55/57 of 60 on seed 7, never
/// tuned on (docs/experts.md).
pub const ANTICIPATION_SHARE: f64 = 0.6;

/// A driver re-plans when the speed has grown by more than this factor
/// since its plan: the plan's curvature bound was for the slower speed. A
/// slower car can still drive a faster plan, so slowing down does not
/// re-plan.
const REPLAN_SPEED_FACTOR: f64 = 1.1;

/// The lowest speed a driver plans for, m/s (15 km/h, the bottom of the
/// speeds the courses are made for). A plan for a faster car is drivable
/// slower, and without the floor a car pulling away from rest (a pedal
/// session) re-planned at almost every tick of its first seconds — each
/// plan a QP of tens of milliseconds, on the live session's tick.
const MIN_PLAN_SPEED_MPS: f64 = 15.0 / 3.6;

/// The synthetic driver.
#[derive(Debug, Clone)]
pub struct HumanDriver {
    params: DriverParams,
    seed: u64,
    rng: ChaCha8Rng,
    path: SampledPath,
    /// The speed the current plan was made for, m/s (`None`: no plan yet).
    planned_for_mps: Option<f64>,
    /// Why the last plan failed, if it did (the driver then keeps the plan
    /// it had, or drives straight on if it had none).
    plan_error: Option<RouteError>,
    delay: VecDeque<f64>,
    held_rad: f64,
    ticks_since_correction: u32,
    hand_rad: f64,
    noise: OuNoise,
    intended_rad: f64,
    wanted_rad: f64,
    started: bool,
}

/// Which of a driver's angles a dataset labels its ticks with.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum LabelKind {
    /// The angle the driver's hand aims at: the wanted angle after the
    /// reaction delay, the intermittent hold and the arm's lag, plus the
    /// motor noise ([`HumanDriver::intended_angle_rad`]).
    #[default]
    Intended,
    /// The angle the driver judges right for the state it sees now, before
    /// any of the human limitations ([`HumanDriver::wanted_angle_rad`]): a
    /// function of the car's state and the driver's plan alone.
    Wanted,
}

impl LabelKind {
    /// This label of `driver`'s last tick, rad.
    pub fn of(self, driver: &HumanDriver) -> f64 {
        match self {
            Self::Intended => driver.intended_angle_rad(),
            Self::Wanted => driver.wanted_angle_rad(),
        }
    }
}

impl HumanDriver {
    /// A driver with its own RNG seeded by `seed`.
    pub fn new(params: DriverParams, seed: u64) -> Self {
        let noise = OuNoise::new(params.motor_noise_rad, params.motor_noise_time_s);
        Self {
            params,
            seed,
            rng: ChaCha8Rng::seed_from_u64(seed),
            path: SampledPath::default(),
            planned_for_mps: None,
            plan_error: None,
            delay: VecDeque::new(),
            held_rad: 0.0,
            ticks_since_correction: 0,
            hand_rad: 0.0,
            noise,
            intended_rad: 0.0,
            wanted_rad: 0.0,
            started: false,
        }
    }

    /// The driver's parameters.
    pub fn params(&self) -> &DriverParams {
        &self.params
    }

    /// The angle the driver meant to hold on the last tick (hand command
    /// without the aligning-torque compensation), rad.
    pub fn intended_angle_rad(&self) -> f64 {
        self.intended_rad
    }

    /// The angle the driver judged right on the last tick, from what it saw
    /// then, before delay, hold, lag and noise, rad.
    pub fn wanted_angle_rad(&self) -> f64 {
        self.wanted_rad
    }

    /// The path planned so far.
    pub fn path(&self) -> &SampledPath {
        &self.path
    }

    /// Why the driver's last plan failed, if it did.
    pub fn plan_error(&self) -> Option<&RouteError> {
        self.plan_error.as_ref()
    }

    /// Keep the plan current: plan the whole course at the first tick (the
    /// driver walked it beforehand) for the speed it is driven at; re-plan
    /// from where the plan has got to when the car has become faster than
    /// the plan was made for.
    fn plan(
        &mut self,
        course: &Course,
        plant: &PlantParams,
        car: &crate::sim::vehicle::VehicleState,
    ) {
        let speed = car.speed_mps.max(MIN_PLAN_SPEED_MPS);
        let from = match self.planned_for_mps {
            None => route::From {
                x_m: car.x_m,
                y_m: car.y_m,
                slope: car.heading_rad.tan(),
            },
            Some(v) if speed > v * REPLAN_SPEED_FACTOR => {
                let p = self.path.at(car.x_m);
                route::From {
                    x_m: car.x_m,
                    y_m: p.y_m,
                    slope: p.slope,
                }
            }
            Some(_) => return,
        };
        let first = self.planned_for_mps.is_none();
        self.planned_for_mps = Some(speed);
        match route::plan(course, &plant.vehicle, &self.params, from, speed) {
            Ok(path) => {
                self.path = path;
                self.plan_error = None;
            }
            Err(e) => {
                if first {
                    self.path = SampledPath::straight(car.y_m);
                }
                self.plan_error = Some(e);
            }
        }
    }

    /// The wheel angle the driver perceives as right now (before delay, hold, lag).
    ///
    /// Preview control on a predicted state: the driver first carries the
    /// car forward over `prediction` × its own delays (reaction, arm lag,
    /// half a hold) along its current course angle and path curvature —
    /// where the car will be when this command takes effect — then takes
    /// the lateral error the car would have `preview` metres further on if
    /// it kept that course angle, closed with the pure-pursuit curvature
    /// 2e/d², plus the plan's own curvature where the car will be once the
    /// car has responded (feedforward of the planned curvature). The
    /// curvature becomes a wheel angle through the steady-state steering
    /// of the car (wheelbase plus understeer).
    fn preview_angle_rad(&self, obs: &Observation<'_>) -> f64 {
        let car = &obs.state.car;
        let v = &obs.params.vehicle;
        let p = &self.params;
        let speed = car.speed_mps.max(0.5);
        let preview = (speed * p.preview_time_s).max(p.min_preview_m);
        let delays_s = p.reaction_delay_s + p.neuromuscular_lag_s + 0.5 * p.correction_interval_s;
        let ahead_m = speed * delays_s * p.prediction.clamp(0.0, 1.0);
        let course_angle = car.heading_rad + (car.lateral_velocity_mps / speed).atan();
        // The car's own curvature carries the prediction only at speed: slow,
        // the yaw rate is the wheel's angle at once (kinematic), and feeding
        // it back within the driver's delays made the wheel oscillate
        // (measured at 15 km/h, docs/experts.md).
        let yaw_weight = ((speed - YAW_PREDICTION_FROM_MPS)
            / (YAW_PREDICTION_FULL_MPS - YAW_PREDICTION_FROM_MPS))
            .clamp(0.0, 1.0);
        let car_curvature = yaw_weight * car.yaw_rate_radps / speed;
        let x_m = car.x_m + ahead_m * course_angle.cos();
        let y_m = car.y_m + ahead_m * course_angle.sin() + 0.5 * car_curvature * ahead_m * ahead_m;
        let angle = course_angle + car_curvature * ahead_m;
        let here = self.path.at(x_m);
        let error = (here.y_m - y_m) + HEADING_WEIGHT * preview * (here.slope.atan() - angle).tan();
        let response_s = p.response_share * v.mass_kg * speed
            / (v.cornering_stiffness_front_n_per_rad + v.cornering_stiffness_rear_n_per_rad);
        let anticipation_m = speed * (p.anticipation_share * delays_s + response_s);
        let feedforward = self.path.at(car.x_m + anticipation_m).curvature_per_m;
        let curvature = feedforward + 2.0 * error / (preview * preview);
        let steer_per_curvature =
            v.wheelbase_m() + v.understeer_gradient_rad_per_mps2() * speed * speed;
        let road_wheel = steer_per_curvature * curvature;
        let max_road = (v.friction_coeff * GRAVITY_MPS2 * STEER_LIMIT_SHARE / (speed * speed))
            * steer_per_curvature;
        road_wheel.clamp(-max_road.max(0.05), max_road.max(0.05)) * v.steering_ratio
    }

    /// One tick of the driver: the hand it puts on the wheel.
    pub fn act(&mut self, obs: &Observation<'_>) -> Hand {
        let car = &obs.state.car;
        self.plan(obs.course, obs.params, car);
        if !self.started {
            self.started = true;
            self.hand_rad = obs.state.wheel.angle_rad;
            self.held_rad = self.hand_rad;
        }
        let wanted = self.preview_angle_rad(obs);
        self.wanted_rad = wanted;
        let delay_ticks = (self.params.reaction_delay_s / TICK_DT_S).round().max(0.0) as usize;
        self.delay.push_back(wanted);
        let perceived = if self.delay.len() > delay_ticks {
            self.delay.pop_front().unwrap_or(wanted)
        } else {
            self.held_rad
        };
        let interval_ticks = (self.params.correction_interval_s / TICK_DT_S)
            .round()
            .max(1.0) as u32;
        self.ticks_since_correction += 1;
        if self.ticks_since_correction >= interval_ticks
            || (perceived - self.held_rad).abs() > self.params.correction_threshold_rad
        {
            self.held_rad = perceived;
            self.ticks_since_correction = 0;
        }
        let a = (-TICK_DT_S / self.params.neuromuscular_lag_s.max(1e-3)).exp();
        self.hand_rad = a * self.hand_rad + (1.0 - a) * self.held_rad;
        let noise = self.noise.step(TICK_DT_S, &mut self.rng);
        // Anticipate the aligning torque the wheel will push back with.
        let v = &obs.params.vehicle;
        let lateral_accel = car.speed_mps * car.speed_mps * self.hand_rad
            / v.steering_ratio
            / (v.wheelbase_m()
                + v.understeer_gradient_rad_per_mps2() * car.speed_mps * car.speed_mps);
        let front_force = v.mass_kg * lateral_accel * v.cg_to_rear_axle_m / v.wheelbase_m();
        let align = obs
            .params
            .wheel
            .align_torque_nm(front_force, v.steering_ratio);
        let compensation =
            self.params.torque_compensation * align / self.params.grip_stiffness_nm_per_rad;
        self.intended_rad = self.hand_rad + noise;
        Hand {
            target_angle_rad: self.intended_rad + compensation,
            stiffness_nm_per_rad: self.params.grip_stiffness_nm_per_rad,
            damping_nms_per_rad: self.params.grip_damping_nms_per_rad,
        }
    }
}

impl Expert for HumanDriver {
    fn name(&self) -> String {
        format!("synthetic:{}", self.params.name)
    }

    fn reset(&mut self) {
        *self = Self::new(self.params.clone(), self.seed);
    }

    fn desired_wheel_angle_rad(&mut self, obs: &Observation<'_>) -> Result<f64, ExpertError> {
        self.act(obs);
        Ok(self.intended_rad)
    }
}
