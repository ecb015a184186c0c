"""Soak: N live trainee sessions driven over WebSocket at 30 Hz for M
minutes by one asyncio process (the `websockets` package), as the web app
drives them: input messages every tick, a `reset` and `start` every 12 s
lap (so no session reaches the finish line). The server's RSS is sampled
every 10 s.

Reports the RSS once all sessions are connected and running, at the end,
and the memory growth: the least-squares slope of RSS over time after a
30 s warm-up, divided by the sessions, in bytes per session-minute. Also
reports whether the client kept up (its achieved send rate), the frames it
received and the CPU both sides used.

Criterion: growth below `--max-growth` (1024) bytes/(session·minute),
every session alive to the end, and the client within 5 % of 30 Hz."""

import argparse
import asyncio
import json
import math
import sys
import time
from pathlib import Path

from websockets.asyncio.client import connect

from common import OUT_DIR, TICK_HZ, Server, cpu_seconds, mib, print_table, rss_bytes, write_result

LAP_TICKS = 12 * TICK_HZ  # a reset every 12 s: well before the slalom's finish at this speed
MIN_SEND_RATIO = 0.95


def slope_per_minute(points: list[tuple[float, float]]) -> float:
    """Least-squares slope of (t_s, value) points, per minute."""
    n = len(points)
    if n < 2:
        return float("nan")
    mt = sum(t for t, _ in points) / n
    mv = sum(v for _, v in points) / n
    den = sum((t - mt) ** 2 for t, _ in points)
    return 60 * sum((t - mt) * (v - mv) for t, v in points) / den if den else float("nan")


class Client:
    """One driver: sends input on the 30 Hz grid, counts what comes back."""

    def __init__(self, server: Server, sid: str, index: int):
        self.url, self.index = server.ws_url(sid), index
        self.sent = self.frames = self.errors = 0
        self.closed: str | None = None

    async def run(self, ready: asyncio.Event, stop_at: list[float]) -> None:
        try:
            async with connect(self.url, max_queue=None) as ws:
                await ws.recv()  # status "connected" (a meta frame follows in newer builds)
                await ws.send(json.dumps({"type": "control", "command": "start"}))
                reader = asyncio.create_task(self.read(ws))
                ready.set()
                await self.drive(ws, stop_at)
                reader.cancel()
        except Exception as e:  # noqa: BLE001 — any way a session dies is a finding
            self.closed = f"{type(e).__name__}: {e}"
        finally:
            ready.set()

    async def drive(self, ws, stop_at: list[float]) -> None:
        t0, k = time.monotonic(), 0
        while time.monotonic() < stop_at[0]:
            if k and k % LAP_TICKS == 0:
                await ws.send('{"type":"control","command":"reset"}')
                await ws.send('{"type":"control","command":"start"}')
            angle = 0.1 * math.sin(2 * math.pi * (k + self.index) / 60)
            await ws.send(f'{{"type":"input","hand_angle_rad":{angle:.5f},"throttle":0.3,"brake":0}}')
            self.sent += 1
            k += 1
            await asyncio.sleep(max(0.0, t0 + k / TICK_HZ - time.monotonic()))

    async def read(self, ws) -> None:
        async for raw in ws:
            kind = json.loads(raw).get("type")
            self.frames += kind == "state"
            self.errors += kind == "error"
        self.closed = f"closed by the server: {ws.close_code} {ws.close_reason}"


async def soak(server: Server, args) -> dict:
    sids = [server.create_session(expert=args.expert) for _ in range(args.sessions)]
    clients = [Client(server, sid, i) for i, sid in enumerate(sids)]
    stop_at = [float("inf")]
    readies = [asyncio.Event() for _ in clients]
    tasks = [asyncio.create_task(c.run(r, stop_at)) for c, r in zip(clients, readies)]
    try:
        await asyncio.wait_for(asyncio.gather(*(r.wait() for r in readies)), 60)
    except asyncio.TimeoutError:
        raise SystemExit(f"only {sum(r.is_set() for r in readies)} of {len(readies)} sessions "
                         "were connected and started within 60 s") from None
    t0 = time.monotonic()
    stop_at[0] = t0 + args.minutes * 60
    cpu0_server, cpu0_client = cpu_seconds(server.pid), time.process_time()
    samples, k = [], 0
    while True:
        now = time.monotonic()
        samples.append((round(now - t0, 2), rss_bytes(server.pid)))
        print(f"  t={now - t0:5.0f} s  RSS {mib(samples[-1][1])}  sent {sum(c.sent for c in clients)}",
              flush=True)
        if now >= stop_at[0]:
            break
        k += 1
        await asyncio.sleep(max(0.0, min(t0 + k * args.sample_s, stop_at[0]) - time.monotonic()))
    await asyncio.gather(*tasks)
    elapsed = time.monotonic() - t0
    return {"clients": clients, "samples": samples, "elapsed_s": elapsed,
            "server_cpu_s": cpu_seconds(server.pid) - cpu0_server,
            "client_cpu_s": time.process_time() - cpu0_client}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--sessions", type=int, default=40)
    p.add_argument("--minutes", type=float, default=5)
    p.add_argument("--sample-s", type=float, default=10, help="RSS sampling period")
    p.add_argument("--warmup-s", type=float, default=30, help="left out of the fit")
    p.add_argument("--expert", default="cnn", help="cnn or d1..d4")
    p.add_argument("--max-growth", type=float, default=1024, help="bytes/(session*minute)")
    p.add_argument("--name", default="soak", help="result file name (out/robustness/NAME.json)")
    p.add_argument("--out", type=Path, default=OUT_DIR)
    args = p.parse_args()

    server = Server(f"[limits]\nmax_live_sessions = {args.sessions + 16}\n", log_name="server-soak").start()
    print(f"soak: {args.sessions} sessions x {args.minutes} min at {TICK_HZ} Hz (expert {args.expert})")
    try:
        r = asyncio.run(soak(server, args))
    finally:
        panics = server.panics()
        server.cleanup()
    clients, samples, elapsed = r["clients"], r["samples"], r["elapsed_s"]
    fit = [(t, v) for t, v in samples if t >= args.warmup_s]
    slope = slope_per_minute(fit)
    growth = slope / args.sessions
    send_hz = sum(c.sent for c in clients) / (len(clients) * elapsed)
    frame_hz = sum(c.frames for c in clients) / (len(clients) * elapsed)
    dead = [f"session {c.index}: {c.closed}" for c in clients if c.closed]
    passed = (math.isfinite(growth) and growth < args.max_growth and not dead and panics == 0
              and send_hz >= MIN_SEND_RATIO * TICK_HZ)
    print_table(f"soak: {'PASS' if passed else 'FAIL'}", [
        ("sessions x minutes", f"{args.sessions} x {elapsed / 60:.2f}"),
        ("RSS at start (all connected)", mib(samples[0][1])),
        ("RSS at end", mib(samples[-1][1])),
        (f"RSS slope after {args.warmup_s:.0f} s", f"{slope / 1024:.1f} KiB/min"),
        ("growth per session-minute", f"{growth:.0f} B (limit {args.max_growth:.0f})"),
        ("client send rate per session", f"{send_hz:.2f} Hz"),
        ("state frames received per session", f"{frame_hz:.2f} Hz"),
        ("error frames received", sum(c.errors for c in clients)),
        ("server CPU", f"{100 * r['server_cpu_s'] / elapsed:.1f} % of a core"),
        ("client CPU", f"{100 * r['client_cpu_s'] / elapsed:.1f} % of a core"),
        ("sessions that died", len(dead)), ("panics in log", panics)])
    for d in dead[:5]:
        print("  " + d)
    write_result(args.name, {
        "passed": passed, "sessions": args.sessions, "minutes": args.minutes, "expert": args.expert,
        "elapsed_s": round(elapsed, 1), "rss_samples": samples,
        "rss_start_bytes": samples[0][1], "rss_end_bytes": samples[-1][1],
        "slope_bytes_per_min": slope, "growth_bytes_per_session_minute": growth,
        "client_send_hz": send_hz, "state_frames_hz": frame_hz,
        "server_cpu_fraction": r["server_cpu_s"] / elapsed, "client_cpu_fraction": r["client_cpu_s"] / elapsed,
        "dead_sessions": dead, "panics": panics,
        "criterion": f"growth < {args.max_growth:.0f} B/(session*min) after {args.warmup_s:.0f} s, "
                     f"no session lost, client >= {MIN_SEND_RATIO * TICK_HZ:.1f} Hz"}, args.out)
    return 0 if passed else 1


if __name__ == "__main__":
    sys.exit(main())
