//! A session's input check and the physical-wheel mode: the measured angle
//! is the wheel's, guidance is streamed for the law beside the wheel.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use super::*;
use crate::session::spec::{ExpertChoice, Mode, SpecError, SpeedSpec};
use crate::sim::course::Course;

#[test]
fn input_is_checked_once_where_it_enters() {
    assert!(DriverInput::new(Some(0.1), 0.3, 0.0).is_ok());
    assert!(DriverInput::new(None, 1.0, 1.0).is_ok());
    assert_eq!(
        DriverInput::new(Some(f64::NAN), 0.0, 0.0)
            .err()
            .map(|e| e.to_string()),
        Some(format!(
            "hand_angle_rad must be finite and within ±{MAX_HAND_ANGLE_RAD:.3}, got NaN"
        ))
    );
    assert!(DriverInput::new(Some(13.0), 0.0, 0.0).is_err());
    assert_eq!(
        DriverInput::new(None, 1.5, 0.0),
        Err(InputError::Pedal("throttle", 1.5))
    );
    assert!(DriverInput::new(None, 0.0, f64::INFINITY).is_err());
    assert!(matches!(
        DriverInput::measured(f64::NAN, 0.0, 0.0),
        Err(InputError::WheelAngle(a)) if a.is_nan()
    ));
    assert!(DriverInput::measured(0.1, 2.0, 0.0).is_err());
}

fn physical(mode: Mode) -> SessionSpec {
    let mut spec = SessionSpec::new(mode, Course::default_slalom().unwrap(), ExpertChoice::D1, 5);
    spec.speed = SpeedSpec::Constant { kmh: 30.0 };
    spec.wheel = WheelSource::Physical;
    spec
}

/// The measured angle is where the wheel is at the end of the tick (the
/// next record's start), whatever torque acts; the record keeps the
/// measurement and no hand; the stream carries the tick's target and the
/// envelope.
#[test]
fn a_physical_wheel_is_where_it_is_measured() {
    let mut session = physical(Mode::Trainee).build(None).unwrap();
    let angles = [0.0, 0.2, 0.5, -0.3, -0.3, 1.0];
    let mut previous = None;
    for (k, &a) in angles.iter().enumerate() {
        session.set_input(DriverInput::measured(a, 0.0, 0.0).unwrap());
        let record = session.step();
        assert_eq!(record.input.wheel_angle_rad, Some(a));
        assert_eq!(record.input.hand_angle_rad, None);
        if let Some(p) = previous {
            assert_eq!(
                record.wheel.angle_rad, p,
                "tick {k} starts at the last measurement"
            );
        }
        assert!((session.run().state().wheel.angle_rad - a).abs() < 1e-12);
        previous = Some(a);
        let stream = session.guidance_stream().expect("guidance engaged");
        assert_eq!(stream.tick, record.tick);
        let expert = record.expert_angle_rad.expect("d1 gives θd");
        assert!((stream.target_rad - expert).abs() < 1e-12);
        assert_eq!(stream.torque_max_nm, 3.0);
        assert!(stream.stiffness_nm_per_rad > 0.0 && stream.damping_nms_per_rad > 0.0);
    }
    // Without a measurement the wheel stays where it was.
    session.set_input(DriverInput::new(None, 0.0, 0.0).unwrap());
    session.step();
    assert!((session.run().state().wheel.angle_rad - 1.0).abs() < 1e-12);
}

#[test]
fn only_a_person_holds_a_physical_wheel() {
    let refused = physical(Mode::Autopilot).build(None).err();
    assert!(matches!(
        refused,
        Some(SpecError::PhysicalWheelNeedsAPerson)
    ));
    let mut simulated = physical(Mode::Trainee);
    simulated.wheel = WheelSource::Simulated;
    assert!(simulated.build(None).unwrap().guidance_stream().is_none());
}

/// A session's τ_max can be lowered (a physical wheel's peak): the law
/// and the stream keep to it; beyond the envelope's ceiling it is refused.
#[test]
fn the_torque_limit_is_a_session_setting() {
    let mut spec = physical(Mode::Trainee);
    spec.guidance.torque_max_nm = Some(2.2);
    let mut session = spec.clone().build(None).unwrap();
    for _ in 0..60 {
        session.set_input(DriverInput::measured(-1.5, 0.0, 0.0).unwrap());
        let record = session.step();
        assert!(record.wheel.guidance_torque_nm.abs() <= 2.2 + 1e-12);
    }
    let stream = session.guidance_stream().unwrap();
    assert_eq!(stream.torque_max_nm, 2.2);
    spec.guidance.torque_max_nm = Some(11.0);
    let refused = spec
        .build(None)
        .err()
        .map(|e| e.to_string())
        .unwrap_or_default();
    assert!(refused.contains("envelope.torque_max_nm"), "{refused}");
}

fn shipped_cnn() -> std::sync::Arc<crate::expert::cnn::CnnModel> {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../models/expert.onnx");
    crate::expert::cnn::CnnModel::load(path).unwrap()
}

fn trained_speed_events(session: &mut Session, ticks: usize) -> Vec<(u64, Event)> {
    let mut seen = Vec::new();
    for _ in 0..ticks {
        let r = session.step();
        for e in r.events {
            if matches!(
                e,
                Event::OutsideTrainedSpeed { .. } | Event::InsideTrainedSpeed { .. }
            ) {
                seen.push((r.tick, e));
            }
        }
    }
    seen
}

/// With the CNN, a speed outside the model's trained speeds is said once
/// (an event, and the state the HUD reads), and its return once; inside
/// them nothing is said; a synthetic expert has no trained speeds.
#[test]
fn the_cnn_says_when_the_speed_is_outside_what_it_was_trained_on() {
    let model = shipped_cnn();
    let range = model.speed_range().unwrap();
    let autopilot = |kmh: f64, expert| {
        let mut spec = SessionSpec::new(
            Mode::Autopilot,
            Course::default_slalom().unwrap(),
            expert,
            2,
        );
        spec.speed = SpeedSpec::Constant { kmh };
        spec.build(Some(&model)).unwrap()
    };
    let mut fast = autopilot(80.0, ExpertChoice::Cnn);
    let events = trained_speed_events(&mut fast, 60);
    assert_eq!(events.len(), 1, "{events:?}");
    assert!(
        matches!(events[0], (0, Event::OutsideTrainedSpeed { speed_mps, range: r })
        if (speed_mps - 80.0 / 3.6).abs() < 1e-9 && r == range)
    );
    assert_eq!(fast.outside_trained_speed(), Some(range));

    let mut inside = autopilot(40.0, ExpertChoice::Cnn);
    assert_eq!(trained_speed_events(&mut inside, 90), []);
    assert_eq!(inside.outside_trained_speed(), None);

    let mut synthetic = autopilot(80.0, ExpertChoice::D1);
    assert_eq!(trained_speed_events(&mut synthetic, 30), []);
    assert_eq!(synthetic.trained_speed_range(), None);

    // From a standstill on the pedals: outside at once, back in as the car
    // passes the lowest trained speed, and the restart forgets it.
    let mut spec = SessionSpec::new(
        Mode::Trainee,
        Course::default_slalom().unwrap(),
        ExpertChoice::Cnn,
        2,
    );
    spec.speed = SpeedSpec::Pedals {
        initial_speed_mps: 0.0,
    };
    let mut pedals = spec.build(Some(&model)).unwrap();
    pedals.set_input(DriverInput::new(Some(0.0), 1.0, 0.0).unwrap());
    let events = trained_speed_events(&mut pedals, 300);
    assert!(
        matches!(events[0], (0, Event::OutsideTrainedSpeed { speed_mps, .. }) if speed_mps == 0.0),
        "{events:?}"
    );
    assert!(
        matches!(events.get(1), Some((_, Event::InsideTrainedSpeed { speed_mps })) if *speed_mps >= range.min_mps && *speed_mps < range.min_mps + 0.5),
        "{events:?}"
    );
    pedals.restart();
    assert_eq!(pedals.outside_trained_speed(), None);
}
