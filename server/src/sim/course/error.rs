//! What can be wrong with a course: one field's problem, the list of
//! issues a validation found, and the loader's error type.

use std::fmt;
use std::path::{Path, PathBuf};

use super::PassSide;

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

pub(super) fn json_error(err: &serde_json::Error, file: Option<&Path>) -> CourseError {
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
