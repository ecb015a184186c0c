//! Where the time of one batch-1 CNN inference goes in tract: prints the
//! optimised plan's nodes with their mean time per run, and the mean time of
//! a whole run. A profiling aid for `benches/cnn.rs` (which is the number
//! that counts):
//!
//! ```sh
//! cargo run --release --example cnn_profile -- models/expert.onnx
//! ```

use std::collections::BTreeMap;
use std::time::Instant;

use tract_onnx::prelude::*;
use tract_onnx::tract_core::plan::eval;

/// Runs per phase (warm-up is a tenth of it); `CNN_PROFILE_RUNS` overrides.
/// `CNN_PROFILE_BATCH` sets the batch size (default 1).
const DEFAULT_RUNS: usize = 20_000;

fn main() -> TractResult<()> {
    let path = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "models/expert.onnx".into());
    let batch: usize = std::env::var("CNN_PROFILE_BATCH")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(1);
    let model = tract_onnx::onnx()
        .model_for_path(&path)?
        .with_input_fact(0, f32::fact([batch, 1, 5, 7]).into())?
        .into_optimized()?;
    let names: Vec<String> = model
        .nodes()
        .iter()
        .map(|n| format!("{:>3} {:<28} {}", n.id, n.name, n.op.name()))
        .collect();
    let runs: usize = std::env::var("CNN_PROFILE_RUNS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(DEFAULT_RUNS);
    let plan = model.into_runnable()?;
    let mut state = plan.spawn()?;
    let x = Tensor::zero::<f32>(&[batch, 1, 5, 7])?;
    for _ in 0..runs / 10 {
        state.run(tvec!(x.clone().into()))?;
    }
    let started = Instant::now();
    for _ in 0..runs {
        state.run(tvec!(x.clone().into()))?;
    }
    let whole_us = started.elapsed().as_secs_f64() / runs as f64 * 1e6;
    let mut per_node: BTreeMap<usize, f64> = BTreeMap::new();
    for _ in 0..runs {
        state.run_plan_with_eval(tvec!(x.clone().into()), |ctx, st, node, inputs| {
            let t = Instant::now();
            let out = eval(ctx, st, node, inputs);
            *per_node.entry(node.id).or_default() += t.elapsed().as_secs_f64();
            out
        })?;
    }
    for (id, total_s) in per_node {
        let name = names.get(id).map_or("?", String::as_str);
        println!("{:8.2} µs  {name}", total_s / runs as f64 * 1e6);
    }
    println!("whole run: {whole_us:.1} µs (mean of {runs})");
    Ok(())
}
