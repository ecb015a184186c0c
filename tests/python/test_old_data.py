"""A data dir written by an earlier drivecoach (index schema version 2,
settings stored untyped, recordings without verdicts: fixtures/v2-data,
one simulated-novice trial on iso3888-2 with fading guidance) still
serves: the index is migrated in place, the session lists with its
summary (no verdict: "not judged"), its trace and recording download,
the new filters and the progress curves include it."""

import shutil
import sqlite3
from pathlib import Path

import pytest

from test_serve import TRAINEE, Server

FIXTURE = Path(__file__).parent / "fixtures" / "v2-data"


@pytest.fixture
def old_server(tmp_path):
    from test_serve import CONFIG
    data = tmp_path / "data"
    shutil.copytree(FIXTURE, data)
    cfg = tmp_path / "server.toml"
    cfg.write_text(CONFIG)
    s = Server(data, cfg).start()
    yield s
    s.stop()


def test_an_old_data_dir_is_migrated_and_still_serves(old_server):
    status, sessions = old_server.json("GET", "/api/sessions", token=TRAINEE)
    assert status == 200 and len(sessions) == 1, sessions
    s = sessions[0]
    assert (s["course"], s["mode"], s["guidance"], s["program"]) == ("iso3888-2", "trainee", "fading", None)
    summary = s["summary"]
    assert summary["completed"] is True and "verdict" not in summary and "score" not in summary
    status, trace = old_server.json("GET", f"/api/sessions/{s['id']}/trace", token=TRAINEE)
    assert status == 200 and len(trace["ticks"]) > 100
    status, raw = old_server.http("GET", f"/api/sessions/{s['id']}/recording", token=TRAINEE)
    assert status == 200 and raw[:8] == b"\x89MCAP0\r\n"
    for query, n in [("guidance=fading", 1), ("guidance=off", 0), ("passed=true", 0), ("course=iso3888-2", 1)]:
        status, found = old_server.json("GET", f"/api/sessions?{query}", token=TRAINEE)
        assert status == 200 and len(found) == n, (query, found)
    status, progress = old_server.json("GET", "/api/progress", token=TRAINEE)
    assert status == 200
    [series] = progress["series"]
    assert (series["guidance"], series["speed_band"]) == ("fading", "45–60")
    [point] = series["points"]
    assert point["passed"] is None and point["score"] is None
    assert series["best_session_id"] is None
    old_server.stop()
    version = sqlite3.connect(old_server.data_dir / "index.sqlite3").execute("PRAGMA user_version").fetchone()[0]
    assert version == 4
