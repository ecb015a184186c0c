"""Black-box tests of `drivecoach serve --index postgres://…`: the real
binary with its session index in PostgreSQL — Debian's server, in the
throwaway cluster that `pg_virtualenv` starts around the test run (libpq's
PGHOST, PGPORT, PGUSER, PGPASSWORD name it; scripts/test.sh runs pytest so).
A run's trials and a live session are listed, reviewed and downloaded
(read back with the Python `mcap` reader); the index outlives the server;
a database that goes away is a 503 naming the index, and the server is
whole again when it returns."""

import asyncio
import io
import os
import subprocess
import time
import uuid

import pytest
from mcap.reader import make_reader

from conftest import ROOT, binary
from test_serve import CONFIG, Server, create_session, drive_to_end

pytestmark = pytest.mark.skipif(
    "PGHOST" not in os.environ,
    reason="needs PostgreSQL: run under pg_virtualenv (scripts/test.sh does)",
)


def pg_url(db: str) -> str:
    e = os.environ
    return (f"postgres://{e.get('PGUSER', 'postgres')}:{e.get('PGPASSWORD', '')}"
            f"@{e['PGHOST']}:{e.get('PGPORT', '5432')}/{db}")


@pytest.fixture
def database():
    name = "drivecoach_" + uuid.uuid4().hex
    subprocess.run(["createdb", name], check=True)
    return pg_url(name)


class PgServer(Server):
    """The server of test_serve, its index in PostgreSQL."""

    def __init__(self, data_dir, config, index):
        super().__init__(data_dir, config)
        self.index = index

    def extra_args(self):
        return ["--index", self.index]


@pytest.fixture
def pg_server(tmp_path, database):
    cfg = tmp_path / "server.toml"
    cfg.write_text(CONFIG)
    s = PgServer(tmp_path / "data", cfg, database).start()
    yield s
    s.stop()


def wait_run(server, run_id, timeout=120):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        status, run = server.json("GET", f"/api/runs/{run_id}")
        assert status == 200, run
        if run["status"] != "running":
            return run
        time.sleep(0.1)
    raise AssertionError(f"run {run_id} did not finish")


def read_ticks(raw: bytes) -> int:
    reader = make_reader(io.BytesIO(raw))
    return sum(1 for _, ch, _ in reader.iter_messages() if ch.topic == "/drivecoach/tick")


def test_sessions_runs_and_recordings_through_a_postgres_index(pg_server, tmp_path):
    psql = ["psql", "-Atq", "-d", pg_server.index]
    # The migrations ran in PostgreSQL: its own version table says so.
    version = subprocess.run(psql + ["-c", "SELECT version FROM drivecoach_schema"],
                             check=True, capture_output=True, text=True).stdout.strip()
    assert version == "4", version

    status, run = pg_server.json("POST", "/api/runs", {
        "mode": "autopilot", "expert": "d1", "trials": 3, "seed": 4,
        "speed": {"kind": "constant", "kmh": 40}})
    assert status == 202, run
    run = wait_run(pg_server, run["id"])
    assert run["status"] == "done" and run["trials_done"] == 3, run

    sid = create_session(pg_server)

    summary = asyncio.run(drive_to_end(pg_server.ws_url(sid), 1.5))
    assert summary["summary"]["ticks"] > 0

    status, listed = pg_server.json("GET", "/api/sessions?limit=50")
    assert status == 200, listed
    ids = {s["id"]: s for s in listed}
    assert sid in ids and ids[sid]["state"] == "finished"
    trial_ids = [t["session_id"] for t in run["trials"]]
    assert set(trial_ids) <= set(ids)
    # The rows are PostgreSQL's, not a file's.
    rows = subprocess.run(psql + ["-c", "SELECT count(*) FROM sessions"],
                          check=True, capture_output=True, text=True).stdout.strip()
    assert int(rows) == 4, rows
    assert not (tmp_path / "data" / "index.sqlite3").exists()

    for s in [sid, *trial_ids]:
        status, raw = pg_server.http("GET", f"/api/sessions/{s}/recording")
        assert status == 200
        assert read_ticks(raw) > 0
        status, got = pg_server.json("GET", f"/api/sessions/{s}")
        assert status == 200 and got["summary"]["ticks"] > 0, s

    # A second server on the same index (and data dir) sees it all.
    pg_server.stop()
    again = PgServer(pg_server.data_dir, pg_server.config, pg_server.index).start()
    try:
        status, listed = again.json("GET", "/api/sessions?limit=50")
        assert status == 200 and {x["id"] for x in listed} == set(ids)
        status, got = again.json("GET", f"/api/runs/{run['id']}")
        assert status == 200 and got["trials_done"] == 3
    finally:
        again.stop()


def test_a_wrong_address_is_refused_at_start_by_name(tmp_path):
    cfg = tmp_path / "server.toml"
    cfg.write_text(CONFIG)
    p = subprocess.run(
        [binary(), "serve", "--addr", "127.0.0.1:0", "--data-dir", str(tmp_path / "d"),
         "--config", str(cfg), "--index", "postgres://someone:hunter2@127.0.0.1:1/nowhere"],
        cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert p.returncode != 0
    assert "127.0.0.1:1/nowhere" in p.stderr, p.stderr
    assert "hunter2" not in p.stderr


def cluster():
    """(version, name) of the cluster on PGPORT, for pg_ctlcluster."""
    out = subprocess.run(["pg_lsclusters", "-h"], check=True, capture_output=True,
                         text=True).stdout
    for line in out.splitlines():
        ver, name, port = line.split()[:3]
        if port == os.environ.get("PGPORT", "5432"):
            return ver, name
    raise AssertionError(f"no cluster on port {os.environ.get('PGPORT')}: {out}")


def test_a_database_that_goes_away_is_a_503_and_comes_back(pg_server):
    sid = create_session(pg_server)
    ver, name = cluster()
    subprocess.run(["pg_ctlcluster", ver, name, "stop", "-m", "fast"], check=True)
    try:
        status, body = pg_server.json("GET", "/api/sessions")
        assert status == 503, body
        assert body["error"]["code"] == "unavailable"
        assert "session index" in body["error"]["message"]
        status, raw = pg_server.http("GET", "/healthz", token=None)
        assert status == 503 and b"session index" in raw, raw
    finally:
        subprocess.run(["pg_ctlcluster", ver, name, "start"], check=True)
    deadline = time.monotonic() + 20
    while pg_server.http("GET", "/healthz", token=None)[0] != 200:
        assert time.monotonic() < deadline, "the index did not come back"
        time.sleep(0.2)
    status, listed = pg_server.json("GET", "/api/sessions")
    assert status == 200 and sid in {s["id"] for s in listed}
