"""Black-box tests of `drivecoach serve --store s3://bucket/prefix`: the real
binary with its recordings in an S3-compatible service — moto's standalone
server on a free loopback port (the `moto` fixture, see s3.py), checked over
the S3 API with boto3, never through the server. Recordings of a run and of
a live session are uploaded when they finish, downloaded whole and by byte
range, read with the Python `mcap` reader, reviewed by a second server with
an empty data dir, and deleted; a large recording goes up in parts; a crash
mid-session is repaired and uploaded at restart; a store that goes away is a
503 naming it, a session finished meanwhile is kept and uploaded when it is
back; a wrong store is refused at start. The default local store answers
byte ranges the same way."""

import asyncio
import io
import json
import os
import signal
import subprocess
import time
import urllib.error
import urllib.request
import uuid

from mcap.reader import make_reader
from mcap.writer import Writer
from websockets.asyncio.client import connect

from conftest import ROOT, binary
from s3 import Moto, free_port
from test_postgres import read_ticks, wait_run
from test_serve import CONFIG, INSTRUCTOR, Server, create_session, drive, drive_to_end, recv_json

BUCKET = "recordings"
# Parts of S3's smallest size (moto enforces it); failed uploads retried
# every second so the tests need not wait the default 30 s.
STORE_CONFIG = CONFIG + """
[store]
part_mib = 5
upload_retry_s = 1
"""


class S3Server(Server):
    """The server of test_serve with `--store` (and optionally `--index`),
    in the environment of an S3 service; its log in `log`."""

    def __init__(self, data_dir, config, store, env, log, index=None):
        super().__init__(data_dir, config)
        self.store, self.env, self.log, self.index = store, env, log, index

    def extra_args(self):
        extra = ["--index", str(self.index)] if self.index else []
        return ["--store", self.store, *extra]

    def get(self, path, headers=None):
        """GET with extra headers: (status, headers, body)."""
        req = urllib.request.Request(self.url + path, headers={"Authorization": f"Bearer {INSTRUCTOR}",
                                                               **(headers or {})})
        try:
            with urllib.request.urlopen(req, timeout=30) as r:
                return r.status, r.headers, r.read()
        except urllib.error.HTTPError as e:
            return e.code, e.headers, e.read()


def config_file(tmp_path):
    cfg = tmp_path / "server.toml"
    cfg.write_text(STORE_CONFIG)
    return cfg


def s3_server(moto, tmp_path, prefix="site-a", data="data", **kw):
    return S3Server(tmp_path / data, config_file(tmp_path), f"s3://{BUCKET}/{prefix}", moto.env(),
                    tmp_path / f"{data}.log", **kw)


def finish_live(server, sid, seconds=1.5):
    """Drive session `sid` over the WebSocket for `seconds`, then finish it;
    its summary frame."""
    return asyncio.run(drive_to_end(server.ws_url(sid), seconds))


def finished_files(data_dir):
    """Finished recordings in the data dir itself (not its cache)."""
    return sorted(p.name for p in data_dir.glob("*.mcap"))


def test_recordings_go_to_the_bucket_and_stream_back(moto, tmp_path):
    server = s3_server(moto, tmp_path).start()
    try:
        status, run = server.json("POST", "/api/runs", {
            "mode": "autopilot", "expert": "d1", "trials": 2, "seed": 4,
            "speed": {"kind": "constant", "kmh": 40}})
        assert status == 202, run
        run = wait_run(server, run["id"])
        assert run["status"] == "done" and run["trials_done"] == 2, run
        sid = create_session(server)
        assert finish_live(server, sid)["summary"]["ticks"] > 0
        ids = [sid, *(t["session_id"] for t in run["trials"])]

        # Every recording is an object under the prefix, and no finished
        # file is left in the data dir (only the read cache keeps copies).
        assert moto.keys(BUCKET) == {f"site-a/{i}.mcap" for i in ids}
        assert finished_files(server.data_dir) == []
        for i in ids:
            status, got = server.json("GET", f"/api/sessions/{i}")
            assert status == 200 and got["state"] == "finished", got
            obj = moto.get(BUCKET, f"site-a/{i}.mcap")
            assert got["recording_bytes"] == len(obj)
            status, headers, body = server.get(f"/api/sessions/{i}/recording")
            assert status == 200 and body == obj
            assert headers["Content-Length"] == str(len(obj))
            assert headers["Accept-Ranges"] == "bytes"
            assert headers["Content-Type"] == "application/octet-stream"
            assert headers["Content-Disposition"] == f'attachment; filename="{i}.mcap"'
            assert read_ticks(body) > 0

        # Byte ranges of the object, exactly.
        obj = moto.get(BUCKET, f"site-a/{sid}.mcap")
        size = len(obj)
        for rng, (first, last) in {"bytes=0-99": (0, 99), "bytes=100-": (100, size - 1),
                                   "bytes=-50": (size - 50, size - 1),
                                   f"bytes=10-{size + 500}": (10, size - 1)}.items():
            status, headers, body = server.get(f"/api/sessions/{sid}/recording", {"Range": rng})
            assert status == 206, (rng, status)
            assert headers["Content-Range"] == f"bytes {first}-{last}/{size}", rng
            assert headers["Content-Length"] == str(last - first + 1)
            assert body == obj[first:last + 1], rng
        status, headers, body = server.get(f"/api/sessions/{sid}/recording", {"Range": f"bytes={size}-"})
        assert status == 416 and headers["Content-Range"] == f"bytes */{size}"
        assert json.loads(body)["error"]["code"] == "range_not_satisfiable"
        for whole in ("bytes=0-1,5-6", "bytes=9-3", "lines=0-1"):
            status, _, body = server.get(f"/api/sessions/{sid}/recording", {"Range": whole})
            assert status == 200 and body == obj, whole

        status, trace = server.json("GET", f"/api/sessions/{sid}/trace")
        assert status == 200 and len(trace["ticks"]) > 0
    finally:
        server.stop()

    # A second server with an empty data dir on the same bucket (and the
    # first one's index) reviews the sessions: it downloads the objects.
    empty = tmp_path / "empty"
    second = s3_server(moto, tmp_path, data="empty", index=server.data_dir / "index.sqlite3").start()
    try:
        assert not list((empty / "cache").glob("*.mcap"))
        status, trace = second.json("GET", f"/api/sessions/{sid}/trace")
        assert status == 200 and len(trace["ticks"]) == read_ticks(obj)
        assert (empty / "cache" / f"{sid}.mcap").read_bytes() == obj
        status, geometry = second.json("GET", f"/api/sessions/{ids[1]}/geometry")
        assert status == 200 and geometry["cones"], geometry
        status, path = second.json("GET", f"/api/sessions/{ids[1]}/expert-path")
        assert status == 200 and path["points"], path

        # Delete removes the object and the cached copy.
        status, _ = second.json("DELETE", f"/api/sessions/{sid}")
        assert status == 204
        assert f"site-a/{sid}.mcap" not in moto.keys(BUCKET)
        assert not (empty / "cache" / f"{sid}.mcap").exists()
        status, body = second.json("GET", f"/api/sessions/{sid}/recording")
        assert status == 404, body
    finally:
        second.stop()


def write_big_mcap(path, mib):
    """An MCAP file of `mib` MiB of incompressible messages (zstd cannot
    shrink them below a part)."""
    with open(path, "wb") as f:
        w = Writer(f)
        w.start()
        schema = w.register_schema(name="blob", encoding="", data=b"")
        channel = w.register_channel(topic="/test/blob", message_encoding="binary", schema_id=schema)
        for k in range(mib * 16):
            w.add_message(channel, log_time=k, publish_time=k, data=os.urandom(64 * 1024))
        w.finish()


def test_a_recording_larger_than_a_part_goes_up_in_parts(moto, tmp_path):
    # A finished recording in the data dir of a server started on S3 is an
    # upload pending: the start-up sweep sends it (12 MiB in 5 MiB parts).
    data = tmp_path / "data"
    data.mkdir()
    sid = str(uuid.uuid4())
    write_big_mcap(data / f"{sid}.mcap", 12)
    local = (data / f"{sid}.mcap").read_bytes()
    server = s3_server(moto, tmp_path, prefix="big").start()
    try:
        assert moto.keys(BUCKET) == {f"big/{sid}.mcap"}
        assert moto.get(BUCKET, f"big/{sid}.mcap") == local
        # S3 gives a multipart object the ETag "<md5 of the parts' md5s>-<parts>".
        etag = moto.client().head_object(Bucket=BUCKET, Key=f"big/{sid}.mcap")["ETag"]
        assert etag.strip('"').endswith("-3"), etag
        assert finished_files(data) == []
        assert (data / "cache" / f"{sid}.mcap").read_bytes() == local
        reader = make_reader(io.BytesIO(moto.get(BUCKET, f"big/{sid}.mcap")))
        assert sum(1 for _ in reader.iter_messages()) == 12 * 16
    finally:
        server.stop()


def test_a_crash_mid_session_is_repaired_and_uploaded(moto, tmp_path):
    server = s3_server(moto, tmp_path).start()
    sid = create_session(server)

    async def session():
        async with connect(server.ws_url(sid)) as ws:
            await recv_json(ws)
            await ws.send(json.dumps({"type": "control", "command": "start"}))
            await drive(ws, 2.5, [])
            server.proc.send_signal(signal.SIGKILL)
            server.proc.wait(timeout=10)

    asyncio.run(session())
    assert (server.data_dir / f"{sid}.mcap.partial").exists()
    assert moto.keys(BUCKET) == set()
    server.start()
    try:
        assert not (server.data_dir / f"{sid}.mcap.partial").exists()
        assert finished_files(server.data_dir) == []
        assert moto.keys(BUCKET) == {f"site-a/{sid}.mcap"}
        obj = moto.get(BUCKET, f"site-a/{sid}.mcap")
        status, got = server.json("GET", f"/api/sessions/{sid}")
        assert status == 200 and got["state"] == "aborted", got
        assert got["summary"]["metrics"]["repaired"] == 1
        assert got["recording_bytes"] == len(obj)
        status, raw = server.http("GET", f"/api/sessions/{sid}/recording")
        assert status == 200 and raw == obj
        assert read_ticks(raw) == got["summary"]["ticks"] > 0
    finally:
        server.stop()


def test_a_store_that_goes_away_is_a_503_and_nothing_is_lost(moto, tmp_path):
    server = s3_server(moto, tmp_path).start()
    try:
        status, run = server.json("POST", "/api/runs", {
            "mode": "autopilot", "expert": "d1", "trials": 1, "seed": 2,
            "speed": {"kind": "constant", "kmh": 40}})
        assert status == 202, run
        trial = wait_run(server, run["id"])["trials"][0]["session_id"]
        sid = create_session(server)
        moto.stop()
        status, raw = server.http("GET", "/healthz", token=None)
        assert status == 503 and b"recording store" in raw, raw
        assert json.loads(raw)["error"]["code"] == "unavailable"

        # A session finishing meanwhile keeps its file in the data dir.
        summary = finish_live(server, sid)["summary"]
        status, got = server.json("GET", f"/api/sessions/{sid}")
        assert status == 200 and got["state"] == "finished" and got["recording_bytes"] is None, got
        assert got["summary"]["ticks"] == summary["ticks"]
        assert finished_files(server.data_dir) == [f"{sid}.mcap"]
        kept = (server.data_dir / f"{sid}.mcap").read_bytes()
        # This server still serves it, whole and by range.
        status, _, body = server.get(f"/api/sessions/{sid}/recording")
        assert status == 200 and body == kept and read_ticks(body) == summary["ticks"]
        status, headers, body = server.get(f"/api/sessions/{sid}/recording", {"Range": "bytes=-10"})
        assert status == 206 and body == kept[-10:]
        assert headers["Content-Range"] == f"bytes {len(kept) - 10}-{len(kept) - 1}/{len(kept)}"
        # A recording that is only in the bucket is unavailable, not missing;
        # its review reads the cached copy.
        status, body = server.json("GET", f"/api/sessions/{trial}/recording")
        assert status == 503 and body["error"]["code"] == "unavailable", body
        assert "recording store" in body["error"]["message"]
        status, trace = server.json("GET", f"/api/sessions/{trial}/trace")
        assert status == 200 and trace["ticks"], trace

        # The service comes back empty (moto keeps nothing): the bucket
        # missing is still the store being unavailable.
        moto.start()
        status, raw = server.http("GET", "/healthz", token=None)
        assert status == 503 and b"recording store" in raw, raw
        moto.make_bucket(BUCKET)
        deadline = time.monotonic() + 30
        while True:
            status, got = server.json("GET", f"/api/sessions/{sid}")
            if got["recording_bytes"] is not None:
                break
            assert time.monotonic() < deadline, "the pending upload never went up"
            time.sleep(0.2)
        assert moto.get(BUCKET, f"site-a/{sid}.mcap") == kept
        assert got["recording_bytes"] == len(kept)
        assert finished_files(server.data_dir) == []
        assert server.http("GET", "/healthz", token=None) == (200, b"ok")
        status, _, body = server.get(f"/api/sessions/{sid}/recording")
        assert status == 200 and body == kept
    finally:
        server.stop()


def test_a_wrong_store_is_refused_at_start(moto, tmp_path):
    cfg = config_file(tmp_path)

    def serve(store, env, data="d"):
        return subprocess.run(
            [binary(), "serve", "--addr", "127.0.0.1:0", "--data-dir", str(tmp_path / data),
             "--config", str(cfg), "--store", store],
            cwd=ROOT, env=env, capture_output=True, text=True, timeout=60)

    # Nothing listens on the endpoint.
    nowhere = Moto(tmp_path / "unused.log").env(endpoint=f"http://127.0.0.1:{free_port()}")
    p = serve(f"s3://{BUCKET}/x", nowhere)
    assert p.returncode == 1, p.stderr
    assert f"s3://{BUCKET}/x does not answer" in p.stderr, p.stderr
    assert "127.0.0.1" in p.stderr, p.stderr
    # Plain HTTP without AWS_ALLOW_HTTP.
    plain = {k: v for k, v in moto.env().items() if k != "AWS_ALLOW_HTTP"}
    p = serve(f"s3://{BUCKET}/x", plain)
    assert p.returncode == 1 and "set AWS_ALLOW_HTTP=true" in p.stderr, p.stderr
    # The service answers, but has no such bucket.
    p = serve("s3://no-such-bucket/x", moto.env())
    assert p.returncode == 1 and "bucket `no-such-bucket` does not exist" in p.stderr, p.stderr
    # Not a store at all: a usage error, naming what is wrong.
    for store, words in (("s3://", "names no bucket"), ("gs://recordings", "is not a recording store"),
                         ("s3://Recordings", "is not a bucket name")):
        p = serve(store, moto.env())
        assert p.returncode == 2 and words in p.stderr, (store, p.stderr)


def test_the_local_store_answers_ranges_the_same_way(tmp_path):
    # The default store streams its files through the same range handling.
    server = S3Server(tmp_path / "data", config_file(tmp_path), "local", None, tmp_path / "local.log").start()
    try:
        sid = create_session(server)
        finish_live(server, sid, seconds=1.0)
        local = (server.data_dir / f"{sid}.mcap").read_bytes()
        size = len(local)
        status, headers, body = server.get(f"/api/sessions/{sid}/recording")
        assert status == 200 and body == local and headers["Accept-Ranges"] == "bytes"
        for rng, (first, last) in {"bytes=5-14": (5, 14), "bytes=-7": (size - 7, size - 1),
                                   f"bytes={size - 3}-": (size - 3, size - 1)}.items():
            status, headers, body = server.get(f"/api/sessions/{sid}/recording", {"Range": rng})
            assert status == 206 and body == local[first:last + 1], rng
            assert headers["Content-Range"] == f"bytes {first}-{last}/{size}", rng
        status, headers, _ = server.get(f"/api/sessions/{sid}/recording", {"Range": "bytes=-0"})
        assert status == 416 and headers["Content-Range"] == f"bytes */{size}"
        status, _, body = server.get(f"/api/sessions/{sid}/recording", {"Range": "bytes=0-1,3-4"})
        assert status == 200 and body == local
    finally:
        server.stop()
