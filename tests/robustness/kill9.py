"""kill -9 at random points: on one data dir, N times over, create a live
session, drive it over WebSocket at 30 Hz for a random 0.5–4 s, SIGKILL
the server mid-drive, start it again on the same data dir and check that
the session was recovered: `GET /api/sessions/{id}` says `aborted` (not
live), and `GET /api/sessions/{id}/recording` is an MCAP file the Python
`mcap` reader reads end to end, its ticks numbered 0, 1, 2, … with no gap.

Lost time = the sim time of the last state frame the client received
minus the sim time of the last tick in the recording.

Criterion: 100 % recovered and the largest loss at most `--max-lost-s`
(1 s)."""

import argparse
import asyncio
import io
import json
import random
import signal
import sys
import time
from pathlib import Path

from mcap.reader import make_reader
from websockets.asyncio.client import connect
from websockets.exceptions import ConnectionClosed

from common import OUT_DIR, TICK_HZ, Server, percentile, print_table, write_result


async def drive(server: Server, sid: str, seconds: float) -> dict:
    """Drive for `seconds`, then kill the server while connected."""
    last = {"tick": -1, "time_s": 0.0}
    async with connect(server.ws_url(sid)) as ws:
        await ws.recv()  # status "connected" (a meta frame follows in newer builds)
        await ws.send(json.dumps({"type": "control", "command": "start"}))

        async def read():
            async for raw in ws:
                msg = json.loads(raw)
                if msg.get("type") == "state":
                    last.update(tick=msg["tick"]["tick"], time_s=msg["tick"]["time_s"])

        reader = asyncio.create_task(read())
        t0, k = time.monotonic(), 0
        while time.monotonic() - t0 < seconds:
            await ws.send(json.dumps({"type": "input", "hand_angle_rad": 0.05, "throttle": 0.5, "brake": 0}))
            k += 1
            await asyncio.sleep(max(0.0, min(t0 + k / TICK_HZ, t0 + seconds) - time.monotonic()))
        server.proc.send_signal(signal.SIGKILL)
        server.proc.wait(timeout=10)
        try:
            await asyncio.wait_for(reader, 5)
        except (ConnectionClosed, asyncio.TimeoutError):
            pass
    return last


def check_recovered(server: Server, sid: str) -> dict:
    """What the restarted server says about the killed session."""
    status, view = server.json("GET", f"/api/sessions/{sid}")
    out = {"session_status": status, "state": view.get("state") if isinstance(view, dict) else None,
           "live": view.get("live") if isinstance(view, dict) else None}
    summary = (view or {}).get("summary") if isinstance(view, dict) else None
    out["repaired"] = bool(summary and summary.get("metrics", {}).get("repaired") == 1)
    status, raw = server.http("GET", f"/api/sessions/{sid}/recording")
    out["recording_status"] = status
    if status != 200:
        return out
    try:
        ticks = [json.loads(m.data) for _, ch, m in make_reader(io.BytesIO(raw)).iter_messages()
                 if ch.topic == "/drivecoach/tick"]
    except Exception as e:  # noqa: BLE001 — an unreadable file is the finding
        out["read_error"] = f"{type(e).__name__}: {e}"
        return out
    out["ticks"] = len(ticks)
    out["contiguous"] = [t["tick"] for t in ticks] == list(range(len(ticks)))
    out["last_time_s"] = ticks[-1]["time_s"] if ticks else 0.0
    return out


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--iterations", type=int, default=100)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--min-s", type=float, default=0.5, help="shortest drive before the kill")
    p.add_argument("--max-s", type=float, default=4.0, help="longest drive before the kill")
    p.add_argument("--max-lost-s", type=float, default=1.0)
    p.add_argument("--expert", default="d1", help="cnn or d1..d4")
    p.add_argument("--out", type=Path, default=OUT_DIR)
    args = p.parse_args()

    rng = random.Random(args.seed)
    server = Server(log_name="server-kill9").start()
    rows, restarts_s = [], []
    t_start = time.monotonic()
    try:
        for i in range(args.iterations):
            sid = server.create_session(expert=args.expert)
            drive_s = rng.uniform(args.min_s, args.max_s)
            seen = asyncio.run(drive(server, sid, drive_s))
            t0 = time.monotonic()
            server.start()
            restarts_s.append(time.monotonic() - t0)
            got = check_recovered(server, sid)
            got.update(iteration=i, session=sid, drive_s=round(drive_s, 3), client_tick=seen["tick"],
                       client_time_s=seen["time_s"])
            got["recovered"] = (got["session_status"] == 200 and got["state"] == "aborted"
                                and got["live"] is False and got.get("contiguous") is True)
            if "last_time_s" in got:
                got["lost_s"] = round(seen["time_s"] - got["last_time_s"], 4)
            rows.append(got)
            if not got["recovered"] or (i + 1) % 10 == 0:
                print(f"  {i + 1}/{args.iterations}: drove {drive_s:.2f} s, "
                      f"lost {got.get('lost_s', '?')} s, recovered {got['recovered']}", flush=True)
    finally:
        panics = server.panics()
        server.cleanup()
    elapsed = time.monotonic() - t_start
    recovered = sum(r["recovered"] for r in rows)
    lost = [r["lost_s"] for r in rows if "lost_s" in r]
    pct = 100 * recovered / len(rows) if rows else 0.0
    max_lost = max(lost, default=float("inf"))
    passed = bool(rows) and recovered == len(rows) and max_lost <= args.max_lost_s
    print_table(f"kill9: {'PASS' if passed else 'FAIL'}", [
        ("iterations (kill -9 + restart)", len(rows)),
        ("recovered", f"{recovered} ({pct:.1f} %)"),
        ("lost time p50", f"{percentile(lost, 50):.3f} s"),
        ("lost time p90", f"{percentile(lost, 90):.3f} s"),
        ("lost time max", f"{max_lost:.3f} s (limit {args.max_lost_s})"),
        ("lost time min", f"{min(lost, default=float('nan')):.3f} s"),
        ("restart p50 / max", f"{percentile(restarts_s, 50):.2f} / {max(restarts_s, default=0):.2f} s"),
        ("wall time", f"{elapsed:.0f} s"), ("panics in log", panics)])
    for r in [r for r in rows if not r["recovered"]][:5]:
        print(f"  not recovered: {json.dumps(r)}")
    write_result("kill9", {
        "passed": passed, "iterations": len(rows), "recovered": recovered, "recovered_pct": pct,
        "lost_s": {"p50": percentile(lost, 50), "p90": percentile(lost, 90), "max": max_lost},
        "restart_s_p50": percentile(restarts_s, 50), "elapsed_s": round(elapsed, 1),
        "seed": args.seed, "panics": panics, "runs": rows,
        "criterion": f"100 % recovered, max lost <= {args.max_lost_s} s"}, args.out)
    return 0 if passed else 1


if __name__ == "__main__":
    sys.exit(main())
