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
//! Loading ([`Course::from_json_str`], [`Course::load`]) always validates: a
//! `Course` obtained from them is internally consistent (finite numbers, sets
//! in x order inside the road with room to pass, start before and finish
//! after the sets), so consumers need no defensive checks. A course built in
//! code should go through [`Course::validate`] before use.
//!
//! This module owns the course model and its validation; it must not know
//! about vehicles beyond the footprint passed to the collision checks
//! (`sim::collision`), and it does no I/O except in [`Course::load`].

use std::path::Path;

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// Narrowest lateral room, metres, that a cone set may leave on its pass side
/// (between the set's cones and the road edge or the nearest boundary cone).
///
/// Why 2.0 m: the default car is 1.8 m wide (DESIGN.md), so 2.0 m leaves it
/// 0.1 m each side, which is already tighter than any ISO 3888 lane for that
/// car (the narrowest, 1.1 · 1.8 + 0.25 = 2.23 m). A narrower gap is a typo,
/// not a hard course.
pub const MIN_GAP_M: f64 = 2.0;

/// Most cones a course may have in total.
///
/// Why: a course with more is almost surely a spacing typo (0.0025 instead of
/// 2.5), and the bound caps the memory of [`Course::cones`] and the per-tick
/// work of the hit tracker, which run for hundreds of sessions at once.
pub const MAX_CONES: usize = 10_000;

/// Relative slack when dividing a side into cone intervals, so that a side
/// that is an exact multiple of the spacing (20 m / 2.5 m) is not given an
/// extra interval by floating-point rounding.
const SPACING_SLACK: f64 = 1e-9;

/// `courses/slalom.json`, the default course, embedded at compile time.
pub const SLALOM_JSON: &str = include_str!("../../../../courses/slalom.json");

/// The shipped courses, embedded in the binary: `(name, JSON text)`.
/// The first one is the default.
pub const BUILTIN_COURSES: [(&str, &str); 3] = [
    ("slalom", SLALOM_JSON),
    (
        "iso3888-1",
        include_str!("../../../../courses/iso3888-1.json"),
    ),
    (
        "iso3888-2",
        include_str!("../../../../courses/iso3888-2.json"),
    ),
];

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
    #[schemars(length(min = 1))]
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
    /// Largest spacing of the cones along the area's perimeter, metres (> 0).
    /// Each side is split into the fewest equal intervals no longer than this,
    /// so corners always carry a cone.
    #[serde(default = "default_cone_spacing_m")]
    #[schemars(extend("exclusiveMinimum" = 0.0))]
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
    #[schemars(range(min = 2))]
    #[serde(deserialize_with = "crate::wire::whole_u32")]
    pub count: u32,
}

/// A whole course file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Course {
    /// Short identifier, e.g. "slalom".
    #[schemars(length(min = 1))]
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
    /// Cone radius at the base, metres (> 0).
    #[serde(default = "default_cone_radius_m")]
    #[schemars(extend("exclusiveMinimum" = 0.0))]
    pub cone_radius_m: f64,
    /// The obstacles, in strictly increasing x order (at least one).
    #[schemars(length(min = 1))]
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

/// One cone on the ground.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Cone {
    /// Position along the course, metres.
    pub x_m: f64,
    /// Lateral position, metres.
    pub y_m: f64,
    /// Index into `Course::cone_sets` of the set the cone lines, or `None`
    /// for a boundary cone.
    pub set: Option<usize>,
}

/// JSON Schema of a course file (draft 2020-12, generated from the Rust types).
pub fn course_schema() -> serde_json::Value {
    let mut schema = schemars::schema_for!(Course);
    schema.insert(
        "$id".to_owned(),
        serde_json::Value::from("urn:drivecoach:schema:course:1"),
    );
    schema.insert(
        "title".to_owned(),
        serde_json::Value::from("drivecoach course"),
    );
    schema.to_value()
}

/// Number of equal intervals no longer than `spacing` that cover `len`
/// (0 for a degenerate side). Saturates for absurd inputs.
fn intervals(len: f64, spacing: f64) -> usize {
    if len <= 0.0 {
        return 0;
    }
    let n = (len / spacing * (1.0 - SPACING_SLACK)).ceil().max(1.0);
    // `as` saturates on overflow and maps NaN to 0; validation rejects both.
    n as usize
}

/// Point `i` of `n` equal intervals from `a` to `b`, exactly `b` at the end.
fn lerp_step(a: f64, b: f64, i: usize, n: usize) -> f64 {
    if i >= n {
        b
    } else {
        a + (b - a) * (i as f64 / n as f64)
    }
}

impl Road {
    /// True if the point lies on the road (edges included).
    pub fn contains_point(&self, x_m: f64, y_m: f64) -> bool {
        (self.x_start_m..=self.x_end_m).contains(&x_m)
            && (self.y_min_m..=self.y_max_m).contains(&y_m)
    }
}

impl ConeSet {
    /// True if the point lies in the set's area (edges included).
    pub fn contains_point(&self, x_m: f64, y_m: f64) -> bool {
        (self.x_start_m..=self.x_end_m).contains(&x_m)
            && (self.y_min_m..=self.y_max_m).contains(&y_m)
    }

    fn intervals_xy(&self) -> (usize, usize) {
        (
            intervals(self.x_end_m - self.x_start_m, self.cone_spacing_m),
            intervals(self.y_max_m - self.y_min_m, self.cone_spacing_m),
        )
    }

    /// Number of perimeter cones (corners once each; a single row if
    /// `y_min_m == y_max_m`).
    pub fn cone_count(&self) -> usize {
        let (nx, ny) = self.intervals_xy();
        if ny == 0 {
            nx.saturating_add(1)
        } else {
            nx.saturating_add(ny).saturating_mul(2)
        }
    }

    /// Perimeter cone positions `(x_m, y_m)`: the right edge (y_min) from
    /// entry to exit, the left edge (y_max), then the inner cones of the entry
    /// and exit edges. Each side gets the fewest equal intervals no longer
    /// than `cone_spacing_m`; every corner carries exactly one cone.
    pub fn cone_positions(&self) -> impl Iterator<Item = (f64, f64)> + '_ {
        let (nx, ny) = self.intervals_xy();
        let along = move |y: f64| {
            (0..=nx).map(move |i| (lerp_step(self.x_start_m, self.x_end_m, i, nx), y))
        };
        let left_edge = along(self.y_max_m).filter(move |_| ny > 0);
        let ends = (1..ny).flat_map(move |j| {
            let y = lerp_step(self.y_min_m, self.y_max_m, j, ny);
            [(self.x_start_m, y), (self.x_end_m, y)]
        });
        along(self.y_min_m).chain(left_edge).chain(ends)
    }
}

impl ConeRow {
    /// Cone positions `(x_m, y_m)` from the first to the last, evenly spaced.
    pub fn cone_positions(&self) -> impl Iterator<Item = (f64, f64)> + '_ {
        let n = (self.count as usize).saturating_sub(1);
        (0..self.count as usize).map(move |i| {
            (
                lerp_step(self.x_start_m, self.x_end_m, i, n),
                lerp_step(self.y_start_m, self.y_end_m, i, n),
            )
        })
    }
}

impl Course {
    /// Parses and validates a course from JSON text.
    pub fn from_json_str(json: &str) -> Result<Course, CourseError> {
        Self::parse(json, None)
    }

    /// Reads, parses and validates a course file.
    pub fn load(path: impl AsRef<Path>) -> Result<Course, CourseError> {
        let path = path.as_ref();
        let json = std::fs::read_to_string(path).map_err(|source| CourseError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::parse(&json, Some(path))
    }

    /// The paper-style slalom shipped in `courses/slalom.json`, embedded at
    /// compile time. Fails only if that file is broken, which the unit test
    /// `shipped_courses_validate` rules out.
    pub fn default_slalom() -> Result<Course, CourseError> {
        Self::from_json_str(SLALOM_JSON)
    }

    /// One of the [`BUILTIN_COURSES`] by name (`"slalom"`, `"iso3888-1"`,
    /// `"iso3888-2"`), or `None` for an unknown name.
    pub fn builtin(name: &str) -> Option<Result<Course, CourseError>> {
        BUILTIN_COURSES
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(_, json)| Self::from_json_str(json))
    }

    fn parse(json: &str, file: Option<&Path>) -> Result<Course, CourseError> {
        let course: Course = serde_json::from_str(json).map_err(|e| json_error(&e, file))?;
        let issues = course.issues();
        if issues.is_empty() {
            Ok(course)
        } else {
            Err(CourseError::Invalid {
                file: file.map(Path::to_path_buf),
                issues,
            })
        }
    }

    /// Checks the course; `Err(CourseError::Invalid)` lists every problem.
    pub fn validate(&self) -> Result<(), CourseError> {
        let issues = self.issues();
        if issues.is_empty() {
            Ok(())
        } else {
            Err(CourseError::Invalid { file: None, issues })
        }
    }

    /// Every validation problem of the course, empty if it is valid.
    ///
    /// Checked in two passes: first each field on its own (finite, positive,
    /// ordered ranges, counts); only if that passes, the relations between
    /// fields (inside the road, set order and gaps, room to pass, start and
    /// finish), which are meaningless on broken numbers.
    pub fn issues(&self) -> Vec<Issue> {
        let mut v = Validator::default();
        self.check_fields(&mut v);
        if v.issues.is_empty() {
            self.check_relations(&mut v);
        }
        v.issues
    }

    /// Total number of cones ([`Course::cones`]`.len()`), without allocating.
    pub fn cone_count(&self) -> usize {
        let sets = self.cone_sets.iter().map(ConeSet::cone_count);
        let rows = self.boundary_cones.iter().map(|r| r.count as usize);
        sets.chain(rows).fold(0, usize::saturating_add)
    }

    /// Every cone: the perimeter cones of each set in set order (see
    /// [`ConeSet::cone_positions`]), then the boundary rows in file order.
    /// Indices into this list identify cones in hit events.
    pub fn cones(&self) -> Vec<Cone> {
        let mut cones = Vec::with_capacity(self.cone_count().min(MAX_CONES));
        for (i, set) in self.cone_sets.iter().enumerate() {
            cones.extend(set.cone_positions().map(|(x_m, y_m)| Cone {
                x_m,
                y_m,
                set: Some(i),
            }));
        }
        for row in &self.boundary_cones {
            cones.extend(row.cone_positions().map(|(x_m, y_m)| Cone {
                x_m,
                y_m,
                set: None,
            }));
        }
        cones
    }

    fn check_fields(&self, v: &mut Validator) {
        if self.name.trim().is_empty() {
            v.push("name", Problem::Empty);
        }
        let r = &self.road;
        v.finite("road.x_start_m", r.x_start_m);
        v.finite("road.x_end_m", r.x_end_m);
        v.greater("road.x_end_m", r.x_end_m, r.x_start_m, "road.x_start_m");
        v.finite("road.y_min_m", r.y_min_m);
        v.finite("road.y_max_m", r.y_max_m);
        v.greater("road.y_max_m", r.y_max_m, r.y_min_m, "road.y_min_m");
        v.finite("start.x_m", self.start.x_m);
        v.finite("start.y_m", self.start.y_m);
        v.finite("start.heading_rad", self.start.heading_rad);
        v.finite("finish_x_m", self.finish_x_m);
        v.positive("cone_radius_m", self.cone_radius_m);
        if self.cone_sets.is_empty() {
            // Features and scoring refer to cone sets; a course without one
            // has nothing to train.
            v.push("cone_sets", Problem::Empty);
        }
        for (i, s) in self.cone_sets.iter().enumerate() {
            let f = |name: &str| format!("cone_sets[{i}].{name}");
            if s.name.trim().is_empty() {
                v.push(f("name"), Problem::Empty);
            }
            v.finite(&f("x_start_m"), s.x_start_m);
            v.finite(&f("x_end_m"), s.x_end_m);
            v.greater(&f("x_end_m"), s.x_end_m, s.x_start_m, &f("x_start_m"));
            v.finite(&f("y_min_m"), s.y_min_m);
            v.finite(&f("y_max_m"), s.y_max_m);
            if s.y_max_m < s.y_min_m {
                v.push(
                    f("y_max_m"),
                    Problem::Less {
                        value: s.y_max_m,
                        bound: s.y_min_m,
                        than: f("y_min_m"),
                    },
                );
            }
            v.positive(&f("cone_spacing_m"), s.cone_spacing_m);
        }
        for (i, row) in self.boundary_cones.iter().enumerate() {
            let f = |name: &str| format!("boundary_cones[{i}].{name}");
            v.finite(&f("x_start_m"), row.x_start_m);
            v.finite(&f("y_start_m"), row.y_start_m);
            v.finite(&f("x_end_m"), row.x_end_m);
            v.finite(&f("y_end_m"), row.y_end_m);
            if row.count < 2 {
                v.push(f("count"), Problem::TooFewCones { count: row.count });
            }
            if row.x_start_m == row.x_end_m && row.y_start_m == row.y_end_m {
                v.push(format!("boundary_cones[{i}]"), Problem::ZeroLength);
            }
        }
    }

    fn check_relations(&self, v: &mut Validator) {
        let road = &self.road;
        let r = self.cone_radius_m;
        let (x_lo, x_hi) = (road.x_start_m + r, road.x_end_m - r);
        let (y_lo, y_hi) = (road.y_min_m + r, road.y_max_m - r);
        let mut total = 0usize;
        for (i, s) in self.cone_sets.iter().enumerate() {
            let f = |name: &str| format!("cone_sets[{i}].{name}");
            v.within(&f("x_start_m"), s.x_start_m, x_lo, x_hi);
            v.within(&f("x_end_m"), s.x_end_m, x_lo, x_hi);
            v.within(&f("y_min_m"), s.y_min_m, y_lo, y_hi);
            v.within(&f("y_max_m"), s.y_max_m, y_lo, y_hi);
            if let Some(prev) = i.checked_sub(1).and_then(|p| self.cone_sets.get(p)) {
                let min_gap_m = 2.0 * r;
                if s.x_start_m <= prev.x_end_m + min_gap_m {
                    v.push(
                        f("x_start_m"),
                        Problem::Overlap {
                            value: s.x_start_m,
                            previous: i - 1,
                            previous_end_m: prev.x_end_m,
                            min_gap_m,
                        },
                    );
                }
            }
            let gap_m = self.pass_gap_m(s);
            if gap_m < MIN_GAP_M {
                v.push(
                    f("pass"),
                    Problem::NoRoomToPass {
                        side: s.pass,
                        gap_m,
                        min_gap_m: MIN_GAP_M,
                    },
                );
            }
            total = v.count_cones(&f("cone_spacing_m"), total, s.cone_count());
        }
        for (i, row) in self.boundary_cones.iter().enumerate() {
            let f = |name: &str| format!("boundary_cones[{i}].{name}");
            v.within(&f("x_start_m"), row.x_start_m, x_lo, x_hi);
            v.within(&f("y_start_m"), row.y_start_m, y_lo, y_hi);
            v.within(&f("x_end_m"), row.x_end_m, x_lo, x_hi);
            v.within(&f("y_end_m"), row.y_end_m, y_lo, y_hi);
            total = v.count_cones(&f("count"), total, row.count as usize);
        }
        let start = &self.start;
        v.within("start.x_m", start.x_m, road.x_start_m, road.x_end_m);
        v.within("start.y_m", start.y_m, road.y_min_m, road.y_max_m);
        if let Some(set) = self
            .cone_sets
            .iter()
            .position(|s| s.contains_point(start.x_m, start.y_m))
        {
            v.push("start", Problem::InsideConeSet { set });
        } else if let Some(first) = self.cone_sets.first() {
            // Features look ahead to the next set; starting past one would
            // leave it behind the car before the run begins.
            if start.x_m >= first.x_start_m {
                v.push(
                    "start.x_m",
                    Problem::NotLess {
                        value: start.x_m,
                        bound: first.x_start_m,
                        than: "cone_sets[0].x_start_m".to_owned(),
                    },
                );
            }
        }
        if let Some(last) = self.cone_sets.last() {
            let n = self.cone_sets.len() - 1;
            v.greater(
                "finish_x_m",
                self.finish_x_m,
                last.x_end_m,
                &format!("cone_sets[{n}].x_end_m"),
            );
        }
        v.within("finish_x_m", self.finish_x_m, road.x_start_m, road.x_end_m);
    }

    /// Free lateral room on the pass side of `set`, metres: from the outer
    /// edge of the set's cones to the road edge or to the nearest boundary
    /// cone (its near edge) alongside the set, whichever is closer.
    fn pass_gap_m(&self, set: &ConeSet) -> f64 {
        let r = self.cone_radius_m;
        let alongside = |x: f64| (set.x_start_m - r..=set.x_end_m + r).contains(&x);
        let rows = self.boundary_cones.iter().flat_map(ConeRow::cone_positions);
        match set.pass {
            PassSide::Left => {
                let limit = rows
                    .filter(|&(x, y)| alongside(x) && y > set.y_max_m)
                    .map(|(_, y)| y - r)
                    .fold(self.road.y_max_m, f64::min);
                limit - (set.y_max_m + r)
            }
            PassSide::Right => {
                let limit = rows
                    .filter(|&(x, y)| alongside(x) && y < set.y_min_m)
                    .map(|(_, y)| y + r)
                    .fold(self.road.y_min_m, f64::max);
                (set.y_min_m - r) - limit
            }
        }
    }
}

mod error;
pub mod generate;
mod validate;

use error::json_error;
pub use error::{CourseError, Issue, Problem};
use validate::Validator;

#[cfg(test)]
mod tests;
