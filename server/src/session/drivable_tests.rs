//! The drivability check on the shipped slalom and on a course no car can
//! drive.

use super::*;
use crate::sim::course::PassSide;

fn slalom() -> Course {
    Course::default_slalom().unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn the_experts_drive_the_slalom_cleanly_at_every_speed() {
    let v = check(&slalom(), &PlantParams::default(), &CheckSpeeds::default());
    assert!(v.is_drivable(), "{:#?}", v.describe(&slalom()));
    assert_eq!(v.runs, 4 * 4 * DEFAULT_SEEDS as usize);
}

#[test]
fn two_opposite_sets_three_metres_apart_are_refused_with_set_and_speed() {
    let mut course = slalom();
    course.cone_sets.truncate(2);
    let start = course.cone_sets[0].x_end_m + 3.0;
    let s = &mut course.cone_sets[1];
    assert_eq!(s.pass, PassSide::Right);
    let len = s.x_end_m - s.x_start_m;
    (s.x_start_m, s.x_end_m) = (start, start + len);
    course.finish_x_m = s.x_end_m + 20.0;
    assert!(course.validate().is_ok());
    let speeds = CheckSpeeds {
        speeds_kmh: vec![30.0],
        seeds: 1,
    };
    let v = check(&course, &PlantParams::default(), &speeds);
    assert!(!v.is_drivable());
    assert_eq!(v.problems.len(), 4, "every expert");
    let words = v.describe(&course);
    for (p, w) in v.problems.iter().zip(&words) {
        assert_eq!(p.speed_kmh, 30.0);
        assert!(matches!(p.fault, Fault::Infeasible(_)), "{w}");
        assert!(w.contains("at 30 km/h"), "{w}");
        assert!(w.contains("cone set 1 (\"set 1\")"), "{w}");
        assert!(w.contains("cone set 2 (\"set 2\")"), "{w}");
        assert!(w.contains("does not fit"), "{w}");
    }
    assert!(words[0].starts_with("expert d1"), "{}", words[0]);
}

#[test]
fn a_cone_hit_names_the_expert_the_row_and_the_speed() {
    let course = slalom();
    let p = Problem {
        expert: "d3".into(),
        speed_kmh: 45.0,
        seed: 2,
        fault: Fault::Cone {
            source: Source::Set(1),
            x_m: 140.31,
        },
    };
    assert_eq!(
        p.describe(&course),
        "expert d3 at 45 km/h (seed 2): hit a cone of cone set 2 (\"set 2\") with the car at x = 140.3 m"
    );
}
