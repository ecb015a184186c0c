//! Courses as data: the road, the start pose, the cone sets the driver must
//! pass and the finish line, loaded from JSON files that follow a published
//! JSON Schema (`drivecoach course schema`).
//!
//! A *cone set* is the paper's obstacle: a rectangular area (x range × y range)
//! lined with cones that the car must not touch or enter; `pass` says on which
//! side the car goes by. The features (`expert::features`) refer to cone sets.
//! `boundary_cones` are extra rows of cones (lane edges of the ISO 3888 lane
//! changes) that count as hits but carry no feature meaning.
//!
//! This module owns the course model and its validation; it must not know
//! about vehicles beyond the footprint passed to the collision checks.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// Which side of a cone set the car must pass on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum PassSide {
    /// Pass at larger y than the set (to its left, looking along +x).
    Left,
    /// Pass at smaller y than the set (to its right).
    Right,
}

/// The drivable area: an axis-aligned strip of road.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Road {
    /// Start of the road along the course axis, metres.
    pub x_start_m: f64,
    /// End of the road, metres.
    pub x_end_m: f64,
    /// Right road edge (smaller y), metres.
    pub y_min_m: f64,
    /// Left road edge (larger y), metres.
    pub y_max_m: f64,
}

/// Where and how the car starts.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct StartPose {
    /// Position of the car's reference point (centre of gravity) along x, metres.
    pub x_m: f64,
    /// Lateral position, metres.
    pub y_m: f64,
    /// Heading from +x, counter-clockwise positive, radians.
    #[serde(default)]
    pub heading_rad: f64,
}

/// One obstacle of the slalom: an area lined with cones.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ConeSet {
    /// Human-readable name, e.g. "set 1".
    pub name: String,
    /// Entry edge of the area, metres.
    pub x_start_m: f64,
    /// Exit edge of the area, metres (> `x_start_m`).
    pub x_end_m: f64,
    /// Right edge of the area, metres.
    pub y_min_m: f64,
    /// Left edge of the area, metres (≥ `y_min_m`; equal means a single row).
    pub y_max_m: f64,
    /// The side the car passes on.
    pub pass: PassSide,
    /// Spacing of the cones along the area's perimeter, metres.
    #[serde(default = "default_cone_spacing_m")]
    pub cone_spacing_m: f64,
}

/// A straight row of cones from one point to another (lane edges).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ConeRow {
    /// First cone, x in metres.
    pub x_start_m: f64,
    /// First cone, y in metres.
    pub y_start_m: f64,
    /// Last cone, x in metres.
    pub x_end_m: f64,
    /// Last cone, y in metres.
    pub y_end_m: f64,
    /// Number of cones in the row (≥ 2), evenly spaced, ends included.
    pub count: u32,
}

/// A whole course file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Course {
    /// Short identifier, e.g. "slalom".
    pub name: String,
    /// What the course is and where its dimensions come from.
    #[serde(default)]
    pub description: String,
    /// The drivable strip.
    pub road: Road,
    /// Start pose of the car.
    pub start: StartPose,
    /// Crossing this x with the car's reference point completes the course.
    pub finish_x_m: f64,
    /// Cone radius at the base, metres.
    #[serde(default = "default_cone_radius_m")]
    pub cone_radius_m: f64,
    /// The obstacles, in order along x.
    pub cone_sets: Vec<ConeSet>,
    /// Extra rows of cones that mark lane edges.
    #[serde(default)]
    pub boundary_cones: Vec<ConeRow>,
}

fn default_cone_spacing_m() -> f64 {
    2.5
}

fn default_cone_radius_m() -> f64 {
    0.15
}
