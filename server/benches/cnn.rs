//! One CNN inference, batch 1, through tract with the shipped model: the
//! per-tick cost of the expert. Compare with onnxruntime on the same file in
//! the same run: `python models/train/bench_ort.py models/expert.onnx`
//! (`scripts/bench.sh` runs both). Target (issue 3): under 40 µs and no
//! slower than onnxruntime. A second entry runs the same file planned with
//! tract's default settings, the A/B for `PLAN_KNOBS`.
#![allow(missing_docs)] // criterion_group! generates undocumented items

use criterion::{Criterion, criterion_group, criterion_main};
use drivecoach::expert::cnn::CnnModel;
use drivecoach::expert::features::feature_matrix;
use std::hint::black_box;

fn cnn(c: &mut Criterion) {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../models/expert.onnx");
    let Ok(model) = CnnModel::load(path) else {
        eprintln!("no model at {path}");
        return;
    };
    let Ok(mut runner) = model.runner() else {
        return;
    };
    let m = feature_matrix(&[1.0, 1.2, 0.05, 12.0, 0.02, 0.01, 0.3]);
    c.bench_function("cnn_inference_batch1_tract", |b| {
        b.iter(|| black_box(runner.infer(black_box(&m))))
    });
    // The same plan built with tract's default settings (no `PLAN_KNOBS`).
    let Ok(stock_model) = CnnModel::load_untuned(path) else {
        return;
    };
    let Ok(mut stock) = stock_model.runner() else {
        return;
    };
    c.bench_function("cnn_inference_batch1_tract_default_knobs", |b| {
        b.iter(|| black_box(stock.infer(black_box(&m))))
    });
}

criterion_group!(benches, cnn);
criterion_main!(benches);
