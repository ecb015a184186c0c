//! Corridor bounds against values worked out by hand for a course of one
//! set and one boundary row (default car: 2.1 m ahead of and 2.4 m behind
//! its centre of gravity, 0.9 m half width; cone radius 0.15 m).

use super::*;
use crate::sim::course::{ConeRow, ConeSet, Road, StartPose};

/// Set x 20–30, y −1…1, passed on the left; a row of 5 cones at y = 4
/// from x = 20 to 30 (every 2.5 m); road y ±5.
fn small_course() -> Course {
    let c = Course {
        name: "small".into(),
        description: String::new(),
        road: Road {
            x_start_m: -20.0,
            x_end_m: 100.0,
            y_min_m: -5.0,
            y_max_m: 5.0,
        },
        start: StartPose {
            x_m: 0.0,
            y_m: 0.0,
            heading_rad: 0.0,
        },
        finish_x_m: 60.0,
        cone_radius_m: 0.15,
        cone_sets: vec![ConeSet {
            name: "only".into(),
            x_start_m: 20.0,
            x_end_m: 30.0,
            y_min_m: -1.0,
            y_max_m: 1.0,
            pass: PassSide::Left,
            cone_spacing_m: 2.5,
        }],
        boundary_cones: vec![ConeRow {
            x_start_m: 20.0,
            y_start_m: 4.0,
            x_end_m: 30.0,
            y_end_m: 4.0,
            count: 5,
        }],
    };
    assert!(c.validate().is_ok());
    c
}

fn corridor() -> Corridor {
    let shape = CarShape::of(&VehicleParams::default());
    Corridor::new(&small_course(), &shape, 0.0, 60.0, 0.0)
}

fn station(c: &Corridor, x_m: f64) -> &Station {
    let k = (x_m / STATION_SPACING_M).round() as usize;
    let st = &c.stations[k];
    assert!((st.x_m - x_m).abs() < 1e-9);
    st
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() < 1e-9
}

#[test]
fn car_shape_comes_from_the_vehicle() {
    let s = CarShape::of(&VehicleParams::default());
    assert!(close(s.front_m, 2.1) && close(s.rear_m, 2.4) && close(s.half_width_m, 0.9));
}

#[test]
fn open_road_is_bounded_by_the_road_edges_only() {
    let c = corridor();
    assert_eq!(c.stations.len(), 121);
    // x = 10: the car spans 7.6–12.1 m, clear of everything.
    let (lo, hi) = station(&c, 10.0).limits(0.0);
    assert!(close(lo, -4.1) && close(hi, 4.1), "{lo} {hi}");
    // x = 17: the front bumper at 19.1 m is short of the set (19.85 m).
    let (lo, hi) = station(&c, 17.0).limits(0.0);
    assert!(close(lo, -4.1) && close(hi, 4.1), "{lo} {hi}");
}

#[test]
fn alongside_the_set_the_car_is_between_set_and_row() {
    let c = corridor();
    // x = 25: set top 1 + 0.15 + 0.9 = 2.05 below; row 4 − 0.15 − 0.9 =
    // 2.95 above.
    let st = station(&c, 25.0);
    let (lo, hi) = st.limits(0.0);
    assert!(close(lo, 2.05) && close(hi, 2.95), "{lo} {hi}");
    // At slope 0.1 the rear corner (2.4 m back) sits 0.24 m lower, so the
    // centre must be 0.24 m higher over the set: 2.29. Above, the tightest
    // is the cone at x = 25 met 0.15 m ahead: 2.95 − 0.015 = 2.935.
    let (lo, hi) = st.limits(0.1);
    assert!(close(lo, 2.29) && close(hi, 2.935), "{lo} {hi}");
    assert_eq!(st.binding(0.0).0.map(|b| b.source), Some(Source::Set(0)));
    assert_eq!(st.binding(0.0).1.map(|b| b.source), Some(Source::Row(0)));
}

#[test]
fn the_front_reaches_the_set_before_the_centre_does() {
    let c = corridor();
    // x = 18: the front (to 20.1 m) overlaps the set (from 19.85 m) and
    // the first row cone (19.85–20.15 m) over offsets 1.85–2.1 m.
    let st = station(&c, 18.0);
    let (lo, hi) = st.limits(0.0);
    assert!(close(lo, 2.05) && close(hi, 2.95), "{lo} {hi}");
    // Heading down (slope −0.2) the nose is lower: the centre must be
    // 2.1·0.2 = 0.42 m higher, and may be 1.85·0.2 = 0.37 m higher under
    // the row.
    let (lo, hi) = st.limits(-0.2);
    assert!(close(lo, 2.47) && close(hi, 3.32), "{lo} {hi}");
    // x = 32: only the rear overlaps (29.6–30.15 m).
    let (lo, _) = station(&c, 32.0).limits(0.0);
    assert!(close(lo, 2.05));
    let (lo, _) = station(&c, 32.0).limits(0.1);
    assert!(close(lo, 2.05 + 0.24), "{lo}");
    let (lo, _) = station(&c, 33.0).limits(0.0);
    assert!(close(lo, -4.1), "{lo}");
}

#[test]
fn a_margin_moves_cone_bounds_and_shrinks_where_narrow() {
    let c = corridor();
    let (lo, hi) = station(&c.with_margin(0.3), 25.0).limits(0.0);
    assert!(close(lo, 2.35) && close(hi, 2.65), "{lo} {hi}");
    // 0.9 m of room: a 0.6 m margin would leave none, so it shrinks to
    // (0.9 − MIN_ROOM_M)/2 = 0.4 on each side.
    let (lo, hi) = station(&c.with_margin(0.6), 25.0).limits(0.0);
    assert!(close(lo, 2.45) && close(hi, 2.55), "{lo} {hi}");
    // Road edges keep at most ROAD_MARGIN_M.
    let (lo, hi) = station(&c.with_margin(0.6), 10.0).limits(0.0);
    assert!(close(lo, -3.9) && close(hi, 3.9), "{lo} {hi}");
}

#[test]
fn a_row_on_the_far_side_of_the_set_is_passed_on_the_near_side() {
    // The row moved to y = −3 (below the set): it bounds from below, and
    // the set's own bound is the tighter one.
    let mut course = small_course();
    let row = &mut course.boundary_cones[0];
    (row.y_start_m, row.y_end_m) = (-3.0, -3.0);
    let shape = CarShape::of(&VehicleParams::default());
    let c = Corridor::new(&course, &shape, 0.0, 60.0, 0.0);
    let st = station(&c, 25.0);
    assert!(st.lower.iter().any(|b| b.source == Source::Row(0)));
    assert!(st.upper.iter().all(|b| b.source == Source::RoadLeft));
    let (lo, hi) = st.limits(0.0);
    assert!(close(lo, 2.05) && close(hi, 4.1), "{lo} {hi}");
}
