//! Scoring a finished run from its tick records: the numbers the paper
//! compares (peak steering angle, smoothness) and the ones a trainer needs
//! (cone hits, error against the expert, authority).
//!
//! Steering reversal rate follows SAE J2944's recipe: the wheel angle is
//! low-pass filtered (2nd-order Butterworth, 0.6 Hz, run forward and
//! backward for zero phase), then a reversal is counted each time the
//! filtered angle moves back from its last extreme by at least the gap
//! (3°). Rates are per minute.

use serde::{Deserialize, Serialize};

use super::messages::{Event, TickRecord};
use super::verdict::{Assistance, Judge, Verdict, assistance, score};
use crate::sim::time::TICK_HZ;

/// Reversal gap of SAE J2944's steering reversal rate, rad.
pub const REVERSAL_GAP_RAD: f64 = 3.0 * std::f64::consts::PI / 180.0;
/// Cut-off of the pre-filter, Hz.
pub const REVERSAL_FILTER_HZ: f64 = 0.6;

/// The metrics of one trial.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct TrialMetrics {
    /// Crossed the finish line on the road (the verdict's `completed`).
    pub completed: bool,
    /// Pass or fail, and why (`session::verdict`).
    pub verdict: Verdict,
    /// Hands-off time and guidance's share of the steering work.
    pub assistance: Assistance,
    /// 0–100, following the verdict (`session::verdict::score`).
    pub score: u32,
    /// Distinct cones touched.
    pub cones_hit: u32,
    /// Set areas entered.
    pub sets_entered: u32,
    /// Duration, s.
    pub duration_s: f64,
    /// Lowest and highest speed, km/h.
    pub speed_min_kmh: f64,
    /// Highest speed, km/h.
    pub speed_max_kmh: f64,
    /// Mean speed, km/h (selects the speed band of progress charts).
    #[serde(default)]
    pub mean_speed_kmh: f64,
    /// Largest |steering-wheel angle|, deg.
    pub peak_wheel_angle_deg: f64,
    /// RMS steering-wheel rate, deg/s.
    pub rms_steering_rate_degps: f64,
    /// Steering reversals per minute (filtered angle, 3° gap).
    pub reversal_rate_per_min: f64,
    /// Largest |lateral acceleration|, m/s².
    pub peak_lateral_accel_mps2: f64,
    /// Largest |lateral jerk| (30 Hz differences), m/s³.
    pub peak_lateral_jerk_mps3: f64,
    /// RMS of (wheel angle − expert angle), deg, over ticks with an expert.
    pub rms_error_vs_expert_deg: f64,
    /// Mean guidance authority.
    pub mean_authority: f64,
}

/// Zero-phase 2nd-order Butterworth low-pass (bilinear transform).
pub fn lowpass(x: &[f64], cutoff_hz: f64, sample_hz: f64) -> Vec<f64> {
    let k = (std::f64::consts::PI * cutoff_hz / sample_hz).tan();
    let q = std::f64::consts::FRAC_1_SQRT_2;
    let norm = 1.0 / (1.0 + k / q + k * k);
    let b0 = k * k * norm;
    let (b1, b2) = (2.0 * b0, b0);
    let a1 = 2.0 * (k * k - 1.0) * norm;
    let a2 = (1.0 - k / q + k * k) * norm;
    let pass = |input: &[f64]| -> Vec<f64> {
        let first = input.first().copied().unwrap_or(0.0);
        let (mut x1, mut x2, mut y1, mut y2) = (first, first, first, first);
        input
            .iter()
            .map(|&x0| {
                let y0 = b0 * x0 + b1 * x1 + b2 * x2 - a1 * y1 - a2 * y2;
                (x2, x1, y2, y1) = (x1, x0, y1, y0);
                y0
            })
            .collect()
    };
    let mut forward = pass(x);
    forward.reverse();
    let mut both = pass(&forward);
    both.reverse();
    both
}

/// Reversals of at least `gap` in a (filtered) signal.
pub fn count_reversals(x: &[f64], gap: f64) -> u32 {
    let Some(&first) = x.first() else { return 0 };
    let mut extreme = first;
    let mut direction = 0i8; // +1 rising, −1 falling, 0 not yet known
    let mut reversals = 0;
    for &v in x {
        match direction {
            0 => {
                if v - extreme >= gap {
                    direction = 1;
                    extreme = v;
                } else if extreme - v >= gap {
                    direction = -1;
                    extreme = v;
                }
            }
            1 if v > extreme => extreme = v,
            1 if extreme - v >= gap => {
                reversals += 1;
                direction = -1;
                extreme = v;
            }
            -1 if v < extreme => extreme = v,
            -1 if v - extreme >= gap => {
                reversals += 1;
                direction = 1;
                extreme = v;
            }
            _ => {}
        }
    }
    reversals
}

fn rms(values: impl Iterator<Item = f64>) -> f64 {
    let (sum, n) = values.fold((0.0, 0usize), |(s, n), v| (s + v * v, n + 1));
    if n == 0 { 0.0 } else { (sum / n as f64).sqrt() }
}

/// Score a run (its ticks from tick 0 to the end) on the judge's course.
pub fn trial_metrics(ticks: &[TickRecord], judge: &Judge<'_>) -> TrialMetrics {
    let verdict = judge.verdict(ticks);
    let hz = f64::from(TICK_HZ);
    let angles: Vec<f64> = ticks.iter().map(|t| t.wheel.angle_rad).collect();
    let filtered = lowpass(&angles, REVERSAL_FILTER_HZ, hz);
    let minutes = ticks.len() as f64 / hz / 60.0;
    let count = |pred: fn(&Event) -> bool| {
        ticks
            .iter()
            .flat_map(|t| &t.events)
            .filter(|e| pred(e))
            .count() as u32
    };
    let jerk = ticks
        .windows(2)
        .map(|w| ((w[1].car.lateral_accel_mps2 - w[0].car.lateral_accel_mps2) * hz).abs())
        .fold(0.0, f64::max);
    let speeds = ticks.iter().map(|t| t.car.speed_mps * 3.6);
    let with_expert = ticks
        .iter()
        .filter(|t| t.expert_angle_rad.is_some())
        .count();
    let rms_error = rms(ticks
        .iter()
        .filter_map(|t| t.expert_angle_rad.map(|e| t.wheel.angle_rad - e)))
    .to_degrees();
    TrialMetrics {
        completed: verdict.completed,
        score: score(&verdict, (with_expert > 0).then_some(rms_error)),
        verdict,
        assistance: assistance(ticks),
        cones_hit: count(|e| matches!(e, Event::ConeHit { .. })),
        sets_entered: count(|e| matches!(e, Event::SetEntered { .. })),
        duration_s: ticks.len() as f64 / hz,
        speed_min_kmh: if ticks.is_empty() {
            0.0
        } else {
            speeds.clone().fold(f64::INFINITY, f64::min)
        },
        speed_max_kmh: speeds.clone().fold(0.0, f64::max),
        mean_speed_kmh: if ticks.is_empty() {
            0.0
        } else {
            speeds.sum::<f64>() / ticks.len() as f64
        },
        peak_wheel_angle_deg: angles
            .iter()
            .fold(0.0_f64, |m, a| m.max(a.abs()))
            .to_degrees(),
        rms_steering_rate_degps: rms(ticks.iter().map(|t| t.wheel.rate_radps)).to_degrees(),
        reversal_rate_per_min: if minutes > 0.0 {
            f64::from(count_reversals(&filtered, REVERSAL_GAP_RAD)) / minutes
        } else {
            0.0
        },
        peak_lateral_accel_mps2: ticks
            .iter()
            .fold(0.0, |m, t| f64::max(m, t.car.lateral_accel_mps2.abs())),
        peak_lateral_jerk_mps3: jerk,
        rms_error_vs_expert_deg: rms_error,
        mean_authority: if ticks.is_empty() {
            0.0
        } else {
            ticks.iter().map(|t| t.authority).sum::<f64>() / ticks.len() as f64
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reversals_count_moves_of_at_least_the_gap() {
        let gap = 3.0;
        // Up 5, down 4 (reversal), up 2 (no), up to +6 (reversal), down 3 (reversal).
        let x = [0.0, 5.0, 1.0, 3.0, 7.0, 4.0];
        assert_eq!(count_reversals(&x, gap), 3);
        assert_eq!(count_reversals(&[0.0, 2.9, 0.1, 2.8], gap), 0);
    }

    #[test]
    fn lowpass_passes_dc_and_damps_fast_signals() {
        let dc = vec![2.0; 300];
        assert!(
            lowpass(&dc, 0.6, 30.0)
                .iter()
                .all(|v| (v - 2.0).abs() < 1e-9)
        );
        // A 5 Hz sine is attenuated by |H|² ≈ (0.6/5)^4 ≈ 2e-4 after two passes.
        let fast: Vec<f64> = (0..600)
            .map(|k| (2.0 * std::f64::consts::PI * 5.0 * k as f64 / 30.0).sin())
            .collect();
        let out = lowpass(&fast, 0.6, 30.0);
        assert!(out[100..500].iter().all(|v| v.abs() < 1e-2));
        // A 0.1 Hz sine passes almost unchanged (|H|² ≈ 1 − (0.1/0.6)^4).
        let slow: Vec<f64> = (0..900)
            .map(|k| (2.0 * std::f64::consts::PI * 0.1 * k as f64 / 30.0).sin())
            .collect();
        let out = lowpass(&slow, 0.6, 30.0);
        assert!(
            out[200..700]
                .iter()
                .zip(&slow[200..700])
                .all(|(a, b)| (a - b).abs() < 0.01)
        );
    }
}
