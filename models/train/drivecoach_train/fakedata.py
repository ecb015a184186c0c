"""Fake drivecoach datasets in exactly the Rust side's format (for tests and benchmarks).

  PYTHONPATH=models/train python -m drivecoach_train.fakedata --out /tmp/fake --maneuvers 573 --ticks 800

Each maneuver: a crude slalom (three lane changes) at a smoothly varying 15-60 km/h; the
target wheel.angle_rad is a KNOWN smooth function of the 7 features (`known_target`), so a
correct pipeline reaches R^2 close to 1.
"""

from __future__ import annotations

import argparse
import json
import math
import os
from typing import Callable, List, Optional, Sequence

import numpy as np
from mcap.writer import CompressionType, Writer

from .data import DATASET_FORMAT, TICK_TOPIC

FEATURE_NAMES = ["lateral_state", "dy_cone_m", "inv_dx_cone", "speed_mps", "heading_rad",
                 "heading_rate_radps", "wheel_rate_radps"]
FEATURE_UNITS = ["flag: 1 left, 2 right, 3 straight", "m", "1/(1+m)", "m/s", "rad", "rad/s", "rad/s"]
PERMUTATIONS = [[0, 1, 2, 3, 4, 5, 6], [0, 2, 4, 6, 1, 3, 5], [0, 3, 6, 2, 5, 1, 4], [3, 4, 5, 6, 0, 1, 2],
                [1, 3, 5, 0, 2, 4, 6]]

TICK_SCHEMA = {
    "$schema": "https://json-schema.org/draft/2020-12/schema", "title": "TickRecord", "type": "object",
    "properties": {"tick": {"type": "integer"}, "time_s": {"type": "number"}, "car": {"type": "object"},
                   "wheel": {"type": "object"}, "features": {"type": "array", "items": {"type": "number"}},
                   "expert_angle_rad": {"type": "number"}, "events": {"type": "array"}},
}


def known_target(f: np.ndarray) -> np.ndarray:
    """wheel angle (rad) as a known function of the 7 features, f [...,7]."""
    side = np.where(f[..., 0] == 1, 1.0, np.where(f[..., 0] == 2, -1.0, 0.0))
    return (0.6 * np.tanh(0.5 * f[..., 1]) * (0.5 + f[..., 2]) + 0.25 * side * f[..., 2]
            - 0.8 * f[..., 4] - 0.3 * f[..., 5] + 0.02 * f[..., 6] * f[..., 3] / 10.0)


def write_recording(path: str, ticks: Sequence[dict], extra_topics: bool = True) -> None:
    """One maneuver as MCAP: zstd chunks, JSON messages with JSON Schema; tick + meta/summary/event topics."""
    with open(path, "wb") as f:
        w = Writer(f, compression=CompressionType.ZSTD, chunk_size=64 * 1024)
        w.start(profile="", library="drivecoach-fake")
        sid = w.register_schema("drivecoach.TickRecord", "jsonschema", json.dumps(TICK_SCHEMA).encode())
        ch = w.register_channel(TICK_TOPIC, "json", sid)
        if extra_topics:
            gen = w.register_schema("drivecoach.Any", "jsonschema", b'{"type":"object"}')
            meta = w.register_channel("/drivecoach/meta", "json", gen)
            ev = w.register_channel("/drivecoach/event", "json", gen)
            summ = w.register_channel("/drivecoach/summary", "json", gen)
            w.add_message(meta, 0, json.dumps({"course": "slalom", "features": [9] * 7}).encode(), 0)
        for i, t in enumerate(ticks):
            ns = int(round(t["time_s"] * 1e9))
            w.add_message(ch, ns, json.dumps(t).encode(), ns, sequence=i)
            if extra_topics and i == 3:
                w.add_message(ev, ns, json.dumps({"kind": "cone_hit", "features": [0] * 7}).encode(), ns)
        if extra_topics:
            end = int(round(ticks[-1]["time_s"] * 1e9)) if ticks else 0
            w.add_message(summ, end, json.dumps({"ticks": len(ticks)}).encode(), end)
        w.finish()


def tick_record(tick: int, features: Sequence[float], wheel_angle: float, wheel_rate: float = 0.0) -> dict:
    return {
        "tick": tick, "time_s": tick / 30.0,
        "car": {"x_m": 0.0, "y_m": 0.0, "heading_rad": float(features[4]), "speed_mps": float(features[3]),
                "lateral_velocity_mps": 0.0, "yaw_rate_radps": float(features[5]), "lateral_accel_mps2": 0.0,
                "road_wheel_angle_rad": wheel_angle / 16.0},
        "wheel": {"angle_rad": float(wheel_angle), "rate_radps": float(wheel_rate), "hand_torque_nm": 0.0,
                  "guidance_torque_nm": 0.0, "align_torque_nm": 0.0},
        "features": [float(v) for v in features],
        "expert_angle_rad": float(wheel_angle), "events": [],
    }


def synth_maneuver(rng: np.random.Generator, n_ticks: int, target_fn: Callable = known_target):
    """[T,7] features of a crude slalom run, and the target."""
    dt = 1.0 / 30.0
    v0, v1 = rng.uniform(15, 60, 2) / 3.6
    s = np.linspace(0, 1, n_ticks)
    speed = v0 + (v1 - v0) * (3 * s ** 2 - 2 * s ** 3) + 0.3 * np.sin(2 * np.pi * s * rng.uniform(1, 3))
    x = np.cumsum(speed) * dt
    L = x[-1]
    cones = L * np.array([0.25, 0.5, 0.75])
    lanes = np.array([0.0, 3.5, 0.0, 3.5]) * rng.choice([1, -1])
    y = np.full(n_ticks, lanes[0])
    for k, c in enumerate(cones):  # smooth lane change ending at each cone set
        u = np.clip((x - (c - 25.0)) / 20.0, 0, 1)
        y += (lanes[k + 1] - lanes[k]) * (10 * u ** 3 - 15 * u ** 4 + 6 * u ** 5)
    y += rng.normal(0, 0.05, n_ticks).cumsum() * 0.05
    heading = np.arctan2(np.gradient(y), np.gradient(x))
    heading_rate = np.gradient(heading) / dt
    nxt = np.searchsorted(cones, x)
    x_cone = np.where(nxt < 3, cones[np.minimum(nxt, 2)], L + 30.0)
    y_cone = lanes[np.minimum(nxt + 1, 3)]
    dy = y_cone - y
    state = np.where(np.abs(dy) < 0.3, 3.0, np.where(dy > 0, 1.0, 2.0))
    inv_dx = 1.0 / (1.0 + (x_cone - x))
    feats = np.stack([state, dy, inv_dx, speed, heading, heading_rate, np.zeros(n_ticks)], axis=1)
    target = target_fn(feats)
    feats[:, 6] = np.gradient(target) / dt  # wheel rate = d(target)/dt; known_target uses it mildly
    target = target_fn(feats)
    return feats, target


def write_dataset(out: str, n_maneuvers: int = 20, ticks: int = 120, seed: int = 1, n_test: Optional[int] = None,
                  permutations=None, target_fn: Callable = known_target) -> dict:
    os.makedirs(out, exist_ok=True)
    rng = np.random.default_rng(seed)
    n_test = max(1, round(n_maneuvers * 73 / 573)) if n_test is None else n_test
    test = set(rng.choice(n_maneuvers, size=n_test, replace=False).tolist())
    mans: List[dict] = []
    for i in range(n_maneuvers):
        T = int(ticks + rng.integers(-ticks // 10, ticks // 10 + 1)) if ticks >= 20 else ticks
        feats, target = synth_maneuver(rng, T, target_fn)
        name = f"m{i:04d}.mcap"
        write_recording(os.path.join(out, name),
                        [tick_record(t, feats[t], target[t], feats[t, 6]) for t in range(T)])
        sp = feats[:, 3] * 3.6
        mans.append({"index": i, "file": name, "driver": f"d{i % 4 + 1}", "seed": int(rng.integers(1 << 31)),
                     "split": "test" if i in test else "train", "speed_min_kmh": round(float(sp.min()), 2),
                     "speed_max_kmh": round(float(sp.max()), 2), "ticks": T})
    man = {"format": DATASET_FORMAT, "seed": seed, "course": "slalom", "generator": "drivecoach_train.fakedata (FAKE data)", "feature_names": FEATURE_NAMES, "feature_units": FEATURE_UNITS,
           "permutations": permutations if permutations is not None else PERMUTATIONS, "maneuvers": mans}
    with open(os.path.join(out, "manifest.json"), "w") as f:
        json.dump(man, f, indent=1)
    return man


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", required=True)
    p.add_argument("--maneuvers", type=int, default=573)
    p.add_argument("--ticks", type=int, default=800)
    p.add_argument("--seed", type=int, default=1)
    a = p.parse_args(argv)
    man = write_dataset(a.out, a.maneuvers, a.ticks, a.seed)
    print(f"wrote {len(man['maneuvers'])} maneuvers to {a.out}")


if __name__ == "__main__":
    main()
