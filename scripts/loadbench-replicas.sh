#!/usr/bin/env bash
# Load benchmark of the scaled-out setup (not in the default test run),
# side by side in one run: SESSIONS live trainee sessions (each a
# WebSocket client sending input at 30 Hz) on one replica with the
# embedded defaults (SQLite index, recordings in its data dir), then the
# same SESSIONS spread over two replicas sharing a PostgreSQL index
# (Debian's server, in a throwaway cluster by pg_virtualenv) and an
# S3-compatible store (moto's standalone server from the test venv), all
# on this machine. Prints each setup's tick lateness p50/p99, CPU and RSS
# per session (summed over the replicas), and the recordings that reached
# the store. Usage: scripts/loadbench-replicas.sh [SESSIONS=200] [SECONDS=30] [EXPERT=cnn]
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
if [ -z "${PGHOST:-}" ]; then
  exec pg_virtualenv "$0" "$@"
fi
SESSIONS="${1:-200}"
SECONDS_RUN="${2:-30}"
EXPERT="${3:-cnn}"
PY=.venv/bin/python
[ -x .venv/bin/moto_server ] || { echo "no .venv/bin/moto_server: run scripts/test.sh once" >&2; exit 1; }

cargo build --release --bin drivecoach --example loadbench
BIN=target/release/drivecoach
WORK="$(mktemp -d)"
PIDS=()
cleanup() {
  for p in "${PIDS[@]}"; do kill "$p" 2>/dev/null || true; done
  wait 2>/dev/null || true
  rm -rf "$WORK"
}
trap cleanup EXIT
ulimit -n 8192 || true
printf '[limits]\nmax_live_sessions = %d\n' "$((SESSIONS + 16))" >"$WORK/config.toml"

# serve NAME ARGS...: start a server, wait for its address; sets URL and PID.
serve() {
  local name="$1"
  shift
  "$BIN" serve --addr 127.0.0.1:0 --config "$WORK/config.toml" --model models/expert.onnx \
    --web-dir "$WORK/none" "$@" >"$WORK/$name.out" 2>"$WORK/$name.log" &
  PID=$!
  PIDS+=("$PID")
  for _ in $(seq 200); do
    grep -q "listening on" "$WORK/$name.out" 2>/dev/null && break
    sleep 0.1
  done
  URL="$(sed -n 's/^listening on //p' "$WORK/$name.out")"
  [ -n "$URL" ] || { cat "$WORK/$name.log" >&2; exit 1; }
}

echo "== one replica: SQLite index, recordings in its data dir"
serve single --data-dir "$WORK/single"
target/release/examples/loadbench --url "$URL" --pid "$PID" \
  --sessions "$SESSIONS" --seconds "$SECONDS_RUN" --expert "$EXPERT"
kill "$PID"
wait "$PID" 2>/dev/null || true

echo "== two replicas: PostgreSQL index, S3-compatible store (moto), $((SESSIONS / 2)) + $((SESSIONS - SESSIONS / 2)) sessions"
MOTO_PORT="$($PY -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])')"
.venv/bin/moto_server -H 127.0.0.1 -p "$MOTO_PORT" >"$WORK/moto.log" 2>&1 &
PIDS+=("$!")
export AWS_ENDPOINT_URL="http://127.0.0.1:$MOTO_PORT" AWS_ALLOW_HTTP=true AWS_REGION=us-east-1 \
  AWS_ACCESS_KEY_ID=bench AWS_SECRET_ACCESS_KEY=bench-secret
$PY - <<'PY'
import os, time, boto3
s3 = boto3.client("s3", endpoint_url=os.environ["AWS_ENDPOINT_URL"], region_name="us-east-1")
for _ in range(100):
    try:
        s3.create_bucket(Bucket="bench")
        break
    except Exception:
        time.sleep(0.1)
PY
DB="drivecoach_bench_$$"
createdb "$DB"
INDEX="postgres://${PGUSER}:${PGPASSWORD}@${PGHOST}:${PGPORT}/$DB"
serve a --data-dir "$WORK/a" --index "$INDEX" --store s3://bench/recordings --replica a
URL_A="$URL" PID_A="$PID"
serve b --data-dir "$WORK/b" --index "$INDEX" --store s3://bench/recordings --replica b
URL_B="$URL" PID_B="$PID"
target/release/examples/loadbench --url "$URL_A,$URL_B" --pid "$PID_A,$PID_B" \
  --sessions "$SESSIONS" --seconds "$SECONDS_RUN" --expert "$EXPERT"
# The sessions end when their clients finish; their recordings upload.
sleep 3
$PY - <<PY
import os, boto3
s3 = boto3.client("s3", endpoint_url=os.environ["AWS_ENDPOINT_URL"], region_name="us-east-1")
keys = [o for p in s3.get_paginator("list_objects_v2").paginate(Bucket="bench") for o in p.get("Contents", [])]
print(f"recordings in the store: {len(keys)} of $SESSIONS, {sum(o['Size'] for o in keys) / 1048576:.1f} MiB")
PY
