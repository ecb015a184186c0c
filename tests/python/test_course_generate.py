"""`drivecoach course generate`, black-box: each kind writes a course that
`course check` accepts and that validates against the published course
schema (checked by the Python `jsonschema` package); the same seed gives the
same file, on stdout or in `--out`; the documented ranges hold."""

import json

import jsonschema
import pytest

from conftest import run

KINDS = ["slalom", "double-lane-change", "obstacle", "mixed"]


@pytest.fixture(scope="module")
def validator():
    schema = json.loads(run("course", "schema").stdout)
    return jsonschema.Draft202012Validator(schema)


@pytest.mark.parametrize("kind", KINDS)
def test_each_kind_is_a_valid_course(validator, tmp_path, kind):
    for seed in range(5):
        path = tmp_path / f"{kind}-{seed}.json"
        run("course", "generate", "--seed", str(seed), "--kind", kind, "--out", str(path))
        course = json.loads(path.read_text())
        assert list(validator.iter_errors(course)) == []
        assert course["name"] == f"generated-{kind}-{seed}"
        assert run("course", "check", str(path)).stdout.startswith(f"ok: generated-{kind}-{seed}, ")
        for s in course["cone_sets"]:
            assert 2.6 <= s["y_max_m"] - s["y_min_m"] <= 3.6
        gaps = [b["x_start_m"] - a["x_end_m"] for a, b in zip(course["cone_sets"], course["cone_sets"][1:])]
        assert all(40.0 <= g <= 70.0 for g in gaps), gaps
        assert course["finish_x_m"] > course["cone_sets"][-1]["x_end_m"] + 19.9


def test_a_seed_gives_the_same_course_on_stdout_and_in_a_file(tmp_path):
    path = tmp_path / "c.json"
    run("course", "generate", "--seed", "11", "--out", str(path))
    assert json.loads(run("course", "generate", "--seed", "11").stdout) == json.loads(path.read_text())
    assert run("course", "generate", "--seed", "12").stdout != path.read_text()
    bad = run("course", "generate", "--seed", "1", "--kind", "spiral", check=False)
    assert bad.returncode == 2 and "spiral" in bad.stderr
