//! Courses generated from a seed (`drivecoach course generate`): the
//! paper's slalom, ISO 3888-1-like double lane changes, ISO 3888-2-like
//! obstacle avoidance, or a mixed sequence, with their dimensions drawn
//! from documented ranges.
//!
//! Every course is built from two lateral *bands* of width `W` side by
//! side: band A, `y ∈ [−W/2, W/2]` (where the car starts, at `y = 0`), and
//! band B, `y ∈ [W/2, 3W/2]`. Each cone set fills one band over its length
//! and is passed on the other band's side, so the car weaves between the
//! two lanes the bands leave free; the road adds a free lane of width `G`
//! outside each band. With probability ½ the whole course is mirrored
//! (`y → −y`, pass sides swapped).
//!
//! | quantity | range | why |
//! |---|---|---|
//! | band width `W` | 2.6–3.6 m | the lane the car passes in is a band: ≥ 1.1·w + 0.25 = 2.23 m (ISO 3888-2's narrowest, w = 1.8 m) with room to spare |
//! | free lane outside the bands `G` | 2.6–3.4 m | the same, and above the 2 m the validator requires |
//! | set length | 8–20 m (obstacle 8–14 m) | the paper's sets are 20 m, ISO 3888's lanes 11–30 m |
//! | gap between sets | 45–70 m (obstacle and lane change 40–55 m) | a lateral move of `W` with a quintic lane change keeps the peak lateral acceleration 5.77·W·v²/L² ≤ 4 m/s² at 60 km/h for L ≥ 45 m at `W` = 3.6 m |
//! | first set | 50–70 m after the start | room to reach the speed and settle |
//! | finish | 20–40 m after the last set | the car clears the last set on the road |
//! | sets (slalom, mixed) | 3–5 (slalom), 2–5 (mixed) | |
//!
//! A double lane change adds boundary rows marking its entry lane (15 m of
//! cones on both sides of band A, ending 45 m before the first set, which is
//! 65–75 m after the start) and the outer
//! edge of its exit lane (along the last set, `G/2` outside band A).
//!
//! Pure: randomness only from the RNG passed in.

use rand::Rng;
use serde::{Deserialize, Serialize};

use super::{ConeRow, ConeSet, Course, PassSide, Road, StartPose};

/// What kind of course to generate.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema, clap::ValueEnum,
)]
#[serde(rename_all = "kebab-case")]
pub enum CourseKind {
    /// 3–5 sets alternating between the bands (the paper's slalom).
    Slalom,
    /// Out to band B and back, between boundary rows (ISO 3888-1-like).
    DoubleLaneChange,
    /// One obstacle in the lane, passed, and the return (ISO 3888-2-like).
    Obstacle,
    /// 2–5 sets, each in a band drawn at random.
    Mixed,
}

impl CourseKind {
    /// The name in course names.
    pub fn name(self) -> &'static str {
        match self {
            Self::Slalom => "slalom",
            Self::DoubleLaneChange => "double-lane-change",
            Self::Obstacle => "obstacle",
            Self::Mixed => "mixed",
        }
    }
}

/// Cone radius of generated courses, m.
const CONE_RADIUS_M: f64 = 0.15;
/// Cone spacing along set edges, m.
const CONE_SPACING_M: f64 = 2.5;

fn draw(rng: &mut impl Rng, lo: f64, hi: f64) -> f64 {
    lo + (hi - lo) * rng.random::<f64>()
}

/// Mixed into a generator seed, so a course's draws are not those of a
/// trial with the same seed.
const COURSE_SALT: u64 = 0xC0_5E;

/// The course `drivecoach course generate --seed S --kind K` writes: the
/// same for the same kind and seed.
pub fn generated(kind: CourseKind, seed: u64) -> Course {
    use rand::SeedableRng;
    let mut rng =
        rand_chacha::ChaCha8Rng::seed_from_u64(crate::sim::seed::mix_seed(seed, COURSE_SALT));
    generate(kind, seed, &mut rng)
}

/// The kinds in turn, for a set of generated courses.
pub const KINDS: [CourseKind; 4] = [
    CourseKind::Slalom,
    CourseKind::DoubleLaneChange,
    CourseKind::Obstacle,
    CourseKind::Mixed,
];

/// A course of `kind`, named after it and `seed`, from `rng`.
pub fn generate(kind: CourseKind, seed: u64, rng: &mut impl Rng) -> Course {
    let w = draw(rng, 2.6, 3.6);
    let g = draw(rng, 2.6, 3.4);
    let (count, length, gap) = match kind {
        CourseKind::Slalom => (rng.random_range(3..=5), (8.0, 20.0), (45.0, 70.0)),
        CourseKind::Mixed => (rng.random_range(2..=5), (8.0, 20.0), (45.0, 70.0)),
        CourseKind::DoubleLaneChange => (2, (10.0, 20.0), (40.0, 55.0)),
        CourseKind::Obstacle => (2, (8.0, 14.0), (40.0, 55.0)),
    };
    // Bands: the first set is in band A (the car starts in its lane and
    // must leave it); then alternate, or (mixed) draw each.
    let mut bands = vec![false];
    for k in 1..count {
        let b = match kind {
            CourseKind::Mixed => rng.random::<bool>(),
            _ => k % 2 == 1,
        };
        bands.push(b);
    }
    // A double lane change's entry lane ends 45 m before its first set.
    let mut x = match kind {
        CourseKind::DoubleLaneChange => draw(rng, 65.0, 75.0),
        _ => draw(rng, 50.0, 70.0),
    };
    let mut sets = Vec::with_capacity(count);
    for (k, &in_b) in bands.iter().enumerate() {
        let len = draw(rng, length.0, length.1);
        let (y_min, y_max, pass) = if in_b {
            (w / 2.0, 1.5 * w, PassSide::Right)
        } else {
            (-w / 2.0, w / 2.0, PassSide::Left)
        };
        sets.push(ConeSet {
            name: format!("set {}", k + 1),
            x_start_m: x,
            x_end_m: x + len,
            y_min_m: y_min,
            y_max_m: y_max,
            pass,
            cone_spacing_m: CONE_SPACING_M,
        });
        x += len + draw(rng, gap.0, gap.1);
    }
    let last_end = sets.last().map_or(x, |s| s.x_end_m);
    let finish = last_end + draw(rng, 20.0, 40.0);
    let mut boundary = Vec::new();
    if kind == CourseKind::DoubleLaneChange {
        // The entry lane: band A between rows over 15 m, ending 45 m
        // before set 1 (room to change lanes at 60 km/h, see the table).
        let x0 = sets[0].x_start_m - 60.0;
        for y in [-w / 2.0, w / 2.0] {
            boundary.push(ConeRow {
                x_start_m: x0,
                y_start_m: y,
                x_end_m: x0 + 15.0,
                y_end_m: y,
                count: 7,
            });
        }
        // The exit lane's outer edge along the last set, half a free lane
        // outside band A: the exit lane is W + G/2 wide (ISO 3888-1's exit
        // lane is the widest of its lanes too).
        let last = &sets[sets.len() - 1];
        let y = -w / 2.0 - g / 2.0;
        boundary.push(ConeRow {
            x_start_m: last.x_start_m,
            y_start_m: y,
            x_end_m: last.x_end_m,
            y_end_m: y,
            count: 7,
        });
    }
    let mut course = Course {
        name: format!("generated-{}-{seed}", kind.name()),
        description: format!(
            "Generated by `drivecoach course generate --seed {seed} --kind {}`: bands {w:.2} m wide, free lanes {g:.2} m, {} sets.",
            kind.name(),
            sets.len()
        ),
        road: Road {
            x_start_m: -20.0,
            x_end_m: finish + 20.0,
            y_min_m: -w / 2.0 - g,
            y_max_m: 1.5 * w + g,
        },
        start: StartPose {
            x_m: 0.0,
            y_m: 0.0,
            heading_rad: 0.0,
        },
        finish_x_m: finish,
        cone_radius_m: CONE_RADIUS_M,
        cone_sets: sets,
        boundary_cones: boundary,
    };
    if rng.random::<bool>() {
        mirror(&mut course);
    }
    course
}

/// The course reflected in the x axis: `y → −y`, pass sides swapped.
pub fn mirror(c: &mut Course) {
    let r = &mut c.road;
    (r.y_min_m, r.y_max_m) = (-r.y_max_m, -r.y_min_m);
    c.start.y_m = -c.start.y_m;
    c.start.heading_rad = -c.start.heading_rad;
    for s in &mut c.cone_sets {
        (s.y_min_m, s.y_max_m) = (-s.y_max_m, -s.y_min_m);
        s.pass = match s.pass {
            PassSide::Left => PassSide::Right,
            PassSide::Right => PassSide::Left,
        };
    }
    for b in &mut c.boundary_cones {
        (b.y_start_m, b.y_end_m) = (-b.y_start_m, -b.y_end_m);
    }
}

#[cfg(test)]
mod tests {
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    use super::*;

    const KINDS: [CourseKind; 4] = [
        CourseKind::Slalom,
        CourseKind::DoubleLaneChange,
        CourseKind::Obstacle,
        CourseKind::Mixed,
    ];

    fn course(kind: CourseKind, seed: u64) -> Course {
        generate(kind, seed, &mut ChaCha8Rng::seed_from_u64(seed))
    }

    #[test]
    fn every_generated_course_is_valid_and_survives_its_json() {
        for kind in KINDS {
            for seed in 0..250 {
                let c = course(kind, seed);
                c.validate()
                    .unwrap_or_else(|e| panic!("{} seed {seed}: {e}", kind.name()));
                let json = serde_json::to_string(&c).unwrap_or_else(|e| panic!("{e}"));
                let back = Course::from_json_str(&json).unwrap_or_else(|e| panic!("{e}"));
                assert_eq!(back, c);
            }
        }
    }

    #[test]
    fn dimensions_stay_in_their_documented_ranges() {
        let (mut mirrored, mut plain) = (0, 0);
        for seed in 0..200 {
            let c = course(CourseKind::Slalom, seed);
            assert!((3..=5).contains(&c.cone_sets.len()));
            for s in &c.cone_sets {
                let band = s.y_max_m - s.y_min_m;
                assert!((2.6..=3.6).contains(&band), "{band}");
                assert!((8.0..=20.0).contains(&(s.x_end_m - s.x_start_m)));
            }
            for pair in c.cone_sets.windows(2) {
                let gap = pair[1].x_start_m - pair[0].x_end_m;
                assert!((45.0..=70.0).contains(&gap), "{gap}");
                assert_ne!(pair[0].pass, pair[1].pass, "a slalom alternates");
            }
            let first = &c.cone_sets[0];
            assert!((50.0..=70.0).contains(&first.x_start_m));
            let dlc = course(CourseKind::DoubleLaneChange, seed);
            let entry_end = dlc.boundary_cones[0].x_end_m;
            assert!((dlc.cone_sets[0].x_start_m - entry_end - 45.0).abs() < 1e-9);
            // The car starts in the first set's band, on its centre line.
            assert!(first.y_min_m < 0.0 && first.y_max_m > 0.0);
            if first.pass == PassSide::Left {
                plain += 1;
            } else {
                mirrored += 1;
            }
        }
        assert!(
            mirrored > 60 && plain > 60,
            "{mirrored} mirrored, {plain} not"
        );
    }

    #[test]
    fn a_seed_gives_one_course_and_mirroring_twice_is_nothing() {
        assert_eq!(course(CourseKind::Mixed, 7), course(CourseKind::Mixed, 7));
        assert_ne!(course(CourseKind::Mixed, 7), course(CourseKind::Mixed, 8));
        let c = course(CourseKind::DoubleLaneChange, 3);
        assert_eq!(c.boundary_cones.len(), 3);
        let mut twice = c.clone();
        mirror(&mut twice);
        mirror(&mut twice);
        assert_eq!(twice, c);
    }
}
