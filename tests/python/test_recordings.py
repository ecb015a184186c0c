"""Dataset recordings read with the Python `mcap` reader (a reader we did not
write), checked against the manifest and against features recomputed here
from the recorded course and car pose (a second implementation of the
paper's feature definitions, written from the module docs)."""

import hashlib
import json

import pytest
from mcap.reader import make_reader

from conftest import ROOT, manifest, run


def messages(path):
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        schemas = {c.topic: summary.schemas[c.schema_id] for c in summary.channels.values()}
        out = {}
        for schema, channel, message in reader.iter_messages():
            out.setdefault(channel.topic, []).append((message.log_time, json.loads(message.data)))
        return schemas, out


def test_every_recording_opens_and_matches_the_manifest(small_dataset):
    m = manifest(small_dataset)
    assert m["format"] == "drivecoach-dataset/1"
    assert len(m["maneuvers"]) == 16
    assert sum(x["split"] == "test" for x in m["maneuvers"]) == 2  # round(16 * 73 / 573)
    for entry in m["maneuvers"]:
        schemas, topics = messages(small_dataset / entry["file"])
        assert set(topics) >= {"/drivecoach/meta", "/drivecoach/tick", "/drivecoach/summary"}
        for topic, schema in schemas.items():
            assert schema.encoding == "jsonschema"
            json.loads(schema.data)  # a JSON Schema document
        ticks = topics["/drivecoach/tick"]
        assert len(ticks) == entry["ticks"]
        # Log times are 30 Hz ticks from the substep counter.
        assert [t for t, _ in ticks[:3]] == [0, 33_333_333, 66_666_666]
        summary = topics["/drivecoach/summary"][0][1]
        assert summary["completed"] and summary["cones_hit"] == 0 and summary["sets_entered"] == 0
        speeds_kmh = [t["car"]["speed_mps"] * 3.6 for _, t in ticks]
        assert 15.0 - 1e-9 <= min(speeds_kmh) and max(speeds_kmh) <= 60.0 + 1e-9
        assert max(speeds_kmh) - min(speeds_kmh) > 3.0, "speed changes within the run"


def reference(course, head_x):
    """The start/end switching rule, from the features module docs."""
    sets = course["cone_sets"]
    for s in sets:
        edge = s["y_max_m"] if s["pass"] == "left" else s["y_min_m"]
        if head_x < s["x_start_m"]:
            return (1.0 if s["pass"] == "left" else 2.0), s["x_start_m"], edge
        if head_x < s["x_end_m"]:
            return 3.0, s["x_end_m"], edge
    last = sets[-1]
    return 3.0, course["finish_x_m"], last["y_max_m"] if last["pass"] == "left" else last["y_min_m"]


def test_features_recomputed_independently(small_dataset):
    import math

    entry = manifest(small_dataset)["maneuvers"][0]
    _, topics = messages(small_dataset / entry["file"])
    meta = topics["/drivecoach/meta"][0][1]
    course, vehicle = meta["course"], meta["plant"]["vehicle"]
    ahead = vehicle["cg_to_front_axle_m"] + vehicle["front_overhang_m"]
    previous = None
    for _, t in topics["/drivecoach/tick"]:
        car, f = t["car"], t["features"]
        hx = car["x_m"] + ahead * math.cos(car["heading_rad"])
        hy = car["y_m"] + ahead * math.sin(car["heading_rad"])
        flag, xr, yr = reference(course, hx)
        assert f[0] == flag
        assert f[1] == pytest.approx(yr - hy, abs=1e-9)
        assert f[2] == pytest.approx(1.0 / (1.0 + max(0.0, xr - hx)), abs=1e-12)
        assert f[3] == pytest.approx(car["speed_mps"], abs=1e-12)
        assert f[4] == pytest.approx(car["heading_rad"], abs=1e-12)
        if previous is not None:
            assert f[5] == pytest.approx((car["heading_rad"] - previous[0]) * 30.0, abs=1e-9)
            assert f[6] == pytest.approx((t["wheel"]["angle_rad"] - previous[1]) * 30.0, abs=1e-9)
        previous = (car["heading_rad"], t["wheel"]["angle_rad"])


def digest(directory):
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(directory.iterdir())}


def test_same_seed_gives_byte_identical_recordings(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    run("dataset", "--out", str(a), "--maneuvers", "6", "--seed", "9", "--threads", "1")
    run("dataset", "--out", str(b), "--maneuvers", "6", "--seed", "9", "--threads", "2")
    assert digest(a) == digest(b)
    c = tmp_path / "c"
    run("dataset", "--out", str(c), "--maneuvers", "6", "--seed", "10")
    assert digest(a)["m0000.mcap"] != digest(c)["m0000.mcap"]


def test_bad_course_file_is_refused_naming_the_field(tmp_path):
    bad = tmp_path / "bad.json"
    course = json.loads((ROOT / "courses" / "slalom.json").read_text())
    course["cone_sets"][1]["x_start_m"] = 70.0  # overlaps set 1
    bad.write_text(json.dumps(course))
    r = run("dataset", "--out", str(tmp_path / "x"), "--maneuvers", "1", "--course", str(bad), check=False)
    assert r.returncode == 1
    assert "cone_sets[1].x_start_m" in r.stderr
    r = run("course", "check", str(bad), check=False)
    assert r.returncode == 1 and "cone_sets[1].x_start_m" in r.stderr
    schema = json.loads(run("course", "schema").stdout)
    assert "cone_sets" in schema["properties"] and "cone_sets" in schema["required"]
