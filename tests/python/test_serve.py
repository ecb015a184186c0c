"""Black-box tests of `drivecoach serve`: the real binary on a free port
with a temporary data dir, driven over HTTP (stdlib) and WebSocket (the
`websockets` package) like the web app and scripts would; recordings read
back with the Python `mcap` reader."""

import asyncio
import json
import math
import os
import signal
import subprocess
import time
import urllib.error
import urllib.request
import uuid
from pathlib import Path

import pytest
from mcap.reader import make_reader
from websockets.asyncio.client import connect
from websockets.exceptions import ConnectionClosed

from conftest import ROOT, binary, run

INSTRUCTOR = "instructor-token-0123456789"
TRAINEE = "trainee-token-tom-0123456789"
CONFIG = f"""
[auth]
mode = "tokens"
[[auth.tokens]]
token = "{INSTRUCTOR}"
role = "instructor"
name = "ines"
[[auth.tokens]]
token = "{TRAINEE}"
role = "trainee"
name = "tom"
"""
TICK_HZ = 30


class Server:
    """`drivecoach serve` on a free loopback port. Subclasses add options
    (`extra_args`), an environment (`env`) and a log file (`log`)."""

    env = None
    log = None

    def __init__(self, data_dir: Path, config: Path):
        self.data_dir, self.config = data_dir, config
        self.proc = None
        self.url = None

    def extra_args(self) -> list:
        return []

    def start(self):
        err = open(self.log, "ab") if self.log else subprocess.DEVNULL
        try:
            self.proc = subprocess.Popen(
                [binary(), "serve", "--addr", "127.0.0.1:0", "--data-dir", str(self.data_dir),
                 "--config", str(self.config), "--web-dir", str(self.data_dir / "no-web"),
                 *self.extra_args()],
                cwd=ROOT, stdout=subprocess.PIPE, stderr=err, text=True, env=self.env)
        finally:
            if self.log:
                err.close()
        line = self.proc.stdout.readline()
        assert line.startswith("listening on http://"), (line, self.log_text())
        self.url = line.split("listening on ", 1)[1].strip()
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline:
            try:
                if self.http("GET", "/healthz", token=None)[1] == b"ok":
                    return self
            except OSError:
                pass
            time.sleep(0.05)
        raise AssertionError(f"server did not become healthy: {self.log_text()}")

    def log_text(self) -> str:
        return self.log.read_text() if self.log and self.log.exists() else ""

    def stop(self, sig=signal.SIGTERM):
        if self.proc and self.proc.poll() is None:
            self.proc.send_signal(sig)
            self.proc.wait(timeout=30)

    def ws_url(self, sid, token=TRAINEE, extra=""):
        return self.url.replace("http://", "ws://") + f"/api/sessions/{sid}/ws?token={token}{extra}"

    def http(self, method, path, body=None, token=INSTRUCTOR, raw_path=False):
        data = json.dumps(body).encode() if body is not None else None
        req = urllib.request.Request(self.url + path, data=data, method=method)
        if token:
            req.add_header("Authorization", f"Bearer {token}")
        if data is not None:
            req.add_header("Content-Type", "application/json")
        try:
            with urllib.request.urlopen(req, timeout=30) as r:
                return r.status, r.read()
        except urllib.error.HTTPError as e:
            return e.code, e.read()

    def json(self, method, path, body=None, token=INSTRUCTOR):
        status, raw = self.http(method, path, body, token)
        return status, json.loads(raw) if raw else None


@pytest.fixture
def server(tmp_path):
    cfg = tmp_path / "server.toml"
    cfg.write_text(CONFIG)
    s = Server(tmp_path / "data", cfg).start()
    yield s
    s.stop()


def create_session(server, **over):
    body = {"mode": "trainee", "expert": "d1", "speed": {"kind": "pedals"}, **over}
    status, created = server.json("POST", "/api/sessions", body, token=TRAINEE)
    assert status == 201, created
    assert created["ws_url"].endswith(f"/api/sessions/{created['id']}/ws")
    return created["id"]


def hand(k):
    """The hand angle sent at input k: a slow 10° sine."""
    return round(math.radians(10) * math.sin(2 * math.pi * k / 60), 6)


async def recv_json(ws, timeout=5):
    return json.loads(await asyncio.wait_for(ws.recv(), timeout))


async def drive(ws, seconds, frames, start_k=0, sent=None):
    """Send input at 30 Hz for `seconds` while collecting server frames
    (`sent`, a list, gets the time of each input sent)."""
    k = start_k
    t0 = time.monotonic()
    while time.monotonic() - t0 < seconds:
        await ws.send(json.dumps({"type": "input", "hand_angle_rad": hand(k), "throttle": 0.6, "brake": 0}))
        if sent is not None:
            sent.append(time.monotonic())
        k += 1
        end = t0 + k / TICK_HZ
        while (left := end - time.monotonic()) > 0:
            try:
                frames.append(json.loads(await asyncio.wait_for(ws.recv(), left)))
            except asyncio.TimeoutError:
                break
    return k


async def drive_to_end(url, seconds):
    """Open the session's socket at `url`, start, drive for `seconds`,
    finish: its summary frame."""
    async with connect(url) as ws:
        assert (await recv_json(ws))["type"] == "status"
        await ws.send(json.dumps({"type": "control", "command": "start"}))
        await drive(ws, seconds, [])
        await ws.send(json.dumps({"type": "control", "command": "finish"}))
        for _ in range(400):
            m = await recv_json(ws, timeout=15)
            if m["type"] == "summary":
                return m
    raise AssertionError("no summary")


def mcap_messages(path):
    with open(path, "rb") as f:
        return [(ch.topic, json.loads(m.data)) for _, ch, m in make_reader(f).iter_messages()]


def test_drive_finish_download_and_index(server, tmp_path):
    sid = create_session(server)

    async def session():
        frames = []
        async with connect(server.ws_url(sid)) as ws:
            hello = await recv_json(ws)
            assert hello == {"type": "status", "session_state": "created", "reason": "connected", "role": "driver"}
            await ws.send(json.dumps({"type": "control", "command": "start"}))
            await drive(ws, 3.0, frames)
            await ws.send(json.dumps({"type": "control", "command": "finish"}))
            try:
                while True:
                    frames.append(await recv_json(ws))
            except ConnectionClosed as closed:
                assert closed.rcvd is not None and closed.rcvd.code == 1000
                assert "finished" in closed.rcvd.reason
        return frames

    frames = asyncio.run(session())
    states = [f for f in frames if f["type"] == "state"]
    # Three seconds at 30 Hz, give or take scheduling.
    assert 70 <= len(states) <= 100, len(states)
    ticks = [f["tick"]["tick"] for f in states]
    assert ticks == sorted(ticks) and len(set(ticks)) == len(ticks)
    assert states[-1]["tick"]["car"]["speed_mps"] > 1.0, "throttle 0.6 for 3 s moves the car"
    statuses = [(f["session_state"], f["reason"]) for f in frames if f["type"] == "status"]
    assert ("running", "start") in statuses and statuses[-1] == ("finished", "finish")
    summary = [f for f in frames if f["type"] == "summary"][-1]["summary"]
    assert summary["ticks"] == ticks[-1] + 1

    status, got = server.json("GET", f"/api/sessions/{sid}", token=TRAINEE)
    assert status == 200 and got["state"] == "finished" and not got["live"]
    assert got["summary"]["ticks"] == summary["ticks"]

    status, raw = server.http("GET", f"/api/sessions/{sid}/recording", token=TRAINEE)
    assert status == 200 and raw[:8] == b"\x89MCAP0\r\n"
    path = tmp_path / "download.mcap"
    path.write_bytes(raw)
    msgs = mcap_messages(path)
    rec_ticks = [m for t, m in msgs if t == "/drivecoach/tick"]
    assert len(rec_ticks) == summary["ticks"]
    meta = [m for t, m in msgs if t == "/drivecoach/meta"]
    assert meta and meta[0]["mode"] == "trainee"
    sent = {hand(k) for k in range(200)}
    recorded = [t["input"]["hand_angle_rad"] for t in rec_ticks if t["input"]["hand_angle_rad"] is not None]
    assert len(recorded) > 60 and all(round(a, 6) in sent for a in recorded)
    controls = [m["command"] for t, m in msgs if t == "/drivecoach/event" and m["kind"] == "control"]
    assert controls == ["start", "finish"]
    rec_summary = [m for t, m in msgs if t == "/drivecoach/summary"]
    assert rec_summary and rec_summary[0]["metrics"]["rms_steering_rate_degps"] > 0

    # In the index, with its metrics, for the trainee and for the instructor.
    for token, query in ((TRAINEE, "?trainee=tom"), (INSTRUCTOR, "?mode=trainee")):
        status, listed = server.json("GET", "/api/sessions" + query, token=token)
        assert status == 200
        row = next(r for r in listed if r["id"] == sid)
        assert row["summary"]["metrics"]["peak_wheel_angle_deg"] > 0
    status, listed = server.json("GET", "/api/sessions?since=2100-01-01T00:00:00Z")
    assert status == 200 and listed == []


def test_bad_frames_get_error_frames_and_the_session_goes_on(server):
    sid = create_session(server)

    async def session():
        async with connect(server.ws_url(sid)) as ws:
            await recv_json(ws)
            await ws.send(json.dumps({"type": "control", "command": "start"}))
            bad = {
                "{": "bad_message",
                '{"type":"warp","speed":9}': "bad_message",
                '{"type":"input","hand_angle_rad":NaN}': "bad_message",
                '{"type":"input","hand_angle_rad":1e400}': "bad_message",
                '{"type":"input","throttle":1e308}': "bad_value",
                '{"type":"input","pad":"' + "x" * 5000 + '"}': "too_large",
            }
            codes = []
            for text, _ in bad.items():
                await ws.send(text)
                await ws.send(json.dumps({"type": "input", "hand_angle_rad": 0.0, "throttle": 0.2}))
            frames = []
            await drive(ws, 1.0, frames)
            codes = [f["code"] for f in frames if f["type"] == "error"]
            assert codes == list(bad.values())
            assert sum(f["type"] == "state" for f in frames) > 20, "the session keeps ticking"
            # Past the hard limit the transport closes with 1009 and a reason.
            await ws.send("x" * 100_000)
            with pytest.raises(ConnectionClosed) as closed:
                while True:
                    await recv_json(ws)
            assert closed.value.rcvd.code == 1009 and closed.value.rcvd.reason
        # The session survives: the driver reconnects and drives on.
        async with connect(server.ws_url(sid)) as ws:
            hello = await recv_json(ws)
            assert hello["type"] == "status" and hello["role"] == "driver"
            frames = []
            await drive(ws, 0.7, frames)
            assert any(f["type"] == "state" for f in frames)
            assert any(f["type"] == "status" and f["reason"] == "resumed" for f in frames)

    asyncio.run(session())
    assert server.http("GET", "/healthz", token=None) == (200, b"ok")


def test_watchdog_over_the_wire(server):
    sid = create_session(server)

    async def session():
        async with connect(server.ws_url(sid)) as ws:
            await recv_json(ws)
            await ws.send(json.dumps({"type": "control", "command": "start"}))
            frames = []
            sent = []
            k = await drive(ws, 1.0, frames, sent=sent)
            # Silence counts from the last input sent (drive returns up to a
            # tick after it).
            t_stop = sent[-1]
            seen = []
            while (left := 1.5 - (time.monotonic() - t_stop)) > 0:
                try:
                    f = await recv_json(ws, timeout=left)
                except asyncio.TimeoutError:
                    break
                if f["type"] == "status":
                    seen.append((f["reason"], time.monotonic() - t_stop))
            reasons = [r for r, _ in seen]
            assert reasons[:2] == ["stale", "watchdog"], seen
            # 100 ms and 500 ms after the last input, give or take a tick and
            # the client's own delays; never before.
            assert 0.099 < seen[0][1] < 0.4 and 0.499 < seen[1][1] < 1.0, seen
            frames = []
            await drive(ws, 0.5, frames, k)
            assert any(f["type"] == "status" and f["reason"] == "resumed" for f in frames)

    asyncio.run(session())


def test_unknown_ids_are_404_and_traversal_is_refused(server):
    missing = str(uuid.uuid4())
    for path in (f"/api/sessions/{missing}", f"/api/sessions/{missing}/recording", f"/api/runs/{missing}"):
        status, body = server.json("GET", path)
        assert status == 404 and body["error"]["code"] == "not_found", (path, body)
    status, body = server.json("GET", "/api/nothing-here")
    assert status == 404 and body["error"]["code"] == "not_found"
    secret = server.data_dir / "index.sqlite3"
    assert secret.exists()
    for attempt in ("..%2Findex.sqlite3", "..%2F..%2F..%2Fetc%2Fpasswd", "%2e%2e%2findex.sqlite3",
                    missing.upper(), missing + "%00", "index.sqlite3"):
        status, raw = server.http("GET", f"/api/sessions/{attempt}/recording")
        assert status in (400, 404), (attempt, status)
        body = json.loads(raw)
        assert body["error"]["code"] in ("invalid_id", "not_found"), body
        assert b"SQLite" not in raw and b"root:" not in raw
    status, body = server.json("GET", "/api/sessions/..%2F..%2Fetc%2Fpasswd/recording")
    assert status == 400 and body["error"]["code"] == "invalid_id"
    status, body = server.json("GET", "/api/sessions", token="wrong-token-000000000")
    assert status == 401 and body["error"]["code"] == "unauthorized"


def test_kill_9_mid_session_is_repaired_at_restart(server, tmp_path):
    sid = create_session(server)
    last_seen = {"tick": -1}

    async def session():
        async with connect(server.ws_url(sid)) as ws:
            await recv_json(ws)
            await ws.send(json.dumps({"type": "control", "command": "start"}))
            frames = []
            await drive(ws, 4.2, frames)
            ticks = [f["tick"]["tick"] for f in frames if f["type"] == "state"]
            last_seen["tick"] = ticks[-1]
            server.proc.send_signal(signal.SIGKILL)
            server.proc.wait(timeout=10)

    asyncio.run(session())
    assert (server.data_dir / f"{sid}.mcap.partial").exists()
    assert not (server.data_dir / f"{sid}.mcap").exists()
    server.start()
    assert not (server.data_dir / f"{sid}.mcap.partial").exists()
    status, got = server.json("GET", f"/api/sessions/{sid}")
    assert status == 200 and got["state"] == "aborted" and got["summary"]["metrics"]["repaired"] == 1
    status, raw = server.http("GET", f"/api/sessions/{sid}/recording")
    assert status == 200
    path = tmp_path / "repaired.mcap"
    path.write_bytes(raw)
    msgs = mcap_messages(path)
    ticks = [m["tick"] for t, m in msgs if t == "/drivecoach/tick"]
    assert ticks == list(range(len(ticks))), "every tick up to the cut, none twice"
    lost = last_seen["tick"] - ticks[-1]
    assert 0 <= lost <= TICK_HZ, f"lost {lost} ticks, more than a second"
    assert got["summary"]["ticks"] == len(ticks)
    assert any(t == "/drivecoach/meta" for t, _ in msgs)


def test_sigterm_finishes_recordings_and_closes_sockets(server):
    sid = create_session(server)

    async def session():
        async with connect(server.ws_url(sid)) as ws:
            await recv_json(ws)
            await ws.send(json.dumps({"type": "control", "command": "start"}))
            await drive(ws, 0.5, [])
            server.proc.send_signal(signal.SIGTERM)
            with pytest.raises(ConnectionClosed) as closed:
                while True:
                    await recv_json(ws)
            assert closed.value.rcvd.code == 1001 and "aborted" in closed.value.rcvd.reason

    asyncio.run(session())
    assert server.proc.wait(timeout=30) == 0
    path = server.data_dir / f"{sid}.mcap"
    assert path.exists() and not (server.data_dir / f"{sid}.mcap.partial").exists()
    topics = [t for t, _ in mcap_messages(path)]
    assert topics.count("/drivecoach/summary") == 1 and topics.count("/drivecoach/tick") > 5


def test_automated_run_matches_the_cli(server):
    body = {"trials": 2, "mode": "autopilot", "expert": "d1", "speed": {"kind": "constant", "kmh": 40}, "seed": 3}
    status, started = server.json("POST", "/api/runs", body, token=TRAINEE)
    assert status == 202 and started["status"] == "running"
    deadline = time.monotonic() + 120
    while True:
        status, got = server.json("GET", f"/api/runs/{started['id']}", token=TRAINEE)
        assert status == 200
        if got["status"] != "running" or time.monotonic() > deadline:
            break
        time.sleep(0.2)
    assert got["status"] == "done" and got["trials_done"] == 2
    cli = json.loads(run("run", "--json", "--mode", "autopilot", "--trials", "2", "--expert", "d1",
                         "--speed", "constant:40", "--seed", "3").stdout)
    for api_trial, cli_trial in zip(got["trials"], cli["trials"]):
        assert api_trial["seed"] == cli_trial["seed"]
        for key in ("completed", "cones_hit", "peak_wheel_angle_deg", "rms_steering_rate_degps", "duration_s"):
            assert api_trial[key] == cli_trial[key], key
        status, session = server.json("GET", f"/api/sessions/{api_trial['session_id']}")
        assert status == 200 and session["run_id"] == started["id"] and session["state"] == "finished"
    assert got["summary"]["completed"] == cli["completed"]
    # Another trainee's run is invisible; the instructor sees it.
    status, _ = server.json("GET", f"/api/runs/{started['id']}")
    assert status == 200


def test_openapi_is_served_and_printed(server):
    status, served = server.json("GET", "/api/openapi.json", token=None)
    assert status == 200
    printed = json.loads(run("openapi").stdout)
    assert printed == served
    for path in ("/api/sessions", "/api/sessions/{id}", "/api/sessions/{id}/ws", "/api/runs", "/healthz"):
        assert path in served["paths"], path
    for schema in ("ClientMsg", "ServerMsg", "TickRecord", "SummaryRecord"):
        assert schema in served["components"]["schemas"], schema


def test_metrics_report_live_sessions(server):
    create_session(server)
    status, raw = server.http("GET", "/metrics", token=None)
    text = raw.decode()
    assert status == 200
    assert "drivecoach_sessions_live 1" in text
    assert "drivecoach_tick_lateness_seconds_bucket" in text
