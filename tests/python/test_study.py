"""`drivecoach study` through the binary: simulated learners in three groups
go through a small program written to a file; the JSON document follows the
program, its intervals are ordered, and it depends on the seed alone (not on
the run or the thread count). Bad input is refused with what was wrong."""

import json

import pytest

from conftest import run

LEARNERS = 4
SPEED = {"kind": "constant", "kmh": 40}
PROGRAM = {
    "name": "tiny",
    "steps": [
        {"kind": "baseline", "runs": 1, "courses": ["slalom"], "speed": SPEED},
        {"kind": "training", "runs": 2, "courses": ["slalom"], "speed": SPEED, "guidance": {"mode": "fixed"}},
        {"kind": "post_test", "runs": 1, "courses": ["slalom"], "speed": SPEED},
        {"kind": "retention", "runs": 1, "courses": ["slalom"], "speed": SPEED, "gap_hours": 24},
    ],
}
RUNS = sum(s["runs"] for s in PROGRAM["steps"])
MEASURES = ("pass_rate", "cone_hits", "rms_error_vs_expert_deg", "mean_authority", "skill", "reliance")


@pytest.fixture(scope="module")
def program(tmp_path_factory):
    path = tmp_path_factory.mktemp("study") / "program.json"
    path.write_text(json.dumps(PROGRAM))
    return path


def study(program, *args, check=True):
    return run("study", "--program", str(program), "--learners", str(LEARNERS), *args, check=check)


@pytest.fixture(scope="module")
def result(program):
    return study(program, "--seed", "3", "--json").stdout


def test_the_document_follows_the_program(result):
    r = json.loads(result)
    assert r["program"] == "tiny" and r["learners"] == LEARNERS and r["seed"] == 3
    assert [g["guidance"] for g in r["groups"]] == ["off", "fixed", "fading"]
    assert r["runs"] == 3 * LEARNERS * RUNS
    for g in r["groups"]:
        assert len(g["curve"]) == RUNS
        assert [s["kind"] for s in g["steps"]] == [s["kind"] for s in PROGRAM["steps"]]
        for number, (s, p) in enumerate(zip(g["steps"], PROGRAM["steps"])):
            assert s["step"] == number
            assert s["runs_per_learner"] == p["runs"] and s["runs"] == LEARNERS * p["runs"]
            for m in MEASURES:
                e = s[m]
                assert e["n"] == LEARNERS
                assert e["lo"] <= e["mean"] <= e["hi"], (g["guidance"], s["kind"], m, e)
            for m in ("pass_rate", "mean_authority", "skill", "reliance"):
                assert 0.0 <= s[m]["lo"] and s[m]["hi"] <= 1.0
            assert s["cone_hits"]["lo"] >= 0.0
            if s["kind"] != "training":
                assert s["mean_authority"]["hi"] == 0.0, "tests are driven alone"
    by = {g["guidance"]: g for g in r["groups"]}
    assert by["off"]["training_authority"]["mean"] == 0.0
    assert by["fixed"]["training_authority"]["mean"] == 1.0
    assert 0.0 < by["fading"]["training_authority"]["mean"] <= 1.0
    # Only guidance builds reliance.
    assert all(c["reliance"] == 0.0 for c in by["off"]["curve"])
    assert by["fixed"]["steps"][2]["reliance"]["mean"] > 0.0
    # Every group has the same learners: the baseline, before any guidance, is the same.
    assert by["off"]["steps"][0] == by["fixed"]["steps"][0] == by["fading"]["steps"][0]


def test_the_seed_alone_decides(program, result):
    assert study(program, "--seed", "3", "--json").stdout == result
    assert study(program, "--seed", "3", "--json", "--threads", "1").stdout == result
    other = json.loads(study(program, "--seed", "4", "--json").stdout)
    assert other["groups"] != json.loads(result)["groups"]


def test_the_tables_name_each_group_and_test(program):
    out = study(program, "--seed", "3", "--expert", "d1").stdout
    for row in ("| off | baseline 1 |", "| fixed | post-test 3 |", "| fading | retention 4 |"):
        assert row in out, out
    assert f"{3 * LEARNERS * RUNS} runs in" in out


def test_bad_input_is_named(tmp_path, program):
    bad = json.loads(json.dumps(PROGRAM))
    bad["steps"][1]["runs"] = 0
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(bad))
    r = run("study", "--program", str(path), "--learners", "2", check=False)
    assert r.returncode != 0 and "step 2 (training)" in r.stderr and "runs must be" in r.stderr, r.stderr
    r = run("study", "--program", str(tmp_path / "missing.json"), check=False)
    assert r.returncode != 0 and "missing.json" in r.stderr, r.stderr
    path.write_text("{not json")
    r = run("study", "--program", str(path), check=False)
    assert r.returncode != 0 and "bad.json" in r.stderr, r.stderr
    for n in ("0", "1001"):
        r = run("study", "--program", str(program), "--learners", n, check=False)
        assert r.returncode != 0 and f"learners must be 1–1000, got {n}" in r.stderr, r.stderr
