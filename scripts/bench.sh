#!/usr/bin/env bash
# Benchmarks (not part of the default test run). Runs the criterion
# benchmarks and onnxruntime on the same model in the same run, so the
# tract/onnxruntime ratio is measured side by side on this machine; prints
# the medians of both (criterion's from its estimates file).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
cargo bench --bench tick -- --warm-up-time 1 --measurement-time 5
median_us() {
  python3 -c "import json,sys; print(round(json.load(open(sys.argv[1]))['median']['point_estimate'] / 1000, 2))" \
    "target/criterion/$1/new/estimates.json"
}
for round in 1 2 3; do
  echo "== round $round: tract (criterion), then onnxruntime"
  cargo bench --bench cnn -- --warm-up-time 1 --measurement-time 4 >/dev/null 2>&1
  echo "tract median $(median_us cnn_inference_batch1_tract) µs; with tract's default knobs $(median_us cnn_inference_batch1_tract_default_knobs) µs"
  .venv/bin/python models/train/bench_ort.py models/expert.onnx
done
