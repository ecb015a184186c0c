//! The messages of a recording (and of the live state stream): Rust structs
//! with serde and JSON Schema, the one source of truth for MCAP channel
//! schemas, the OpenAPI document and the web app's generated types.
//!
//! Units are SI and radians, named in every field.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::expert::SpeedRange;
use crate::expert::features::FEATURE_COUNT;
use crate::sim::plant::{PlantParams, PlantState};

/// Identifies the recording format; bumped on incompatible changes.
pub const RECORDING_FORMAT: &str = "drivecoach-recording/1";

/// Version of [`TickRecord`] written now. Version 1 (no `version` field)
/// held the wheel torques of the *previous* tick's last substep (the state
/// at the start of the tick); version 2 holds the torques this tick
/// produced, in its last substep. Readers accept both
/// ([`normalise_ticks`]).
pub const TICK_RECORD_VERSION: u32 = 2;

fn version_1() -> u32 {
    1
}

/// MCAP topics.
pub mod topics {
    /// Once, at the start: course, parameters, seed.
    pub const META: &str = "/drivecoach/meta";
    /// Every control tick.
    pub const TICK: &str = "/drivecoach/tick";
    /// Discrete events (cone hits, watchdog trips, …) as they happen.
    pub const EVENT: &str = "/drivecoach/event";
    /// Once, at the end: the run's metrics.
    pub const SUMMARY: &str = "/drivecoach/summary";
}

/// The car at the end of a tick.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct CarMsg {
    /// Centre of gravity along the course, m.
    pub x_m: f64,
    /// Centre of gravity across the course, m (left positive).
    pub y_m: f64,
    /// Heading from +x, counter-clockwise, rad.
    pub heading_rad: f64,
    /// Longitudinal speed, m/s.
    pub speed_mps: f64,
    /// Lateral velocity in the car frame, m/s.
    pub lateral_velocity_mps: f64,
    /// Yaw rate, rad/s.
    pub yaw_rate_radps: f64,
    /// Lateral acceleration, m/s².
    pub lateral_accel_mps2: f64,
    /// Road-wheel angle, rad.
    pub road_wheel_angle_rad: f64,
}

/// The steering wheel: angle and rate at the start of the tick, torques of
/// the tick's last substep (see [`TICK_RECORD_VERSION`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct WheelMsg {
    /// Angle, rad, positive = left.
    pub angle_rad: f64,
    /// Rate, rad/s.
    pub rate_radps: f64,
    /// Hand torque in the tick's last substep, N·m.
    pub hand_torque_nm: f64,
    /// Guidance (motor) torque in the tick's last substep, N·m.
    pub guidance_torque_nm: f64,
    /// Aligning torque felt at the wheel in the tick's last substep, N·m.
    pub align_torque_nm: f64,
}

/// What the driver's hands and feet did this tick.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize, JsonSchema)]
pub struct InputMsg {
    /// Commanded hand angle, rad; `None` = hands off (and always `None`
    /// with a physical wheel).
    pub hand_angle_rad: Option<f64>,
    /// A physical wheel's measured angle, rad; absent with the simulated
    /// wheel.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wheel_angle_rad: Option<f64>,
    /// Throttle in [0, 1] (pedal driving).
    pub throttle: f64,
    /// Brake in [0, 1].
    pub brake: f64,
    /// Target speed of the speed profile, m/s, when driving on a profile.
    pub speed_command_mps: Option<f64>,
}

/// Something that happened during a tick.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Event {
    /// A cone touched for the first time.
    ConeHit {
        /// Cone index in the course's cone list.
        cone: usize,
        /// The set it belongs to, if any.
        set: Option<usize>,
        /// Cone x, m.
        x_m: f64,
        /// Cone y, m.
        y_m: f64,
    },
    /// The footprint entered a cone set's area.
    SetEntered {
        /// Set index.
        set: usize,
    },
    /// The footprint left the road.
    OffRoad,
    /// The car crossed the finish line.
    Finished,
    /// A watchdog changed state (input stale, session paused, resumed).
    Watchdog {
        /// What happened.
        state: String,
    },
    /// A control command from the driver (start, pause, reset, finish).
    Control {
        /// The command.
        command: String,
    },
    /// The car's speed left the speeds the expert was trained on: its θd
    /// (and the guidance that follows it) is not validated until it is back.
    OutsideTrainedSpeed {
        /// The speed, m/s.
        speed_mps: f64,
        /// The trained speeds.
        range: SpeedRange,
    },
    /// The car's speed is back within the expert's trained speeds.
    InsideTrainedSpeed {
        /// The speed, m/s.
        speed_mps: f64,
    },
}

/// One control tick.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct TickRecord {
    /// Record version ([`TICK_RECORD_VERSION`]; absent = 1).
    #[serde(default = "version_1")]
    pub version: u32,
    /// Tick index since the start of the run.
    pub tick: u64,
    /// Seconds since the start (derived from the substep counter).
    pub time_s: f64,
    /// The car.
    pub car: CarMsg,
    /// The wheel.
    pub wheel: WheelMsg,
    /// The driver's input.
    pub input: InputMsg,
    /// The seven features, in `expert::features::FEATURE_NAMES` order.
    pub features: [f64; FEATURE_COUNT],
    /// The expert's desired wheel angle, rad (`None` when no expert runs).
    pub expert_angle_rad: Option<f64>,
    /// Guidance authority in [0, 1].
    pub authority: f64,
    /// Events of this tick.
    pub events: Vec<Event>,
}

impl TickRecord {
    /// Car and wheel of a tick: the state at its start (`s`), the torques
    /// of its last substep (`after`, the state at its end).
    pub fn state_parts(
        params: &PlantParams,
        s: &PlantState,
        after: &PlantState,
    ) -> (CarMsg, WheelMsg) {
        (
            CarMsg {
                x_m: s.car.x_m,
                y_m: s.car.y_m,
                heading_rad: s.car.heading_rad,
                speed_mps: s.car.speed_mps,
                lateral_velocity_mps: s.car.lateral_velocity_mps,
                yaw_rate_radps: s.car.yaw_rate_radps,
                lateral_accel_mps2: s.car.lateral_accel_mps2,
                road_wheel_angle_rad: params.road_wheel_angle_rad(s.wheel.angle_rad),
            },
            WheelMsg {
                angle_rad: s.wheel.angle_rad,
                rate_radps: s.wheel.rate_radps,
                hand_torque_nm: after.torques.hand_nm,
                guidance_torque_nm: after.torques.guidance_nm,
                align_torque_nm: after.torques.align_nm,
            },
        )
    }
}

/// Bring ticks of any version to the current one, in place. Version 1
/// recorded each tick's torques one tick late: tick k's torques are in
/// tick k+1. They are moved back; the last version-1 tick of a run keeps
/// its own (the torques of its end were never recorded). A reset (tick
/// counter back at 0) ends a run.
pub fn normalise_ticks(ticks: &mut [TickRecord]) {
    for k in 0..ticks.len() {
        if ticks[k].version >= TICK_RECORD_VERSION {
            continue;
        }
        let next = ticks
            .get(k + 1)
            .filter(|n| n.version < TICK_RECORD_VERSION && n.tick == ticks[k].tick + 1)
            .map(|n| {
                (
                    n.wheel.hand_torque_nm,
                    n.wheel.guidance_torque_nm,
                    n.wheel.align_torque_nm,
                )
            });
        if let Some((hand, guidance, align)) = next {
            let w = &mut ticks[k].wheel;
            (w.hand_torque_nm, w.guidance_torque_nm, w.align_torque_nm) = (hand, guidance, align);
        }
        ticks[k].version = TICK_RECORD_VERSION;
    }
}

/// The car's outline, for drawing (the server's own numbers).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct CarDims {
    /// Body length, m.
    pub length_m: f64,
    /// Body width, m.
    pub width_m: f64,
    /// Centre of gravity to front axle, m.
    pub cg_to_front_axle_m: f64,
    /// Centre of gravity to rear axle, m.
    pub cg_to_rear_axle_m: f64,
    /// Front bumper ahead of the front axle, m.
    pub front_overhang_m: f64,
}

/// What a client needs to draw a session: the course, every cone where the
/// server puts it (in the order of the `cone` index of `cone_hit` events),
/// and the car. Served with the session so that no client re-derives it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Geometry {
    /// The course (road, cone sets, gates, finish line).
    pub course: crate::sim::course::Course,
    /// Every cone, indexed like hit events.
    pub cones: Vec<crate::sim::course::Cone>,
    /// The car.
    pub car: CarDims,
}

impl Geometry {
    /// The geometry of `course` driven with `plant`.
    pub fn of(course: &crate::sim::course::Course, plant: &PlantParams) -> Self {
        let v = &plant.vehicle;
        Self {
            course: course.clone(),
            cones: course.cones(),
            car: CarDims {
                length_m: v.length_m,
                width_m: v.width_m,
                cg_to_front_axle_m: v.cg_to_front_axle_m,
                cg_to_rear_axle_m: v.cg_to_rear_axle_m,
                front_overhang_m: v.front_overhang_m,
            },
        }
    }
}

/// The start of a recording: everything needed to reproduce the run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct MetaRecord {
    /// [`RECORDING_FORMAT`].
    pub format: String,
    /// What kind of run: "dataset", "trainee", "autopilot", "demo".
    pub mode: String,
    /// The course (inline, so the recording is self-contained).
    pub course: crate::sim::course::Course,
    /// Physical parameters in force.
    pub plant: PlantParams,
    /// Seed of the run's randomness.
    pub seed: u64,
    /// Everything else in force (driver, speed profile, guidance…), free-form JSON.
    pub parameters: serde_json::Value,
    /// Wall-clock time of the run's start, ns since the Unix epoch: the
    /// recording's log times are this plus simulated time. Absent in
    /// recordings made before it (their log times start at 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wall_clock_start_ns: Option<u64>,
}

impl MetaRecord {
    /// This record for a run started at `ns` (wall clock, ns since the
    /// epoch).
    pub fn started_at(self, ns: u64) -> Self {
        Self {
            wall_clock_start_ns: Some(ns),
            ..self
        }
    }
}

/// The end of a recording: the run's metrics.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct SummaryRecord {
    /// The car crossed the finish line (on the road, in recordings with a
    /// `verdict`).
    pub completed: bool,
    /// Pass or fail, and why; absent in recordings made before verdicts
    /// (judge them again from their ticks).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub verdict: Option<crate::session::verdict::Verdict>,
    /// Hands-off time and guidance's share of the steering work; absent in
    /// older recordings.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub assistance: Option<crate::session::verdict::Assistance>,
    /// 0–100, following the verdict; absent in older recordings.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub score: Option<u32>,
    /// Control ticks run.
    pub ticks: u64,
    /// Duration, s.
    pub duration_s: f64,
    /// Distinct cones hit.
    pub cones_hit: u32,
    /// Set areas entered.
    pub sets_entered: u32,
    /// Ticks with the footprint off the road.
    pub off_road_ticks: u64,
    /// Speed range over the run, m/s.
    pub speed_min_mps: f64,
    /// Speed range over the run, m/s.
    pub speed_max_mps: f64,
    /// Largest |wheel angle|, rad.
    pub peak_wheel_angle_rad: f64,
    /// Largest |lateral acceleration|, m/s².
    pub peak_lateral_accel_mps2: f64,
    /// Further metrics by name.
    pub metrics: std::collections::BTreeMap<String, f64>,
}
