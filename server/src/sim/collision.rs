//! Collision checks between the car footprint and the course: cones (circles),
//! cone-set areas (axis-aligned boxes) and the road edge, plus the per-run
//! [`ConeHitTracker`] that turns contacts into "new hit" events.
//!
//! Pure geometry in the course frame (x forward, y left, heading from +x
//! counter-clockwise). Touching counts as a hit: a footprint whose edge meets
//! a cone's base circle exactly has hit it. The hot path ([`ConeHitTracker::update`],
//! 30 Hz × hundreds of sessions) does not allocate; it must stay free of I/O,
//! clocks and vehicle dynamics.

use crate::sim::course::{Course, Road};

/// The car's outline on the ground: an oriented rectangle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Footprint {
    /// Centre of the rectangle (not necessarily the centre of gravity), x, metres.
    pub x_m: f64,
    /// Centre of the rectangle, y, metres.
    pub y_m: f64,
    /// Heading of the long axis from +x, counter-clockwise, radians.
    pub heading_rad: f64,
    /// Length along the heading, metres.
    pub length_m: f64,
    /// Width across the heading, metres.
    pub width_m: f64,
}

/// A footprint with its trigonometry done once, for several tests in a row.
#[derive(Debug, Clone, Copy)]
struct Oriented {
    x: f64,
    y: f64,
    cos: f64,
    sin: f64,
    half_len: f64,
    half_wid: f64,
    /// Half extents of the footprint's axis-aligned bounding box.
    reach_x: f64,
    reach_y: f64,
}

impl Oriented {
    fn new(fp: &Footprint) -> Self {
        let (sin, cos) = fp.heading_rad.sin_cos();
        let half_len = 0.5 * fp.length_m;
        let half_wid = 0.5 * fp.width_m;
        Oriented {
            x: fp.x_m,
            y: fp.y_m,
            cos,
            sin,
            half_len,
            half_wid,
            reach_x: half_len * cos.abs() + half_wid * sin.abs(),
            reach_y: half_len * sin.abs() + half_wid * cos.abs(),
        }
    }

    /// Closest-point test: the circle centre expressed in the car frame,
    /// clamped to the rectangle, is within `r` of the centre.
    fn hits_circle(&self, cx: f64, cy: f64, r: f64) -> bool {
        let (dx, dy) = (cx - self.x, cy - self.y);
        let along = self.cos * dx + self.sin * dy;
        let across = -self.sin * dx + self.cos * dy;
        let ex = along.abs() - self.half_len;
        let ey = across.abs() - self.half_wid;
        let (ex, ey) = (ex.max(0.0), ey.max(0.0));
        ex * ex + ey * ey <= r * r
    }

    /// Separating axis theorem with the four candidate axes of two
    /// rectangles: world x, world y, car forward, car left.
    fn hits_aabb(&self, x_min: f64, x_max: f64, y_min: f64, y_max: f64) -> bool {
        // World axes: the footprint's bounding box against the box.
        if self.x - self.reach_x > x_max || self.x + self.reach_x < x_min {
            return false;
        }
        if self.y - self.reach_y > y_max || self.y + self.reach_y < y_min {
            return false;
        }
        // Car axes: the box's projection radius against the footprint's.
        let (bx, by) = (
            0.5 * (x_min + x_max) - self.x,
            0.5 * (y_min + y_max) - self.y,
        );
        let (hx, hy) = (0.5 * (x_max - x_min), 0.5 * (y_max - y_min));
        let (c, s) = (self.cos.abs(), self.sin.abs());
        let along = (self.cos * bx + self.sin * by).abs();
        if along > self.half_len + hx * c + hy * s {
            return false;
        }
        let across = (-self.sin * bx + self.cos * by).abs();
        across <= self.half_wid + hx * s + hy * c
    }
}

/// True if the footprint touches or overlaps the circle (a cone's base).
pub fn footprint_hits_circle(fp: &Footprint, cx_m: f64, cy_m: f64, radius_m: f64) -> bool {
    Oriented::new(fp).hits_circle(cx_m, cy_m, radius_m)
}

/// True if the footprint touches or overlaps the axis-aligned box (a cone
/// set's area). A degenerate box (`y_min_m == y_max_m`, a single row) works.
pub fn footprint_hits_aabb(
    fp: &Footprint,
    x_min_m: f64,
    x_max_m: f64,
    y_min_m: f64,
    y_max_m: f64,
) -> bool {
    Oriented::new(fp).hits_aabb(x_min_m, x_max_m, y_min_m, y_max_m)
}

/// True if any part of the footprint is outside the road strip. Both are
/// convex and the road is axis-aligned, so this is the footprint's bounding
/// box against the road; touching the edge is still on the road.
pub fn off_road(road: &Road, fp: &Footprint) -> bool {
    let o = Oriented::new(fp);
    o.x - o.reach_x < road.x_start_m
        || o.x + o.reach_x > road.x_end_m
        || o.y - o.reach_y < road.y_min_m
        || o.y + o.reach_y > road.y_max_m
}

/// A new contact reported by [`ConeHitTracker::update`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum HitEvent {
    /// A cone touched for the first time in this run.
    Cone {
        /// Index into [`Course::cones`].
        index: usize,
        /// Cone position, x, metres.
        x_m: f64,
        /// Cone position, y, metres.
        y_m: f64,
        /// The set the cone lines, `None` for a boundary cone.
        set: Option<usize>,
    },
    /// The footprint entered a cone set's area (once per entry: leaving and
    /// entering again counts again).
    EnterSet {
        /// Index into `Course::cone_sets`.
        set: usize,
    },
}

#[derive(Debug, Clone, Copy)]
struct TrackedCone {
    x: f64,
    y: f64,
    index: usize,
    set: Option<usize>,
}

#[derive(Debug, Clone, Copy)]
struct Area {
    x_min: f64,
    x_max: f64,
    y_min: f64,
    y_max: f64,
}

/// Remembers which cones were hit and whether the car is inside each set's
/// area, so that each call reports only new events.
///
/// Broad phase: cones are sorted by x once; each update binary-searches the
/// footprint's x reach and scans only the cones inside it.
#[derive(Debug, Clone)]
pub struct ConeHitTracker {
    /// Sorted by x (then by index, for determinism).
    cones: Vec<TrackedCone>,
    /// `hit[i]` for `cones[i]`: touched earlier in this run.
    hit: Vec<bool>,
    areas: Vec<Area>,
    /// `inside[i]`: the footprint overlapped `areas[i]` at the last update.
    inside: Vec<bool>,
    cone_radius_m: f64,
    cones_hit: usize,
}

impl ConeHitTracker {
    /// A tracker for a (validated) course, with nothing hit yet.
    pub fn new(course: &Course) -> Self {
        let mut cones: Vec<TrackedCone> = course
            .cones()
            .into_iter()
            .enumerate()
            .map(|(index, c)| TrackedCone {
                x: c.x_m,
                y: c.y_m,
                index,
                set: c.set,
            })
            .collect();
        cones.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.index.cmp(&b.index)));
        let areas: Vec<Area> = course
            .cone_sets
            .iter()
            .map(|s| Area {
                x_min: s.x_start_m,
                x_max: s.x_end_m,
                y_min: s.y_min_m,
                y_max: s.y_max_m,
            })
            .collect();
        ConeHitTracker {
            hit: vec![false; cones.len()],
            inside: vec![false; areas.len()],
            cones,
            areas,
            cone_radius_m: course.cone_radius_m,
            cones_hit: 0,
        }
    }

    /// Forgets all hits, for a new run on the same course.
    pub fn reset(&mut self) {
        self.hit.fill(false);
        self.inside.fill(false);
        self.cones_hit = 0;
    }

    /// Distinct cones hit since construction or [`reset`](Self::reset).
    pub fn cones_hit(&self) -> usize {
        self.cones_hit
    }

    /// Checks the footprint and appends the new events to `events` (cones in
    /// x order, then set entries in set order); returns how many it appended.
    /// Allocates nothing once `events` has capacity.
    pub fn update(&mut self, fp: &Footprint, events: &mut Vec<HitEvent>) -> usize {
        let before = events.len();
        let o = Oriented::new(fp);
        let r = self.cone_radius_m;
        let (x_lo, x_hi) = (o.x - o.reach_x - r, o.x + o.reach_x + r);
        let (y_lo, y_hi) = (o.y - o.reach_y - r, o.y + o.reach_y + r);
        let first = self.cones.partition_point(|c| c.x < x_lo);
        for (cone, hit) in self.cones[first..].iter().zip(&mut self.hit[first..]) {
            if cone.x > x_hi {
                break;
            }
            if *hit || cone.y < y_lo || cone.y > y_hi || !o.hits_circle(cone.x, cone.y, r) {
                continue;
            }
            *hit = true;
            self.cones_hit += 1;
            events.push(HitEvent::Cone {
                index: cone.index,
                x_m: cone.x,
                y_m: cone.y,
                set: cone.set,
            });
        }
        for (set, (area, inside)) in self.areas.iter().zip(&mut self.inside).enumerate() {
            let now = o.hits_aabb(area.x_min, area.x_max, area.y_min, area.y_max);
            if now && !*inside {
                events.push(HitEvent::EnterSet { set });
            }
            *inside = now;
        }
        events.len() - before
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::sim::course::{ConeRow, ConeSet, PassSide, StartPose};

    const R: f64 = 0.15;

    /// 4 m × 2 m footprint centred at (x, y): half extents 2 × 1.
    fn fp(x_m: f64, y_m: f64, heading_deg: f64) -> Footprint {
        Footprint {
            x_m,
            y_m,
            heading_rad: heading_deg.to_radians(),
            length_m: 4.0,
            width_m: 2.0,
        }
    }

    #[test]
    fn circle_axis_aligned_edges_and_corners() {
        let f = fp(0.0, 0.0, 0.0);
        // Front edge at x = 2: a cone centred 0.149 m ahead touches, 0.151 m misses.
        assert!(footprint_hits_circle(&f, 2.149, 0.0, R));
        assert!(!footprint_hits_circle(&f, 2.151, 0.0, R));
        // Left edge at y = 1.
        assert!(footprint_hits_circle(&f, -1.5, 1.149, R));
        assert!(!footprint_hits_circle(&f, -1.5, 1.151, R));
        // Corner (2, 1): offset (0.1, 0.1) is √0.02 = 0.1414 m away (hit);
        // (0.11, 0.11) is 0.1556 m away (miss), though each axis alone is
        // within 0.15 m — a box test would wrongly hit.
        assert!(footprint_hits_circle(&f, 2.1, 1.1, R));
        assert!(!footprint_hits_circle(&f, 2.11, 1.11, R));
        // Cone inside the footprint.
        assert!(footprint_hits_circle(&f, 0.5, -0.3, R));
    }

    #[test]
    fn circle_rotated_30_degrees_corner() {
        // Heading 30°: front-left corner = R(30°)·(2, 1)
        //   = (2 cos30 − sin30, 2 sin30 + cos30) = (1.232051, 1.866025).
        // The outward corner diagonal is the local (1, 1)/√2, in the world
        // R(30°)·(1, 1)/√2 = (cos75°, sin75°) = (0.258819, 0.965926).
        // A cone centred d along it from the corner is d from the footprint:
        //   d = 0.149 → (1.270615, 2.009948) hits,
        //   d = 0.151 → (1.271133, 2.011880) misses.
        let f = fp(0.0, 0.0, 30.0);
        assert!(footprint_hits_circle(&f, 1.270615, 2.009948, R));
        assert!(!footprint_hits_circle(&f, 1.271133, 2.011880, R));
        // (2.1, 1.7) lies inside the rotated footprint's bounding box
        // (±2.232 × ±1.866) but its car-frame coordinates are
        // along = 2.1 cos30 + 1.7 sin30 = 2.669 (0.669 past the front edge):
        // far from the car.
        assert!(!footprint_hits_circle(&f, 2.1, 1.7, R));
        // Front edge midpoint R(30°)·(2, 0) = (1.732051, 1.0); 0.149 m further
        // along the heading (cos30, sin30): (1.861090, 1.074500) hits.
        assert!(footprint_hits_circle(&f, 1.861090, 1.074500, R));
        assert!(!footprint_hits_circle(&f, 1.862822, 1.075500, R));
    }

    #[test]
    fn aabb_rotated_45_degrees() {
        // Heading 45°: corners R(45°)·(±2, ±1). Front-left (0.707107, 2.121320)
        // is the highest point, front-right (2.121320, 0.707107) the
        // rightmost; the front edge is the line x + y = 2√2 = 2.828427.
        let f = fp(0.0, 0.0, 45.0);
        // A box just above the front-left corner: the world y axis separates
        // it at y_min = 2.1223, the corner pokes into it at 2.1203.
        assert!(!footprint_hits_aabb(&f, 0.0, 1.5, 2.1223, 3.0));
        assert!(footprint_hits_aabb(&f, 0.0, 1.5, 2.1203, 3.0));
        // A box with its lower-left corner at (1.5, 1.5) is inside the
        // footprint's bounding box (±2.1213) but beyond the front edge
        // (1.5 + 1.5 = 3.0 > 2.828): only the car's forward axis separates
        // it (projection 3/√2 = 2.121 > 2). At (1.4, 1.4): 2.8/√2 = 1.980 < 2.
        assert!(!footprint_hits_aabb(&f, 1.5, 3.0, 1.5, 3.0));
        assert!(footprint_hits_aabb(&f, 1.4, 3.0, 1.4, 3.0));
        // Box containing the footprint.
        assert!(footprint_hits_aabb(&f, -5.0, 5.0, -5.0, 5.0));
    }

    #[test]
    fn aabb_rotated_30_degrees() {
        // Heading 30°: the front-left corner (1.232051, 1.866025) is the
        // highest point.
        let f = fp(0.0, 0.0, 30.0);
        assert!(footprint_hits_aabb(&f, 1.0, 1.5, 1.865, 3.0));
        assert!(!footprint_hits_aabb(&f, 1.0, 1.5, 1.867, 3.0));
        // Box up and to the left, x ∈ [−3, −0.5], y ∈ [y0, y0 + 2]. The left
        // side of the car is v·p = 1 with v = (−sin30, cos30) = (−0.5, 0.866);
        // the box's nearest point on v is (−0.5, y0): 0.25 + 0.866·y0.
        // y0 = 0.90 → 1.029 > 1: separated by the car's left axis only (both
        // world axes overlap). y0 = 0.84 → 0.977 < 1: overlap on v, and on
        // u = (0.866, 0.5) the box spans [−2.18, 0.99] within ±2: hit.
        assert!(!footprint_hits_aabb(&f, -3.0, -0.5, 0.90, 2.90));
        assert!(footprint_hits_aabb(&f, -3.0, -0.5, 0.84, 2.84));
    }

    #[test]
    fn aabb_degenerate_row() {
        // A zero-height area (single row of cones at y = 1.5).
        let f = fp(10.0, 0.0, 0.0);
        assert!(!footprint_hits_aabb(&f, 0.0, 20.0, 1.5, 1.5));
        let f = fp(10.0, 0.6, 0.0);
        assert!(footprint_hits_aabb(&f, 0.0, 20.0, 1.5, 1.5));
    }

    #[test]
    fn off_road_checks_every_corner() {
        let road = Road {
            x_start_m: -10.0,
            x_end_m: 10.0,
            y_min_m: -3.0,
            y_max_m: 3.0,
        };
        // Left edge at y + 1: touching y = 3 is still on the road.
        assert!(!off_road(&road, &fp(0.0, 2.0, 0.0)));
        assert!(off_road(&road, &fp(0.0, 2.01, 0.0)));
        assert!(off_road(&road, &fp(0.0, -2.01, 0.0)));
        assert!(off_road(&road, &fp(8.01, 0.0, 0.0)));
        // At 45° the corners reach ±3/√2 = ±2.1213 in y.
        assert!(!off_road(&road, &fp(0.0, 0.87, 45.0))); // 2.9913
        assert!(off_road(&road, &fp(0.0, 0.89, 45.0))); // 3.0113
    }

    /// Road x −10..50, y −5..5; one set 10..20 × −1..1 at ≤ 5 m spacing
    /// (cones (10|15|20, ±1)), one row (0, 3)–(10, 3) of 3 cones.
    fn small_course() -> Course {
        let course = Course {
            name: "small".into(),
            description: String::new(),
            road: Road {
                x_start_m: -10.0,
                x_end_m: 50.0,
                y_min_m: -5.0,
                y_max_m: 5.0,
            },
            start: StartPose {
                x_m: -5.0,
                y_m: 0.0,
                heading_rad: 0.0,
            },
            finish_x_m: 30.0,
            cone_radius_m: R,
            cone_sets: vec![ConeSet {
                name: "set".into(),
                x_start_m: 10.0,
                x_end_m: 20.0,
                y_min_m: -1.0,
                y_max_m: 1.0,
                pass: PassSide::Right,
                cone_spacing_m: 5.0,
            }],
            boundary_cones: vec![ConeRow {
                x_start_m: 0.0,
                y_start_m: 3.0,
                x_end_m: 10.0,
                y_end_m: 3.0,
                count: 3,
            }],
        };
        course.validate().unwrap();
        course
    }

    fn cone_indices(events: &[HitEvent]) -> Vec<usize> {
        events
            .iter()
            .filter_map(|e| match e {
                HitEvent::Cone { index, .. } => Some(*index),
                HitEvent::EnterSet { .. } => None,
            })
            .collect()
    }

    #[test]
    fn tracker_reports_each_cone_once_and_each_entry() {
        let course = small_course();
        let cones = course.cones();
        // Order: y_min side (10,−1) (15,−1) (20,−1), y_max side (10,1) (15,1)
        // (20,1), then the row (0,3) (5,3) (10,3).
        assert_eq!(cones.len(), 9);
        let mut t = ConeHitTracker::new(&course);
        let mut ev = Vec::with_capacity(16);

        // Front edge (x + 2) at 9.84: 0.16 m short of the first cones.
        assert_eq!(t.update(&fp(7.84, 0.0, 0.0), &mut ev), 0);
        // Front at 9.86: the cones at (10, ±1) sit on the side lines' extension,
        // 0.14 m ahead: both hit; the area (from x = 10) not yet entered.
        assert_eq!(t.update(&fp(7.86, 0.0, 0.0), &mut ev), 2);
        assert_eq!(cone_indices(&ev), [0, 3]);
        assert!(matches!(
            ev[0],
            HitEvent::Cone {
                x_m: 10.0,
                y_m: -1.0,
                set: Some(0),
                ..
            }
        ));
        // Same pose again: nothing new.
        ev.clear();
        assert_eq!(t.update(&fp(7.86, 0.0, 0.0), &mut ev), 0);
        // Front at 10.5: inside the area.
        assert_eq!(t.update(&fp(8.5, 0.0, 0.0), &mut ev), 1);
        assert_eq!(ev, [HitEvent::EnterSet { set: 0 }]);
        ev.clear();
        // Still inside: no new entry.
        assert_eq!(t.update(&fp(9.0, 0.0, 0.0), &mut ev), 0);
        // Leave sideways (left edge at y = −1.2 < −1.15, clear of the cones
        // too), then come back: a second entry.
        assert_eq!(t.update(&fp(9.0, -2.2, 0.0), &mut ev), 0);
        assert_eq!(t.update(&fp(9.0, 0.0, 0.0), &mut ev), 1);
        assert_eq!(ev, [HitEvent::EnterSet { set: 0 }]);
        ev.clear();
        // Up to the row at y = 3: left edge at 2.9, 0.1 m from (5, 3).
        assert_eq!(t.update(&fp(5.0, 1.9, 0.0), &mut ev), 1);
        assert!(matches!(
            ev[0],
            HitEvent::Cone {
                index: 7,
                set: None,
                ..
            }
        ));
        assert_eq!(t.cones_hit(), 3);

        t.reset();
        assert_eq!(t.cones_hit(), 0);
        ev.clear();
        assert_eq!(t.update(&fp(7.86, 0.0, 0.0), &mut ev), 2);
    }

    #[test]
    fn tracker_matches_brute_force() {
        // Sweep a weaving, rotating footprint through the slalom and compare
        // the broad-phase tracker with testing every cone every time.
        let course = Course::default_slalom().unwrap();
        let cones = course.cones();
        let mut t = ConeHitTracker::new(&course);
        let mut seen = vec![false; cones.len()];
        let mut ev = Vec::new();
        let mut total = 0;
        for step in 0..3000 {
            let s = f64::from(step);
            let f = fp(
                -10.0 + 0.1 * s,
                3.0 * (0.01 * s).sin(),
                40.0 * (0.013 * s).cos(),
            );
            ev.clear();
            t.update(&f, &mut ev);
            let mut expected: Vec<usize> = Vec::new();
            for (i, c) in cones.iter().enumerate() {
                if !seen[i] && footprint_hits_circle(&f, c.x_m, c.y_m, course.cone_radius_m) {
                    seen[i] = true;
                    expected.push(i);
                }
            }
            let mut got = cone_indices(&ev);
            got.sort_unstable();
            assert_eq!(got, expected, "step {step}");
            total += expected.len();
        }
        assert!(total > 5, "the sweep should hit some cones, hit {total}");
        assert_eq!(t.cones_hit(), total);
    }
}
