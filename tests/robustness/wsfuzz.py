"""WebSocket fuzz of a live session's `/api/sessions/{id}/ws` at the raw
socket level: a minimal RFC 6455 client (handshake checked, frames encoded
by hand) that can send what a library would refuse to — invalid UTF-8,
unmasked frames, reserved opcodes, RSV bits, bad continuations, long or
fragmented control frames, oversized frames and messages, bad close
frames, JSON-ish garbage — with valid messages interleaved.

Each case opens a new driver connection, starts the session, sends one
case of a randomly drawn class and records what the server did: the code
of its close frame, `eof` (connection dropped without a close frame),
`open` (the connection still answers a ping), or `stalled`. After every
case the process must be alive and `/healthz` 200.

Expected per RFC 6455 §7.4.1 and docs/protocol.md: 1007 for invalid UTF-8
in a text message or close reason, 1002 for protocol errors, 1009 for a
message over the server's 64 KiB hard limit, `open` for frames the
protocol answers with an error frame (binary, garbage, 4–64 KiB)."""

import argparse
import base64
import hashlib
import json
import random
import socket
import struct
import sys
import time
from collections import Counter, defaultdict
from pathlib import Path

from common import OUT_DIR, Server, print_table, write_result

HARD_LIMIT_BYTES = 64 * 1024  # protocol::WS_HARD_LIMIT_BYTES: over it, close 1009
SOFT_LIMIT_BYTES = 4096  # protocol::MAX_WS_MESSAGE_BYTES: over it, error `too_large`
GUID = b"258EAFA5-E914-47DA-95CA-C5AB0DC85B11"
CONT, TEXT, BINARY, CLOSE, PING, PONG = 0x0, 0x1, 0x2, 0x8, 0x9, 0xA
RESERVED_OPCODES = [3, 4, 5, 6, 7, 0xB, 0xC, 0xD, 0xE, 0xF]
INVALID_UTF8 = [b"\xff", b"\xc3\x28", b"\xed\xa0\x80", b"\xf8\x88\x80\x80\x80", b"\xe2\x82", b"\xc0\xaf"]


def frame(opcode: int, payload: bytes, rng: random.Random, fin=True, rsv=0, masked=True) -> bytes:
    """One frame, encoded by hand (so any field can be wrong)."""
    head = bytes([(0x80 if fin else 0) | (rsv << 4) | opcode])
    n = len(payload)
    bit = 0x80 if masked else 0
    if n < 126:
        head += bytes([bit | n])
    elif n < 65536:
        head += bytes([bit | 126]) + struct.pack(">H", n)
    else:
        head += bytes([bit | 127]) + struct.pack(">Q", n)
    if not masked:
        return head + payload
    key = rng.randbytes(4)
    stream = (key * (n // 4 + 1))[:n]
    body = (int.from_bytes(payload, "big") ^ int.from_bytes(stream, "big")).to_bytes(n, "big") if n else b""
    return head + key + body


def text(rng, msg) -> bytes:
    return frame(TEXT, json.dumps(msg).encode(), rng)


def valid_input(rng) -> dict:
    # Throttle 0: the car never leaves the start, so the session never finishes.
    return {"type": "input", "hand_angle_rad": round(rng.uniform(-1, 1), 4), "throttle": 0, "brake": 0}


def garbage(rng) -> bytes:
    choices = [b'{"type": "input", "throttle": NaN}', b'{"type": "input", "hand_angle_rad": 1e400}',
               b'{"type": "warp"}', b'{"type": "input", "throttle": 7}', b'[1, 2, {"a": }',
               b'{"type": "control", "command": "explode"}', b'null', b'{"type": "input", "x": 1}',
               b'{"type": "input", "hand_angle_rad": 0.1, "steer_axis": 0.1}', b'{' * 200]
    if rng.random() < 0.4:
        alphabet = '{}[]":,0123456789.eE-+ntrufalse\\ '
        return "".join(rng.choice(alphabet) for _ in range(rng.randint(1, 300))).encode()
    return rng.choice(choices)


def case_frames(cls: str, rng: random.Random) -> bytes:
    """The bytes of one case of a class (valid messages around the bad one)."""
    pre = text(rng, valid_input(rng)) if rng.random() < 0.5 else b""
    bad_utf8 = b'{"type": "input", "x": "' + rng.choice(INVALID_UTF8) + b'"}'
    if cls == "valid":
        return b"".join(text(rng, valid_input(rng)) for _ in range(rng.randint(1, 5)))
    if cls == "valid_fragmented":
        raw = json.dumps(valid_input(rng)).encode()
        cut = rng.randint(1, len(raw) - 1)
        return (frame(TEXT, raw[:cut], rng, fin=False) + frame(PING, b"mid", rng)
                + frame(CONT, raw[cut:], rng))
    if cls == "garbage_json":
        return pre + b"".join(frame(TEXT, garbage(rng), rng) for _ in range(rng.randint(1, 4)))
    if cls == "binary":
        return pre + frame(BINARY, rng.randbytes(rng.randint(0, 200)), rng)
    if cls == "soft_too_large":
        return pre + frame(TEXT, b" " * rng.randint(SOFT_LIMIT_BYTES + 1, HARD_LIMIT_BYTES - 1) + b"{}", rng)
    if cls == "invalid_utf8":
        return pre + frame(TEXT, bad_utf8, rng)
    if cls == "invalid_utf8_fragmented":
        cut = rng.randint(1, len(bad_utf8) - 1)
        return pre + frame(TEXT, bad_utf8[:cut], rng, fin=False) + frame(CONT, bad_utf8[cut:], rng)
    if cls == "unmasked":
        return pre + frame(TEXT, json.dumps(valid_input(rng)).encode(), rng, masked=False)
    if cls == "reserved_opcode":
        return pre + frame(rng.choice(RESERVED_OPCODES), rng.randbytes(rng.randint(0, 20)), rng)
    if cls == "rsv_bits":
        return pre + frame(TEXT, json.dumps(valid_input(rng)).encode(), rng, rsv=rng.randint(1, 7))
    if cls == "bad_continuation":
        raw = json.dumps(valid_input(rng)).encode()
        if rng.random() < 0.5:  # a continuation with no message started
            return pre + frame(CONT, raw, rng)
        return pre + frame(TEXT, raw[:5], rng, fin=False) + frame(TEXT, raw, rng)  # new message inside one
    if cls == "control_too_long":
        return pre + frame(rng.choice([PING, PONG]), rng.randbytes(rng.randint(126, 300)), rng)
    if cls == "control_fragmented":
        return pre + frame(PING, b"part", rng, fin=False) + frame(CONT, b"rest", rng)
    if cls == "oversized_frame":
        size = HARD_LIMIT_BYTES + rng.randint(1, 16 * 1024)
        return pre + frame(TEXT, b" " * size, rng)
    if cls == "oversized_message":
        parts, left = [], HARD_LIMIT_BYTES + rng.randint(1, 16 * 1024)
        while left > 0:
            n = min(left, rng.randint(1000, 16 * 1024))
            left -= n
            parts.append(frame(TEXT if not parts else CONT, b" " * n, rng, fin=left == 0))
        return pre + b"".join(parts)
    if cls == "close_bad_length":
        return pre + frame(CLOSE, b"\x03", rng)
    if cls == "close_bad_code":
        code = rng.choice([0, 999, 1004, 1005, 1006, 1015, 1016, 2999, 5000, 65535])
        return pre + frame(CLOSE, struct.pack(">H", code), rng)
    if cls == "close_bad_reason_utf8":
        return pre + frame(CLOSE, struct.pack(">H", 1000) + rng.choice(INVALID_UTF8), rng)
    if cls == "close_normal":
        return pre + frame(CLOSE, struct.pack(">H", 1000) + b"bye", rng)
    if cls == "random_bytes":
        return pre + rng.randbytes(rng.randint(1, 64))
    raise ValueError(cls)


EXPECTED = {
    "valid": "open", "valid_fragmented": "open", "garbage_json": "open", "binary": "open",
    "soft_too_large": "open", "invalid_utf8": "1007", "invalid_utf8_fragmented": "1007",
    "unmasked": "1002", "reserved_opcode": "1002", "rsv_bits": "1002", "bad_continuation": "1002",
    "control_too_long": "1002", "control_fragmented": "1002", "oversized_frame": "1009",
    "oversized_message": "1009", "close_bad_length": "1002", "close_bad_code": "1002",
    "close_bad_reason_utf8": "1007", "close_normal": "1000",
    "random_bytes": None,  # anything but a crash
}


class Conn:
    """A raw client connection after a checked upgrade handshake."""

    def __init__(self, host: str, port: int, path: str, rng: random.Random):
        self.sock = socket.create_connection((host, port), timeout=5)
        self.rng, self.buf = rng, b""
        key = base64.b64encode(rng.randbytes(16))
        self.sock.sendall(
            f"GET {path} HTTP/1.1\r\nHost: {host}:{port}\r\nUpgrade: websocket\r\n"
            f"Connection: Upgrade\r\nSec-WebSocket-Key: {key.decode()}\r\n"
            "Sec-WebSocket-Version: 13\r\n\r\n".encode())
        while b"\r\n\r\n" not in self.buf:
            chunk = self.sock.recv(65536)
            if not chunk:
                raise ConnectionError("closed during the handshake")
            self.buf += chunk
        head, self.buf = self.buf.split(b"\r\n\r\n", 1)
        lines = head.decode(errors="replace").split("\r\n")
        self.status = int(lines[0].split()[1])
        headers = {k.strip().lower(): v.strip() for k, _, v in (h.partition(":") for h in lines[1:])}
        accept = base64.b64encode(hashlib.sha1(key + GUID).digest()).decode()
        if self.status == 101 and headers.get("sec-websocket-accept") != accept:
            raise ConnectionError("bad Sec-WebSocket-Accept")

    def send(self, data: bytes) -> None:
        try:
            self.sock.sendall(data)
        except OSError:
            pass  # the server may close before reading all of it; its close frame says why

    def _need(self, n: int, deadline: float) -> bool:
        while len(self.buf) < n:
            left = deadline - time.monotonic()
            if left <= 0:
                return False
            self.sock.settimeout(left)
            try:
                chunk = self.sock.recv(65536)
            except socket.timeout:
                return False
            if not chunk:
                raise EOFError
            self.buf += chunk
        return True

    def read(self, deadline: float):
        """The next server frame (opcode, payload), None at the deadline; EOFError when dropped."""
        if not self._need(2, deadline):
            return None
        n, off = self.buf[1] & 0x7F, 2
        if n == 126:
            if not self._need(4, deadline):
                return None
            n, off = struct.unpack(">H", self.buf[2:4])[0], 4
        elif n == 127:
            if not self._need(10, deadline):
                return None
            n, off = struct.unpack(">Q", self.buf[2:10])[0], 10
        if not self._need(off + n, deadline):
            return None
        opcode, payload = self.buf[0] & 0x0F, self.buf[off:off + n]
        self.buf = self.buf[off + n:]
        return opcode, payload

    def close(self) -> None:
        self.sock.close()


def observe(conn: Conn, expect_open: bool, wait_s: float, errors: Counter) -> tuple[str, str]:
    """What the server does next: ('1002', reason) for a close frame, ('eof', ''),
    ('open', '') when a ping is answered, ('stalled', '') otherwise."""
    token = conn.rng.randbytes(8)
    if expect_open:
        conn.send(frame(PING, token, conn.rng))
    deadline = time.monotonic() + wait_s
    try:
        while (got := conn.read(deadline)) is not None:
            opcode, payload = got
            if opcode == CLOSE:
                code = str(struct.unpack(">H", payload[:2])[0]) if len(payload) >= 2 else "no-code"
                conn.send(frame(CLOSE, payload[:2], conn.rng))
                return code, payload[2:].decode(errors="replace")[:120]
            if opcode == PONG and payload == token:
                return "open", ""
            if opcode == TEXT:
                try:
                    msg = json.loads(payload)
                except ValueError:
                    msg = {"type": "error", "code": "(server sent non-JSON text)"}
                if msg.get("type") == "error":
                    errors[msg.get("code")] += 1
    except (EOFError, OSError):
        return "eof", ""
    return "stalled", ""


def connect(server: Server, sid: str, rng, stats: Counter) -> Conn | None:
    """A driver connection; retries while the last one still holds the seat."""
    host, port = server.hostport()
    for _ in range(40):
        conn = Conn(host, port, f"/api/sessions/{sid}/ws", rng)
        stats[f"upgrade {conn.status}"] += 1
        if conn.status == 101:
            return conn
        conn.close()
        if conn.status != 409:
            return None
        time.sleep(0.05)
    return None


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--cases", type=int, default=300)
    p.add_argument("--max-seconds", type=float, default=120, help="stop drawing cases after this")
    p.add_argument("--wait-s", type=float, default=1.0, help="how long to wait for the server's answer")
    p.add_argument("--sessions", type=int, default=4, help="live sessions the cases take turns on")
    p.add_argument("--classes", default=",".join(EXPECTED), help="comma-separated case classes")
    p.add_argument("--out", type=Path, default=OUT_DIR)
    args = p.parse_args()

    rng = random.Random(args.seed)
    classes = args.classes.split(",")
    server = Server(log_name="server-wsfuzz").start()
    # Cases take turns over a few sessions: a closed driver's seat is freed a little later.
    sids = [server.create_session() for _ in range(args.sessions)]
    seen: dict[str, Counter] = defaultdict(Counter)
    reasons: dict[str, dict] = defaultdict(dict)
    errors: dict[str, Counter] = defaultdict(Counter)
    stats, health_failures, cases = Counter(), 0, 0
    t0 = time.monotonic()
    while cases < args.cases and time.monotonic() - t0 < args.max_seconds and server.alive():
        cls, slot = rng.choice(classes), cases % len(sids)
        conn = connect(server, sids[slot], rng, stats)
        if conn is None:  # the session is over (or refused): fuzz a fresh one
            sids[slot] = server.create_session()
            continue
        cases += 1
        deadline = time.monotonic() + 5
        for _ in range(2):  # hello: status, meta
            conn.read(deadline)
        conn.send(text(rng, {"type": "control", "command": "start"}))
        conn.send(case_frames(cls, rng))
        outcome, reason = observe(conn, EXPECTED[cls] == "open", args.wait_s, errors[cls])
        if outcome == "open":
            conn.send(frame(CLOSE, struct.pack(">H", 1000), rng))
            observe(conn, False, args.wait_s, Counter())
        conn.close()
        seen[cls][outcome] += 1
        reasons[cls].setdefault(outcome, reason)
        status, _ = server.http("GET", "/healthz") if server.alive() else (0, b"")
        stats[f"healthz {status}"] += 1
        health_failures += status != 200
    elapsed = time.monotonic() - t0
    alive = server.alive()
    five_xx = sum(n for k, n in stats.items() if k.split()[-1].startswith("5"))
    panics = server.panics()
    server.cleanup()

    rows, wrong = [("class", "cases", "expected", "seen (outcome x count)", "ok")], {}
    for cls in sorted(seen):
        exp, got = EXPECTED[cls], seen[cls]
        ok = sum(got.values()) if exp is None else got.get(exp, 0)
        if ok < sum(got.values()):
            wrong[cls] = {"expected": exp, "seen": dict(got), "reasons": reasons[cls]}
        shown = ", ".join(f"{o} x{n}" for o, n in got.most_common())
        rows.append((cls, sum(got.values()), exp or "any", shown, ok))
    print_table(f"wsfuzz: {cases} cases in {elapsed:.0f} s, seed {args.seed}", rows)
    print_table("server", [("alive at the end", alive), ("healthz not 200", health_failures),
                           ("5xx answers", five_xx), ("panics in log", panics),
                           *sorted(stats.items())])
    for cls, w in sorted(wrong.items()):
        print(f"  wrong: {cls}: expected {w['expected']}, reasons {w['reasons']}")
    passed = alive and health_failures == 0 and five_xx == 0 and panics == 0 and not wrong
    write_result("wsfuzz", {
        "passed": passed, "seed": args.seed, "cases": cases, "elapsed_s": round(elapsed, 1),
        "alive": alive, "healthz_failures": health_failures, "five_xx": five_xx, "panics": panics,
        "outcomes": {c: dict(v) for c, v in seen.items()}, "expected": EXPECTED,
        "reasons": reasons, "error_frames": {c: dict(v) for c, v in errors.items() if v},
        "wrong": wrong, "http": dict(stats),
        "criterion": "server alive, /healthz 200 after every case, no 5xx, no panic, "
                     "every case closed with its RFC 6455 code (or kept open)"}, args.out)
    return 0 if passed else 1


if __name__ == "__main__":
    sys.exit(main())
