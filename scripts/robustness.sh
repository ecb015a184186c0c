#!/usr/bin/env bash
# Robustness suites (not part of scripts/test.sh): API fuzz (schemathesis,
# local and token mode), raw WebSocket fuzz, soak (memory growth of live
# sessions) and kill -9 recovery; see docs/robustness.md. Exits non-zero
# if any suite fails its criterion. Results: out/robustness/*.json.
#
# DRIVECOACH_BIN picks the server binary; unset, the release build is made
# and used. About 11 minutes with the defaults on two cores: the API fuzz
# runs alone (it keeps a core busy), then the soak runs beside the
# WebSocket fuzz and the kill -9 loop, each suite on its own server.
# SOAK_MINUTES (5), SOAK_SESSIONS (40), ST_SECONDS (120 per mode),
# WSFUZZ_CASES (300) and KILL9_ITERATIONS (100) change the sizes.
set -uo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

if [ -z "${DRIVECOACH_BIN:-}" ]; then
  cargo build --release --bin drivecoach || exit 1
  DRIVECOACH_BIN="$PWD/target/release/drivecoach"
fi
export DRIVECOACH_BIN
if [ ! -x .venv/bin/python ]; then
  python3 -m venv .venv || exit 1
fi
.venv/bin/pip install -q --disable-pip-version-check -r tests/robustness/requirements.txt || exit 1

PY=.venv/bin/python
SUITES=tests/robustness
LOGS=out/robustness/logs
mkdir -p "$LOGS"
ulimit -n 8192 2>/dev/null || true
echo "robustness suites against $DRIVECOACH_BIN (logs in $LOGS)"
start=$(date +%s)

$PY $SUITES/schemathesis_run.py --seconds "${ST_SECONDS:-120}" 2>&1 | tee "$LOGS/schemathesis.log"
st=${PIPESTATUS[0]}

$PY $SUITES/soak.py --sessions "${SOAK_SESSIONS:-40}" --minutes "${SOAK_MINUTES:-5}" \
  >"$LOGS/soak.log" 2>&1 &
soak_pid=$!
$PY $SUITES/wsfuzz.py --cases "${WSFUZZ_CASES:-300}" 2>&1 | tee "$LOGS/wsfuzz.log"
ws=${PIPESTATUS[0]}
$PY $SUITES/kill9.py --iterations "${KILL9_ITERATIONS:-100}" 2>&1 | tee "$LOGS/kill9.log"
k9=${PIPESTATUS[0]}
wait "$soak_pid"
soak=$?
cat "$LOGS/soak.log"

echo
echo "== robustness: $(($(date +%s) - start)) s"
failed=0
for pair in "schemathesis:$st" "wsfuzz:$ws" "soak:$soak" "kill9:$k9"; do
  name=${pair%%:*} rc=${pair##*:}
  if [ "$rc" -eq 0 ]; then echo "  $name: pass"; else echo "  $name: FAIL (exit $rc)"; failed=1; fi
done
exit "$failed"
