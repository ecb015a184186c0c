//! Foxglove's well-known messages in every recording, so that Foxglove's 3D
//! panel shows the course and the car with no setup:
//!
//! - `/foxglove/scene` (`foxglove.SceneUpdate`), once after the meta record:
//!   the road, its edges, every cone (a tapered cylinder, in the order of
//!   the course's cone list), the finish line, all in frame `course`
//!   (x along the course, y to the left, z up; metres), and the car's body
//!   in frame `car`, locked to it;
//! - `/foxglove/tf` (`foxglove.FrameTransform`), every tick: `course` →
//!   `car`, the centre of gravity and the heading;
//! - `/foxglove/path` (`foxglove.PosesInFrame`), once before the summary:
//!   the path driven, every third tick (10 Hz).
//!
//! The types below are the fields of those messages that we write, named as
//! in Foxglove's published schemas (the recording's tests validate the
//! messages against them), with our JSON Schema as the channel schema.
//! Timestamps are the recording's log times: the wall clock of the run's
//! start plus simulated time.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::session::messages::{CarDims, Geometry};

/// Topics.
pub mod topics {
    /// The scene (course and car body).
    pub const SCENE: &str = "/foxglove/scene";
    /// The car's frame in the course's.
    pub const TF: &str = "/foxglove/tf";
    /// The path driven.
    pub const PATH: &str = "/foxglove/path";
}

/// The course's frame.
pub const COURSE_FRAME: &str = "course";
/// The car's frame (origin at the centre of gravity, x forward).
pub const CAR_FRAME: &str = "car";
/// Ticks between two poses of the path.
pub const PATH_EVERY_TICKS: u64 = 3;

/// A time, seconds and nanoseconds since the Unix epoch.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Time {
    /// Whole seconds.
    pub sec: u32,
    /// Nanoseconds, [0, 1e9).
    pub nsec: u32,
}

impl Time {
    /// From nanoseconds since the epoch (saturating past 2106).
    pub fn from_nanos(ns: u64) -> Self {
        Self {
            sec: u32::try_from(ns / 1_000_000_000).unwrap_or(u32::MAX),
            nsec: (ns % 1_000_000_000) as u32,
        }
    }
}

/// A duration (zero = forever for a scene entity's lifetime).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Duration {
    /// Whole seconds.
    pub sec: i32,
    /// Nanoseconds.
    pub nsec: u32,
}

/// A vector or point, m.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Vector3 {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
}

/// A rotation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Quaternion {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
    /// w.
    pub w: f64,
}

impl Quaternion {
    /// A rotation by `yaw_rad` about +z.
    pub fn yaw(yaw_rad: f64) -> Self {
        let half = 0.5 * yaw_rad;
        Self {
            x: 0.0,
            y: 0.0,
            z: half.sin(),
            w: half.cos(),
        }
    }
}

/// A position and orientation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Pose {
    /// Position.
    pub position: Vector3,
    /// Orientation.
    pub orientation: Quaternion,
}

impl Pose {
    /// At (x, y, z), turned by `yaw_rad`.
    pub fn at(x: f64, y: f64, z: f64, yaw_rad: f64) -> Self {
        Self {
            position: Vector3 { x, y, z },
            orientation: Quaternion::yaw(yaw_rad),
        }
    }
}

/// RGBA in [0, 1].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Color {
    /// Red.
    pub r: f64,
    /// Green.
    pub g: f64,
    /// Blue.
    pub b: f64,
    /// Opacity.
    pub a: f64,
}

const ASPHALT: Color = Color {
    r: 0.28,
    g: 0.29,
    b: 0.31,
    a: 1.0,
};
const PAINT: Color = Color {
    r: 0.95,
    g: 0.95,
    b: 0.95,
    a: 1.0,
};
const CONE: Color = Color {
    r: 1.0,
    g: 0.45,
    b: 0.05,
    a: 1.0,
};
const BODY: Color = Color {
    r: 0.15,
    g: 0.4,
    b: 0.85,
    a: 0.9,
};

/// A box.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct CubePrimitive {
    /// Centre and orientation.
    pub pose: Pose,
    /// Size along each axis, m.
    pub size: Vector3,
    /// Colour.
    pub color: Color,
}

/// A cylinder or cone.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct CylinderPrimitive {
    /// Centre and orientation.
    pub pose: Pose,
    /// Bounding box size, m.
    pub size: Vector3,
    /// Scale of the bottom face's diameter.
    pub bottom_scale: f64,
    /// Scale of the top face's diameter.
    pub top_scale: f64,
    /// Colour.
    pub color: Color,
}

/// Lines through points.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct LinePrimitive {
    /// 0 = strip, 1 = loop, 2 = list of segments.
    #[serde(rename = "type")]
    pub kind: u8,
    /// Origin of the points.
    pub pose: Pose,
    /// Width, m.
    pub thickness: f64,
    /// Thickness in pixels rather than metres.
    pub scale_invariant: bool,
    /// The points.
    pub points: Vec<Vector3>,
    /// Colour of every point.
    pub color: Color,
    /// Per-point colours (none).
    pub colors: Vec<Color>,
    /// Indices into `points` (none: all in order).
    pub indices: Vec<u32>,
}

/// A key and a value.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct KeyValuePair {
    /// Key.
    pub key: String,
    /// Value.
    pub value: String,
}

/// One thing in the scene. The primitive kinds we do not draw are empty
/// lists (the schema requires them).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct SceneEntity {
    /// When.
    pub timestamp: Time,
    /// The frame its primitives are in.
    pub frame_id: String,
    /// Identifier (a later entity with the same id replaces it).
    pub id: String,
    /// Zero: until replaced.
    pub lifetime: Duration,
    /// Moves with its frame.
    pub frame_locked: bool,
    /// What it is.
    pub metadata: Vec<KeyValuePair>,
    /// Arrows (none).
    pub arrows: Vec<serde_json::Value>,
    /// Boxes.
    pub cubes: Vec<CubePrimitive>,
    /// Spheres (none).
    pub spheres: Vec<serde_json::Value>,
    /// Cylinders and cones.
    pub cylinders: Vec<CylinderPrimitive>,
    /// Lines.
    pub lines: Vec<LinePrimitive>,
    /// Triangles (none).
    pub triangles: Vec<serde_json::Value>,
    /// Texts (none).
    pub texts: Vec<serde_json::Value>,
    /// Models (none).
    pub models: Vec<serde_json::Value>,
}

impl SceneEntity {
    fn new(timestamp: Time, frame_id: &str, id: &str, what: &str) -> Self {
        Self {
            timestamp,
            frame_id: frame_id.to_owned(),
            id: id.to_owned(),
            lifetime: Duration::default(),
            frame_locked: frame_id != COURSE_FRAME,
            metadata: vec![KeyValuePair {
                key: "what".to_owned(),
                value: what.to_owned(),
            }],
            arrows: Vec::new(),
            cubes: Vec::new(),
            spheres: Vec::new(),
            cylinders: Vec::new(),
            lines: Vec::new(),
            triangles: Vec::new(),
            texts: Vec::new(),
            models: Vec::new(),
        }
    }
}

/// `foxglove.SceneUpdate`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct SceneUpdate {
    /// Entities removed (none).
    pub deletions: Vec<serde_json::Value>,
    /// Entities added or replaced.
    pub entities: Vec<SceneEntity>,
}

/// `foxglove.FrameTransform`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct FrameTransform {
    /// When.
    pub timestamp: Time,
    /// The parent frame.
    pub parent_frame_id: String,
    /// The child frame.
    pub child_frame_id: String,
    /// The child's origin in the parent, m.
    pub translation: Vector3,
    /// The child's orientation in the parent.
    pub rotation: Quaternion,
}

/// `foxglove.PosesInFrame`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct PosesInFrame {
    /// When.
    pub timestamp: Time,
    /// The frame of the poses.
    pub frame_id: String,
    /// The poses.
    pub poses: Vec<Pose>,
}

/// Height of a traffic cone, m.
pub const CONE_HEIGHT_M: f64 = 0.7;
/// Height of the car's body box, m.
pub const BODY_HEIGHT_M: f64 = 1.45;

fn segment(a: (f64, f64), b: (f64, f64), z: f64) -> [Vector3; 2] {
    [Vector3 { x: a.0, y: a.1, z }, Vector3 { x: b.0, y: b.1, z }]
}

fn lines(kind: u8, points: Vec<Vector3>, thickness: f64) -> LinePrimitive {
    LinePrimitive {
        kind,
        pose: Pose::at(0.0, 0.0, 0.0, 0.0),
        thickness,
        scale_invariant: false,
        points,
        color: PAINT,
        colors: Vec::new(),
        indices: Vec::new(),
    }
}

/// The car's body centre along its x axis from the centre of gravity, m.
pub fn body_centre_m(car: &CarDims) -> f64 {
    car.cg_to_front_axle_m + car.front_overhang_m - 0.5 * car.length_m
}

/// The scene of a run on `geometry` at `at_ns`.
pub fn scene(geometry: &Geometry, at_ns: u64) -> SceneUpdate {
    let t = Time::from_nanos(at_ns);
    let course = &geometry.course;
    let road = &course.road;
    let mut ground = SceneEntity::new(t, COURSE_FRAME, "road", "road");
    ground.cubes.push(CubePrimitive {
        pose: Pose::at(
            0.5 * (road.x_start_m + road.x_end_m),
            0.5 * (road.y_min_m + road.y_max_m),
            -0.01,
            0.0,
        ),
        size: Vector3 {
            x: road.x_end_m - road.x_start_m,
            y: road.y_max_m - road.y_min_m,
            z: 0.02,
        },
        color: ASPHALT,
    });
    let mut edges: Vec<Vector3> = Vec::new();
    for y in [road.y_min_m, road.y_max_m] {
        edges.extend(segment((road.x_start_m, y), (road.x_end_m, y), 0.01));
    }
    ground.lines.push(lines(2, edges, 0.12));
    let mut cones = SceneEntity::new(t, COURSE_FRAME, "cones", "cones, in the course's order");
    let diameter = 2.0 * course.cone_radius_m;
    cones.cylinders = geometry
        .cones
        .iter()
        .map(|c| CylinderPrimitive {
            pose: Pose::at(c.x_m, c.y_m, 0.5 * CONE_HEIGHT_M, 0.0),
            size: Vector3 {
                x: diameter,
                y: diameter,
                z: CONE_HEIGHT_M,
            },
            bottom_scale: 1.0,
            top_scale: 0.15,
            color: CONE,
        })
        .collect();
    let mut finish = SceneEntity::new(t, COURSE_FRAME, "finish", "finish line");
    finish.lines.push(lines(
        0,
        segment(
            (course.finish_x_m, road.y_min_m),
            (course.finish_x_m, road.y_max_m),
            0.02,
        )
        .to_vec(),
        0.4,
    ));
    let car = &geometry.car;
    let mut body = SceneEntity::new(t, CAR_FRAME, "car", "car body");
    body.cubes.push(CubePrimitive {
        pose: Pose::at(body_centre_m(car), 0.0, 0.5 * BODY_HEIGHT_M, 0.0),
        size: Vector3 {
            x: car.length_m,
            y: car.width_m,
            z: BODY_HEIGHT_M,
        },
        color: BODY,
    });
    SceneUpdate {
        deletions: Vec::new(),
        entities: vec![ground, cones, finish, body],
    }
}

/// The car's frame at `at_ns`, its centre of gravity at (x, y) heading
/// `heading_rad`.
pub fn car_transform(x_m: f64, y_m: f64, heading_rad: f64, at_ns: u64) -> FrameTransform {
    FrameTransform {
        timestamp: Time::from_nanos(at_ns),
        parent_frame_id: COURSE_FRAME.to_owned(),
        child_frame_id: CAR_FRAME.to_owned(),
        translation: Vector3 {
            x: x_m,
            y: y_m,
            z: 0.0,
        },
        rotation: Quaternion::yaw(heading_rad),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn times_and_rotations() {
        let t = Time::from_nanos(1_767_225_600_123_456_789);
        assert_eq!((t.sec, t.nsec), (1_767_225_600, 123_456_789));
        // A quarter turn left: (0, 0, sin 45°, cos 45°).
        let q = Quaternion::yaw(std::f64::consts::FRAC_PI_2);
        assert!((q.z - 0.5f64.sqrt()).abs() < 1e-15 && (q.w - 0.5f64.sqrt()).abs() < 1e-15);
    }
}
