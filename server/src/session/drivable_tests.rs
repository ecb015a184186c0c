//! The drivability check on the shipped courses and on a course no car
//! can drive.

use super::*;
use crate::sim::course::{BUILTIN_COURSES, PassSide};

fn slalom() -> Course {
    Course::default_slalom().unwrap_or_else(|e| panic!("{e}"))
}

/// The shipped courses (embedded in the binary from `courses/`).
fn shipped_courses() -> Vec<Course> {
    BUILTIN_COURSES
        .iter()
        .map(|(name, _)| {
            Course::builtin(name)
                .and_then(Result::ok)
                .unwrap_or_else(|| panic!("built-in course {name}"))
        })
        .collect()
}

/// The check's verdict on `course` at `speeds_kmh` with the default seeds.
fn check_at(course: &Course, speeds_kmh: &[f64]) -> Verdict {
    let speeds = CheckSpeeds {
        speeds_kmh: speeds_kmh.to_vec(),
        seeds: DEFAULT_SEEDS,
    };
    check(course, &PlantParams::default(), &speeds)
}

#[test]
fn every_shipped_course_passes_the_check_experts_included() {
    let courses = shipped_courses();
    let names: Vec<&str> = courses.iter().map(|c| c.name.as_str()).collect();
    assert!(
        ["slalom", "iso3888-1", "iso3888-2"]
            .iter()
            .all(|n| names.contains(n)),
        "{names:?}"
    );
    for course in &courses {
        let v = check_at(course, &DEFAULT_SPEEDS_KMH);
        assert!(
            v.is_drivable(),
            "{}: {:#?}",
            course.name,
            v.describe(course)
        );
        assert_eq!(v.runs, 4 * 4 * DEFAULT_SEEDS as usize, "{}", course.name);
    }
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
