//! A run on a course: the plant, the feature extractor and the cone-hit
//! tracker stepped one control tick at a time. Pure: the caller decides who
//! steers (a hand, a synthetic driver, nobody) and what the motor does each
//! substep, and records what comes back.
//!
//! Sampling convention: a tick's record holds the state at the *start* of
//! the tick, the features computed from that same state, the inputs applied
//! during the tick and the events that happened during it.

use crate::expert::features::{FeatureExtractor, Features};
use crate::sim::collision::{ConeHitTracker, Footprint, HitEvent, off_road};
use crate::sim::course::Course;
use crate::sim::plant::{Controls, PlantParams, PlantState};
use crate::sim::time::SUBSTEPS_PER_TICK;
use crate::sim::vehicle::VehicleState;

use super::messages::{Event, SummaryRecord};

/// Running statistics of a run, for its summary.
#[derive(Debug, Clone, Default)]
pub struct RunStats {
    /// Distinct cones hit.
    pub cones_hit: u32,
    /// Set areas entered.
    pub sets_entered: u32,
    /// Ticks with the footprint off the road.
    pub off_road_ticks: u64,
    /// Lowest speed seen, m/s.
    pub speed_min_mps: f64,
    /// Highest speed seen, m/s.
    pub speed_max_mps: f64,
    /// Largest |wheel angle|, rad.
    pub peak_wheel_angle_rad: f64,
    /// Largest |lateral acceleration|, m/s².
    pub peak_lateral_accel_mps2: f64,
}

/// One run on a course.
#[derive(Debug, Clone)]
pub struct Run {
    course: Course,
    params: PlantParams,
    state: PlantState,
    features: FeatureExtractor,
    tracker: ConeHitTracker,
    hits: Vec<HitEvent>,
    stats: RunStats,
    was_off_road: bool,
    finished: bool,
}

/// The car's footprint for collision checks.
pub fn footprint(params: &PlantParams, car: &VehicleState) -> Footprint {
    footprint_at(params, car.x_m, car.y_m, car.heading_rad)
}

/// The footprint of the car with its centre of gravity at (`x_m`, `y_m`)
/// and this heading (a recorded pose).
pub fn footprint_at(params: &PlantParams, x_m: f64, y_m: f64, heading_rad: f64) -> Footprint {
    let v = &params.vehicle;
    let ahead = v.footprint_centre_ahead_m();
    let (s, c) = heading_rad.sin_cos();
    Footprint {
        x_m: x_m + ahead * c,
        y_m: y_m + ahead * s,
        heading_rad,
        length_m: v.length_m,
        width_m: v.width_m,
    }
}

impl Run {
    /// A run at the course's start pose, rolling at `initial_speed_mps`.
    pub fn new(course: Course, params: PlantParams, initial_speed_mps: f64) -> Self {
        let state = PlantState::at_start(&course, initial_speed_mps);
        let tracker = ConeHitTracker::new(&course);
        let features = FeatureExtractor::new(&course);
        Self {
            course,
            params,
            state,
            features,
            tracker,
            hits: Vec::with_capacity(8),
            stats: RunStats {
                speed_min_mps: f64::INFINITY,
                ..RunStats::default()
            },
            was_off_road: false,
            finished: false,
        }
    }

    /// The course.
    pub fn course(&self) -> &Course {
        &self.course
    }

    /// Physical parameters.
    pub fn params(&self) -> &PlantParams {
        &self.params
    }

    /// The plant now.
    pub fn state(&self) -> &PlantState {
        &self.state
    }

    /// Statistics so far.
    pub fn stats(&self) -> &RunStats {
        &self.stats
    }

    /// The car crossed the finish line.
    pub fn finished(&self) -> bool {
        self.finished
    }

    /// Features of the current state. Call exactly once per tick, before `advance`.
    pub fn observe(&mut self) -> Features {
        self.features.extract(
            &self.course,
            &self.params.vehicle,
            &self.state.car,
            &self.state.wheel,
        )
    }

    /// Run one tick (32 substeps) with `controls` held and the motor torque
    /// given per substep by `guidance(substep_in_tick, &state)`; returns the
    /// tick's events.
    pub fn advance(
        &mut self,
        controls: &Controls,
        mut guidance: impl FnMut(u32, &PlantState) -> f64,
    ) -> Vec<Event> {
        for k in 0..SUBSTEPS_PER_TICK {
            let torque = guidance(k, &self.state);
            self.params.substep(&mut self.state, controls, torque);
        }
        self.after_tick()
    }

    fn after_tick(&mut self) -> Vec<Event> {
        let car = self.state.car;
        let st = &mut self.stats;
        st.speed_min_mps = st.speed_min_mps.min(car.speed_mps);
        st.speed_max_mps = st.speed_max_mps.max(car.speed_mps);
        st.peak_wheel_angle_rad = st
            .peak_wheel_angle_rad
            .max(self.state.wheel.angle_rad.abs());
        st.peak_lateral_accel_mps2 = st.peak_lateral_accel_mps2.max(car.lateral_accel_mps2.abs());

        let fp = footprint(&self.params, &car);
        self.hits.clear();
        self.tracker.update(&fp, &mut self.hits);
        let mut events: Vec<Event> = self
            .hits
            .iter()
            .map(|h| match *h {
                HitEvent::Cone {
                    index,
                    x_m,
                    y_m,
                    set,
                } => {
                    st.cones_hit += 1;
                    Event::ConeHit {
                        cone: index,
                        set,
                        x_m,
                        y_m,
                    }
                }
                HitEvent::EnterSet { set } => {
                    st.sets_entered += 1;
                    Event::SetEntered { set }
                }
            })
            .collect();
        let off = off_road(&self.course.road, &fp);
        if off {
            st.off_road_ticks += 1;
            if !self.was_off_road {
                events.push(Event::OffRoad);
            }
        }
        self.was_off_road = off;
        if !self.finished && car.x_m >= self.course.finish_x_m {
            self.finished = true;
            events.push(Event::Finished);
        }
        events
    }

    /// The judge of this run's ticks (its course and car).
    pub fn judge(&self) -> crate::session::verdict::Judge<'_> {
        crate::session::verdict::Judge {
            course: &self.course,
            plant: &self.params,
        }
    }

    /// The summary record of the run so far (no verdict: that is judged
    /// from the ticks, `session::metrics::trial_metrics`).
    pub fn summary(&self) -> SummaryRecord {
        let st = &self.stats;
        let tick = self.state.time.tick();
        SummaryRecord {
            completed: self.finished,
            verdict: None,
            assistance: None,
            score: None,
            ticks: tick,
            duration_s: self.state.time.seconds(),
            cones_hit: st.cones_hit,
            sets_entered: st.sets_entered,
            off_road_ticks: st.off_road_ticks,
            speed_min_mps: if st.speed_min_mps.is_finite() {
                st.speed_min_mps
            } else {
                0.0
            },
            speed_max_mps: st.speed_max_mps,
            peak_wheel_angle_rad: st.peak_wheel_angle_rad,
            peak_lateral_accel_mps2: st.peak_lateral_accel_mps2,
            metrics: Default::default(),
        }
    }
}
