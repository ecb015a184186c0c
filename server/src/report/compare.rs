//! The report's judgements, computed from trial metrics alone (pure, no
//! simulation): the paper's smoothness claim (CNN vs synthetic experts on
//! the same speed traces) and the cut in a simulated novice's cone hits
//! that guidance brings.

use serde::Serialize;

use crate::session::batch::{is_clean, mean};
use crate::session::metrics::TrialMetrics;

/// One driver's smoothness on one trace.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Smooth {
    /// Who drove: "cnn" or the synthetic expert's name.
    pub driver: String,
    /// Largest |wheel angle|, deg.
    pub peak_wheel_angle_deg: f64,
    /// Steering reversals per minute (SAE J2944 style).
    pub reversal_rate_per_min: f64,
    /// Completed with no cone hit and no set entered.
    pub clean: bool,
}

impl Smooth {
    /// From a trial's metrics.
    pub fn of(driver: &str, m: &TrialMetrics) -> Self {
        Self {
            driver: driver.to_owned(),
            peak_wheel_angle_deg: m.peak_wheel_angle_deg,
            reversal_rate_per_min: m.reversal_rate_per_min,
            clean: is_clean(m),
        }
    }
}

/// Every driver on one speed trace.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TraceSmoothness {
    /// Index of the trace among the paper trials.
    pub trial: usize,
    /// Seed of the trace (its speed profile).
    pub seed: u64,
    /// The CNN autopilot.
    pub cnn: Smooth,
    /// The synthetic experts, in order.
    pub experts: Vec<Smooth>,
}

/// The CNN against one synthetic expert over all traces.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ExpertComparison {
    /// The expert's name.
    pub expert: String,
    /// Traces compared.
    pub traces: usize,
    /// Traces the expert drove cleanly.
    pub expert_clean: usize,
    /// The expert's mean peak |wheel angle|, deg.
    pub mean_peak_wheel_angle_deg: f64,
    /// The expert's mean reversal rate, per minute.
    pub mean_reversal_rate_per_min: f64,
    /// Traces where the CNN's peak is smaller than the expert's.
    pub cnn_peak_smaller: usize,
    /// Traces where the CNN's reversal rate is no higher than the expert's.
    pub cnn_reversals_not_higher: usize,
}

/// The smoothness comparison and its verdict.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Smoothness {
    /// Per trace.
    pub traces: Vec<TraceSmoothness>,
    /// Per expert.
    pub experts: Vec<ExpertComparison>,
    /// Traces the CNN drove cleanly.
    pub cnn_clean: usize,
    /// The CNN's mean peak |wheel angle|, deg.
    pub cnn_mean_peak_wheel_angle_deg: f64,
    /// The CNN's mean reversal rate, per minute.
    pub cnn_mean_reversal_rate_per_min: f64,
    /// The CNN's peaks are smaller: against every expert, smaller on more
    /// than half the traces and smaller on average.
    pub peaks_smaller: bool,
    /// The CNN's reversal rate is no higher: against every expert, no
    /// higher on more than half the traces and no higher on average.
    pub reversals_not_higher: bool,
    /// The paper's claim is shown: both of the above, and the CNN drove
    /// every trace cleanly (steering that leaves the course is not
    /// "smooth obstacle avoidance", however small its angles).
    pub claim_holds: bool,
    /// One sentence saying what the numbers show.
    pub verdict: String,
}

/// Compare the CNN's trials with each expert's on the same traces.
/// `cnn[i]` and `experts[e].1[i]` are the same trace `traces[i]` (trial, seed);
/// traces beyond the shortest list are ignored.
pub fn smoothness(
    traces: &[(usize, u64)],
    cnn: &[&TrialMetrics],
    experts: &[(String, Vec<&TrialMetrics>)],
) -> Smoothness {
    let n = experts
        .iter()
        .map(|(_, ms)| ms.len())
        .chain([traces.len(), cnn.len()])
        .min()
        .unwrap_or(0);
    let per_trace: Vec<TraceSmoothness> = (0..n)
        .map(|i| TraceSmoothness {
            trial: traces[i].0,
            seed: traces[i].1,
            cnn: Smooth::of("cnn", cnn[i]),
            experts: experts
                .iter()
                .map(|(name, ms)| Smooth::of(name, ms[i]))
                .collect(),
        })
        .collect();
    let cnn = &cnn[..n];
    let cnn_peak = mean(cnn.iter().map(|m| m.peak_wheel_angle_deg));
    let cnn_rev = mean(cnn.iter().map(|m| m.reversal_rate_per_min));
    let comparisons: Vec<ExpertComparison> = experts
        .iter()
        .map(|(name, ms)| {
            let ms = &ms[..n];
            let pairs = || cnn.iter().zip(ms.iter());
            ExpertComparison {
                expert: name.clone(),
                traces: n,
                expert_clean: ms.iter().filter(|m| is_clean(m)).count(),
                mean_peak_wheel_angle_deg: mean(ms.iter().map(|m| m.peak_wheel_angle_deg)),
                mean_reversal_rate_per_min: mean(ms.iter().map(|m| m.reversal_rate_per_min)),
                cnn_peak_smaller: pairs()
                    .filter(|(c, e)| c.peak_wheel_angle_deg < e.peak_wheel_angle_deg)
                    .count(),
                cnn_reversals_not_higher: pairs()
                    .filter(|(c, e)| c.reversal_rate_per_min <= e.reversal_rate_per_min)
                    .count(),
            }
        })
        .collect();
    let any = n > 0 && !comparisons.is_empty();
    let peaks_smaller = any
        && comparisons
            .iter()
            .all(|c| 2 * c.cnn_peak_smaller > n && cnn_peak < c.mean_peak_wheel_angle_deg);
    let reversals_not_higher = any
        && comparisons
            .iter()
            .all(|c| 2 * c.cnn_reversals_not_higher > n && cnn_rev <= c.mean_reversal_rate_per_min);
    let cnn_clean = cnn.iter().filter(|m| is_clean(m)).count();
    let claim_holds = peaks_smaller && reversals_not_higher && cnn_clean == n;
    let verdict = verdict(
        n,
        cnn_clean,
        cnn_peak,
        cnn_rev,
        &comparisons,
        peaks_smaller,
        reversals_not_higher,
    );
    Smoothness {
        traces: per_trace,
        experts: comparisons,
        cnn_clean,
        cnn_mean_peak_wheel_angle_deg: cnn_peak,
        cnn_mean_reversal_rate_per_min: cnn_rev,
        peaks_smaller,
        reversals_not_higher,
        claim_holds,
        verdict,
    }
}

fn verdict(
    n: usize,
    cnn_clean: usize,
    cnn_peak: f64,
    cnn_rev: f64,
    comparisons: &[ExpertComparison],
    peaks_smaller: bool,
    reversals_not_higher: bool,
) -> String {
    if n == 0 || comparisons.is_empty() {
        return "No traces were compared, so the smoothness claim is not tested.".to_owned();
    }
    let pairs = n * comparisons.len();
    let experts_peak = mean(comparisons.iter().map(|c| c.mean_peak_wheel_angle_deg));
    let experts_rev = mean(comparisons.iter().map(|c| c.mean_reversal_rate_per_min));
    let peak_pairs: usize = comparisons.iter().map(|c| c.cnn_peak_smaller).sum();
    let rev_pairs: usize = comparisons.iter().map(|c| c.cnn_reversals_not_higher).sum();
    let peaks = format!(
        "the CNN's peak wheel angle {} (mean {cnn_peak:.1}° vs {experts_peak:.1}° for the experts; smaller on {peak_pairs} of {pairs} trace–expert pairs)",
        if peaks_smaller {
            "is smaller than every expert's"
        } else {
            "is not smaller than every expert's (smaller on average and on most traces)"
        }
    );
    let reversals = format!(
        "its steering reversal rate {} (mean {cnn_rev:.1} vs {experts_rev:.1} per minute; no higher on {rev_pairs} of {pairs} pairs)",
        if reversals_not_higher {
            "is no higher than every expert's"
        } else {
            "is higher than at least one expert's (on average or on most traces)"
        }
    );
    let conclusion = if cnn_clean < n {
        format!(
            "the CNN drove only {cnn_clean} of {n} traces cleanly, so the paper's smoothness claim is not shown for this model"
        )
    } else if peaks_smaller && reversals_not_higher {
        "the paper's smoothness claim holds for this model".to_owned()
    } else {
        "the paper's smoothness claim does not hold for this model".to_owned()
    };
    format!("On {n} shared speed traces {peaks} and {reversals}: {conclusion}.")
}

/// Share of the cone hits without guidance that guidance removes:
/// 1 − with/without. `None` when the novice hit no cone without guidance
/// (nothing to cut). Negative if guidance made it worse.
pub fn cone_hit_cut(hits_without: u32, hits_with: u32) -> Option<f64> {
    (hits_without > 0).then(|| 1.0 - f64::from(hits_with) / f64::from(hits_without))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::session::batch::tests::metrics;

    fn names() -> [String; 2] {
        ["d1".to_owned(), "d2".to_owned()]
    }

    #[test]
    fn a_smoother_clean_cnn_shows_the_claim() {
        let cnn = [metrics(true, 0, 30.0, 6.0), metrics(true, 0, 35.0, 8.0)];
        let d1 = [metrics(true, 0, 40.0, 6.0), metrics(true, 0, 50.0, 9.0)];
        let d2 = [metrics(true, 0, 45.0, 7.0), metrics(true, 1, 36.0, 8.0)];
        let [n1, n2] = names();
        let s = smoothness(
            &[(0, 11), (1, 12)],
            &[&cnn[0], &cnn[1]],
            &[(n1, vec![&d1[0], &d1[1]]), (n2, vec![&d2[0], &d2[1]])],
        );
        assert!(s.peaks_smaller && s.reversals_not_higher && s.claim_holds);
        assert_eq!(s.cnn_clean, 2);
        assert_eq!(s.experts[0].cnn_peak_smaller, 2);
        assert_eq!(s.experts[1].expert_clean, 1);
        assert!((s.cnn_mean_peak_wheel_angle_deg - 32.5).abs() < 1e-12);
        assert!((s.experts[1].mean_peak_wheel_angle_deg - 40.5).abs() < 1e-12);
        assert_eq!(s.traces[1].seed, 12);
        assert!(s.verdict.contains("claim holds"), "{}", s.verdict);
        assert!(s.verdict.contains("smaller on 4 of 4"), "{}", s.verdict);
    }

    #[test]
    fn larger_peaks_or_more_reversals_refute_the_claim() {
        let cnn = [metrics(true, 0, 60.0, 12.0)];
        let d1 = [metrics(true, 0, 40.0, 6.0)];
        let [n1, _] = names();
        let s = smoothness(&[(0, 1)], &[&cnn[0]], &[(n1, vec![&d1[0]])]);
        assert!(!s.peaks_smaller && !s.reversals_not_higher && !s.claim_holds);
        assert!(s.verdict.contains("does not hold"), "{}", s.verdict);
        assert!(s.verdict.contains("is higher"), "{}", s.verdict);
    }

    #[test]
    fn small_angles_that_leave_the_course_do_not_count() {
        let cnn = [metrics(false, 9, 10.0, 1.0)];
        let d1 = [metrics(true, 0, 40.0, 6.0)];
        let [n1, _] = names();
        let s = smoothness(&[(0, 1)], &[&cnn[0]], &[(n1, vec![&d1[0]])]);
        assert!(s.peaks_smaller && s.reversals_not_higher && !s.claim_holds);
        assert!(s.verdict.contains("only 0 of 1"), "{}", s.verdict);
    }

    #[test]
    fn nothing_to_compare_says_so() {
        let s = smoothness(&[], &[], &[]);
        assert!(!s.claim_holds && s.traces.is_empty());
        assert!(s.verdict.contains("not tested"));
    }

    #[test]
    fn cone_hit_cut_is_the_share_removed() {
        assert_eq!(cone_hit_cut(0, 3), None);
        assert_eq!(cone_hit_cut(40, 4), Some(0.9));
        assert_eq!(cone_hit_cut(10, 0), Some(1.0));
        assert_eq!(cone_hit_cut(10, 15), Some(-0.5));
    }
}
