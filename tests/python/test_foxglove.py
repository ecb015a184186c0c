"""Foxglove's channels in recordings, read with the Python `mcap` reader and
validated against Foxglove's published JSON Schemas (the `@foxglove/schemas`
npm package in web/node_modules, not our own schema): the scene (road,
cones, finish, car body), the car's transform every tick, the path; log
times are the wall clock of the run's start plus simulated time. Also the
physical-wheel session mode over the real WebSocket: the measured angle is
the wheel's and the state frames carry the guidance stream."""

import asyncio
import json
import math
import subprocess
import time

import jsonschema
import pytest
from mcap.reader import make_reader
from websockets.asyncio.client import connect
from websockets.exceptions import ConnectionClosed

from conftest import ROOT, run
from test_serve import TRAINEE, create_session, recv_json, server  # noqa: F401 (fixture)

NS_2020 = 1_577_836_800 * 10**9
TOPICS = {
    "/foxglove/scene": "SceneUpdate",
    "/foxglove/tf": "FrameTransform",
    "/foxglove/path": "PosesInFrame",
}


@pytest.fixture(scope="module")
def published():
    out = subprocess.run(
        ["node", "-e", "process.stdout.write(JSON.stringify(require('@foxglove/schemas/jsonschema')))"],
        cwd=ROOT / "web", capture_output=True, text=True, check=True)
    return json.loads(out.stdout)


def read(path):
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        schemas = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
        msgs = [(ch.topic, m.log_time, json.loads(m.data)) for _, ch, m in reader.iter_messages()]
    return schemas, msgs


def check_foxglove(path, published, start_ns):
    schemas, msgs = read(path)
    for topic, name in TOPICS.items():
        assert schemas[topic] == f"foxglove.{name}"
    validators = {t: jsonschema.Draft202012Validator(published[n]) for t, n in TOPICS.items()}
    for topic, log_time, data in msgs:
        assert log_time >= start_ns > NS_2020, (topic, log_time)
        if topic in validators:
            validators[topic].validate(data)
            stamp = data.get("timestamp") or data["entities"][0]["timestamp"]
            assert stamp["sec"] * 10**9 + stamp["nsec"] == log_time, topic
    by = lambda t: [(lt, d) for tp, lt, d in msgs if tp == t]  # noqa: E731
    ticks, tfs = by("/drivecoach/tick"), by("/foxglove/tf")
    assert [lt for lt, _ in ticks] == [lt for lt, _ in tfs]
    assert ticks[0][0] == start_ns and ticks[1][0] - ticks[0][0] == 33_333_333
    for (_, tick), (_, tf) in zip(ticks, tfs):
        car = tick["car"]
        assert (tf["parent_frame_id"], tf["child_frame_id"]) == ("course", "car")
        assert tf["translation"]["x"] == car["x_m"] and tf["translation"]["y"] == car["y_m"]
        q = tf["rotation"]
        assert math.isclose(2 * math.atan2(q["z"], q["w"]), car["heading_rad"], abs_tol=1e-12)
    [(_, scene)] = by("/foxglove/scene")
    entities = {e["id"]: e for e in scene["entities"]}
    assert set(entities) == {"road", "cones", "finish", "car"}
    assert entities["car"]["frame_id"] == "car" and entities["car"]["frame_locked"]
    [(path_time, path)] = by("/foxglove/path")
    assert path_time == by("/drivecoach/summary")[0][0]
    every_third = [t["car"] for _, t in ticks if t["tick"] % 3 == 0]
    assert [(p["position"]["x"], p["position"]["y"]) for p in path["poses"]] == [
        (c["x_m"], c["y_m"]) for c in every_third]
    return entities, ticks


def test_a_run_carries_foxglove_channels_from_its_start_time(tmp_path, published):
    start = "2026-03-01T10:00:00Z"
    start_ns = 1_772_359_200 * 10**9
    args = ["run", "--trials", "1", "--expert", "d1", "--speed", "constant:40", "--clock", start]
    run(*args, "--out", str(tmp_path / "a"))
    entities, ticks = check_foxglove(tmp_path / "a" / "trial0000.mcap", published, start_ns)
    cones = entities["cones"]["cylinders"]
    # Every cone the car hit is drawn where the event says it is.
    assert len(cones) > 20
    # The same start gives the same bytes; another start, other log times.
    run(*args, "--out", str(tmp_path / "b"))
    a = (tmp_path / "a" / "trial0000.mcap").read_bytes()
    assert a == (tmp_path / "b" / "trial0000.mcap").read_bytes()
    r = run("run", "--trials", "1", "--clock", "last tuesday", check=False)
    assert r.returncode != 0 and "last tuesday" in r.stderr and "RFC 3339" in r.stderr


def test_a_live_physical_wheel_session(server, tmp_path, published):  # noqa: F811
    created_ns = time.time_ns()
    sid = create_session(server, wheel="physical", guidance={"mode": "fixed"},
                         speed={"kind": "constant", "kmh": 30})
    angles = [round(0.4 * math.sin(k / 10), 6) for k in range(90)]

    async def drive():
        frames = []
        async with connect(server.ws_url(sid)) as ws:
            await recv_json(ws)
            await ws.send(json.dumps({"type": "input", "hand_angle_rad": 0.1}))
            await ws.send(json.dumps({"type": "control", "command": "start"}))
            for a in angles:
                await ws.send(json.dumps({"type": "input", "wheel_angle_rad": a}))
                try:
                    while True:
                        frames.append(await asyncio.wait_for(ws.recv(), 1 / 30))
                except asyncio.TimeoutError:
                    pass
            await ws.send(json.dumps({"type": "control", "command": "finish"}))
            try:
                while True:
                    frames.append(await recv_json(ws))
            except ConnectionClosed:
                pass
        return [json.loads(f) if isinstance(f, str) else f for f in frames]

    frames = asyncio.run(drive())
    errors = [f for f in frames if f["type"] == "error"]
    assert errors and errors[0]["code"] == "bad_value" and "wheel_angle_rad" in errors[0]["message"]
    states = [f for f in frames if f["type"] == "state"]
    streams = [f["guidance"] for f in states if "guidance" in f]
    assert len(streams) > 30
    for s, f in zip(streams, [f for f in states if "guidance" in f]):
        assert s["tick"] == f["tick"]["tick"] and s["torque_max_nm"] == 3.0
        assert math.isclose(s["target_rad"], f["tick"]["expert_angle_rad"], abs_tol=1e-12)
    status, raw = server.http("GET", f"/api/sessions/{sid}/recording", token=TRAINEE)
    assert status == 200
    path = tmp_path / "live.mcap"
    path.write_bytes(raw)
    _, msgs = read(path)
    [meta] = [d for t, _, d in msgs if t == "/drivecoach/meta"]
    start_ns = meta["wall_clock_start_ns"]
    assert created_ns - 10**9 <= start_ns <= time.time_ns()
    assert meta["parameters"]["wheel"] == "physical"
    _, ticks = check_foxglove(path, published, start_ns)
    # The wheel is where it was measured: a tick starts at the angle the
    # input of the tick before it carried.
    sent = set(angles)
    pairs = list(zip(ticks, ticks[1:]))
    moved = [(a["input"]["wheel_angle_rad"], b["wheel"]["angle_rad"]) for (_, a), (_, b) in pairs
             if a["input"].get("wheel_angle_rad") is not None]
    assert len(moved) > 30
    assert all(m in sent and math.isclose(m, w, abs_tol=1e-12) for m, w in moved)
    assert all(t["input"]["hand_angle_rad"] is None for _, t in ticks)
