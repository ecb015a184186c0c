//! DAgger (Ross et al. 2011): the states the CNN reaches when it drives
//! itself, labelled with what a synthetic expert would do there.
//!
//! Demonstrations only show the states an expert visits; a learner that
//! drifts a little finds itself where it has no data, and its errors
//! compound. Here the current model drives the autopilot (hands off, the
//! guidance law tracking the CNN's angle, exactly as in `drivecoach run`)
//! while a synthetic expert rides along in the passenger seat: it sees the
//! same observations every tick and its angle — of the dataset's label kind
//! (wanted or intended, [`LabelKind`]) — becomes the label
//! (`expert_angle_rad`), but its hands never touch the wheel. The
//! recordings join the dataset's train split; the test split stays pure
//! demonstrations, so test metrics still measure imitation of the experts.
//!
//! Each maneuver is a pure function of (model, course, dataset seed, index).

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::maneuver::{MAX_MANEUVER_S, Maneuver};
use super::{ManeuverEntry, Split, mix_seed};
use crate::expert::cnn::{CnnExpert, CnnModel};
use crate::expert::driver::{DriverParams, HumanDriver, LabelKind};
use crate::expert::{Expert, ExpertError, Observation, styles};
use crate::guidance::{AuthorityMode, GuidanceConfig, GuidanceConfigError};
use crate::session::live::{Pilot, Session, SessionSetup, SpeedControl};
use crate::session::messages::TickRecord;
use crate::sim::course::Course;
use crate::sim::plant::PlantParams;
use crate::sim::speed_profile::{RandomProfileSpec, SpeedProfile};
use crate::sim::time::TICK_HZ;

/// A rollout is cut after the car has been off the road this long, s: far
/// off the course the expert's plan no longer describes a useful recovery.
pub const MAX_OFF_ROAD_S: f64 = 1.0;

/// The CNN steering, a synthetic expert watching: the session sees the
/// CNN's angle, the expert's angle of the dataset's label kind is kept for
/// the label.
struct Passenger {
    cnn: CnnExpert,
    expert: HumanDriver,
    label: LabelKind,
    label_bits: Arc<AtomicU64>,
}

impl Expert for Passenger {
    fn name(&self) -> String {
        format!("cnn, labelled by {}", self.expert.name())
    }

    fn reset(&mut self) {
        self.cnn.reset();
        Expert::reset(&mut self.expert);
    }

    fn desired_wheel_angle_rad(&mut self, obs: &Observation<'_>) -> Result<f64, ExpertError> {
        self.expert.act(obs);
        self.label_bits
            .store(self.label.of(&self.expert).to_bits(), Ordering::Relaxed);
        self.cnn.desired_wheel_angle_rad(obs)
    }
}

/// Why a rollout could not be made.
#[derive(Debug, thiserror::Error)]
pub enum RolloutError {
    /// The CNN could not be run.
    #[error("CNN: {0}")]
    Expert(#[from] ExpertError),
    /// The autopilot's guidance was misconfigured.
    #[error("guidance: {0}")]
    Guidance(#[from] GuidanceConfigError),
}

/// One autopilot rollout of `model` with `driver` (varied by the seed's
/// draw) as the labelling passenger.
pub fn rollout(
    course: &Course,
    plant: &PlantParams,
    model: &Arc<CnnModel>,
    driver: &DriverParams,
    label: LabelKind,
    seed: u64,
) -> Result<Maneuver, RolloutError> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let varied = styles::vary(driver, &mut rng);
    let profile = SpeedProfile::random(&RandomProfileSpec::default(), MAX_MANEUVER_S, &mut rng);
    let driver_seed = rand::Rng::random::<u64>(&mut rng);
    let label_bits = Arc::new(AtomicU64::new(f64::NAN.to_bits()));
    let passenger = Passenger {
        cnn: CnnExpert::new(model)?,
        expert: HumanDriver::new(varied.clone(), driver_seed),
        label,
        label_bits: Arc::clone(&label_bits),
    };
    let setup = SessionSetup {
        mode: "dagger".to_owned(),
        course: course.clone(),
        plant: plant.clone(),
        guidance: GuidanceConfig {
            mode: AuthorityMode::Fixed { authority: 1.0 },
            ..GuidanceConfig::default()
        },
        speed: SpeedControl::Profile {
            profile: profile.clone(),
        },
        seed,
    };
    let mut session = Session::new(setup, Box::new(passenger), Pilot::HandsOff)?;
    let mut meta = session.meta();
    if let serde_json::Value::Object(p) = &mut meta.parameters {
        p.insert(
            "driver".into(),
            serde_json::to_value(&varied).unwrap_or_default(),
        );
        p.insert("base_driver".into(), driver.name.clone().into());
        p.insert(
            "speed_profile".into(),
            serde_json::to_value(&profile).unwrap_or_default(),
        );
        p.insert("model".into(), model.path().display().to_string().into());
        p.insert(
            "label".into(),
            serde_json::to_value(label).unwrap_or_default(),
        );
    }
    let max_ticks = (MAX_MANEUVER_S * f64::from(TICK_HZ)) as u64;
    let max_off_road = (MAX_OFF_ROAD_S * f64::from(TICK_HZ)) as u64;
    let mut ticks: Vec<TickRecord> = Vec::with_capacity(2048);
    while !session.finished()
        && session.run().state().time.tick() < max_ticks
        && session.run().stats().off_road_ticks < max_off_road
    {
        let mut tick = session.step();
        tick.expert_angle_rad =
            Some(f64::from_bits(label_bits.load(Ordering::Relaxed))).filter(|v| v.is_finite());
        ticks.push(tick);
    }
    Ok(Maneuver {
        meta,
        ticks,
        summary: session.summary(),
        driver: driver.name.clone(),
        seed,
    })
}

/// The manifest entry of a rollout; rollouts only ever train.
pub fn entry(m: &Maneuver, index: usize, file: String) -> ManeuverEntry {
    let mut e = m.entry(index, file, Split::Train, 0);
    e.source = super::Source::Dagger;
    e
}

/// Seed of rollout `index` of a dataset with seed `seed` (distinct from
/// the demonstrations' seeds).
pub fn rollout_seed(seed: u64, index: usize) -> u64 {
    mix_seed(mix_seed(seed, 0xDA66E5), index as u64)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    /// The labels are the passenger's, not the CNN's: they differ from the
    /// angle the autopilot tracked, and a second rollout of the same seed
    /// is identical.
    #[test]
    fn rollouts_are_labelled_by_the_passenger_and_deterministic() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../models/expert.onnx");
        let model = CnnModel::load(path).unwrap();
        let course = Course::default_slalom().unwrap();
        let plant = PlantParams::default();
        let driver = styles::expert(1);
        for kind in [LabelKind::Intended, LabelKind::Wanted] {
            let a = rollout(&course, &plant, &model, &driver, kind, 5).unwrap();
            let b = rollout(&course, &plant, &model, &driver, kind, 5).unwrap();
            assert!(a.ticks.len() > 30);
            assert_eq!(a.ticks, b.ticks);
            assert!(a.ticks.iter().all(|t| t.expert_angle_rad.is_some()));
            // The passenger's labels are what a fresh expert run over the
            // same observations says.
            let mut rng = ChaCha8Rng::seed_from_u64(5);
            let varied = styles::vary(&driver, &mut rng);
            let _ = SpeedProfile::random(&RandomProfileSpec::default(), MAX_MANEUVER_S, &mut rng);
            let mut expert = HumanDriver::new(varied, rand::Rng::random::<u64>(&mut rng));
            let mut run = crate::session::run::Run::new(
                course.clone(),
                plant.clone(),
                a.ticks[0].car.speed_mps,
            );
            let features = run.observe();
            let state = *run.state();
            let obs = Observation {
                course: &course,
                params: &plant,
                state: &state,
                features: &features,
            };
            expert.act(&obs);
            assert_eq!(
                a.ticks[0].expert_angle_rad,
                Some(kind.of(&expert)),
                "{kind:?}"
            );
        }
    }
}
