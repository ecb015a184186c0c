"""Times onnxruntime batch-1 inference of an expert ONNX file (1 thread, warm-up, median).

  python models/train/bench_ort.py models/expert.onnx [--runs 20000] [--warmup 2000]

Prints one JSON line: {"ort_median_us": ..., ...}; the Rust/tract benchmark is compared to it.
"""

import argparse
import json
import statistics
import time

import numpy as np
import onnxruntime as ort


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("model")
    p.add_argument("--runs", type=int, default=20000)
    p.add_argument("--warmup", type=int, default=2000)
    a = p.parse_args(argv)

    so = ort.SessionOptions()
    so.intra_op_num_threads = 1
    so.inter_op_num_threads = 1
    so.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    so.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
    sess = ort.InferenceSession(a.model, so, providers=["CPUExecutionProvider"])
    inp = sess.get_inputs()[0].name
    out = sess.get_outputs()[0].name
    rng = np.random.default_rng(0)
    xs = [rng.normal(size=(1, 1, 5, 7)).astype(np.float32) for _ in range(64)]
    for i in range(a.warmup):
        sess.run([out], {inp: xs[i % 64]})
    times = []
    for i in range(a.runs):
        x = {inp: xs[i % 64]}
        t0 = time.perf_counter_ns()
        sess.run([out], x)
        times.append(time.perf_counter_ns() - t0)
    times.sort()
    res = {
        "ort_median_us": round(statistics.median(times) / 1e3, 3),
        "ort_p10_us": round(times[len(times) // 10] / 1e3, 3),
        "ort_p90_us": round(times[9 * len(times) // 10] / 1e3, 3),
        "runs": a.runs, "warmup": a.warmup, "threads": 1, "onnxruntime": ort.__version__, "model": a.model,
    }
    print(json.dumps(res))


if __name__ == "__main__":
    main()
