//! One synthetic expert maneuver: a varied driver, a random speed profile,
//! the run, and the accept/reject decision.

use std::io::{Seek, Write};

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use super::{ManeuverEntry, Split};
use crate::expert::Observation;
use crate::expert::driver::{DriverParams, HumanDriver};
use crate::expert::styles;
use crate::session::messages::{InputMsg, MetaRecord, RECORDING_FORMAT, SummaryRecord, TickRecord};
use crate::session::recorder::{RecordError, Recorder};
use crate::session::run::Run;
use crate::sim::course::Course;
use crate::sim::plant::{Controls, PlantParams};
use crate::sim::speed_profile::{RandomProfileSpec, SpeedProfile};
use crate::sim::time::{SimTime, TICK_HZ};
use crate::sim::vehicle::Longitudinal;

/// A run longer than this is abandoned (the slowest legal run of the
/// default course takes about 70 s).
pub const MAX_MANEUVER_S: f64 = 150.0;

/// Why a draw was rejected.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, thiserror::Error)]
pub enum Rejection {
    /// The car touched a cone or entered a set.
    #[error("hit a cone or entered a cone set")]
    ConeHit,
    /// The car left the road.
    #[error("left the road")]
    OffRoad,
    /// The car did not reach the finish in time.
    #[error("did not finish within the time limit")]
    Timeout,
}

/// An accepted maneuver, ready to record.
#[derive(Debug, Clone)]
pub struct Maneuver {
    /// Start of the recording.
    pub meta: MetaRecord,
    /// Every tick.
    pub ticks: Vec<TickRecord>,
    /// The run's summary.
    pub summary: SummaryRecord,
    /// Driver name.
    pub driver: String,
    /// Seed of the draw.
    pub seed: u64,
}

/// Simulate one draw of `driver` on `course` with the randomness of `seed`.
pub fn simulate_maneuver(
    course: &Course,
    plant: &PlantParams,
    driver: &DriverParams,
    seed: u64,
) -> Result<Maneuver, Rejection> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let varied = styles::vary(driver, &mut rng);
    let profile = SpeedProfile::random(&RandomProfileSpec::default(), MAX_MANEUVER_S, &mut rng);
    let driver_seed = rand::Rng::random::<u64>(&mut rng);
    let mut human = HumanDriver::new(varied.clone(), driver_seed);
    let mut run = Run::new(course.clone(), plant.clone(), profile.initial_speed_mps());
    let max_ticks = (MAX_MANEUVER_S * f64::from(TICK_HZ)) as u64;
    let mut ticks = Vec::with_capacity(2048);
    while !run.finished() {
        let state = *run.state();
        if state.time.tick() >= max_ticks {
            return Err(Rejection::Timeout);
        }
        let features = run.observe();
        let obs = Observation {
            course: run.course(),
            params: run.params(),
            state: &state,
            features: &features,
        };
        let hand = human.act(&obs);
        let target = profile.speed_at(state.time.seconds());
        let controls = Controls {
            hand: Some(hand),
            longitudinal: Longitudinal::Speed { target_mps: target },
        };
        let events = run.advance(&controls, |_, _| 0.0);
        let stats = run.stats();
        if stats.cones_hit > 0 || stats.sets_entered > 0 {
            return Err(Rejection::ConeHit);
        }
        if stats.off_road_ticks > 0 {
            return Err(Rejection::OffRoad);
        }
        let (car, wheel) = TickRecord::state_parts(run.params(), &state);
        ticks.push(TickRecord {
            tick: state.time.tick(),
            time_s: state.time.seconds(),
            car,
            wheel,
            input: InputMsg {
                hand_angle_rad: Some(hand.target_angle_rad),
                throttle: 0.0,
                brake: 0.0,
                speed_command_mps: Some(target),
            },
            features,
            expert_angle_rad: Some(human.intended_angle_rad()),
            authority: 0.0,
            events,
        });
    }
    let meta = MetaRecord {
        format: RECORDING_FORMAT.to_owned(),
        mode: "dataset".to_owned(),
        course: course.clone(),
        plant: plant.clone(),
        seed,
        parameters: serde_json::json!({ "driver": varied, "base_driver": driver.name, "speed_profile": profile }),
    };
    Ok(Maneuver {
        meta,
        ticks,
        summary: run.summary(),
        driver: driver.name.clone(),
        seed,
    })
}

impl Maneuver {
    /// Write the whole maneuver to a recorder and finish it.
    pub fn record<W: Write + Seek>(&self, mut recorder: Recorder<W>) -> Result<W, RecordError> {
        recorder.meta(SimTime::default(), &self.meta)?;
        for tick in &self.ticks {
            recorder.tick(SimTime::from_ticks(tick.tick), tick)?;
        }
        recorder.finish(SimTime::from_ticks(self.summary.ticks), &self.summary)
    }

    /// Its manifest line.
    pub fn entry(&self, index: usize, file: String, split: Split, rejected: u32) -> ManeuverEntry {
        let fold = |f: fn(&TickRecord) -> f64| {
            self.ticks
                .iter()
                .map(f)
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
                    (lo.min(v), hi.max(v))
                })
        };
        let (vmin, vmax) = fold(|t| t.car.speed_mps);
        let (wmin, wmax) = fold(|t| t.wheel.angle_rad);
        ManeuverEntry {
            index,
            file,
            driver: self.driver.clone(),
            seed: self.seed,
            split,
            speed_min_kmh: vmin * 3.6,
            speed_max_kmh: vmax * 3.6,
            wheel_min_deg: wmin.to_degrees(),
            wheel_max_deg: wmax.to_degrees(),
            ticks: self.ticks.len() as u64,
            rejected,
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    #[ignore = "exploration"]
    fn explore_drivers() {
        let course = Course::default_slalom().unwrap();
        let plant = PlantParams::default();
        for d in 0..4 {
            let driver = styles::expert(d);
            let mut ok = 0;
            let mut rej = std::collections::BTreeMap::new();
            let mut peak: f64 = 0.0;
            for seed in 0..40 {
                match simulate_maneuver(&course, &plant, &driver, seed) {
                    Ok(m) => {
                        ok += 1;
                        peak = peak.max(m.summary.peak_lateral_accel_mps2);
                        if m.summary.peak_lateral_accel_mps2 > 5.0 {
                            let t = m
                                .ticks
                                .iter()
                                .max_by(|a, b| {
                                    a.car
                                        .lateral_accel_mps2
                                        .abs()
                                        .total_cmp(&b.car.lateral_accel_mps2.abs())
                                })
                                .unwrap();
                            println!(
                                "  seed {seed} peak {:.2} at x {:.1} v {:.1} wheel {:.1} tick {}",
                                t.car.lateral_accel_mps2,
                                t.car.x_m,
                                t.car.speed_mps,
                                t.wheel.angle_rad.to_degrees(),
                                t.tick
                            );
                        }
                    }
                    Err(r) => *rej.entry(format!("{r:?}")).or_insert(0) += 1,
                }
            }
            println!(
                "{}: ok {ok}/40, peak ay {peak:.2}, rejected {rej:?}",
                driver.name
            );
        }
    }

    #[test]
    #[ignore = "exploration"]
    fn trace_seed() {
        let course = Course::default_slalom().unwrap();
        let seed: u64 = std::env::var("SEED")
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(22);
        let d: usize = std::env::var("DRV")
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(0);
        let m =
            simulate_maneuver(&course, &PlantParams::default(), &styles::expert(d), seed).unwrap();
        println!("{}", m.meta.parameters);
        for t in m.ticks.iter().step_by(3) {
            if t.car.x_m > 25.0 && t.car.x_m < 75.0 {
                println!(
                    "x {:6.1} y {:5.2} v {:5.2} hand {:6.1} exp {:6.1} wheel {:6.1} ay {:5.2} f {:?}",
                    t.car.x_m,
                    t.car.y_m,
                    t.car.speed_mps,
                    t.input.hand_angle_rad.unwrap().to_degrees(),
                    t.expert_angle_rad.unwrap().to_degrees(),
                    t.wheel.angle_rad.to_degrees(),
                    t.car.lateral_accel_mps2,
                    &t.features[..3]
                );
            }
        }
    }

    #[test]
    #[ignore = "exploration"]
    fn trace_one() {
        let course = Course::default_slalom().unwrap();
        let plant = PlantParams::default();
        let driver = styles::expert(0);
        let mut human = HumanDriver::new(driver.clone(), 3);
        let speed = std::env::var("V")
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(16.0);
        let mut run = Run::new(course.clone(), plant.clone(), speed);
        for _ in 0..(300.0 / speed * 30.0) as usize {
            let state = *run.state();
            let features = run.observe();
            let obs = Observation {
                course: run.course(),
                params: run.params(),
                state: &state,
                features: &features,
            };
            let hand = human.act(&obs);
            let controls = Controls {
                hand: Some(hand),
                longitudinal: Longitudinal::Speed { target_mps: speed },
            };
            let ev = run.advance(&controls, |_, _| 0.0);
            if state.time.tick() % 6 == 0 || !ev.is_empty() {
                let p = human.path().at(state.car.x_m);
                println!(
                    "x {:6.1} y {:5.2} path {:5.2} hand {:6.1} wheel {:6.1} ay {:5.2} al {:5.2} {:?}",
                    state.car.x_m,
                    state.car.y_m,
                    p.y_m,
                    hand.target_angle_rad.to_degrees(),
                    state.wheel.angle_rad.to_degrees(),
                    state.car.lateral_accel_mps2,
                    state.torques.align_nm,
                    ev
                );
            }
            if run.finished() {
                break;
            }
        }
        println!("{:?}", human.path());
    }
}
