//! The free corridor of a course for the car's footprint: for each station
//! x on a regular grid (the car's centre of gravity at x), linear bounds on
//! the car's lateral position y from every obstacle the footprint could
//! overlap there — cone sets on their pass side, boundary-row cones, the
//! road edges.
//!
//! The car is a rectangle reaching `front_m` ahead of and `rear_m` behind
//! its centre of gravity, `half_width_m` to each side. At slope y' = tan ψ
//! (small angles: sin ψ ≈ tan ψ, cos ψ ≈ 1), the side of the car at
//! longitudinal offset `s` is at `y + s·y' ± half_width`. An obstacle whose
//! x range overlaps the car's at station x limits that side for the offsets
//! where they overlap; the constraint is linear in `s`, so its two extreme
//! offsets suffice. Each limit is a [`Bound`]: `y + lever·y' ≥ y_m` (lower)
//! or `≤ y_m` (upper). The bounds are linear in the path's samples, which is
//! what the planner's QP (`expert::planner`) needs.
//!
//! Which side of a boundary-row cone the car passes is not in the course
//! file; it is decided here by walking the grid with a *reference* lateral
//! position that moves as little as it must: at each station it stays in
//! the free interval (of the cross-section at that x) nearest to where it
//! was, on the pass side of any set there. A cone above the reference at
//! its x is passed below, and the other way round.
//!
//! Pure geometry: no solver, no vehicle dynamics, no randomness. Must not
//! know about drivers (their margins are applied by [`Corridor::with_margin`]
//! with the margin they ask for).

use crate::sim::course::{Course, PassSide};
use crate::sim::vehicle::VehicleParams;

/// Spacing of the stations, m: fine against the 2.5 m cone spacing and
/// the 4.5 m car, coarse enough that a 300 m course is a 600-variable QP.
pub const STATION_SPACING_M: f64 = 0.5;

/// The room a tightened margin still leaves the car's centre to move in, m
/// (see [`Corridor::with_margin`]).
pub const MIN_ROOM_M: f64 = 0.1;

/// Largest margin kept from a road edge, m: leaving the road is not a cone
/// hit, so a driver keeps only a little from it whatever its clearance.
pub const ROAD_MARGIN_M: f64 = 0.2;

/// The car's outline relative to its centre of gravity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CarShape {
    /// From the centre of gravity forward to the front bumper, m.
    pub front_m: f64,
    /// From the centre of gravity back to the rear bumper, m.
    pub rear_m: f64,
    /// Half the body width, m.
    pub half_width_m: f64,
}

impl CarShape {
    /// The footprint of a car with these parameters (`sim::vehicle`).
    pub fn of(v: &VehicleParams) -> Self {
        let front_m = v.front_bumper_ahead_m();
        Self {
            front_m,
            rear_m: v.length_m - front_m,
            half_width_m: v.width_m / 2.0,
        }
    }
}

/// What a bound comes from, for messages.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Source {
    /// Cone set `i` of the course (its area, widened by the cone radius).
    Set(usize),
    /// A cone of boundary row `i`.
    Row(usize),
    /// The road's right edge (smallest y).
    RoadRight,
    /// The road's left edge (largest y).
    RoadLeft,
}

impl Source {
    /// In words, with the set's name: `set "set 2"`, `boundary row 3`.
    pub fn describe(self, course: &Course) -> String {
        match self {
            Self::Set(i) => course.cone_sets.get(i).map_or_else(
                || format!("cone set {i}"),
                |s| format!("cone set {} (\"{}\")", i + 1, s.name),
            ),
            Self::Row(i) => format!("boundary row {}", i + 1),
            Self::RoadRight => "the right road edge".to_owned(),
            Self::RoadLeft => "the left road edge".to_owned(),
        }
    }

    fn is_road(self) -> bool {
        matches!(self, Self::RoadLeft | Self::RoadRight)
    }
}

/// One linear limit on the car's centre at a station: `y + lever·y' ≥ y_m`
/// for a lower bound, `≤ y_m` for an upper one.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bound {
    /// The limit at zero slope, m.
    pub y_m: f64,
    /// Longitudinal offset of the car's point that meets the obstacle, m
    /// (positive ahead of the centre of gravity).
    pub lever_m: f64,
    /// The obstacle.
    pub source: Source,
}

impl Bound {
    /// The limit on the centre's y at slope `slope`.
    pub fn at_slope(&self, slope: f64) -> f64 {
        self.y_m - self.lever_m * slope
    }
}

/// The bounds at one station.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Station {
    /// Where the car's centre of gravity is, m.
    pub x_m: f64,
    /// Lower limits (obstacles to the car's right).
    pub lower: Vec<Bound>,
    /// Upper limits (obstacles to the car's left).
    pub upper: Vec<Bound>,
}

impl Station {
    /// The tightest lower and upper limit at `slope`, m.
    pub fn limits(&self, slope: f64) -> (f64, f64) {
        let lo = self
            .lower
            .iter()
            .map(|b| b.at_slope(slope))
            .fold(f64::NEG_INFINITY, f64::max);
        let hi = self
            .upper
            .iter()
            .map(|b| b.at_slope(slope))
            .fold(f64::INFINITY, f64::min);
        (lo, hi)
    }

    /// The bound that is tightest at `slope` on each side.
    pub fn binding(&self, slope: f64) -> (Option<&Bound>, Option<&Bound>) {
        let key = |b: &&Bound| b.at_slope(slope);
        let lo = self.lower.iter().max_by(|a, b| key(a).total_cmp(&key(b)));
        let hi = self.upper.iter().min_by(|a, b| key(a).total_cmp(&key(b)));
        (lo, hi)
    }
}

/// The corridor: stations `x_from_m + k·STATION_SPACING_M`.
#[derive(Debug, Clone, PartialEq)]
pub struct Corridor {
    /// The stations, in x order.
    pub stations: Vec<Station>,
}

/// An obstacle as an axis-aligned box with the side the car keeps it on.
#[derive(Debug, Clone, Copy)]
struct Obstacle {
    x_min: f64,
    x_max: f64,
    y_min: f64,
    y_max: f64,
    /// The car passes at larger y (the obstacle is a lower limit).
    car_above: bool,
    source: Source,
}

/// The reference lateral position at each of `xs` (see the module docs).
fn reference(course: &Course, shape: &CarShape, xs: &[f64], y_start_m: f64) -> Vec<f64> {
    let r = course.cone_radius_m;
    let hw = shape.half_width_m;
    let road = &course.road;
    let mut y_ref = y_start_m;
    let mut out = Vec::with_capacity(xs.len());
    for &x in xs {
        // Blocked y intervals of the cross-section at x, and the sides
        // that sets there impose.
        let mut blocked: Vec<(f64, f64)> = Vec::new();
        let mut above = f64::NEG_INFINITY;
        let mut below = f64::INFINITY;
        for s in &course.cone_sets {
            if (s.x_start_m - r..=s.x_end_m + r).contains(&x) {
                blocked.push((s.y_min_m - r, s.y_max_m + r));
                match s.pass {
                    PassSide::Left => above = above.max(s.y_max_m + r),
                    PassSide::Right => below = below.min(s.y_min_m - r),
                }
            }
        }
        for row in &course.boundary_cones {
            let (x0, x1) = (
                row.x_start_m.min(row.x_end_m),
                row.x_start_m.max(row.x_end_m),
            );
            if (x0 - r..=x1 + r).contains(&x) {
                let len = row.x_end_m - row.x_start_m;
                let u = if len.abs() > 1e-9 {
                    ((x - row.x_start_m) / len).clamp(0.0, 1.0)
                } else {
                    0.5
                };
                let y = row.y_start_m + u * (row.y_end_m - row.y_start_m);
                let (ya, yb) = if len.abs() > 1e-9 {
                    (y, y)
                } else {
                    (
                        row.y_start_m.min(row.y_end_m),
                        row.y_start_m.max(row.y_end_m),
                    )
                };
                blocked.push((ya - r, yb + r));
            }
        }
        blocked.sort_by(|a, b| a.0.total_cmp(&b.0));
        // Free intervals of the car's centre.
        let mut free: Vec<(f64, f64)> = Vec::new();
        let mut lo = road.y_min_m;
        for &(b0, b1) in &blocked {
            if b0 > lo {
                free.push((lo + hw, b0 - hw));
            }
            lo = lo.max(b1);
        }
        free.push((lo + hw, road.y_max_m - hw));
        let best = free
            .iter()
            .filter(|(a, b)| *a - hw >= above && *b + hw <= below)
            .map(|&(a, b)| {
                let (a, b) = if a <= b {
                    (a, b)
                } else {
                    let m = 0.5 * (a + b);
                    (m, m)
                };
                (a, b, (y_ref.clamp(a, b) - y_ref).abs())
            })
            .min_by(|p, q| p.2.total_cmp(&q.2));
        if let Some((a, b, _)) = best {
            y_ref = y_ref.clamp(a, b);
        }
        out.push(y_ref);
    }
    out
}

impl Corridor {
    /// The corridor of `course` for a car of `shape` from `x_from_m` to
    /// `x_to_m` (stations every [`STATION_SPACING_M`]), with the car
    /// starting at lateral position `y_start_m`. No margin: the bounds are
    /// where the footprint would touch (see [`Corridor::with_margin`]).
    pub fn new(
        course: &Course,
        shape: &CarShape,
        x_from_m: f64,
        x_to_m: f64,
        y_start_m: f64,
    ) -> Self {
        let h = STATION_SPACING_M;
        let n = (((x_to_m - x_from_m) / h).floor().max(0.0) as usize) + 1;
        let xs: Vec<f64> = (0..n).map(|k| x_from_m + k as f64 * h).collect();
        let refs = reference(course, shape, &xs, y_start_m);
        let r = course.cone_radius_m;
        let mut obstacles: Vec<Obstacle> = course
            .cone_sets
            .iter()
            .enumerate()
            .map(|(i, s)| Obstacle {
                x_min: s.x_start_m - r,
                x_max: s.x_end_m + r,
                y_min: s.y_min_m - r,
                y_max: s.y_max_m + r,
                car_above: s.pass == PassSide::Left,
                source: Source::Set(i),
            })
            .collect();
        for (i, row) in course.boundary_cones.iter().enumerate() {
            for (cx, cy) in row.cone_positions() {
                let k = (((cx - x_from_m) / h).round().max(0.0) as usize).min(n - 1);
                let y_ref = refs.get(k).copied().unwrap_or(y_start_m);
                obstacles.push(Obstacle {
                    x_min: cx - r,
                    x_max: cx + r,
                    y_min: cy - r,
                    y_max: cy + r,
                    car_above: y_ref > cy,
                    source: Source::Row(i),
                });
            }
        }
        let hw = shape.half_width_m;
        let road = &course.road;
        let stations = xs
            .iter()
            .map(|&x| {
                let mut st = Station {
                    x_m: x,
                    lower: Vec::new(),
                    upper: Vec::new(),
                };
                for lever in [-shape.rear_m, shape.front_m] {
                    st.lower.push(Bound {
                        y_m: road.y_min_m + hw,
                        lever_m: lever,
                        source: Source::RoadRight,
                    });
                    st.upper.push(Bound {
                        y_m: road.y_max_m - hw,
                        lever_m: lever,
                        source: Source::RoadLeft,
                    });
                }
                for o in &obstacles {
                    let s_lo = (o.x_min - x).max(-shape.rear_m);
                    let s_hi = (o.x_max - x).min(shape.front_m);
                    if s_lo > s_hi {
                        continue;
                    }
                    for lever in [s_lo, s_hi] {
                        if o.car_above {
                            st.lower.push(Bound {
                                y_m: o.y_max + hw,
                                lever_m: lever,
                                source: o.source,
                            });
                        } else {
                            st.upper.push(Bound {
                                y_m: o.y_min - hw,
                                lever_m: lever,
                                source: o.source,
                            });
                        }
                    }
                }
                st
            })
            .collect();
        Self { stations }
    }

    /// The corridor a driver who keeps `margin_m` from every cone plans
    /// in: each cone bound moved inwards by the margin, and the road bounds
    /// by up to [`ROAD_MARGIN_M`]. Where that would leave the centre less
    /// than [`MIN_ROOM_M`] of room (a lane barely wider than the car), the
    /// margin there shrinks so that [`MIN_ROOM_M`] remains (or to zero): a
    /// driver squeezes through the middle of a narrow gate rather than not
    /// at all.
    pub fn with_margin(&self, margin_m: f64) -> Self {
        let stations = self
            .stations
            .iter()
            .map(|st| {
                let (lo, hi) = st.limits(0.0);
                let room = (hi - lo - MIN_ROOM_M).max(0.0);
                // A negative margin (a reckless driver in tests) is kept.
                let m = if margin_m > 0.0 {
                    margin_m.min(0.5 * room)
                } else {
                    margin_m
                };
                let shift = |b: &Bound, sign: f64| Bound {
                    y_m: b.y_m
                        + sign
                            * if b.source.is_road() {
                                m.min(ROAD_MARGIN_M)
                            } else {
                                m
                            },
                    ..*b
                };
                Station {
                    x_m: st.x_m,
                    lower: st.lower.iter().map(|b| shift(b, 1.0)).collect(),
                    upper: st.upper.iter().map(|b| shift(b, -1.0)).collect(),
                }
            })
            .collect();
        Self { stations }
    }
}

#[cfg(test)]
#[path = "corridor_tests.rs"]
mod tests;
