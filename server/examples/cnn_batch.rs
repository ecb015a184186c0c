//! Per-sample cost of the CNN through the server's batcher
//! (`CnnBatcher`, tract's batch-2-to-16 plans) at several batch sizes,
//! with the server's plan settings and with tract's defaults, side by side.
//!
//! `cargo run --release --example cnn_batch -- models/expert.onnx`
use std::time::Instant;

use drivecoach::expert::cnn::CnnModel;
use drivecoach::expert::features::FeatureMatrix;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let path = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "models/expert.onnx".into());
    let tuned = CnnModel::load(&path)?;
    let untuned = CnnModel::load_untuned(&path)?;
    let m: FeatureMatrix = [[0.1; 7]; 5];
    println!("batch   tuned µs/sample   tract defaults µs/sample");
    for n in [1usize, 2, 4, 8, 16, 32] {
        let input = vec![m; n];
        let mut per = Vec::new();
        for model in [&tuned, &untuned] {
            let mut b = model.batcher();
            let mut out = Vec::with_capacity(n);
            let runs = (20_000 / n).max(200);
            for _ in 0..runs / 10 {
                out.clear();
                b.infer(&input, &mut out);
            }
            let t = Instant::now();
            for _ in 0..runs {
                out.clear();
                b.infer(&input, &mut out);
            }
            per.push(t.elapsed().as_secs_f64() / (runs * n) as f64 * 1e6);
        }
        println!("{n:5}   {:17.1}   {:24.1}", per[0], per[1]);
    }
    Ok(())
}
