//! The learning model against hand-computed expectations.

use super::*;
use crate::session::batch::tests::metrics;

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() < 1e-12
}

/// Round numbers for computing by hand, independent of the defaults.
fn model() -> LearnerModel {
    LearnerModel {
        target: DriverChoice::D1,
        fast_retention: 0.7,
        fast_rate: 0.2,
        slow_retention: 0.98,
        slow_rate: 0.05,
        fast_forget_h: 1.0,
        slow_forget_h: 240.0,
        use_rate: 0.02,
        reliance_gain: 0.2,
        reliance_decay: 0.25,
        reliance_grip: 0.5,
        reliance_compensation: 1.0,
        reliance_threshold: 1.0,
        error_scale: 3.0,
        off_road_unit_s: 1.0,
        gross_failure: 3.0,
        initial_skill_max: 0.2,
        rate_spread: 0.4,
    }
}

#[test]
fn the_defaults_are_valid_and_each_range_is_checked() {
    assert_eq!(LearnerModel::default().validate(), Ok(()));
    let m = model();
    assert_eq!(m.validate(), Ok(()));
    let bad = LearnerModel {
        slow_retention: 1.5,
        ..m.clone()
    };
    assert_eq!(
        bad.validate().map_err(|e| e.to_string()),
        Err("learner model: slow_retention must be in [0, 1], got 1.5".to_owned())
    );
    let bad = LearnerModel {
        fast_forget_h: f64::NAN,
        ..m.clone()
    };
    assert!(bad.validate().is_err_and(|e| e.field == "fast_forget_h"));
    let bad = LearnerModel {
        reliance_grip: 1.0,
        ..m
    };
    assert!(bad.validate().is_err_and(|e| e.field == "reliance_grip"));
}

#[test]
fn skill_zero_is_the_novice_and_skill_one_the_target() {
    let m = model();
    let named = |mut p: DriverParams| {
        p.name = LEARNER_DRIVER_NAME.to_owned();
        p
    };
    assert_eq!(m.driver_params(0.0, 0.0), named(styles::novice()));
    assert_eq!(m.driver_params(1.0, 0.0), named(styles::expert(0)));
    let to_d3 = LearnerModel {
        target: DriverChoice::D3,
        ..m.clone()
    };
    assert_eq!(to_d3.driver_params(1.0, 0.0), named(styles::expert(2)));
    // Out of range is clamped.
    assert_eq!(m.driver_params(-3.0, -1.0), m.driver_params(0.0, 0.0));
    assert_eq!(m.driver_params(7.0, 0.0), m.driver_params(1.0, 0.0));
}

#[test]
fn half_skill_is_halfway_and_reliance_loosens_the_grip() {
    let m = model();
    let (n, e) = (styles::novice(), styles::expert(0));
    let p = m.driver_params(0.5, 0.0);
    assert!(close(p.clearance_m, (n.clearance_m + e.clearance_m) / 2.0));
    assert!(close(
        p.reaction_delay_s,
        (n.reaction_delay_s + e.reaction_delay_s) / 2.0
    ));
    // Novice grip 6, d1 12 → 9 N·m/rad; at reliance 0.6 with G = 0.5: 9·0.7.
    let r = m.driver_params(0.5, 0.6);
    assert!(close(r.grip_stiffness_nm_per_rad, 9.0 * 0.7));
    // Compensation 0.3 → 0.9: 0.6 at half skill, ×(1 − 1·0.6).
    assert!(close(r.torque_compensation, 0.6 * 0.4));
    // Threshold 8° → 4°: 6°, ×(1 + 1·0.6).
    assert!(close(r.correction_threshold_rad, 6f64.to_radians() * 1.6));
    // Reliance touches nothing else.
    assert_eq!(r.clearance_m, p.clearance_m);
    assert_eq!(r.reaction_delay_s, p.reaction_delay_s);
}

#[test]
fn one_update_step_by_hand() {
    let m = model();
    let mut l = Learner::new(0.1, 1.2);
    l.state = SkillState {
        fast: 0.1,
        slow: 0.2,
        reliance: 0.5,
    };
    // s = 0.1 + 0.1 + 0.2 = 0.4; e = 0.5, a = 0.25.
    l.practise(
        &m,
        &Experience {
            error: 0.5,
            authority: 0.25,
        },
    );
    // x_f = 0.7·0.1 + 1.2·0.2·0.5 = 0.07 + 0.12 = 0.19
    assert!(close(l.state.fast, 0.19), "{:?}", l.state);
    // x_s = 0.98·0.2 + 1.2·0.05·0.5 + 1.2·0.02·0.25·(1 − 0.4)
    //     = 0.196 + 0.03 + 0.0036 = 0.2296
    assert!(close(l.state.slow, 0.2296), "{:?}", l.state);
    // r = 0.5 + 0.2·0.25·0.5 − 0.25·0.75·0.5 = 0.5 + 0.025 − 0.09375 = 0.43125
    assert!(close(l.state.reliance, 0.43125), "{:?}", l.state);
    assert!(close(l.skill(), 0.1 + 0.19 + 0.2296));
}

#[test]
fn a_clean_unguided_run_only_decays_the_states() {
    let m = model();
    let fresh = Learner::new(0.15, 0.8);
    let mut l = fresh;
    let clean = Experience {
        error: 0.0,
        authority: 0.0,
    };
    l.practise(&m, &clean);
    assert_eq!(l, fresh, "nothing learned, nothing to forget");
    l.state = SkillState {
        fast: 0.3,
        slow: 0.4,
        reliance: 0.8,
    };
    l.practise(&m, &clean);
    assert!(close(l.state.fast, 0.3 * 0.7));
    assert!(close(l.state.slow, 0.4 * 0.98));
    assert!(close(l.state.reliance, 0.8 * 0.75));
    assert_eq!(l.initial_skill, 0.15);
}

#[test]
fn full_guidance_builds_reliance_towards_one() {
    let m = model();
    let mut l = Learner::new(0.0, 1.0);
    let guided = Experience {
        error: 0.0,
        authority: 1.0,
    };
    for _ in 0..10 {
        l.practise(&m, &guided);
    }
    // r_k = 1 − (1 − K_up)^k
    assert!(close(l.state.reliance, 1.0 - 0.8f64.powi(10)));
    assert!(
        l.state.fast == 0.0 && l.state.slow > 0.0,
        "use-dependent only"
    );
}

#[test]
fn forgetting_over_a_gap_follows_the_exponentials() {
    let m = model();
    let mut l = Learner::new(0.1, 1.0);
    l.state = SkillState {
        fast: 0.3,
        slow: 0.4,
        reliance: 0.6,
    };
    l.rest(&m, 24.0);
    assert!(close(l.state.fast, 0.3 * (-24.0f64).exp()));
    assert!(close(l.state.slow, 0.4 * (-0.1f64).exp()));
    assert_eq!(l.state.reliance, 0.6);
    let before = l;
    l.rest(&m, 0.0);
    assert_eq!(l, before);
}

#[test]
fn the_error_counts_what_the_learner_saw() {
    let m = model();
    let clean = metrics(true, 0, 10.0, 5.0);
    assert_eq!(Experience::of(&clean, &m).error, 0.0);
    // Three cones: 1 − exp(−3/3).
    let three = metrics(true, 3, 10.0, 5.0);
    assert!(close(
        Experience::of(&three, &m).error,
        1.0 - (-1.0f64).exp()
    ));
    // Not completed: counts `gross_failure` (3) more.
    let unfinished = metrics(false, 3, 10.0, 5.0);
    assert!(close(
        Experience::of(&unfinished, &m).error,
        1.0 - (-2.0f64).exp()
    ));
    let guided = TrialMetrics {
        mean_authority: 0.75,
        ..clean
    };
    assert_eq!(Experience::of(&guided, &m).authority, 0.75);
}

#[test]
fn draws_are_in_range_and_repeat() {
    let m = model();
    for seed in 0..50 {
        let l = m.draw(seed);
        assert_eq!(l, m.draw(seed));
        assert!((0.0..=m.initial_skill_max).contains(&l.initial_skill));
        assert!((1.0 - m.rate_spread..=1.0 + m.rate_spread).contains(&l.rate));
        assert_eq!(l.state, SkillState::default());
    }
    assert_ne!(m.draw(1), m.draw(2));
}
