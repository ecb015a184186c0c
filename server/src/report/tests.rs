//! The whole report on a small scale, with a synthetic expert standing in
//! for the CNN (fast, and it drives cleanly): the batches agree with single
//! runs, the judgements follow from the numbers, the files are written.

use std::num::NonZeroUsize;

use super::plots::FIGURE_SIZE_PX;
use super::*;
use crate::expert::styles;
use crate::session::batch::is_clean;

fn config() -> ReportConfig {
    ReportConfig {
        expert: ExpertChoice::D1,
        model: None,
        expert_label: "synthetic:d1".to_owned(),
        course: Course::default_slalom().unwrap_or_else(|e| panic!("{e}")),
        course_source: "built-in".to_owned(),
        seed: 7,
        trials: 2,
        many: 3,
        novice_trials: 2,
        threads: NonZeroUsize::new(2).unwrap_or(NonZeroUsize::MIN),
    }
}

/// Width and height from a PNG's IHDR chunk.
fn png_size(bytes: &[u8]) -> Option<(u32, u32)> {
    let signature = b"\x89PNG\r\n\x1a\n";
    if bytes.get(..8)? != signature || bytes.get(12..16)? != b"IHDR" {
        return None;
    }
    let be = |at: usize| -> Option<u32> {
        Some(u32::from_be_bytes(bytes.get(at..at + 4)?.try_into().ok()?))
    };
    Some((be(16)?, be(20)?))
}

#[test]
fn a_small_report_runs_writes_and_agrees_with_single_trials() {
    let cfg = config();
    let calls = std::sync::atomic::AtomicUsize::new(0);
    let eval = evaluate(&cfg, &|_| {
        calls.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    })
    .unwrap_or_else(|e| panic!("{e}"));
    let r = &eval.report;
    // Trials: 2 paper + 4 experts × 2 + (3 − 2 reused) many + 3 × 2 novice.
    assert_eq!(calls.into_inner(), 2 + 8 + 1 + 6);
    assert_eq!((r.paper.trials.len(), r.many.trials), (2, 3));
    assert_eq!(eval.paper_ticks.len(), 2);
    assert!(
        eval.expert_ticks
            .iter()
            .all(|(_, t)| t.len() == FIG8_TRACES)
    );

    // The paper trial i is `drivecoach run`'s trial i with the same seed.
    let plan = TrialPlan {
        spec: SessionSpec::new(Mode::Autopilot, cfg.course.clone(), cfg.expert, 0),
        seed: cfg.seed,
    };
    let single = run_trials(&cfg, &plan, 1, 1, false, &|| {}).unwrap_or_else(|e| panic!("{e}"));
    let third = &single[0];
    assert_eq!(r.paper.trials[1].seed, mix_seed(cfg.seed, 1));
    assert_eq!(r.paper.trials[1].metrics, third.metrics);
    assert!(
        r.paper.trials.iter().all(|l| is_clean(&l.metrics)),
        "d1 drives the autopilot cleanly"
    );
    assert_eq!(r.paper.summary.cone_free, 2);
    assert_eq!(
        r.many.meets_target,
        r.many.summary.success_rate >= TARGET_SUCCESS_RATE
    );

    // Smoothness on the same traces, four experts.
    assert_eq!(r.smoothness.traces.len(), 2);
    assert_eq!(r.smoothness.experts.len(), styles::EXPERT_COUNT);
    assert_eq!(r.smoothness.traces[0].seed, r.paper.trials[0].seed);
    assert_eq!(
        r.smoothness.traces[0].cnn.peak_wheel_angle_deg,
        r.paper.trials[0].metrics.peak_wheel_angle_deg
    );

    // Novice: off, fixed, fading; cuts as computed from the hit counts.
    let hits: Vec<u32> = r
        .novice
        .modes
        .iter()
        .map(|m| m.summary.total_cones_hit)
        .collect();
    assert_eq!(r.novice.modes.len(), 3);
    assert_eq!(r.novice.cut_fixed, compare::cone_hit_cut(hits[0], hits[1]));
    assert_eq!(r.novice.cut_fading, compare::cone_hit_cut(hits[0], hits[2]));
    assert_eq!(
        r.novice.modes[0].mean_authority, 0.0,
        "guidance off has no authority"
    );
    assert!(r.novice.modes[1].mean_authority > 0.99);

    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let files = write(dir.path(), &eval).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(files.len(), 5);
    for name in [plots::FIG08, plots::FIG09_10, plots::FIG11_12] {
        let bytes = std::fs::read(dir.path().join(name)).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(png_size(&bytes), Some(FIGURE_SIZE_PX), "{name}");
        assert!(bytes.len() > 10_000, "{name} has content");
    }
    let json: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join(REPORT_JSON)).unwrap_or_else(|e| panic!("{e}")),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(json["paper"]["cone_free"], 2);
    assert_eq!(json["setup"]["seed"], 7);
    let md = std::fs::read_to_string(dir.path().join(REPORT_MD)).unwrap_or_else(|e| panic!("{e}"));
    assert!(md.contains(&r.smoothness.verdict));
    assert!(md.contains("| cone-free | 2/2 |"));
    for name in [plots::FIG08, plots::FIG09_10, plots::FIG11_12] {
        assert!(md.contains(&format!("]({name})")));
    }
}

#[test]
fn plot_clipping_keeps_only_pieces_inside() {
    let pts = [
        (0.0, 0.0),
        (1.0, 0.5),
        (2.0, 5.0),
        (3.0, 0.5),
        (4.0, 0.2),
        (5.0, 0.1),
    ];
    let pieces = plots::inside(pts.into_iter(), &(0.0..10.0), &(-1.0..1.0));
    assert_eq!(
        pieces,
        vec![
            vec![(0.0, 0.0), (1.0, 0.5)],
            vec![(3.0, 0.5), (4.0, 0.2), (5.0, 0.1)]
        ]
    );
}
