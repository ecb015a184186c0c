"""Automated trials through the CLI: the CNN + PD autopilot on the paper's
17 random speed profiles, and the simulated novice with and without
guidance. Recordings of a run open with the Python mcap reader."""

import json

import pytest

from mcap.reader import make_reader

from conftest import run


def report(*args):
    return json.loads(run("run", "--json", *args).stdout)


def test_seventeen_autopilot_trials_with_a_synthetic_expert_are_cone_free():
    """The autopilot machinery (hands off, PD guidance only, random speed
    profiles) with a synthetic expert giving the target angle."""
    r = report("--mode", "autopilot", "--trials", "17", "--seed", "1", "--expert", "d1")
    assert len(r["trials"]) == 17
    assert r["completed"] == 17 and r["cone_free"] == 17, r
    for t in r["trials"]:
        assert 15.0 - 0.5 <= t["speed_min_kmh"] and t["speed_max_kmh"] <= 60.0 + 0.5


def test_seventeen_autopilot_trials_with_the_cnn_are_cone_free():
    """The paper's result: the shipped CNN + PD, hands off, 17 random speed
    profiles, every trial through the finish without touching a cone."""
    r = report("--mode", "autopilot", "--trials", "17", "--seed", "1")
    assert r["completed"] == 17 and r["cone_free"] == 17, r


@pytest.mark.parametrize("expert", ["cnn", "d1"])
def test_guidance_cuts_the_simulated_novices_cone_hits(expert):
    """Guidance towards the expert's angle (the shipped CNN, or a synthetic
    expert) cuts the simulated novice's cone hits by at least 80 %."""
    common = ("--mode", "trainee", "--driver", "novice", "--expert", expert, "--trials", "20")
    off = report(*common, "--guidance", "off")
    fixed = report(*common, "--guidance", "fixed")
    assert off["total_cones_hit"] >= 20, "the novice alone does hit cones"
    assert fixed["total_cones_hit"] <= 0.2 * off["total_cones_hit"]
    assert fixed["mean_rms_error_vs_expert_deg"] < off["mean_rms_error_vs_expert_deg"]


def test_trial_recordings_open_with_the_mcap_reader(tmp_path):
    """One CNN trial and one synthetic-expert trial; whatever the expert
    does, the torque stays inside the safety envelope."""
    run("run", "--mode", "autopilot", "--trials", "1", "--out", str(tmp_path / "cnn"))
    run("run", "--mode", "autopilot", "--trials", "1", "--expert", "d2", "--out", str(tmp_path / "d2"))
    for name, expert in (("cnn/trial0000.mcap", "cnn"), ("d2/trial0000.mcap", "synthetic:d2")):
        with open(tmp_path / name, "rb") as f:
            topics = {}
            for _, channel, message in make_reader(f).iter_messages():
                topics.setdefault(channel.topic, []).append(json.loads(message.data))
        meta = topics["/drivecoach/meta"][0]
        assert meta["mode"] == "autopilot" and meta["parameters"]["expert"] == expert
        assert meta["parameters"]["guidance"]["envelope"]["torque_max_nm"] == 3.0
        ticks = topics["/drivecoach/tick"]
        assert all(abs(t["wheel"]["guidance_torque_nm"]) <= 3.0 for t in ticks)
        assert all(t["input"]["hand_angle_rad"] is None for t in ticks), "autopilot is hands off"
        summary = topics["/drivecoach/summary"][0]
        assert summary["ticks"] == len(ticks)
        if expert != "cnn":
            assert summary["completed"] and summary["cones_hit"] == 0


def test_bad_arguments_are_named():
    r = run("run", "--speed", "constant:fast", check=False)
    assert r.returncode == 1 and "constant:fast" in r.stderr
    # An unknown expert is a bad command line (exit 2), with the choices.
    r = run("run", "--expert", "d9", check=False)
    assert r.returncode == 2 and "d9" in r.stderr and "cnn, d1, d2, d3, d4" in r.stderr
    r = run("run", "--mode", "autopilot", "--guidance", "off", check=False)
    assert r.returncode == 1 and "autopilot steers by guidance alone" in r.stderr
