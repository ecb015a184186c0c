#!/usr/bin/env bash
# Hands-off autopilot with the CNN over the courses the expert must drive
# (not in the default test run; about 4 minutes on this machine):
#   - the slalom, 1000 trials at random 15–60 km/h profiles;
#   - ISO 3888-1 and ISO 3888-2, 250 trials each (500 over both);
#   - 200 generated courses, 5 trials each, of seeds no dataset drew from
#     (10000–10199, kinds in turn; FIRST_SEED=20000 for a second held-out
#     set, e.g. after choosing between models on the first); with DATASET=dir the script refuses to
#     run if one of them is in that dataset's manifest.
# Prints one markdown table row per set: trials, cone-free, finished.
# Usage: scripts/autopilot.sh [MODEL=models/expert.onnx] [GENERATED=200]
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

MODEL="${1:-models/expert.onnx}"
GENERATED="${2:-200}"
FIRST_SEED="${FIRST_SEED:-10000}"
BIN="${DRIVECOACH_BIN:-target/release/drivecoach}"
[ -x "$BIN" ] || cargo build --release
PY="$(command -v python3)"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT

# run COURSE TRIALS SEED: cone_free completed (from --json)
run() {
  "$BIN" run --mode autopilot --expert cnn --model "$MODEL" --course "$1" --trials "$2" --seed "$3" --json >"$work/r.json"
  "$PY" -c 'import json,sys; d=json.load(open(sys.argv[1])); print(d["cone_free"], d["completed"])' "$work/r.json"
}

echo "| courses | trials | cone-free | finished |"
echo "|---|---|---|---|"
for spec in "slalom 1000" "iso3888-1 250" "iso3888-2 250"; do
  set -- $spec
  read -r free done < <(run "courses/$1.json" "$2" 1)
  echo "| $1 | $2 | $free ($("$PY" -c "print(f'{100*$free/$2:.1f}')") %) | $done |"
done

kinds=(slalom double-lane-change obstacle mixed)
total=0
free_sum=0
done_sum=0
declare -A kind_free kind_total
for i in $(seq 0 $((GENERATED - 1))); do
  seed=$((FIRST_SEED + i))
  kind="${kinds[$((i % 4))]}"
  file="$work/c$seed.json"
  "$BIN" course generate --seed "$seed" --kind "$kind" --out "$file" >/dev/null
  if [ -n "${DATASET:-}" ]; then
    name="$("$PY" -c 'import json,sys; print(json.load(open(sys.argv[1]))["name"])' "$file")"
    if grep -q "\"$name\"" "$DATASET/manifest.json"; then
      echo "course $name is in $DATASET: not held out" >&2
      exit 1
    fi
  fi
  read -r free done < <(run "$file" 5 "$seed")
  total=$((total + 5))
  free_sum=$((free_sum + free))
  done_sum=$((done_sum + done))
  kind_free[$kind]=$(( ${kind_free[$kind]:-0} + free ))
  kind_total[$kind]=$(( ${kind_total[$kind]:-0} + 5 ))
done
echo "| $GENERATED generated (seeds $FIRST_SEED–$((FIRST_SEED + GENERATED - 1))) | $total | $free_sum ($("$PY" -c "print(f'{100*$free_sum/$total:.1f}')") %) | $done_sum |"
for kind in "${kinds[@]}"; do
  [ -n "${kind_total[$kind]:-}" ] || continue
  echo "| … of them $kind | ${kind_total[$kind]} | ${kind_free[$kind]} | |"
done
