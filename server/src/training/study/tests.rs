//! Studies on a tiny program with a synthetic expert: what the result
//! holds, what it depends on, and what it refuses.

use super::*;
use crate::session::spec::SpeedSpec;
use crate::training::program::Step;

fn step(kind: StepKind, runs: u32) -> Step {
    Step {
        kind,
        name: None,
        runs,
        courses: vec!["slalom".into()],
        speed: SpeedSpec::Constant { kmh: 40.0 },
        guidance: None,
        gap_hours: (kind == StepKind::Retention).then_some(24.0),
    }
}

fn config(learners: usize, threads: usize) -> StudyConfig {
    StudyConfig {
        program: Program {
            name: "tiny".into(),
            description: String::new(),
            steps: vec![
                step(StepKind::Baseline, 1),
                step(StepKind::Training, 3),
                step(StepKind::PostTest, 1),
                step(StepKind::Retention, 1),
            ],
        },
        learners,
        seed: 4,
        expert: ExpertChoice::D1,
        model: None,
        groups: GROUPS.to_vec(),
        learner_model: LearnerModel::default(),
        threads: NonZeroUsize::new(threads).unwrap_or(NonZeroUsize::MIN),
    }
}

fn study(cfg: &StudyConfig) -> StudyResult {
    run_study(cfg, &|| true).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn the_result_follows_the_program_and_not_the_threads() {
    let cfg = config(3, 1);
    let one = study(&cfg);
    assert_eq!(one, study(&config(3, 2)));
    assert_eq!(one.runs, 3 * 3 * 6);
    assert_eq!(one.groups.len(), 3);
    for (g, want) in one.groups.iter().zip(GROUPS) {
        assert_eq!(g.guidance, want);
        assert_eq!(g.steps.len(), 4);
        assert_eq!(g.curve.len(), 6);
        assert_eq!(g.tests().count(), 3);
        for (s, p) in g.steps.iter().zip(&cfg.program.steps) {
            assert_eq!(
                (s.kind, s.runs_per_learner, s.runs),
                (p.kind, p.runs, 3 * p.runs as usize)
            );
            for e in [s.pass_rate, s.cone_hits, s.rms_error_vs_expert_deg, s.skill] {
                assert!(e.lo <= e.mean && e.mean <= e.hi && e.n == 3, "{e:?}");
            }
            if p.kind.is_test() {
                assert_eq!(s.mean_authority.mean, 0.0, "tests are unguided");
            }
        }
    }
    // The baseline comes before any guidance: the same learners on the
    // same seeds drive it the same in every group.
    assert_eq!(one.groups[0].steps[0], one.groups[1].steps[0]);
    assert_eq!(one.groups[0].steps[0], one.groups[2].steps[0]);
    let training = |g: usize| one.groups[g].training_authority.mean;
    assert_eq!(training(0), 0.0);
    assert_eq!(training(1), 1.0);
    assert!(training(2) > 0.0 && training(2) <= 1.0);
}

/// A model that learns nothing: every run is driven with the skill on
/// arrival, so guidance in training cannot change a test.
#[test]
fn without_learning_guidance_changes_no_test() {
    let mut cfg = config(3, 2);
    cfg.learner_model = LearnerModel {
        fast_rate: 0.0,
        slow_rate: 0.0,
        use_rate: 0.0,
        reliance_gain: 0.0,
        ..LearnerModel::default()
    };
    let r = study(&cfg);
    let arrivals: Vec<f64> = (0..3)
        .map(|l| {
            let seed = mix_seed(cfg.seed, l);
            cfg.learner_model.draw(mix_seed(seed, PROFILE_SALT)).skill()
        })
        .collect();
    let arrival = arrivals.iter().sum::<f64>() / 3.0;
    for g in &r.groups {
        for s in &g.steps {
            assert!((s.skill.mean - arrival).abs() < 1e-12, "{s:?}");
            assert_eq!(s.reliance.mean, 0.0);
        }
        let tests: Vec<&StepResult> = g.tests().collect();
        let off: Vec<&StepResult> = r.groups[0].tests().collect();
        assert_eq!(tests, off, "{:?}", g.guidance);
    }
}

/// Reliance in force at the post-test after k fully guided runs is
/// 1 − (1 − K_up)^k; without guidance it stays 0.
#[test]
fn reliance_grows_with_guidance_only() {
    let cfg = config(2, 2);
    let r = study(&cfg);
    let k_up = cfg.learner_model.reliance_gain;
    let post = |g: usize| r.groups[g].curve[4];
    assert_eq!(post(0).reliance, 0.0);
    assert!((post(1).reliance - (1.0 - (1.0 - k_up).powi(3))).abs() < 1e-12);
    assert!(post(2).reliance > 0.0 && post(2).reliance < post(1).reliance);
    assert!(r.groups[0].curve.iter().all(|c| c.reliance == 0.0));
}

#[test]
fn bad_configurations_are_named() {
    let err = |cfg: &StudyConfig| run_study(cfg, &|| true).err().map(|e| e.to_string());
    let mut cfg = config(0, 1);
    assert_eq!(err(&cfg).as_deref(), Some("learners must be 1–1000, got 0"));
    cfg.learners = MAX_LEARNERS + 1;
    assert!(err(&cfg).is_some_and(|e| e.contains("got 1001")));
    cfg.learners = 1;
    cfg.groups = vec![GuidanceChoice::Off, GuidanceChoice::Off];
    assert!(err(&cfg).is_some_and(|e| e.starts_with("groups:")));
    cfg.groups = GROUPS.to_vec();
    cfg.program.steps[1].runs = 0;
    assert!(err(&cfg).is_some_and(|e| e.contains("step 2 (training): runs must be")));
    cfg.program.steps[1].runs = 1;
    cfg.expert = ExpertChoice::Cnn;
    assert!(err(&cfg).is_some_and(|e| e.starts_with("step 1 (baseline): expert `cnn`")));
    cfg.expert = ExpertChoice::D1;
    cfg.learner_model.fast_rate = 2.0;
    assert!(err(&cfg).is_some_and(|e| e.contains("fast_rate")));
}

#[test]
fn the_tables_show_every_group_and_test() {
    let r = study(&config(2, 2));
    let md = markdown(&r);
    for g in [
        "| off | baseline 1 |",
        "| fixed | post-test 3 |",
        "| fading | retention 4 |",
    ] {
        assert!(md.contains(g), "{g} in\n{md}");
    }
    assert!(!md.contains("training 2 |"), "training steps are not tests");
}
