//! One synthetic expert maneuver: a varied driver, a random speed profile,
//! the run, and the accept/reject decision.

use std::io::{Seek, Write};

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use super::{ManeuverEntry, Split};
use crate::expert::Observation;
use crate::expert::driver::{DriverParams, HumanDriver, LabelKind};
use crate::expert::noise::OuNoise;
use crate::expert::styles;
use crate::session::messages::{InputMsg, MetaRecord, RECORDING_FORMAT, SummaryRecord, TickRecord};
use crate::session::recorder::{RecordError, Recorder};
use crate::session::run::Run;
use crate::sim::course::Course;
use crate::sim::plant::{Controls, PlantParams};
use crate::sim::speed_profile::{RandomProfileSpec, SpeedProfile};
use crate::sim::time::{SimTime, TICK_DT_S, TICK_HZ};
use crate::sim::vehicle::Longitudinal;

/// A run longer than this is abandoned (the slowest legal run of the
/// default course takes about 70 s).
pub const MAX_MANEUVER_S: f64 = 150.0;

/// A disturbance added to the expert's hand during a demonstration: the
/// expert does not intend it and corrects what it does to the car. Recording
/// an angle of the expert's own as the label (wanted or intended, never the
/// disturbed wheel) shows the learner how the expert recovers, and breaks
/// the copy-the-wheel shortcut: without it the heading rate gives the current wheel angle away
/// (yaw rate ≈ v·θ / (N·(L + K·v²))) and a network fitted to the wheel angle
/// just holds whatever angle the wheel has, which in closed loop drifts to
/// the lock. This is noise injection into the supervisor (DART, Laskey et
/// al. 2017) for the causal confusion of imitation learning.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
pub struct Perturbation {
    /// Stationary standard deviation of the disturbance, rad of wheel angle (0 = none).
    pub sigma_rad: f64,
    /// Its correlation time, s.
    pub time_s: f64,
}

impl Perturbation {
    /// No disturbance: plain demonstrations.
    pub const NONE: Self = Self {
        sigma_rad: 0.0,
        time_s: 0.5,
    };
}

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

/// Drive `human` over `course` on `profile` until the finish, its hand
/// disturbed by `perturbation` (seeded by `perturbation_seed`); any cone
/// touched, set entered or road edge crossed rejects the draw.
pub fn drive(
    course: &Course,
    plant: &PlantParams,
    human: &mut HumanDriver,
    profile: &SpeedProfile,
    perturbation: Perturbation,
    perturbation_seed: u64,
    label: LabelKind,
) -> Result<(Vec<TickRecord>, Run), Rejection> {
    let mut disturbance = OuNoise::new(perturbation.sigma_rad, perturbation.time_s);
    let mut rng = ChaCha8Rng::seed_from_u64(perturbation_seed);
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
        let mut hand = human.act(&obs);
        if perturbation.sigma_rad > 0.0 {
            hand.target_angle_rad += disturbance.step(TICK_DT_S, &mut rng);
        }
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
            expert_angle_rad: Some(label.of(human)),
            authority: 0.0,
            events,
        });
    }
    Ok((ticks, run))
}

/// Simulate one draw of `driver` on `course` with the randomness of `seed`.
pub fn simulate_maneuver(
    course: &Course,
    plant: &PlantParams,
    driver: &DriverParams,
    perturbation: Perturbation,
    label: LabelKind,
    seed: u64,
) -> Result<Maneuver, Rejection> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let varied = styles::vary(driver, &mut rng);
    let profile = SpeedProfile::random(&RandomProfileSpec::default(), MAX_MANEUVER_S, &mut rng);
    let driver_seed = rand::Rng::random::<u64>(&mut rng);
    let perturbation_seed = rand::Rng::random::<u64>(&mut rng);
    let mut human = HumanDriver::new(varied.clone(), driver_seed);
    let (ticks, run) = drive(
        course,
        plant,
        &mut human,
        &profile,
        perturbation,
        perturbation_seed,
        label,
    )?;
    let meta = MetaRecord {
        format: RECORDING_FORMAT.to_owned(),
        mode: "dataset".to_owned(),
        course: course.clone(),
        plant: plant.clone(),
        seed,
        parameters: serde_json::json!({
            "driver": varied,
            "base_driver": driver.name,
            "speed_profile": profile,
            "perturbation": perturbation,
            "label": label,
        }),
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
            source: super::Source::Demo,
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    /// Drive the default slalom at a constant speed with expert `d`:
    /// (cone-free finish, peak lateral acceleration).
    fn drive_constant(d: usize, speed_mps: f64, seed: u64) -> (bool, f64) {
        let course = Course::default_slalom().unwrap();
        let mut human = HumanDriver::new(styles::expert(d), seed);
        let profile = SpeedProfile::Constant { speed_mps };
        match drive(
            &course,
            &PlantParams::default(),
            &mut human,
            &profile,
            Perturbation::NONE,
            0,
            LabelKind::Intended,
        ) {
            Ok((_, run)) => (run.finished(), run.stats().peak_lateral_accel_mps2),
            Err(_) => (false, f64::NAN),
        }
    }

    /// Issue 2: a 3.5 m lane change at 60 km/h by an expert stays under 5 m/s².
    #[test]
    fn experts_change_lanes_at_60_kmh_under_5_mps2() {
        for d in 0..styles::EXPERT_COUNT {
            for seed in 0..4 {
                let (clean_finish, peak) = drive_constant(d, 60.0 / 3.6, seed);
                assert!(
                    clean_finish,
                    "driver {d} seed {seed}: hit a cone or did not finish"
                );
                println!("driver {d} seed {seed}: peak lateral acceleration {peak:.2} m/s²");
                assert!(
                    peak < 5.0,
                    "driver {d} seed {seed}: peak lateral acceleration {peak:.2} m/s²"
                );
            }
        }
    }

    /// With the human limitations switched off but the reaction delay (no
    /// motor noise, a correction every tick, an arm with no lag) the hand
    /// aims at what the driver wanted exactly `delay` ticks earlier: the
    /// intended label is the wanted label shifted by the delay.
    #[test]
    fn the_wanted_label_leads_the_intended_by_the_reaction_delay() {
        let course = Course::default_slalom().unwrap();
        let mut params = styles::expert(0);
        params.motor_noise_rad = 0.0;
        params.correction_interval_s = TICK_DT_S;
        params.correction_threshold_rad = 0.0;
        params.neuromuscular_lag_s = 1e-6;
        let delay = (params.reaction_delay_s / TICK_DT_S).round() as usize;
        assert!(delay >= 3, "a delay of {delay} ticks shows too little");
        let profile = SpeedProfile::Constant { speed_mps: 10.0 };
        let labels = |kind: LabelKind| -> Vec<f64> {
            let mut human = HumanDriver::new(params.clone(), 4);
            let (ticks, _) = drive(
                &course,
                &PlantParams::default(),
                &mut human,
                &profile,
                Perturbation::NONE,
                0,
                kind,
            )
            .unwrap();
            ticks.iter().map(|t| t.expert_angle_rad.unwrap()).collect()
        };
        let wanted = labels(LabelKind::Wanted);
        let intended = labels(LabelKind::Intended);
        assert_eq!(wanted.len(), intended.len());
        let peak = wanted.iter().fold(0.0f64, |m, w| m.max(w.abs()));
        assert!(peak > 0.2, "the slalom needs steering (peak {peak} rad)");
        for k in delay..wanted.len() {
            assert!(
                (intended[k] - wanted[k - delay]).abs() < 1e-9,
                "tick {k}: intended {} vs wanted {delay} ticks earlier {}",
                intended[k],
                wanted[k - delay]
            );
        }
    }

    #[test]
    fn a_draw_that_hits_is_rejected() {
        let course = Course::default_slalom().unwrap();
        let mut reckless = styles::expert(0);
        reckless.clearance_m = -1.5; // aims for the cones
        let r = simulate_maneuver(
            &course,
            &PlantParams::default(),
            &reckless,
            Perturbation::NONE,
            LabelKind::Intended,
            3,
        );
        assert_eq!(r.err(), Some(Rejection::ConeHit));
    }

    #[test]
    fn maneuvers_are_cone_free_with_speed_varying_in_band() {
        let course = Course::default_slalom().unwrap();
        for index in 0..8u64 {
            let m = simulate_maneuver(
                &course,
                &PlantParams::default(),
                &styles::expert(index as usize),
                Perturbation::NONE,
                LabelKind::Intended,
                index,
            )
            .unwrap();
            assert!(m.summary.completed && m.summary.cones_hit == 0 && m.summary.sets_entered == 0);
            let lo = m
                .ticks
                .iter()
                .map(|t| t.car.speed_mps)
                .fold(f64::INFINITY, f64::min);
            let hi = m.ticks.iter().map(|t| t.car.speed_mps).fold(0.0, f64::max);
            assert!(
                lo >= 15.0 / 3.6 - 1e-9 && hi <= 60.0 / 3.6 + 1e-9,
                "speed {lo}..{hi}"
            );
            assert!(hi - lo > 1.0, "speed varies within the run");
            // The label is the wheel's angle, not the command: they differ.
            let differs = m
                .ticks
                .iter()
                .any(|t| (t.wheel.angle_rad - t.input.hand_angle_rad.unwrap()).abs() > 1e-3);
            assert!(differs);
        }
    }

    /// The disturbance is added to the hand, not to the label: the hand's
    /// offset from the expert's intent gains variance σ² (independent noise),
    /// and the label is still the intent.
    #[test]
    fn perturbation_moves_the_hand_not_the_label() {
        let course = Course::default_slalom().unwrap();
        let sigma = 5f64.to_radians();
        let offsets = |p: Perturbation| {
            let m = simulate_maneuver(
                &course,
                &PlantParams::default(),
                &styles::expert(2),
                p,
                LabelKind::Intended,
                11,
            )
            .unwrap();
            let d: Vec<f64> = m
                .ticks
                .iter()
                .map(|t| t.input.hand_angle_rad.unwrap() - t.expert_angle_rad.unwrap())
                .collect();
            let n = d.len() as f64;
            let mean = d.iter().sum::<f64>() / n;
            d.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n
        };
        let plain = offsets(Perturbation::NONE);
        let disturbed = offsets(Perturbation {
            sigma_rad: sigma,
            time_s: 0.5,
        });
        let added = (disturbed - plain).max(0.0).sqrt();
        assert!(
            (added / sigma - 1.0).abs() < 0.35,
            "added std {:.2}° vs σ 5°",
            added.to_degrees()
        );
    }
}
