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

use std::fmt;
use std::path::{Path, PathBuf};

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
pub const SLALOM_JSON: &str = include_str!("../../../courses/slalom.json");

/// The shipped courses, embedded in the binary: `(name, JSON text)`.
/// The first one is the default.
pub const BUILTIN_COURSES: [(&str, &str); 3] = [
    ("slalom", SLALOM_JSON),
    ("iso3888-1", include_str!("../../../courses/iso3888-1.json")),
    ("iso3888-2", include_str!("../../../courses/iso3888-2.json")),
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

/// What is wrong with one field of a course.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Problem {
    /// NaN or infinite number.
    #[error("must be a finite number, got {value}")]
    NotFinite {
        /// The offending value.
        value: f64,
    },
    /// Zero or negative where only a positive number makes sense.
    #[error("must be positive, got {value}")]
    NotPositive {
        /// The offending value.
        value: f64,
    },
    /// Empty string or list.
    #[error("must not be empty")]
    Empty,
    /// Must be strictly greater than another quantity.
    #[error("must be greater than {than} = {bound}, got {value}")]
    NotGreater {
        /// The offending value.
        value: f64,
        /// The value it must exceed.
        bound: f64,
        /// What `bound` is (a field path or a description).
        than: String,
    },
    /// Must not be less than another quantity.
    #[error("must be at least {than} = {bound}, got {value}")]
    Less {
        /// The offending value.
        value: f64,
        /// The value it must reach.
        bound: f64,
        /// What `bound` is.
        than: String,
    },
    /// Must be strictly less than another quantity.
    #[error("must be less than {than} = {bound}, got {value}")]
    NotLess {
        /// The offending value.
        value: f64,
        /// The value it must stay below.
        bound: f64,
        /// What `bound` is.
        than: String,
    },
    /// A coordinate (of a cone, allowing for its radius, or of a point) is
    /// outside the road.
    #[error("must lie on the road, within [{min_m}, {max_m}] m, got {value}")]
    OutsideRoad {
        /// The offending coordinate.
        value: f64,
        /// Smallest allowed value (road edge, plus cone radius for cones).
        min_m: f64,
        /// Largest allowed value.
        max_m: f64,
    },
    /// A cone row with fewer than two cones.
    #[error("must be at least 2 (a row has a first and a last cone), got {count}")]
    TooFewCones {
        /// The offending count.
        count: u32,
    },
    /// A cone row whose first and last cone coincide.
    #[error("row has zero length: first and last cone are at the same point")]
    ZeroLength,
    /// Two cone sets too close along x (or out of order).
    #[error(
        "must start after cone_sets[{previous}] ends ({previous_end_m} m) plus two cone radii \
         ({min_gap_m} m), so sets keep increasing x order with a gap; got {value}"
    )]
    Overlap {
        /// The offending `x_start_m`.
        value: f64,
        /// Index of the set before.
        previous: usize,
        /// Its `x_end_m`.
        previous_end_m: f64,
        /// Required gap, metres.
        min_gap_m: f64,
    },
    /// The pass side leaves too little room for a car.
    #[error(
        "passing on the {side:?} side leaves {gap_m:.3} m between the set's cones and the road \
         edge or nearest boundary cone, less than the {min_gap_m} m a car needs"
    )]
    NoRoomToPass {
        /// The side the set says to pass on.
        side: PassSide,
        /// Free lateral room on that side, metres.
        gap_m: f64,
        /// [`MIN_GAP_M`].
        min_gap_m: f64,
    },
    /// The start position lies inside a cone set's area.
    #[error("lies inside the area of cone_sets[{set}]")]
    InsideConeSet {
        /// Index of the set.
        set: usize,
    },
    /// More cones than [`MAX_CONES`].
    #[error("brings the course to {count} cones, more than the limit of {max}")]
    TooManyCones {
        /// Cones counted so far.
        count: usize,
        /// [`MAX_CONES`].
        max: usize,
    },
}

/// One validation failure: the field path (`cone_sets[1].x_end_m`) and why.
#[derive(Debug, Clone, PartialEq)]
pub struct Issue {
    /// Path of the offending field in the course JSON, e.g. `cone_sets[1].x_end_m`.
    pub field: String,
    /// What is wrong with it.
    pub problem: Problem,
}

impl fmt::Display for Issue {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.field, self.problem)
    }
}

/// Why a course could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum CourseError {
    /// The file could not be read.
    #[error("cannot read course file {}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// Not JSON, or JSON that does not fit the course schema (missing or
    /// unknown field, wrong type). `message` names the field.
    #[error("{}invalid course JSON at line {line}, column {column}: {message}", file_prefix(.file.as_deref()))]
    Json {
        /// The file, when loaded from one.
        file: Option<PathBuf>,
        /// 1-based line of the error.
        line: usize,
        /// 1-based column of the error.
        column: usize,
        /// Syntax, data (schema) or unexpected end of input.
        category: serde_json::error::Category,
        /// serde_json's description without the position, e.g.
        /// ``unknown field `foo`, expected one of …``.
        message: String,
    },
    /// Well-formed JSON describing an impossible course.
    #[error("{}invalid course ({} problem{}): {}", file_prefix(.file.as_deref()), .issues.len(), plural(.issues.len()), join_issues(.issues))]
    Invalid {
        /// The file, when loaded from one.
        file: Option<PathBuf>,
        /// Every problem found, in field order.
        issues: Vec<Issue>,
    },
}

fn file_prefix(file: Option<&Path>) -> String {
    file.map(|p| format!("{}: ", p.display()))
        .unwrap_or_default()
}

fn plural(n: usize) -> &'static str {
    if n == 1 { "" } else { "s" }
}

fn join_issues(issues: &[Issue]) -> String {
    issues
        .iter()
        .map(Issue::to_string)
        .collect::<Vec<_>>()
        .join("; ")
}

fn json_error(err: &serde_json::Error, file: Option<&Path>) -> CourseError {
    let full = err.to_string();
    let suffix = format!(" at line {} column {}", err.line(), err.column());
    let message = full.strip_suffix(&suffix).unwrap_or(&full).to_owned();
    CourseError::Json {
        file: file.map(Path::to_path_buf),
        line: err.line(),
        column: err.column(),
        category: err.classify(),
        message,
    }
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

/// Collects issues; the helpers push one when a check fails.
#[derive(Default)]
struct Validator {
    issues: Vec<Issue>,
}

impl Validator {
    fn push(&mut self, field: impl Into<String>, problem: Problem) {
        self.issues.push(Issue {
            field: field.into(),
            problem,
        });
    }

    fn finite(&mut self, field: &str, value: f64) {
        if !value.is_finite() {
            self.push(field, Problem::NotFinite { value });
        }
    }

    fn positive(&mut self, field: &str, value: f64) {
        if !value.is_finite() {
            self.push(field, Problem::NotFinite { value });
        } else if value <= 0.0 {
            self.push(field, Problem::NotPositive { value });
        }
    }

    /// `value > bound`; skipped when either is not finite (reported already).
    fn greater(&mut self, field: &str, value: f64, bound: f64, than: &str) {
        if value.is_finite() && bound.is_finite() && value <= bound {
            self.push(
                field,
                Problem::NotGreater {
                    value,
                    bound,
                    than: than.to_owned(),
                },
            );
        }
    }

    fn within(&mut self, field: &str, value: f64, min_m: f64, max_m: f64) {
        if !(min_m..=max_m).contains(&value) {
            self.push(
                field,
                Problem::OutsideRoad {
                    value,
                    min_m,
                    max_m,
                },
            );
        }
    }

    /// Adds `count` to the running total and reports the field that pushes
    /// the total past [`MAX_CONES`] (once).
    fn count_cones(&mut self, field: &str, total: usize, count: usize) -> usize {
        let new_total = total.saturating_add(count);
        if new_total > MAX_CONES && total <= MAX_CONES {
            self.push(
                field,
                Problem::TooManyCones {
                    count: new_total,
                    max: MAX_CONES,
                },
            );
        }
        new_total
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    fn slalom() -> Course {
        Course::default_slalom().unwrap()
    }

    /// The problem reported for `field`; fails listing all issues if none.
    fn problem_at(course: &Course, field: &str) -> Problem {
        let issues = course.issues();
        match issues.iter().find(|i| i.field == field) {
            Some(i) => i.problem.clone(),
            None => panic!("no issue for {field}; got {issues:?}"),
        }
    }

    fn courses_dir() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../courses")
    }

    #[test]
    fn shipped_courses_validate() {
        for (name, json) in BUILTIN_COURSES {
            let course = Course::from_json_str(json).unwrap_or_else(|e| panic!("{name}: {e}"));
            assert_eq!(course.name, name);
            assert!(!course.description.is_empty(), "{name} needs a description");
            let from_disk = Course::load(courses_dir().join(format!("{name}.json"))).unwrap();
            assert_eq!(from_disk, course);
        }
        assert_eq!(
            Course::builtin("iso3888-2").unwrap().unwrap().name,
            "iso3888-2"
        );
        assert!(Course::builtin("nope").is_none());
    }

    #[test]
    fn slalom_cone_count_by_hand() {
        // Each set is 20 m × 3.5 m at ≤ 2.5 m spacing: the long sides get
        // 20 / 2.5 = 8 intervals (9 cones each, corners included), the short
        // sides ceil(3.5 / 2.5) = 2 intervals (1 inner cone each):
        // 9 + 9 + 1 + 1 = 20 per set, 60 for three sets, no boundary rows.
        let course = slalom();
        assert_eq!(course.cone_count(), 60);
        let cones = course.cones();
        assert_eq!(cones.len(), 60);
        for set in 0..3 {
            assert_eq!(cones.iter().filter(|c| c.set == Some(set)).count(), 20);
        }
        // Set 1 corners, each exactly once; the short side's inner cone at
        // mid-height (3.5 / 2 intervals).
        for (x, y) in [
            (60.0, -1.75),
            (80.0, -1.75),
            (60.0, 1.75),
            (80.0, 1.75),
            (60.0, 0.0),
        ] {
            let n = cones.iter().filter(|c| c.x_m == x && c.y_m == y).count();
            assert_eq!(n, 1, "cone at ({x}, {y})");
        }
        // Long side spacing exactly 2.5 m.
        assert!(cones.iter().any(|c| c.x_m == 62.5 && c.y_m == -1.75));
    }

    #[test]
    fn iso_cone_counts_by_hand() {
        // ISO 3888-1: set 1 25 × 3.5 m → 10 and 2 intervals → 2·(10+2) = 24;
        // set 2 15 × 3.32 m → 6 and 2 → 16; rows 7 + 7 + 11 + 7 = 32. Total 72.
        let iso1 = Course::builtin("iso3888-1").unwrap().unwrap();
        assert_eq!(iso1.cone_sets[0].cone_count(), 24);
        assert_eq!(iso1.cone_sets[1].cone_count(), 16);
        assert_eq!(iso1.cones().len(), 72);
        // ISO 3888-2: set 1 11 × 3.23 m → 5 and 2 → 14; set 2 12 × 3.03 m →
        // 5 and 2 → 14; rows 6 + 6 + 5 + 6 = 23. Total 51.
        let iso2 = Course::builtin("iso3888-2").unwrap().unwrap();
        assert_eq!(iso2.cones().len(), 51);
        assert_eq!(iso2.cone_count(), 51);
    }

    #[test]
    fn iso_lane_widths_follow_the_formulas() {
        // Free room on the pass side = the offset lane's width.
        let w = 1.8;
        let iso1 = Course::builtin("iso3888-1").unwrap().unwrap();
        assert!((iso1.pass_gap_m(&iso1.cone_sets[0]) - (1.2 * w + 0.25)).abs() < 1e-9);
        assert!((iso1.pass_gap_m(&iso1.cone_sets[1]) - (1.3 * w + 0.25)).abs() < 1e-9);
        let iso2 = Course::builtin("iso3888-2").unwrap().unwrap();
        assert!((iso2.pass_gap_m(&iso2.cone_sets[0]) - (w + 1.0)).abs() < 1e-9);
        assert!((iso2.pass_gap_m(&iso2.cone_sets[1]) - 3.0).abs() < 1e-9);
    }

    #[test]
    fn single_row_set_and_row_positions() {
        let set = ConeSet {
            name: "row".into(),
            x_start_m: 0.0,
            x_end_m: 10.0,
            y_min_m: 1.0,
            y_max_m: 1.0,
            pass: PassSide::Left,
            cone_spacing_m: 2.5,
        };
        let got: Vec<_> = set.cone_positions().collect();
        assert_eq!(
            got,
            [(0.0, 1.0), (2.5, 1.0), (5.0, 1.0), (7.5, 1.0), (10.0, 1.0)]
        );
        assert_eq!(set.cone_count(), 5);
        // 10 m at ≤ 3 m spacing → 4 intervals of 2.5 m.
        let set = ConeSet {
            cone_spacing_m: 3.0,
            ..set
        };
        assert_eq!(set.cone_count(), 5);
        let row = ConeRow {
            x_start_m: 0.0,
            y_start_m: 0.0,
            x_end_m: 4.0,
            y_end_m: 2.0,
            count: 3,
        };
        let got: Vec<_> = row.cone_positions().collect();
        assert_eq!(got, [(0.0, 0.0), (2.0, 1.0), (4.0, 2.0)]);
    }

    #[test]
    fn json_errors_carry_position_and_field() {
        let unknown = SLALOM_JSON.replacen("\"finish_x_m\"", "\"colour\": 1, \"finish_x_m\"", 1);
        match Course::from_json_str(&unknown).unwrap_err() {
            CourseError::Json {
                line,
                column,
                category,
                message,
                file,
            } => {
                assert_eq!(line, 6);
                assert!(column > 1);
                assert_eq!(category, serde_json::error::Category::Data);
                assert!(message.contains("unknown field `colour`"), "{message}");
                assert!(!message.contains(" at line "), "{message}");
                assert!(file.is_none());
            }
            e => panic!("{e:?}"),
        }
        let missing = SLALOM_JSON.replacen("\"finish_x_m\": 280.0,", "", 1);
        let e = Course::from_json_str(&missing).unwrap_err();
        assert!(e.to_string().contains("missing field `finish_x_m`"), "{e}");
        let nested_unknown = SLALOM_JSON.replacen("\"pass\": \"left\"", "\"pass\": \"up\"", 1);
        let e = Course::from_json_str(&nested_unknown).unwrap_err();
        assert!(e.to_string().contains("unknown variant `up`"), "{e}");
        match Course::from_json_str("{\n  \"name\": \"x\",,\n}").unwrap_err() {
            CourseError::Json { line, category, .. } => {
                assert_eq!(line, 2);
                assert_eq!(category, serde_json::error::Category::Syntax);
            }
            e => panic!("{e:?}"),
        }
        // serde_json refuses NaN literals and out-of-range numbers itself.
        let nan = SLALOM_JSON.replacen("280.0", "NaN", 1);
        assert!(matches!(
            Course::from_json_str(&nan),
            Err(CourseError::Json { .. })
        ));
        let huge = SLALOM_JSON.replacen("280.0", "1e999", 1);
        assert!(matches!(
            Course::from_json_str(&huge),
            Err(CourseError::Json { .. })
        ));
    }

    #[test]
    fn load_names_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("bad.json");
        std::fs::write(&path, SLALOM_JSON.replacen("280.0", "200.0", 1)).unwrap();
        let e = Course::load(&path).unwrap_err();
        let text = e.to_string();
        assert!(
            text.starts_with(&format!("{}: invalid course", path.display())),
            "{text}"
        );
        assert!(text.contains("finish_x_m"), "{text}");
        let e = Course::load(dir.path().join("missing.json")).unwrap_err();
        assert!(matches!(e, CourseError::Io { .. }), "{e:?}");
    }

    #[test]
    fn non_finite_numbers_are_refused() {
        let mut c = slalom();
        c.cone_sets[0].y_min_m = f64::NAN;
        c.boundary_cones.push(ConeRow {
            x_start_m: 0.0,
            y_start_m: 5.0,
            x_end_m: f64::INFINITY,
            y_end_m: 5.0,
            count: 2,
        });
        c.start.heading_rad = f64::NEG_INFINITY;
        c.road.x_end_m = f64::NAN;
        for field in [
            "cone_sets[0].y_min_m",
            "boundary_cones[0].x_end_m",
            "start.heading_rad",
            "road.x_end_m",
        ] {
            assert!(
                matches!(problem_at(&c, field), Problem::NotFinite { .. }),
                "{field}"
            );
        }
    }

    #[test]
    fn non_positive_sizes_are_refused() {
        let mut c = slalom();
        c.cone_radius_m = 0.0;
        c.cone_sets[1].cone_spacing_m = -1.0;
        assert_eq!(
            problem_at(&c, "cone_radius_m"),
            Problem::NotPositive { value: 0.0 }
        );
        assert_eq!(
            problem_at(&c, "cone_sets[1].cone_spacing_m"),
            Problem::NotPositive { value: -1.0 }
        );
    }

    #[test]
    fn empty_ranges_are_refused() {
        let mut c = slalom();
        c.cone_sets[1].x_end_m = 135.0; // == x_start_m
        c.cone_sets[0].y_max_m = -2.0; // < y_min_m
        c.road.y_max_m = c.road.y_min_m;
        c.road.x_end_m = -30.0;
        assert!(matches!(
            problem_at(&c, "cone_sets[1].x_end_m"),
            Problem::NotGreater { bound: 135.0, .. }
        ));
        assert!(matches!(
            problem_at(&c, "cone_sets[0].y_max_m"),
            Problem::Less { bound: -1.75, .. }
        ));
        problem_at(&c, "road.y_max_m");
        problem_at(&c, "road.x_end_m");
    }

    #[test]
    fn names_and_sets_must_exist() {
        let mut c = slalom();
        c.name = " ".into();
        c.cone_sets[2].name.clear();
        assert_eq!(problem_at(&c, "name"), Problem::Empty);
        assert_eq!(problem_at(&c, "cone_sets[2].name"), Problem::Empty);
        c.cone_sets.clear();
        assert_eq!(problem_at(&c, "cone_sets"), Problem::Empty);
    }

    #[test]
    fn overlapping_or_unordered_sets_are_refused() {
        let mut c = slalom();
        c.cone_sets[1].x_start_m = 79.0; // set 1 ends at 80
        assert!(matches!(
            problem_at(&c, "cone_sets[1].x_start_m"),
            Problem::Overlap { previous: 0, .. }
        ));
        // A gap smaller than two cone radii (0.3 m) lets cones touch.
        let mut c = slalom();
        c.cone_sets[1].x_start_m = 80.2;
        problem_at(&c, "cone_sets[1].x_start_m");
        c.cone_sets[1].x_start_m = 80.5;
        assert!(c.issues().is_empty(), "{:?}", c.issues());
        // Out of order: [60–80, 210–230, 135–155].
        let mut c = slalom();
        c.cone_sets.swap(1, 2);
        assert!(matches!(
            problem_at(&c, "cone_sets[2].x_start_m"),
            Problem::Overlap {
                previous: 1,
                previous_end_m: 230.0,
                ..
            }
        ));
    }

    #[test]
    fn cones_outside_the_road_are_refused() {
        let mut c = slalom();
        c.cone_sets[0].y_min_m = -2.4; // cone edge at -2.55 < road -2.5
        assert_eq!(
            problem_at(&c, "cone_sets[0].y_min_m"),
            Problem::OutsideRoad {
                value: -2.4,
                min_m: -2.5 + 0.15,
                max_m: 6.0 - 0.15
            }
        );
        c.cone_sets[2].x_end_m = 305.0;
        problem_at(&c, "cone_sets[2].x_end_m");
        let mut c = slalom();
        c.boundary_cones.push(ConeRow {
            x_start_m: 0.0,
            y_start_m: 6.0,
            x_end_m: 10.0,
            y_end_m: 5.0,
            count: 3,
        });
        problem_at(&c, "boundary_cones[0].y_start_m");
    }

    #[test]
    fn bad_rows_are_refused() {
        let mut c = slalom();
        let row = ConeRow {
            x_start_m: 0.0,
            y_start_m: 5.0,
            x_end_m: 10.0,
            y_end_m: 5.0,
            count: 1,
        };
        c.boundary_cones.push(row.clone());
        c.boundary_cones.push(ConeRow {
            x_end_m: 0.0,
            count: 2,
            ..row
        });
        assert_eq!(
            problem_at(&c, "boundary_cones[0].count"),
            Problem::TooFewCones { count: 1 }
        );
        assert_eq!(problem_at(&c, "boundary_cones[1]"), Problem::ZeroLength);
    }

    #[test]
    fn start_must_be_on_the_road_before_the_sets() {
        let mut c = slalom();
        c.start.y_m = 7.0;
        assert!(matches!(
            problem_at(&c, "start.y_m"),
            Problem::OutsideRoad { .. }
        ));
        let mut c = slalom();
        c.start.x_m = 70.0;
        assert_eq!(problem_at(&c, "start"), Problem::InsideConeSet { set: 0 });
        c.start.x_m = 100.0;
        assert!(matches!(
            problem_at(&c, "start.x_m"),
            Problem::NotLess { bound: 60.0, .. }
        ));
    }

    #[test]
    fn finish_must_follow_the_last_set_on_the_road() {
        let mut c = slalom();
        c.finish_x_m = 225.0;
        assert!(matches!(
            problem_at(&c, "finish_x_m"),
            Problem::NotGreater { bound: 230.0, .. }
        ));
        c.finish_x_m = 310.0;
        assert!(matches!(
            problem_at(&c, "finish_x_m"),
            Problem::OutsideRoad { max_m: 300.0, .. }
        ));
    }

    #[test]
    fn pass_side_must_leave_room_for_a_car() {
        // Set 1 passes left: room = road edge 6.0 − (y_max + 0.15).
        let mut c = slalom();
        c.cone_sets[0].y_max_m = 3.9; // 6.0 − 4.05 = 1.95 m
        match problem_at(&c, "cone_sets[0].pass") {
            Problem::NoRoomToPass {
                side,
                gap_m,
                min_gap_m,
            } => {
                assert_eq!(side, PassSide::Left);
                assert!((gap_m - 1.95).abs() < 1e-9);
                assert_eq!(min_gap_m, MIN_GAP_M);
            }
            p => panic!("{p:?}"),
        }
        c.cone_sets[0].y_max_m = 3.84; // 2.01 m
        assert!(c.issues().is_empty(), "{:?}", c.issues());
        // A boundary row alongside the set narrows the gap: its cones at
        // y = 3.0 leave (3.0 − 0.15) − (1.75 + 0.15) = 0.95 m.
        let mut c = slalom();
        c.boundary_cones.push(ConeRow {
            x_start_m: 60.0,
            y_start_m: 3.0,
            x_end_m: 80.0,
            y_end_m: 3.0,
            count: 5,
        });
        match problem_at(&c, "cone_sets[0].pass") {
            Problem::NoRoomToPass { gap_m, .. } => assert!((gap_m - 0.95).abs() < 1e-9),
            p => panic!("{p:?}"),
        }
        // Set 2 passes right: room = (1.75 − 0.15) − road edge −2.5 = 4.1 m;
        // flipping it to pass left leaves 6.0 − 5.4 = 0.6 m.
        let mut c = slalom();
        c.cone_sets[1].pass = PassSide::Left;
        problem_at(&c, "cone_sets[1].pass");
    }

    #[test]
    fn absurd_cone_counts_are_refused() {
        let mut c = slalom();
        c.cone_sets[0].cone_spacing_m = 0.001; // 20 m → 20 000 intervals
        assert!(matches!(
            problem_at(&c, "cone_sets[0].cone_spacing_m"),
            Problem::TooManyCones { max: MAX_CONES, .. }
        ));
    }

    #[test]
    fn several_problems_are_listed_together() {
        let mut c = slalom();
        c.finish_x_m = 100.0;
        c.start.y_m = -3.0;
        let e = c.validate().unwrap_err();
        let text = e.to_string();
        assert!(text.starts_with("invalid course (2 problems): "), "{text}");
        assert!(text.contains("start.y_m: must lie on the road"), "{text}");
        assert!(
            text.contains("finish_x_m: must be greater than cone_sets[2].x_end_m = 230"),
            "{text}"
        );
    }

    #[test]
    fn json_round_trip() {
        for (_, json) in BUILTIN_COURSES {
            let course = Course::from_json_str(json).unwrap();
            let again = Course::from_json_str(&serde_json::to_string(&course).unwrap()).unwrap();
            assert_eq!(again, course);
        }
    }

    #[test]
    fn schema_describes_the_course() {
        let schema = course_schema();
        let text = serde_json::to_string_pretty(&schema).unwrap();
        let schema: serde_json::Value = serde_json::from_str(&text).unwrap();
        assert_eq!(schema["$id"], "urn:drivecoach:schema:course:1");
        assert_eq!(schema["title"], "drivecoach course");
        assert!(
            schema["$schema"]
                .as_str()
                .unwrap()
                .contains("json-schema.org")
        );
        assert_eq!(schema["additionalProperties"], false);
        let required: Vec<&str> = schema["required"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_str().unwrap())
            .collect();
        for field in ["name", "road", "start", "finish_x_m", "cone_sets"] {
            assert!(
                required.contains(&field),
                "{field} not required: {required:?}"
            );
        }
        for field in ["description", "cone_radius_m", "boundary_cones"] {
            assert!(!required.contains(&field), "{field} has a default");
            assert!(schema["properties"][field].is_object(), "{field}");
        }
        assert_eq!(schema["properties"]["cone_sets"]["minItems"], 1);
        assert_eq!(
            schema["properties"]["cone_radius_m"]["exclusiveMinimum"],
            0.0
        );
        let defs = &schema["$defs"];
        for def in ["Road", "StartPose", "ConeSet", "ConeRow", "PassSide"] {
            assert!(defs[def].is_object(), "missing $defs/{def}");
        }
        assert_eq!(defs["ConeRow"]["properties"]["count"]["minimum"], 2);
        assert_eq!(
            defs["ConeSet"]["properties"]["cone_spacing_m"]["default"],
            2.5
        );
    }
}
