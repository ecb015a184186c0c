"""Golden I/O fixtures for the Rust (tract) side.

  PYTHONPATH=models/train python -m drivecoach_train.golden --model models/expert.onnx \
      --data out/dataset --out models/fixtures/expert_golden.json

inputs: raw 5x7 matrices (row r = features[permutations[r]]) from test-split ticks plus edge
cases; outputs: the JAX forward pass (float32 math, as the graph) of the parameters stored
in the ONNX file, printed as float64. onnxruntime is checked against them before writing.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os

import numpy as np

from . import data as D

TOLERANCE = 1e-5


def pick_test_samples(ds, n: int, seed: int = 0):
    """n test-split ticks spread over maneuvers: the largest |target| ones and seeded random others."""
    t = ds.test if len(ds.test) else ds.train
    rng = np.random.default_rng(seed)
    k_ext = min(n // 4, len(t))
    extreme = list(np.argsort(-np.abs(t.target))[: k_ext])
    rest = [i for i in rng.permutation(len(t)) if i not in set(extreme)][: n - len(extreme)]
    sel = sorted(int(i) for i in extreme + rest)
    return [(t.features[i], f"{'test' if len(ds.test) else 'train'} maneuver {int(t.maneuver[i])} tick {int(t.tick[i])}")
            for i in sel]


def edge_cases(norm):
    m = np.asarray(norm.feature_mean, np.float64)
    cases = [(m.copy(), "edge: train feature means")]
    cases.append((np.zeros(7), "edge: all zeros"))
    for state, name in ((1.0, "left"), (2.0, "right"), (3.0, "straight")):
        f = m.copy()
        f[0] = state
        cases.append((f, f"edge: means with lateral_state {state:g} ({name})"))
    cases.append((np.array([1.0, 3.5, 1.0, 60 / 3.6, 0.2, 0.5, 2.0]), "edge: at cone set, 60 km/h, turning left hard"))
    cases.append((np.array([2.0, -3.5, 0.01, 15 / 3.6, -0.2, -0.5, -2.0]), "edge: far from cones, 15 km/h, right"))
    return cases


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--model", required=True)
    p.add_argument("--data", required=True)
    p.add_argument("--out", required=True)
    p.add_argument("--n-test", type=int, default=16)
    p.add_argument("--seed", type=int, default=0)
    a = p.parse_args(argv)

    import jax.numpy as jnp
    import onnxruntime as ort

    from . import export as E
    from . import model as M

    params, norm, perms = E.load_params(a.model)
    meta = E.read_metadata(a.model)
    ds = D.load_dataset(a.data, val_frac=0.0)
    if ds.permutations.tolist() != perms:
        raise SystemExit("dataset permutations differ from the model's")
    cases = pick_test_samples(ds, a.n_test, a.seed) + edge_cases(norm)
    feats = np.stack([c[0] for c in cases]).astype(np.float64)
    x = D.to_matrices(feats, perms).astype(np.float32)
    y = np.asarray(M.apply_raw(params, M.norm_consts(norm, perms), jnp.asarray(x)))[:, 0]

    sess = ort.InferenceSession(a.model, providers=["CPUExecutionProvider"])
    y_ort = sess.run([E.OUTPUT_NAME], {E.INPUT_NAME: x})[0][:, 0]
    err = float(np.max(np.abs(y_ort.astype(np.float64) - y.astype(np.float64))))
    if err > TOLERANCE:
        raise SystemExit(f"onnxruntime differs from JAX by {err:.3e} > {TOLERANCE}")

    with open(a.model, "rb") as f:
        sha = hashlib.sha256(f.read()).hexdigest()
    out = {
        "model": os.path.basename(a.model),
        "model_sha256": sha,
        "format": meta.get("drivecoach.format"),
        "input_name": E.INPUT_NAME,
        "output_name": E.OUTPUT_NAME,
        "input_shape_per_case": [1, 1, 5, 7],
        "tolerance_abs": TOLERANCE,
        "generated_by": f"python -m drivecoach_train.golden --model {a.model} --data {a.data} --out {a.out}",
        "max_abs_err_onnxruntime": err,
        "cases": [c[1] for c in cases],
        "features": [[float(v) for v in f] for f in feats],
        "inputs": [[[float(v) for v in row] for row in m[0]] for m in x],
        "outputs": [float(v) for v in y.astype(np.float64)],
    }
    os.makedirs(os.path.dirname(os.path.abspath(a.out)) or ".", exist_ok=True)
    with open(a.out, "w") as f:
        json.dump(out, f, indent=1)
        f.write("\n")
    print(f"wrote {a.out}: {len(cases)} cases, onnxruntime max |err| {err:.2e}")


if __name__ == "__main__":
    main()
