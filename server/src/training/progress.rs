//! Where trainees are in a program, and what their tests show: the next
//! step a trainee is offered, each trainee's baseline / post-test /
//! retention comparison, and a group's with 95 % confidence intervals.
//!
//! Input is the trainee's finished runs of the program, in time order,
//! each tagged with its step ([`ProgramRun`]). A step is done when it has
//! `runs` finished runs; the next step is the first one not done. A
//! retention test is offered only `gap_hours` after the last run of the
//! step before it.
//!
//! A test's scores are over its runs: pass rate (share of passed runs),
//! mean cone hits, mean RMS error against the expert. A group's are the
//! means over its trainees of each trainee's score, with Student's t
//! intervals clipped to each quantity's bounds ([`Estimate`]). Pure: the caller passes the clock.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::estimate::Estimate;
use super::program::{Program, StepKind};
use crate::session::spec::{GuidanceSpec, SpeedSpec};

/// One finished run of a program.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct ProgramRun {
    /// Step index (0-based).
    pub step: usize,
    /// When it started, ms since the epoch.
    pub at_ms: i64,
    /// The session, as text.
    pub session_id: String,
    /// Passed (no fail reason); `None` when the run has no verdict.
    pub passed: Option<bool>,
    /// Cones touched.
    pub cones_hit: u32,
    /// RMS wheel-angle error against the expert, deg.
    pub rms_error_deg: Option<f64>,
    /// Mean guidance authority.
    pub mean_authority: f64,
    /// Assisted (see `session::verdict`).
    pub assisted: bool,
}

/// What a trainee should drive next.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct NextStep {
    /// Step index (0-based).
    pub step: usize,
    /// Its label.
    pub label: String,
    /// Its kind.
    pub kind: StepKind,
    /// Run number within the step (0-based).
    pub run: u32,
    /// Runs in the step.
    pub runs: u32,
    /// Course of this run.
    pub course: String,
    /// Speed of this run.
    pub speed: SpeedSpec,
    /// Guidance of this run (off for tests).
    pub guidance: GuidanceSpec,
    /// Not before this time (retention), ms since the epoch (shown by the
    /// API as RFC 3339, `available_at`).
    #[serde(skip)]
    #[schemars(skip)]
    pub available_at_ms: Option<i64>,
}

/// Scores of one test step for one trainee.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct TestScores {
    /// Runs counted.
    pub runs: u32,
    /// Share of runs passed.
    pub pass_rate: f64,
    /// Mean cones touched per run.
    pub cones_hit: f64,
    /// Mean RMS error against the expert, deg.
    pub rms_error_deg: Option<f64>,
}

/// A trainee's tests side by side.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Comparison {
    /// Baseline (the program's first baseline step).
    pub baseline: Option<TestScores>,
    /// Post-test (the last post-test step).
    pub post_test: Option<TestScores>,
    /// Retention (the last retention step).
    pub retention: Option<TestScores>,
}

/// A group's scores of one test, over trainees.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct GroupScores {
    /// Pass rate.
    pub pass_rate: Estimate,
    /// Cones per run.
    pub cones_hit: Estimate,
    /// RMS error, deg (trainees with an expert only).
    pub rms_error_deg: Option<Estimate>,
}

/// A group's tests side by side.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct GroupComparison {
    /// Baseline.
    pub baseline: Option<GroupScores>,
    /// Post-test.
    pub post_test: Option<GroupScores>,
    /// Retention.
    pub retention: Option<GroupScores>,
}

/// One step's state for one trainee.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct StepState {
    /// Label.
    pub label: String,
    /// Kind.
    pub kind: StepKind,
    /// Runs asked.
    pub runs: u32,
    /// Runs finished.
    pub done: u32,
    /// Sessions of the step, in order.
    pub sessions: Vec<String>,
}

impl Program {
    /// The next step of a trainee with these finished runs, `None` when the
    /// program is complete.
    pub fn next_step(&self, done: &[ProgramRun]) -> Option<NextStep> {
        let count = |i: usize| done.iter().filter(|r| r.step == i).count() as u32;
        let (i, step) = self
            .steps
            .iter()
            .enumerate()
            .find(|(i, s)| count(*i) < s.runs)?;
        let run = count(i);
        let available_at_ms = step.gap_hours.filter(|_| run == 0).and_then(|h| {
            let before = done
                .iter()
                .filter(|r| r.step + 1 == i)
                .map(|r| r.at_ms)
                .max()?;
            Some(before + (h * 3_600_000.0).round() as i64)
        });
        Some(NextStep {
            step: i,
            label: step.label(i),
            kind: step.kind,
            run,
            runs: step.runs,
            course: step.course_of(run).to_owned(),
            speed: step.speed.clone(),
            guidance: step.guidance_in_force(),
            available_at_ms,
        })
    }

    /// Each step's state for one trainee.
    pub fn step_states(&self, done: &[ProgramRun]) -> Vec<StepState> {
        self.steps
            .iter()
            .enumerate()
            .map(|(i, s)| {
                let sessions: Vec<String> = done
                    .iter()
                    .filter(|r| r.step == i)
                    .map(|r| r.session_id.clone())
                    .collect();
                StepState {
                    label: s.label(i),
                    kind: s.kind,
                    runs: s.runs,
                    done: (sessions.len() as u32).min(s.runs),
                    sessions,
                }
            })
            .collect()
    }

    /// The step whose scores stand for a test kind: the first baseline,
    /// the last post-test, the last retention.
    fn test_step(&self, kind: StepKind) -> Option<usize> {
        let mut of_kind = self
            .steps
            .iter()
            .enumerate()
            .filter(|(_, s)| s.kind == kind)
            .map(|(i, _)| i);
        if kind == StepKind::Baseline {
            of_kind.next()
        } else {
            of_kind.next_back()
        }
    }

    /// One trainee's baseline, post-test and retention.
    pub fn comparison(&self, done: &[ProgramRun]) -> Comparison {
        let scores = |kind| {
            let i = self.test_step(kind)?;
            test_scores(done.iter().filter(|r| r.step == i))
        };
        Comparison {
            baseline: scores(StepKind::Baseline),
            post_test: scores(StepKind::PostTest),
            retention: scores(StepKind::Retention),
        }
    }
}

/// Scores of some runs; `None` with none.
pub fn test_scores<'a>(runs: impl Iterator<Item = &'a ProgramRun>) -> Option<TestScores> {
    let runs: Vec<&ProgramRun> = runs.collect();
    if runs.is_empty() {
        return None;
    }
    let n = runs.len() as f64;
    let errors: Vec<f64> = runs.iter().filter_map(|r| r.rms_error_deg).collect();
    Some(TestScores {
        runs: runs.len() as u32,
        pass_rate: runs.iter().filter(|r| r.passed == Some(true)).count() as f64 / n,
        cones_hit: runs.iter().map(|r| f64::from(r.cones_hit)).sum::<f64>() / n,
        rms_error_deg: (!errors.is_empty())
            .then(|| errors.iter().sum::<f64>() / errors.len() as f64),
    })
}

/// A group's scores from its trainees' scores of one test.
pub fn group_scores(trainees: &[TestScores]) -> Option<GroupScores> {
    if trainees.is_empty() {
        return None;
    }
    let of = |f: fn(&TestScores) -> f64| trainees.iter().map(f).collect::<Vec<f64>>();
    let errors: Vec<f64> = trainees.iter().filter_map(|t| t.rms_error_deg).collect();
    Some(GroupScores {
        pass_rate: Estimate::rate(&of(|t| t.pass_rate)),
        cones_hit: Estimate::non_negative(&of(|t| t.cones_hit)),
        rms_error_deg: (!errors.is_empty()).then(|| Estimate::non_negative(&errors)),
    })
}

/// A group's comparison from its trainees'.
pub fn group_comparison(trainees: &[Comparison]) -> GroupComparison {
    let of = |f: fn(&Comparison) -> Option<TestScores>| {
        group_scores(&trainees.iter().filter_map(f).collect::<Vec<_>>())
    };
    GroupComparison {
        baseline: of(|c| c.baseline),
        post_test: of(|c| c.post_test),
        retention: of(|c| c.retention),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(step: usize, at_h: f64, passed: bool, cones: u32) -> ProgramRun {
        ProgramRun {
            step,
            at_ms: (at_h * 3_600_000.0) as i64,
            session_id: format!("s{step}-{at_h}"),
            passed: Some(passed),
            cones_hit: cones,
            rms_error_deg: Some(f64::from(cones)),
            mean_authority: 0.0,
            assisted: false,
        }
    }

    #[test]
    fn the_next_step_walks_the_program_and_waits_for_retention() {
        // Default: baseline 2, practice 5, practice 5, post 2, retention 2 (24 h).
        let p = Program::default_program();
        let first = p.next_step(&[]).unwrap_or_else(|| panic!("done?"));
        assert_eq!(
            (first.step, first.run, first.kind),
            (0, 0, StepKind::Baseline)
        );
        assert_eq!(
            first.guidance.mode,
            crate::session::spec::GuidanceChoice::Off
        );
        let mut done = vec![run(0, 0.0, false, 3), run(0, 0.1, false, 2)];
        let n = p.next_step(&done).unwrap_or_else(|| panic!("done?"));
        assert_eq!((n.step, n.run, n.kind), (1, 0, StepKind::Training));
        assert_eq!(n.guidance.mode, crate::session::spec::GuidanceChoice::Fixed);
        for k in 0..10 {
            done.push(run(1 + k / 5, 1.0 + f64::from(k as u32), true, 0));
        }
        done.push(run(3, 20.0, true, 0));
        done.push(run(3, 21.0, false, 1));
        let n = p.next_step(&done).unwrap_or_else(|| panic!("done?"));
        assert_eq!((n.step, n.kind), (4, StepKind::Retention));
        // 24 h after the post-test's last run, at 21 h.
        assert_eq!(n.available_at_ms, Some(45 * 3_600_000));
        done.push(run(4, 46.0, true, 0));
        done.push(run(4, 47.0, true, 0));
        assert_eq!(p.next_step(&done), None);
        let c = p.comparison(&done);
        let b = c.baseline.unwrap_or_else(|| panic!("no baseline"));
        assert_eq!(
            (b.runs, b.pass_rate, b.cones_hit, b.rms_error_deg),
            (2, 0.0, 2.5, Some(2.5))
        );
        let post = c.post_test.unwrap_or_else(|| panic!("no post"));
        assert_eq!((post.pass_rate, post.cones_hit), (0.5, 0.5));
        assert_eq!(c.retention.map(|r| r.pass_rate), Some(1.0));
        let states = p.step_states(&done);
        assert_eq!(
            states.iter().map(|s| s.done).collect::<Vec<_>>(),
            [2, 5, 5, 2, 2]
        );
    }

    #[test]
    fn a_group_averages_trainees_with_intervals() {
        let t = |pass_rate, cones_hit| TestScores {
            runs: 2,
            pass_rate,
            cones_hit,
            rms_error_deg: None,
        };
        let g = group_scores(&[t(0.0, 4.0), t(1.0, 0.0), t(0.5, 2.0)])
            .unwrap_or_else(|| panic!("empty"));
        // Pass rates 0, 1, 0.5: mean 0.5, s = 0.5, half-width 4.303 · 0.5/√3
        // = 1.242, clipped to [0, 1].
        assert!((g.pass_rate.mean - 0.5).abs() < 1e-12);
        assert_eq!((g.pass_rate.lo, g.pass_rate.hi), (0.0, 1.0));
        // Cones 4, 0, 2: mean 2, s = 2, half-width 4.303 · 2/√3 = 4.969.
        assert!((g.cones_hit.hi - (2.0 + 4.303 * 2.0 / 3f64.sqrt())).abs() < 1e-3);
        assert_eq!(g.cones_hit.mean, 2.0);
        assert_eq!(g.rms_error_deg, None);
        assert_eq!(group_scores(&[]), None);
    }
}
