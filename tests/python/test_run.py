"""Automated trials through the CLI: the CNN + PD autopilot on the paper's
17 random speed profiles, and the simulated novice with and without
guidance. Recordings of a run open with the Python mcap reader."""

import json

from mcap.reader import make_reader

from conftest import run


def report(*args):
    return json.loads(run("run", "--json", *args).stdout)


def test_seventeen_autopilot_trials_are_cone_free():
    r = report("--mode", "autopilot", "--trials", "17", "--seed", "1")
    assert len(r["trials"]) == 17
    assert r["completed"] == 17 and r["cone_free"] == 17, r
    for t in r["trials"]:
        assert 15.0 - 0.5 <= t["speed_min_kmh"] and t["speed_max_kmh"] <= 60.0 + 0.5


def test_guidance_cuts_the_simulated_novices_cone_hits():
    off = report("--mode", "trainee", "--driver", "novice", "--guidance", "off", "--trials", "20")
    fixed = report("--mode", "trainee", "--driver", "novice", "--guidance", "fixed", "--trials", "20")
    assert off["total_cones_hit"] >= 20, "the novice alone does hit cones"
    assert fixed["total_cones_hit"] <= 0.2 * off["total_cones_hit"]
    assert fixed["mean_rms_error_vs_expert_deg"] < off["mean_rms_error_vs_expert_deg"]


def test_trial_recordings_open_with_the_mcap_reader(tmp_path):
    run("run", "--mode", "autopilot", "--trials", "2", "--out", str(tmp_path))
    for name in ("trial0000.mcap", "trial0001.mcap"):
        with open(tmp_path / name, "rb") as f:
            topics = {}
            for _, channel, message in make_reader(f).iter_messages():
                topics.setdefault(channel.topic, []).append(json.loads(message.data))
        meta = topics["/drivecoach/meta"][0]
        assert meta["mode"] == "autopilot" and meta["parameters"]["expert"] == "cnn"
        assert meta["parameters"]["guidance"]["envelope"]["torque_max_nm"] == 3.0
        ticks = topics["/drivecoach/tick"]
        assert all(abs(t["wheel"]["guidance_torque_nm"]) <= 3.0 for t in ticks)
        assert all(t["input"]["hand_angle_rad"] is None for t in ticks), "autopilot is hands off"
        assert topics["/drivecoach/summary"][0]["completed"]


def test_bad_arguments_are_named():
    r = run("run", "--speed", "constant:fast", check=False)
    assert r.returncode == 1 and "constant:fast" in r.stderr
    r = run("run", "--expert", "d9", check=False)
    assert r.returncode == 1 and "d9" in r.stderr
