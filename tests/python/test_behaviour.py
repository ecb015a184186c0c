"""Behaviour kept across the session-spec / one-executor refactor: the same
commands give recordings with the same tick content as the binary before
it (fixtures/behaviour.json, made by `behaviour.py` with that binary). The
one intended change is that a tick's wheel torques are the ones it
produced (record version 2) rather than the previous tick's: the digests
compare the torques each tick produced, whichever version recorded them.

The CNN's answers changed in their last bits: every answer now goes
through tract's matrix-matrix kernels (batches of 2 to 32, so a trial is
the same whatever batch it was inferred in), where batch-1 inference used
its matrix-vector kernels. So for the CNN run the outcome (completion,
cones, sets, duration) must be identical and the other metrics agree to
1e-3 relative; runs with synthetic experts and the dataset are bit-identical.

The fixture was blessed again (`python tests/python/behaviour.py --bless`)
when the synthetic drivers began planning through the free corridor
(docs/experts.md): their paths and tracking changed on purpose, so the
synthetic-expert runs and the dataset are pinned from then on. Blessed
once more when the plans began keeping to a comfortable lateral
acceleration where the course allows (docs/experts.md, The QP): the
slalom's expert runs moved in their last digits (peak wheel angle 24.08°
→ 24.05°, the same cones, sets and durations); the CNN run did not.
Blessed again when the drivers' tracking changed (plain pure pursuit,
a steering cap of 1.2 μg, anticipation of the car's speed-dependent
response and of 0.6 of the driver's own delays; docs/experts.md): on the slalom the experts' peak wheel angle
fell from 24–27° to 21–23° and their RMS steering rate from 12–15 to
9–11 °/s, with the same cones and durations; the CNN run is unchanged."""

import json
import math
from pathlib import Path

import pytest

import behaviour
from conftest import ROOT, binary

FIXTURE = Path(__file__).parent / "fixtures" / "behaviour.json"
EXACT_OUTCOME = ("trial", "seed", "completed", "cones_hit", "sets_entered", "duration_s")


@pytest.fixture(scope="module")
def now(tmp_path_factory):
    out = tmp_path_factory.mktemp("behaviour")
    behaviour.make(out, binary(), ROOT)
    return behaviour.fixture(out)


@pytest.fixture(scope="module")
def before():
    return json.loads(FIXTURE.read_text())


# Added to each trial's metrics since the fixture was made.
NEW_METRICS = ("verdict", "assistance", "score", "mean_speed_kmh")


def as_before(trials, before):
    """The trials' metrics restricted to the keys the fixture has, after
    checking the ones added since are there."""
    for t in trials:
        assert all(k in t for k in NEW_METRICS), sorted(t)
    return [{k: t[k] for k in b} for t, b in zip(trials, before)]


@pytest.mark.parametrize("name", ["d1", "trainee", "demo"])
def test_synthetic_expert_runs_are_bit_identical(now, before, name):
    old = before["runs"][name]["metrics"]
    assert as_before(now["runs"][name]["metrics"], old) == old
    assert now["runs"][name]["recordings"] == before["runs"][name]["recordings"]


def test_the_dataset_is_bit_identical(now, before):
    assert len(now["dataset"]) == 20
    assert now["dataset"] == before["dataset"]


def test_cnn_run_keeps_its_outcome_and_metrics(now, before):
    old = before["runs"]["cnn"]["metrics"]
    new = as_before(now["runs"]["cnn"]["metrics"], old)
    assert len(new) == len(old) == 17
    for a, b in zip(old, new):
        for k in EXACT_OUTCOME:
            assert a[k] == b[k], (a["trial"], k)
        for k, v in a.items():
            if isinstance(v, float):
                assert math.isclose(v, b[k], rel_tol=1e-3, abs_tol=1e-3), (a["trial"], k, v, b[k])
    ticks = [r["ticks"] for r in now["runs"]["cnn"]["recordings"]]
    assert ticks == [r["ticks"] for r in before["runs"]["cnn"]["recordings"]]


def test_ticks_carry_their_own_torque_and_version(tmp_path):
    """Version 2: the first tick of an autopilot run already holds the
    guidance torque its own substeps produced (non-zero: the wheel is
    pulled from the first tick), where version 1 recorded 0 there."""
    behaviour.subprocess.run([binary(), "run", "--trials", "1", "--expert", "d1", "--out", str(tmp_path)],
                             check=True, capture_output=True, cwd=ROOT)
    ticks = behaviour.ticks(next(tmp_path.glob("trial*.mcap")))
    assert all(t["version"] == 2 for t in ticks)
    assert ticks[0]["wheel"]["guidance_torque_nm"] != 0.0
