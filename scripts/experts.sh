#!/usr/bin/env bash
# How cleanly the synthetic experts drive: for each of d1-d4 on the slalom,
# ISO 3888-1 and ISO 3888-2 at constant 30, 45 and 60 km/h and on random
# 15-60 km/h profiles, 100 demo trials each, the number of cone-free trials;
# then 200 generated courses (`course generate --kind mixed`, seeds 1-200),
# each driven once by each of d1-d4 on a random speed profile.
#
# Not part of the default test run (scripts/test.sh): it takes about 15-25
# minutes on 2 cores with a release build. Prints a Markdown table (the one
# in docs/experts.md) to stdout; progress on stderr.
#
# Usage: scripts/experts.sh [TRIALS [GENERATED]]   (defaults 100 and 200)
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

TRIALS="${1:-100}"
GENERATED="${2:-200}"
BIN="${DRIVECOACH_BIN:-target/release/drivecoach}"
[ -x "$BIN" ] || cargo build --release --bin drivecoach >&2
TMP="$(mktemp -d)"
trap 'rm -rf "$TMP"' EXIT

cone_free() { # driver course speed -> cone-free count
  "$BIN" run --mode demo --driver "$1" --expert "$1" --course "$2" --speed "$3" \
    --trials "$TRIALS" --seed 1 --json |
    python3 -c 'import json,sys; print(json.load(sys.stdin)["cone_free"])'
}

echo "| course | speed | d1 | d2 | d3 | d4 |"
echo "|---|---|---|---|---|---|"
for course in slalom iso3888-1 iso3888-2; do
  for speed in constant:30 constant:45 constant:60 random; do
    row="| $course | ${speed#constant:} |"
    for d in d1 d2 d3 d4; do
      start=$(date +%s.%N)
      n=$(cone_free "$d" "courses/$course.json" "$speed")
      echo "$course $speed $d: $n/$TRIALS ($(echo "$(date +%s.%N) - $start" | bc) s)" >&2
      row="$row $n/$TRIALS |"
    done
    echo "$row"
  done
done

declare -A clean=([d1]=0 [d2]=0 [d3]=0 [d4]=0)
for seed in $(seq 1 "$GENERATED"); do
  f="$TMP/g$seed.json"
  "$BIN" course generate --seed "$seed" --kind mixed --out "$f"
  for d in d1 d2 d3 d4; do
    n=$("$BIN" run --mode demo --driver "$d" --expert "$d" --course "$f" --speed random \
      --trials 1 --seed "$seed" --json |
      python3 -c 'import json,sys; print(json.load(sys.stdin)["cone_free"])')
    if [ "$n" = 1 ]; then
      clean[$d]=$((clean[$d] + 1))
    else
      echo "generated seed $seed: $d not cone-free" >&2
    fi
  done
done
echo "| $GENERATED generated (mixed) | random | ${clean[d1]}/$GENERATED | ${clean[d2]}/$GENERATED | ${clean[d3]}/$GENERATED | ${clean[d4]}/$GENERATED |"
