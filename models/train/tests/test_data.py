import json
import os

import numpy as np
import pytest

from drivecoach_train import data as D
from drivecoach_train import fakedata

PERMS = [[6, 5, 4, 3, 2, 1, 0], [0, 1, 2, 3, 4, 5, 6], [1, 0, 3, 2, 5, 4, 6], [3, 4, 5, 6, 0, 1, 2], [0, 0 + 2, 4, 6, 1, 3, 5]]


def write_manifest(d, maneuvers, perms=PERMS):
    man = {"format": "drivecoach-dataset/1", "seed": 7, "course": "slalom", "feature_names": fakedata.FEATURE_NAMES,
           "permutations": perms, "maneuvers": maneuvers}
    with open(os.path.join(d, "manifest.json"), "w") as f:
        json.dump(man, f)


def test_reader_hand_written_matrices(tmp_path):
    f_a = [10.0, 11.0, 12.0, 13.0, 14.0, 15.0, 16.0]
    f_b = [3.0, 1.75, 0.02, 12.1, 0.01, 0.002, 0.3]
    ticks = [fakedata.tick_record(0, f_a, 0.5), fakedata.tick_record(1, f_b, -0.25)]
    for t in ticks:
        t["expert_angle_rad"] = 99.0  # the target is wheel.angle_rad, not the expert angle
    fakedata.write_recording(str(tmp_path / "m0000.mcap"), ticks)
    write_manifest(str(tmp_path), [{"index": 0, "file": "m0000.mcap", "driver": "d1", "seed": 1, "split": "train",
                                    "speed_min_kmh": 15, "speed_max_kmh": 50, "ticks": 2}])
    ds = D.load_dataset(str(tmp_path), val_frac=0.0)
    x = D.to_matrices(ds.train.features, ds.permutations)
    assert x.shape == (2, 1, 5, 7)
    expected_a = [[16, 15, 14, 13, 12, 11, 10],
                  [10, 11, 12, 13, 14, 15, 16],
                  [11, 10, 13, 12, 15, 14, 16],
                  [13, 14, 15, 16, 10, 11, 12],
                  [10, 12, 14, 16, 11, 13, 15]]
    expected_b = [[0.3, 0.002, 0.01, 12.1, 0.02, 1.75, 3.0],
                  [3.0, 1.75, 0.02, 12.1, 0.01, 0.002, 0.3],
                  [1.75, 3.0, 12.1, 0.02, 0.002, 0.01, 0.3],
                  [12.1, 0.01, 0.002, 0.3, 3.0, 1.75, 0.02],
                  [3.0, 0.02, 0.01, 0.3, 1.75, 12.1, 0.002]]
    np.testing.assert_array_equal(x[0, 0], np.array(expected_a))
    np.testing.assert_array_equal(x[1, 0], np.array(expected_b))
    np.testing.assert_array_equal(ds.train.target, [0.5, -0.25])
    np.testing.assert_array_equal(ds.train.tick, [0, 1])


def test_manifest_permutations_are_used_not_hard_coded(tmp_path):
    fakedata.write_recording(str(tmp_path / "a.mcap"), [fakedata.tick_record(0, list(range(7)), 0.0)])
    rev = [[6, 5, 4, 3, 2, 1, 0]] * 5
    write_manifest(str(tmp_path), [{"index": 0, "file": "a.mcap", "split": "train"}], perms=rev)
    ds = D.load_dataset(str(tmp_path), val_frac=0.0)
    x = D.to_matrices(ds.train.features, ds.permutations)
    assert x[0, 0].tolist() == [[6, 5, 4, 3, 2, 1, 0]] * 5


@pytest.mark.parametrize("bad", [[[0, 1, 2, 3, 4, 5, 6]] * 4, [[0, 0, 2, 3, 4, 5, 6]] * 5, [[0, 1, 2, 3, 4, 5, 7]] * 5])
def test_bad_permutations_rejected(bad):
    with pytest.raises(D.DatasetError):
        D.validate_permutations(bad)


def test_split_never_mixes_maneuvers(fake_dataset):
    man = D.load_manifest(fake_dataset)
    test_idx = {m["index"] for m in man["maneuvers"] if m["split"] == "test"}
    train_idx = {m["index"] for m in man["maneuvers"] if m["split"] == "train"}
    assert test_idx and train_idx
    ds = D.load_dataset(fake_dataset, val_frac=0.25, seed=5)
    fit_m, val_m, test_m = set(ds.fit.maneuver.tolist()), set(ds.val.maneuver.tolist()), set(ds.test.maneuver.tolist())
    assert test_m == test_idx
    assert not (fit_m | val_m) & test_idx
    assert fit_m | val_m == train_idx and not fit_m & val_m and val_m
    assert set(ds.train.maneuver.tolist()) == train_idx
    # every tick of each maneuver lands in exactly one split
    assert len(ds.fit) + len(ds.val) == len(ds.train)
    # normalisation uses train only: it does not depend on the test samples
    n1 = D.Normalisation.fit(ds.train)
    assert np.allclose(n1.feature_mean, ds.train.features.mean(0))
    assert not np.allclose(n1.feature_mean, np.concatenate([ds.train.features, ds.test.features]).mean(0))


def test_trained_model_saw_only_train_maneuvers(trained):
    ds = trained["res"]["ds"]
    meta_split = trained["res"]["training"]
    assert not set(ds.fit.maneuver.tolist()) & set(ds.test.indices)
    assert meta_split["steps_per_epoch"] == len(ds.fit) // 4
