"""DAgger rollouts through the CLI: the shipped CNN drives, a synthetic
expert labels. Checked from the outside: the manifest grows by train-only
rollouts, their recordings open with the Python mcap reader, and their labels
are the passenger expert's — not the angle the autopilot tracked."""

import json
import shutil

from mcap.reader import make_reader

from conftest import manifest, run


def ticks(path):
    with open(path, "rb") as f:
        return [json.loads(m.data) for _, _, m in make_reader(f).iter_messages(topics=["/drivecoach/tick"])]


def test_rollouts_join_the_train_split_with_expert_labels(tmp_path, small_dataset):
    data = tmp_path / "ds"
    shutil.copytree(small_dataset, data)
    before = manifest(data)
    run("dagger", "--data", str(data), "--model", "models/expert.onnx", "--rollouts", "3", "--threads", "1")
    after = manifest(data)
    added = after["maneuvers"][len(before["maneuvers"]):]
    assert after["maneuvers"][: len(before["maneuvers"])] == before["maneuvers"], "demonstrations untouched"
    assert len(added) == 3
    assert {m["source"] for m in added} == {"dagger"} and {m["split"] for m in added} == {"train"}
    assert {m["source"] for m in before["maneuvers"]} == {"demo"}
    assert [m["index"] for m in added] == [16, 17, 18]
    assert after["label"] == "expert_angle_rad"
    for entry in added:
        ts = ticks(data / entry["file"])
        assert len(ts) == entry["ticks"] > 30
        labels = [t["expert_angle_rad"] for t in ts]
        assert all(isinstance(v, float) for v in labels)
        # Hands off: only guidance turns the wheel, and the wheel does not
        # follow the passenger's labels exactly (the CNN is what it tracks).
        assert all(t["input"]["hand_angle_rad"] is None for t in ts)
        gap = max(abs(t["wheel"]["angle_rad"] - t["expert_angle_rad"]) for t in ts)
        assert gap > 0.01


def test_rollouts_are_deterministic(tmp_path, small_dataset):
    a, b = tmp_path / "a", tmp_path / "b"
    for d, threads in ((a, "1"), (b, "2")):
        shutil.copytree(small_dataset, d)
        run("dagger", "--data", str(d), "--model", "models/expert.onnx", "--rollouts", "2", "--threads", threads)
    for entry in manifest(a)["maneuvers"][-2:]:
        assert (a / entry["file"]).read_bytes() == (b / entry["file"]).read_bytes()


def test_missing_model_is_named(tmp_path, small_dataset):
    r = run("dagger", "--data", str(small_dataset), "--model", str(tmp_path / "nope.onnx"), check=False)
    assert r.returncode == 1 and "nope.onnx" in r.stderr
