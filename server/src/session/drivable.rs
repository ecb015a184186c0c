//! Can the synthetic experts drive a course cleanly? The check every
//! shipped or accepted course must pass (DESIGN.md, Course): experts d1–d4
//! each drive it in demo sessions at each speed of [`CheckSpeeds`]
//! (constant speed, cruise control, a few seeds each), and every cone
//! touched, set entered, road edge crossed or finish not reached is a
//! [`Problem`] that names the expert, the set or row, the speed and where.
//! Before driving, each expert plans (`expert::route`); a plan that the
//! corridor does not admit is reported with the planner's diagnosis (where
//! it is too narrow, or the lateral acceleration it needs against what the
//! tyres give).
//!
//! Speeds: a course must be drivable over 15–60 km/h, the band of the
//! paper's trials and of the random speed profiles; it is checked at
//! [`DEFAULT_SPEEDS_KMH`]. Callers may ask for other speeds.
//!
//! Deterministic (fixed seeds) and pure: runs sessions in memory, no I/O.

use super::messages::Event;
use super::spec::{DriverSpec, ExpertChoice, Mode, SessionSpec, SpeedSpec};
use crate::expert::corridor::Source;
use crate::expert::planner::Diagnosis;
use crate::expert::route::{self, RouteError};
use crate::expert::styles::{self, EXPERT_COUNT};
use crate::sim::course::Course;
use crate::sim::plant::PlantParams;
use crate::sim::time::TICK_HZ;

/// The speeds a course is checked at by default, km/h: the ends and
/// thirds of the 15–60 km/h band.
pub const DEFAULT_SPEEDS_KMH: [f64; 4] = [15.0, 30.0, 45.0, 60.0];

/// Runs per expert and speed, with seeds 1..=N: motor noise differs
/// between them, so a course that is clean only by luck shows.
pub const DEFAULT_SEEDS: u64 = 2;

/// A run that has not finished after this long has failed, s (the
/// longest course at 15 km/h takes about a minute).
const MAX_RUN_S: f64 = 120.0;

/// What to check.
#[derive(Debug, Clone, PartialEq)]
pub struct CheckSpeeds {
    /// Constant speeds, km/h.
    pub speeds_kmh: Vec<f64>,
    /// Seeds per expert and speed.
    pub seeds: u64,
}

impl Default for CheckSpeeds {
    fn default() -> Self {
        Self {
            speeds_kmh: DEFAULT_SPEEDS_KMH.to_vec(),
            seeds: DEFAULT_SEEDS,
        }
    }
}

/// What went wrong in one run.
#[derive(Debug, Clone, PartialEq)]
pub enum Fault {
    /// The expert's plan found no path.
    Infeasible(RouteError),
    /// A cone of a set or a boundary row was touched, at the car's x.
    Cone {
        /// The set or row.
        source: Source,
        /// The car's x, m.
        x_m: f64,
    },
    /// The footprint entered a set's area.
    EnteredSet {
        /// Set index.
        set: usize,
        /// The car's x, m.
        x_m: f64,
    },
    /// The car left the road.
    OffRoad {
        /// The car's x, m.
        x_m: f64,
    },
    /// The car did not reach the finish in time.
    NotFinished,
}

/// One problem: who, at what speed, what.
#[derive(Debug, Clone, PartialEq)]
pub struct Problem {
    /// The expert ("d1" … "d4").
    pub expert: String,
    /// Speed, km/h.
    pub speed_kmh: f64,
    /// The run's seed.
    pub seed: u64,
    /// What happened.
    pub fault: Fault,
}

/// The verdict on a course: every problem (empty = drivable).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Verdict {
    /// The course's name.
    pub course: String,
    /// The problems, in expert, speed, seed order.
    pub problems: Vec<Problem>,
    /// Runs made.
    pub runs: usize,
}

impl Verdict {
    /// True if no expert had any problem.
    pub fn is_drivable(&self) -> bool {
        self.problems.is_empty()
    }

    /// The problems as sentences, one per line, with the course's names
    /// for its sets (`course` is the course checked).
    pub fn describe(&self, course: &Course) -> Vec<String> {
        self.problems.iter().map(|p| p.describe(course)).collect()
    }
}

impl Problem {
    /// The problem in words.
    pub fn describe(&self, course: &Course) -> String {
        let who = format!("expert {} at {:.0} km/h", self.expert, self.speed_kmh);
        match &self.fault {
            Fault::Infeasible(e) => {
                format!("{who}: no path: {}", describe_route_error(e, course))
            }
            Fault::Cone { source, x_m } => format!(
                "{who} (seed {}): hit a cone of {} with the car at x = {x_m:.1} m",
                self.seed,
                source.describe(course)
            ),
            Fault::EnteredSet { set, x_m } => format!(
                "{who} (seed {}): entered the area of {} at x = {x_m:.1} m",
                self.seed,
                Source::Set(*set).describe(course)
            ),
            Fault::OffRoad { x_m } => format!(
                "{who} (seed {}): left the road at x = {x_m:.1} m",
                self.seed
            ),
            Fault::NotFinished => format!(
                "{who} (seed {}): did not reach the finish within {MAX_RUN_S:.0} s",
                self.seed
            ),
        }
    }
}

/// A planner failure in words, with the numbers.
pub fn describe_route_error(e: &RouteError, course: &Course) -> String {
    let v = e.speed_mps;
    match &e.diagnosis {
        Diagnosis::NoRoom {
            x_m,
            short_m,
            lower,
            upper,
        } => {
            let name = |s: &Option<Source>| s.map_or("nothing".to_owned(), |s| s.describe(course));
            format!(
                "at x = {x_m:.1} m the car does not fit between {} and {} ({short_m:.2} m too narrow)",
                name(lower),
                name(upper)
            )
        }
        Diagnosis::Curvature { needed_per_m, x_m } => format!(
            "the corridor needs a curvature of {needed_per_m:.4} 1/m near x = {x_m:.1} m, a lateral acceleration of {:.1} m/s² at {:.0} km/h; the plan may use {:.1} m/s² ({:.0} % of μg = {:.1} m/s²)",
            needed_per_m * v * v,
            v * 3.6,
            e.curvature_max_per_m * v * v,
            100.0 * crate::expert::planner::LATERAL_ACCEL_SHARE,
            e.curvature_max_per_m * v * v / crate::expert::planner::LATERAL_ACCEL_SHARE
        ),
        Diagnosis::Unknown(why) => format!("the planner failed: {why}"),
    }
}

/// Which set or row a cone index of `course.cones()` belongs to.
fn cone_source(course: &Course, cone: usize, set: Option<usize>) -> Source {
    if let Some(s) = set {
        return Source::Set(s);
    }
    let mut i = course
        .cone_sets
        .iter()
        .map(|s| s.cone_count())
        .sum::<usize>();
    for (r, row) in course.boundary_cones.iter().enumerate() {
        i += row.count as usize;
        if cone < i {
            return Source::Row(r);
        }
    }
    Source::Row(course.boundary_cones.len().saturating_sub(1))
}

/// One run of `expert` at `speed_kmh` with `seed`: its first fault, if any.
fn run_one(
    course: &Course,
    plant: &PlantParams,
    expert: usize,
    speed_kmh: f64,
    seed: u64,
) -> Option<Fault> {
    let mut spec = SessionSpec::new(Mode::Demo, course.clone(), ExpertChoice::D1, seed);
    spec.expert = None;
    spec.driver = Some(DriverSpec {
        params: styles::expert(expert),
        seed: None,
        disturbance: None,
    });
    spec.speed = SpeedSpec::Constant { kmh: speed_kmh };
    spec.plant = plant.clone();
    let mut session = match spec.build(None) {
        Ok(s) => s,
        Err(_) => return Some(Fault::NotFinished),
    };
    let max_ticks = (MAX_RUN_S * f64::from(TICK_HZ)) as u64;
    for _ in 0..max_ticks {
        let tick = session.step();
        let x_m = tick.car.x_m;
        for e in &tick.events {
            match e {
                Event::ConeHit { cone, set, .. } => {
                    return Some(Fault::Cone {
                        source: cone_source(course, *cone, *set),
                        x_m,
                    });
                }
                Event::SetEntered { set } => return Some(Fault::EnteredSet { set: *set, x_m }),
                Event::OffRoad => return Some(Fault::OffRoad { x_m }),
                _ => {}
            }
        }
        if session.finished() {
            return None;
        }
    }
    Some(Fault::NotFinished)
}

/// Checks `course` with `plant`'s car at `speeds`.
pub fn check(course: &Course, plant: &PlantParams, speeds: &CheckSpeeds) -> Verdict {
    let mut verdict = Verdict {
        course: course.name.clone(),
        ..Verdict::default()
    };
    for expert in 0..EXPERT_COUNT {
        let params = styles::expert(expert);
        for &kmh in &speeds.speeds_kmh {
            let v = kmh / 3.6;
            let from = route::From {
                x_m: course.start.x_m,
                y_m: course.start.y_m,
                slope: course.start.heading_rad.tan(),
            };
            if let Err(e) = route::plan(course, &plant.vehicle, &params, from, v) {
                verdict.problems.push(Problem {
                    expert: params.name.clone(),
                    speed_kmh: kmh,
                    seed: 0,
                    fault: Fault::Infeasible(e),
                });
                continue;
            }
            for seed in 1..=speeds.seeds {
                verdict.runs += 1;
                if let Some(fault) = run_one(course, plant, expert, kmh, seed) {
                    verdict.problems.push(Problem {
                        expert: params.name.clone(),
                        speed_kmh: kmh,
                        seed,
                        fault,
                    });
                }
            }
        }
    }
    verdict
}

#[cfg(test)]
#[path = "drivable_tests.rs"]
mod tests;
