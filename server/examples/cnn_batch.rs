//! Per-sample cost of CNN inference in tract at several batch sizes.
use std::time::Instant;
use tract_onnx::prelude::*;

fn main() -> TractResult<()> {
    let path = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "models/expert.onnx".into());
    for n in [1usize, 2, 4, 8, 16, 32, 64, 128] {
        let plan = tract_onnx::onnx()
            .model_for_path(&path)?
            .with_input_fact(0, f32::fact([n, 1, 5, 7]).into())?
            .into_optimized()?
            .into_runnable()?;
        let mut state = plan.spawn()?;
        let x = Tensor::zero::<f32>(&[n, 1, 5, 7])?;
        let runs = (20_000 / n).max(200);
        for _ in 0..runs / 10 {
            state.run(tvec!(x.clone().into()))?;
        }
        let t = Instant::now();
        for _ in 0..runs {
            state.run(tvec!(x.clone().into()))?;
        }
        let per_batch = t.elapsed().as_secs_f64() / runs as f64 * 1e6;
        println!(
            "batch {n:4}: {per_batch:9.1} µs/batch {:7.1} µs/sample",
            per_batch / n as f64
        );
    }
    Ok(())
}
