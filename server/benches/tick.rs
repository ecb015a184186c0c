//! One control tick: 32 physics substeps of car + wheel, the seven features
//! and the cone-hit check, on the default slalom at 50 km/h mid-lane-change.
//! Target (issue 2): under 20 µs. Run with `cargo bench --bench tick`.

#![allow(missing_docs)] // criterion_group! generates undocumented items

use criterion::{Criterion, criterion_group, criterion_main};
use drivecoach::session::run::Run;
use drivecoach::sim::course::Course;
use drivecoach::sim::plant::{Controls, PlantParams};
use drivecoach::sim::vehicle::Longitudinal;
use drivecoach::sim::wheel::Hand;
use std::hint::black_box;

fn tick(c: &mut Criterion) {
    let Ok(course) = Course::default_slalom() else {
        return;
    };
    let mut run = Run::new(course, PlantParams::default(), 50.0 / 3.6);
    let mut k: u64 = 0;
    c.bench_function("control_tick_32_substeps_features_collisions", |b| {
        b.iter(|| {
            k += 1;
            // A gentle weave so the tyres, aligning torque and friction all work.
            let target = 0.6 * ((k % 90) as f64 / 90.0 * std::f64::consts::TAU).sin();
            let controls = Controls {
                hand: Some(Hand::holding(target)),
                longitudinal: Longitudinal::Speed {
                    target_mps: 50.0 / 3.6,
                },
                measured_wheel_rad: None,
            };
            let features = run.observe();
            let events = run.advance(&controls, |_, _| 0.0);
            if run.state().car.x_m > 250.0 {
                run = Run::new(run.course().clone(), PlantParams::default(), 50.0 / 3.6);
            }
            black_box((features, events))
        })
    });
}

criterion_group!(benches, tick);
criterion_main!(benches);
