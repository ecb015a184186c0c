"""ONNX export of the trained CNN, built node by node with onnx.helper.

Graph (opset 13, standard ops only):
  features_5x7 [N,1,5,7] -Sub(mean)-Div(std)- Conv ELU Conv ELU Conv ELU - Flatten
  - Gemm ELU Gemm ELU Gemm - Mul(target_std) - Add(target_mean) -> steering_wheel_angle_rad [N,1]

ELU (alpha 1) is written as the exact identity elu(x) = max(x, exp(min(x, 0)) - 1)
(e^x - 1 >= x for every x, with equality only at 0) instead of the `Elu` op: tract
lowers `Elu` to a broadcast comparison and a select that cost more than the
convolutions they follow, while Min/Exp/Sub/Max with scalar constants stay cheap
element-wise kernels. onnxruntime agrees with the `Elu` graph to ~1e-6 (tested).
"""

from __future__ import annotations

import json
from typing import Dict, Tuple

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

INPUT_NAME = "features_5x7"
OUTPUT_NAME = "steering_wheel_angle_rad"
# Version 2: the features' references include lanes of boundary rows
# (server/src/expert/features.rs); the server refuses version 1.
MODEL_FORMAT = "drivecoach-expert/2"
INPUT_LAYOUT = "NCHW, row r = features[permutations[r]]"
OUTPUT_DESC = "steering-wheel angle, rad, positive = left"
OPSET = 13
IR_VERSION = 8  # ONNX 1.10+; old enough for tract and any current onnxruntime

METADATA_KEYS = (
    "drivecoach.format",
    "feature_names",
    "feature_units",
    "permutations",
    "input_layout",
    "output",
    "normalisation",
    "dataset_seed",
    "dataset_split",
    "training",
    "metrics",
    "dense_widths",
    "speed_range_mps",
)


def _init(name: str, arr) -> onnx.TensorProto:
    return numpy_helper.from_array(np.ascontiguousarray(np.asarray(arr, np.float32)), name)


def _elu(nodes: list, x: str, out: str) -> None:
    """Appends ELU(alpha=1) of `x` as `out` (see the module doc)."""
    nodes += [
        helper.make_node("Min", [x, "elu/zero"], [out + "/neg"], name=out + "/neg"),
        helper.make_node("Exp", [out + "/neg"], [out + "/exp"], name=out + "/exp"),
        helper.make_node("Sub", [out + "/exp", "elu/one"], [out + "/expm1"], name=out + "/expm1"),
        helper.make_node("Max", [x, out + "/expm1"], [out], name=out),
    ]


def build_model(params, norm, permutations, metadata: Dict[str, object]) -> onnx.ModelProto:
    """params: numpy/JAX params in model.py layout; norm: data.Normalisation; metadata: key -> str|json-able."""
    mean_m, std_m = norm.matrices(permutations)
    inits = [
        _init("norm/input_mean", mean_m),
        _init("norm/input_std", std_m),
        _init("norm/target_std", [norm.target_std]),
        _init("norm/target_mean", [norm.target_mean]),
        _init("elu/zero", np.float32(0.0)),
        _init("elu/one", np.float32(1.0)),
    ]
    nodes = [
        helper.make_node("Sub", [INPUT_NAME, "norm/input_mean"], ["x_centered"], name="normalise_sub"),
        helper.make_node("Div", ["x_centered", "norm/input_std"], ["x_norm"], name="normalise_div"),
    ]
    x = "x_norm"
    for i, layer in enumerate(params["conv"]):
        w, b = f"conv{i + 1}/W", f"conv{i + 1}/B"
        inits += [_init(w, layer["w"]), _init(b, layer["b"])]
        nodes.append(
            helper.make_node(
                "Conv", [x, w, b], [f"conv{i + 1}"], name=f"conv{i + 1}",
                kernel_shape=[2, 2], strides=[1, 1], pads=[0, 0, 0, 0], dilations=[1, 1], group=1,
            )
        )
        _elu(nodes, f"conv{i + 1}", f"conv{i + 1}_elu")
        x = f"conv{i + 1}_elu"
    nodes.append(helper.make_node("Flatten", [x], ["flat"], name="flatten", axis=1))
    x = "flat"
    n_dense = len(params["dense"])
    for j, layer in enumerate(params["dense"]):
        w, b = f"dense{j + 1}/W", f"dense{j + 1}/B"
        inits += [_init(w, layer["w"]), _init(b, layer["b"])]
        out = f"dense{j + 1}"
        nodes.append(helper.make_node("Gemm", [x, w, b], [out], name=out, alpha=1.0, beta=1.0, transA=0, transB=0))
        if j < n_dense - 1:
            _elu(nodes, out, out + "_elu")
            out = out + "_elu"
        x = out
    nodes.append(helper.make_node("Mul", [x, "norm/target_std"], ["y_scaled"], name="denormalise_mul"))
    nodes.append(helper.make_node("Add", ["y_scaled", "norm/target_mean"], [OUTPUT_NAME], name="denormalise_add"))

    graph = helper.make_graph(
        nodes,
        "drivecoach_expert_cnn",
        [helper.make_tensor_value_info(INPUT_NAME, TensorProto.FLOAT, ["N", 1, 5, 7])],
        [helper.make_tensor_value_info(OUTPUT_NAME, TensorProto.FLOAT, ["N", 1])],
        initializer=inits,
        doc_string="Raw 5x7 feature matrix in (normalisation inside the graph), steering-wheel angle in rad out.",
    )
    model = helper.make_model(
        graph,
        opset_imports=[helper.make_opsetid("", OPSET)],
        producer_name="drivecoach_train",
        producer_version="1",
        doc_string="drivecoach expert CNN (seed paper II.C); see metadata_props and models/README.md",
    )
    model.ir_version = IR_VERSION
    props = {k: (v if isinstance(v, str) else json.dumps(v, sort_keys=False)) for k, v in metadata.items()}
    helper.set_model_props(model, props)
    onnx.checker.check_model(model, full_check=True)
    return model


def save(model: onnx.ModelProto, path: str) -> None:
    onnx.save_model(model, path)
    onnx.checker.check_model(path, full_check=True)


def read_metadata(model_or_path) -> Dict[str, object]:
    """metadata_props as a dict, JSON values parsed where they parse."""
    m = onnx.load(model_or_path) if isinstance(model_or_path, str) else model_or_path
    out: Dict[str, object] = {}
    for p in m.metadata_props:
        try:
            out[p.key] = json.loads(p.value)
        except ValueError:
            out[p.key] = p.value
    return out


def load_params(model_or_path) -> Tuple[dict, object, list]:
    """Rebuilds (params, Normalisation, permutations) from an exported ONNX file's initializers."""
    from .data import Normalisation

    m = onnx.load(model_or_path) if isinstance(model_or_path, str) else model_or_path
    t = {i.name: numpy_helper.to_array(i) for i in m.graph.initializer}
    meta = read_metadata(m)
    conv, dense = [], []
    i = 1
    while f"conv{i}/W" in t:
        conv.append({"w": t[f"conv{i}/W"], "b": t[f"conv{i}/B"]})
        i += 1
    j = 1
    while f"dense{j}/W" in t:
        dense.append({"w": t[f"dense{j}/W"], "b": t[f"dense{j}/B"]})
        j += 1
    norm = Normalisation.from_json(meta["normalisation"])
    return {"conv": conv, "dense": dense}, norm, meta["permutations"]
