#!/usr/bin/env bash
# Benchmarks (not part of the default test run). Runs the criterion
# benchmarks and onnxruntime on the same model in the same run, so the
# tract/onnxruntime ratio is measured side by side on this machine.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
cargo bench --bench tick -- --warm-up-time 1 --measurement-time 5
for round in 1 2 3; do
  echo "== round $round: tract (criterion) then onnxruntime"
  cargo bench --bench cnn -- --warm-up-time 1 --measurement-time 4 2>&1 | grep -E "time:"
  .venv/bin/python models/train/bench_ort.py models/expert.onnx
done
