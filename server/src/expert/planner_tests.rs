//! The planner's paths checked independently of the solver: the footprint
//! (`sim::collision`) along the path touches no cone and no set area, the
//! curvature computed from the samples stays within the bound, a straight
//! road gives a straight path, and an impossible corridor is diagnosed.

use super::*;
use crate::expert::corridor::CarShape;
use crate::sim::collision::{Footprint, footprint_hits_aabb, footprint_hits_circle};
use crate::sim::course::{Course, PassSide};
use crate::sim::vehicle::VehicleParams;

fn request(y: f64, kappa: f64) -> Request {
    Request {
        y_start_m: y,
        slope_start: 0.0,
        curvature_max_per_m: kappa,
        weights: Weights {
            smoothing_m: 2.0,
            centre: 1e-4,
        },
    }
}

fn builtin(name: &str) -> Course {
    match Course::builtin(name) {
        Some(Ok(c)) => c,
        _ => panic!("no course {name}"),
    }
}

/// Every cone and set area the footprint at (x, path(x)) touches, x every
/// 0.1 m from `x0` to `x1`.
fn contacts(course: &Course, path: &SampledPath, x0: f64, x1: f64) -> Vec<(f64, String)> {
    let v = VehicleParams::default();
    let cones = course.cones();
    let r = course.cone_radius_m;
    let mut out = Vec::new();
    let steps = ((x1 - x0) / 0.1) as usize;
    for i in 0..=steps {
        let x = x0 + i as f64 * 0.1;
        let p = path.at(x);
        let heading = p.slope.atan();
        let ahead = v.footprint_centre_ahead_m();
        let fp = Footprint {
            x_m: x + ahead * heading.cos(),
            y_m: p.y_m + ahead * heading.sin(),
            heading_rad: heading,
            length_m: v.length_m,
            width_m: v.width_m,
        };
        for c in &cones {
            if footprint_hits_circle(&fp, c.x_m, c.y_m, r) {
                out.push((x, format!("cone at ({}, {})", c.x_m, c.y_m)));
            }
        }
        for (k, s) in course.cone_sets.iter().enumerate() {
            if footprint_hits_aabb(&fp, s.x_start_m, s.x_end_m, s.y_min_m, s.y_max_m) {
                out.push((x, format!("set {k}")));
            }
        }
    }
    out
}

#[test]
fn a_straight_empty_road_gives_a_straight_path() {
    // The slalom before its first set (the car's nose stays short of it).
    let course = builtin("slalom");
    let shape = CarShape::of(&VehicleParams::default());
    for y0 in [0.0, 1.3] {
        let corridor = Corridor::new(&course, &shape, 0.0, 50.0, y0);
        let path = plan(&corridor, &request(y0, 0.02)).unwrap_or_else(|e| panic!("{e}"));
        // Within the interior point's tolerance: on an almost flat objective
        // the solver stops short (5 mm at y = 0, 18 mm at y = 1.3 over 50 m
        // measured; curvature ~1e-5/m), a straight line to any driver.
        let worst = path
            .samples()
            .map(|(_, y)| (y - y0).abs())
            .fold(0.0, f64::max);
        assert!(worst < 3e-2, "y drifts {worst} m from {y0}");
        let bend = (0..500)
            .map(|i| path.at(i as f64 * 0.1).curvature_per_m.abs())
            .fold(0.0, f64::max);
        assert!(bend < 1e-3, "curvature {bend}");
    }
}

#[test]
fn paths_stay_clear_of_every_cone_within_the_curvature_bound() {
    let shape = CarShape::of(&VehicleParams::default());
    for (name, kmh) in [("slalom", 60.0), ("iso3888-1", 30.0), ("iso3888-2", 30.0)] {
        let course = builtin(name);
        let v: f64 = kmh / 3.6;
        let kappa = LATERAL_ACCEL_SHARE * 9.81 / (v * v);
        let corridor = Corridor::new(
            &course,
            &shape,
            course.start.x_m,
            course.finish_x_m + 5.0,
            course.start.y_m,
        );
        let path = plan(
            &corridor.with_margin(0.1),
            &request(course.start.y_m, kappa),
        )
        .unwrap_or_else(|e| panic!("{name}: {e}"));
        let hits = contacts(&course, &path, course.start.x_m, course.finish_x_m);
        assert!(hits.is_empty(), "{name}: {:?}", &hits[..hits.len().min(5)]);
        // Curvature from the samples themselves, and from the interpolant.
        let ys: Vec<(f64, f64)> = path.samples().collect();
        for w in ys.windows(3) {
            let h = w[1].0 - w[0].0;
            let y2 = (w[0].1 - 2.0 * w[1].1 + w[2].1) / (h * h);
            assert!(
                y2.abs() <= kappa * (1.0 + 1e-4) + 1e-7,
                "{name}: y'' {y2} > {kappa}"
            );
        }
        let peak = (0..2000)
            .map(|i| {
                path.at(course.start.x_m + i as f64 * 0.1)
                    .curvature_per_m
                    .abs()
            })
            .fold(0.0, f64::max);
        assert!(peak <= kappa * 1.001, "{name}: {peak} > {kappa}");
    }
}

#[test]
fn two_opposite_sets_three_metres_apart_are_diagnosed() {
    let mut course = builtin("slalom");
    course.cone_sets.truncate(2);
    let gap_start = course.cone_sets[0].x_end_m + 3.0;
    let s = &mut course.cone_sets[1];
    let len = s.x_end_m - s.x_start_m;
    s.x_start_m = gap_start;
    s.x_end_m = gap_start + len;
    assert_eq!(s.pass, PassSide::Right);
    let shape = CarShape::of(&VehicleParams::default());
    let corridor = Corridor::new(&course, &shape, 0.0, 150.0, 0.0);
    let kappa = LATERAL_ACCEL_SHARE * 9.81 / (30.0f64 / 3.6).powi(2);
    assert_eq!(
        plan(&corridor, &request(0.0, kappa)),
        Err(PlanError::Infeasible)
    );
    match diagnose(&corridor, &request(0.0, kappa)) {
        Diagnosis::NoRoom {
            x_m, lower, upper, ..
        } => {
            // The 4.5 m car cannot be above set 1 and below set 2 at once.
            assert!((78.0..=86.0).contains(&x_m), "{x_m}");
            assert_eq!(lower, Some(Source::Set(0)));
            assert_eq!(upper, Some(Source::Set(1)));
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn a_lane_change_too_sharp_for_the_speed_reports_the_curvature_it_needs() {
    // ISO 3888-2: 1 m + lane widths of offset in 13.5 m.
    let course = builtin("iso3888-2");
    let shape = CarShape::of(&VehicleParams::default());
    let corridor = Corridor::new(&course, &shape, course.start.x_m, 70.0, 0.0);
    let (needed, x) =
        least_peak_curvature(&corridor, &request(0.0, 1.0)).unwrap_or_else(|e| panic!("{e}"));
    assert!(needed > 0.005 && needed < 0.1, "{needed}");
    assert!((0.0..=66.0).contains(&x), "{x}");
    // Just below it the QP is infeasible, just above it is not.
    assert!(plan(&corridor, &request(0.0, needed * 0.97)).is_err());
    assert!(plan(&corridor, &request(0.0, needed * 1.03)).is_ok());
}

#[test]
fn least_peak_curvature_of_the_shipped_courses() {
    // The numbers of docs/experts.md ("What the courses ask of the tyres").
    let shape = CarShape::of(&VehicleParams::default());
    for name in ["slalom", "iso3888-1", "iso3888-2"] {
        let course = builtin(name);
        let corridor = Corridor::new(
            &course,
            &shape,
            course.start.x_m,
            course.finish_x_m + 10.0,
            course.start.y_m,
        );
        let t = std::time::Instant::now();
        let (kappa, x) =
            least_peak_curvature(&corridor, &request(0.0, 1.0)).unwrap_or_else(|e| panic!("{e}"));
        let lp_s = t.elapsed().as_secs_f64();
        let t = std::time::Instant::now();
        let planned = plan(&corridor.with_margin(0.5), &request(0.0, 0.0283)).is_ok();
        let qp_s = t.elapsed().as_secs_f64();
        let a = |kmh: f64| kappa * (kmh / 3.6f64).powi(2);
        eprintln!(
            "{name}: least peak curvature {kappa:.4}/m at x = {x:.1} m: a_y {:.2} / {:.2} / {:.2} / {:.2} m/s² at 15/30/45/60 km/h; {} stations; LP {:.1} ms, QP {:.1} ms (feasible at 60: {planned})",
            a(15.0),
            a(30.0),
            a(45.0),
            a(60.0),
            corridor.stations.len(),
            lp_s * 1e3,
            qp_s * 1e3
        );
        assert!(kappa > 0.0);
    }
}
