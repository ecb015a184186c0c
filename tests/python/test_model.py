"""The shipped model as standard ONNX: onnx.checker accepts it, onnxruntime
reproduces the golden fixtures (the training framework's outputs) that
tract also reproduces (tests/model.rs); the server refuses a model whose
metadata disagrees with its features, naming the field; and the training
pipeline, run small on a dataset the binary writes, exports a model that
the Rust side loads and evaluates to the same R² the Python side reports."""

import json

import numpy as np
import onnx
import onnxruntime as ort
import pytest

from conftest import ROOT, run

MODEL = ROOT / "models" / "expert.onnx"
GOLDEN = ROOT / "models" / "fixtures" / "expert_golden.json"


def test_shipped_model_is_standard_onnx_and_matches_golden():
    model = onnx.load(str(MODEL))
    onnx.checker.check_model(model, full_check=True)
    assert model.opset_import[0].version >= 13
    golden = json.loads(GOLDEN.read_text())
    session = ort.InferenceSession(str(MODEL), providers=["CPUExecutionProvider"])
    x = np.asarray(golden["inputs"], dtype=np.float32).reshape(-1, 1, 5, 7)
    (y,) = session.run(["steering_wheel_angle_rad"], {"features_5x7": x})
    np.testing.assert_allclose(y.reshape(-1), np.asarray(golden["outputs"]), atol=1e-5, rtol=0)
    meta = {p.key: p.value for p in model.metadata_props}
    for key in ("feature_names", "feature_units", "permutations", "normalisation", "metrics", "dataset_seed"):
        assert key in meta


def test_metadata_mismatch_is_refused_naming_the_field(tmp_path, small_dataset):
    model = onnx.load(str(MODEL))
    for p in model.metadata_props:
        if p.key == "feature_units":
            units = json.loads(p.value)
            units[3] = "km/h"
            p.value = json.dumps(units)
    bad = tmp_path / "kmh.onnx"
    onnx.save(model, str(bad))
    r = run("eval-model", "--data", str(small_dataset), "--model", str(bad), check=False)
    assert r.returncode == 1
    assert "feature_units" in r.stderr and "km/h" in r.stderr


def test_pipeline_trains_exports_and_rust_evaluates_the_same_r2(tmp_path, small_dataset):
    from drivecoach_train import train

    out = tmp_path / "small.onnx"
    metrics_path = tmp_path / "metrics.json"
    train.main(["--data", str(small_dataset), "--out", str(out), "--epochs", "1", "--batch", "4",
                "--dense", "16,8", "--no-pin", "--quiet", "--metrics-out", str(metrics_path)])
    python_side = json.loads(metrics_path.read_text())
    python_metrics = python_side.get("metrics", python_side)
    r = run("eval-model", "--data", str(small_dataset), "--model", str(out), "--json")
    rust_side = json.loads(r.stdout)
    assert rust_side["test"]["samples"] > 0
    assert rust_side["r2_test"] == pytest.approx(python_metrics["r2_test"], abs=1e-4)
    assert rust_side["test"]["mse_rad2"] == pytest.approx(python_metrics["mse_test_rad2"], rel=1e-3)


def test_split_is_by_maneuver(small_dataset):
    """No test maneuver's samples reach training: every sample the loader
    puts in fit/val comes from a manifest train maneuver, every test sample
    from a test maneuver, and the Rust split is a seeded choice of whole
    maneuvers."""
    from drivecoach_train import data

    m = json.loads((small_dataset / "manifest.json").read_text())
    train_idx = {x["index"] for x in m["maneuvers"] if x["split"] == "train"}
    test_idx = {x["index"] for x in m["maneuvers"] if x["split"] == "test"}
    assert test_idx and train_idx and not (train_idx & test_idx)
    ds = data.load_dataset(str(small_dataset), val_frac=0.2, seed=0)
    assert set(np.unique(ds.fit.maneuver)) | set(np.unique(ds.val.maneuver)) <= train_idx
    assert set(np.unique(ds.test.maneuver)) == test_idx
    assert len(ds.test) == sum(x["ticks"] for x in m["maneuvers"] if x["split"] == "test")
