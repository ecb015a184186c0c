//! Learning curves of one trainee, in context: one series per course,
//! guidance mode and speed band, so a run on another course or with more
//! guidance is never compared with a different kind of run. Each point is
//! a finished run (oldest first); the best run of a series is the
//! highest-scoring run that was not assisted (an assisted run shows what
//! guidance can do, not the trainee). Pure.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::session::spec::GuidanceChoice;

/// Upper edges of the speed bands, km/h; a run's band is that of its mean
/// speed, upper edge included (with 0.5 km/h of slack, so a run at a
/// constant 60 km/h is in 45–60). The last band is open.
pub const SPEED_BAND_EDGES_KMH: [f64; 4] = [15.0, 30.0, 45.0, 60.0];

const BAND_SLACK_KMH: f64 = 0.5;

/// The band of a mean speed: `"0–15"`, `"15–30"`, `"30–45"`, `"45–60"`, `"60+"` km/h.
pub fn speed_band(mean_kmh: f64) -> String {
    let mut lo = 0.0;
    for hi in SPEED_BAND_EDGES_KMH {
        if mean_kmh < hi + BAND_SLACK_KMH {
            return format!("{lo:.0}–{hi:.0}");
        }
        lo = hi;
    }
    format!("{lo:.0}+")
}

/// One finished run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct CurvePoint {
    /// Run number in its series, from 1.
    pub n: u32,
    /// The session.
    pub session_id: String,
    /// When, RFC 3339.
    pub created_at: String,
    /// Passed; `None` for a run recorded before verdicts.
    pub passed: Option<bool>,
    /// Assisted (never a best).
    pub assisted: bool,
    /// Cones touched.
    pub cones_hit: u32,
    /// RMS error against the expert, deg.
    pub rms_error_deg: Option<f64>,
    /// Mean guidance authority.
    pub mean_authority: f64,
    /// 0–100; `None` for a run recorded before scores.
    pub score: Option<u32>,
}

/// A run and its context, the input of [`series`].
#[derive(Debug, Clone, PartialEq)]
pub struct RunInContext {
    /// Course name.
    pub course: String,
    /// Guidance mode.
    pub guidance: GuidanceChoice,
    /// Mean speed, km/h.
    pub mean_speed_kmh: f64,
    /// Creation time, ms (for ordering).
    pub at_ms: i64,
    /// The point (its `n` is set by [`series`]).
    pub point: CurvePoint,
}

/// One learning curve.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Series {
    /// Course.
    pub course: String,
    /// Guidance mode.
    pub guidance: GuidanceChoice,
    /// Speed band, km/h.
    pub speed_band: String,
    /// Runs, oldest first.
    pub points: Vec<CurvePoint>,
    /// The best unassisted run (highest score, earliest on ties).
    pub best_session_id: Option<String>,
}

/// Group runs into series, ordered by course, guidance, then band.
pub fn series(mut runs: Vec<RunInContext>) -> Vec<Series> {
    runs.sort_by(|a, b| (a.at_ms, &a.point.session_id).cmp(&(b.at_ms, &b.point.session_id)));
    let mut out: Vec<Series> = Vec::new();
    for r in runs {
        let band = speed_band(r.mean_speed_kmh);
        let i = match out
            .iter()
            .position(|s| s.course == r.course && s.guidance == r.guidance && s.speed_band == band)
        {
            Some(i) => i,
            None => {
                out.push(Series {
                    course: r.course.clone(),
                    guidance: r.guidance,
                    speed_band: band,
                    points: Vec::new(),
                    best_session_id: None,
                });
                out.len() - 1
            }
        };
        let s = &mut out[i];
        let mut point = r.point;
        point.n = s.points.len() as u32 + 1;
        s.points.push(point);
    }
    for s in &mut out {
        s.best_session_id = s
            .points
            .iter()
            .filter(|p| !p.assisted)
            .filter_map(|p| p.score.map(|score| (score, p)))
            // Highest score; the earliest of equals (max_by keeps the last).
            .max_by(|a, b| a.0.cmp(&b.0).then(b.1.n.cmp(&a.1.n)))
            .map(|(_, p)| p.session_id.clone());
    }
    out.sort_by(|a, b| {
        (&a.course, a.guidance.name(), &a.speed_band).cmp(&(
            &b.course,
            b.guidance.name(),
            &b.speed_band,
        ))
    });
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(
        id: &str,
        at: i64,
        course: &str,
        g: GuidanceChoice,
        kmh: f64,
        score: u32,
        assisted: bool,
    ) -> RunInContext {
        RunInContext {
            course: course.into(),
            guidance: g,
            mean_speed_kmh: kmh,
            at_ms: at,
            point: CurvePoint {
                n: 0,
                session_id: id.into(),
                created_at: String::new(),
                passed: Some(score >= 60),
                assisted,
                cones_hit: 0,
                rms_error_deg: None,
                mean_authority: 0.0,
                score: Some(score),
            },
        }
    }

    #[test]
    fn bands_have_documented_edges() {
        assert_eq!(speed_band(0.0), "0–15");
        assert_eq!(speed_band(15.0), "0–15");
        assert_eq!(speed_band(30.0), "15–30");
        assert_eq!(speed_band(30.6), "30–45");
        assert_eq!(speed_band(60.2), "45–60");
        assert_eq!(speed_band(80.0), "60+");
    }

    #[test]
    fn runs_split_by_context_and_an_assisted_run_is_never_best() {
        use GuidanceChoice::{Fixed, Off};
        let s = series(vec![
            run("c", 3, "slalom", Off, 40.0, 70, false),
            run("a", 1, "slalom", Off, 40.0, 80, false),
            run("h", 2, "slalom", Off, 41.0, 96, true),
            run("f", 4, "slalom", Fixed, 40.0, 90, false),
            run("i", 5, "iso3888-2", Off, 40.0, 50, false),
            run("z", 6, "slalom", Off, 50.0, 65, false),
        ]);
        let keys: Vec<(&str, &str, &str)> = s
            .iter()
            .map(|s| (s.course.as_str(), s.guidance.name(), s.speed_band.as_str()))
            .collect();
        assert_eq!(
            keys,
            [
                ("iso3888-2", "off", "30–45"),
                ("slalom", "fixed", "30–45"),
                ("slalom", "off", "30–45"),
                ("slalom", "off", "45–60"),
            ]
        );
        let off = &s[2];
        let ids: Vec<(&str, u32)> = off
            .points
            .iter()
            .map(|p| (p.session_id.as_str(), p.n))
            .collect();
        assert_eq!(ids, [("a", 1), ("h", 2), ("c", 3)]);
        // "h" scored 96 hands-off: the best is "a" (80).
        assert_eq!(off.best_session_id.as_deref(), Some("a"));
    }
}
