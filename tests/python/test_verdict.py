"""The verdict of a run, black-box: live sessions on a constructed course,
driven over the WebSocket by a scripted hand (a line to follow, or a fixed
angle), judged by the server. Each fail reason the rules name is produced
by a run built to produce it, and a clean run passes. The verdict is the
same in the end-of-session frame, the session's index row, and the
recording's summary (read with the Python `mcap` reader).

The course: a straight road y ∈ [−3, 3] m, start at x = −5 m (room for
the synthetic experts to pass the set at 60 km/h: the API refuses a course
they cannot drive), finish at
x = 60 m; one cone set at x ∈ [30, 34] m whose lateral place each test
chooses. The car is 1.8 m wide."""

import asyncio
import json
import math
import time

from mcap.reader import make_reader
from websockets.asyncio.client import connect
from websockets.exceptions import ConnectionClosed

from conftest import run
from test_serve import TICK_HZ, TRAINEE, recv_json, server  # noqa: F401  (fixture)


def course(y_min, y_max, passing):
    return {
        "name": "verdict-test",
        "road": {"x_start_m": -10.0, "x_end_m": 120.0, "y_min_m": -3.0, "y_max_m": 3.0},
        "start": {"x_m": -5.0, "y_m": 0.0, "heading_rad": 0.0},
        "finish_x_m": 60.0,
        "cone_sets": [{"name": "box", "x_start_m": 30.0, "x_end_m": 34.0,
                       "y_min_m": y_min, "y_max_m": y_max, "pass": passing}],
    }


# The set well to the left of the straight line (a car at y = 0 reaches
# y = 0.9; the set's cones start at 1.6 − 0.15).
ASIDE = course(1.6, 2.4, "right")
# The set across the straight line.
ACROSS = course(-0.5, 0.5, "left")


def follow(target_y):
    """A hand that steers the car onto y = target_y(x): proportional to the
    lateral error, damped by the heading (a driver looking ahead)."""
    def hand(car):
        e = target_y(car["x_m"]) - car["y_m"]
        return max(-3.0, min(3.0, 0.8 * e - 6.0 * car["heading_rad"]))
    return hand


async def drive(server, body, hand, seconds):
    """Create a session, start it, send the hand's angle at 30 Hz from the
    latest state frame until the session ends (or `finish` after
    `seconds`); return the summary frame."""
    status, created = server.json("POST", "/api/sessions", body, token=TRAINEE)
    assert status == 201, created
    sid = created["id"]
    car = {"x_m": 0.0, "y_m": 0.0, "heading_rad": 0.0}
    async with connect(server.ws_url(sid)) as ws:
        await recv_json(ws)
        await ws.send(json.dumps({"type": "control", "command": "start"}))
        t0 = time.monotonic()
        k = 0
        finish_sent = False
        while True:
            if time.monotonic() - t0 > seconds and not finish_sent:
                await ws.send(json.dumps({"type": "control", "command": "finish"}))
                finish_sent = True
            angle = hand(car)
            try:
                await ws.send(json.dumps({"type": "input", "hand_angle_rad": angle}))
            except ConnectionClosed:
                # The session ended (and closed) between two reads: its
                # summary is among the frames still queued.
                while True:
                    msg = json.loads(await ws.recv())
                    if msg["type"] == "summary":
                        return sid, msg["summary"]
            k += 1
            end = t0 + k / TICK_HZ
            while (left := end - time.monotonic()) > 0:
                try:
                    msg = json.loads(await asyncio.wait_for(ws.recv(), left))
                except asyncio.TimeoutError:
                    break
                if msg["type"] == "state":
                    car = msg["tick"]["car"]
                elif msg["type"] == "summary":
                    return sid, msg["summary"]
            assert time.monotonic() - t0 < seconds + 20, "the session never ended"


def judged(server, body, hand, seconds=15.0):
    sid, summary = asyncio.run(drive(server, body, hand, seconds))
    # The index row and the recording hold the same verdict.
    status, row = server.json("GET", f"/api/sessions/{sid}", token=TRAINEE)
    assert status == 200
    assert row["summary"]["verdict"] == summary["verdict"]
    path = server.data_dir / f"{sid}.mcap"
    with open(path, "rb") as f:
        recorded = [json.loads(m.data) for _, ch, m in make_reader(f).iter_messages()
                    if ch.topic == "/drivecoach/summary"]
    assert recorded and recorded[-1]["verdict"] == summary["verdict"]
    assert recorded[-1]["score"] == summary["score"]
    return summary


def kinds(summary):
    return [r["kind"] for r in summary["verdict"]["reasons"]]


def body(c):
    return {"mode": "trainee", "expert": "d1", "course": c, "guidance": {"mode": "off"},
            "speed": {"kind": "constant", "kmh": 50}}


def test_a_clean_run_passes(server):
    s = judged(server, body(ASIDE), follow(lambda x: 0.0))
    v = s["verdict"]
    assert v["passed"] and v["completed"] and v["reasons"] == [], v
    assert s["completed"] is True
    assert 60 <= s["score"] <= 100
    assert s["assistance"]["hands_off_s"] == 0 and not s["assistance"]["assisted"]


def test_entering_a_set_area_fails(server):
    s = judged(server, body(ACROSS), follow(lambda x: 0.0))
    v = s["verdict"]
    assert not v["passed"] and v["completed"]
    assert "set_entered" in kinds(s) and "cone_touched" in kinds(s)
    entered = next(r for r in v["reasons"] if r["kind"] == "set_entered")
    # The car's front reaches x = 30 − 0.15 with its centre of gravity
    # about 2.2 m behind (front axle 1.2 m + overhang ≈ 1 m).
    assert entered["set"] == 0 and 26.0 < entered["x_m"] < 30.5, entered
    assert "box" in entered["text"]
    assert s["score"] <= 50


def test_off_road_and_a_finish_crossed_off_the_road_fail(server):
    # Onto y = 4.5 (outside the road's left edge at 3) from x = 15 on.
    s = judged(server, body(ASIDE), follow(lambda x: 0.0 if x < 15 else 4.5))
    v = s["verdict"]
    assert not v["passed"] and not v["completed"], v
    assert kinds(s)[0] == "off_road" and kinds(s)[-1] == "finished_off_road", kinds(s)
    off = v["reasons"][0]
    # The footprint (4.5 × 1.8 m, turned towards the edge) crosses y = 3
    # while the centre of gravity is still 1–2 m inside.
    assert 1.0 < off["y_m"] < 3.0 and off["duration_s"] > 0 and "left" in off["text"], off
    assert s["completed"] is False


def test_a_spin_fails(server):
    # Full left lock at 50 km/h: the car turns through 90° in well under 3 s.
    s = judged(server, body(ASIDE), lambda car: 6.0, seconds=3.0)
    v = s["verdict"]
    assert not v["passed"]
    spin = next(r for r in v["reasons"] if r["kind"] == "spin")
    assert spin["peak_heading_deg"] >= 90
    assert "not_finished" in kinds(s)


def test_a_hands_off_run_is_assisted_and_run_reports_verdicts(server):
    hands_off = {"mode": "trainee", "expert": "d1", "course": ASIDE,
                 "speed": {"kind": "constant", "kmh": 50}}
    s = judged(server, hands_off, lambda car: None)
    assert s["assistance"]["assisted"] and s["assistance"]["hands_off_s"] > 2.0
    # `drivecoach run` gives the same verdict structure for each trial.
    out = json.loads(run("run", "--mode", "demo", "--driver", "d1", "--trials", "2", "--json").stdout)
    for t in out["trials"]:
        assert set(t["verdict"]) >= {"passed", "completed", "reasons"}
        assert isinstance(t["score"], int) and "assistance" in t
    assert out["passed"] == sum(t["verdict"]["passed"] for t in out["trials"])
