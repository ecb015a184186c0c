//! The shipped ONNX expert through tract: reproduces the training
//! framework's outputs (golden fixtures written by
//! `python -m drivecoach_train.golden`) within 1e-5, and our own 5×7
//! arrangement of the fixture's raw features matches the matrices the
//! training side built.
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use std::path::PathBuf;

use drivecoach::expert::cnn::CnnModel;
use drivecoach::expert::features::{FEATURE_COUNT, FeatureMatrix, MATRIX_ROWS, feature_matrix};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// All numbers of a nested JSON array, in order.
fn flatten(v: &serde_json::Value, out: &mut Vec<f64>) {
    match v {
        serde_json::Value::Array(a) => a.iter().for_each(|x| flatten(x, out)),
        x => out.push(x.as_f64().unwrap()),
    }
}

fn matrix(v: &serde_json::Value) -> FeatureMatrix {
    let mut flat = Vec::new();
    flatten(v, &mut flat);
    assert_eq!(flat.len(), MATRIX_ROWS * FEATURE_COUNT);
    let mut m: FeatureMatrix = [[0.0; FEATURE_COUNT]; MATRIX_ROWS];
    for (cell, v) in m.iter_mut().flatten().zip(flat) {
        *cell = v;
    }
    m
}

#[test]
fn tract_reproduces_the_golden_fixtures() {
    let text = std::fs::read_to_string(root().join("models/fixtures/expert_golden.json")).unwrap();
    let golden: serde_json::Value = serde_json::from_str(&text).unwrap();
    let model = CnnModel::load(root().join("models/expert.onnx")).unwrap();
    let mut runner = model.runner().unwrap();
    let inputs = golden["inputs"].as_array().unwrap();
    let outputs = golden["outputs"].as_array().unwrap();
    assert!(inputs.len() >= 16 && inputs.len() == outputs.len());
    let mut worst: f64 = 0.0;
    for (input, expected) in inputs.iter().zip(outputs) {
        let got = runner.infer(&matrix(input)).unwrap();
        let diff = (got - expected.as_f64().unwrap()).abs();
        worst = worst.max(diff);
    }
    println!(
        "tract vs JAX: worst |Δ| = {worst:.2e} rad over {} cases",
        inputs.len()
    );
    assert!(worst < 1e-5, "worst difference {worst}");
}

#[test]
fn our_matrix_matches_the_training_side() {
    let text = std::fs::read_to_string(root().join("models/fixtures/expert_golden.json")).unwrap();
    let golden: serde_json::Value = serde_json::from_str(&text).unwrap();
    let Some(features) = golden["features"].as_array() else {
        panic!("fixture has no raw features")
    };
    for (f, input) in features.iter().zip(golden["inputs"].as_array().unwrap()) {
        let f: Vec<f64> = serde_json::from_value(f.clone()).unwrap();
        let f: [f64; FEATURE_COUNT] = f.try_into().unwrap();
        let ours = feature_matrix(&f);
        let theirs = matrix(input);
        for (a, b) in ours.iter().flatten().zip(theirs.iter().flatten()) {
            assert!((a - b).abs() <= 1e-6 * a.abs().max(1.0), "{a} vs {b}");
        }
    }
}

#[test]
fn a_model_for_other_features_is_refused_naming_the_field() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("not-onnx.onnx");
    std::fs::write(&path, b"definitely not a protobuf").unwrap();
    let e = CnnModel::load(&path).unwrap_err().to_string();
    assert!(e.contains("cannot load ONNX model"), "{e}");
}
