"""Reading drivecoach datasets (manifest.json + one MCAP recording per maneuver).

A training sample is one 30 Hz control tick:
  input  = the tick's 7 `features` arranged as a 5x7 matrix whose row r is
           features[permutations[r]] (permutations from the manifest, never hard-coded)
  target = the manifest's `label` field of the same tick, a steering-wheel angle
           (rad, + = left): `expert_angle_rad` (the angle the expert wants the
           wheel at) or, for datasets that don't name a label, `wheel.angle_rad`.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from typing import Dict, List, Optional, Sequence

import numpy as np
from mcap.reader import make_reader

DATASET_FORMAT = "drivecoach-dataset/1"
TICK_TOPIC = "/drivecoach/tick"
N_FEATURES = 7
N_ROWS = 5
LABELS = ("wheel.angle_rad", "expert_angle_rad")


def label_field(manifest: dict) -> str:
    """Which tick field is the training target (see the module doc)."""
    label = manifest.get("label", "wheel.angle_rad")
    if label not in LABELS:
        raise DatasetError(f"manifest.json: label {label!r} is not one of {LABELS}")
    return label


def _label(msg: dict, label: str):
    return msg["wheel"]["angle_rad"] if label == "wheel.angle_rad" else msg.get("expert_angle_rad")

def feature_units(manifest: dict) -> List[str]:
    """The units the dataset's manifest gives for its features, in order. The
    server compares them verbatim with its own, so they are copied, never
    rewritten here."""
    units = manifest.get("feature_units")
    names = manifest.get("feature_names", [])
    if not isinstance(units, list) or len(units) != len(names):
        raise DatasetError("manifest.json: feature_units missing or not one per feature_names entry")
    return [str(u) for u in units]


class DatasetError(ValueError):
    pass


def load_manifest(data_dir: str) -> dict:
    path = os.path.join(data_dir, "manifest.json")
    with open(path, "r", encoding="utf-8") as f:
        man = json.load(f)
    fmt = man.get("format")
    if fmt != DATASET_FORMAT:
        raise DatasetError(f"{path}: format {fmt!r}, expected {DATASET_FORMAT!r}")
    names = man.get("feature_names")
    if not isinstance(names, list) or len(names) != N_FEATURES:
        raise DatasetError(f"{path}: feature_names must list {N_FEATURES} names, got {names!r}")
    validate_permutations(man.get("permutations"))
    if not man.get("maneuvers"):
        raise DatasetError(f"{path}: no maneuvers")
    seen = set()
    for m in man["maneuvers"]:
        if m.get("split") not in ("train", "test"):
            raise DatasetError(f"maneuver {m.get('index')}: split must be train|test, got {m.get('split')!r}")
        if m["index"] in seen:
            raise DatasetError(f"duplicate maneuver index {m['index']}")
        seen.add(m["index"])
    return man


def validate_permutations(perms) -> np.ndarray:
    arr = np.asarray(perms)
    if arr.shape != (N_ROWS, N_FEATURES) or arr.dtype.kind not in "iu":
        raise DatasetError(f"permutations must be {N_ROWS}x{N_FEATURES} integers, got {perms!r}")
    for row in arr:
        if sorted(row.tolist()) != list(range(N_FEATURES)):
            raise DatasetError(f"permutation row {row.tolist()} is not a permutation of 0..{N_FEATURES - 1}")
    return arr.astype(np.int64)


def to_matrices(features: np.ndarray, permutations) -> np.ndarray:
    """[N,7] feature vectors -> [N,1,5,7] (NCHW) with row r = features[permutations[r]]."""
    perms = validate_permutations(permutations)
    features = np.asarray(features)
    if features.ndim != 2 or features.shape[1] != N_FEATURES:
        raise DatasetError(f"features must be [N,{N_FEATURES}], got {features.shape}")
    return features[:, perms][:, None, :, :]


@dataclass
class Maneuver:
    index: int
    split: str
    features: np.ndarray  # [T,7] float64
    target: np.ndarray  # [T] float64, the label field
    ticks: np.ndarray  # [T] int64
    dropped: int = 0  # ticks dropped because of non-finite values


def read_maneuver(path: str, index: int = -1, split: str = "", label: str = "wheel.angle_rad") -> Maneuver:
    """Reads the /drivecoach/tick messages of one recording (zstd chunks, JSON messages)."""
    feats: List[List[float]] = []
    target: List[float] = []
    ticks: List[int] = []
    dropped = 0
    with open(path, "rb") as f:
        reader = make_reader(f)
        for _schema, channel, message in reader.iter_messages(topics=[TICK_TOPIC]):
            if channel.message_encoding != "json":
                raise DatasetError(f"{path}: {TICK_TOPIC} encoding {channel.message_encoding!r}, expected json")
            msg = json.loads(message.data)
            fv = msg["features"]
            if len(fv) != N_FEATURES:
                raise DatasetError(f"{path}: tick {msg.get('tick')} has {len(fv)} features, expected {N_FEATURES}")
            y = _label(msg, label)
            if y is None or any(v is None for v in fv) or not all(math.isfinite(v) for v in fv) or not math.isfinite(y):
                dropped += 1
                continue
            feats.append(fv)
            target.append(y)
            ticks.append(int(msg.get("tick", len(ticks))))
    order = np.argsort(np.asarray(ticks, dtype=np.int64), kind="stable")
    return Maneuver(
        index=index,
        split=split,
        features=np.asarray(feats, dtype=np.float64).reshape(-1, N_FEATURES)[order],
        target=np.asarray(target, dtype=np.float64)[order],
        ticks=np.asarray(ticks, dtype=np.int64)[order],
        dropped=dropped,
    )


@dataclass
class Split:
    """Samples of a set of maneuvers; `maneuver` gives each sample's maneuver index."""

    features: np.ndarray  # [N,7] float64
    target: np.ndarray  # [N] float64
    maneuver: np.ndarray  # [N] int64
    tick: np.ndarray  # [N] int64
    indices: List[int] = field(default_factory=list)  # maneuver indices in this split

    def __len__(self) -> int:
        return int(self.target.shape[0])


def _concat(mans: Sequence[Maneuver]) -> Split:
    if not mans:
        return Split(np.zeros((0, N_FEATURES)), np.zeros(0), np.zeros(0, np.int64), np.zeros(0, np.int64), [])
    return Split(
        features=np.concatenate([m.features for m in mans]),
        target=np.concatenate([m.target for m in mans]),
        maneuver=np.concatenate([np.full(len(m.target), m.index, np.int64) for m in mans]),
        tick=np.concatenate([m.ticks for m in mans]),
        indices=[m.index for m in mans],
    )


@dataclass
class Dataset:
    manifest: dict
    permutations: np.ndarray  # [5,7]
    feature_names: List[str]
    train: Split  # every manifest split == "train" maneuver (fit + val)
    fit: Split  # train maneuvers used for gradient steps
    val: Split  # train maneuvers held out for the lr schedule / model selection
    test: Split  # manifest split == "test"; only for reporting
    dropped_ticks: int = 0


def choose_val(train_indices: Sequence[int], val_frac: float, seed: int) -> List[int]:
    """Whole maneuvers carved out of the train split (seeded), never single ticks."""
    idx = sorted(train_indices)
    n_val = int(round(val_frac * len(idx)))
    if val_frac > 0 and len(idx) >= 2:
        n_val = min(max(n_val, 1), len(idx) - 1)
    else:
        n_val = 0
    rng = np.random.default_rng(np.random.SeedSequence([seed, 0x7A1]))
    return sorted(int(i) for i in rng.choice(idx, size=n_val, replace=False)) if n_val else []


def speed_range_mps(split: "Split", feature_names: Sequence[str]) -> List[float]:
    """[lowest, highest] speed of a split's samples, m/s, rounded outward to 0.01:
    the speeds a model trained on it has seen (the server warns outside them)."""
    if len(split) == 0:
        raise DatasetError("no samples to take a speed range from")
    v = split.features[:, list(feature_names).index("speed_mps")]
    return [math.floor(float(v.min()) * 100.0) / 100.0, math.ceil(float(v.max()) * 100.0) / 100.0]


def load_dataset(data_dir: str, val_frac: float = 0.1, seed: int = 0, verbose: bool = False) -> Dataset:
    man = load_manifest(data_dir)
    perms = validate_permutations(man["permutations"])
    mans: Dict[str, List[Maneuver]] = {"train": [], "test": []}
    dropped = 0
    for m in sorted(man["maneuvers"], key=lambda m: m["index"]):
        rec = read_maneuver(os.path.join(data_dir, m["file"]), index=int(m["index"]), split=m["split"],
                            label=label_field(man))
        if len(rec.target) == 0:
            raise DatasetError(f"{m['file']}: no usable {TICK_TOPIC} messages")
        if "ticks" in m and int(m["ticks"]) != len(rec.target) + rec.dropped and verbose:
            print(f"warning: {m['file']}: manifest says {m['ticks']} ticks, recording has {len(rec.target) + rec.dropped}")
        dropped += rec.dropped
        mans[m["split"]].append(rec)
    if not mans["train"]:
        raise DatasetError("no train maneuvers")
    val_idx = set(choose_val([m.index for m in mans["train"]], val_frac, seed))
    ds = Dataset(
        manifest=man,
        permutations=perms,
        feature_names=list(man["feature_names"]),
        train=_concat(mans["train"]),
        fit=_concat([m for m in mans["train"] if m.index not in val_idx]),
        val=_concat([m for m in mans["train"] if m.index in val_idx]),
        test=_concat(mans["test"]),
        dropped_ticks=dropped,
    )
    if verbose:
        print(
            f"dataset {data_dir}: {len(mans['train'])} train maneuvers ({len(ds.fit)} fit samples, "
            f"{len(ds.val.indices)} val maneuvers / {len(ds.val)} samples), "
            f"{len(mans['test'])} test maneuvers ({len(ds.test)} samples), dropped {dropped} non-finite ticks"
        )
    return ds


@dataclass
class Normalisation:
    feature_mean: np.ndarray  # [7]
    feature_std: np.ndarray  # [7]
    target_mean: float
    target_std: float

    @staticmethod
    def fit(split: Split) -> "Normalisation":
        fm = split.features.mean(axis=0)
        fs = split.features.std(axis=0)
        # A constant feature carries no information; dividing by 1 keeps it finite.
        fs = np.where(fs > 1e-8, fs, 1.0)
        tm = float(split.target.mean())
        ts = float(split.target.std())
        ts = ts if ts > 1e-8 else 1.0
        return Normalisation(fm, fs, tm, ts)

    def matrices(self, permutations) -> tuple:
        """Per-element mean/std of the 5x7 input matrix: ([1,1,5,7], [1,1,5,7])."""
        perms = validate_permutations(permutations)
        return self.feature_mean[perms][None, None], self.feature_std[perms][None, None]

    def to_json(self, feature_names: Optional[Sequence[str]] = None) -> dict:
        d = {
            "method": "z-score, statistics of the train split (all manifest split == train maneuvers)",
            "feature_mean": [float(v) for v in self.feature_mean],
            "feature_std": [float(v) for v in self.feature_std],
            "target_mean": float(self.target_mean),
            "target_std": float(self.target_std),
            "in_graph": "x_n[r][c] = (x[r][c] - feature_mean[p[r][c]]) / feature_std[p[r][c]]; "
            "output = y_n * target_std + target_mean",
        }
        if feature_names is not None:
            d["feature_names"] = list(feature_names)
        return d

    @staticmethod
    def from_json(d: dict) -> "Normalisation":
        return Normalisation(
            np.asarray(d["feature_mean"], np.float64),
            np.asarray(d["feature_std"], np.float64),
            float(d["target_mean"]),
            float(d["target_std"]),
        )
