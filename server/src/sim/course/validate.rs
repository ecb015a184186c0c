//! The collector that course validation pushes its findings into.

use super::{Issue, MAX_CONES, Problem};

/// Collects issues; the helpers push one when a check fails.
#[derive(Default)]
pub(super) struct Validator {
    pub(super) issues: Vec<Issue>,
}

impl Validator {
    pub(super) fn push(&mut self, field: impl Into<String>, problem: Problem) {
        self.issues.push(Issue {
            field: field.into(),
            problem,
        });
    }

    pub(super) fn finite(&mut self, field: &str, value: f64) {
        if !value.is_finite() {
            self.push(field, Problem::NotFinite { value });
        }
    }

    pub(super) fn positive(&mut self, field: &str, value: f64) {
        if !value.is_finite() {
            self.push(field, Problem::NotFinite { value });
        } else if value <= 0.0 {
            self.push(field, Problem::NotPositive { value });
        }
    }

    /// `value > bound`; skipped when either is not finite (reported already).
    pub(super) fn greater(&mut self, field: &str, value: f64, bound: f64, than: &str) {
        if value.is_finite() && bound.is_finite() && value <= bound {
            self.push(
                field,
                Problem::NotGreater {
                    value,
                    bound,
                    than: than.to_owned(),
                },
            );
        }
    }

    pub(super) fn within(&mut self, field: &str, value: f64, min_m: f64, max_m: f64) {
        if !(min_m..=max_m).contains(&value) {
            self.push(
                field,
                Problem::OutsideRoad {
                    value,
                    min_m,
                    max_m,
                },
            );
        }
    }

    /// Adds `count` to the running total and reports the field that pushes
    /// the total past [`MAX_CONES`] (once).
    pub(super) fn count_cones(&mut self, field: &str, total: usize, count: usize) -> usize {
        let new_total = total.saturating_add(count);
        if new_total > MAX_CONES && total <= MAX_CONES {
            self.push(
                field,
                Problem::TooManyCones {
                    count: new_total,
                    max: MAX_CONES,
                },
            );
        }
        new_total
    }
}
