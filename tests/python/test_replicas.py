"""Black-box tests of two replicas sharing one index and one recording
store: two real `drivecoach serve` processes on two loopback ports, their
index in PostgreSQL (Debian's server in the throwaway cluster that
`pg_virtualenv` starts around the test run) and their recordings in an
S3-compatible server over HTTP (moto's standalone server). Nothing is
mocked inside either process.

- a session created and driven on A is listed, reviewed and downloaded on
  B (read with the Python `mcap` reader), and a live session on A is
  driven through B (its socket proxied to A, its ticket issued by B);
- a 40-trial run posted to B is executed by both;
- kill -9 of A mid-run: every trial is still done exactly once;
- kill -9 of A mid-session: B marks it aborted; after A restarts, the
  recording is repaired and downloadable from B."""

import asyncio
import io
import json
import os
import re
import signal
import subprocess
import time
import urllib.request
import uuid

import pytest
from mcap.reader import make_reader
from websockets.asyncio.client import connect

from conftest import ROOT
from test_postgres import wait_run
from test_serve import CONFIG, TRAINEE, Server, create_session, drive, drive_to_end, recv_json

pytestmark = pytest.mark.skipif(
    "PGHOST" not in os.environ,
    reason="needs PostgreSQL: run under pg_virtualenv (scripts/test.sh does)",
)

# Fast heartbeats, so a killed replica is taken for dead within seconds;
# small batches, so a run spreads over both.
REPLICA_CONFIG = CONFIG + """
[limits]
run_workers = 1
[replica]
heartbeat_s = 0.25
stale_after_s = 2.0
run_batch = 2
"""


def pg_url(db: str) -> str:
    e = os.environ
    return (f"postgres://{e.get('PGUSER', 'postgres')}:{e.get('PGPASSWORD', '')}"
            f"@{e['PGHOST']}:{e.get('PGPORT', '5432')}/{db}")


class Replica(Server):
    """The server of test_serve as a named replica on a shared index and store."""

    def __init__(self, name, data_dir, config, index, store, env):
        super().__init__(data_dir, config)
        self.name, self.index, self.store = name, index, store
        self.env = {**os.environ, **env}

    def extra_args(self):
        return ["--index", self.index, "--store", self.store, "--replica", self.name]

    def kill(self):
        self.proc.send_signal(signal.SIGKILL)
        self.proc.wait(timeout=10)

    def metric(self, name):
        with urllib.request.urlopen(self.url + "/metrics", timeout=10) as r:
            text = r.read().decode()
        m = re.search(rf"^drivecoach_{name}(?:_total)?(?:{{[^}}]*}})? (\S+)$", text, re.M)
        return float(m.group(1)) if m else 0.0


@pytest.fixture
def pair(tmp_path, moto):
    db = "drivecoach_" + uuid.uuid4().hex
    subprocess.run(["createdb", db], check=True)
    cfg = tmp_path / "replica.toml"
    cfg.write_text(REPLICA_CONFIG)
    store = "s3://recordings/replicas"
    a = Replica("a", tmp_path / "a", cfg, pg_url(db), store, moto.env()).start()
    b = Replica("b", tmp_path / "b", cfg, pg_url(db), store, moto.env()).start()
    yield a, b
    for r in (a, b):
        r.stop()


def psql(replica, sql):
    return subprocess.run(["psql", "-Atq", "-d", replica.index, "-c", sql],
                          check=True, capture_output=True, text=True).stdout.strip()


def wait_for(predicate, timeout, what):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(0.1)
    raise AssertionError(f"timed out waiting for {what}")


def ticks_of(raw: bytes) -> int:
    reader = make_reader(io.BytesIO(raw))
    return sum(1 for _, ch, _ in reader.iter_messages() if ch.topic == "/drivecoach/tick")


def test_a_session_on_a_is_listed_reviewed_and_downloaded_on_b(pair):
    a, b = pair
    sid = create_session(a)
    summary = asyncio.run(drive_to_end(a.ws_url(sid), 1.5))
    assert summary["summary"]["ticks"] > 0
    status, listed = b.json("GET", "/api/sessions")
    assert status == 200 and sid in [s["id"] for s in listed], listed
    status, row = b.json("GET", f"/api/sessions/{sid}")
    assert status == 200 and row["state"] == "finished", row
    status, trace = b.json("GET", f"/api/sessions/{sid}/trace")
    assert status == 200 and len(trace["ticks"]) == summary["summary"]["ticks"]
    status, raw = b.http("GET", f"/api/sessions/{sid}/recording")
    assert status == 200 and ticks_of(raw) == summary["summary"]["ticks"]


def test_a_live_session_on_a_is_driven_through_b(pair):
    a, b = pair
    sid = create_session(a)
    # The ticket comes from B, the socket goes to B, the loop runs on A.
    status, t = b.json("POST", f"/api/sessions/{sid}/ws-ticket", token=TRAINEE)
    assert status == 200, t
    url = b.url.replace("http://", "ws://") + f"/api/sessions/{sid}/ws?ticket={t['ticket']}"
    summary = asyncio.run(drive_to_end(url, 1.0))
    assert summary["summary"]["ticks"] > 0
    assert b.metric("ws_proxied") == 1
    assert psql(a, f"SELECT replica FROM sessions WHERE id = '{sid}'") == "a"
    # A refusal by the owner reaches the client through the proxy: the
    # ticket is spent.
    status, _ = b.http("GET", f"/api/sessions/{sid}/ws?ticket={t['ticket']}")
    assert status in (401, 409), status


def test_a_run_posted_to_b_is_executed_by_both(pair):
    a, b = pair
    status, run = b.json("POST", "/api/runs", {
        "mode": "autopilot", "expert": "d1", "trials": 40, "seed": 3,
        "speed": {"kind": "constant", "kmh": 40}})
    assert status == 202, run
    run = wait_run(b, run["id"])
    assert run["status"] == "done", run
    assert sorted(t["trial"] for t in run["trials"]) == list(range(40))
    by = {t["replica"] for t in run["trials"]}
    assert by == {"a", "b"}, by
    assert a.metric("trials") + b.metric("trials") == 40
    # The same result on A.
    status, on_a = a.json("GET", f"/api/runs/{run['id']}")
    assert status == 200 and on_a["trials_done"] == 40


def test_kill_a_mid_run_every_trial_is_done_once(pair):
    a, b = pair
    status, run = b.json("POST", "/api/runs", {
        "mode": "trainee", "driver": "novice", "guidance": "fixed", "expert": "d1",
        "trials": 40, "seed": 5, "speed": {"kind": "constant", "kmh": 20}})
    assert status == 202, run
    run_id = run["id"]
    wait_for(lambda: a.metric("trials_claimed") > a.metric("trials"), 60,
             "A holding trials it has not finished")
    a.kill()
    run = wait_run(b, run_id)
    assert run["status"] == "done", run
    assert sorted(t["trial"] for t in run["trials"]) == list(range(40))
    # What A held was taken back and done again, once.
    assert b.metric("trials_requeued") >= 1
    assert int(psql(b, f"SELECT COUNT(*) FROM trials WHERE run_id = '{run_id}' AND attempts > 1")) >= 1
    sessions = {t["session_id"] for t in run["trials"]}
    assert len(sessions) == 40
    # Sessions A left behind mid-trial are aborted, not counted.
    aborted = int(psql(b, f"SELECT COUNT(*) FROM sessions WHERE run_id = '{run_id}' AND state = 'aborted'"))
    assert aborted >= 1


def test_kill_a_mid_session_b_aborts_it_and_a_repairs_it(pair):
    a, b = pair
    sid = create_session(a)

    async def half():
        async with connect(a.ws_url(sid)) as ws:
            assert (await recv_json(ws))["type"] == "status"
            await ws.send(json.dumps({"type": "control", "command": "start"}))
            await drive(ws, 2.5, [])
            a.kill()
    asyncio.run(half())

    def aborted_on_b():
        status, row = b.json("GET", f"/api/sessions/{sid}")
        return status == 200 and row["state"] == "aborted"
    wait_for(aborted_on_b, 15, "B to mark A's session aborted")
    assert b.metric("sessions_reaped") >= 1
    # Before A returns, the recording is not in the store.
    status, _ = b.http("GET", f"/api/sessions/{sid}/recording")
    assert status == 404, status
    a.start()
    status, raw = b.http("GET", f"/api/sessions/{sid}/recording")
    assert status == 200, raw[:200]
    # The recorder flushes a chunk once a second of ticks (30), before the
    # tick after it: 2.5 s driven (~75 ticks) leaves the first two on disk
    # whatever the kill catches. (Driving 2.0 s left 30 or 60, by a race.)
    assert ticks_of(raw) >= 60
    status, row = b.json("GET", f"/api/sessions/{sid}")
    assert row["state"] == "aborted" and row["recording_bytes"] == len(raw), row


def nginx_binary():
    import shutil
    return shutil.which("nginx") or ("/usr/sbin/nginx" if os.path.exists("/usr/sbin/nginx") else None)


@pytest.mark.skipif(nginx_binary() is None, reason="needs nginx (Debian's package; .ci/run installs it)")
def test_the_shipped_load_balancer_config_serves_both_replicas(pair, tmp_path):
    """deploy/nginx.conf in front of A and B (its upstreams pointed at their
    loopback ports): round robin with no stickiness, yet a ticket from one
    replica opens the socket wherever it lands, and the session is driven
    to its end through the balancer."""
    a, b = pair
    from s3 import free_port
    port = free_port()
    conf = (ROOT / "deploy" / "nginx.conf").read_text()
    conf = conf.replace("server replica-a:8080", "server " + a.url.removeprefix("http://"))
    conf = conf.replace("server replica-b:8080", "server " + b.url.removeprefix("http://"))
    conf = conf.replace("listen 8080;", f"listen 127.0.0.1:{port};\n    access_log off;")
    (tmp_path / "logs").mkdir()
    (tmp_path / "nginx.conf").write_text(conf)
    proc = subprocess.Popen([nginx_binary(), "-p", str(tmp_path), "-c", str(tmp_path / "nginx.conf"),
                             "-g", f"daemon off; pid {tmp_path}/nginx.pid; error_log {tmp_path}/logs/error.log;"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        lb = Server(tmp_path, tmp_path)
        lb.url = f"http://127.0.0.1:{port}"
        def up():
            assert proc.poll() is None, (tmp_path / "logs" / "error.log").read_text()
            try:
                return lb.http("GET", "/healthz", token=None)[1] == b"ok"
            except OSError:
                return False
        wait_for(up, 10, "nginx")
        # Three requests per session, or four: round robin then puts the
        # socket on the owner, or on the other replica.
        for i in range(4):
            sid = create_session(lb)
            status, t = lb.json("POST", f"/api/sessions/{sid}/ws-ticket", token=TRAINEE)
            assert status == 200, t
            if i % 2:
                assert lb.json("GET", "/api/me", token=TRAINEE)[0] == 200
            url = f"ws://127.0.0.1:{port}/api/sessions/{sid}/ws?ticket={t['ticket']}"
            summary = asyncio.run(drive_to_end(url, 0.5))
            assert summary["summary"]["ticks"] > 0
        owners = psql(a, "SELECT DISTINCT replica FROM sessions").split()
        assert sorted(owners) == ["a", "b"], owners
        # Some of those sockets landed on the replica that did not own them.
        assert a.metric("ws_proxied") + b.metric("ws_proxied") >= 1
    finally:
        proc.terminate()
        proc.wait(timeout=10)
