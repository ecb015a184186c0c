"""A dataset over several courses, read back with the Python `mcap` reader:
each maneuver's course is in the manifest and in its recording, and a
held-out course carries every test maneuver and no train maneuver (the test
split is of courses never seen in training)."""

import json

from mcap.reader import make_reader

from conftest import ROOT, manifest, run


def meta_course(path):
    with open(path, "rb") as f:
        for _, _, m in make_reader(f).iter_messages(topics=["/drivecoach/meta"]):
            return json.loads(m.data)["course"]["name"]


def test_a_dataset_over_courses_holds_whole_courses_out(tmp_path):
    files = []
    for kind, seed in (("slalom", 3), ("obstacle", 4), ("mixed", 5)):
        path = tmp_path / f"{kind}.json"
        run("course", "generate", "--seed", str(seed), "--kind", kind, "--out", str(path))
        files += ["--course", str(path)]
    files += ["--course", str(ROOT / "courses" / "slalom.json")]
    out = tmp_path / "ds"
    r = run("dataset", "--out", str(out), "--maneuvers", "24", "--seed", "2", "--held-out-courses", "1", *files)
    assert "4 courses, 1 held out" in r.stdout
    m = manifest(out)
    names = {c["name"] for c in m["courses"]}
    assert names == {"generated-slalom-3", "generated-obstacle-4", "generated-mixed-5", "slalom"}
    [held] = [c["name"] for c in m["courses"] if c["split"] == "test"]
    assert sum(x["split"] == "test" for x in m["maneuvers"]) == 3  # round(24 * 73 / 573)
    for x in m["maneuvers"]:
        assert (x["course"] == held) == (x["split"] == "test"), x
        assert meta_course(out / x["file"]) == x["course"]
    counts = {c["name"]: c["maneuvers"] for c in m["courses"]}
    assert counts[held] == 3 and sum(counts.values()) == 24
    assert all(7 <= n <= 7 for k, n in counts.items() if k != held)  # 21 train over 3 courses

    # Bad requests name what is wrong.
    r = run("dataset", "--out", str(tmp_path / "x"), "--maneuvers", "4", "--held-out-courses", "1", check=False)
    assert r.returncode == 1 and "fewer held-out courses than courses" in r.stderr
    same = ["--course", str(ROOT / "courses" / "slalom.json")] * 2
    r = run("dataset", "--out", str(tmp_path / "y"), "--maneuvers", "4", *same, check=False)
    assert r.returncode == 1 and 'two courses are named "slalom"' in r.stderr
