#!/usr/bin/env bash
# Builds the shipped expert model from scratch, from the repo root:
#   models/train/make_model.sh   # demos (Rust) [-> DAgger rounds] -> train (JAX) -> models/expert.onnx -> fixtures
# Environment overrides:
#   DATA=out/dataset  MANEUVERS=1146  DATASET_SEED=2  LABEL=wanted  SKIP_DATASET=1 (reuse DATA as it is)
#   COURSES="courses/slalom.json courses/iso3888-1.json courses/iso3888-2.json" (the default; "" for
#   the built-in slalom alone)
#   GENERATED=60 (generated courses added)  HELD_OUT= (courses held out for test; default the dataset's:
#   round(courses · 73/573), 8 of 63; seed 2 is the first whose held-out draw leaves the three
#   shipped courses in training)
#   DAGGER_ROUNDS=0  ROLLOUTS=200  DAGGER_EPOCHS=6  DAGGER_BATCH=32   (interim models, out/dagger_round*.onnx)
#   EPOCHS=18 BATCH=32 SEED=1 DENSE=64,32  PYTHON=python3  OUT=models/expert.onnx
# Steps:
#   1. python3 -m venv .venv (repo root) if absent; pip install -r models/train/requirements.txt
#   2. drivecoach dataset --out $DATA (1146 demonstrations over the shipped and 60 generated courses with disturbed hands; label = the expert's
#      wanted angle, LABEL=intended for the angle its hand aims at)
#   3. DAGGER_ROUNDS times (default none: with the wanted label the demonstrations alone drive
#      the slalom, and rollouts lowered the fit, see models/README.md): train an interim model
#      briefly, let it drive ROLLOUTS autopilot runs labelled by the synthetic experts
#      (drivecoach dagger), add them to the train split
#   4. python -m drivecoach_train.train --data $DATA --out $OUT ...   (the shipped model)
#   5. python -m drivecoach_train.golden ... -> models/fixtures/expert_golden.json
#   6. python models/train/bench_ort.py $OUT  (onnxruntime batch-1 latency, for comparison with tract)
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
cd "$ROOT"
DATA="${DATA:-out/dataset}"
MANEUVERS="${MANEUVERS:-1146}"
DATASET_SEED="${DATASET_SEED:-2}"
EPOCHS="${EPOCHS:-18}"
BATCH="${BATCH:-32}"
SEED="${SEED:-1}"
DENSE="${DENSE:-64,32}"
OUT="${OUT:-models/expert.onnx}"
DAGGER_ROUNDS="${DAGGER_ROUNDS:-0}"
LABEL="${LABEL:-wanted}"
ROLLOUTS="${ROLLOUTS:-200}"
DAGGER_EPOCHS="${DAGGER_EPOCHS:-6}"
DAGGER_BATCH="${DAGGER_BATCH:-32}"
PYTHON="${PYTHON:-python3}"

if [ ! -x .venv/bin/python ]; then
  "$PYTHON" -m venv .venv
fi
.venv/bin/pip install -q -r models/train/requirements.txt
PY=.venv/bin/python
export PYTHONPATH="$ROOT/models/train${PYTHONPATH:+:$PYTHONPATH}"

cargo build --release
BIN=target/release/drivecoach
mkdir -p out
if [ "${SKIP_DATASET:-0}" != "1" ]; then
  rm -rf "$DATA"
  COURSE_ARGS=()
  for c in ${COURSES-courses/slalom.json courses/iso3888-1.json courses/iso3888-2.json}; do COURSE_ARGS+=(--course "$c"); done
  [ "${GENERATED:-60}" = 0 ] || COURSE_ARGS+=(--generated "${GENERATED:-60}")
  [ -z "${HELD_OUT:-}" ] || COURSE_ARGS+=(--held-out-courses "$HELD_OUT")
  "$BIN" dataset --out "$DATA" --maneuvers "$MANEUVERS" --seed "$DATASET_SEED" --label "$LABEL" "${COURSE_ARGS[@]}"
  for round in $(seq 1 "$DAGGER_ROUNDS"); do
    INTERIM="out/dagger_round$round.onnx"
    "$PY" -m drivecoach_train.train --data "$DATA" --out "$INTERIM" --epochs "$DAGGER_EPOCHS" \
      --batch "$DAGGER_BATCH" --seed "$SEED" --dense "$DENSE"
    "$BIN" dagger --data "$DATA" --model "$INTERIM" --rollouts "$ROLLOUTS"
  done
fi

"$PY" -m drivecoach_train.train --data "$DATA" --out "$OUT" --epochs "$EPOCHS" --batch "$BATCH" \
  --seed "$SEED" --dense "$DENSE" --metrics-out out/expert_metrics.json
"$PY" -m drivecoach_train.golden --model "$OUT" --data "$DATA" --out models/fixtures/expert_golden.json
"$PY" models/train/bench_ort.py "$OUT"
