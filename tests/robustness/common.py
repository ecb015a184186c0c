"""Shared pieces of the robustness suites: start and stop the real
`drivecoach serve` on a free loopback port (local mode unless a config
says otherwise), plain HTTP calls (stdlib),
the server's resident memory from /proc, and the result file and table
every suite writes. Nothing here decides whether a suite passed."""

import json
import math
import os
import shutil
import signal
import subprocess
import tempfile
import time
import urllib.error
import urllib.request
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
OUT_DIR = ROOT / "out" / "robustness"
TICK_HZ = 30

INSTRUCTOR_TOKEN = "robustness-instructor-0123456789"
TRAINEE_TOKEN = "robustness-trainee-tom-0123456789"
LOCAL_CONFIG = '[auth]\nmode = "local"\n'
TOKENS_CONFIG = f"""[auth]
mode = "tokens"
[[auth.tokens]]
token = "{INSTRUCTOR_TOKEN}"
role = "instructor"
name = "ines"
[[auth.tokens]]
token = "{TRAINEE_TOKEN}"
role = "trainee"
name = "tom"
"""


def binary() -> str:
    """The server binary: DRIVECOACH_BIN, else the release build."""
    path = os.environ.get("DRIVECOACH_BIN", str(ROOT / "target" / "release" / "drivecoach"))
    if not os.path.exists(path):
        raise SystemExit(f"drivecoach binary not found at {path}; set DRIVECOACH_BIN or build it")
    return path


class Server:
    """One `drivecoach serve` process on 127.0.0.1:0 with its own data dir
    (kept across restarts, so a restart sees what the last run left)."""

    def __init__(self, config_text: str = LOCAL_CONFIG, data_dir: Path | None = None, log_name="server"):
        self.tmp = Path(tempfile.mkdtemp(prefix="dc-robustness-"))
        self.data_dir = data_dir or self.tmp / "data"
        self.config = self.tmp / "server.toml"
        self.config.write_text(config_text)
        self.log = self.tmp / f"{log_name}.log"
        self.proc: subprocess.Popen | None = None
        self.url = ""

    def start(self, timeout_s: float = 30.0) -> "Server":
        with open(self.log, "ab") as log:
            self.proc = subprocess.Popen(
                [binary(), "serve", "--addr", "127.0.0.1:0", "--data-dir", str(self.data_dir),
                 "--config", str(self.config), "--web-dir", str(self.tmp / "no-web")],
                cwd=ROOT, stdout=subprocess.PIPE, stderr=log, text=True)
        line = self.proc.stdout.readline()
        if not line.startswith("listening on http://"):
            raise RuntimeError(f"server did not start: {line!r}; log in {self.log}")
        self.url = line.split("listening on ", 1)[1].strip()
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if self.healthy():
                return self
            time.sleep(0.02)
        raise RuntimeError("server did not become healthy")

    def stop(self, timeout_s: float = 30.0) -> None:
        """SIGTERM (a graceful shutdown), SIGKILL if it hangs."""
        if self.proc and self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout=timeout_s)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()

    def cleanup(self) -> None:
        """Stop the server and delete its data dir and log."""
        self.stop()
        shutil.rmtree(self.tmp, ignore_errors=True)

    @property
    def pid(self) -> int:
        return self.proc.pid

    def alive(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def healthy(self) -> bool:
        try:
            return self.http("GET", "/healthz")[0] == 200
        except OSError:
            return False

    def hostport(self) -> tuple[str, int]:
        host, port = self.url.removeprefix("http://").rsplit(":", 1)
        return host, int(port)

    def http(self, method: str, path: str, body=None, timeout_s: float = 30.0) -> tuple[int, bytes]:
        data = json.dumps(body).encode() if body is not None else None
        req = urllib.request.Request(self.url + path, data=data, method=method)
        if data is not None:
            req.add_header("Content-Type", "application/json")
        try:
            with urllib.request.urlopen(req, timeout=timeout_s) as r:
                return r.status, r.read()
        except urllib.error.HTTPError as e:
            return e.code, e.read()

    def json(self, method: str, path: str, body=None):
        status, raw = self.http(method, path, body)
        try:
            return status, json.loads(raw) if raw else None
        except ValueError:
            return status, raw.decode(errors="replace")

    def create_session(self, expert: str = "d1") -> str:
        """A live trainee session on pedals; returns its id."""
        body = {"mode": "trainee", "expert": expert, "speed": {"kind": "pedals"}}
        status, created = self.json("POST", "/api/sessions", body)
        if status != 201:
            raise RuntimeError(f"POST /api/sessions -> {status}: {created}")
        return created["id"]

    def ws_url(self, sid: str) -> str:
        return self.url.replace("http://", "ws://") + f"/api/sessions/{sid}/ws"

    def panics(self) -> int:
        """Lines of the server's log that report a panic."""
        try:
            return sum("panicked" in line for line in self.log.read_text(errors="replace").splitlines())
        except OSError:
            return 0


def rss_bytes(pid: int) -> int:
    """VmRSS of a process, bytes (0 if it is gone)."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) * 1024
    except OSError:
        pass
    return 0


def cpu_seconds(pid: int) -> float:
    """User + system CPU time a process has used, seconds."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return 0.0


def mib(n_bytes: float) -> str:
    return f"{n_bytes / 2**20:.1f} MiB"


def percentile(values: list[float], q: float) -> float:
    """Nearest-rank percentile (q in [0, 100]); NaN for no values."""
    if not values:
        return float("nan")
    ordered = sorted(values)
    rank = max(1, min(len(ordered), math.ceil(q / 100 * len(ordered))))
    return ordered[rank - 1]


def print_table(title: str, rows: list[tuple]) -> None:
    """A two-or-more column table, first column left-aligned."""
    print(f"\n== {title}")
    cells = [[str(c) for c in row] for row in rows]
    widths = [max(len(r[i]) for r in cells if i < len(r)) for i in range(max(map(len, cells)))]
    for r in cells:
        print("  " + "  ".join(c.ljust(widths[i]) if i == 0 else c.rjust(widths[i]) for i, c in enumerate(r)))


def write_result(name: str, result: dict, out_dir: Path = OUT_DIR) -> Path:
    """Write out/robustness/<name>.json and say where."""
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / f"{name}.json"
    path.write_text(json.dumps(result, indent=2, sort_keys=True) + "\n")
    verdict = "PASS" if result.get("passed") else "FAIL"
    shown = path.relative_to(ROOT) if path.is_relative_to(ROOT) else path
    print(f"\n{name}: {verdict} ({result.get('criterion', '')}); result in {shown}")
    return path
