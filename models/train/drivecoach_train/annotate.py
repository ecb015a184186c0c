"""Adds the trained speed range to an exported model that lacks it.

  PYTHONPATH=models/train python -m drivecoach_train.annotate --model models/expert.onnx --data out/dataset

Training writes `speed_range_mps` itself (train.build_metadata); this is for a
model trained before it did. The range is taken from the train split of the
dataset the model was trained on, which is checked first: the same test
maneuvers as the model's `dataset_split`, and the same dataset seed. Only the
metadata changes; the graph and its weights are kept byte for byte.
"""

from __future__ import annotations

import argparse
import json
import sys

import onnx

from . import data as D
from .export import read_metadata


def annotate(model_path: str, data_dir: str, out_path: str) -> list:
    model = onnx.load(model_path)
    meta = read_metadata(model)
    ds = D.load_dataset(data_dir, val_frac=0.0)
    split = meta.get("dataset_split", {})
    if sorted(split.get("test_indices", [])) != sorted(ds.test.indices):
        raise D.DatasetError(f"{data_dir}: its test maneuvers are not the model's ({model_path} dataset_split.test_indices)")
    if str(meta.get("dataset_seed")) != str(ds.manifest.get("seed")):
        raise D.DatasetError(f"{data_dir}: dataset seed {ds.manifest.get('seed')}, the model's is {meta.get('dataset_seed')}")
    rng = D.speed_range_mps(ds.train, ds.feature_names)
    props = {p.key: p.value for p in model.metadata_props}
    props["speed_range_mps"] = json.dumps(rng)
    del model.metadata_props[:]
    onnx.helper.set_model_props(model, props)
    onnx.checker.check_model(model, full_check=True)
    onnx.save_model(model, out_path)
    return rng


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", required=True)
    ap.add_argument("--data", required=True, help="the dataset directory the model was trained on")
    ap.add_argument("--out", help="where to write (default: in place)")
    a = ap.parse_args(argv)
    rng = annotate(a.model, a.data, a.out or a.model)
    print(f"speed_range_mps {rng} -> {a.out or a.model}")


if __name__ == "__main__":
    main(sys.argv[1:])
