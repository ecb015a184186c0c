#!/usr/bin/env bash
# Builds the shipped expert model from scratch, from the repo root:
#   models/train/make_model.sh            # dataset (Rust) -> train (JAX) -> models/expert.onnx -> fixtures
# Environment overrides:
#   DATA=out/dataset  MANEUVERS=573  DATASET_SEED=1  SKIP_DATASET=1 (reuse DATA)
#   EPOCHS=18 BATCH=4 SEED=0 DENSE=64,32  PYTHON=python3  OUT=models/expert.onnx
# Steps:
#   1. python3 -m venv .venv (repo root) if absent; pip install -r models/train/requirements.txt
#   2. cargo run --release -- dataset --out $DATA --maneuvers $MANEUVERS --seed $DATASET_SEED
#   3. python -m drivecoach_train.train --data $DATA --out $OUT ...   (~15-25 min on 2 CPU cores)
#   4. python -m drivecoach_train.golden ... -> models/fixtures/expert_golden.json
#   5. python models/train/bench_ort.py $OUT  (onnxruntime batch-1 latency, for comparison with tract)
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
cd "$ROOT"
DATA="${DATA:-out/dataset}"
MANEUVERS="${MANEUVERS:-573}"
DATASET_SEED="${DATASET_SEED:-1}"
EPOCHS="${EPOCHS:-18}"
BATCH="${BATCH:-4}"
SEED="${SEED:-0}"
DENSE="${DENSE:-64,32}"
OUT="${OUT:-models/expert.onnx}"
PYTHON="${PYTHON:-python3}"

if [ ! -x .venv/bin/python ]; then
  "$PYTHON" -m venv .venv
fi
.venv/bin/pip install -q -r models/train/requirements.txt
PY=.venv/bin/python
export PYTHONPATH="$ROOT/models/train${PYTHONPATH:+:$PYTHONPATH}"

if [ "${SKIP_DATASET:-0}" != "1" ]; then
  cargo run --release -- dataset --out "$DATA" --maneuvers "$MANEUVERS" --seed "$DATASET_SEED"
fi

mkdir -p out
"$PY" -m drivecoach_train.train --data "$DATA" --out "$OUT" --epochs "$EPOCHS" --batch "$BATCH" \
  --seed "$SEED" --dense "$DENSE" --metrics-out out/expert_metrics.json
"$PY" -m drivecoach_train.golden --model "$OUT" --data "$DATA" --out models/fixtures/expert_golden.json
"$PY" models/train/bench_ort.py "$OUT"
