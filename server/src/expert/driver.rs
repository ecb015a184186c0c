//! A human-like driver model: plans a path of polynomial lane changes past
//! the cone sets and tracks it with a preview controller seen through human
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
use super::path::{LaneChange, PlannedPath, Polynomial};
use super::{Expert, ExpertError, Observation};
use crate::sim::course::{Course, PassSide};
use crate::sim::plant::PlantParams;
use crate::sim::speed_profile::MAX_TRIAL_SPEED_MPS;
use crate::sim::time::TICK_DT_S;
use crate::sim::vehicle::GRAVITY_MPS2;
use crate::sim::wheel::Hand;

/// Everything that makes one driver steer differently from another.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DriverParams {
    /// Identifier ("d1" … "d4", "novice").
    pub name: String,
    /// Lane-change shape.
    pub shape: Polynomial,
    /// Aggression: at low speed the driver starts a lane change this much
    /// later than the course allows, m (shortening it); the delay shrinks
    /// linearly to zero at 60 km/h, where every driver uses all the room.
    pub start_delay_m: f64,
    /// The lane change ends this far before the front bumper reaches a set, m.
    pub lead_m: f64,
    /// Gap kept between the car's side and a set's edge when passing, m.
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
    /// Grip stiffness, N·m/rad.
    pub grip_stiffness_nm_per_rad: f64,
    /// Grip damping, N·m·s/rad.
    pub grip_damping_nms_per_rad: f64,
}

/// Weight of the heading error in the previewed error: 1 is plain pure
/// pursuit (damping ratio 0.71 without delays); 1.4 gives ≈ 1.0, which the
/// driver's own delays bring back to a lightly damped, human-looking response.
const HEADING_WEIGHT: f64 = 1.4;

/// Time the car takes to turn a steering input into lateral motion, which
/// an experienced driver has learned to steer ahead of, s.
const VEHICLE_RESPONSE_S: f64 = 0.25;

/// The lateral target for passing `set` given the driver's clearance.
fn pass_lane_y(course: &Course, set: usize, half_width_m: f64, clearance_m: f64) -> f64 {
    course
        .cone_sets
        .get(set)
        .map_or(course.start.y_m, |s| match s.pass {
            PassSide::Left => s.y_max_m + half_width_m + clearance_m + course.cone_radius_m,
            PassSide::Right => s.y_min_m - half_width_m - clearance_m - course.cone_radius_m,
        })
}

/// The synthetic driver.
#[derive(Debug, Clone)]
pub struct HumanDriver {
    params: DriverParams,
    seed: u64,
    rng: ChaCha8Rng,
    path: PlannedPath,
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
            path: PlannedPath::default(),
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
    pub fn path(&self) -> &PlannedPath {
        &self.path
    }

    /// How far ahead the driver's plan must be fixed: what the preview and
    /// the anticipation look at, m.
    fn commitment_m(&self, speed_mps: f64) -> f64 {
        let p = &self.params;
        (speed_mps * p.preview_time_s).max(p.min_preview_m)
            + speed_mps
                * (p.reaction_delay_s
                    + p.neuromuscular_lag_s
                    + p.correction_interval_s
                    + VEHICLE_RESPONSE_S)
    }

    /// Keep the plan current: the lane change for set 0 is planned at the
    /// start, the one for set i once the car is alongside set i − 1; until
    /// the car's look-ahead reaches a planned lane change, its length is
    /// re-fitted to the current speed (a driver who sped up starts earlier).
    fn plan(&mut self, course: &Course, plant: &PlantParams, x_m: f64, speed_mps: f64) {
        let commit_x = x_m + self.commitment_m(speed_mps);
        // A re-fit may not move the start behind what the driver already
        // looks at; a first plan may (the driver saw the course beforehand).
        let refit = self
            .path
            .changes
            .last()
            .is_some_and(|c| commit_x < c.x_start_m);
        if refit {
            self.path.changes.pop();
        }
        let v = &plant.vehicle;
        let i = self.path.changes.len();
        let Some(set) = course.cone_sets.get(i) else {
            return;
        };
        let window_start = match i.checked_sub(1).and_then(|p| course.cone_sets.get(p)) {
            Some(prev) if x_m < prev.x_start_m => return,
            Some(prev) => {
                prev.x_end_m + (v.length_m - v.front_bumper_ahead_m()) + course.cone_radius_m + 0.5
            }
            None => course.start.x_m + 5.0,
        };
        let half_width = v.width_m / 2.0;
        let y_from = self
            .path
            .changes
            .last()
            .map_or(course.start.y_m, |c| c.y_to_m);
        let y_to = pass_lane_y(course, i, half_width, self.params.clearance_m);
        let x_end =
            set.x_start_m - v.front_bumper_ahead_m() - course.cone_radius_m - self.params.lead_m;
        let slowness = (1.0 - speed_mps / MAX_TRIAL_SPEED_MPS).clamp(0.0, 1.0);
        let earliest = if refit {
            window_start.max(commit_x.min(x_end - 1.0))
        } else {
            window_start
        };
        let start = (window_start + self.params.start_delay_m * slowness).max(earliest);
        let length = (x_end - start).max(1.0);
        self.path.changes.push(LaneChange {
            x_start_m: x_end - length,
            x_end_m: x_end,
            y_from_m: y_from,
            y_to_m: y_to,
            shape: self.params.shape,
        });
    }

    /// The wheel angle the driver perceives as right now (before delay, hold, lag).
    ///
    /// Preview control: the lateral error the car would have `preview`
    /// metres ahead if it kept its course angle, closed with the pure-pursuit
    /// curvature 2e/d², plus the path's own curvature where the car will be
    /// once the driver's delays have passed (anticipation).
    fn preview_angle_rad(&self, obs: &Observation<'_>) -> f64 {
        let car = &obs.state.car;
        let v = &obs.params.vehicle;
        let speed = car.speed_mps.max(0.5);
        let preview = (speed * self.params.preview_time_s).max(self.params.min_preview_m);
        let here = self.path.at(car.x_m);
        let course_angle = car.heading_rad + (car.lateral_velocity_mps / speed).atan();
        let error = (here.y_m - car.y_m)
            + HEADING_WEIGHT * preview * (here.slope.atan() - course_angle).tan();
        let anticipation_m = speed
            * (self.params.reaction_delay_s
                + self.params.neuromuscular_lag_s
                + 0.5 * self.params.correction_interval_s
                + VEHICLE_RESPONSE_S);
        let feedforward = self.path.at(car.x_m + anticipation_m).curvature_per_m;
        let curvature = feedforward + 2.0 * error / (preview * preview);
        let road_wheel =
            (v.wheelbase_m() + v.understeer_gradient_rad_per_mps2() * speed * speed) * curvature;
        let max_road = (v.friction_coeff * GRAVITY_MPS2 * 0.8 / (speed * speed)) * v.wheelbase_m();
        road_wheel.clamp(-max_road.max(0.05), max_road.max(0.05)) * v.steering_ratio
    }

    /// One tick of the driver: the hand it puts on the wheel.
    pub fn act(&mut self, obs: &Observation<'_>) -> Hand {
        let car = &obs.state.car;
        self.plan(obs.course, obs.params, car.x_m, car.speed_mps);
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
