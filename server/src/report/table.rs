//! report.md: the report's numbers as markdown tables, in UI units
//! (degrees, km/h). Pure formatting of a [`Report`]; computes nothing new.

use std::fmt::Write;

use super::{FIG8_TRACES, Report, TrialLine};
use crate::session::batch::BatchSummary;
use crate::session::metrics::TrialMetrics;
use crate::session::spec::GuidanceChoice;
use crate::session::verdict::FailKind;

/// Names of the figure files, in report order, with their captions.
pub const FIGURES: [(&str, &str); 3] = [
    (
        super::plots::FIG08,
        "Steering-wheel angle, CNN autopilot vs synthetic experts d1–d4 on the same speed traces (paper fig. 8)",
    ),
    (
        super::plots::FIG09_10,
        "Paths of the paper trials with the cone sets and road edges, and expert d1 on trace 0 in black (paper figs. 9–10; paths more than half a road width off the road are cut at the border)",
    ),
    (
        super::plots::FIG11_12,
        "Speed and steering-wheel angle of the paper trials (paper figs. 11–12)",
    ),
];

fn pct(x: f64) -> String {
    format!("{:.1} %", 100.0 * x)
}

fn opt_pct(x: Option<f64>) -> String {
    x.map_or_else(|| "n/a (no hits without guidance)".to_owned(), pct)
}

fn yes(b: bool) -> &'static str {
    if b { "yes" } else { "no" }
}

/// "pass", or "fail:" and the kinds of the reasons.
fn verdict(m: &TrialMetrics) -> String {
    if m.verdict.passed {
        return "pass".to_owned();
    }
    let mut kinds: Vec<&str> = m
        .verdict
        .reasons
        .iter()
        .map(|r| match r.kind {
            FailKind::ConeTouched { .. } => "cone",
            FailKind::SetEntered { .. } => "set area",
            FailKind::OffRoad { .. } => "off road",
            FailKind::Spin { .. } => "spin",
            FailKind::NotFinished => "not finished",
            FailKind::FinishedOffRoad => "finish off road",
        })
        .collect();
    kinds.dedup();
    format!("fail: {}", kinds.join(", "))
}

fn trial_table(out: &mut String, lines: &[TrialLine]) {
    out.push_str(
        "| trial | seed | verdict | completed | cones hit | sets entered | speed km/h | peak \\|θ\\| ° | RMS θ̇ °/s | reversals /min | peak a_y m/s² | peak jerk m/s³ | duration s |\n",
    );
    out.push_str("|---:|---:|:---:|:---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n");
    for l in lines {
        let m = &l.metrics;
        let _ = writeln!(
            out,
            "| {} | {} | {} | {} | {} | {} | {:.1}–{:.1} | {:.1} | {:.1} | {:.1} | {:.2} | {:.1} | {:.1} |",
            l.trial,
            l.seed,
            verdict(m),
            yes(m.completed),
            m.cones_hit,
            m.sets_entered,
            m.speed_min_kmh,
            m.speed_max_kmh,
            m.peak_wheel_angle_deg,
            m.rms_steering_rate_degps,
            m.reversal_rate_per_min,
            m.peak_lateral_accel_mps2,
            m.peak_lateral_jerk_mps3,
            m.duration_s
        );
    }
}

fn summary_rows(out: &mut String, trials: usize, s: &BatchSummary) {
    let _ = writeln!(out, "| completed | {}/{trials} |", s.completed);
    let _ = writeln!(out, "| cone-free | {}/{trials} |", s.cone_free);
    let _ = writeln!(out, "| success rate | {} |", pct(s.success_rate));
    let _ = writeln!(out, "| cones hit | {} |", s.total_cones_hit);
    let _ = writeln!(
        out,
        "| mean peak \\|θ\\| | {:.1}° |",
        s.mean_peak_wheel_angle_deg
    );
    let _ = writeln!(
        out,
        "| mean RMS steering rate | {:.1}°/s |",
        s.mean_rms_steering_rate_degps
    );
    let _ = writeln!(
        out,
        "| mean reversal rate | {:.1} /min |",
        s.mean_reversal_rate_per_min
    );
    let _ = writeln!(
        out,
        "| mean peak lateral acceleration | {:.2} m/s² |",
        s.mean_peak_lateral_accel_mps2
    );
}

fn setup_section(out: &mut String, r: &Report) {
    let s = &r.setup;
    out.push_str("## What was run\n\n| | |\n|---|---|\n");
    let _ = writeln!(out, "| model | `{}` |", s.model);
    if let Some(serde_json::Value::Object(m)) = &s.model_metrics {
        let r2: Vec<String> = m
            .iter()
            .filter(|(k, _)| k.starts_with("r2_"))
            .filter_map(|(k, v)| v.as_f64().map(|v| format!("{k} {v:.4}")))
            .collect();
        if !r2.is_empty() {
            let _ = writeln!(
                out,
                "| model's own scores (open loop) | {} |",
                r2.join(", ")
            );
        }
    }
    let _ = writeln!(out, "| course | {} ({}) |", s.course, s.course_source);
    let _ = writeln!(
        out,
        "| seeds | base {}; trial *i* of every batch has seed `mix_seed({}, i)` (as `drivecoach run --seed {}`) |",
        s.seed, s.seed, s.seed
    );
    let _ = writeln!(
        out,
        "| counts | {} paper trials, {} trials for the success rate, {} novice trials per guidance mode |",
        s.trials, s.many, s.novice_trials
    );
    let _ = writeln!(
        out,
        "| speed | random smooth profiles, {:.0}–{:.0} km/h, drawn from each trial's seed |",
        s.speed_min_kmh, s.speed_max_kmh
    );
    let _ = writeln!(
        out,
        "| autopilot | hands off, PD guidance at fixed authority 1, τ_max {:.1} N·m |",
        s.autopilot_guidance.envelope.torque_max_nm
    );
    let _ = writeln!(out, "| threads | {} |\n", s.threads);
}

fn smoothness_section(out: &mut String, r: &Report) {
    let s = &r.smoothness;
    let _ = writeln!(
        out,
        "## 3. Smoothness: CNN vs synthetic experts on the same speed traces\n\n\
         The experts d1–d4 drive the paper trials' speed traces alone (demo: no guidance).\n\n\
         **Verdict:** {}\n",
        s.verdict
    );
    out.push_str("| driver | clean traces | mean peak \\|θ\\| ° | mean reversals /min | traces where CNN peak is smaller | traces where CNN reversals are no higher |\n|---|---:|---:|---:|---:|---:|\n");
    let n = s.traces.len();
    let _ = writeln!(
        out,
        "| CNN | {}/{n} | {:.1} | {:.1} | | |",
        s.cnn_clean, s.cnn_mean_peak_wheel_angle_deg, s.cnn_mean_reversal_rate_per_min
    );
    for e in &s.experts {
        let _ = writeln!(
            out,
            "| {} | {}/{n} | {:.1} | {:.1} | {}/{n} | {}/{n} |",
            e.expert,
            e.expert_clean,
            e.mean_peak_wheel_angle_deg,
            e.mean_reversal_rate_per_min,
            e.cnn_peak_smaller,
            e.cnn_reversals_not_higher
        );
    }
    let names: Vec<&str> = s.experts.iter().map(|e| e.expert.as_str()).collect();
    out.push_str(
        "\nPer trace, peak |θ| in degrees and reversals per minute:\n\n| trace | seed | CNN peak |",
    );
    for n in &names {
        let _ = write!(out, " {n} peak |");
    }
    out.push_str(" CNN rev |");
    for n in &names {
        let _ = write!(out, " {n} rev |");
    }
    out.push_str("\n|---:|---:|");
    out.push_str(&"---:|".repeat(2 * names.len() + 2));
    out.push('\n');
    for t in &s.traces {
        let _ = write!(
            out,
            "| {} | {} | {:.1} |",
            t.trial, t.seed, t.cnn.peak_wheel_angle_deg
        );
        for e in &t.experts {
            let _ = write!(out, " {:.1} |", e.peak_wheel_angle_deg);
        }
        let _ = write!(out, " {:.1} |", t.cnn.reversal_rate_per_min);
        for e in &t.experts {
            let _ = write!(out, " {:.1} |", e.reversal_rate_per_min);
        }
        out.push('\n');
    }
    out.push('\n');
}

fn novice_section(out: &mut String, r: &Report) {
    let n = &r.novice;
    out.push_str(
        "## 4. Simulated novice (driver `novice`, CNN as the expert)\n\n\
         | guidance | trials | completed | cone-free | cones hit | mean RMS error vs CNN ° | mean authority | cut in cone hits vs off |\n\
         |---|---:|---:|---:|---:|---:|---:|---:|\n",
    );
    for m in &n.modes {
        let cut = match m.guidance {
            GuidanceChoice::Off => "—".to_owned(),
            GuidanceChoice::Fixed => opt_pct(n.cut_fixed),
            GuidanceChoice::Fading => opt_pct(n.cut_fading),
        };
        let _ = writeln!(
            out,
            "| {} | {} | {} | {} | {} | {:.2} | {:.2} | {} |",
            m.guidance.name(),
            m.trials,
            m.summary.completed,
            m.summary.cone_free,
            m.summary.total_cones_hit,
            m.summary.mean_rms_error_vs_expert_deg,
            m.mean_authority,
            cut
        );
    }
    let met = |c: Option<f64>| yes(c.is_some_and(|c| c >= n.target_cut));
    let _ = writeln!(
        out,
        "\nCut in cone hits, off → fixed: {} (target ≥ {}: {}); off → fading: {} (target ≥ {}: {}).\n",
        opt_pct(n.cut_fixed),
        pct(n.target_cut),
        met(n.cut_fixed),
        opt_pct(n.cut_fading),
        pct(n.target_cut),
        met(n.cut_fading)
    );
}

/// The whole report.md.
pub fn markdown(r: &Report) -> String {
    let mut out = String::from("# drivecoach evaluation report\n\n");
    setup_section(&mut out, r);
    let p = &r.paper;
    let _ = writeln!(
        out,
        "## 1. Paper trials: {} CNN autopilot trials at random speed profiles\n\n| | |\n|---|---|",
        p.trials.len()
    );
    summary_rows(&mut out, p.trials.len(), &p.summary);
    out.push('\n');
    trial_table(&mut out, &p.trials);
    let m = &r.many;
    let _ = writeln!(
        out,
        "\n## 2. Many trials: {} CNN autopilot trials\n\nSuccess = completed with no cone hit and no set entered; target ≥ {}: **{}**.\n\n| | |\n|---|---|",
        m.trials,
        pct(m.target_success_rate),
        if m.meets_target { "met" } else { "not met" }
    );
    summary_rows(&mut out, m.trials, &m.summary);
    out.push('\n');
    smoothness_section(&mut out, r);
    novice_section(&mut out, r);
    let _ = writeln!(
        out,
        "## 5. Wall time\n\n| | |\n|---|---|\n| {} paper trials, one thread | {:.2} s (target < {:.0} s: {}) |\n| whole report | {:.1} s |\n",
        p.trials.len(),
        p.wall_time_s,
        p.target_wall_time_s,
        yes(p.wall_time_s < p.target_wall_time_s),
        r.total_wall_time_s
    );
    out.push_str("## Figures\n\n");
    for (file, caption) in FIGURES {
        let _ = writeln!(out, "{caption}.\n\n![{caption}]({file})\n");
    }
    let _ = writeln!(
        out,
        "Fig. 8 shows the first {FIG8_TRACES} traces; every trace's numbers are in section 3."
    );
    out
}
