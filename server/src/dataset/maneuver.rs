//! One synthetic expert maneuver: a varied driver, a random speed profile,
//! the disturbance of its hands, as a [`SessionSpec`] run by the batch
//! executor (a demo whose label is the driver's own angle); a draw that is
//! not clean is rejected and redrawn by the caller.

use std::io::{Seek, Write};

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::{ManeuverEntry, Split};
use crate::expert::driver::{DriverParams, LabelKind};
use crate::expert::styles;
use crate::recording::recorder::{RecordError, Recorder};
use crate::session::batch::{Executor, Job, Next, Ran, StopReason, StopRule};
use crate::session::messages::{MetaRecord, SummaryRecord, TickRecord};
use crate::session::spec::{
    Disturbance, DriverSpec, GuidanceChoice, Label, Mode, SessionSpec, SpeedSpec,
};
use crate::sim::course::Course;
use crate::sim::plant::PlantParams;
use crate::sim::speed_profile::{RandomProfileSpec, SpeedProfile};
use crate::sim::time::{SimTime, TICK_HZ};

/// A run longer than this is abandoned (the slowest legal run of the
/// default course takes about 70 s).
pub const MAX_MANEUVER_S: f64 = 150.0;

/// When a demonstration stops: at the finish, at the time limit, or at its
/// first cone, set or road edge (the draw is then rejected).
pub const DEMONSTRATION: StopRule = StopRule {
    max_ticks: (MAX_MANEUVER_S as u64) * TICK_HZ as u64,
    max_off_road_ticks: None,
    stop_unclean: true,
};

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

/// What one seed draws for a maneuver, from one RNG in this order: the
/// driver varied, a random speed profile, the seed of the driver's noise;
/// the RNG is returned for further draws.
pub fn draw(driver: &DriverParams, seed: u64) -> (DriverParams, SpeedProfile, u64, ChaCha8Rng) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let varied = styles::vary(driver, &mut rng);
    let profile = SpeedProfile::random(&RandomProfileSpec::default(), MAX_MANEUVER_S, &mut rng);
    let driver_seed = rand::Rng::random::<u64>(&mut rng);
    (varied, profile, driver_seed, rng)
}

/// The spec of one draw of `driver` on `course` with the randomness of
/// `seed` ([`draw`], then the seed of the disturbance); and the varied
/// driver.
pub fn maneuver_spec(
    course: &Course,
    plant: &PlantParams,
    driver: &DriverParams,
    perturbation: Disturbance,
    label: LabelKind,
    seed: u64,
) -> (SessionSpec, DriverParams) {
    let (varied, profile, driver_seed, mut rng) = draw(driver, seed);
    let perturbation_seed = rand::Rng::random::<u64>(&mut rng);
    let spec = SessionSpec {
        mode: Mode::Demo,
        course: course.clone(),
        expert: None,
        driver: Some(DriverSpec {
            params: varied.clone(),
            seed: Some(driver_seed),
            disturbance: Some((perturbation, perturbation_seed)),
        }),
        guidance: GuidanceChoice::Off.into(),
        speed: SpeedSpec::Profile { profile },
        seed,
        plant: plant.clone(),
        label: Label::Driver { label },
        wheel: Default::default(),
    };
    (spec, varied)
}

/// The recording's meta record of an accepted draw.
fn meta_of(
    ran_meta: MetaRecord,
    spec: &SessionSpec,
    base: &DriverParams,
    varied: &DriverParams,
) -> MetaRecord {
    let (perturbation, label) = match (&spec.driver, &spec.label) {
        (Some(d), Label::Driver { label }) => (d.disturbance.map(|(p, _)| p), Some(*label)),
        _ => (None, None),
    };
    let profile = match &spec.speed {
        SpeedSpec::Profile { profile } => Some(profile.clone()),
        _ => None,
    };
    let mut meta = ran_meta;
    meta.mode = "dataset".to_owned();
    meta.parameters = serde_json::json!({
        "driver": varied,
        "base_driver": base.name,
        "speed_profile": profile,
        "perturbation": perturbation,
        "label": label,
    });
    meta
}

/// An accepted draw as a maneuver.
pub fn accepted(ran: Ran<impl Sized>, base: &DriverParams, varied: &DriverParams) -> Maneuver {
    let meta = meta_of(ran.session.meta(), ran.session.spec(), base, varied);
    Maneuver {
        meta,
        summary: ran.summary,
        driver: base.name.clone(),
        seed: ran.session.spec().seed,
        ticks: ran.ticks,
    }
}

/// Simulate one draw of `driver` on `course` with the randomness of `seed`
/// (one trial of the executor, on this thread).
pub fn simulate_maneuver(
    course: &Course,
    plant: &PlantParams,
    driver: &DriverParams,
    perturbation: Disturbance,
    label: LabelKind,
    seed: u64,
) -> Result<Maneuver, StopReason> {
    let (spec, varied) = maneuver_spec(course, plant, driver, perturbation, label, seed);
    let open = |_: usize| -> Result<Job<()>, StopReason> {
        Ok(Job {
            session: spec.build(None).map_err(|_| StopReason::TimeLimit)?,
            stop: DEMONSTRATION,
            sink: (),
        })
    };
    let close = |_: usize, ran: Ran<()>| -> Result<Next<Maneuver, ()>, StopReason> {
        match ran.reason {
            StopReason::Finished => Ok(Next::Done(accepted(ran, driver, &varied))),
            other => Err(other),
        }
    };
    Executor::sequential()
        .run(1, &open, &close)?
        .pop()
        .ok_or(StopReason::TimeLimit)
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
            course: None,
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::sim::time::TICK_DT_S;

    /// A demonstration by `params` (noise seeded with `seed`, no
    /// disturbance) on `profile`, to its end.
    fn drive(
        course: &Course,
        params: DriverParams,
        seed: u64,
        profile: &SpeedProfile,
        label: LabelKind,
    ) -> Result<(Vec<TickRecord>, Ran<()>), StopReason> {
        let spec = SessionSpec {
            mode: Mode::Demo,
            course: course.clone(),
            expert: None,
            driver: Some(DriverSpec {
                params,
                seed: Some(seed),
                disturbance: None,
            }),
            guidance: GuidanceChoice::Off.into(),
            speed: SpeedSpec::Profile {
                profile: profile.clone(),
            },
            seed: 0,
            plant: PlantParams::default(),
            label: Label::Driver { label },
            wheel: Default::default(),
        };
        let open = |_: usize| -> Result<Job<()>, StopReason> {
            Ok(Job {
                session: spec.build(None).unwrap(),
                stop: DEMONSTRATION,
                sink: (),
            })
        };
        let close = |_: usize, mut ran: Ran<()>| -> Result<Next<_, ()>, StopReason> {
            match ran.reason {
                StopReason::Finished => Ok(Next::Done((std::mem::take(&mut ran.ticks), ran))),
                other => Err(other),
            }
        };
        Executor::sequential()
            .run(1, &open, &close)?
            .pop()
            .ok_or(StopReason::TimeLimit)
    }

    /// Drive the default slalom at a constant speed with expert `d`:
    /// (cone-free finish, peak lateral acceleration).
    fn drive_constant(d: usize, speed_mps: f64, seed: u64) -> (bool, f64) {
        let course = Course::default_slalom().unwrap();
        let profile = SpeedProfile::Constant { speed_mps };
        match drive(
            &course,
            styles::expert(d),
            seed,
            &profile,
            LabelKind::Intended,
        ) {
            Ok((_, ran)) => (
                ran.session.finished(),
                ran.session.run().stats().peak_lateral_accel_mps2,
            ),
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
            let (ticks, _) = drive(&course, params.clone(), 4, &profile, kind).unwrap();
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
            Disturbance::NONE,
            LabelKind::Intended,
            3,
        );
        assert_eq!(r.err(), Some(StopReason::ConeHit));
    }

    #[test]
    fn maneuvers_are_cone_free_with_speed_varying_in_band() {
        let course = Course::default_slalom().unwrap();
        for index in 0..8u64 {
            let m = simulate_maneuver(
                &course,
                &PlantParams::default(),
                &styles::expert(index as usize),
                Disturbance::NONE,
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
        let offsets = |p: Disturbance| {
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
        let plain = offsets(Disturbance::NONE);
        let disturbed = offsets(Disturbance {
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
