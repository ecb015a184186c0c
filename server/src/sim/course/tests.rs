//! Tests of course loading, validation and the shipped course files.
#![allow(clippy::unwrap_used, clippy::expect_used)]
use super::*;
use std::path::PathBuf;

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
