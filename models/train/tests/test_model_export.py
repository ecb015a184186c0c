import json

import jax.numpy as jnp
import numpy as np
import onnx
import onnxruntime as ort
import pytest

from drivecoach_train import data as D
from drivecoach_train import export as E
from drivecoach_train import fakedata, golden
from drivecoach_train import model as M


def ort_session(path):
    return ort.InferenceSession(path, providers=["CPUExecutionProvider"])


def test_im2col_conv_equals_lax_conv():
    import jax

    p = M.init_params(jax.random.PRNGKey(1), (16, 8))
    p["conv"] = [{"w": l["w"], "b": l["b"] + 0.1} for l in p["conv"]]
    x = jax.random.normal(jax.random.PRNGKey(2), (5, 1, 5, 7))
    np.testing.assert_allclose(M.apply_normalized(p, x, "im2col"), M.apply_normalized(p, x, "lax"), atol=1e-5)


def test_param_count():
    import jax

    assert M.param_count(M.init_params(jax.random.PRNGKey(0), (64, 32))) == 109025


def test_onnx_export_checks_and_matches_jax(trained):
    path = trained["path"]
    m = onnx.load(path)
    onnx.checker.check_model(m, full_check=True)
    assert {o.domain for o in m.opset_import} == {""} and m.opset_import[0].version >= 13
    assert {n.op_type for n in m.graph.node} <= {
        "Sub", "Div", "Conv", "Min", "Exp", "Max", "Flatten", "Gemm", "Mul", "Add"
    }
    (inp,), (out,) = m.graph.input, m.graph.output
    assert inp.name == "features_5x7" and out.name == "steering_wheel_angle_rad"
    dims = [d.dim_param or d.dim_value for d in inp.type.tensor_type.shape.dim]
    assert dims[1:] == [1, 5, 7] and isinstance(dims[0], str)
    assert [d.dim_param or d.dim_value for d in out.type.tensor_type.shape.dim][1:] == [1]

    ds = trained["res"]["ds"]
    x = D.to_matrices(np.concatenate([ds.test.features, ds.fit.features[:50]]), ds.permutations).astype(np.float32)
    params, norm, perms = E.load_params(path)
    y_jax = np.asarray(M.apply_raw(params, M.norm_consts(norm, perms), jnp.asarray(x)))
    y_ort = ort_session(path).run(["steering_wheel_angle_rad"], {"features_5x7": x})[0]
    assert y_ort.shape == (len(x), 1)
    np.testing.assert_allclose(y_ort, y_jax, atol=1e-5, rtol=0)
    # the exported parameters are the trained ones
    np.testing.assert_array_equal(params["dense"][0]["w"], trained["res"]["params"]["dense"][0]["w"])
    # batch 1 works too (dynamic batch)
    y1 = ort_session(path).run(None, {"features_5x7": x[:1]})[0]
    np.testing.assert_allclose(y1, y_jax[:1], atol=1e-5, rtol=0)


def test_metadata_present_and_parseable(trained):
    meta = E.read_metadata(trained["path"])
    for k in E.METADATA_KEYS:
        assert k in meta, k
    raw = {p.key: p.value for p in onnx.load(trained["path"]).metadata_props}
    for k in ("feature_names", "feature_units", "permutations", "normalisation", "dataset_split", "training",
              "metrics", "dense_widths"):
        json.loads(raw[k])
    ds = trained["res"]["ds"]
    assert meta["drivecoach.format"] == "drivecoach-expert/2"
    assert meta["feature_names"] == ds.feature_names and len(meta["feature_units"]) == 7
    assert meta["permutations"] == ds.manifest["permutations"]
    assert meta["input_layout"] == "NCHW, row r = features[permutations[r]]"
    assert meta["output"] == "steering-wheel angle, rad, positive = left"
    assert raw["dataset_seed"] == "3" and raw["drivecoach.format"] == "drivecoach-expert/2"
    assert meta["dataset_split"]["test_indices"] == sorted(ds.test.indices)
    assert meta["dataset_split"]["train_maneuvers"] == 8 and meta["dataset_split"]["test_maneuvers"] == 2
    assert meta["dense_widths"] == [16, 8]
    for k in ("mse_train_rad2", "r2_train", "mse_test_rad2", "r2_test", "mse_train_norm", "mse_test_norm"):
        assert np.isfinite(meta["metrics"][k]), k
    t = meta["training"]
    assert t["epochs"] == 1 and t["batch"] == 4 and t["seed"] == 0 and "jax" in t["framework"]
    n = meta["normalisation"]
    assert len(n["feature_mean"]) == 7 and len(n["feature_std"]) == 7 and n["target_std"] > 0


def test_normalisation_inside_graph(trained):
    """Raw inputs into onnxruntime reproduce JAX on raw inputs; the graph does not expect normalised input."""
    path = trained["path"]
    params, norm, perms = E.load_params(path)
    assert abs(norm.feature_mean[3]) > 1.0  # speed mean in m/s: normalisation is not a no-op
    ds = trained["res"]["ds"]
    raw = D.to_matrices(ds.test.features, perms).astype(np.float32)
    y_ort = ort_session(path).run(None, {"features_5x7": raw})[0]
    # JAX on raw, normalising explicitly outside the network
    m, s = norm.matrices(perms)
    xn = ((raw - m) / s).astype(np.float32)
    y_manual = np.asarray(M.apply_normalized(params, jnp.asarray(xn))) * norm.target_std + norm.target_mean
    np.testing.assert_allclose(y_ort, y_manual, atol=1e-5, rtol=0)
    np.testing.assert_allclose(y_ort, np.asarray(M.apply_raw(params, M.norm_consts(norm, perms), jnp.asarray(raw))),
                               atol=1e-5, rtol=0)
    # and the metadata constants are the graph's constants
    inits = {i.name: onnx.numpy_helper.to_array(i) for i in onnx.load(path).graph.initializer}
    np.testing.assert_allclose(inits["norm/input_mean"], m.astype(np.float32))
    np.testing.assert_allclose(inits["norm/input_std"], s.astype(np.float32))
    # feeding already-normalised data gives something else (i.e. the graph normalises)
    y_wrong = ort_session(path).run(None, {"features_5x7": xn})[0]
    assert np.max(np.abs(y_wrong - y_ort)) > 1e-3


def test_golden_cli(trained, tmp_path):
    out = tmp_path / "golden.json"
    golden.main(["--model", trained["path"], "--data", trained["data"], "--out", str(out), "--n-test", "8"])
    g = json.loads(out.read_text())
    assert g["model"] == "expert.onnx" and len(g["inputs"]) == len(g["outputs"]) == len(g["cases"]) >= 8 + 5
    x = np.asarray(g["inputs"], np.float32)[:, None]
    assert x.shape[1:] == (1, 5, 7)
    y = ort_session(trained["path"]).run(None, {"features_5x7": x})[0][:, 0]
    np.testing.assert_allclose(y, g["outputs"], atol=1e-5, rtol=0)
    perms = E.read_metadata(trained["path"])["permutations"]
    np.testing.assert_array_equal(D.to_matrices(np.asarray(g["features"]), perms)[:, 0].astype(np.float32), x[:, 0])


def test_elu_identity_matches_the_onnx_elu_op():
    """The exporter's ELU subgraph against onnxruntime's own `Elu` kernel."""
    from onnx import TensorProto, helper

    def run(nodes, inits):
        g = helper.make_graph(
            nodes, "elu", [helper.make_tensor_value_info("x", TensorProto.FLOAT, ["N"])],
            [helper.make_tensor_value_info("y", TensorProto.FLOAT, ["N"])], initializer=inits,
        )
        m = helper.make_model(g, opset_imports=[helper.make_opsetid("", 13)])
        m.ir_version = 8
        onnx.checker.check_model(m, full_check=True)
        return ort_session(m.SerializeToString()).run(None, {"x": x})[0]

    x = np.concatenate([np.linspace(-60, 60, 20001), [-1e30, -1e-30, 0.0, 1e-30, 1e30, 3.4e38]]).astype(np.float32)
    reference = run([helper.make_node("Elu", ["x"], ["y"], alpha=1.0)], [])
    nodes = []
    E._elu(nodes, "x", "y")
    ours = run(nodes, [E._init("elu/zero", np.float32(0.0)), E._init("elu/one", np.float32(1.0))])
    assert np.all(np.isfinite(ours))
    np.testing.assert_allclose(ours, reference, atol=2e-7, rtol=1e-6)


def test_the_trained_speed_range_is_the_train_splits_and_annotate_adds_it(trained, tmp_path):
    """speed_range_mps is [min, max] of the train split's speed column, rounded outward to 0.01 m/s
    (computed here with numpy from the split, not by the function under test); annotate writes the same
    key into a model without it, keeps the graph, and refuses a dataset whose test maneuvers differ."""
    import onnx

    from drivecoach_train import annotate as A

    ds = trained["res"]["ds"]
    v = ds.train.features[:, ds.feature_names.index("speed_mps")]
    expected = [np.floor(v.min() * 100) / 100, np.ceil(v.max() * 100) / 100]
    meta = E.read_metadata(trained["path"])
    assert meta["speed_range_mps"] == pytest.approx(expected, abs=1e-12)
    assert expected[0] <= v.min() and v.max() <= expected[1] and expected[1] - expected[0] < (v.max() - v.min()) + 0.02

    m = onnx.load(trained["path"])
    kept = [p for p in m.metadata_props if p.key != "speed_range_mps"]
    del m.metadata_props[:]
    m.metadata_props.extend(kept)
    bare = str(tmp_path / "bare.onnx")
    onnx.save_model(m, bare)
    out = str(tmp_path / "annotated.onnx")
    assert A.annotate(bare, trained["data"], out) == pytest.approx(expected, abs=1e-12)
    assert E.read_metadata(out)["speed_range_mps"] == pytest.approx(expected, abs=1e-12)
    assert onnx.load(out).graph.SerializeToString() == onnx.load(bare).graph.SerializeToString()

    other = tmp_path / "other_ds"
    fakedata.write_dataset(str(other), n_maneuvers=10, ticks=60, seed=4, n_test=3)
    with pytest.raises(D.DatasetError, match="test maneuvers"):
        A.annotate(bare, str(other), str(tmp_path / "never.onnx"))
