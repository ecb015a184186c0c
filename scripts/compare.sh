#!/usr/bin/env bash
# Two builds side by side (not in the default test run): the headless
# real-time factor with the CNN and the live load benchmark at several
# session counts, each measured for the baseline binary and this tree's,
# interleaved so both see the same machine.
# Usage: scripts/compare.sh BASELINE_BIN [SECONDS=20] [SESSIONS="200 350 500"]
# BASE_MODEL: the baseline's model, when it cannot read today's format
# (the model's weights do not change its cost: same graph, same shapes).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
BASE="${1:?usage: scripts/compare.sh BASELINE_BIN [SECONDS] [SESSIONS]}"
SECS="${2:-20}"
COUNTS="${3:-200 350 500}"
cargo build --release --bin drivecoach --example loadbench
NEW=target/release/drivecoach
rtf() { # binary, extra args
  "$1" run --trials 300 --seed 1 --json "${@:2}" | python3 -c 'import json,sys; r=json.load(sys.stdin); s=sum(t["duration_s"] for t in r["trials"]); print("%.0f s simulated in %.2f s wall: %.0fx real time" % (s, r["wall_time_s"], s / r["wall_time_s"]))'
}
echo "== headless, CNN autopilot, 300 trials"
BASE_MODEL="${BASE_MODEL:-models/expert.onnx}"
echo "baseline (one thread):   $(rtf "$BASE" --model "$BASE_MODEL")"
echo "this tree, --threads 1:  $(rtf "$NEW" --threads 1)"
echo "this tree, all cores:    $(rtf "$NEW")"
for n in $COUNTS; do
  for bin in "$BASE" "$NEW"; do
    echo "== live, $n CNN sessions: $bin"
    model=models/expert.onnx
    [ "$bin" = "$BASE" ] && model="$BASE_MODEL"
    DRIVECOACH_BIN="$bin" MODEL="$model" bash scripts/loadbench.sh "$n" "$SECS" cnn | tail -n +2
  done
done
