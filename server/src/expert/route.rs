//! What a synthetic driver plans for a course at a speed: its style turned
//! into a corridor and a QP request (`expert::corridor`, `expert::planner`),
//! with the fallbacks a driver has when its preferred line does not fit.
//!
//! Style, at low speed: the driver commits late — keeps the previous pass
//! lane `start_delay_m` past a set, and reaches the next one `lead_m`
//! before it (each set's area is lengthened by these, at most a third of
//! the gap to its neighbour). Both shrink linearly to zero at 60 km/h,
//! where every driver uses all the room. It keeps `clearance_m` from cones
//! (less where a lane is barely wider than the car: `Corridor::with_margin`).
//!
//! It plans for a comfortable lateral acceleration where the course
//! allows ([`COMFORT_ACCEL_MPS2`]), and for more only where the corridor
//! needs it (one LP says how much the bare corridor needs at least): a
//! driver gives up margin before it gives up smoothness.
//!
//! If that plan is infeasible, the driver drops the late commitment, then
//! keeps less and less of its clearance (`MARGIN_LADDER`), down to none;
//! only if the bare corridor admits no path is the course undrivable at
//! that speed ([`RouteError`], with the planner's [`Diagnosis`]).
//!
//! Pure: no I/O, no randomness.

use std::collections::BTreeMap;
use std::sync::Mutex;

use super::corridor::{CarShape, Corridor};
use super::driver::DriverParams;
use super::path::{Polynomial, SampledPath};
use super::planner::{self, Diagnosis, LATERAL_ACCEL_SHARE, Request, Weights};
use crate::sim::course::Course;
use crate::sim::speed_profile::MAX_TRIAL_SPEED_MPS;
use crate::sim::vehicle::{GRAVITY_MPS2, VehicleParams};

/// Largest curvature any plan asks for, 1/m (radius 8 m), whatever the
/// speed: it bounds slow plans, where the tyres would allow more. The
/// shipped courses need at most 0.021/m (docs/experts.md).
pub const MAX_PLAN_CURVATURE_PER_M: f64 = 0.125;

/// Planning never assumes a speed below this, m/s.
const MIN_PLAN_SPEED_MPS: f64 = 3.0;

/// The shares of its clearance a driver falls back to, in turn, when its
/// preferred line does not fit (after dropping the late commitment). Fine
/// steps: a severe lane change at speed fits with a little margin where the
/// old ladder (1, ½, 0) left none — ISO 3888-2 at 45 km/h fits with 0.25–0.3
/// of the experts' clearance, at 60 km/h with 0.1 (docs/experts.md); a plan
/// with no margin grazes the cones by design and any tracking error hits.
/// 0.125 and 0.075 were added with the comfortable curvature bound: at
/// 45 km/h ISO 3888-2 then fits 0.12–0.13 m, and d3 (clearance 1 m) fell
/// from 0.125 to the 0.1 rung and hit the return set (0/10 → 10/10).
/// Each rung tried costs one QP (tens of milliseconds); they are searched
/// by bisection ([`widest_rung`]).
const MARGIN_LADDER: [f64; 11] = [
    1.0, 0.5, 0.35, 0.25, 0.2, 0.15, 0.125, 0.1, 0.075, 0.05, 0.0,
];

/// Share of the gap to a neighbouring set that a late commitment may take.
const MAX_COMMIT_SHARE: f64 = 1.0 / 3.0;

/// How far past the finish line the plan reaches, m: the car's rear is
/// still alongside the last cones when its centre crosses the line.
const PAST_FINISH_M: f64 = 10.0;

/// The lateral acceleration a driver plans for when the course allows,
/// m/s² (0.4 g): a plan keeps its curvature under
/// `max(COMFORT_ACCEL_MPS2 / v², NEED_FACTOR · least needed)`, never above
/// [`curvature_limit_per_m`]. Without it the margin ladder kept the widest
/// margin that fitted under the tyres' limit, and at 30 km/h ISO 3888-2
/// was planned at 7.7 m/s² with the wheel at 300° and 530 °/s — a line no
/// torque-limited guidance can turn the wheel through (d1 as θd hands
/// off: 0/50). Measured: 2, 3 and 4 m/s² (docs/experts.md).
pub const COMFORT_ACCEL_MPS2: f64 = 4.0;

/// How much more curvature than the least any path needs a plan may use
/// when that least is above the comfortable one: room for a margin.
/// Measured on ISO 3888-2 at 45 km/h (10 trials per expert): 1.5 leaves
/// d3 driving alone 0/10 but every expert as θd hands off 10/10; 2.0 the
/// other way round (demo 10/10, hands off 0/10); 1.75 worse than both.
/// What guidance can follow counts more than how the expert drives alone.
const NEED_FACTOR: f64 = 1.5;

/// The largest curvature a plan for `speed_mps` may have.
pub fn curvature_limit_per_m(vehicle: &VehicleParams, speed_mps: f64) -> f64 {
    let v = speed_mps.max(MIN_PLAN_SPEED_MPS);
    (LATERAL_ACCEL_SHARE * vehicle.friction_coeff * GRAVITY_MPS2 / (v * v))
        .min(MAX_PLAN_CURVATURE_PER_M)
}

/// The QP's weights for a driver: its shape names its smoothing length.
pub fn weights(params: &DriverParams) -> Weights {
    Weights {
        smoothing_m: match params.shape {
            Polynomial::Quintic => 2.0,
            Polynomial::Septic => 4.0,
        },
        centre: 2e-4 * params.clearance_m.max(0.0),
    }
}

/// Where a plan starts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct From {
    /// x of the car's centre of gravity, m.
    pub x_m: f64,
    /// Its y, m.
    pub y_m: f64,
    /// The path's slope there.
    pub slope: f64,
}

/// Why a driver has no plan.
#[derive(Debug, Clone, PartialEq)]
pub struct RouteError {
    /// The speed the plan was for, m/s.
    pub speed_mps: f64,
    /// The curvature bound at that speed, 1/m.
    pub curvature_max_per_m: f64,
    /// What the bare corridor lacks.
    pub diagnosis: Diagnosis,
}

/// `course` with each set's area lengthened by the driver's commitment.
fn committed(course: &Course, lead_m: f64, hold_m: f64) -> Course {
    let mut c = course.clone();
    let n = c.cone_sets.len();
    let spans: Vec<(f64, f64)> = c
        .cone_sets
        .iter()
        .map(|s| (s.x_start_m, s.x_end_m))
        .collect();
    for (i, s) in c.cone_sets.iter_mut().enumerate() {
        let before = match i.checked_sub(1) {
            Some(p) => spans[i].0 - spans[p].1,
            None => spans[i].0 - course.start.x_m,
        };
        let after = if i + 1 < n {
            spans[i + 1].0 - spans[i].1
        } else {
            0.0
        };
        s.x_start_m -= lead_m.min(MAX_COMMIT_SHARE * before.max(0.0));
        s.x_end_m += hold_m.min(MAX_COMMIT_SHARE * after.max(0.0));
    }
    c
}

/// Largest number of courses whose least needed curvature is remembered.
const NEEDED_MEMO_CAPACITY: usize = 256;

/// The least peak curvature any path through `course` from its start pose
/// needs (`planner::least_peak_curvature` of the bare corridor), 1/m.
/// Memoised per course and car: an LP costs about as much as a QP, and
/// every driver of a course (a dataset's maneuvers, a check's runs, live
/// sessions) asks it again. `None` if the LP fails.
fn needed_from_start(course: &Course, vehicle: &VehicleParams) -> Option<f64> {
    static MEMO: Mutex<BTreeMap<String, Option<f64>>> = Mutex::new(BTreeMap::new());
    let key = serde_json::to_string(&(course, vehicle)).ok()?;
    if let Some(hit) = MEMO.lock().ok().and_then(|m| m.get(&key).copied()) {
        return hit;
    }
    let shape = CarShape::of(vehicle);
    let s = &course.start;
    let bare = Corridor::new(
        course,
        &shape,
        s.x_m,
        course.finish_x_m + PAST_FINISH_M,
        s.y_m,
    );
    let request = Request {
        y_start_m: s.y_m,
        slope_start: s.heading_rad.tan(),
        curvature_max_per_m: MAX_PLAN_CURVATURE_PER_M,
        weights: Weights {
            smoothing_m: 0.0,
            centre: 0.0,
        },
    };
    let needed = planner::least_peak_curvature(&bare, &request)
        .ok()
        .map(|(k, _)| k);
    if let Ok(mut m) = MEMO.lock() {
        if m.len() >= NEEDED_MEMO_CAPACITY {
            m.clear();
        }
        m.insert(key, needed);
    }
    needed
}

/// The curvature a plan at `speed_mps` keeps under: the comfortable one,
/// or [`NEED_FACTOR`] times what the course needs from its start, never
/// above the tyres' share [`curvature_limit_per_m`].
pub fn planned_curvature_per_m(course: &Course, vehicle: &VehicleParams, speed_mps: f64) -> f64 {
    let limit = curvature_limit_per_m(vehicle, speed_mps);
    let v = speed_mps.max(MIN_PLAN_SPEED_MPS);
    let comfort = COMFORT_ACCEL_MPS2 / (v * v);
    match needed_from_start(course, vehicle) {
        Some(needed) => limit.min(comfort.max(NEED_FACTOR * needed)),
        None => limit,
    }
}

/// The plan at the widest rung of [`MARGIN_LADDER`] that `try_rung`
/// admits (it is given the rung's share of the clearance). Feasibility is
/// monotone in the margin — a wider margin only narrows the corridor — so
/// a bisection finds the rung trying each in turn would: the widest first
/// (the usual answer), then none at all, then halves, at most 6 QPs of
/// the ladder's 11.
fn widest_rung(mut try_rung: impl FnMut(f64) -> Option<SampledPath>) -> Option<SampledPath> {
    let last = MARGIN_LADDER.len() - 1;
    if let Some(path) = try_rung(MARGIN_LADDER[0]) {
        return Some(path);
    }
    let mut best = try_rung(MARGIN_LADDER[last])?;
    // The rung at `infeasible` fails; the one at `feasible` gave `best`.
    let (mut infeasible, mut feasible) = (0, last);
    while feasible - infeasible > 1 {
        let mid = (infeasible + feasible) / 2;
        match try_rung(MARGIN_LADDER[mid]) {
            Some(path) => (feasible, best) = (mid, path),
            None => infeasible = mid,
        }
    }
    Some(best)
}

/// The path `params` plans on `course` from `from` at `speed_mps`.
pub fn plan(
    course: &Course,
    vehicle: &VehicleParams,
    params: &DriverParams,
    from: From,
    speed_mps: f64,
) -> Result<SampledPath, RouteError> {
    let shape = CarShape::of(vehicle);
    let x_to = course.finish_x_m + PAST_FINISH_M;
    let kappa = curvature_limit_per_m(vehicle, speed_mps);
    let planned = planned_curvature_per_m(course, vehicle, speed_mps);
    let slowness = (1.0 - speed_mps / MAX_TRIAL_SPEED_MPS).clamp(0.0, 1.0);
    let lead = params.lead_m.max(0.0) * slowness;
    let hold = params.start_delay_m.max(0.0) * slowness;
    let clearance = params.clearance_m;
    let bare = Corridor::new(course, &shape, from.x_m, x_to, from.y_m);
    let request = |curvature_max_per_m| Request {
        y_start_m: from.y_m,
        slope_start: from.slope,
        curvature_max_per_m,
        weights: weights(params),
    };
    // At the planned curvature with the driver's style, then the margin
    // ladder; a re-plan from a state the comfortable bound no longer fits
    // (the course's need was measured from its start) takes the ladder
    // again up to the tyres' share.
    let attempt = |lead: f64, hold: f64, margin: f64, k: f64| {
        let committed_corridor;
        let corridor = if lead > 0.0 || hold > 0.0 {
            committed_corridor = Corridor::new(
                &committed(course, lead, hold),
                &shape,
                from.x_m,
                x_to,
                from.y_m,
            );
            &committed_corridor
        } else {
            &bare
        };
        planner::plan(&corridor.with_margin(margin), &request(k)).ok()
    };
    // Without a late commitment (at 60 km/h) the style's plan is the
    // ladder's first rung: not solved twice.
    if lead > 0.0 || hold > 0.0 {
        if let Some(path) = attempt(lead, hold, clearance, planned) {
            return Ok(path);
        }
    }
    let bounds = [Some(planned), (planned < kappa).then_some(kappa)];
    for k in bounds.into_iter().flatten() {
        if let Some(path) = widest_rung(|f| attempt(0.0, 0.0, f * clearance, k)) {
            return Ok(path);
        }
    }
    Err(RouteError {
        speed_mps,
        curvature_max_per_m: kappa,
        diagnosis: planner::diagnose(&bare, &request(kappa)),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::expert::styles;

    fn iso3888_2() -> Course {
        match Course::builtin("iso3888-2") {
            Some(Ok(c)) => c,
            other => panic!("built-in iso3888-2: {other:?}"),
        }
    }

    fn peak_curvature(path: &SampledPath, from_m: f64, to_m: f64) -> f64 {
        let n = ((to_m - from_m) / 0.25) as usize;
        (0..=n)
            .map(|i| path.at(from_m + 0.25 * i as f64).curvature_per_m.abs())
            .fold(0.0, f64::max)
    }

    /// The bisection answers what trying every rung in turn answers, for
    /// every place the feasible margins can end, with at most 6 tries.
    #[test]
    fn the_widest_rung_is_the_first_feasible_one_in_turn() {
        let path = |f: f64| SampledPath::straight(f);
        for widest_ok in 0..=MARGIN_LADDER.len() {
            // Rungs from `widest_ok` on are feasible (none if past the end).
            let feasible = |f: f64| {
                MARGIN_LADDER
                    .iter()
                    .position(|&r| r == f)
                    .is_some_and(|i| i >= widest_ok)
            };
            let in_turn = MARGIN_LADDER.iter().copied().find(|&f| feasible(f));
            let mut tries = 0;
            let found = widest_rung(|f| {
                tries += 1;
                feasible(f).then(|| path(f))
            });
            assert_eq!(found, in_turn.map(path), "feasible from rung {widest_ok}");
            assert!(tries <= 6, "{tries} tries, feasible from rung {widest_ok}");
        }
    }

    /// The bound follows the speed: comfortable at 30 km/h (4 m/s² is
    /// 0.0576/m there, above 1.5 × the 0.0214/m ISO 3888-2 needs at least,
    /// docs/experts.md), 1.5 × the need at 45 km/h (comfort would be
    /// 0.0256/m), the tyres' 0.8·μg (0.0283/m) at 60 km/h.
    #[test]
    fn the_planned_curvature_is_comfortable_where_the_course_allows() {
        let course = iso3888_2();
        let car = VehicleParams::default();
        let at = |kmh: f64| planned_curvature_per_m(&course, &car, kmh / 3.6);
        let v30 = 30.0 / 3.6;
        assert!((at(30.0) - 4.0 / (v30 * v30)).abs() < 1e-9, "{}", at(30.0));
        assert!(
            (at(45.0) - 1.5 * 0.0214).abs() < 1.5 * 0.0005,
            "{}",
            at(45.0)
        );
        let v60 = 60.0 / 3.6;
        assert!(
            (at(60.0) - 0.8 * 9.81 / (v60 * v60)).abs() < 1e-9,
            "{}",
            at(60.0)
        );
    }

    #[test]
    fn a_slow_plan_through_iso3888_2_keeps_to_the_comfortable_bound() {
        let course = iso3888_2();
        let car = VehicleParams::default();
        let v = 30.0 / 3.6;
        let s = &course.start;
        let from = From {
            x_m: s.x_m,
            y_m: s.y_m,
            slope: 0.0,
        };
        let path = plan(&course, &car, &styles::expert(0), from, v)
            .unwrap_or_else(|e| panic!("no plan: {e:?}"));
        let peak = peak_curvature(&path, s.x_m, course.finish_x_m);
        // The sampled curvature may exceed the bound on Δ²y by the
        // interpolation between stations; 2 % covers it.
        assert!(peak <= 1.02 * 4.0 / (v * v), "peak {peak}/m");
        // And it turns: the lane change needs at least the course's least.
        assert!(peak >= 0.0214 * 0.98, "peak {peak}/m");
    }
}
