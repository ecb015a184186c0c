//! The verdict rules on hand-built runs on the slalom (road y ∈ [−2.5, 6] m,
//! finish at the course's `finish_x_m`), each expectation worked out from
//! the geometry, not from the code's output.

use super::*;
use crate::expert::features::FEATURE_COUNT;
use crate::session::messages::{CarMsg, InputMsg, TICK_RECORD_VERSION, WheelMsg};

fn course() -> Course {
    Course::default_slalom().unwrap_or_else(|e| panic!("{e}"))
}

fn tick(k: u64, x: f64, y: f64, heading: f64) -> TickRecord {
    TickRecord {
        version: TICK_RECORD_VERSION,
        tick: k,
        time_s: k as f64 * TICK_DT_S,
        car: CarMsg {
            x_m: x,
            y_m: y,
            heading_rad: heading,
            speed_mps: 10.0,
            lateral_velocity_mps: 0.0,
            yaw_rate_radps: 0.0,
            lateral_accel_mps2: 0.0,
            road_wheel_angle_rad: 0.0,
        },
        wheel: WheelMsg {
            angle_rad: 0.0,
            rate_radps: 0.0,
            hand_torque_nm: 0.0,
            guidance_torque_nm: 0.0,
            align_torque_nm: 0.0,
        },
        input: InputMsg {
            hand_angle_rad: Some(0.0),
            ..InputMsg::default()
        },
        features: [0.0; FEATURE_COUNT],
        expert_angle_rad: None,
        authority: 0.0,
        events: Vec::new(),
    }
}

/// A straight run at `y` from the start to past the finish, 1 m per tick.
fn straight(c: &Course, y: f64) -> Vec<TickRecord> {
    let x0 = c.start.x_m;
    let n = (c.finish_x_m - x0 + 2.0).ceil() as u64;
    let mut ticks: Vec<TickRecord> = (0..n).map(|k| tick(k, x0 + k as f64, y, 0.0)).collect();
    let k = ticks
        .iter()
        .position(|t| t.car.x_m + 1.0 >= c.finish_x_m)
        .unwrap_or_else(|| panic!("never crosses"));
    ticks[k].events.push(Event::Finished);
    ticks
}

fn judge(ticks: &[TickRecord]) -> Verdict {
    let c = course();
    let plant = PlantParams::default();
    Judge {
        course: &c,
        plant: &plant,
    }
    .verdict(ticks)
}

fn kinds(v: &Verdict) -> Vec<&FailKind> {
    v.reasons.iter().map(|r| &r.kind).collect()
}

#[test]
fn a_clean_run_passes_and_completes() {
    let c = course();
    // The slalom's sets are passed, not hit, by a run that records no hit
    // events; a straight line on the road is enough for the rules.
    let v = judge(&straight(&c, c.start.y_m));
    assert!(v.passed && v.completed, "{v:?}");
    assert!(v.reasons.is_empty());
    assert_eq!(score(&v, Some(2.0)), 100);
    assert_eq!(score(&v, None), 100);
    // 11° RMS error: q = 1 − 9/18 = 0.5 → 60 + 20.
    assert_eq!(score(&v, Some(11.0)), 80);
}

#[test]
fn a_cone_and_a_set_each_fail_with_place_and_time() {
    let c = course();
    let mut ticks = straight(&c, c.start.y_m);
    ticks[30].events.push(Event::ConeHit {
        cone: 4,
        set: Some(0),
        x_m: 0.0,
        y_m: 0.0,
    });
    ticks[31].events.push(Event::SetEntered { set: 0 });
    let v = judge(&ticks);
    assert!(!v.passed && v.completed);
    assert_eq!(
        kinds(&v),
        [
            &FailKind::ConeTouched {
                cone: 4,
                set: Some(0)
            },
            &FailKind::SetEntered { set: 0 }
        ]
    );
    assert_eq!(v.reasons[0].time_s, 30.0 * TICK_DT_S);
    assert_eq!(v.reasons[1].x_m, c.start.x_m + 31.0);
    assert!(v.reasons[1].text.contains(&c.cone_sets[0].name));
    // Two 10-point penalties from 50.
    assert_eq!(score(&v, None), 30);
}

#[test]
fn off_road_is_one_reason_per_excursion_with_its_duration() {
    let c = course();
    let mut ticks = straight(&c, c.start.y_m);
    // Car 1.8 m wide: centre at y = 5.5 puts its left side at 6.4 > 6.0.
    for t in &mut ticks[20..35] {
        t.car.y_m = 5.5;
    }
    let v = judge(&ticks);
    assert!(!v.passed && v.completed);
    assert_eq!(v.reasons.len(), 1);
    assert_eq!(v.reasons[0].kind, FailKind::OffRoad { duration_s: 0.5 });
    assert_eq!(v.reasons[0].time_s, 20.0 * TICK_DT_S);
    assert!(v.reasons[0].text.contains("left"));
    // 50 − 5 · 0.5.
    assert_eq!(score(&v, None), 48);
}

#[test]
fn crossing_the_finish_off_the_road_is_not_completing() {
    let c = course();
    let y = c.road.y_min_m - 3.0;
    let v = judge(&straight(&c, y));
    assert!(!v.passed && !v.completed);
    let last = v.reasons.last().unwrap_or_else(|| panic!("no reasons"));
    assert_eq!(last.kind, FailKind::FinishedOffRoad);
    assert!(matches!(v.reasons[0].kind, FailKind::OffRoad { .. }));
}

#[test]
fn a_run_that_stops_short_is_not_finished() {
    let c = course();
    let mut ticks = straight(&c, c.start.y_m);
    ticks.truncate(40);
    ticks.iter_mut().for_each(|t| t.events.clear());
    let v = judge(&ticks);
    assert!(!v.completed);
    assert_eq!(kinds(&v), [&FailKind::NotFinished]);
    assert_eq!(judge(&[]).reasons[0].kind, FailKind::NotFinished);
}

#[test]
fn a_heading_of_ninety_degrees_is_a_spin_and_a_wrapped_one_too() {
    let c = course();
    let mut ticks = straight(&c, c.start.y_m);
    ticks[50].car.heading_rad = 80f64.to_radians();
    ticks[51].car.heading_rad = 95f64.to_radians();
    // 2π − 3.0 rad from +x the other way round: |wrap| = 3.0 rad = 171.9°.
    ticks[52].car.heading_rad = std::f64::consts::TAU + 3.0;
    let v = judge(&ticks);
    let spin = v
        .reasons
        .iter()
        .find(|r| matches!(r.kind, FailKind::Spin { .. }))
        .unwrap_or_else(|| panic!("no spin: {v:?}"));
    assert_eq!(spin.time_s, 51.0 * TICK_DT_S);
    let FailKind::Spin { peak_heading_deg } = spin.kind else {
        unreachable!()
    };
    assert!((peak_heading_deg - 3f64.to_degrees()).abs() < 1e-9);
    // 80° alone is not a spin.
    let mut ticks = straight(&c, c.start.y_m);
    ticks[50].car.heading_rad = (-80f64).to_radians();
    assert!(judge(&ticks).passed);
}

#[test]
fn reasons_beyond_the_cap_are_counted() {
    let c = course();
    let mut ticks = straight(&c, c.start.y_m);
    let n = ticks.len();
    for k in 0..(MAX_REASONS + 5) {
        ticks[k % n].events.push(Event::ConeHit {
            cone: k,
            set: None,
            x_m: 0.0,
            y_m: 0.0,
        });
    }
    let v = judge(&ticks);
    assert_eq!((v.reasons.len(), v.omitted), (MAX_REASONS, 5));
    assert_eq!(score(&v, None), 0);
}

#[test]
fn assistance_counts_hands_off_time_and_positive_work() {
    let c = course();
    let mut ticks = straight(&c, c.start.y_m);
    // 90 ticks (3 s) hands off: assisted by time.
    for t in &mut ticks[..90] {
        t.input.hand_angle_rad = None;
    }
    let a = assistance(&ticks);
    assert!((a.hands_off_s - 3.0).abs() < 1e-12 && a.assisted);
    // Hands on; at rate 1 rad/s guidance 1 N·m, hand 3 N·m: share 1/4.
    // Negative work (a hand resisting) does not count.
    let mut ticks = straight(&c, c.start.y_m);
    for (k, t) in ticks.iter_mut().enumerate() {
        t.wheel.rate_radps = 1.0;
        t.wheel.guidance_torque_nm = 1.0;
        t.wheel.hand_torque_nm = if k % 2 == 0 { 3.0 } else { -5.0 };
    }
    let a = assistance(&ticks);
    let n = ticks.len();
    let (wg, wh) = (n as f64, 3.0 * n.div_ceil(2) as f64);
    assert!((a.guidance_work_share - wg / (wg + wh)).abs() < 1e-12);
    assert!(!a.assisted);
    // Guidance doing all the turning with the hands on: assisted by work.
    for t in &mut ticks {
        t.wheel.hand_torque_nm = 0.0;
    }
    let a = assistance(&ticks);
    assert_eq!((a.guidance_work_share, a.assisted), (1.0, true));
    // No work at all: share 0.
    assert_eq!(assistance(&straight(&c, 0.0)).guidance_work_share, 0.0);
}
