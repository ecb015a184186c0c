//! The paper's seven features and the 5×7 matrix the CNN reads.
//!
//! | # | name                | unit      | definition |
//! |---|---------------------|-----------|------------|
//! | 1 | `lateral_state`     | flag      | 1 = turn left, 2 = turn right, 3 = straight |
//! | 2 | `dy_cone_m`         | m         | f2 = y_cone − y_car (cone edge, or lane centre) |
//! | 3 | `inv_dx_cone`       | 1/(1+m)   | f3 = 1 / (1 + (x_cone − x_car)) |
//! | 4 | `speed_mps`         | m/s       | longitudinal speed |
//! | 5 | `heading_rad`       | rad       | heading ψ |
//! | 6 | `heading_rate_radps`| rad/s     | (ψ_k − ψ_{k−1}) · 30 Hz |
//! | 7 | `wheel_rate_radps`  | rad/s     | (θ_k − θ_{k−1}) · 30 Hz |
//!
//! Choices the paper leaves open, fixed here:
//!
//! * **The car point.** "Car head" is the centre of the front bumper:
//!   CG + (l_f + front overhang)·(cos ψ, sin ψ). Both x_car and y_car are that point's.
//! * **The cone reference.** Sets are taken in x order. The *current* set is
//!   the first whose exit edge is still ahead of the car head. While the head
//!   is before the set's entry edge the car is *heading to* it: x_cone is the
//!   entry edge and the flag is the side the car must turn towards to pass it
//!   (pass left → 1, pass right → 2). From the entry edge on the car is
//!   *parallel* to the set: x_cone switches to the exit edge and the flag is 3.
//!   In both phases y_cone is the set's edge on the pass side (`y_max_m` for a
//!   left pass, `y_min_m` for a right pass) — the cone the driver must clear.
//! * **Lanes.** Boundary rows (the ISO 3888 lanes, a generated course's
//!   entry lane) are references too, where two rows form a lane ([`lanes`]:
//!   rows overlapping in x, at most [`MAX_LANE_WIDTH_M`] apart, over the part
//!   of the overlap no cone set touches). A lane is taken in x order among
//!   the sets; its flag is 3 in both phases (the car drives straight through
//!   it), x_cone is its entry line before it and its exit line in it, and
//!   y_cone is midway between its rows. Rows along a set (the offset lane
//!   above a set passed left) are not references: the set is. On a course
//!   without boundary rows, such as the paper's slalom, there are no lanes
//!   and the features are exactly the paper's rule above (tested).
//! * **Past the last set** (and lane) the flag stays 3, y_cone stays the last
//!   set's pass edge (a lane's centre if one came after it) and x_cone
//!   becomes the finish line; once the head is past the finish x_cone − x_car
//!   is clamped at 0 (f3 = 1) so f3 stays in (0, 1].
//! * **Heading.** The paper measures the heading "relative to the y-axis" of
//!   its simulator, whose course ran along that axis; our course runs along x,
//!   so the same quantity is ψ from +x (0 = driving straight down the course,
//!   counter-clockwise positive). No offset is added.
//! * **Rates** are backward differences at the 30 Hz sampling of the paper's
//!   data. On the first tick of a run, with no previous sample, the physical
//!   rates (yaw rate, wheel rate) are used instead.
//! * **Units** are SI (m, m/s, rad, rad/s); speed is not km/h. The model
//!   normalises inputs, so the choice only has to be the same in training and
//!   serving — the ONNX metadata carries the names and units and the server
//!   refuses a model that disagrees.
//!
//! The 5×7 matrix puts the seven features in each row under a different
//! permutation ([`PERMUTATIONS`]). Rows 0–2 are i ↦ m·i (mod 7) for m = 1, 2,
//! 3: their neighbours differ by ±1, ±2, ±3, which between them are all 21
//! pairs of features — except the three pairs (6,0), (5,0) and (4,0) that
//! the rows' open ends cut. Rows 3 and 4 are chosen to join exactly those.
//! So a 2×2 kernel sees every feature next to every other in some row.

use serde::Serialize;

use crate::sim::course::{ConeRow, Course, PassSide};
use crate::sim::time::TICK_HZ;
use crate::sim::vehicle::{VehicleParams, VehicleState};
use crate::sim::wheel::WheelState;

/// Number of features.
pub const FEATURE_COUNT: usize = 7;
/// Rows of the CNN input matrix.
pub const MATRIX_ROWS: usize = 5;

/// Feature names in order (the ONNX metadata must list the same).
pub const FEATURE_NAMES: [&str; FEATURE_COUNT] = [
    "lateral_state",
    "dy_cone_m",
    "inv_dx_cone",
    "speed_mps",
    "heading_rad",
    "heading_rate_radps",
    "wheel_rate_radps",
];

/// Units of the features in order.
pub const FEATURE_UNITS: [&str; FEATURE_COUNT] = [
    "flag: 1 left, 2 right, 3 straight",
    "m",
    "1/(1+m)",
    "m/s",
    "rad",
    "rad/s",
    "rad/s",
];

/// Row r of the matrix is `features[PERMUTATIONS[r][j]]` for j in 0..7.
pub const PERMUTATIONS: [[usize; FEATURE_COUNT]; MATRIX_ROWS] = [
    [0, 1, 2, 3, 4, 5, 6],
    [0, 2, 4, 6, 1, 3, 5],
    [0, 3, 6, 2, 5, 1, 4],
    [2, 4, 6, 0, 5, 3, 1],
    [1, 5, 2, 6, 3, 0, 4],
];

/// The seven features of one tick, in [`FEATURE_NAMES`] order.
pub type Features = [f64; FEATURE_COUNT];
/// The CNN's input.
pub type FeatureMatrix = [[f64; FEATURE_COUNT]; MATRIX_ROWS];

/// The lateral-state flag (feature 1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum LateralState {
    /// Heading to a set that is passed on the left.
    Left = 1,
    /// Heading to a set that is passed on the right.
    Right = 2,
    /// Parallel to a set, or past the last one.
    Straight = 3,
}

/// Which point of the course the features refer to.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ConeReference {
    /// Index of the set referred to (the last set once past all of them;
    /// for a lane, the set after it).
    pub set: usize,
    /// The flag.
    pub state: LateralState,
    /// x_cone, m.
    pub x_m: f64,
    /// y_cone, m.
    pub y_m: f64,
}

/// Where the features measure the car from: the front bumper centre.
pub fn car_head(params: &VehicleParams, car: &VehicleState) -> (f64, f64) {
    let ahead = params.front_bumper_ahead_m();
    let (s, c) = car.heading_rad.sin_cos();
    (car.x_m + ahead * c, car.y_m + ahead * s)
}

fn pass_edge_y(course: &Course, set: usize) -> f64 {
    course
        .cone_sets
        .get(set)
        .map_or(course.start.y_m, |s| match s.pass {
            PassSide::Left => s.y_max_m,
            PassSide::Right => s.y_min_m,
        })
}

/// Widest gap between two boundary rows that counts as a lane, m: the
/// ISO 3888 lanes are 2.23–2.59 m, a generated entry lane 2.6–3.6 m.
pub const MAX_LANE_WIDTH_M: f64 = 4.0;

/// A lane of boundary rows the features refer to (module docs): an x range
/// where two rows run on either side of the car, with no cone set there.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Lane {
    /// Where both rows begin, m.
    pub x_start_m: f64,
    /// Where the first of them ends, m.
    pub x_end_m: f64,
    /// Midway between the rows (at the middle of the range), m.
    pub y_centre_m: f64,
}

fn row_y_at(row: &ConeRow, x: f64) -> f64 {
    let span = row.x_end_m - row.x_start_m;
    if span.abs() < 1e-9 {
        return 0.5 * (row.y_start_m + row.y_end_m);
    }
    let t = ((x - row.x_start_m) / span).clamp(0.0, 1.0);
    row.y_start_m + t * (row.y_end_m - row.y_start_m)
}

/// The course's lanes in x order: every pair of boundary rows that
/// overlap in x, are more than a cone apart and at most
/// [`MAX_LANE_WIDTH_M`] apart, over the part of their overlap that no cone
/// set's x range touches (a lane along a set is that set's business). A
/// lane overlapping an earlier one is dropped. None on a course without
/// boundary rows, such as the paper's slalom.
pub fn lanes(course: &Course) -> Vec<Lane> {
    let rows = &course.boundary_cones;
    let lo = |r: &ConeRow| r.x_start_m.min(r.x_end_m);
    let hi = |r: &ConeRow| r.x_start_m.max(r.x_end_m);
    let mut out: Vec<Lane> = Vec::new();
    for (i, a) in rows.iter().enumerate() {
        for b in &rows[i + 1..] {
            let mut x0 = lo(a).max(lo(b));
            let mut x1 = hi(a).min(hi(b));
            for set in &course.cone_sets {
                if set.x_end_m <= x0 || set.x_start_m >= x1 {
                    continue;
                }
                // A set over the overlap's start keeps the part after it,
                // one inside it the part before it.
                if set.x_start_m <= x0 {
                    x0 = set.x_end_m.min(x1);
                } else {
                    x1 = set.x_start_m;
                }
            }
            if x1 - x0 < 1e-9 {
                continue;
            }
            let mid = 0.5 * (x0 + x1);
            let (ya, yb) = (row_y_at(a, mid), row_y_at(b, mid));
            let gap = (ya - yb).abs();
            if gap <= 2.0 * course.cone_radius_m || gap > MAX_LANE_WIDTH_M {
                continue;
            }
            out.push(Lane {
                x_start_m: x0,
                x_end_m: x1,
                y_centre_m: 0.5 * (ya + yb),
            });
        }
    }
    out.sort_by(|p, q| p.x_start_m.total_cmp(&q.x_start_m));
    let mut kept: Vec<Lane> = Vec::with_capacity(out.len());
    for lane in out {
        if kept.last().is_none_or(|k| lane.x_start_m >= k.x_end_m) {
            kept.push(lane);
        }
    }
    kept
}

fn lane_reference(lane: &Lane, head_x_m: f64, next_set: usize) -> ConeReference {
    ConeReference {
        set: next_set,
        state: LateralState::Straight,
        x_m: if head_x_m < lane.x_start_m {
            lane.x_start_m
        } else {
            lane.x_end_m
        },
        y_m: lane.y_centre_m,
    }
}

/// The start/end switching rule (see the module docs); `lanes` are the
/// course's ([`lanes`]).
pub fn cone_reference(course: &Course, lanes: &[Lane], head_x_m: f64) -> ConeReference {
    let mut lane = lanes.iter().peekable();
    for (i, set) in course.cone_sets.iter().enumerate() {
        while let Some(l) = lane.next_if(|l| l.x_start_m < set.x_start_m) {
            if head_x_m < l.x_end_m {
                return lane_reference(l, head_x_m, i);
            }
        }
        if head_x_m < set.x_start_m {
            let state = match set.pass {
                PassSide::Left => LateralState::Left,
                PassSide::Right => LateralState::Right,
            };
            return ConeReference {
                set: i,
                state,
                x_m: set.x_start_m,
                y_m: pass_edge_y(course, i),
            };
        }
        if head_x_m < set.x_end_m {
            return ConeReference {
                set: i,
                state: LateralState::Straight,
                x_m: set.x_end_m,
                y_m: pass_edge_y(course, i),
            };
        }
    }
    let last = course.cone_sets.len().saturating_sub(1);
    let mut y_m = pass_edge_y(course, last);
    for l in lane {
        if head_x_m < l.x_end_m {
            return lane_reference(l, head_x_m, last);
        }
        y_m = l.y_centre_m;
    }
    ConeReference {
        set: last,
        state: LateralState::Straight,
        x_m: course.finish_x_m,
        y_m,
    }
}

/// Computes the features tick by tick on one course; holds the previous
/// sample for the rates.
#[derive(Debug, Clone)]
pub struct FeatureExtractor {
    previous: Option<(f64, f64)>,
    /// The course's lanes, found once: a run's course does not change.
    lanes: Vec<Lane>,
}

impl FeatureExtractor {
    /// A fresh extractor for `course` (first tick uses the physical rates).
    pub fn new(course: &Course) -> Self {
        Self {
            previous: None,
            lanes: lanes(course),
        }
    }

    /// Forget the previous sample (start of a run, or after a reset).
    pub fn reset(&mut self) {
        self.previous = None;
    }

    /// The features of this tick on the course the extractor was made for.
    /// Call exactly once per control tick.
    pub fn extract(
        &mut self,
        course: &Course,
        params: &VehicleParams,
        car: &VehicleState,
        wheel: &WheelState,
    ) -> Features {
        let (head_x, head_y) = car_head(params, car);
        let reference = cone_reference(course, &self.lanes, head_x);
        let dx = (reference.x_m - head_x).max(0.0);
        let hz = f64::from(TICK_HZ);
        let (heading_rate, wheel_rate) = match self.previous {
            Some((heading, angle)) => (
                (car.heading_rad - heading) * hz,
                (wheel.angle_rad - angle) * hz,
            ),
            None => (car.yaw_rate_radps, wheel.rate_radps),
        };
        self.previous = Some((car.heading_rad, wheel.angle_rad));
        [
            f64::from(reference.state as u8),
            reference.y_m - head_y,
            1.0 / (1.0 + dx),
            car.speed_mps,
            car.heading_rad,
            heading_rate,
            wheel_rate,
        ]
    }
}

/// Arrange the features as the CNN's 5×7 input.
pub fn feature_matrix(features: &Features) -> FeatureMatrix {
    let mut m = [[0.0; FEATURE_COUNT]; MATRIX_ROWS];
    for (row, perm) in m.iter_mut().zip(PERMUTATIONS.iter()) {
        for (cell, &j) in row.iter_mut().zip(perm.iter()) {
            *cell = features[j];
        }
    }
    m
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn course() -> Course {
        Course::default_slalom().unwrap()
    }

    fn car_at_head(params: &VehicleParams, head_x: f64, head_y: f64) -> VehicleState {
        VehicleState::at(head_x - params.front_bumper_ahead_m(), head_y, 0.0, 10.0)
    }

    /// Slalom sets (by hand from courses/slalom.json): set 1 x 60–80 pass left
    /// (edge y 1.75), set 2 x 135–155 pass right (edge 1.75), set 3 x 210–230
    /// pass left (edge 1.75), finish 280.
    #[test]
    fn switching_rule_on_the_default_slalom() {
        let c = course();
        let p = VehicleParams::default();
        let w = WheelState::default();
        let cases = [
            // head x, head y, flag, f2, f3
            (10.0, 0.0, 1.0, 1.75, 1.0 / 51.0),
            (59.5, 0.5, 1.0, 1.25, 1.0 / 1.5),
            (60.0, 3.5, 3.0, -1.75, 1.0 / 21.0),
            (79.0, 3.5, 3.0, -1.75, 1.0 / 2.0),
            (80.0, 3.0, 2.0, -1.25, 1.0 / 56.0),
            (145.0, 0.0, 3.0, 1.75, 1.0 / 11.0),
            (240.0, 3.5, 3.0, -1.75, 1.0 / 41.0),
            (285.0, 3.5, 3.0, -1.75, 1.0),
        ];
        for (hx, hy, flag, f2, f3) in cases {
            let mut fx = FeatureExtractor::new(&c);
            let f = fx.extract(&c, &p, &car_at_head(&p, hx, hy), &w);
            assert_eq!(f[0], flag, "flag at x {hx}");
            assert!((f[1] - f2).abs() < 1e-12, "f2 at x {hx}: {}", f[1]);
            assert!((f[2] - f3).abs() < 1e-12, "f3 at x {hx}: {}", f[2]);
            assert_eq!(f[3], 10.0);
        }
    }

    fn iso3888_1() -> Course {
        Course::builtin("iso3888-1").unwrap().unwrap()
    }

    #[test]
    fn the_slalom_has_no_lanes() {
        assert!(lanes(&course()).is_empty());
    }

    /// ISO 3888-1 (by hand from courses/iso3888-1.json): rows at y ±1.265
    /// over x 0–15 (the entry lane, no set there), a row at y 4.945 along
    /// set 1 (x 45–70) and one at −1.265 along set 2 (x 95–110). Only the
    /// entry lane is a lane: centre y 0.
    #[test]
    fn lanes_and_references_on_iso3888_1() {
        let c = iso3888_1();
        let l = lanes(&c);
        assert_eq!(l.len(), 1, "{l:?}");
        assert_eq!((l[0].x_start_m, l[0].x_end_m), (0.0, 15.0));
        assert!(l[0].y_centre_m.abs() < 1e-12);
        let p = VehicleParams::default();
        let w = WheelState::default();
        let cases = [
            // head x, head y, flag, f2, f3
            (-10.0, 0.2, 3.0, -0.2, 1.0 / 11.0),
            (5.0, -0.1, 3.0, 0.1, 1.0 / 11.0),
            (15.0, 0.0, 1.0, 2.235, 1.0 / 31.0),
            (50.0, 3.5, 3.0, 2.235 - 3.5, 1.0 / 21.0),
            (80.0, 3.5, 2.0, 1.625 - 3.5, 1.0 / 16.0),
            (112.0, 0.0, 3.0, 1.625, 1.0 / 4.0),
        ];
        for (hx, hy, flag, f2, f3) in cases {
            let f = FeatureExtractor::new(&c).extract(&c, &p, &car_at_head(&p, hx, hy), &w);
            assert_eq!(f[0], flag, "flag at x {hx}");
            assert!((f[1] - f2).abs() < 1e-12, "f2 at x {hx}: {}", f[1]);
            assert!((f[2] - f3).abs() < 1e-12, "f3 at x {hx}: {}", f[2]);
        }
    }

    #[test]
    fn rows_on_one_side_or_far_apart_make_no_lane() {
        let mut c = iso3888_1();
        for r in &mut c.boundary_cones {
            r.y_start_m *= 2.0;
            r.y_end_m *= 2.0;
        }
        assert!(lanes(&c).is_empty(), "5.06 m apart is no lane");
        c.boundary_cones[1].y_start_m = -2.53 + 0.2;
        c.boundary_cones[1].y_end_m = -2.53 + 0.2;
        assert!(lanes(&c).is_empty(), "0.2 m apart: two rows, one side");
    }

    #[test]
    fn head_point_uses_heading() {
        let p = VehicleParams::default();
        let mut car = VehicleState::at(10.0, 1.0, std::f64::consts::FRAC_PI_6, 10.0);
        car.heading_rad = std::f64::consts::FRAC_PI_6;
        let (x, y) = car_head(&p, &car);
        // l_f + overhang = 2.1 m; cos 30° = 0.8660, sin 30° = 0.5.
        assert!((x - (10.0 + 2.1 * 0.866_025_403_784_438_6)).abs() < 1e-12);
        assert!((y - (1.0 + 1.05)).abs() < 1e-12);
    }

    #[test]
    fn rates_are_differences_at_30_hz() {
        let c = course();
        let p = VehicleParams::default();
        let mut fx = FeatureExtractor::new(&c);
        let mut car = car_at_head(&p, 10.0, 0.0);
        car.yaw_rate_radps = 0.7;
        let w = WheelState {
            angle_rad: 0.1,
            rate_radps: -2.0,
        };
        let first = fx.extract(&c, &p, &car, &w);
        assert_eq!(
            (first[5], first[6]),
            (0.7, -2.0),
            "first tick uses physical rates"
        );
        car.heading_rad = 0.01;
        let w = WheelState {
            angle_rad: 0.13,
            rate_radps: 99.0,
        };
        let second = fx.extract(&c, &p, &car, &w);
        assert!((second[4] - 0.01).abs() < 1e-15);
        assert!((second[5] - 0.3).abs() < 1e-12, "0.01 rad in 1/30 s");
        assert!((second[6] - 0.9).abs() < 1e-12, "0.03 rad in 1/30 s");
    }

    #[test]
    fn matrix_rows_follow_permutations_and_cover_all_pairs() {
        let f = [10.0, 11.0, 12.0, 13.0, 14.0, 15.0, 16.0];
        let m = feature_matrix(&f);
        assert_eq!(m[0], f);
        assert_eq!(m[1], [10.0, 12.0, 14.0, 16.0, 11.0, 13.0, 15.0]);
        assert_eq!(m[4], [11.0, 15.0, 12.0, 16.0, 13.0, 10.0, 14.0]);
        let mut seen = std::collections::BTreeSet::new();
        for row in PERMUTATIONS {
            let mut sorted = row;
            sorted.sort_unstable();
            assert_eq!(sorted, [0, 1, 2, 3, 4, 5, 6], "each row is a permutation");
            for pair in row.windows(2) {
                seen.insert((pair[0].min(pair[1]), pair[0].max(pair[1])));
            }
        }
        assert_eq!(
            seen.len(),
            21,
            "every pair of features is adjacent in some row"
        );
    }
}
