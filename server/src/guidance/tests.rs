//! Tests of the whole servo on the simulated plant: sign, step response per
//! speed, smoothness across ticks, fading with a hand on, stale ramp-down,
//! and the envelope's guarantees under arbitrary inputs (proptest).

#![allow(clippy::unwrap_used, clippy::expect_used)]

use proptest::prelude::*;

use super::*;
use crate::sim::plant::Controls;
use crate::sim::vehicle::{Longitudinal, VehicleState};

fn kmh(v: f64) -> f64 {
    v / 3.6
}

fn straight(speed_mps: f64) -> PlantState {
    PlantState {
        car: VehicleState::at(0.0, 0.0, 0.0, speed_mps),
        ..PlantState::default()
    }
}

fn controls(speed_mps: f64, hand: Option<Hand>) -> Controls {
    Controls {
        hand,
        longitudinal: Longitudinal::Speed {
            target_mps: speed_mps,
        },
        measured_wheel_rad: None,
    }
}

/// One tick: target, then 32 substeps of servo + plant. Returns the torques.
fn tick(
    g: &mut Guidance,
    p: &PlantParams,
    s: &mut PlantState,
    c: &Controls,
    target: Option<f64>,
) -> [f64; 32] {
    if let Some(t) = target {
        g.set_target(t, s.time.tick());
    }
    let mut out = [0.0; 32];
    for o in &mut out {
        *o = g.torque(s, c.hand.as_ref());
        p.substep(s, c, *o);
    }
    out
}

#[derive(Debug)]
struct StepResponse {
    overshoot_pct: f64,
    settling_s: f64,
    rise_10_90_s: f64,
    final_error_deg: f64,
    peak_torque_nm: f64,
    limit_hits: u64,
}

/// Hands off, car at constant speed from a straight, θd steps 0 → `step_deg`.
fn step_response(
    speed_kmh: f64,
    step_deg: f64,
    band_pct: f64,
    config: &GuidanceConfig,
) -> StepResponse {
    let p = PlantParams::default();
    let v = kmh(speed_kmh);
    let mut s = straight(v);
    let c = controls(v, None);
    let mut g = Guidance::new(config.clone(), &p).unwrap();
    let target = step_deg.to_radians();
    let band = band_pct / 100.0 * target;
    let (mut peak, mut last_out, mut peak_torque) = (0.0f64, 0.0, 0.0f64);
    let (mut t10, mut t90) = (None, None);
    let ticks = 60; // 2 s
    for _ in 0..ticks {
        g.set_target(target, s.time.tick());
        for _ in 0..32 {
            let tau = g.torque(&s, None);
            peak_torque = peak_torque.max(tau.abs());
            p.substep(&mut s, &c, tau);
            let t = s.time.seconds();
            let th = s.wheel.angle_rad;
            peak = peak.max(th);
            if t10.is_none() && th >= 0.1 * target {
                t10 = Some(t);
            }
            if t90.is_none() && th >= 0.9 * target {
                t90 = Some(t);
            }
            if (th - target).abs() > band {
                last_out = t;
            }
        }
    }
    StepResponse {
        overshoot_pct: ((peak - target) / target * 100.0).max(0.0),
        settling_s: last_out,
        rise_10_90_s: t90.unwrap_or(f64::NAN) - t10.unwrap_or(f64::NAN),
        final_error_deg: (s.wheel.angle_rad - target).to_degrees(),
        peak_torque_nm: peak_torque,
        limit_hits: g.stats().limit_hits,
    }
}

/// (b) 30° step, hands off, 15–60 km/h: < 10 % overshoot, 2 % settling < 0.5 s.
#[test]
fn step_response_per_speed() {
    println!("30° step in θd, hands off, default config, 2 % band (±0.6°):");
    for speed in [15.0, 30.0, 45.0, 60.0] {
        let r = step_response(speed, 30.0, 2.0, &GuidanceConfig::default());
        println!(
            "  {speed:>4} km/h: overshoot {:.2} %, settling {:.3} s, rise 10–90 {:.3} s, \
             final error {:+.3}°, peak |τ| {:.2} N·m, limit hits {}",
            r.overshoot_pct,
            r.settling_s,
            r.rise_10_90_s,
            r.final_error_deg,
            r.peak_torque_nm,
            r.limit_hits
        );
        assert!(r.overshoot_pct < 10.0, "{speed} km/h: {r:?}");
        assert!(r.settling_s < 0.5, "{speed} km/h: {r:?}");
    }
}

/// (d) The sign: θd − θ > 0 gives positive torque that turns the wheel
/// towards θd in the plant, and the mirror image for θd − θ < 0 — the
/// opposite of the paper's eq. (5) with positive gains.
#[test]
fn positive_error_drives_the_wheel_towards_the_target() {
    let p = PlantParams::default();
    for target_deg in [10.0f64, -10.0] {
        let target = target_deg.to_radians();
        let mut g = Guidance::new(GuidanceConfig::default(), &p).unwrap();
        let mut s = straight(kmh(30.0));
        let c = controls(kmh(30.0), None);
        let torques = tick(&mut g, &p, &mut s, &c, Some(target));
        assert!(
            torques.iter().all(|t| t * target.signum() >= 0.0),
            "{torques:?}"
        );
        assert!(torques[31] * target.signum() > 0.0);
        for _ in 0..5 {
            tick(&mut g, &p, &mut s, &c, Some(target));
        }
        let th = s.wheel.angle_rad;
        assert!(th * target.signum() > 0.0, "moved away: {th}");
        assert!((th - target).abs() < target.abs() / 2.0, "{th}");
    }
}

/// θd as a 30 Hz staircase of a slalom-like sine: the torque has no step at
/// the tick edges (the biggest change there is no bigger than inside a tick)
/// and the slew limit never has to act.
#[test]
fn no_torque_steps_at_tick_edges() {
    let p = PlantParams::default();
    let v = kmh(45.0);
    let mut s = straight(v);
    let c = controls(v, None);
    let mut g = Guidance::new(GuidanceConfig::default(), &p).unwrap();
    let (mut edge, mut inside, mut prev) = (0.0f64, 0.0f64, 0.0);
    for k in 0..150u32 {
        let t = f64::from(k) / 30.0;
        let target = 60f64.to_radians() * (std::f64::consts::PI * 0.5 * t).sin();
        let out = tick(&mut g, &p, &mut s, &c, Some(target));
        for (i, tau) in out.iter().enumerate() {
            let d = (tau - prev).abs();
            if i == 0 {
                edge = edge.max(d);
            } else {
                inside = inside.max(d);
            }
            prev = *tau;
        }
    }
    println!(
        "60° 0.25 Hz sine at 45 km/h: max |Δτ| per substep at tick edges {edge:.5} N·m, inside {inside:.5} N·m"
    );
    assert!(edge <= inside * 1.5, "edge {edge}, inside {inside}");
    assert_eq!(g.stats().slew_limited_substeps, 0);
    assert_eq!(g.stats().limit_hits, 0);
}

/// (c, integrated) A trainee who holds the expert's line sees authority
/// fade; one who lets the wheel go the wrong way gets it back.
#[test]
fn fading_follows_the_trainee_on_the_plant() {
    let p = PlantParams::default();
    let v = kmh(30.0);
    let mut s = straight(v);
    let config = GuidanceConfig {
        mode: AuthorityMode::Fading(FadingParams::default()),
        ..GuidanceConfig::default()
    };
    let mut g = Guidance::new(config, &p).unwrap();
    let target = 20f64.to_radians();
    // Good trainee: the hand holds the target itself.
    let good = controls(v, Some(Hand::holding(target)));
    for _ in 0..(30 * 12) {
        tick(&mut g, &p, &mut s, &good, Some(target));
    }
    let faded = g.authority();
    // Bad trainee: the hand pulls to −20°.
    let bad = controls(v, Some(Hand::holding(-target)));
    for _ in 0..(30 * 3) {
        tick(&mut g, &p, &mut s, &bad, Some(target));
    }
    let back = g.authority();
    println!(
        "fading on the plant: after 12 s on the line a = {faded:.3}, after 3 s off it a = {back:.3}"
    );
    assert!((faded - 0.2).abs() < 1e-9, "{faded}");
    assert!(back > 0.9, "{back}");
}

/// Hold 3 N·m against a hand, then go stale: zero within the bound.
fn saturated_against_hand() -> (Guidance, PlantParams, PlantState, Controls) {
    let p = PlantParams::default();
    let v = kmh(30.0);
    let mut s = straight(v);
    let c = controls(v, Some(Hand::holding(0.0)));
    let mut g = Guidance::new(GuidanceConfig::default(), &p).unwrap();
    for _ in 0..30 {
        tick(&mut g, &p, &mut s, &c, Some(45f64.to_radians()));
    }
    assert_eq!(g.stats().torque_nm, 3.0);
    (g, p, s, c)
}

/// (e) `stale()` ⇒ zero within `stale_time_bound_s` (0.1 s), held until
/// `resume()`; a missing target does the same after 3 ticks.
#[test]
fn stale_ramps_to_zero_within_the_bound() {
    let (mut g, p, mut s, c) = saturated_against_hand();
    let bound = g.stale_time_bound_s();
    assert!((bound - 0.1).abs() < 1e-12);
    g.stale();
    let mut zero_at = None;
    for n in 1..=(3 * 32) {
        if n % 32 == 1 {
            g.set_target(45f64.to_radians(), s.time.tick()); // targets keep coming
        }
        let tau = g.torque(&s, c.hand.as_ref());
        p.substep(&mut s, &c, tau);
        if tau == 0.0 && zero_at.is_none() {
            zero_at = Some(n);
        }
        if zero_at.is_some() {
            assert_eq!(tau, 0.0, "held at zero while stale");
        }
    }
    let zero_s = zero_at.unwrap() as f64 * SUBSTEP_DT_S;
    println!("stale(): 3 N·m → 0 in {zero_s:.4} s (bound {bound} s)");
    assert!(zero_s <= bound + 1e-12, "{zero_s}");
    assert!(g.stats().stale);
    g.resume();
    let out = tick(&mut g, &p, &mut s, &c, Some(45f64.to_radians()));
    assert!(out[31] > 0.0, "re-engaged");

    // Missing targets: stale after 3 ticks, then zero within the bound.
    let (mut g, p, mut s, c) = saturated_against_hand();
    let mut zero_at = None;
    for n in 1..=(6 * 32) {
        let tau = g.torque(&s, c.hand.as_ref());
        p.substep(&mut s, &c, tau);
        if tau == 0.0 && zero_at.is_none() {
            zero_at = Some(n);
        }
    }
    let zero_s = zero_at.unwrap() as f64 * SUBSTEP_DT_S;
    println!(
        "no target: 3 N·m → 0 {zero_s:.4} s after the last targeted tick ended (stale after 3 ticks, then the ramp)"
    );
    assert!(zero_s <= 0.1 + bound + 2.0 * SUBSTEP_DT_S, "{zero_s}");
    let out = tick(&mut g, &p, &mut s, &c, Some(45f64.to_radians()));
    assert!(out[31] > 0.0, "a fresh target re-engages");
}

#[test]
fn nonfinite_inputs_fault_and_are_counted() {
    let (mut g, p, mut s, c) = saturated_against_hand();
    g.set_target(f64::NAN, s.time.tick());
    let before = g.stats().nonfinite_inputs;
    let mut n = 0;
    while g.torque(&s, c.hand.as_ref()) != 0.0 {
        p.substep(&mut s, &c, g.stats().torque_nm);
        n += 1;
        assert!(g.stats().faulted);
    }
    // Full slew: 3 N·m at 60 N·m/s = 50 ms = 48 substeps.
    assert!(n <= 48, "{n}");
    assert_eq!(before, 1);
    let mut bad = s;
    bad.wheel.rate_radps = f64::INFINITY;
    g.set_target(0.1, s.time.tick());
    assert_eq!(g.torque(&bad, None), 0.0);
    assert_eq!(g.stats().nonfinite_inputs, 2);
    let weird_hand = Hand {
        damping_nms_per_rad: f64::NAN,
        ..Hand::holding(0.0)
    };
    g.torque(&s, Some(&weird_hand));
    assert!(g.stats().faulted);
}

#[test]
fn invalid_configs_are_rejected_with_the_field() {
    let p = PlantParams::default();
    let mut c = GuidanceConfig::default();
    c.gains.base_stiffness_nm_per_rad = f64::INFINITY;
    let err = Guidance::new(c, &p).unwrap_err();
    assert!(err.to_string().contains("base_stiffness"), "{err}");
    let mut g = Guidance::new(GuidanceConfig::default(), &p).unwrap();
    assert!(
        g.set_mode(AuthorityMode::Fixed {
            authority: f64::NAN
        })
        .is_err()
    );
    assert_eq!(g.config().mode, AuthorityMode::default());
}

/// Informational: hands-on step (hand holding 0 at the default grip) and
/// the aligning feed-forward's effect at 60 km/h, for the report.
#[test]
fn report_hands_on_and_feedforward_numbers() {
    let p = PlantParams::default();
    for ff in [1.0, 0.0] {
        let v = kmh(60.0);
        let mut s = straight(v);
        let c = controls(v, None);
        let mut config = GuidanceConfig::default();
        config.gains.align_feedforward = ff;
        let mut g = Guidance::new(config, &p).unwrap();
        for _ in 0..60 {
            tick(&mut g, &p, &mut s, &c, Some(30f64.to_radians()));
        }
        let align = p
            .wheel
            .align_torque_nm(s.car.front_lateral_force_n, p.vehicle.steering_ratio);
        println!(
            "60 km/h hold of 30°, feed-forward {ff}: error {:+.3}°, aligning torque {align:.3} N·m",
            (s.wheel.angle_rad - 30f64.to_radians()).to_degrees()
        );
    }
    let v = kmh(30.0);
    let mut s = straight(v);
    let c = controls(v, Some(Hand::holding(0.0)));
    let mut g = Guidance::new(GuidanceConfig::default(), &p).unwrap();
    let mut peak = 0.0f64;
    for _ in 0..60 {
        tick(&mut g, &p, &mut s, &c, Some(10f64.to_radians()));
        peak = peak.max(s.wheel.angle_rad);
    }
    println!(
        "hands on (K_h 10, B_h 0.5) holding 0°, θd 10° at 30 km/h: wheel settles at {:.2}° (peak {:.2}°), torque {:.2} N·m",
        s.wheel.angle_rad.to_degrees(),
        peak.to_degrees(),
        g.stats().torque_nm
    );
}

// ---------------------------------------------------------------- proptest

fn wild() -> impl Strategy<Value = f64> {
    prop_oneof![
        6 => -10.0..10.0f64,
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(f64::NEG_INFINITY),
        1 => Just(1e300),
        1 => Just(-1e300),
        1 => Just(f64::MAX),
        1 => Just(0.0),
        1 => any::<f64>(),
    ]
}

/// Mostly valid but extreme, sometimes invalid.
fn gain() -> impl Strategy<Value = f64> {
    prop_oneof![
        6 => 0.0..1e3f64,
        1 => Just(1e300),
        1 => Just(f64::MAX),
        1 => Just(0.0),
        1 => wild(),
    ]
}

fn mode() -> impl Strategy<Value = AuthorityMode> {
    prop_oneof![
        Just(AuthorityMode::Off),
        prop_oneof![4 => 0.0..=1.0f64, 1 => wild()]
            .prop_map(|authority| AuthorityMode::Fixed { authority }),
        (0.0..0.2f64, 0.2..1.0f64, 0.01..10.0f64).prop_map(|(lo, hi, w)| {
            AuthorityMode::Fading(FadingParams {
                error_low_rad: lo,
                error_high_rad: hi,
                window_s: w,
                rise_per_s: 100.0,
                fall_per_s: 100.0,
                ..FadingParams::default()
            })
        }),
    ]
}

fn config() -> impl Strategy<Value = GuidanceConfig> {
    (
        mode(),
        (
            gain(),
            gain(),
            gain(),
            prop_oneof![4 => 0.0..=1.0f64, 1 => wild()],
        ),
        gain(),
        (
            prop_oneof![4 => 0.0..=10.0f64, 1 => wild()],
            gain(),
            0.0..=1.0f64,
            0u32..5,
        ),
    )
        .prop_map(
            |(mode, (p0, cv, zeta, ff), bw, (tmax, slew, ramp, stale))| GuidanceConfig {
                mode,
                gains: GainSchedule {
                    base_stiffness_nm_per_rad: p0,
                    align_stiffness_factor: cv,
                    damping_ratio: zeta,
                    align_feedforward: ff,
                },
                reference: ReferenceFilterParams {
                    bandwidth_radps: bw,
                },
                envelope: EnvelopeParams {
                    torque_max_nm: tmax,
                    slew_nm_per_s: slew,
                    stale_ramp_s: ramp,
                    target_stale_after_ticks: stale,
                },
            },
        )
}

#[derive(Debug, Clone)]
enum Op {
    Target(f64, u64),
    Torque {
        wheel: (f64, f64),
        car: (f64, f64),
        hand: Option<(f64, f64, f64)>,
        repeat: u8,
    },
    Stale,
    Resume,
    Reset,
    Mode(AuthorityMode),
}

fn op() -> impl Strategy<Value = Op> {
    prop_oneof![
        4 => (wild(), 0u64..1000).prop_map(|(t, k)| Op::Target(t, k)),
        8 => (
            (wild(), wild()),
            (wild(), prop_oneof![3 => -5e3..5e3f64, 1 => wild()]),
            proptest::option::of((wild(), wild(), wild())),
            1u8..40,
        )
            .prop_map(|(wheel, car, hand, repeat)| Op::Torque {
                wheel,
                car,
                hand,
                repeat
            }),
        1 => Just(Op::Stale),
        1 => Just(Op::Resume),
        1 => Just(Op::Reset),
        1 => mode().prop_map(Op::Mode),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 512, ..ProptestConfig::default() })]

    /// (a) Whatever comes in, what goes out is finite, within ±τ_max and
    /// within the slew limit of the previous output.
    #[test]
    fn output_is_always_finite_bounded_and_slew_limited(
        config in config(),
        ops in proptest::collection::vec(op(), 1..120),
    ) {
        let plant = PlantParams::default();
        let Ok(mut g) = Guidance::new(config.clone(), &plant) else {
            prop_assert!(config.validate().is_err());
            return Ok(());
        };
        let tmax = config.envelope.torque_max_nm;
        let step = config.envelope.slew_nm_per_s * SUBSTEP_DT_S
            * (1.0 + envelope::SNAP_TOLERANCE) + 1e-15;
        let mut prev = 0.0f64;
        let mut state = PlantState::default();
        for op in ops {
            match op {
                Op::Target(t, k) => g.set_target(t, k),
                Op::Torque { wheel, car, hand, repeat } => {
                    state.wheel.angle_rad = wheel.0;
                    state.wheel.rate_radps = wheel.1;
                    state.car.speed_mps = car.0;
                    state.car.front_lateral_force_n = car.1;
                    let hand = hand.map(|(a, k, b)| Hand {
                        target_angle_rad: a,
                        stiffness_nm_per_rad: k,
                        damping_nms_per_rad: b,
                    });
                    for _ in 0..repeat {
                        let tau = g.torque(&state, hand.as_ref());
                        prop_assert!(tau.is_finite(), "{tau}");
                        prop_assert!(tau.abs() <= tmax, "{tau} > {tmax}");
                        prop_assert!((tau - prev).abs() <= step, "{prev} → {tau}");
                        prev = tau;
                        state.time.advance_substep();
                    }
                }
                Op::Stale => g.stale(),
                Op::Resume => g.resume(),
                Op::Reset => g.reset(),
                Op::Mode(m) => {
                    let valid = m.validate().is_ok();
                    prop_assert_eq!(g.set_mode(m).is_ok(), valid);
                }
            }
            let st = g.stats();
            prop_assert!(st.authority.is_finite() && (0.0..=1.0).contains(&st.authority));
            prop_assert!(st.rms_error_rad.is_finite());
        }
    }
}
