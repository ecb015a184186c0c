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

use super::maneuver::{MAX_MANEUVER_S, Maneuver};
use super::{ManeuverEntry, Split};
use crate::expert::cnn::CnnModel;
use crate::expert::driver::{DriverParams, LabelKind};
use crate::session::batch::{Executor, Job, Next, Ran, StopRule};
use crate::session::spec::{
    DriverSpec, ExpertChoice, Label, Mode, SessionSpec, SpecError, SpeedSpec,
};
use crate::sim::course::Course;
use crate::sim::plant::PlantParams;
use crate::sim::seed::mix_seed;
use crate::sim::time::TICK_HZ;

/// A rollout is cut after the car has been off the road this long, s: far
/// off the course the expert's plan no longer describes a useful recovery.
pub const MAX_OFF_ROAD_S: f64 = 1.0;

/// When a rollout stops: the finish, the time limit, or [`MAX_OFF_ROAD_S`]
/// off the road.
pub const ROLLOUT: StopRule = StopRule {
    max_ticks: (MAX_MANEUVER_S as u64) * TICK_HZ as u64,
    max_off_road_ticks: Some((MAX_OFF_ROAD_S as u64) * TICK_HZ as u64),
    stop_unclean: false,
};

/// The spec of one autopilot rollout of the CNN with `driver` (varied by
/// the seed's draw) as the labelling passenger; and the varied driver.
pub fn rollout_spec(
    course: &Course,
    plant: &PlantParams,
    driver: &DriverParams,
    label: LabelKind,
    seed: u64,
) -> (SessionSpec, DriverParams) {
    let (varied, profile, driver_seed, _) = super::maneuver::draw(driver, seed);
    let spec = SessionSpec {
        speed: SpeedSpec::Profile { profile },
        plant: plant.clone(),
        label: Label::Passenger {
            driver: Box::new(DriverSpec {
                params: varied.clone(),
                seed: Some(driver_seed),
                disturbance: None,
            }),
            label,
        },
        ..SessionSpec::new(Mode::Autopilot, course.clone(), ExpertChoice::Cnn, seed)
    };
    (spec, varied)
}

/// A finished rollout as a maneuver: its meta names the model, the
/// passenger and the label.
pub fn maneuver(ran: Ran<impl Sized>, driver: &DriverParams, model: &Arc<CnnModel>) -> Maneuver {
    let mut meta = ran.session.meta();
    meta.mode = "dagger".to_owned();
    if let (
        serde_json::Value::Object(p),
        Label::Passenger {
            driver: passenger,
            label,
        },
    ) = (&mut meta.parameters, &ran.session.spec().label)
    {
        p.insert(
            "driver".into(),
            serde_json::to_value(&passenger.params).unwrap_or_default(),
        );
        p.insert("base_driver".into(), driver.name.clone().into());
        p.insert("model".into(), model.path().display().to_string().into());
        p.insert(
            "label".into(),
            serde_json::to_value(label).unwrap_or_default(),
        );
    }
    Maneuver {
        meta,
        summary: ran.summary,
        driver: driver.name.clone(),
        seed: ran.session.spec().seed,
        ticks: ran.ticks,
    }
}

/// One rollout, on this thread.
pub fn rollout(
    course: &Course,
    plant: &PlantParams,
    model: &Arc<CnnModel>,
    driver: &DriverParams,
    label: LabelKind,
    seed: u64,
) -> Result<Maneuver, SpecError> {
    let (spec, _) = rollout_spec(course, plant, driver, label, seed);
    let open = |_: usize| -> Result<Job<()>, SpecError> {
        Ok(Job {
            session: spec.build(Some(model))?,
            stop: ROLLOUT,
            sink: (),
        })
    };
    let close = |_: usize, ran: Ran<()>| -> Result<Next<Maneuver, ()>, SpecError> {
        Ok(Next::Done(maneuver(ran, driver, model)))
    };
    let mut done = Executor::sequential().run(1, &open, &close)?;
    done.pop().ok_or(SpecError::NoModel)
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
    use crate::expert::styles;
    use crate::sim::speed_profile::{RandomProfileSpec, SpeedProfile};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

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
            let mut expert =
                crate::expert::driver::HumanDriver::new(varied, rand::Rng::random::<u64>(&mut rng));
            let mut run = crate::session::run::Run::new(
                course.clone(),
                plant.clone(),
                a.ticks[0].car.speed_mps,
            );
            let features = run.observe();
            let state = *run.state();
            let obs = crate::expert::Observation {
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
