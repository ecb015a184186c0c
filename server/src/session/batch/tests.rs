//! The executor's ordering, redraws and errors, and the batch summary.
use std::sync::Arc;

use super::*;
use crate::expert::cnn::CnnModel;
use crate::session::spec::{ExpertChoice, Mode, SessionSpec, TrialPlan};
use crate::sim::course::Course;

fn plan(expert: ExpertChoice) -> TrialPlan {
    let course = Course::default_slalom().unwrap_or_else(|e| panic!("{e}"));
    TrialPlan {
        spec: SessionSpec::new(Mode::Autopilot, course, expert, 0),
        seed: 9,
    }
}

fn metrics_of(
    exec: Executor,
    plan: &TrialPlan,
    cnn: Option<&Arc<CnnModel>>,
    n: usize,
) -> Vec<TrialMetrics> {
    let open = |i: usize| -> Result<Job<()>, Fail> {
        Ok(Job {
            session: plan.trial(i).build(cnn).map_err(|e| Fail(e.to_string()))?,
            stop: StopRule::TRIAL,
            sink: (),
        })
    };
    let close = |_: usize, r: Ran<()>| -> Result<Next<TrialMetrics, ()>, Fail> {
        Ok(Next::Done(r.metrics))
    };
    exec.run(n, &open, &close)
        .unwrap_or_else(|e| panic!("{e:?}"))
}

/// A test's error: words.
#[derive(Debug, PartialEq)]
struct Fail(String);

impl From<Infallible> for Fail {
    fn from(never: Infallible) -> Self {
        match never {}
    }
}

impl From<String> for Fail {
    fn from(s: String) -> Self {
        Fail(s)
    }
}

/// Threads and lanes change how trials are scheduled, never what they
/// do: a batched CNN answer is the answer of a batch of one.
#[test]
fn results_do_not_depend_on_threads_or_lanes() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../models/expert.onnx");
    let model = CnnModel::load(path).unwrap_or_else(|e| panic!("{e}"));
    for expert in [ExpertChoice::D2, ExpertChoice::Cnn] {
        let p = plan(expert);
        let one = metrics_of(Executor::sequential(), &p, Some(&model), 5);
        let many = metrics_of(
            Executor {
                threads: NonZeroUsize::new(2).unwrap_or(NonZeroUsize::MIN),
                lanes: 3,
            },
            &p,
            Some(&model),
            5,
        );
        assert_eq!(one, many, "{expert:?}");
        assert_eq!(one.len(), 5);
    }
}

#[test]
fn a_redraw_takes_the_slot_and_errors_stop_the_batch() {
    let p = plan(ExpertChoice::D1);
    let open = |i: usize| -> Result<Job<()>, Fail> {
        if i == 3 {
            return Err(Fail("trial 3 refused".into()));
        }
        Ok(Job {
            session: p.trial(i).build(None).map_err(|e| Fail(e.to_string()))?,
            stop: StopRule {
                max_ticks: 10,
                ..StopRule::TRIAL
            },
            sink: (),
        })
    };
    let redraws = AtomicUsize::new(0);
    let close = |i: usize, r: Ran<()>| -> Result<Next<(usize, u64), ()>, Fail> {
        assert_eq!(r.reason, StopReason::TimeLimit);
        if i == 1 && redraws.fetch_add(1, Ordering::Relaxed) == 0 {
            return Ok(Next::Again(Box::new(Job {
                session: p.trial(100).build(None).map_err(|e| Fail(e.to_string()))?,
                stop: StopRule {
                    max_ticks: 20,
                    ..StopRule::TRIAL
                },
                sink: (),
            })));
        }
        Ok(Next::Done((i, r.summary.ticks)))
    };
    let ok = Executor::sequential()
        .run(3, &open, &close)
        .unwrap_or_else(|e| panic!("{e:?}"));
    assert_eq!(ok, vec![(0, 10), (1, 20), (2, 10)]);
    let err = Executor::sequential().run(5, &open, &close);
    assert_eq!(err.err(), Some(Fail("trial 3 refused".into())));
}

/// Hand-made metrics of one trial.
pub(crate) fn metrics(
    completed: bool,
    cones_hit: u32,
    peak_deg: f64,
    reversals: f64,
) -> TrialMetrics {
    let passed = completed && cones_hit == 0;
    TrialMetrics {
        completed,
        verdict: crate::session::verdict::Verdict {
            passed,
            completed,
            reasons: Vec::new(),
            omitted: 0,
        },
        assistance: crate::session::verdict::Assistance {
            hands_off_s: 0.0,
            guidance_work_share: 0.0,
            assisted: false,
        },
        score: if passed { 90 } else { 40 },
        cones_hit,
        sets_entered: 0,
        duration_s: 20.0,
        speed_min_kmh: 15.0,
        speed_max_kmh: 60.0,
        mean_speed_kmh: 37.5,
        peak_wheel_angle_deg: peak_deg,
        rms_steering_rate_degps: 10.0,
        reversal_rate_per_min: reversals,
        peak_lateral_accel_mps2: 3.0,
        peak_lateral_jerk_mps3: 5.0,
        rms_error_vs_expert_deg: 1.0,
        mean_authority: 1.0,
    }
}

#[test]
fn summary_counts_clean_trials_and_averages() {
    let dirty = metrics(true, 2, 10.0, 6.0);
    let clean = metrics(true, 0, 30.0, 12.0);
    let unfinished = metrics(false, 0, 20.0, 9.0);
    let s = BatchSummary::of(&[&dirty, &clean, &unfinished]);
    assert_eq!((s.completed, s.cone_free, s.total_cones_hit), (2, 1, 2));
    assert!((s.success_rate - 1.0 / 3.0).abs() < 1e-12);
    assert!((s.mean_peak_wheel_angle_deg - 20.0).abs() < 1e-12);
    assert!((s.mean_reversal_rate_per_min - 9.0).abs() < 1e-12);
    let entered = TrialMetrics {
        sets_entered: 1,
        ..metrics(true, 0, 5.0, 1.0)
    };
    assert!(!is_clean(&entered) && is_clean(&clean));
    assert_eq!(BatchSummary::of::<&TrialMetrics>(&[]).success_rate, 0.0);
}
