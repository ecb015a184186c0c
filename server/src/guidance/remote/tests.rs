//! The law beside the wheel: it is the server's law (same torque, substep by
//! substep, from the same inputs), its safety holds whatever arrives, and
//! the golden vectors the browser's copy is checked against are current.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::{Value, json};

use super::*;
use crate::guidance::{AuthorityMode, Guidance, GuidanceConfig, gains};
use crate::sim::plant::{PlantParams, PlantState};
use crate::sim::time::SUBSTEP_DT_S;
use crate::sim::vehicle::VehicleState;

/// Where the browser's tests read the vectors.
const GOLDEN: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../web/test/fixtures/guidance-golden.json"
);

fn stream(tick: u64, target_rad: f64) -> GuidanceStream {
    GuidanceStream {
        tick,
        target_rad,
        authority: 1.0,
        stiffness_nm_per_rad: 40.0,
        damping_nms_per_rad: 2.2,
        feedforward: 1.0,
        align_torque_nm: 0.0,
        torque_max_nm: 3.0,
        slew_nm_per_s: 60.0,
        bandwidth_radps: 20.0,
        stale_after_s: STALE_AFTER_S,
    }
}

/// A physical wheel for the scenarios: J = 0.05 kg·m², B = 0.1 N·m·s/rad, a
/// soft hand towards `hand_rad`; semi-implicit Euler over `dt`.
struct Wheel {
    angle_rad: f64,
    rate_radps: f64,
}

impl Wheel {
    fn advance(&mut self, torque_nm: f64, hand_rad: f64, dt: f64) {
        let hand_nm = 2.0 * (hand_rad - self.angle_rad) - 0.2 * self.rate_radps;
        let accel = (torque_nm + hand_nm - 0.1 * self.rate_radps) / 0.05;
        self.rate_radps += accel * dt;
        self.angle_rad += self.rate_radps * dt;
    }
}

/// The server's law and this one see the same wheel states and the same
/// parameters: their torques agree to rounding at the 960 Hz substep, from
/// engagement through target changes, saturation and the slew limit.
#[test]
fn the_law_beside_the_wheel_is_the_servers_law() {
    let plant = PlantParams::default();
    let config = GuidanceConfig {
        mode: AuthorityMode::Fixed { authority: 0.8 },
        ..GuidanceConfig::default()
    };
    let speed = 40.0 / 3.6;
    let mut server = Guidance::new(config.clone(), &plant).unwrap();
    let mut remote = RemoteLaw::new();
    let g = gains::effective(&config.gains, &plant, speed, None, 0.8);
    let mut state = PlantState {
        car: VehicleState::at(0.0, 0.0, 0.0, speed),
        ..PlantState::default()
    };
    // The car's front force is zero and the speed constant, so the gains
    // and the aligning torque are the same every substep on both sides.
    state.car.front_lateral_force_n = 0.0;
    let mut wheel = Wheel {
        angle_rad: 0.1,
        rate_radps: 0.0,
    };
    let mut worst: f64 = 0.0;
    let mut peak: f64 = 0.0;
    for tick in 0..90u64 {
        let target = 1.2 * (tick as f64 * 0.15).sin() + if tick > 45 { 2.0 } else { 0.0 };
        server.set_target(target, tick);
        remote.receive(GuidanceStream {
            tick,
            target_rad: target.clamp(-plant.wheel.lock_rad, plant.wheel.lock_rad),
            authority: 0.8,
            stiffness_nm_per_rad: g.stiffness_nm_per_rad,
            damping_nms_per_rad: g.damping_nms_per_rad,
            feedforward: g.feedforward,
            align_torque_nm: 0.0,
            torque_max_nm: config.envelope.torque_max_nm,
            slew_nm_per_s: config.envelope.slew_nm_per_s,
            bandwidth_radps: config.reference.bandwidth_radps,
            stale_after_s: STALE_AFTER_S,
        });
        for _ in 0..32 {
            state.wheel.angle_rad = wheel.angle_rad;
            state.wheel.rate_radps = wheel.rate_radps;
            let a = server.torque(&state, None);
            let b = remote.step(wheel.angle_rad, wheel.rate_radps, SUBSTEP_DT_S);
            worst = worst.max((a - b).abs());
            peak = peak.max(a.abs());
            wheel.advance(a, 0.0, SUBSTEP_DT_S);
        }
    }
    assert!(peak > 2.9, "the scenario reaches the limit ({peak})");
    assert!(worst <= 1e-9, "torques differ by {worst} N·m");
}

/// Whatever arrives — random streams (some non-finite, some out of
/// order), random wheel states and steps, stops — the output is finite,
/// within ±τ_max of the last good stream, slew-limited, and it is zero
/// within 100 ms of the streams stopping or of a stop.
#[test]
fn safety_holds_whatever_arrives() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for _ in 0..200 {
        let mut law = RemoteLaw::new();
        let mut last = 0.0;
        let mut t = 0.0;
        let mut tick = 0u64;
        let mut next_stream = 0.0;
        let quiet_from = rng.random_range(0.2..1.0);
        let stop_at = rng.random_range(0.0..2.0);
        let mut zero_by: Option<f64> = None;
        while t < 1.5 {
            if t >= next_stream && t < quiet_from {
                let mut s = stream(tick, rng.random_range(-8.0..8.0));
                s.stiffness_nm_per_rad = rng.random_range(0.0..400.0);
                if rng.random_bool(0.05) {
                    s.target_rad = f64::NAN;
                }
                if rng.random_bool(0.05) {
                    s.tick = tick.saturating_sub(3);
                }
                law.receive(s);
                tick += 1;
                next_stream += TICK_DT_S;
            }
            if zero_by.is_none() && t >= quiet_from {
                zero_by = Some(quiet_from + 0.1);
            }
            if t >= stop_at {
                law.stop();
                zero_by = Some(zero_by.map_or(stop_at + 0.1, |z: f64| z.min(stop_at + 0.1)));
            }
            let dt = rng.random_range(0.001..0.008);
            let angle = if rng.random_bool(0.02) {
                f64::NAN
            } else {
                rng.random_range(-8.0..8.0)
            };
            let out = law.step(angle, rng.random_range(-30.0..30.0), dt);
            t += dt;
            assert!(out.is_finite());
            assert!(out.abs() <= 3.0 + 1e-12, "{out}");
            assert!((out - last).abs() <= 60.0 * dt * (1.0 + 1e-9) + 1e-15);
            if zero_by.is_some_and(|z| t >= z) {
                assert_eq!(out, 0.0, "not zero 100 ms after the streams stopped");
            }
            last = out;
        }
    }
}

/// One scenario for the golden vectors: streams from `target(t)` every
/// tick until `quiet_s`, the wheel stepped at `dt(i)`, stops and resumes
/// at the given times, and `nan_at` steps given a non-finite angle.
struct Scenario {
    name: &'static str,
    duration_s: f64,
    dt: fn(usize) -> f64,
    target: fn(f64) -> f64,
    authority: fn(f64) -> f64,
    quiet_s: f64,
    stop: Option<(f64, f64)>,
    nan_at: &'static [usize],
}

fn run(s: &Scenario) -> Value {
    let mut law = RemoteLaw::new();
    let mut wheel = Wheel {
        angle_rad: 0.05,
        rate_radps: 0.0,
    };
    let mut ops = Vec::new();
    let (mut t, mut tick, mut next_stream, mut stopped) = (0.0, 0u64, 0.0, false);
    let mut i = 0;
    while t < s.duration_s {
        if t >= next_stream && t < s.quiet_s {
            let a = (s.authority)(t);
            let mut st = stream(tick, (s.target)(t));
            st.authority = a;
            st.stiffness_nm_per_rad = 40.0 * a;
            st.damping_nms_per_rad = 2.2 * a;
            st.feedforward = a;
            st.align_torque_nm = -0.4 * wheel.angle_rad;
            law.receive(st);
            ops.push(json!({ "op": "stream", "stream": st }));
            tick += 1;
            next_stream += TICK_DT_S;
        }
        if let Some((stop, resume)) = s.stop {
            if !stopped && t >= stop && t < resume {
                law.stop();
                stopped = true;
                ops.push(json!({ "op": "stop" }));
            } else if stopped && t >= resume {
                law.resume();
                stopped = false;
                ops.push(json!({ "op": "resume" }));
            }
        }
        let dt = (s.dt)(i);
        let angle = if s.nan_at.contains(&i) {
            f64::NAN
        } else {
            wheel.angle_rad
        };
        let torque = law.step(angle, wheel.rate_radps, dt);
        ops.push(json!([angle, wheel.rate_radps, dt, torque]));
        wheel.advance(torque, 0.0, dt);
        t += dt;
        i += 1;
    }
    json!({ "name": s.name, "ops": ops })
}

fn golden() -> Value {
    let scenarios = [
        Scenario {
            name: "tracking at 500 Hz",
            duration_s: 1.5,
            dt: |_| 0.002,
            target: |t| 0.9 * (3.0 * t).sin(),
            authority: |_| 1.0,
            quiet_s: f64::INFINITY,
            stop: None,
            nan_at: &[],
        },
        Scenario {
            name: "jittered reports, 250-1000 Hz",
            duration_s: 1.0,
            dt: |i| 0.001 + 0.003 * (((i * 7919) % 101) as f64 / 100.0),
            target: |t| if t < 0.4 { 0.3 } else { -0.6 },
            authority: |_| 1.0,
            quiet_s: f64::INFINITY,
            stop: None,
            nan_at: &[],
        },
        Scenario {
            name: "saturation and slew",
            duration_s: 0.8,
            dt: |_| 0.004,
            target: |t| if t < 0.1 { 0.0 } else { 3.0 },
            authority: |_| 1.0,
            quiet_s: f64::INFINITY,
            stop: None,
            nan_at: &[],
        },
        Scenario {
            name: "stream goes stale",
            duration_s: 0.9,
            dt: |_| 0.002,
            target: |_| 1.5,
            authority: |_| 1.0,
            quiet_s: 0.5,
            stop: None,
            nan_at: &[],
        },
        Scenario {
            name: "stop and resume",
            duration_s: 1.2,
            dt: |_| 0.002,
            target: |t| 1.2 * (2.0 * t).cos(),
            authority: |_| 1.0,
            quiet_s: f64::INFINITY,
            stop: Some((0.4, 0.7)),
            nan_at: &[],
        },
        Scenario {
            name: "non-finite angle",
            duration_s: 0.6,
            dt: |_| 0.002,
            target: |_| 1.0,
            authority: |_| 1.0,
            quiet_s: f64::INFINITY,
            stop: None,
            nan_at: &[100, 101, 102],
        },
        Scenario {
            name: "fading authority",
            duration_s: 1.5,
            dt: |_| 0.003,
            target: |t| 0.7 * (4.0 * t).sin(),
            authority: |t| (1.0 - 0.6 * t).max(0.0),
            quiet_s: f64::INFINITY,
            stop: None,
            nan_at: &[],
        },
    ];
    json!({
        "format": "drivecoach-guidance-golden/1",
        "about": "Generated by the server's tests (guidance::remote); \
                  run `DRIVECOACH_BLESS=1 cargo test --release guidance::remote` to regenerate. \
                  A step is [angle_rad, rate_radps, dt_s, torque_nm]; null = NaN.",
        "cases": scenarios.iter().map(run).collect::<Vec<_>>(),
    })
}

/// The vectors on disk are the ones this law gives (bless with
/// `DRIVECOACH_BLESS=1`).
#[test]
fn golden_vectors_are_current() {
    let text = serde_json::to_string(&golden()).unwrap() + "\n";
    if std::env::var_os("DRIVECOACH_BLESS").is_some() {
        std::fs::write(GOLDEN, &text).unwrap();
    }
    let on_disk = std::fs::read_to_string(GOLDEN).unwrap_or_default();
    assert!(
        on_disk == text,
        "{GOLDEN} is stale: run DRIVECOACH_BLESS=1 cargo test --release guidance::remote"
    );
    // The scenarios exercise what they are named for.
    let doc = golden();
    let torques = |case: usize| -> Vec<f64> {
        doc["cases"][case]["ops"]
            .as_array()
            .unwrap()
            .iter()
            .filter_map(|op| op.as_array().map(|a| a[3].as_f64().unwrap()))
            .collect()
    };
    assert!(torques(2).iter().any(|t| (t - 3.0).abs() < 1e-12));
    assert_eq!(torques(3).last(), Some(&0.0));
}
