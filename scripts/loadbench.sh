#!/usr/bin/env bash
# Load benchmark (not in the default test run): N concurrent live trainee
# sessions on loopback, each with a WebSocket client sending input at
# 30 Hz; reports the server's tick lateness p50/p99, CPU and RSS per
# session. Usage: scripts/loadbench.sh [SESSIONS=200] [SECONDS=30] [EXPERT=cnn]
# DRIVECOACH_BIN picks another server binary (to compare two builds side
# by side) and MODEL its model (an older build may not read today's model
# format); the session cap is raised to fit SESSIONS.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
SESSIONS="${1:-200}"
SECONDS_RUN="${2:-30}"
EXPERT="${3:-cnn}"

cargo build --release --bin drivecoach --example loadbench
BIN="${DRIVECOACH_BIN:-target/release/drivecoach}"
DATA="$(mktemp -d)"
OUT="$DATA/server.out"
printf '[limits]\nmax_live_sessions = %d\n' "$((SESSIONS + 16))" >"$DATA/config.toml"
ulimit -n 8192 || true
"$BIN" serve --addr 127.0.0.1:0 --data-dir "$DATA/sessions" --config "$DATA/config.toml" \
  --model "${MODEL:-models/expert.onnx}" \
  --web-dir "$DATA/none" >"$OUT" 2>"${SERVER_LOG:-$DATA/server.log}" &
PID=$!
trap 'kill "$PID" 2>/dev/null || true; wait "$PID" 2>/dev/null || true; rm -rf "$DATA"' EXIT
for _ in $(seq 100); do
  grep -q "listening on" "$OUT" 2>/dev/null && break
  sleep 0.1
done
URL="$(sed -n 's/^listening on //p' "$OUT")"
echo "server $BIN at $URL (pid $PID), $SESSIONS sessions, ${SECONDS_RUN} s, expert $EXPERT"
target/release/examples/loadbench --url "$URL" --pid "$PID" \
  --sessions "$SESSIONS" --seconds "$SECONDS_RUN" --expert "$EXPERT"
