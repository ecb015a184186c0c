"""A tree baseline beside the shipped CNN, on the same split.

    python -m drivecoach_train.baseline --data out/dataset --model models/expert.onnx [--json]

Fits scikit-learn's HistGradientBoostingRegressor (max_iter=500,
max_leaf_nodes=63, otherwise its defaults, random_state fixed) on the 7 raw
features of each tick's own row (the features at the tick, no history, no
permutation matrix) of the dataset's train split, and reports its test R²
and MSE next to the CNN's, which sees the 5×7 matrix the server builds
(`to_matrices`) through onnxruntime. Both use every train maneuver (the
CNN's own validation carve-out is part of train) and the same test
maneuvers of the manifest, so the numbers compare. Fit time is wall clock
on this machine, for the model card."""

import argparse
import json
import time

import numpy as np
import onnxruntime as ort
from sklearn.ensemble import HistGradientBoostingRegressor

from .data import load_dataset, to_matrices

TREE_PARAMS = {"max_iter": 500, "max_leaf_nodes": 63, "random_state": 0}


def r2(y, yhat) -> float:
    y, yhat = np.asarray(y, np.float64), np.asarray(yhat, np.float64)
    return float(1.0 - np.sum((y - yhat) ** 2) / np.sum((y - np.mean(y)) ** 2))


def scores(y, yhat) -> dict:
    return {"r2": r2(y, yhat), "mse_rad2": float(np.mean((np.asarray(y) - np.asarray(yhat)) ** 2))}


def cnn_predict(model_path: str, features: np.ndarray, permutations) -> np.ndarray:
    sess = ort.InferenceSession(model_path, providers=["CPUExecutionProvider"])
    name = sess.get_inputs()[0].name
    x = to_matrices(features, permutations).astype(np.float32)
    out = [sess.run(None, {name: x[i:i + 4096]})[0].reshape(-1) for i in range(0, len(x), 4096)]
    return np.concatenate(out).astype(np.float64) if out else np.zeros(0)


def run(data_dir: str, model_path: str) -> dict:
    ds = load_dataset(data_dir, val_frac=0.0)
    tree = HistGradientBoostingRegressor(**TREE_PARAMS)
    t0 = time.perf_counter()
    tree.fit(ds.train.features, ds.train.target)
    fit_s = time.perf_counter() - t0
    res = {
        "data": data_dir,
        "train_maneuvers": len(ds.train.indices),
        "test_maneuvers": len(ds.test.indices),
        "train_samples": len(ds.train),
        "test_samples": len(ds.test),
        "tree": {"params": TREE_PARAMS, "fit_s": fit_s,
                 "train": scores(ds.train.target, tree.predict(ds.train.features)),
                 "test": scores(ds.test.target, tree.predict(ds.test.features))},
    }
    if model_path:
        res["cnn"] = {"model": model_path,
                      "train": scores(ds.train.target, cnn_predict(model_path, ds.train.features, ds.permutations)),
                      "test": scores(ds.test.target, cnn_predict(model_path, ds.test.features, ds.permutations))}
    return res


def main(argv=None) -> dict:
    p = argparse.ArgumentParser(prog="python -m drivecoach_train.baseline", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", required=True, help="dataset directory (drivecoach dataset --out)")
    p.add_argument("--model", default="", help="ONNX model to score on the same split (optional)")
    p.add_argument("--json", action="store_true", help="print JSON")
    args = p.parse_args(argv)
    res = run(args.data, args.model)
    if args.json:
        print(json.dumps(res, indent=2))
    else:
        t = res["tree"]
        print(f"{res['train_maneuvers']} train / {res['test_maneuvers']} test maneuvers "
              f"({res['train_samples']} / {res['test_samples']} ticks)")
        print(f"tree (HistGradientBoosting, raw 7 features): test R² {t['test']['r2']:.4f}, "
              f"MSE {t['test']['mse_rad2']:.3e} rad²; fit {t['fit_s']:.1f} s")
        if "cnn" in res:
            c = res["cnn"]
            print(f"CNN ({c['model']}): test R² {c['test']['r2']:.4f}, MSE {c['test']['mse_rad2']:.3e} rad²")
    return res


if __name__ == "__main__":
    main()
