"""API fuzz: the schemathesis CLI against the server's own OpenAPI document
(`GET /api/openapi.json`), with every check on, in local mode and in token
mode (one run as the instructor, one as the trainee, each with its
`Authorization: Bearer` header), time-bounded.

Per mode it reports the test cases run, the 5xx answers, the failures of
each check (grouped by check and operation, one reproducing request each)
and the server's resident memory: idle before, at the end of the load, and
every 5 s for 60 s after it. The next mode's load runs while the last one's
memory is being watched (two servers, so the figures do not mix).

Criterion: no 5xx, no failure of the conformance checks (the responses'
status codes, content types, schemas and headers, and invalid requests
refused), and the RSS at the end of the watch within `--rss-ratio` (2) of
the idle RSS. Schema-valid requests the server refuses are reported;
`--strict` counts them too.

The file is not named schemathesis.py, which would shadow the package."""

import argparse
import base64
import json
import subprocess
import sys
import threading
import time
from collections import Counter
from pathlib import Path

from common import (INSTRUCTOR_TOKEN, LOCAL_CONFIG, OUT_DIR, TOKENS_CONFIG, TRAINEE_TOKEN, Server,
                    mib, print_table, rss_bytes, write_result)

ST = Path(sys.executable).with_name("schemathesis")
# Reported, not counted without --strict: schema-valid requests the server
# refuses. What is left of them are rules JSON Schema cannot say (an inline
# course's geometry, a profile's times and speeds of equal length) and the
# WebSocket route, which a plain HTTP request can only get its documented
# 426 from; docs/robustness.md lists them.
REPORTED_ONLY = {"positive_data_acceptance"}
IDLE_SETTLE_S = 3.0
MAX_DISTINCT = 8  # distinct answers kept per failure group, each with its request


def run_schemathesis(server: Server, seconds: float, token: str | None, report_dir: Path,
                     args) -> Path:
    """One time-bounded schemathesis run; returns its NDJSON event file. It runs
    in its report dir, where it keeps its cache of failures to replay first."""
    report_dir = report_dir.resolve()
    report_dir.mkdir(parents=True, exist_ok=True)
    ndjson = report_dir / "events.ndjson"
    cmd = [str(ST), "run", server.url + "/api/openapi.json", "--checks", "all",
           "--max-time", str(max(1, round(seconds))), "--seed", str(args.seed),
           "--workers", str(args.workers), "--request-timeout", "35",
           "--report", "ndjson,json", "--report-dir", str(report_dir),
           "--report-ndjson-path", str(ndjson), "--report-json-path", str(report_dir / "run.json"),
           "--warnings", "off", "--output-sanitize", "false"]
    if token:
        cmd += ["--header", f"Authorization: Bearer {token}"]
    with open(report_dir / "stdout.txt", "w") as out:
        subprocess.run(cmd, cwd=report_dir, stdout=out, stderr=subprocess.STDOUT, timeout=seconds + 300)
    return ndjson


def decode(body) -> str:
    if isinstance(body, dict) and "$base64" in body:
        return base64.b64decode(body["$base64"]).decode(errors="replace")
    if isinstance(body, dict) and "string" in body:
        return body["string"]
    return "" if body is None else str(body)


def curl(request: dict) -> str:
    """A curl line reproducing a recorded request (the token left as $TOKEN)."""
    parts = ["curl", "-X", request["method"]]
    for name, values in (request.get("headers") or {}).items():
        for v in values if isinstance(values, list) else [values]:
            if name.lower() == "authorization":
                v = "Bearer $TOKEN"
            elif name.lower() in ("user-agent", "accept-encoding", "accept", "connection",
                                  "content-length", "x-schemathesis-testcaseid"):
                continue
            parts += ["-H", f"'{name}: {v}'"]
    body = decode(request.get("body"))
    if body:
        parts += ["-d", "'" + body.replace("'", "'\\''") + "'"]
    parts.append("'" + request["uri"] + "'")
    return " ".join(parts)


def analyse(ndjson: Path) -> dict:
    """Cases, 5xx answers and check failures from one run's event file."""
    cases, five_xx, failures = 0, 0, Counter()
    groups: dict[tuple[str, str, str], dict] = {}
    for line in ndjson.read_text().splitlines():
        event = json.loads(line).get("ScenarioFinished")
        if not event:
            continue
        rec = event["recorder"]
        cases += len(rec.get("cases", {}))
        for case_id, inter in (rec.get("interactions") or {}).items():
            resp = inter.get("response") or {}
            if resp.get("status_code", 0) >= 500:
                five_xx += 1
        for case_id, checks in (rec.get("checks") or {}).items():
            inter = (rec.get("interactions") or {}).get(case_id) or {}
            for check in checks:
                if check.get("status") != "failure":
                    continue
                failures[check["name"]] += 1
                info = (check.get("failure_info") or {}).get("failure") or {}
                req = inter.get("request") or {}
                op = info.get("operation") or rec.get("label", "?")
                key = (check["name"], op, info.get("title", ""))
                group = groups.setdefault(key, {"check": key[0], "operation": key[1],
                                                "title": key[2], "count": 0})
                group["count"] += 1
                resp = inter.get("response") or {}
                answer = f"{resp.get('status_code')} {decode(resp.get('content'))[:160]}"
                distinct = group.setdefault("distinct_answers", {})
                if req and answer not in distinct and len(distinct) < MAX_DISTINCT:
                    distinct[answer] = curl(req)  # one reproducing request per distinct answer
                if "example" not in group and req:
                    group["example"] = {
                        "curl": curl(req), "status": resp.get("status_code"),
                        "response": decode(resp.get("content"))[:300],
                        "message": (info.get("message") or "")[:300]}
    return {"cases": cases, "five_xx": five_xx, "failures_by_check": dict(failures),
            "failure_groups": sorted(groups.values(), key=lambda g: (g["check"], g["operation"]))}


def watch_rss(server: Server, seconds: float, every_s: float, samples: list) -> None:
    t0 = time.monotonic()
    for k in range(int(seconds / every_s) + 1):
        time.sleep(max(0.0, t0 + k * every_s - time.monotonic()))
        samples.append({"t_s": round(time.monotonic() - t0, 1), "rss_bytes": rss_bytes(server.pid),
                        "healthy": server.healthy()})


def run_mode(mode: str, args, watchers: list) -> dict:
    """Load one mode's server; leaves a thread watching its memory afterwards."""
    server = Server(LOCAL_CONFIG if mode == "local" else TOKENS_CONFIG, log_name=f"server-{mode}")
    server.start()
    time.sleep(IDLE_SETTLE_S)
    idle = rss_bytes(server.pid)
    runs = [("local", None)] if mode == "local" else [("instructor", INSTRUCTOR_TOKEN),
                                                      ("trainee", TRAINEE_TOKEN)]
    parts = []
    for role, token in runs:
        print(f"[{mode}/{role}] schemathesis for {args.seconds / len(runs):.0f} s ...", flush=True)
        ndjson = run_schemathesis(server, args.seconds / len(runs), token,
                                  args.out / "schemathesis" / mode / role, args)
        parts.append({"role": role, **analyse(ndjson)})
    result = {"mode": mode, "idle_rss_bytes": idle, "load_end_rss_bytes": rss_bytes(server.pid),
              "runs": parts, "after": [], "server": server}
    thread = threading.Thread(target=watch_rss, args=(server, args.watch_s, args.every_s,
                                                      result["after"]))
    thread.start()
    watchers.append(thread)
    return result


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seconds", type=float, default=120, help="load per mode, s (split across roles)")
    p.add_argument("--modes", default="local,tokens", help="comma-separated: local, tokens")
    p.add_argument("--workers", type=int, default=1, help="schemathesis workers")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--watch-s", type=float, default=60, help="how long RSS is watched after the load")
    p.add_argument("--every-s", type=float, default=5, help="RSS sampling period after the load")
    p.add_argument("--rss-ratio", type=float, default=2.0, help="allowed RSS after the watch / idle")
    p.add_argument("--out", type=Path, default=OUT_DIR)
    p.add_argument("--strict", action="store_true",
                   help="also fail on schema-valid requests the server refuses")
    args = p.parse_args()

    watchers: list[threading.Thread] = []
    modes = [run_mode(m, args, watchers) for m in args.modes.split(",")]
    for t in watchers:
        t.join()
    passed = True
    for m in modes:
        server = m.pop("server")
        m["alive_after"] = server.alive()
        m["panics"] = server.panics()
        server.cleanup()
        idle, after = m["idle_rss_bytes"], m["after"]
        m["settled_rss_bytes"] = after[-1]["rss_bytes"] if after else 0
        m["max_rss_after_bytes"] = max((s["rss_bytes"] for s in after), default=0)
        m["settled_ratio"] = m["settled_rss_bytes"] / idle if idle else float("inf")
        m["cases"] = sum(r["cases"] for r in m["runs"])
        m["five_xx"] = sum(r["five_xx"] for r in m["runs"])
        by_check = Counter()
        for r in m["runs"]:
            by_check.update(r["failures_by_check"])
        m["failures_by_check"] = dict(by_check)
        counted = {c: n for c, n in by_check.items() if args.strict or c not in REPORTED_ONLY}
        m["counted_failures"] = counted
        m["passed"] = (m["five_xx"] == 0 and not counted and m["alive_after"]
                       and m["settled_ratio"] <= args.rss_ratio)
        passed &= m["passed"]
        rows = [("cases run", m["cases"]), ("5xx answers", m["five_xx"])]
        rows += [(f"failures: {c}", n) for c, n in sorted(by_check.items())]
        rows += [("RSS idle", mib(idle)), ("RSS at end of load", mib(m["load_end_rss_bytes"]))]
        rows += [(f"RSS +{s['t_s']:.0f} s", mib(s["rss_bytes"])) for s in after]
        rows += [(f"RSS after {args.watch_s:.0f} s / idle", f"{m['settled_ratio']:.2f}"),
                 ("server alive, panics", f"{m['alive_after']}, {m['panics']}")]
        print_table(f"schemathesis, {m['mode']} mode: {'PASS' if m['passed'] else 'FAIL'}", rows)
        for r in m["runs"]:
            for g in r["failure_groups"]:
                ex = g.get("example", {})
                print(f"  [{r['role']}] {g['check']} x{g['count']} {g['operation']}: {g['title']}"
                      f"\n      -> {ex.get('status')} {ex.get('response', '')[:120]}"
                      f"\n      {ex.get('curl', '')[:400]}")
    write_result("schemathesis", {
        "passed": passed, "modes": modes, "seconds_per_mode": args.seconds, "seed": args.seed,
        "criterion": f"0 x 5xx, 0 failures of the conformance checks"
                     f"{' and of every other check' if args.strict else ''}, RSS "
                     f"{args.watch_s:.0f} s after load <= {args.rss_ratio} x idle"}, args.out)
    return 0 if passed else 1


if __name__ == "__main__":
    sys.exit(main())
